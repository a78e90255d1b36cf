# Convergence of the 2-D dam break (Martin & Moyce 1952, n² = 2) for the default configuration
# and the paper's method, dx = 0.04, 0.02, 0.01, 0.005 m (1 250 … 80 000 fluid particles), to
# T = t √(2g/L) = 3.5 (past the last front measurement, T = 3.33). Error against dx with the
# fitted order, and cost: docs/ablation/README.md.
#
#   sphkit ablate configs/convergence_dam_break.yaml --out out/ablation/convergence
#   sphkit report out/ablation/convergence --out docs/ablation/convergence
variants:
  sets:
    - name: default
      config: dam_break.yaml
      set: &to_T35 {integrator.t_end: 0.790166372, output.every: 0.022576182049}
    - {name: paper_method, config: dam_break_paper_method.yaml, set: *to_T35}
  product:
    case.dx: [0.04, 0.02, 0.01, 0.005]
# t_end = 3.5 / √(2g/L) s with L = 1 m; frames every ΔT = 0.1
executor: {kind: local, workers: 2, threads_per_worker: 1}
