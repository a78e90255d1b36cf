# 3-D dam break of the PySPH comparison (benchmarks/compare_pysph.py --dim 3; every setting
# below is also passed as a --set override there). Column 0.1 × 0.1 × 0.2 m (n² = 2) spanning the
# channel of a 0.4 × 0.1 × 0.3 m open box; dx = 0.00625: 8 192 fluid + 29 388 wall particles.
# PySPH's scheme: local c̄_ij in the viscosity, wall clamp on the pressure only.
name: dam_break_3d_pysph
case:            {kind: dam_break_3d, dx: 0.00625, column: [0.1, 0.1, 0.2], tank: [0.4, 0.1, 0.3]}
kernel:          {kind: wendland_c2, h_factor: 1.3}
corrector:       {kind: none}
density_filter:  {kind: none}
diffusion:       {kind: none}
boundary:        {kind: dummy, layers: auto, clamp: true, clamp_at: pressure, pressure: continuity}
eos:             {kind: tait, gamma: 7, c0: auto, c0_factor: 10}
viscosity:       {kind: artificial, alpha: 0.1, beta: 0.0, sound_speed: local}
integrator:      {kind: predictor_corrector, cfl: 0.25, force_factor: 0.25, t_end: 0.1}
output:          {every: 0.1, path: out/dam_break_3d_pysph.nc}
run:             {threads: 1, progress: false}
