# 2-D dam break (Martin & Moyce 1952, n² = 2): a 1 m × 2 m column in a 4 m × 3 m tank.
# The default method: Wendland C2 at h = 1.3 dx with the lattice-normalised gradient (∇W/m),
# Fourtakas δ-SPH density diffusion (δ = 0.05), dummy walls with the ρ0 clamp, Tait γ = 7,
# α = 0.1. The same kinds hold the still tank of configs/hydrostatic_tank.yaml quiet (interior
# pressure error ≤ 2 %); validated by tests/validation/test_dam_break.py and
# test_quiet_pressure.py, numbers in docs/validation.md.
name: dam_break
case:       {kind: dam_break_2d, dx: 0.02, column: [1.0, 2.0], tank: [4.0, 3.0]}
kernel:     {kind: wendland_c2, h_factor: 1.3}
corrector:  {kind: lattice}
diffusion:  {kind: fourtakas, delta: 0.05}
boundary:   {kind: dummy, layers: auto, clamp: true}
eos:        {kind: tait, gamma: 7, c0: auto, c0_factor: 10}
viscosity:  {kind: artificial, alpha: 0.1}
integrator: {kind: predictor_corrector, cfl: 0.25, t_end: 1.0}
output:     {every: 0.02, path: out/dam_break.nc}
