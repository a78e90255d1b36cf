"""Metrics of a run (an :func:`sphkit.open_run` Dataset) used by validation and reports."""

from __future__ import annotations

import math

import numpy as np

from sphkit.particles import FLUID


def _fluid(ds):
    return ds.tag.values == FLUID


def front_position(ds, band: float | None = None,
                   y_band: tuple[float, float] | None = None) -> np.ndarray:
    """x [m] of the rightmost fluid particle on the floor, per frame.

    "On the floor": height (y in 2-D, z in 3-D: the last spatial axis) below ``band``
    (default 3 dx). In 3-D, ``y_band`` = (y_lo, y_hi) [m] keeps only particles with
    y_lo < y < y_hi (e.g. a band around mid-width of a channel); None = the whole breadth.
    Lost particles are ignored; a frame without any particle in the band gives −inf.
    """
    dx = float(ds.attrs["scale_dx"])
    band = 3.0 * dx if band is None else band
    fl = _fluid(ds)
    pos = ds.position.values[:, fl, :]
    dim = pos.shape[-1]
    lost = ds.lost.values[:, fl].astype(bool)
    sel = (pos[..., dim - 1] < band) & ~lost
    if y_band is not None:
        if dim != 3:
            raise ValueError(f"y_band needs a 3-D run (y is the vertical axis in {dim}-D)")
        sel &= (pos[..., 1] > y_band[0]) & (pos[..., 1] < y_band[1])
    x = np.where(sel, pos[..., 0], -np.inf)
    return x.max(axis=1)


def interp_reference(T_ref, Z_ref, T):
    """Linear interpolation of a reference curve at times T (NaN outside its range)."""
    return np.interp(T, T_ref, Z_ref, left=np.nan, right=np.nan)


def hydrostatic_errors(ds, frame: int, depth: float, gravity: float = 9.81, rho0: float = 1000.0,
                       margin_dx: float = 3.0, tank_width: float | None = None,
                       tank_breadth: float | None = None) -> dict:
    """Pressure error (p − ρ0 g (H − z)) / (ρ0 g H) over fluid particles of one frame, z the
    height (y in 2-D, z in 3-D: the last spatial axis).

    ``interior``: particles more than ``margin_dx``·dx from the free surface and from the walls
    (x = 0, x = tank_width, the floor; in 3-D also y = 0 and y = tank_breadth);
    ``below_surface``: every particle more than margin below the surface. Returns L1 and L∞ of
    both, the maximum speed [m s-1] and the surface drift [m] (the mean height of the top
    particle row relative to its initial height).
    """
    dx = float(ds.attrs["scale_dx"])
    fl = _fluid(ds)
    pos = ds.position.values[frame][fl]
    dim = pos.shape[1]
    if tank_breadth is not None and dim != 3:
        raise ValueError(f"tank_breadth needs a 3-D run (got {dim}-D)")
    p = ds.pressure.values[frame][fl]
    x, z = pos[:, 0], pos[:, dim - 1]
    err = (p - rho0 * gravity * (depth - z)) / (rho0 * gravity * depth)
    m = margin_dx * dx
    below = z < depth - m
    interior = below & (z > m) & (x > m)
    if tank_width is not None:
        interior &= x < tank_width - m
    if dim == 3:
        interior &= pos[:, 1] > m
        if tank_breadth is not None:
            interior &= pos[:, 1] < tank_breadth - m
    pos0 = ds.position.values[0][fl]
    top0 = pos0[:, dim - 1] > pos0[:, dim - 1].max() - 0.5 * dx
    drift = float(np.mean(pos[top0, dim - 1]) - np.mean(pos0[top0, dim - 1]))
    vel = ds.velocity.values[frame][fl]
    return {
        "L1_interior": float(np.abs(err[interior]).mean()),
        "Linf_interior": float(np.abs(err[interior]).max()),
        "L1_below_surface": float(np.abs(err[below]).mean()),
        "Linf_below_surface": float(np.abs(err[below]).max()),
        "max_speed": float(np.sqrt((vel**2).sum(axis=1)).max()),
        "surface_drift": drift,
        "n_interior": int(interior.sum()),
    }


def _fluid_positions_2d(ds, frame: int) -> np.ndarray:
    """Fluid positions of one frame of a 2-D run (y the height); ValueError for 3-D."""
    pos = ds.position.values[frame][_fluid(ds)]
    if pos.shape[1] != 2:
        raise ValueError(f"the wall counts need a 2-D run (y is horizontal in {pos.shape[1]}-D)")
    return pos


def particles_inside_walls(ds, frame: int, tank_width: float, tank_height: float = math.inf) -> int:
    """Number of fluid particles inside the wall region of a 2-D tank whose inner faces are
    x = 0, x = ``tank_width`` and y = 0 [m], with side walls up to ``tank_height`` [m]:
    y < 0, or x outside [0, tank_width] below the wall top. Fluid that went over the top of
    an open tank's walls is not inside a wall (see :func:`particles_over_walls`)."""
    pos = _fluid_positions_2d(ds, frame)
    beside = (pos[:, 0] < 0) | (pos[:, 0] > tank_width)
    return int(np.sum((pos[:, 1] < 0) | (beside & (pos[:, 1] < tank_height))))


def particles_over_walls(ds, frame: int, tank_width: float, tank_height: float) -> int:
    """Number of fluid particles outside the tank's footprint x ∈ [0, tank_width] at or above
    the wall top ``tank_height`` [m]: fluid that overtopped the walls of an open 2-D tank."""
    pos = _fluid_positions_2d(ds, frame)
    beside = (pos[:, 0] < 0) | (pos[:, 0] > tank_width)
    return int(np.sum(beside & (pos[:, 1] >= tank_height)))


def decay_rate(time: np.ndarray, energy: np.ndarray) -> float:
    """The least-squares exponential rate λ [s-1] of ``energy`` ≈ E0 e^{λt} over the samples
    at ``time`` [s] (a straight line through ln E); nan with fewer than two positive finite
    samples."""
    t, e = np.asarray(time, float), np.asarray(energy, float)
    ok = np.isfinite(t) & np.isfinite(e) & (e > 0)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(t[ok], np.log(e[ok]), 1)[0])


def taylor_green_velocity_error(ds, frame: int, case, nu: float) -> float:
    """RMS over fluid particles of |v − v_exact(x, t)| at ``frame`` of a run of the
    :class:`~sphkit.physics.cases.TaylorGreen2D` ``case`` with kinematic viscosity ``nu``
    [m² s-1], over the exact amplitude U e^{bt} [-]."""
    fl = _fluid(ds)
    t = float(ds.time.values[frame])
    x = ds.position.values[frame][fl].T
    v = ds.velocity.values[frame][fl].T
    exact = case.exact_velocity(x, t, nu)
    amplitude = case.speed * math.exp(case.decay_rate(nu) * t)
    return float(np.sqrt(((v - exact) ** 2).sum(axis=0).mean()) / amplitude)


def poiseuille_velocity_error(ds, frame: int, case, nu: float) -> tuple[float, float]:
    """(RMS, max) over fluid particles of |v_x − v_exact(y, t)| at ``frame`` of a run of the
    :class:`~sphkit.physics.cases.Poiseuille2D` ``case`` with kinematic viscosity ``nu``
    [m² s-1], over the steady centre speed F L²/(8ν) [-]."""
    fl = _fluid(ds)
    t = float(ds.time.values[frame])
    pos = ds.position.values[frame][fl]
    err = np.abs(ds.velocity.values[frame][fl][:, 0] - case.exact_velocity(pos[:, 1], t, nu))
    scale = case.force * case.width ** 2 / (8.0 * nu)
    return float(np.sqrt((err ** 2).mean()) / scale), float(err.max() / scale)


def window_means(time: np.ndarray, values: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Means of a sampled signal over the windows [t_k, t_k + ``width``] [s] that start at each
    sample time t_k and end inside the record: (t_k, mean) arrays. The signal is taken as
    piecewise linear between samples (trapezoidal integration), so the means do not depend on
    uneven sampling; NaN samples (a dry point probe) count as 0."""
    t = np.asarray(time, float)
    v = np.nan_to_num(np.asarray(values, float))
    if t.size < 2 or width <= 0:
        raise ValueError(f"window_means needs at least two samples and width > 0, got {t.size} "
                         f"samples and width = {width!r}")
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    start = t[t + width <= t[-1] * (1 + 1e-12)]
    end = start + width
    # the integral at an end time inside a sample interval: the trapezoid of the linear signal
    k = np.clip(np.searchsorted(t, end, side="right") - 1, 0, t.size - 2)
    s = (end - t[k]) / (t[k + 1] - t[k])
    v_end = v[k] + s * (v[k + 1] - v[k])
    at_end = integral[k] + 0.5 * (v[k] + v_end) * (end - t[k])
    at_start = integral[: start.size]
    return start, (at_end - at_start) / width


def _time_average(t: np.ndarray, v: np.ndarray) -> float:
    """Trapezoidal time-average of samples ``v`` at times ``t``; nan with fewer than two."""
    if t.size < 2:
        return math.nan
    return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)) / (t[-1] - t[0]))


def impact_sensor_summary(time: np.ndarray, pressure: np.ndarray, *, pressure_scale: float,
                          time_scale: float, quasi_static: tuple[float, float] = (3.0, 6.0),
                          width: float = 1e-3, wet: float = 0.05) -> dict[str, float]:
    """Figures of a wall sensor's pressure record in an impact (the dam-break impact of
    configs/dam_break_impact.yaml; Lobovský et al. 2014 report the same), in units of
    ``pressure_scale`` [Pa] (e.g. ρ0 g H) and of dimensionless time T = t / ``time_scale``
    [s] (e.g. √(H/g)):

    * ``first_wet``: the first T at which the sensor reads more than ``wet`` [-];
    * ``peak``: the largest mean over ``width`` [s] (a sensor's response time; 1 ms);
    * ``mean``: the time-average over T in ``quasi_static``;
    * ``least``: the least ``width``-mean whose window lies in ``quasi_static``;
    * ``least_any``: the least ``width``-mean of the whole record (tension after the impact).
    NaN samples count as 0."""
    t = np.asarray(time, float)
    p = np.nan_to_num(np.asarray(pressure, float)) / pressure_scale
    T = t / time_scale
    start, means = window_means(t, p, width)
    T0, T1 = quasi_static
    in_window = (T >= T0) & (T <= T1)
    win_means = means[(start / time_scale >= T0) & ((start + width) / time_scale <= T1)]
    wet_at = np.flatnonzero(p > wet)
    return {
        "first_wet": float(T[wet_at[0]]) if wet_at.size else math.nan,
        "peak": float(means.max()),
        "mean": _time_average(T[in_window], p[in_window]),
        "least": float(win_means.min()) if win_means.size else math.nan,
        "least_any": float(means.min()),
    }
