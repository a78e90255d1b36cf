# Still water in an open tank (Adami, Hu & Adams 2012 §6): pressure must stay hydrostatic,
# p = ρ0 g (H − y). t_end = 20 √(H/g) for H = 0.5 m. The method of configs/dam_break.yaml:
# Wendland C2 at h = 1.3 dx, the lattice-normalised gradient and Fourtakas density diffusion
# (δ = 0.05), which keep the particle-level pressure noise of h = 1.3 dx down (interior
# L∞ 1.3–1.8 %, without the two 15.8 %; docs/validation.md "Quiet pressure at h = 1.3 dx").
name: hydrostatic_tank
case:       {kind: hydrostatic_tank_2d, dx: 0.02, tank: [1.0, 0.6], depth: 0.5}
kernel:     {kind: wendland_c2, h_factor: 1.3}
corrector:  {kind: lattice}
diffusion:  {kind: fourtakas, delta: 0.05}
boundary:   {kind: dummy, layers: auto, clamp: true}
eos:        {kind: tait, gamma: 7, c0: auto, c0_factor: 10}
viscosity:  {kind: artificial, alpha: 0.1}
integrator: {kind: predictor_corrector, cfl: 0.25, t_end: 4.515}
output:     {every: 0.1505, path: out/hydrostatic_tank.nc}
