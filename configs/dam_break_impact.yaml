# Dam-break impact on the far wall, the 2-D analogue of the experiment of Lobovský et al.
# (2014, J. Fluids Struct. 48:407): a column 2H wide and H = 0.3 m high at the left wall of a
# tank 5.37 H = 1.611 m long, pressure sensors on the far wall at 0.01 H, 0.1 H and 0.27 H
# (4.5 mm faces, the experiment's sensor size). The method of dam_break.yaml (Wendland C2 at
# h = 1.3 dx, the lattice-normalised gradient, Fourtakas δ = 0.05) with Adami's wall pressure
# on the dummy walls, whose wall particles then carry the wall load the fluid puts on them
# (the continuity dummies of dam_break.yaml carry 4–18× it: read their load from the fluid).
# dx = H/60; H/120 with `case.dx=0.0025`. t_end = 7 √(H/g): first impact at T = t √(g/H)
# ≈ 2.5–2.7, the quasi-static phase T = 3 … 6. Comparison and convergence: docs/validation.md.
name: dam_break_impact
case:       {kind: dam_break_2d, dx: 0.005, column: [0.6, 0.3], tank: [1.611, 0.6]}
kernel:     {kind: wendland_c2, h_factor: 1.3}
corrector:  {kind: lattice}
diffusion:  {kind: fourtakas, delta: 0.05}
boundary:   {kind: dummy, pressure: adami, layers: auto, clamp: true}
eos:        {kind: tait, gamma: 7, c0: auto, c0_factor: 10}
viscosity:  {kind: artificial, alpha: 0.1}
integrator: {kind: predictor_corrector, cfl: 0.25, t_end: 1.2104}
output:     {every: 0.0173, path: out/dam_break_impact.nc, probe_every: 0.0}
probes:
  - {kind: wall_pressure, name: P1, at: [1.611, 0.003], normal: [-1, 0], size: [0.0045]}
  - {kind: wall_pressure, name: P2, at: [1.611, 0.030], normal: [-1, 0], size: [0.0045]}
  - {kind: wall_pressure, name: P3, at: [1.611, 0.081], normal: [-1, 0], size: [0.0045]}
  - {kind: force, name: far_wall, at: [1.611, 0.3], normal: [-1, 0], size: [0.6], about: [1.611, 0.0]}
  - {kind: elevation, name: H_far, at: [1.5]}
