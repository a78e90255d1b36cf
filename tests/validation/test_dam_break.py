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
from sphkit.particles import FLUID

CONFIG = Path(__file__).parents[2] / "configs" / "dam_break.yaml"
G, L = 9.81, 1.0
T_SCALE = math.sqrt(2 * G / L)  # T = t √(2g/L)
T_CHECK = (1.0, 1.5, 2.0, 2.5)
Z0 = 1.0  # initial front: the column's width L, in units of L
#: upper bound on the travelled-distance error (Z − Z0) / (Z_ref − Z0) − 1 at each T: the
#: measured lead over Martin & Moyce (+52.3, +31.4, +16.1, +12.4 % at dx = 0.02) plus 5
#: percentage points. The lower bound is 0: the SPH column is released at once, the
#: experiment's gate is not, so the SPH front leads at every T; a front behind the experiment
#: is a regression (too much dissipation or wall friction).
FRONT_LEAD_MAX = {1.0: 0.58, 1.5: 0.37, 2.0: 0.22, 2.5: 0.18}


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
    """Distance travelled by the surge front, Z − Z0, against Martin & Moyce (Z = x / L)."""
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
        errors[Tc] = (Z[k] - Z0) / (z_ref - Z0) - 1
        report[f"T={Tc}"] = (f"Z/L = {Z[k]:.3f}, Martin & Moyce {z_ref:.3f}; travelled Z − Z0 = {Z[k] - Z0:.3f} "
                             f"against {z_ref - Z0:.3f}, {100 * errors[Tc]:+.1f} %")
    validation_report(report)
    for Tc, e in errors.items():
        assert 0.0 < e < FRONT_LEAD_MAX[Tc], (
            f"front at T = {Tc} travelled {100 * e:+.1f} % from Martin & Moyce "
            f"(allowed 0 … +{100 * FRONT_LEAD_MAX[Tc]:g} %)")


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
    # mass: the fluid found in the tank at each frame (not lost, finite position, 0 ≤ x ≤ width,
    # y ≥ 0) is the column's ρ0 L × 2L [kg m-1], and the run's total_mass diagnostic is that sum;
    # one particle is 2e-4 of it, the tolerance covers only summation round-off
    m0 = float(ds.attrs["scale_rho0"]) * L * 2 * L
    fl = ds.tag.values == FLUID
    pos = ds.position.values[:, fl, :]
    in_tank = (~ds.lost.values[:, fl].astype(bool) & np.isfinite(pos).all(axis=-1)
               & (pos[..., 0] >= 0) & (pos[..., 0] <= width) & (pos[..., 1] >= 0))
    mass_in_tank = (in_tank * ds.mass.values[fl]).sum(axis=1)
    np.testing.assert_allclose(mass_in_tank, m0, rtol=1e-9)
    np.testing.assert_allclose(ds.total_mass.values, mass_in_tank, rtol=1e-9)
