# 2-D dam break (Martin & Moyce 1952, n² = 2) with the "paper's method" (Shao, Li, Liu & Liu
# 2012; Liu, Shao & Chang 2012): kernel gradient correction (KGC) in the continuity and momentum
# sums, a Shepard density re-initialisation every 30 steps and the coupled dynamic solid boundary
# (CDSBT: a soft repulsive row on the face + dummy rows behind it). dx = 0.01 m (20 000 fluid
# particles), to T = t √(2g/L) = 8 (L = 1 m). Validated by tests/validation/test_paper_method.py;
# numbers in docs/validation.md.
#
# Every boundary parameter the validation relies on is set explicitly (the values equal the
# coupled_dynamic defaults: layers auto, cut-off Δd = 0.5 dx, repulsive row spacing 0.5 dx,
# dummy fields by continuity, clamp at ρ0), so the validated setup does not follow a default;
# the density diffusion of dam_break.yaml is switched off (the paper has none).
extends: dam_break.yaml
name: dam_break_paper_method
case:           {kind: dam_break_2d, dx: 0.01, column: [1.0, 2.0], tank: [4.0, 3.0]}
kernel:         {kind: wendland_c2, h_factor: 1.3}
corrector:      {kind: kgc, apply_to: both, min_det: 0.8}
diffusion:      {kind: none}
density_filter: {kind: shepard, every: 30, include_walls: true}
boundary:       {kind: coupled_dynamic, layers: auto, cutoff: 0.5, repulsive_spacing: 0.5,
                 dummy_fields: continuity, clamp: true}
eos:            {kind: tait, gamma: 7, c0: auto, c0_factor: 10}
viscosity:      {kind: artificial, alpha: 0.1}
# t_end = 8 / √(2g/L) = 1.8060946 s (T = 8); frames every ΔT = 0.1 (81 frames)
integrator:     {kind: predictor_corrector, cfl: 0.25, t_end: 1.8060945639}
output:         {every: 0.022576182049, path: out/dam_break_paper_method.nc}
run:            {threads: 2}
