# Body-force-driven flow between two plates (Morris, Fox & Zhu 1997 §5.1), periodic along x:
# L = 1 mm, F = 2e-4 m s-2, ν = 1e-6 m² s-1, so the velocity grows from rest towards the parabola
# of centre speed 2.5e-5 m/s (Re = 0.025). Compared with the series solution in
# docs/validation.md ("Poiseuille flow").
name: poiseuille
case:       {kind: poiseuille_2d, dx: 2.5e-5, width: 1.0e-3, length: 0.5e-3, force: 2.0e-4}
kernel:     {kind: quintic_spline, h_factor: 1.0}
boundary:   {kind: dummy, pressure: adami, velocity: no_slip}
eos:        {kind: linear, c0: auto, c0_factor: 10}
viscosity:  {kind: laminar, nu: 1.0e-6}
integrator: {kind: symplectic, t_end: 0.5}
output:     {every: 0.0225, path: out/poiseuille.nc}
