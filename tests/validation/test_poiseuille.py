"""Body-force-driven channel flow (configs/poiseuille.yaml: Morris, Fox & Zhu 1997 §5.1,
periodic along x, 40 particles across L = 1 mm, quintic spline h = dx, laminar ν = 1e-6 m² s-1,
dummy plates with Adami's pressure and no-slip velocity) from rest to t = 0.5 s against the
series solution. The run exercises the periodic wrap of the wall passes as well as of the fluid's.

Measured (docs/validation.md, "Poiseuille flow"): RMS |v_x − v_exact| of 0.37 % of the steady
centre speed at t = 0.225 s and 0.53 % (max 0.69 %) at 0.495 s; with Wendland C2 at
h = 1.3 dx the error is 2.8 % and does not fall with dx (the laminar operator at that kernel).
About 7 s of stepping on one thread.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit.analysis.metrics import poiseuille_velocity_error
from sphkit.config import load_config
from sphkit.engine import Simulation

CONFIG = Path(__file__).parents[2] / "configs" / "poiseuille.yaml"

#: measured: time [s] → RMS error over F L²/(8ν)
MEASURED_RMS = {0.225: 0.00365, 0.495: 0.00527}
MEASURED_MAX_END = 0.00688


@pytest.mark.slow
def test_poiseuille_flow_follows_the_series_solution(tmp_path):
    cfg = load_config(CONFIG, ["run.threads=1", f"output.path={tmp_path / 'p.nc'}"])
    sim = Simulation(cfg, overwrite=True)
    sim.run(progress=False, log=lambda m: None)
    assert sim.lost_total == 0
    nu = cfg.viscosity.nu
    with sphkit.open_run(tmp_path / "p.nc") as ds:
        t = ds.time.values
        for when, measured in MEASURED_RMS.items():
            k = int(np.argmin(np.abs(t - when)))
            assert abs(t[k] - when) < 1e-3
            rms, largest = poiseuille_velocity_error(ds, k, cfg.case, nu)
            assert rms < measured + 0.003
        assert largest < MEASURED_MAX_END + 0.004
        # the flow stays along the channel, between the plates
        fluid = ds.tag.values == 0
        scale = cfg.case.force * cfg.case.width ** 2 / (8 * nu)
        assert np.abs(ds.velocity.values[-1][fluid, 1]).max() < 1e-3 * scale
        y = ds.position.values[:, fluid, 1]
        assert y.min() > 0.0 and y.max() < cfg.case.width
