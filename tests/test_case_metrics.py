"""Metric components on hand-made frames with known answers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from sphkit.analysis.case_metrics import compute_metrics, metric_components
from sphkit.analysis.references import martin_moyce_front, martin_moyce_height
from sphkit.config import ConfigError, load_config
from sphkit.particles import FLUID

CONFIGS = Path(__file__).parents[1] / "configs"
G = 9.81


def frames(times, pos, pressure=None, dx=0.02, tag=None, **attrs) -> xr.Dataset:
    """A run-like Dataset: positions (t, n, d), fluid tags unless given."""
    pos = np.asarray(pos, float)
    nt, n, d = pos.shape
    tag = np.full(n, FLUID, dtype=np.int8) if tag is None else np.asarray(tag, dtype=np.int8)
    data = {"position": (("time", "particle", "spatial"), pos),
            "velocity": (("time", "particle", "spatial"), np.zeros_like(pos)),
            "lost": (("time", "particle"), np.zeros((nt, n), dtype=np.int8)),
            "tag": ("particle", tag),
            "pressure": (("time", "particle"), np.zeros((nt, n)) if pressure is None else np.asarray(pressure))}
    return xr.Dataset(data, coords={"time": np.asarray(times, float)},
                      attrs={"scale_dx": dx, "scale_rho0": 1000.0, "scale_c0": 180.0, **attrs})


def test_front_error_is_the_rms_offset_from_martin_moyce():
    cfg = load_config(CONFIGS / "dam_break.yaml")  # column width a = 1 m
    ref = martin_moyce_front()
    t = ref[:, 0] / math.sqrt(2 * G / 1.0)
    offsets = np.where(np.arange(t.size) % 2 == 0, 0.1, -0.1)  # ±0.1 a: RMS 0.1, mean ≈ 0
    x = ref[:, 1] + offsets
    pos = np.zeros((t.size, 2, 2))
    pos[:, 0, 0] = x  # on the floor
    pos[:, 1, 0], pos[:, 1, 1] = x + 1.0, 1.0  # ahead but high up: not the front
    ds = frames(t, pos)
    scalars, series, problems = compute_metrics(ds, cfg, [{"kind": "dam_break_front"}])
    assert problems == {}
    assert scalars["front_error_martin_moyce"].value == pytest.approx(0.1, rel=1e-9)
    # the last reference point (Z = 4.11) lies beyond the 4 m tank's far wall: left out
    within = ref[:, 1] < 4.0
    assert not within.all()
    assert scalars["front_lead_martin_moyce"].value == pytest.approx(offsets[within].mean(), abs=1e-12)
    assert scalars["front_error_martin_moyce"].error and not scalars["front_lead_martin_moyce"].error
    np.testing.assert_allclose(series["front"].values, x)


def test_front_error_leaves_out_reference_points_beyond_the_far_wall():
    cfg = load_config(CONFIGS / "dam_break.yaml", ["case.tank=[3.0, 3.0]"])
    ref = martin_moyce_front()
    t = ref[:, 0] / math.sqrt(2 * G)
    x = np.minimum(ref[:, 1], 3.0)  # the run's front stops at the wall; exact before it
    pos = np.zeros((t.size, 1, 2))
    pos[:, 0, 0] = x
    scalars, _, _ = compute_metrics(frames(t, pos), cfg, [{"kind": "dam_break_front"}])
    assert scalars["front_error_martin_moyce"].value == pytest.approx(0.0, abs=1e-12)


def test_front_error_uses_only_reference_points_the_run_reaches():
    cfg = load_config(CONFIGS / "dam_break.yaml")
    ref = martin_moyce_front()
    T = np.array([0.0, 1.0])  # the run ends at T = 1: only the two points at T ≤ 1 count
    Z = np.interp(T, ref[:, 0], ref[:, 1]) + 0.05
    pos = np.zeros((2, 1, 2))
    pos[:, 0, 0] = Z
    ds = frames(T / math.sqrt(2 * G), pos)
    scalars, _, _ = compute_metrics(ds, cfg, [{"kind": "dam_break_front"}])
    inside = ref[ref[:, 0] <= 1.0]
    expected = np.interp(inside[:, 0], T, Z) - inside[:, 1]
    assert scalars["front_error_martin_moyce"].value == pytest.approx(np.sqrt(np.mean(expected**2)), rel=1e-12)


def test_column_height_error_against_martin_moyce():
    cfg = load_config(CONFIGS / "dam_break.yaml")
    ref = martin_moyce_height()
    t = ref[:, 0] / math.sqrt(G / 1.0)
    h = 2.0 * (ref[:, 1] - 0.02)  # η 0.02 low everywhere
    pos = np.zeros((t.size, 2, 2))
    pos[:, 0, 1] = h  # at the wall (x = 0)
    pos[:, 1, 0], pos[:, 1, 1] = 0.5, 3.0  # higher but away from the wall
    scalars, _, _ = compute_metrics(frames(t, pos), cfg, [{"kind": "dam_break_height"}])
    assert scalars["height_error_martin_moyce"].value == pytest.approx(0.02, rel=1e-9)


def test_hydrostatic_pressure_error_of_one_disturbed_particle():
    cfg = load_config(CONFIGS / "hydrostatic_tank.yaml")  # tank 1 m wide, depth 0.5 m, dx 0.02
    H, dx = 0.5, 0.02
    xs, ys = np.meshgrid(np.arange(dx / 2, 1.0, dx), np.arange(dx / 2, H, dx), indexing="ij")
    pos = np.stack([xs.ravel(), ys.ravel()], axis=1)
    p = 1000.0 * G * (H - pos[:, 1])
    centre = int(np.argmin(np.hypot(pos[:, 0] - 0.5, pos[:, 1] - 0.25)))
    disturbed = p.copy()
    disturbed[centre] += 0.03 * 1000.0 * G * H
    ds = frames([0.0, 1.0], np.stack([pos, pos]), pressure=np.stack([p, disturbed]), dx=dx)
    scalars, series, _ = compute_metrics(ds, cfg)
    assert scalars["pressure_Linf_interior"].value == pytest.approx(0.03, rel=1e-9)
    n_interior = int(((pos[:, 0] > 3 * dx) & (pos[:, 0] < 1 - 3 * dx) & (pos[:, 1] > 3 * dx)
                      & (pos[:, 1] < H - 3 * dx)).sum())
    assert scalars["pressure_L1_interior"].value == pytest.approx(0.03 / n_interior, rel=1e-6)
    np.testing.assert_allclose(series["pressure_Linf_interior"].values, [0.0, 0.03], atol=1e-12)


def test_jet_impact_counts_crossings_and_scales_the_peak_by_the_water_hammer_pressure():
    cfg = load_config(CONFIGS / "jet_impact.yaml")  # U = 18 m/s
    dx = 0.00075
    y = np.array([[3.0, 5.0, 6.0], [0.4, -0.2, 6.0], [0.6, 1.0, -0.1]]) * dx
    pos = np.zeros((3, 3, 2))
    pos[..., 1] = y
    pressure = np.array([[0.0, 0.0, 0.0], [1.0e6, 2.0e6, 9.0e9], [3.24e6, 0.0, 0.0]])
    scalars, _, _ = compute_metrics(frames([0, 1e-4, 2e-4], pos, pressure=pressure, dx=dx), cfg)
    assert scalars["crossings"].value == 2
    assert scalars["closest_approach"].value == pytest.approx(-0.2)
    # 9e9 Pa is 6 dx above the face: not near the wall; the peak near it is 3.24 MPa = ρ0 c0 U
    assert scalars["peak_pressure_ratio"].value == pytest.approx(1.0)


def cavity_frames(fill, total_mass, inflow):
    t = np.arange(len(fill), dtype=float) * 1e-3
    ds = frames(t, np.zeros((len(fill), 1, 2)))
    ds["fill_fraction_mould"] = ("time", np.asarray(fill, float))
    ds["penetration_mould"] = ("time", np.array([0, 2, 1, 0][: len(fill)]))
    ds["total_mass"] = ("time", np.asarray(total_mass, float))
    ds["inflow_mass_gate"] = ("time", np.asarray(inflow, float))
    return ds


def test_cavity_fill_time_is_interpolated_and_the_mass_balance_can_fail():
    cfg = load_config(CONFIGS / "annular_cavity.yaml")
    ds = cavity_frames([0.0, 0.5, 0.98, 1.0], [1.0, 2.0, 3.0, 4.0], [0.0, 1.0, 2.0, 3.0])
    scalars, _, problems = compute_metrics(ds, cfg)
    assert problems == {}
    assert scalars["fill_time_mould"].value == pytest.approx(2.5e-3)
    assert scalars["penetration_mould"].value == 2
    assert scalars["mass_imbalance"].value == 0.0
    # 0.4 of mass missing at the third frame (a leak), over M0 + inflow at the end = 4
    leaky = cavity_frames([0.0, 0.5, 0.98, 1.0], [1.0, 2.0, 2.6, 3.9], [0.0, 1.0, 2.0, 3.0])
    scalars, _, _ = compute_metrics(leaky, cfg)
    assert scalars["mass_imbalance"].value == pytest.approx(0.1)
    never = cavity_frames([0.0, 0.5, 0.9, 0.95], [1.0] * 4, [0.0] * 4)
    assert math.isnan(compute_metrics(never, cfg)[0]["fill_time_mould"].value)


def test_a_metric_that_does_not_apply_is_reported_not_fatal():
    cfg = load_config(CONFIGS / "hydrostatic_tank.yaml")
    ds = frames([0.0], np.zeros((1, 1, 2)))
    scalars, _, problems = compute_metrics(ds, cfg, [{"kind": "dam_break_front"}, {"kind": "mass_balance"}])
    assert scalars == {}
    assert "dam_break_2d or dam_break_3d" in problems["dam_break_front"]
    assert "inlet" in problems["mass_balance"]


def test_metric_specs_are_validated():
    with pytest.raises(ConfigError, match="allowed kinds"):
        metric_components([{"kind": "front"}])
    with pytest.raises(ConfigError, match=r"metrics\[0\] \(cavity_filling\): body"):
        metric_components([{"kind": "cavity_filling"}])


@pytest.mark.parametrize("config, kinds", [
    ("dam_break.yaml", ["dam_break_front", "dam_break_height"]),
    ("dam_break_3d.yaml", ["dam_break_front", "dam_break_height"]),
    ("hydrostatic_tank.yaml", ["hydrostatic_pressure"]),
    ("hydrostatic_tank_3d.yaml", ["hydrostatic_pressure"]),
    ("jet_impact.yaml", ["jet_impact"]),
    ("annular_cavity.yaml", ["cavity_filling", "mass_balance"]),
    ("die_cavity.yaml", ["cavity_filling", "mass_balance"]),
])
def test_every_shipped_case_declares_its_metrics(config, kinds):
    cfg = load_config(CONFIGS / config)
    assert [m["kind"] for m in cfg.case.metrics()] == kinds
    metric_components(cfg.case.metrics())


def test_every_builtin_metric_kind_has_a_test_here():
    from sphkit.analysis.case_metrics import METRICS

    tested = {"dam_break_front", "dam_break_height", "hydrostatic_pressure", "jet_impact", "cavity_filling",
              "mass_balance"}
    assert {cls.kind_name() for cls in METRICS} == tested
