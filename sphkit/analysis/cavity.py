"""Metrics of the annular-cavity filling (a ring centre c, outer radius R, core radius r, fed
from below): the fill of its left and right halves, the fronts of the two streams along the
outer wall, where they meet, and when the core is first wetted at its bottom and at its top.

Angles θ are measured from the upward vertical through the centre, positive clockwise
(θ = atan2(x − c_x, y − c_y): 0 at the top, +90° on the right, ±180° at the bottom, where the
gate is). Every function takes an :func:`sphkit.open_run` Dataset (or any xarray Dataset of
a run) and lengths in metres.
"""

from __future__ import annotations

import math

import numpy as np

from sphkit.particles import FLUID


def _fluid_frames(ds):
    """(times [s], positions (t, n, 2), fluid mask (t, n), volume m/ρ (t, n))."""
    st = ds.state.values
    pos = ds.position.values
    vol = ds.mass.values[None, :] / ds.density.values
    return ds.time.values, pos, st == FLUID, vol


def half_fill(ds, centre, R: float, r: float) -> np.ndarray:
    """(t, 2) fill fractions of the ring's left (x < c_x) and right half: Σ m/ρ of the fluid
    in each half of the ring r < |x − c| < R, over the half ring's area."""
    t, pos, fl, vol = _fluid_frames(ds)
    rel = pos - np.asarray(centre)[None, None, :]
    rad = np.hypot(rel[..., 0], rel[..., 1])
    ring = fl & (rad > r) & (rad < R)
    half = 0.5 * math.pi * (R * R - r * r)
    left = (vol * (ring & (rel[..., 0] < 0))).sum(1) / half
    right = (vol * (ring & (rel[..., 0] > 0))).sum(1) / half
    return np.stack([left, right], axis=1)


def angles(ds, centre) -> tuple[np.ndarray, np.ndarray]:
    """(θ [rad] (t, n), distance from the centre [m] (t, n)) of every particle."""
    rel = ds.position.values - np.asarray(centre)[None, None, :]
    return np.arctan2(rel[..., 0], rel[..., 1]), np.hypot(rel[..., 0], rel[..., 1])


def outer_wall_fronts(ds, centre, R: float, band: float) -> np.ndarray:
    """(t, 2) angles [rad] of the leading fluid on the outer wall (within ``band`` of R): the
    left stream's largest θ < 0 and the right stream's smallest θ > 0 (nan while a stream has
    no fluid on the wall). The streams rise from θ = ±180° towards 0."""
    t, pos, fl, _ = _fluid_frames(ds)
    th, rad = angles(ds, centre)
    on = fl & (rad > R - band) & (rad < R + band)
    left = np.where(on & (th < 0), th, -np.inf).max(1)
    right = np.where(on & (th > 0), th, np.inf).min(1)
    return np.stack([np.where(np.isfinite(left), left, np.nan), np.where(np.isfinite(right), right, np.nan)], axis=1)


def meeting(ds, centre, R: float, band: float, gap: float) -> tuple[float, float]:
    """(time [s], angle [rad]) of the first frame at which the two streams' fronts on the outer
    wall are within the arc ``gap`` [m] of each other (their mean angle), or (nan, nan)."""
    fronts = outer_wall_fronts(ds, centre, R, band)
    t = ds.time.values
    closed = (fronts[:, 1] - fronts[:, 0]) * R <= gap
    if not closed.any():
        return math.nan, math.nan
    f = int(np.argmax(closed))
    return float(t[f]), float(0.5 * (fronts[f, 0] + fronts[f, 1]))


def first_wetting(ds, centre, r: float, band: float, sector: tuple[float, float]) -> float:
    """Time [s] of the first frame with fluid within ``band`` of the core (radius r) at an
    angle θ in ``sector`` = (θ_lo, θ_hi) [rad]; nan if never."""
    t, pos, fl, _ = _fluid_frames(ds)
    th, rad = angles(ds, centre)
    wet = (fl & (rad < r + band) & (th >= sector[0]) & (th <= sector[1])).any(1)
    return float(t[np.argmax(wet)]) if wet.any() else math.nan


def first_reach(ds, centre, R: float, band: float, upper: bool = True) -> float:
    """Time [s] of the first frame with fluid on the outer wall (within ``band`` of R) in its
    upper half (y > c_y; the lower half with ``upper`` False); nan if never."""
    t, pos, fl, _ = _fluid_frames(ds)
    th, rad = angles(ds, centre)
    sel = fl & (rad > R - band)
    sel &= (np.abs(th) < 0.5 * math.pi) if upper else (np.abs(th) > 0.5 * math.pi)
    hit = sel.any(1)
    return float(t[np.argmax(hit)]) if hit.any() else math.nan
