# Taylor–Green vortex, Re = UL/ν = 100, in the periodic unit square (both axes periodic, no
# walls, no gravity): the kinetic energy decays as e^{2bt}, b = −8π²ν/L² = −0.7896 s-1.
# Fickian particle shifting keeps the particles ordered where the vortices stretch them; without
# it (shifting.kind=none) they disorder and the vortex decays several times too fast. Measured
# decay and velocity errors: docs/validation.md ("Taylor–Green vortex").
name: taylor_green
case:       {kind: taylor_green_2d, dx: 0.02, length: 1.0, speed: 1.0}
kernel:     {kind: quintic_spline, h_factor: 1.0}
boundary:   {kind: dummy}            # no walls: the slot is unused
eos:        {kind: linear, c0: 10.0}
viscosity:  {kind: laminar, nu: 0.01}
shifting:   {kind: fickian, coefficient: 10, every: 4}
integrator: {kind: symplectic, cfl: 0.25, t_end: 1.0}
output:     {every: 0.05, path: out/taylor_green.nc}
