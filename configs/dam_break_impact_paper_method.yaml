# The dam-break impact of dam_break_impact.yaml with the paper's method (KGC, Shepard filter
# every 30 steps, coupled dynamic walls), as dam_break_paper_method.yaml, with two changes:
# the dummies' pressure is extrapolated from the fluid (Adami et al. 2012) instead of evolved
# by continuity, so that the wall particles carry the wall load; and the density diffusion of
# dam_break_impact.yaml (Fourtakas δ = 0.05) is kept: without it, at dx = H/120 the fluid
# under the return flow on the floor goes into tension and the run stops at T ≈ 3.3 (density
# below the run guard's 0.5 ρ0). Measurements: docs/validation.md, "Dam-break impact on the
# far wall".
extends: dam_break_impact.yaml
name: dam_break_impact_paper_method
corrector:      {kind: kgc, apply_to: both, min_det: 0.8}
density_filter: {kind: shepard, every: 30, include_walls: true}
boundary:       {kind: coupled_dynamic, layers: auto, cutoff: 0.5, repulsive_spacing: 0.5,
                 dummy_fields: adami, clamp: true}
output:         {every: 0.0173, path: out/dam_break_impact_paper_method.nc, probe_every: 0.0}
