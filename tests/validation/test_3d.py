"""3-D validation: hydrostatic tank, dam break against Martin & Moyce (1952) and against the
2-D run of the same column, and the netCDF layout of a 3-D run.

Requirement: the 3-D tank meets the 2-D tank's pressure bounds; the 3-D dam-break front at
mid-width is judged against Martin & Moyce and against the 2-D run at the same dx at T = 1,
1.5, 2, 2.5; a 3-D run writes the same netCDF layout with ``spatial = x, y, z``.

Runs (all single-threaded, ``run.threads: 1`` in the configs; 4.5–5.6 min together measured on a
shared 2-core machine):

* ``configs/hydrostatic_tank_3d.yaml``: still water H = 0.4 m in a 0.4 × 0.3 × 0.45 m box,
  dx = 0.025 m, h = 1.3 dx with the lattice gradient and Fourtakas δ-SPH (as the 2-D tank
  test's config), to t = 20 √(H/g);
* ``configs/dam_break_3d.yaml``: column a × a × 2a (a = 0.1 m) across the whole breadth of a
  0.4 × 0.1 × 0.3 m channel, dx = 0.005 m, h = 1.3 dx, to T = t √(2g/a) = 2.5;
* its 2-D twin: ``dam_break_2d`` with column [a, 2a] and tank [Lx, Lz], every other section
  (kernel, EOS, viscosity, boundary, integrator, output) taken from the 3-D config.

The front at mid-width is the rightmost fluid particle with z < 3 dx and |y − Ly/2| < dx
(``front_position(ds, y_band=...)``). The front is judged on the distance it has travelled,
Z − Z0 (Z = x / a, Z0 = 1 the column's width): the error of Z itself is diluted by the column
the front started from. SPH runs lead the experiment (its gate is not lifted instantly;
docs/validation.md), so the travelled distance must be ahead of Martin & Moyce, by less than
the measured lead plus 5 percentage points. Measured numbers: docs/validation.md (3-D section).
"""

from __future__ import annotations

import math
from pathlib import Path

import netCDF4
import numpy as np
import pytest

import sphkit
from sphkit.analysis.metrics import front_position, hydrostatic_errors
from sphkit.analysis.references import martin_moyce_front
from sphkit.config import load_config
from sphkit.config.loading import validate_config
from sphkit.engine import Simulation
from sphkit.particles import FLUID

pytestmark = [pytest.mark.slow, pytest.mark.validation]

CONFIGS = Path(__file__).parents[2] / "configs"
TANK = CONFIGS / "hydrostatic_tank_3d.yaml"
DAM = CONFIGS / "dam_break_3d.yaml"
T_CHECK = (1.0, 1.5, 2.0, 2.5)
Z0 = 1.0  # initial front: the column's width a, in units of a
#: upper bound on the travelled-distance error (Z − Z0) / (Z_ref − Z0) − 1 of the 3-D front at
#: mid-width against Martin & Moyce: the measured lead (+41.3, +24.4, +9.3, +5.3 %) plus 5
#: percentage points; the lower bound is 0 (the SPH front leads the experiment)
FRONT_LEAD_MAX = {1.0: 0.47, 1.5: 0.30, 2.0: 0.15, 2.5: 0.11}
#: bound on |(Z3 − Z0) / (Z2 − Z0) − 1|, the 3-D travelled distance against the 2-D run's at the
#: same dx: the measured difference (+5.2, +4.1, +2.0, +0.7 %) plus 5 percentage points
TWIN_TOL = {1.0: 0.11, 1.5: 0.095, 2.0: 0.07, 2.5: 0.06}


def _simulate(cfg):
    summary = Simulation(cfg).run(progress=False, log=lambda msg: None)
    return sphkit.open_run(cfg.output.path), summary


def twin_2d(cfg3, output_path):
    """The 2-D dam break of a 3-D one, writing ``output_path``: column [a, 2a], tank [Lx, Lz],
    the same dx and gravity; every other section but the output path is the 3-D config's."""
    data = cfg3.model_dump(mode="json")
    data["output"]["path"] = str(output_path)
    c = cfg3.case
    data["case"] = {"kind": "dam_break_2d", "dx": c.dx, "gravity": c.gravity,
                    "column": [c.column[0], c.column[2]], "tank": [c.tank[0], c.tank[2]]}
    data["name"] = f"{cfg3.name}_2d_twin"
    return validate_config(data)


@pytest.fixture(scope="module")
def tank_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tank3d") / "tank3d.nc"
    cfg = load_config(TANK, [f"output.path={out}"])
    return (cfg, *_simulate(cfg))


@pytest.fixture(scope="module")
def dam_runs(tmp_path_factory):
    """(cfg, Dataset, summary) of the 3-D dam break and of its 2-D twin."""
    d = tmp_path_factory.mktemp("dam3d")
    cfg3 = load_config(DAM, [f"output.path={d / 'dam3d.nc'}"])
    cfg2 = twin_2d(cfg3, d / "dam2d.nc")
    return {"3d": (cfg3, *_simulate(cfg3)), "2d": (cfg2, *_simulate(cfg2))}


def _inside_box_walls(ds, frame, tank) -> int:
    """Fluid particles inside the walls of an open box with inner faces x = 0, Lx, y = 0, Ly
    and the floor z = 0, side walls up to Lz."""
    pos = ds.position.values[frame][ds.tag.values == FLUID]
    Lx, Ly, Lz = tank
    beside = (pos[:, 0] < 0) | (pos[:, 0] > Lx) | (pos[:, 1] < 0) | (pos[:, 1] > Ly)
    return int(np.sum((pos[:, 2] < 0) | (beside & (pos[:, 2] < Lz))))


def test_tank_3d_stays_hydrostatic(tank_run, validation_report):
    cfg, ds, summary = tank_run
    H, g = cfg.case.depth, cfg.case.gravity
    Lx, Ly, _ = cfg.case.tank
    assert abs(cfg.integrator.t_end - 20 * math.sqrt(H / g)) < 1e-3 * cfg.integrator.t_end
    assert cfg.kernel.h_factor == 1.3  # the 2-D tank test's config (configs/hydrostatic_tank.yaml)
    assert abs(float(ds.time[-1]) - cfg.integrator.t_end) < 1e-9
    e = hydrostatic_errors(ds, -1, depth=H, gravity=g, tank_width=Lx, tank_breadth=Ly)
    rho0 = cfg.eos.rho0
    rho_min, rho_max = float(ds.density_min.min()), float(ds.density_max.max())
    # hydrostatic density at the floor: Tait inverted at p = ρ0 g H
    c0 = float(ds.attrs["scale_c0"])
    gamma = cfg.eos.gamma
    rho_floor = rho0 * (1 + gamma * g * H / c0**2) ** (1 / gamma)
    validation_report({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in e.items()} | {
        "dx": cfg.case.dx, "h/dx": cfg.kernel.h_factor, "particles": summary["particles"],
        "steps": summary["steps"], "wall_s": round(summary["wall_seconds"], 1),
        "max_speed / sqrt(gH)": f"{e['max_speed'] / math.sqrt(g * H):.3g}",
        "surface_drift / dx": f"{e['surface_drift'] / cfg.case.dx:+.3g}",
        "fluid density range [kg/m3]": f"{rho_min:.2f} … {rho_max:.2f} (hydrostatic at the floor {rho_floor:.2f})",
    })
    # the 2-D tank test's pressure bounds (tests/validation/test_hydrostatic.py), the targets
    # for quiet pressure at h = 1.3 dx (measured 1.02 % / 1.18 %; L1 interior 0.55 %)
    assert e["Linf_interior"] <= 0.02
    assert e["Linf_below_surface"] <= 0.03
    assert e["L1_interior"] < 0.012
    # the free surface stays put: mean height change of the top row (measured −1.1e-3 m =
    # −0.045 dx); the bound is about 7× that
    assert abs(e["surface_drift"]) < 0.3 * cfg.case.dx
    assert e["n_interior"] > 0
    # density: between ρ0 (the free surface; walls clamp at ρ0) and the hydrostatic floor value
    # (measured 1000.31 … 1009.79, 1009.71 hydrostatic) with 0.3 % of ρ0 to spare
    assert rho_min > rho0 * (1 - 0.003)
    assert rho_max < rho_floor + 0.003 * rho0
    # speed: the last frame's fastest fluid particle (measured 0.0254 m/s = 0.0128 √(gH), the
    # particle-level jitter of h = 1.3 dx); the bound is about 3× that
    assert e["max_speed"] < 0.04 * math.sqrt(g * H)
    assert int(ds.n_lost.max()) == 0
    for k in range(ds.time.size):
        assert _inside_box_walls(ds, k, cfg.case.tank) == 0, f"fluid inside a wall at frame {k}"


def _fronts(cfg, ds, mid_width: bool):
    """{T: Z = x_front / a} at the T_CHECK frames; 3-D: at mid-width (or the whole breadth)."""
    a = cfg.case.column[0]
    T = ds.time.values * math.sqrt(2 * cfg.case.gravity / a)
    dx = cfg.case.dx
    if cfg.case.dim == 3 and mid_width:
        yc = 0.5 * cfg.case.tank[1]
        x = front_position(ds, y_band=(yc - dx, yc + dx))
    else:
        x = front_position(ds)
    out = {}
    for Tc in T_CHECK:
        k = int(np.argmin(np.abs(T - Tc)))
        assert abs(T[k] - Tc) < 1e-6, f"no frame at T = {Tc}"
        out[Tc] = float(x[k]) / a
    return out


def test_dam_break_3d_front_against_martin_moyce_and_2d(dam_runs, validation_report):
    cfg3, ds3, s3 = dam_runs["3d"]
    cfg2, ds2, s2 = dam_runs["2d"]
    # same method: everything but the case (and the name/output path) is the 3-D config's
    same = ("kernel", "corrector", "density_filter", "diffusion", "boundary", "eos", "viscosity", "integrator")
    for section in same:
        assert getattr(cfg2, section) == getattr(cfg3, section), section
    assert cfg3.case.column[2] == 2 * cfg3.case.column[0] and cfg3.case.column[1] == cfg3.case.tank[1]
    assert float(ds3.attrs["scale_c0"]) == float(ds2.attrs["scale_c0"])
    mid = _fronts(cfg3, ds3, mid_width=True)
    full = _fronts(cfg3, ds3, mid_width=False)
    two = _fronts(cfg2, ds2, mid_width=False)
    ref = martin_moyce_front()
    report = {"3-D": f"{s3['particles']} particles, {s3['steps']} steps, {s3['wall_seconds']:.1f} s",
              "2-D": f"{s2['particles']} particles, {s2['steps']} steps, {s2['wall_seconds']:.1f} s"}
    errors = {}
    for Tc in T_CHECK:
        z_ref = float(np.interp(Tc, ref[:, 0], ref[:, 1]))
        # errors of the travelled distance Z − Z0
        errors[Tc] = ((mid[Tc] - Z0) / (z_ref - Z0) - 1, (mid[Tc] - Z0) / (two[Tc] - Z0) - 1)
        e_2d_ref = (two[Tc] - Z0) / (z_ref - Z0) - 1
        report[f"T={Tc}"] = (f"3-D mid-width Z = {mid[Tc]:.3f} (whole breadth {full[Tc]:.3f}), "
                             f"2-D Z = {two[Tc]:.3f}, Martin & Moyce {z_ref:.3f}; travelled Z − Z0: 3-D vs M&M "
                             f"{100 * errors[Tc][0]:+.1f} %, 2-D vs M&M {100 * e_2d_ref:+.1f} %, "
                             f"3-D vs 2-D {100 * errors[Tc][1]:+.1f} %")
    validation_report(report)
    for Tc, (e_ref, e_2d) in errors.items():
        assert 0.0 < e_ref < FRONT_LEAD_MAX[Tc], (
            f"3-D front at T = {Tc} travelled {100 * e_ref:+.1f} % from Martin & Moyce "
            f"(allowed 0 … +{100 * FRONT_LEAD_MAX[Tc]:g} %)")
        assert abs(e_2d) < TWIN_TOL[Tc], (
            f"3-D front at T = {Tc} travelled {100 * e_2d:+.1f} % from the 2-D run "
            f"(allowed ±{100 * TWIN_TOL[Tc]:g} %)")


def test_dam_break_3d_density_and_containment(dam_runs, validation_report):
    cfg, ds, _ = dam_runs["3d"]
    rho0 = cfg.eos.rho0
    rho_min, rho_max = float(ds.density_min.min()), float(ds.density_max.max())
    inside = [_inside_box_walls(ds, k, cfg.case.tank) for k in range(ds.time.size)]
    validation_report({"fluid density range [kg/m3]": f"{rho_min:.1f} … {rho_max:.1f}",
                       "max n_lost": int(ds.n_lost.max()), "max fluid inside walls": max(inside)})
    # measured 978.3 … 1024.1 kg/m3 (−2.2 %, +2.4 %); the 2-D test's −3 % bound and +3.5 %
    assert 0.97 * rho0 <= rho_min and rho_max <= 1.035 * rho0
    assert int(ds.n_lost.max()) == 0
    assert max(inside) == 0, f"fluid inside a wall: {inside}"


def test_netcdf_layout_3d_matches_2d(dam_runs):
    """spatial = x, y, z; position and velocity (time, particle, 3); every variable of the 2-D
    file with the same dimensions and type."""
    cfg3, ds3, _ = dam_runs["3d"]
    cfg2, ds2, _ = dam_runs["2d"]
    assert list(ds3.spatial.values) == ["x", "y", "z"]
    assert list(ds2.spatial.values) == ["x", "y"]
    n3 = ds3.sizes["particle"]
    assert ds3.position.dims == ("time", "particle", "spatial")
    assert ds3.position.shape == (ds3.sizes["time"], n3, 3)
    assert ds3.velocity.shape == (ds3.sizes["time"], n3, 3)
    assert int(ds3.attrs["scale_dim"]) == 3 and int(ds2.attrs["scale_dim"]) == 2
    with netCDF4.Dataset(cfg3.output.path) as f3, netCDF4.Dataset(cfg2.output.path) as f2:
        assert f3.dimensions["spatial"].size == 3
        assert f3.variables["spatial"].axes == "x y z"
        assert list(f3.variables["spatial"][:]) == [0, 1, 2]
        assert f3.dimensions["time"].isunlimited()
        assert set(f3.variables) == set(f2.variables)
        for name, v2 in f2.variables.items():
            v3 = f3.variables[name]
            assert v3.dimensions == v2.dimensions, name
            assert v3.dtype == v2.dtype, name
            assert getattr(v3, "units", None) == getattr(v2, "units", None), name
        assert set(f3.ncattrs()) == set(f2.ncattrs())
