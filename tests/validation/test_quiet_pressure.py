"""Quiet pressure at h = 1.3 dx: the hydrostatic tank (configs/hydrostatic_tank.yaml, dx = 0.02,
Wendland C2 at h = 1.3 dx) at t = 20 √(H/g) against p = ρ0 g (H − y), for two sets of kinds
other than the config's own (the lattice-normalised gradient with Fourtakas δ = 0.05, asserted
by test_hydrostatic.py):

* ``dummy``: kernel gradient correction, Fourtakas δ = 0.1 and the laminar viscosity
  ν = 1e-3 m² s-1 with α = 0.1, dummy walls;
* ``paper_method``: the same with the paper's method (KGC + Shepard/30 + coupled_dynamic).

Targets: interior L∞ ≤ 2 % of ρ0 g H, L∞ ≤ 3 % over every particle more than 3 dx below the
surface. Measured (benchmarks/viscosity_cost.py tank, docs/validation.md "Quiet pressure at
h = 1.3 dx"): 1.31 % / 1.31 % (dummy) and 1.01 % / 1.46 % (paper's method). Without diffusion
the lattice gradient leaves 15.8 % / 21.2 %, Fourtakas without a correction 3.3 % / 4.1 % (a
pressure bias growing with depth: the raw gradient at h = 1.3 dx is m = 0.974 times the true
one), the paper's method without diffusion 1.62 % / 3.22 %.
10–20 s of stepping and a compilation per case on one thread.

The dam-break front of configs/dam_break.yaml is compared with the same run without its
lattice gradient and density diffusion: the two may not move the front by more than 1 % of Z.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit.analysis.metrics import front_position, hydrostatic_errors, particles_inside_walls
from sphkit.config import load_config
from sphkit.engine import Simulation

CONFIG = Path(__file__).parents[2] / "configs" / "hydrostatic_tank.yaml"
DAM = Path(__file__).parents[2] / "configs" / "dam_break.yaml"
KGC = ["corrector.kind=kgc", "corrector.apply_to=both", "corrector.min_det=0.8"]
FOURTAKAS = ["diffusion.kind=fourtakas", "diffusion.delta=0.1"]
LAMINAR = ["viscosity.kind=laminar", "viscosity.nu=1e-3", "viscosity.alpha=0.1"]
PAPER = ["density_filter.kind=shepard", "density_filter.every=30", "density_filter.include_walls=true",
         "boundary.kind=coupled_dynamic", "boundary.layers=auto", "boundary.cutoff=0.5",
         "boundary.repulsive_spacing=0.5", "boundary.dummy_fields=continuity", "boundary.clamp=true"]


#: configs/dam_break.yaml without the lattice gradient and the density diffusion
PLAIN = ["corrector.kind=none", "diffusion.kind=none"]
KINDS = {"dummy": KGC + FOURTAKAS + LAMINAR, "paper_method": KGC + FOURTAKAS + LAMINAR + PAPER}


@pytest.mark.slow
@pytest.mark.validation
@pytest.mark.parametrize("kinds", list(KINDS))
def test_quiet_pressure_at_h_1_3_dx(tmp_path, validation_report, kinds):
    out = tmp_path / "tank.nc"
    cfg = load_config(CONFIG, [f"output.path={out}", "run.threads=1", "kernel.h_factor=1.3", *KINDS[kinds]])
    H, g, W = cfg.case.depth, cfg.case.gravity, cfg.case.tank[0]
    assert abs(cfg.integrator.t_end - 20 * math.sqrt(H / g)) < 1e-3 * cfg.integrator.t_end
    Simulation(cfg).run(progress=False)
    ds = sphkit.open_run(out)
    e = hydrostatic_errors(ds, -1, depth=H, gravity=g, tank_width=W)
    validation_report({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in e.items()}
                      | {"dx": cfg.case.dx, "h/dx": cfg.kernel.h_factor, "kinds": kinds})
    assert e["Linf_interior"] <= 0.02
    assert e["Linf_below_surface"] <= 0.03
    assert e["max_speed"] < 0.02 * math.sqrt(g * H)
    assert abs(e["surface_drift"]) < 0.5 * cfg.case.dx
    for k in range(ds.time.size):
        assert particles_inside_walls(ds, k, W) == 0


@pytest.mark.slow
@pytest.mark.validation
def test_default_kinds_keep_the_dam_break_front(tmp_path, validation_report):
    """configs/dam_break.yaml (dx = 0.02) to T = t √(2g/L) = 3 as shipped and without its
    lattice gradient and density diffusion: the front Z = x/L leads Martin & Moyce at every T,
    so a larger Z is worse; the shipped kinds may not move it forward by more than 1 % of Z at
    T = 1, 1.5, 2, 2.5, 3 (measured +0.53 … +0.77 %; Fourtakas with δ = 0.1 instead: +0.91 …
    +1.08 %)."""
    L, g = 1.0, 9.81
    t_end = 3.0 / math.sqrt(2 * g / L)
    T_at = np.array([1.0, 1.5, 2.0, 2.5, 3.0])
    Z = {}
    for name, ov in {"plain": PLAIN, "default": []}.items():
        out = tmp_path / f"{name}.nc"
        cfg = load_config(DAM, [f"output.path={out}", "run.threads=1", f"integrator.t_end={t_end}",
                                f"output.every={t_end / 30}", *ov])
        Simulation(cfg).run(progress=False)
        ds = sphkit.open_run(out)
        Z[name] = np.interp(T_at, ds.time.values * math.sqrt(2 * g / L), front_position(ds) / L)
        ds.close()
    rel = (Z["default"] - Z["plain"]) / Z["plain"]
    validation_report({f"dZ/Z at T={t:g}": f"{r:+.4f}" for t, r in zip(T_at, rel)})
    assert np.all(rel < 0.01), rel
