"""Metrics of sphkit.analysis.metrics on hand-made frames: containment, the surge front and
the hydrostatic errors, in 2-D and 3-D."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from sphkit.analysis.metrics import (decay_rate, front_position, hydrostatic_errors, impact_sensor_summary,
                                     interp_reference, window_means,
                                     particles_inside_walls, particles_over_walls, poiseuille_velocity_error,
                                     taylor_green_velocity_error)
from sphkit.particles import DUMMY, FLUID


def _frame(points, tags):
    pos = np.asarray(points, dtype=float)[None]  # (time, particle, spatial)
    return xr.Dataset({"position": (("time", "particle", "spatial"), pos),
                       "tag": (("particle",), np.asarray(tags, dtype=np.int8))})


def test_inside_walls_counts_fluid_in_the_walls_not_over_them():
    pts = [(1.0, 1.0),    # in the tank
           (-0.01, 1.0),  # in the left wall
           (4.01, 2.9),   # in the right wall, below its top (3 m)
           (2.0, -0.01),  # in the floor
           (4.01, 3.5),   # over the right wall's top: overtopped, not in a wall
           (-0.5, 5.0),   # over the left wall's top
           (4.01, 1.0)]   # a wall particle in the wall: not fluid
    pts.insert(6, (2.0, 3.5))  # above the wall tops but inside the tank's footprint: neither
    tags = [FLUID] * 7 + [DUMMY]
    ds = _frame(pts, tags)
    assert particles_inside_walls(ds, 0, 4.0, 3.0) == 3
    assert particles_over_walls(ds, 0, 4.0, 3.0) == 2
    # walls of unlimited height: both overtopped particles count as inside
    assert particles_inside_walls(ds, 0, 4.0) == 5


def test_wall_counts_use_the_given_frame_and_need_a_2d_run():
    inside, over = [(1.0, 1.0), (2.0, 0.5)], [(-0.01, 1.0), (4.5, 3.5)]
    pos = np.array([inside, over])  # frame 0 all in the tank; frame 1: one in a wall, one over it
    ds = xr.Dataset({"position": (("time", "particle", "spatial"), pos),
                     "tag": (("particle",), np.array([FLUID, FLUID], np.int8))})
    assert [particles_inside_walls(ds, k, 4.0, 3.0) for k in (0, 1, -1)] == [0, 1, 1]
    assert [particles_over_walls(ds, k, 4.0, 3.0) for k in (0, 1, -1)] == [0, 1, 1]
    # in 3-D the height is z, not y: the 2-D rule would count wrongly, so it refuses
    ds3 = _frame([(1.0, -0.5, 1.0)], [FLUID])
    with pytest.raises(ValueError, match="2-D"):
        particles_inside_walls(ds3, 0, 4.0)
    with pytest.raises(ValueError, match="2-D"):
        particles_over_walls(ds3, 0, 4.0, 3.0)


def _run_ds(frames_pos, tags, pressure=None, velocity=None, lost=None, dx=0.01):
    """A Dataset shaped like an open_run file: position (time, particle, spatial)."""
    pos = np.asarray(frames_pos, dtype=float)
    nt, n, _ = pos.shape
    data = {"position": (("time", "particle", "spatial"), pos),
            "velocity": (("time", "particle", "spatial"), np.zeros_like(pos) if velocity is None
                         else np.asarray(velocity, dtype=float)),
            "pressure": (("time", "particle"), np.zeros((nt, n)) if pressure is None
                         else np.asarray(pressure, dtype=float)),
            "lost": (("time", "particle"), np.zeros((nt, n), np.int8) if lost is None
                     else np.asarray(lost, dtype=np.int8)),
            "tag": (("particle",), np.asarray(tags, dtype=np.int8))}
    return xr.Dataset(data, attrs={"scale_dx": dx})


def test_front_position_2d_uses_y_as_height():
    # frame 0: floor particles at x = 0.1, 0.3; one at x = 0.5 above the band (y = 0.04 > 3 dx)
    pts = [[(0.1, 0.005), (0.3, 0.025), (0.5, 0.04), (0.9, 0.0)]]
    ds = _run_ds(pts, [FLUID, FLUID, FLUID, DUMMY])
    np.testing.assert_array_equal(front_position(ds), [0.3])
    np.testing.assert_array_equal(front_position(ds, band=0.05), [0.5])
    with pytest.raises(ValueError, match="3-D"):
        front_position(ds, y_band=(0.0, 1.0))


def test_front_position_3d_uses_z_as_height_and_y_band():
    # (x, y, z): the height is z; y = 0.2 is off-centre, z = 0.04 is above the 3 dx band
    pts = [[(0.10, 0.05, 0.005), (0.20, 0.05, 0.025), (0.40, 0.20, 0.005), (0.50, 0.05, 0.04),
            (0.70, 0.05, 0.005)]]
    lost = [[0, 0, 0, 0, 1]]  # the farthest floor particle is lost: ignored
    ds = _run_ds(pts, [FLUID] * 5, lost=lost)
    np.testing.assert_array_equal(front_position(ds), [0.40])
    np.testing.assert_array_equal(front_position(ds, y_band=(0.03, 0.07)), [0.20])
    # nobody in the band: −inf
    assert front_position(ds, y_band=(0.5, 0.6))[0] == -np.inf


def test_hydrostatic_errors_3d_height_is_z_and_breadth_margin():
    dx, H, g, rho0 = 0.01, 0.2, 9.81, 1000.0
    # a column of particles at mid-tank, x = y = 0.1 (tank 0.2 × 0.2), z every dx
    z = (np.arange(20) + 0.5) * dx
    pts = np.stack([np.full_like(z, 0.1), np.full_like(z, 0.1), z], axis=1)
    # one more particle near the y = 0 wall (y = 0.015 < 3 dx), in the interior otherwise
    pts = np.vstack([pts, [0.1, 0.015, 0.1], [0.1, 0.185, 0.1]])
    p = rho0 * g * (H - pts[:, 2])
    p[-2] += 0.5 * rho0 * g * H  # error 0.5 at the y = 0 wall: outside the interior
    p[-1] += 0.25 * rho0 * g * H  # error 0.25 at y = 0.185 < 0.2 − 3 dx: outside with tank_breadth
    p[10] += 0.01 * rho0 * g * H  # error 0.01 at z = 0.105, mid-column: interior
    ds = _run_ds([pts, pts], [FLUID] * len(pts), pressure=[p, p], dx=dx)
    e = hydrostatic_errors(ds, -1, depth=H, gravity=g, tank_width=0.2, tank_breadth=0.2)
    # interior: 3 dx < z < H − 3 dx at x = y = 0.1 → z = 0.035 … 0.165 (14 particles)
    assert e["n_interior"] == 14
    assert e["Linf_interior"] == pytest.approx(0.01, rel=1e-9)
    assert e["Linf_below_surface"] == pytest.approx(0.5, rel=1e-9)
    without_breadth = hydrostatic_errors(ds, -1, depth=H, gravity=g, tank_width=0.2)
    assert without_breadth["n_interior"] == 15
    assert without_breadth["Linf_interior"] == pytest.approx(0.25, rel=1e-9)
    assert e["surface_drift"] == 0.0


def test_hydrostatic_errors_2d_unchanged_by_3d_extension():
    dx, H, g, rho0 = 0.01, 0.2, 9.81, 1000.0
    y = (np.arange(20) + 0.5) * dx
    pts = np.stack([np.full_like(y, 0.1), y], axis=1)
    pts = np.vstack([pts, [0.015, 0.1]])  # near the x = 0 wall
    p = rho0 * g * (H - pts[:, 1])
    p[-1] += 0.5 * rho0 * g * H
    p[10] += 0.01 * rho0 * g * H
    vel = np.zeros_like(pts)
    vel[3] = (0.003, 0.004)
    moved = pts.copy()
    moved[19, 1] += 0.002  # the top particle (y = 0.195) rose by 2 mm
    ds = _run_ds([pts, moved], [FLUID] * len(pts), pressure=[p, p], velocity=[vel, vel], dx=dx)
    e = hydrostatic_errors(ds, -1, depth=H, gravity=g, tank_width=0.2)
    assert e["n_interior"] == 14
    assert e["Linf_interior"] == pytest.approx(0.01, rel=1e-6)
    assert e["Linf_below_surface"] == pytest.approx(0.5, rel=1e-9)
    assert e["max_speed"] == pytest.approx(0.005)
    assert e["surface_drift"] == pytest.approx(0.002)
    with pytest.raises(ValueError, match="3-D"):
        hydrostatic_errors(ds, -1, depth=H, tank_breadth=0.2)


def test_front_position_of_a_column_lattice_per_frame():
    dx = 0.02
    # the dam-break column L × 2L (L = 1 m) on a lattice with particle centres at (i + ½) dx
    xs, ys = np.meshgrid((np.arange(50) + 0.5) * dx, (np.arange(100) + 0.5) * dx, indexing="ij")
    col = np.stack([xs.ravel(), ys.ravel()], axis=1)
    # the last three particles: fluid far ahead but 0.5 m up; a wall particle on the floor;
    # fluid on the floor inside the column's footprint at frame 0, far ahead and lost at frame 1
    f0 = np.vstack([col, [(3.0, 0.5), (3.5, 0.01), (0.5, 0.01)]])
    f1 = np.vstack([col, [(3.0, 0.5), (3.5, 0.01), (2.5, 0.01)]])
    f1[0] = (1.37, 0.015)  # the surge front at frame 1
    f2 = f1.copy()
    f2[:, 1] += 1.0  # frame 2: every particle lifted 1 m: nobody on the floor
    n = len(f0)
    lost = np.zeros((3, n), np.int8)
    lost[1:, -1] = 1
    ds = _run_ds([f0, f1, f2], [FLUID] * (n - 2) + [DUMMY, FLUID], lost=lost, dx=dx)
    # frame 0: the last lattice column's centre 1 − dx/2; frame 1: the moved particle; frame 2: none
    np.testing.assert_array_equal(front_position(ds), [1.0 - dx / 2, 1.37, -np.inf])
    # a 0.6 m band takes in the fluid particle at x = 3 m, y = 0.5 m
    np.testing.assert_array_equal(front_position(ds, band=0.6), [3.0, 3.0, -np.inf])


def test_interp_reference_is_linear_inside_and_nan_outside():
    T_ref, Z_ref = np.array([0.0, 1.0, 2.0]), np.array([1.0, 2.0, 4.0])
    out = interp_reference(T_ref, Z_ref, np.array([-0.5, 0.0, 0.5, 1.5, 2.0, 2.5]))
    np.testing.assert_allclose(out, [np.nan, 1.0, 1.5, 3.0, 4.0, np.nan])


def _tank_lattice(dx, width, depth):
    """Fluid particle centres ((i + ½) dx, (j + ½) dx) filling width × depth; (pos, column i, row j)."""
    i, j = np.meshgrid(np.arange(round(width / dx)), np.arange(round(depth / dx)), indexing="ij")
    i, j = i.ravel(), j.ravel()
    return np.stack([(i + 0.5) * dx, (j + 0.5) * dx], axis=1), i, j


def test_hydrostatic_errors_of_a_lattice_with_a_known_perturbation():
    # 20 × 10 lattice, dx = 0.05 m, in a 1 m wide tank of depth 0.5 m; ρ0 and g not the defaults
    dx, W, H, g, rho0 = 0.05, 1.0, 0.5, 9.7, 998.0
    pos, i, j = _tank_lattice(dx, W, H)
    n = len(pos)
    scale = rho0 * g * H
    exact = rho0 * g * (H - pos[:, 1])
    # margin 3 dx = 0.15 m: interior columns 3…16 (x = 0.175 … 0.825) and rows 3…6
    # (y = 0.175 … 0.325) = 14 × 4 = 56 particles; "below surface": rows 0…6, 140 particles
    interior = (i >= 3) & (i <= 16) & (j >= 3) & (j <= 6)
    err = np.zeros(n)
    err[interior] = np.where((i + j)[interior] % 2 == 0, 0.02, -0.01)  # 28 of each
    near_wall = (i == 0) & (j == 3)
    err[near_wall] = -0.03  # below the surface margin, but within 3 dx of the x = 0 wall
    err[(i == 10) & (j == 8)] = 0.5  # within 3 dx of the free surface: in no figure
    # a wall particle with a large pressure error and speed: not fluid
    pos_all = np.vstack([pos, [(-0.025, 0.1)]])
    p1 = np.append(exact + err * scale, 1e6)
    p0 = np.append(exact, 1e6)
    vel0 = np.zeros((n + 1, 2))
    vel0[-1] = (1.0, 0.0)
    vel1 = vel0.copy()
    vel1[5] = (3e-4, -4e-4)  # 5e-4 m/s
    # the top row (j = 9) rises by 4 mm in even columns and 2 mm in odd ones (mean 3 mm); a
    # particle of the row below rises by 4 cm into the top row's band, but only the initial
    # top row counts
    moved = pos_all.copy()
    top = np.append(j == 9, False)
    moved[top, 1] += np.where(np.append(i, 0)[top] % 2 == 0, 0.004, 0.002)
    moved[np.flatnonzero(np.append(j == 8, False))[0], 1] += 0.04
    # only the perturbed pressure enters frame 1 (the moved particles are all above the margin)
    ds = _run_ds([pos_all, moved], [FLUID] * n + [DUMMY], pressure=[p0, p1], velocity=[vel0, vel1], dx=dx)
    e = hydrostatic_errors(ds, 1, depth=H, gravity=g, rho0=rho0, tank_width=W)
    assert e["n_interior"] == 56
    assert e["L1_interior"] == pytest.approx((28 * 0.02 + 28 * 0.01) / 56, rel=1e-9)  # 0.015
    assert e["Linf_interior"] == pytest.approx(0.02, rel=1e-9)
    assert e["L1_below_surface"] == pytest.approx((28 * 0.02 + 28 * 0.01 + 0.03) / 140, rel=1e-9)
    assert e["Linf_below_surface"] == pytest.approx(0.03, rel=1e-9)
    assert e["max_speed"] == pytest.approx(5e-4, rel=1e-12)
    assert e["surface_drift"] == pytest.approx(0.003, rel=1e-9)
    assert hydrostatic_errors(ds, -1, depth=H, gravity=g, rho0=rho0, tank_width=W) == e
    # frame 0 is the exact hydrostatic state at rest
    e0 = hydrostatic_errors(ds, 0, depth=H, gravity=g, rho0=rho0, tank_width=W)
    assert max(e0[k] for k in ("L1_interior", "Linf_interior", "L1_below_surface", "Linf_below_surface")) < 1e-12
    assert e0["max_speed"] == 0.0 and e0["surface_drift"] == 0.0
    # the same pressures judged with the default ρ0 = 1000 and g = 9.81: off by (1 − y/H)(1 − ρ0 g /
    # (1000 · 9.81)), largest in the bottom row (y = dx/2)
    wrong = hydrostatic_errors(ds, 0, depth=H, tank_width=W)
    assert wrong["Linf_below_surface"] == pytest.approx((1 - 0.5 * dx / H) * (1 - rho0 * g / (1000.0 * 9.81)),
                                                        rel=1e-9)
    # without tank_width the columns near the x = 1 m wall (17…19) join the interior: 68
    assert hydrostatic_errors(ds, 1, depth=H, gravity=g, rho0=rho0)["n_interior"] == 68
    # a lower pressure counts as much as a higher one, and a sinking surface is a negative drift
    sunk = pos_all.copy()
    sunk[top, 1] -= 0.001
    flipped = _run_ds([pos_all, sunk], [FLUID] * n + [DUMMY], pressure=[p0, np.append(exact - err * scale, 1e6)],
                      dx=dx)
    f = hydrostatic_errors(flipped, 1, depth=H, gravity=g, rho0=rho0, tank_width=W)
    assert f["L1_interior"] == pytest.approx(e["L1_interior"], rel=1e-9)
    assert f["Linf_below_surface"] == pytest.approx(0.03, rel=1e-9)
    assert f["surface_drift"] == pytest.approx(-0.001, rel=1e-9)


def test_decay_rate_fits_the_exponent_and_skips_bad_samples():
    t = np.linspace(0.0, 2.0, 9)
    e = 3.0 * np.exp(-1.25 * t)
    assert decay_rate(t, e) == pytest.approx(-1.25, rel=1e-12)
    e_bad = e.copy()
    e_bad[[2, 5]] = [np.nan, 0.0]
    assert decay_rate(t, e_bad) == pytest.approx(-1.25, rel=1e-12)
    assert np.isnan(decay_rate(t[:1], e[:1]))


def test_taylor_green_velocity_error_against_the_exact_field():
    from sphkit.physics.cases import TaylorGreen2D

    case = TaylorGreen2D(dx=0.1)
    nu, t = 0.01, 0.5
    g = (np.arange(10) + 0.5) * 0.1
    x = np.stack(np.meshgrid(g, g, indexing="ij")).reshape(2, -1)
    exact = case.exact_velocity(x, t, nu)
    amplitude = np.exp(case.decay_rate(nu) * t)
    # frame 0: the exact field; frame 1: the exact field plus a uniform 0.03·amplitude along x
    vel = np.stack([exact.T, (exact + [[0.03 * amplitude], [0.0]]).T])
    ds = _run_ds(np.stack([x.T, x.T]), np.full(100, FLUID), velocity=vel).assign_coords(time=[t, t])
    assert taylor_green_velocity_error(ds, 0, case, nu) < 1e-14
    assert taylor_green_velocity_error(ds, 1, case, nu) == pytest.approx(0.03, rel=1e-12)


def test_poiseuille_velocity_error_against_the_series():
    from sphkit.physics.cases import Poiseuille2D

    case = Poiseuille2D(dx=2.5e-5)
    nu, t = 1e-6, 0.1125
    y = (np.arange(40) + 0.5) * 2.5e-5
    pos = np.stack([np.full(40, 1e-4), y], axis=1)
    exact = np.stack([case.exact_velocity(y, t, nu), np.zeros(40)], axis=1)
    scale = case.force * case.width ** 2 / (8 * nu)
    bumped = exact.copy()
    bumped[7, 0] += 0.05 * scale
    ds = _run_ds(np.stack([pos, pos]), np.full(40, FLUID), velocity=np.stack([exact, bumped])).assign_coords(
        time=[t, t])
    rms, largest = poiseuille_velocity_error(ds, 0, case, nu)
    assert rms < 1e-12 and largest < 1e-12
    rms, largest = poiseuille_velocity_error(ds, 1, case, nu)
    assert largest == pytest.approx(0.05, rel=1e-9)
    assert rms == pytest.approx(0.05 / np.sqrt(40), rel=1e-9)
    # the series at t = 0 is the fluid at rest, and tends to the parabola
    np.testing.assert_allclose(case.exact_velocity(y, 0.0, nu), 0.0, atol=1e-6 * scale)
    np.testing.assert_allclose(case.exact_velocity(y, 50.0, nu), case.force * y * (1e-3 - y) / (2 * nu), rtol=1e-9)


def test_window_means_of_a_linear_signal_on_uneven_samples():
    # v = 2 + 3 t: the mean over [t, t + w] is v(t + w/2), whatever the sampling
    t = np.array([0.0, 0.1, 0.15, 0.4, 0.45, 0.9, 1.0])
    start, means = window_means(t, 2 + 3 * t, 0.3)
    np.testing.assert_allclose(start, t[t <= 0.7])
    np.testing.assert_allclose(means, 2 + 3 * (start + 0.15), rtol=1e-12)


def test_window_means_of_a_pulse_and_nan_samples():
    # a 1 ms pulse of height 10 sampled every 0.1 ms, then dry (NaN = 0): the largest 1 ms
    # mean is the pulse's height only for the window that covers it, a 2 ms window halves it
    t = np.arange(0, 0.01 + 1e-12, 1e-4)
    v = np.where((t >= 0.002) & (t <= 0.003 + 1e-12), 10.0, np.nan)
    _, m1 = window_means(t, v, 1e-3)
    _, m2 = window_means(t, v, 2e-3)
    assert m1.max() == pytest.approx(10.0, rel=1e-9)
    # the 2 ms window holds the pulse and its two 0.1 ms linear ramps: (10 + 1) × 1e-3 / 2e-3
    assert m2.max() == pytest.approx(5.5, rel=1e-9)
    assert np.isfinite(m1).all() and m1.min() == 0.0
    with pytest.raises(ValueError, match="width"):
        window_means(t, v, 0.0)


def test_impact_sensor_summary_on_a_made_record():
    # T = t / 0.5: dry until T = 1, a 1 ms peak of 8, a plateau of 1 from T = 2 with a 1 ms dip
    # to −0.5 at T = 4, in units of 100 Pa
    t = np.arange(0.0, 3.5, 1e-4)
    T = t / 0.5
    p = np.where(T < 2, 0.0, 1.0)
    p[(t >= 0.5) & (t < 0.501)] = 8.0
    p[(t >= 2.0) & (t < 2.001)] = -0.5
    p[T < 1] = np.nan
    s = impact_sensor_summary(t, 100.0 * p, pressure_scale=100.0, time_scale=0.5)
    assert s["first_wet"] == pytest.approx(1.0, abs=1e-3)
    assert s["peak"] == pytest.approx(8.0, rel=0.1)
    assert s["least"] == pytest.approx(-0.5, abs=0.15)
    assert s["least_any"] == pytest.approx(-0.5, abs=0.15)
    # the mean over T = 3…6 is the plateau less the dip's 1 ms of −1.5 in 1.5 s
    assert s["mean"] == pytest.approx(1.0 - 1.5e-3 / 1.5, abs=2e-4)
