"""Metrics of sphkit.analysis.metrics on hand-made frames: containment, the surge front and
the hydrostatic errors, in 2-D and 3-D."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from sphkit.analysis.metrics import (front_position, hydrostatic_errors, particles_inside_walls,
                                     particles_over_walls)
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
    tags = [FLUID] * 6 + [DUMMY]
    ds = _frame(pts, tags)
    assert particles_inside_walls(ds, 0, 4.0, 3.0) == 3
    assert particles_over_walls(ds, 0, 4.0, 3.0) == 2
    # walls of unlimited height (the former rule): both overtopped particles count as inside
    assert particles_inside_walls(ds, 0, 4.0) == 5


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
