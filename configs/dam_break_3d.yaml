# 3-D dam break (Martin & Moyce 1952, n² = 2): a column a × b × 2a = 0.1 × 0.1 × 0.2 m against
# the x = 0 wall of an open 0.4 × 0.1 × 0.3 m channel; the column spans the channel's breadth
# (b = Ly), so the surge is the 2-D one between two side walls and its front at mid-width,
# Z = x/a against T = t √(2g/a), is compared with Martin & Moyce and with the 2-D run of the
# same column (configs/dam_break.yaml with column [0.1, 0.2], tank [0.4, 0.3]).
# dx = 0.005 m (20 particles across a): 16 000 fluid + 44 868 wall particles (3 dummy layers).
# Same method as configs/dam_break.yaml (Wendland C2, h = 1.3 dx, the lattice-normalised
# gradient, Fourtakas density diffusion δ = 0.05, dummy walls with the ρ0 clamp, Tait γ = 7,
# c0 = 10 √(2gH) = 19.8 m/s, α = 0.1, predictor–corrector, CFL 0.25).
# t_end = 2.5 / √(2g/a) = 0.178480 s (T = 2.5, ~2 300 steps), frames every ΔT = 0.1.
# Validated by tests/validation/test_3d.py; numbers in docs/validation.md.
# Runtime: 1.5–2.5 min single-threaded (run.threads: 1; measured 77–140 s on a shared 2-core
# machine); on a machine of your own raise it, e.g. --set run.threads=4.
name: dam_break_3d
case:       {kind: dam_break_3d, dx: 0.005, column: [0.1, 0.1, 0.2], tank: [0.4, 0.1, 0.3]}
kernel:     {kind: wendland_c2, h_factor: 1.3}
corrector:  {kind: lattice}
diffusion:  {kind: fourtakas, delta: 0.05}
boundary:   {kind: dummy, layers: auto, clamp: true}
eos:        {kind: tait, gamma: 7, c0: auto, c0_factor: 10}
viscosity:  {kind: artificial, alpha: 0.1}
integrator: {kind: predictor_corrector, cfl: 0.25, t_end: 0.17848039}
output:     {every: 0.0071392156, path: out/dam_break_3d.nc}
run:        {threads: 1}
