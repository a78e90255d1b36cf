# 2-D water slab (30 mm × 15 mm) hitting a flat floor at 18 m/s (the annular-cavity conditions
# of Kulasegaram et al. 2002): dx = 0.75 mm, c0 = 10 U = 180 m/s, no gravity. Contact at
# t = gap·dx/U = 83 µs; t_end = contact + 1.5 ms. Water-hammer pressure ρ0 c0 U = 3.24 MPa.
name: jet_impact
case:       {kind: jet_impact_2d, dx: 0.00075, slab: [0.030, 0.015], speed: 18.0, gap: 2.0,
             tank: [0.24, 0.03], gravity: 0.0}
kernel:     {kind: wendland_c2, h_factor: 1.3}
boundary:   {kind: coupled_dynamic, repulsive_spacing: 0.5, dummy_fields: continuity}
eos:        {kind: tait, gamma: 7, c0: auto, c0_factor: 10}
viscosity:  {kind: artificial, alpha: 0.1}
integrator: {kind: predictor_corrector, cfl: 0.25, t_end: 0.0015833}
output:     {every: 0.0001, path: out/jet_impact.nc}
