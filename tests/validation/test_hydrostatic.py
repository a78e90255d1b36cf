"""Hydrostatic tank at t = 20 √(H/g) against p = ρ0 g (H − y) (Adami, Hu & Adams 2012 §6), as
configs/hydrostatic_tank.yaml ships it: the method of configs/dam_break.yaml (h = 1.3 dx)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import sphkit
from sphkit.analysis.metrics import hydrostatic_errors, particles_inside_walls
from sphkit.config import load_config
from sphkit.engine import Simulation

CONFIG = Path(__file__).parents[2] / "configs" / "hydrostatic_tank.yaml"


@pytest.mark.slow
@pytest.mark.validation
def test_hydrostatic_tank(tmp_path, validation_report):
    out = tmp_path / "tank.nc"
    cfg = load_config(CONFIG, [f"output.path={out}"])
    H, g, W = cfg.case.depth, cfg.case.gravity, cfg.case.tank[0]
    t_end = 20 * math.sqrt(H / g)
    assert abs(cfg.integrator.t_end - t_end) < 1e-3 * t_end
    Simulation(cfg).run(progress=False)
    ds = sphkit.open_run(out)
    e = hydrostatic_errors(ds, -1, depth=H, gravity=g, tank_width=W)
    validation_report({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in e.items()}
                      | {"dx": cfg.case.dx, "h/dx": cfg.kernel.h_factor})
    # the targets for quiet pressure at h = 1.3 dx, in units of ρ0 g H (measured 1.58 % / 2.20 %
    # at this frame, at most 1.81 % / 2.66 % over the last eight frames); L1 measured 0.35 %
    assert e["Linf_interior"] <= 0.02
    assert e["Linf_below_surface"] <= 0.03
    assert e["L1_interior"] < 0.008
    # the tank stays at rest: last-frame fastest fluid particle (measured 0.0153 m/s =
    # 0.0069 √(gH), the particle-level jitter of h = 1.3 dx) and mean height change of the top
    # row (measured −6.5e-4 m = −0.033 dx); bounds about 3× and 10× the measured values
    assert e["max_speed"] < 0.02 * math.sqrt(g * H)
    assert abs(e["surface_drift"]) < 0.3 * cfg.case.dx
    for k in range(ds.time.size):
        assert particles_inside_walls(ds, k, W) == 0
