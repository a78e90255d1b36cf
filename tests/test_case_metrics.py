"""Metric components on hand-made frames with known answers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from sphkit.analysis.case_metrics import compute_metrics, metric_components
from sphkit.analysis.references import koshizuka_oka_front, martin_moyce_front, martin_moyce_height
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
    ("taylor_green.yaml", ["taylor_green"]),
    ("poiseuille.yaml", ["poiseuille"]),
])
def test_every_shipped_case_declares_its_metrics(config, kinds):
    cfg = load_config(CONFIGS / config)
    assert [m["kind"] for m in cfg.case.metrics()] == kinds
    metric_components(cfg.case.metrics())


def test_every_builtin_metric_kind_has_a_test_here():
    from sphkit.analysis.case_metrics import METRICS

    tested = {"dam_break_front", "dam_break_height", "hydrostatic_pressure", "jet_impact", "cavity_filling",
              "mass_balance", "taylor_green", "poiseuille"}
    assert {cls.kind_name() for cls in METRICS} == tested


def test_front_error_against_koshizuka_oka_and_the_floor_band():
    cfg = load_config(CONFIGS / "dam_break.yaml")  # a = 1 m, dx = 0.02 m
    ko = koshizuka_oka_front()
    t = ko[:, 0] / math.sqrt(2 * G)
    pos = np.zeros((t.size, 2, 2))
    pos[:, 0, 0], pos[:, 0, 1] = ko[:, 1] - 0.07, 0.01  # on the floor, 0.07 a behind the experiment
    pos[:, 1, 0], pos[:, 1, 1] = ko[:, 1] + 0.2, 0.08  # 0.2 a ahead, 4 dx up: outside the default band
    ds = frames(t, pos)
    scalars, series, _ = compute_metrics(ds, cfg, [{"kind": "dam_break_front"}])
    assert scalars["front_error_koshizuka_oka"].value == pytest.approx(0.07, rel=1e-9)
    assert scalars["front_error_koshizuka_oka"].error
    np.testing.assert_allclose(series["front"].values, ko[:, 1] - 0.07)
    wide, _, _ = compute_metrics(ds, cfg, [{"kind": "dam_break_front", "band_dx": 5.0}])
    assert wide["front_error_koshizuka_oka"].value == pytest.approx(0.2, rel=1e-9)


def test_front_error_of_a_3d_run_scales_by_the_column_width():
    cfg = load_config(CONFIGS / "dam_break_3d.yaml")  # a = 0.1 m (column 0.1 × 0.1 × 0.2 m), dx = 0.005 m
    a = 0.1
    ref = martin_moyce_front()
    ref = ref[ref[:, 1] < 4.0]  # the tank is 0.4 m = 4 a long
    t = ref[:, 0] / math.sqrt(2 * G / a)
    pos = np.zeros((t.size, 2, 3))
    pos[:, 0, 0], pos[:, 0, 1], pos[:, 0, 2] = a * (ref[:, 1] + 0.05), 0.05, 0.005  # z is the height
    pos[:, 1, 0], pos[:, 1, 1], pos[:, 1, 2] = a * (ref[:, 1] + 0.5), 0.005, 0.05  # y small, z 10 dx up
    scalars, series, problems = compute_metrics(frames(t, pos, dx=0.005), cfg, [{"kind": "dam_break_front"}])
    assert problems == {}
    assert scalars["front_error_martin_moyce"].value == pytest.approx(0.05, rel=1e-9)
    assert scalars["front_lead_martin_moyce"].value == pytest.approx(0.05, rel=1e-9)
    np.testing.assert_allclose(series["front"].values, ref[:, 1] + 0.05)


def test_column_height_of_a_3d_run_at_the_closed_wall():
    cfg = load_config(CONFIGS / "dam_break_3d.yaml")  # a = 0.1 m, dx = 0.005 m: wall band 2 dx = 0.01 m
    a, dx = 0.1, 0.005
    ref = martin_moyce_height()
    t = ref[:, 0] / math.sqrt(G / a)
    pos = np.zeros((t.size, 3, 3))
    pos[:, 0, 0], pos[:, 0, 2] = 1.5 * dx, 2 * a * (ref[:, 1] + 0.03)  # in the band, η 0.03 high
    pos[:, 1, 0], pos[:, 1, 2] = 2.5 * dx, 2 * a * (ref[:, 1] + 0.2)  # higher, outside the band
    pos[:, 2, 0], pos[:, 2, 1] = 0.5 * dx, 1.0  # y large: y is not the height in 3-D
    scalars, series, _ = compute_metrics(frames(t, pos, dx=dx), cfg, [{"kind": "dam_break_height"}])
    assert scalars["height_error_martin_moyce"].value == pytest.approx(0.03, rel=1e-9)
    np.testing.assert_allclose(series["column_height"].values, ref[:, 1] + 0.03)
    wide, _, _ = compute_metrics(frames(t, pos, dx=dx), cfg, [{"kind": "dam_break_height", "band_dx": 3.0}])
    assert wide["height_error_martin_moyce"].value == pytest.approx(0.2, rel=1e-9)


def test_hydrostatic_pressure_last_frame_figures_and_rho0_of_the_run():
    cfg = load_config(CONFIGS / "hydrostatic_tank.yaml")  # tank 1 m wide, depth 0.5 m, dx 0.02 m
    H, dx, rho0 = 0.5, 0.02, 998.0
    xs, ys = np.meshgrid(np.arange(dx / 2, 1.0, dx), np.arange(dx / 2, H, dx), indexing="ij")
    pos = np.stack([xs.ravel(), ys.ravel()], axis=1)
    p = rho0 * G * (H - pos[:, 1])  # exact for the run's ρ0 = 998 (attribute scale_rho0)
    near_wall = int(np.argmin(np.hypot(pos[:, 0] - 0.01, pos[:, 1] - 0.25)))
    bad = p.copy()
    bad[near_wall] -= 0.04 * rho0 * G * H  # below the surface margin, next to the wall
    top = pos[:, 1] > H - dx
    moved = pos.copy()
    moved[top, 1] -= 0.001  # the top row sank 1 mm
    vel = np.zeros((3,) + pos.shape)
    vel[1, 7] = (0.6, 0.8)  # 1 m/s at the middle frame only
    vel[2, 7] = (0.0, -0.002)
    ds = frames([0.0, 0.5, 1.0], np.stack([pos, pos, moved]), pressure=np.stack([p, p, bad]), dx=dx,
                scale_rho0=rho0)
    ds["velocity"] = (("time", "particle", "spatial"), vel)
    scalars, series, _ = compute_metrics(ds, cfg)
    assert scalars["pressure_Linf_interior"].value == pytest.approx(0.0, abs=1e-12)
    assert scalars["pressure_L1_interior"].value == pytest.approx(0.0, abs=1e-12)
    assert scalars["pressure_Linf_below_surface"].value == pytest.approx(0.04, rel=1e-9)
    assert scalars["max_speed_last"].value == pytest.approx(0.002, rel=1e-12)
    assert scalars["surface_drift"].value == pytest.approx(-0.001, rel=1e-9)
    np.testing.assert_allclose(series["pressure_Linf_interior"].values, 0.0, atol=1e-12)


def test_hydrostatic_pressure_of_a_3d_tank_leaves_out_the_far_side_wall():
    cfg = load_config(CONFIGS / "hydrostatic_tank_3d.yaml")  # tank 0.4 × 0.3 m, depth 0.4 m, dx 0.025 m
    H, dx, Ly = 0.4, 0.025, 0.3
    c = np.arange(dx / 2, 0.4, dx)
    xs, ys, zs = np.meshgrid(c, c[c < Ly], c[c < H], indexing="ij")
    pos = np.stack([xs.ravel(), ys.ravel(), zs.ravel()], axis=1)
    p = 1000.0 * G * (H - pos[:, 2])
    far_side = int(np.argmin(np.hypot(np.hypot(pos[:, 0] - 0.2, pos[:, 1] - (Ly - 1.5 * dx)), pos[:, 2] - 0.2)))
    mid = int(np.argmin(np.hypot(np.hypot(pos[:, 0] - 0.2, pos[:, 1] - 0.15), pos[:, 2] - 0.2)))
    disturbed = p.copy()
    disturbed[far_side] += 0.05 * 1000.0 * G * H  # 1.5 dx from the y = Ly wall: not interior
    disturbed[mid] += 0.01 * 1000.0 * G * H
    ds = frames([0.0, 1.0], np.stack([pos, pos]), pressure=np.stack([p, disturbed]), dx=dx)
    scalars, _, _ = compute_metrics(ds, cfg)
    assert scalars["pressure_Linf_interior"].value == pytest.approx(0.01, rel=1e-9)
    assert scalars["pressure_Linf_below_surface"].value == pytest.approx(0.05, rel=1e-9)


def test_jet_impact_series_and_a_particle_crossing_twice():
    cfg = load_config(CONFIGS / "jet_impact.yaml")  # U = 18 m/s; ρ0 c0 U = 3.24 MPa with c0 = 180 m/s
    dx = 0.00075
    y = np.array([[3.0, 5.0], [-0.5, 5.0], [-0.2, 1.2], [2.0, 4.0]]) * dx
    pos = np.zeros((4, 2, 2))
    pos[..., 1] = y
    pressure = np.array([[1e9, 1e9], [1.62e6, 0.0], [0.0, 6.48e6], [0.0, 0.0]])
    scalars, series, _ = compute_metrics(frames([0, 1e-4, 2e-4, 3e-4], pos, pressure=pressure, dx=dx), cfg)
    assert scalars["crossings"].value == 1  # one particle, seen below the face in two frames
    assert scalars["closest_approach"].value == pytest.approx(-0.5)
    assert scalars["peak_pressure_ratio"].value == pytest.approx(2.0)
    # frames 0 and 3: no fluid within 1.5 dx of the face: NaN (not −inf)
    np.testing.assert_allclose(series["near_wall_pressure"].values, [np.nan, 0.5, 2.0, np.nan])


def test_cavity_already_full_at_the_first_frame_and_a_missing_body():
    cfg = load_config(CONFIGS / "annular_cavity.yaml")
    ds = cavity_frames([0.995, 0.999, 1.0, 0.998], [1.0] * 4, [0.0] * 4)
    scalars, series, _ = compute_metrics(ds, cfg, [{"kind": "cavity_filling", "body": "mould"}])
    assert scalars["fill_time_mould"].value == 0.0
    assert scalars["final_fill_mould"].value == pytest.approx(0.998)
    np.testing.assert_allclose(series["penetration_mould"].values, [0, 2, 1, 0])
    late, _, _ = compute_metrics(ds, cfg, [{"kind": "cavity_filling", "body": "mould", "target": 1.0}])
    assert late["fill_time_mould"].value == pytest.approx(2e-3)
    _, _, problems = compute_metrics(ds, cfg, [{"kind": "cavity_filling", "body": "core"}])
    assert "fill_fraction_core" in problems["cavity_filling"]


def test_mass_balance_sums_every_inlet_and_counts_a_loss():
    cfg = load_config(CONFIGS / "annular_cavity.yaml")
    # M0 = 2; inflow through the two inlets 0 + 0, 1 + 0.5, 2 + 1, 3 + 1; the fluid mass in play
    # follows it until the last frame, where 1 is missing (e.g. lost over the domain's bounds)
    ds = cavity_frames([0.0, 0.5, 0.98, 1.0], [2.0, 3.5, 5.0, 5.0], [0.0, 1.0, 2.0, 3.0])
    ds["inflow_mass_side"] = ("time", np.array([0.0, 0.5, 1.0, 1.0]))
    scalars, series, _ = compute_metrics(ds, cfg, [{"kind": "mass_balance"}])
    # |M − M0 − inflow| = 0, 0, 0, 1 over M0 + inflow at the end = 2 + 4
    assert scalars["mass_imbalance"].value == pytest.approx(1.0 / 6.0)
    np.testing.assert_allclose(series["mass_imbalance"].values, [0.0, 0.0, 0.0, 1.0 / 6.0], atol=1e-15)


def test_front_error_spans_the_frames_with_a_front_ends_included():
    cfg = load_config(CONFIGS / "dam_break.yaml")  # a = 1 m, dx = 0.02 m
    ref = martin_moyce_front()
    T = np.array([0.5, 0.9, 1.3, 1.98])  # the last frame falls on a reference time (1.98)
    t = T / math.sqrt(2 * G)
    assert t[-1] * math.sqrt(2 * G) == 1.98
    pos = np.zeros((4, 1, 2))
    pos[:, 0, 0] = [1.2, 1.5, 1.8, 2.6]
    pos[0, 0, 1] = 0.5  # frame 0: nobody on the floor, so the run's front starts at T = 0.9
    scalars, series, _ = compute_metrics(frames(t, pos), cfg, [{"kind": "dam_break_front"}])
    assert np.isnan(series["front"].values[0])
    # reference points at 0.9 ≤ T ≤ 1.98: T = 1.19, 1.43, 1.63, 1.83, 1.98
    used = ref[(ref[:, 0] >= 0.9) & (ref[:, 0] <= 1.98)]
    assert used[:, 0].tolist() == [1.19, 1.43, 1.63, 1.83, 1.98]
    diff = np.interp(used[:, 0], T[1:], pos[1:, 0, 0]) - used[:, 1]
    assert scalars["front_error_martin_moyce"].value == pytest.approx(np.sqrt(np.mean(diff**2)), rel=1e-12)
    assert scalars["front_lead_martin_moyce"].value == pytest.approx(diff.mean(), rel=1e-12)


def test_taylor_green_metric_fits_the_decay_and_compares_velocities():
    """Frames of the exact field, with a kinetic energy decaying 5 % faster than e^{2bt} and
    the last frame's velocity off by 0.02 U e^{bt} along x."""
    cfg = load_config(CONFIGS / "taylor_green.yaml", ["case.dx=0.1"])
    case, nu = cfg.case, cfg.viscosity.nu
    g = (np.arange(10) + 0.5) * 0.1
    x = np.stack(np.meshgrid(g, g, indexing="ij")).reshape(2, -1)
    t = np.array([0.0, 0.5, 1.0])
    ds = frames(t, np.stack([x.T] * 3))
    vel = np.stack([case.exact_velocity(x, tk, nu).T for tk in t])
    vel[-1, :, 0] += 0.02 * np.exp(case.decay_rate(nu) * t[-1])
    ke = 250.0 * np.exp(1.05 * 2 * case.decay_rate(nu) * t)
    ds = ds.assign(velocity=(("time", "particle", "spatial"), vel), kinetic_energy=("time", ke))
    scalars, series, _ = compute_metrics(ds, cfg, [{"kind": "taylor_green"}])
    assert scalars["decay_rate_error"].value == pytest.approx(0.05, rel=1e-9)
    assert scalars["velocity_L2"].value == pytest.approx(0.02, rel=1e-9)
    assert series["velocity_L2"].values[0] < 1e-14


def test_poiseuille_metric_against_the_series():
    cfg = load_config(CONFIGS / "poiseuille.yaml")
    case, nu = cfg.case, cfg.viscosity.nu
    y = (np.arange(40) + 0.5) * case.dx
    pos = np.stack([np.full(40, 1e-4), y], axis=1)
    t = np.array([0.1, 0.2])
    ds = frames(t, np.stack([pos, pos]))
    scale = case.force * case.width ** 2 / (8 * nu)
    vel = np.zeros((2, 40, 2))
    vel[:, :, 0] = [case.exact_velocity(y, tk, nu) for tk in t]
    vel[1, :, 0] += 0.01 * scale
    ds = ds.assign(velocity=(("time", "particle", "spatial"), vel))
    scalars, series, _ = compute_metrics(ds, cfg, [{"kind": "poiseuille"}])
    assert scalars["velocity_rms"].value == pytest.approx(0.01, rel=1e-9)
    assert scalars["velocity_max"].value == pytest.approx(0.01, rel=1e-9)
    assert series["velocity_rms"].values[0] < 1e-12
