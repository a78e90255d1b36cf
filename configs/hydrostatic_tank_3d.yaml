# Still water in an open 3-D box (the 3-D configs/hydrostatic_tank.yaml; Adami, Hu & Adams
# 2012 §6): the pressure must stay hydrostatic, p = ρ0 g (H − z), gravity −z.
# Tank 0.4 m (x) × 0.3 m (y) × 0.45 m (z), depth H = 0.4 m, dx = 0.025 m (H/dx = 16):
# 3 072 fluid + 4 860 wall particles (3 dummy layers). Same method as the 2-D tank config
# (Wendland C2 with h = 1.3 dx, the lattice gradient, Fourtakas δ = 0.05, dummy walls with the
# ρ0 clamp, Tait γ = 7, c0 = 10 √(gH),
# α = 0.1, predictor–corrector, CFL 0.25). t_end = 20 √(H/g) = 4.0386 s (about 9 900 steps).
# Validated by tests/validation/test_3d.py; numbers in docs/validation.md.
# The box is smaller than the case's default (0.6 × 0.3 × 0.6 m) to keep the run short.
# Runtime: 1.5–2 min single-threaded (run.threads: 1; measured 84–108 s on a shared 2-core
# machine); on a machine of your own raise it, e.g. --set run.threads=4.
name: hydrostatic_tank_3d
case:       {kind: hydrostatic_tank_3d, dx: 0.025, tank: [0.4, 0.3, 0.45], depth: 0.4}
kernel:     {kind: wendland_c2, h_factor: 1.3}
corrector:  {kind: lattice}
diffusion:  {kind: fourtakas, delta: 0.05}
boundary:   {kind: dummy, layers: auto, clamp: true}
eos:        {kind: tait, gamma: 7, c0: auto, c0_factor: 10}
viscosity:  {kind: artificial, alpha: 0.1}
integrator: {kind: predictor_corrector, cfl: 0.25, t_end: 4.0386}
# 21 frames, every √(H/g)
output:     {every: 0.20193, path: out/hydrostatic_tank_3d.nc}
run:        {threads: 1}
