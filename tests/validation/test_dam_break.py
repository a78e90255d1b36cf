"""2-D dam break against Martin & Moyce (1952), n² = 2 (issue: core engine, validation)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit.analysis.metrics import front_position, particles_inside_walls
from sphkit.analysis.references import martin_moyce_front
from sphkit.config import load_config
from sphkit.engine import Simulation

CONFIG = Path(__file__).parents[2] / "configs" / "dam_break.yaml"
G, L = 9.81, 1.0
T_SCALE = math.sqrt(2 * G / L)  # T = t √(2g/L)
T_CHECK = (1.0, 1.5, 2.0, 2.5)


@pytest.fixture(scope="module")
def dam_break_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("dam_break") / "dam_break.nc"
    cfg = load_config(CONFIG, [
        "case.dx=0.02", "kernel.kind=wendland_c2", "kernel.h_factor=1.3", "boundary.kind=dummy",
        "viscosity.alpha=0.1", f"integrator.t_end={2.5 / T_SCALE}", f"output.every={0.25 / T_SCALE}",
        f"output.path={out}",
    ])
    summary = Simulation(cfg).run(progress=False)
    return sphkit.open_run(out), summary


@pytest.mark.validation
def test_front_against_martin_moyce(dam_break_run, validation_report):
    ds, summary = dam_break_run
    T = ds.time.values * T_SCALE
    Z = front_position(ds) / L
    ref = martin_moyce_front()
    report = {"steps": summary["steps"], "wall_s": round(summary["wall_seconds"], 1)}
    errors = {}
    for Tc in T_CHECK:
        k = int(np.argmin(np.abs(T - Tc)))
        assert abs(T[k] - Tc) < 1e-6
        z_ref = float(np.interp(Tc, ref[:, 0], ref[:, 1]))
        errors[Tc] = (Z[k] - z_ref) / z_ref
        report[f"T={Tc}"] = f"Z/L = {Z[k]:.3f}, Martin & Moyce {z_ref:.3f}, {100 * errors[Tc]:+.1f} %"
    validation_report(report)
    for Tc, e in errors.items():
        assert abs(e) < 0.20, f"front at T = {Tc} is {100 * e:+.1f} % from Martin & Moyce"


@pytest.mark.validation
def test_density_and_containment(dam_break_run, validation_report):
    ds, _ = dam_break_run
    rho_min = float(ds.density_min.min())
    rho_max = float(ds.density_max.max())
    validation_report({"fluid density range [kg/m3]": f"{rho_min:.1f} … {rho_max:.1f}"})
    assert 970.0 <= rho_min and rho_max <= 1030.0
    width = 4.0
    for k in range(ds.time.size):
        assert particles_inside_walls(ds, k, width) == 0, f"fluid inside a wall at frame {k}"
    assert int(ds.n_lost.max()) == 0
    np.testing.assert_allclose(ds.total_mass.values, ds.total_mass.values[0], rtol=1e-12)
