"""Probes in the still tank of configs/hydrostatic_tank.yaml at t = 20 √(H/g): pressure at a
point and on a side-wall sensor against ρ0 g d, the force on the floor against the water's
weight, the gauge against the depth (docs/validation.md, "Probes in the still tank")."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

import sphkit
from sphkit.config import validate_config
from sphkit.engine import Simulation

CONFIG = Path(__file__).parents[2] / "configs" / "hydrostatic_tank.yaml"
RHO = 1000.0


@pytest.mark.slow
@pytest.mark.validation
def test_probes_in_the_still_tank(tmp_path, validation_report):
    data = yaml.safe_load(CONFIG.read_text())
    data["output"].update(path=str(tmp_path / "tank.nc"), probe_every=0.01)
    data["run"] = {"progress": False}
    W = data["case"]["tank"][0]
    data["probes"] = [
        {"kind": "pressure", "name": "mid", "at": [0.5 * W, 0.25]},
        {"kind": "wall_pressure", "name": "side", "at": [0.0, 0.1], "normal": [1, 0], "size": [0.045]},
        {"kind": "force", "name": "floor", "at": [0.5 * W, 0.0], "normal": [0, 1], "size": [W]},
        {"kind": "elevation", "name": "level", "at": [0.31 * W]},
    ]
    cfg = validate_config(data)
    H, g, dx = cfg.case.depth, cfg.case.gravity, cfg.case.dx
    assert abs(cfg.integrator.t_end - 20 * math.sqrt(H / g)) < 1e-3 * cfg.integrator.t_end
    Simulation(cfg).run(progress=False)
    with sphkit.open_run(tmp_path / "tank.nc") as ds:
        weight = ds.mass.values[ds.tag.values == 0].sum() * g
        last = {k: ds[f"probe_{k}"].values[-1] for k in ("mid", "side", "floor_force", "level")}
    mid = last["mid"] / (RHO * g * (H - 0.25)) - 1
    side = last["side"] / (RHO * g * (H - 0.1)) - 1
    floor = -last["floor_force"][1] / weight - 1
    level = (last["level"] - H) / dx
    validation_report({"pressure at depth H/2": f"{100 * mid:+.2f} %", "side sensor at depth 0.4 m": f"{100 * side:+.2f} %",
                       "floor force / weight − 1": f"{100 * floor:+.2f} %", "gauge − H": f"{level:+.4f} dx"})
    # measured −0.73 %, +1.71 %, +1.22 % (docs/validation.md): the point probe within the 1 %
    # asked of it, the wall readings one-sided (the fluid's pressure next to a wall sits above
    # ρ0 g d) at the measured value + 1 point
    assert abs(mid) < 0.01
    assert 0.0 < side < 0.027
    assert 0.0 < floor < 0.022
    # measured −0.026 dx
    assert abs(level) < 0.05
