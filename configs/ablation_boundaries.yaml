# Ablation of the wall treatment: four cases × four boundary models × gradient corrector
# none/KGC (32 variants). Each case runs its shipped config (its kernel, filter, integrator),
# with only the boundary model and the corrector switched, at the shipped resolution (the
# annular cavity at the paper's dx = 0.75 mm); the tank and the dam break without their
# density diffusion, and the tank at h = 2 dx, so that the wall model and the corrector are
# the only treatments compared. Results and discussion: docs/ablation/README.md.
#
#   sphkit ablate configs/ablation_boundaries.yaml --out out/ablation/boundaries
#   sphkit report out/ablation/boundaries --out docs/ablation/boundaries
variants:
  sets:
    - {name: tank, config: hydrostatic_tank.yaml, set: {kernel.h_factor: 2.0, diffusion: {kind: none}}}
    - {name: dam_break, config: dam_break.yaml, set: {diffusion: {kind: none}}}
    - name: jet_impact
      config: jet_impact.yaml
      # frames every 25 µs so that the metric sees the first impact (contact at 83 µs)
      set: {output.every: 0.000025}
    - {name: annular_cavity, config: annular_cavity.yaml}
  product:
    boundary:
      dummy_continuity: {kind: dummy, pressure: continuity}
      dummy_adami: {kind: dummy, pressure: adami}
      repulsive: {kind: repulsive}
      coupled_dynamic: {kind: coupled_dynamic}
    corrector.kind: [none, kgc]
# two worker processes with one numba thread each: both cores, never oversubscribed
executor: {kind: local, workers: 2, threads_per_worker: 1}
