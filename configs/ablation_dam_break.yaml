# Ablation base for the paper's-method dam break (docs/validation.md): the same
# method as dam_break_paper_method.yaml at dx = 0.02 m (5000 fluid particles, ~8× cheaper), to
# T = 8. Switch one component at a time with --set, e.g.
#   sphkit run configs/ablation_dam_break.yaml --set boundary.cutoff=1.0   # Δd = dx, base 0.5 dx
#   sphkit run configs/ablation_dam_break.yaml --set corrector.kind=none
#   sphkit run configs/ablation_dam_break.yaml --set density_filter.kind=none
#   sphkit run configs/ablation_dam_break.yaml --set integrator.kind=symplectic
extends: dam_break_paper_method.yaml
name: ablation_dam_break
case:   {kind: dam_break_2d, dx: 0.02}
output: {every: 0.022576182049, path: out/ablation_dam_break.nc}
