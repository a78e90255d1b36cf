"""Metric components: error figures of a finished (or stopped) run against its case's reference.

A case declares the metrics that apply to it (:meth:`sphkit.physics.cases.Case.metrics`, a
list of ``{kind: ...}`` mappings); ablation studies compute them from each variant's run file.
Metrics are components of the slot ``metric``, registered by ``sphkit_add_components`` exactly
as plugins register theirs, so a plugin adds a metric kind the same way.

Each metric's :meth:`Metric.compute` takes an :func:`sphkit.open_run` Dataset and the run's
validated config and returns :class:`MetricValues`: named scalars (those marked ``error`` are
errors against a reference, lower is better, and feed the speed-against-error plots) and named
per-frame series on the run's time axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from sphkit.config.base import Component
from sphkit.particles import FLUID
from sphkit.plugins import hookimpl


@dataclass
class Scalar:
    """One figure of a run: ``value`` in ``units``; ``error``: an error against a reference."""

    value: float
    units: str
    long_name: str
    error: bool = False


@dataclass
class Series:
    """A per-frame series (one value per frame of the run's ``time``)."""

    values: np.ndarray
    units: str
    long_name: str


@dataclass
class MetricValues:
    scalars: dict[str, Scalar] = field(default_factory=dict)
    series: dict[str, Series] = field(default_factory=dict)


class Metric(Component):
    """Base of the metric components (slot ``metric``)."""

    slot: ClassVar[str] = "metric"

    def compute(self, ds, config) -> MetricValues:
        """Figures of the run in ``ds`` (:func:`sphkit.open_run`) whose config is ``config``."""
        raise NotImplementedError


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def _against(T_run: np.ndarray, y_run: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """y_run − reference at the reference times inside the run's time range (the run's
    frames linearly interpolated); empty when the run does not reach the first reference time."""
    T_ref, y_ref = ref[:, 0], ref[:, 1]
    ok = np.isfinite(y_run)
    if ok.sum() < 2:
        return np.array([])
    inside = (T_ref >= T_run[ok][0]) & (T_ref <= T_run[ok][-1])
    return np.interp(T_ref[inside], T_run[ok], y_run[ok]) - y_ref[inside]


def _case_scale(config) -> tuple[float, float, float]:
    """(column width a [m], column height [m], g [m s-2]) of a dam-break case."""
    case = config.case
    if case.kind == "dam_break_2d":
        return float(case.column[0]), float(case.column[1]), float(case.gravity)
    if case.kind == "dam_break_3d":
        return float(case.column[0]), float(case.column[2]), float(case.gravity)
    raise ValueError(f"dam-break metrics need case.kind dam_break_2d or dam_break_3d, got {case.kind!r}")


class DamBreakFront(Metric):
    """Surge front Z = x_front / a against T = t √(2g/a) (a: the column's width) compared with
    Martin & Moyce (1952) Table 2 (n² = 2) and Koshizuka & Oka (1996): the RMS of
    Z_run − Z_ref over the reference points inside the run's time range, the run's front
    linearly interpolated between frames. x_front is the rightmost fluid particle within
    ``band_dx``·dx of the floor (:func:`sphkit.analysis.metrics.front_position`). Reference
    points beyond the tank's far wall (Z_ref ≥ tank width / a: the experiments' channels were
    longer) are left out, since the run's front stops there."""

    kind: Literal["dam_break_front"] = "dam_break_front"
    band_dx: float = Field(3.0, gt=0, description="height of the floor band the front is taken in [dx]")

    def compute(self, ds, config):
        from sphkit.analysis.metrics import front_position
        from sphkit.analysis.references import koshizuka_oka_front, martin_moyce_front

        a, _, g = _case_scale(config)
        dx = float(ds.attrs["scale_dx"])
        T = ds.time.values * math.sqrt(2 * g / a)
        x = front_position(ds, band=self.band_dx * dx)
        Z = np.where(np.isfinite(x), x / a, np.nan)
        far = float(config.case.tank[0]) / a

        def inside(ref):
            return ref[ref[:, 1] < far]

        mm, ko = _against(T, Z, inside(martin_moyce_front())), _against(T, Z, inside(koshizuka_oka_front()))
        return MetricValues(
            scalars={
                "front_error_martin_moyce": Scalar(_rms(mm), "1", "RMS of Z − Z_ref against Martin & Moyce 1952 "
                                                   "(Z = x_front / column width)", error=True),
                "front_error_koshizuka_oka": Scalar(_rms(ko), "1", "RMS of Z − Z_ref against Koshizuka & Oka 1996",
                                                    error=True),
                "front_lead_martin_moyce": Scalar(float(np.mean(mm)) if mm.size else math.nan, "1",
                                                  "mean Z − Z_ref against Martin & Moyce (> 0: the run leads)"),
            },
            series={"front": Series(Z, "1", "surge front x_front / column width")})


class DamBreakHeight(Metric):
    """Residual column height η = h / (2a) at the closed wall against τ = t √(g/a), compared
    with Martin & Moyce (1952) Table 6 (n² = 2): the RMS of η_run − η_ref over the reference
    points inside the run. h is the highest fluid particle within ``band_dx``·dx of the wall."""

    kind: Literal["dam_break_height"] = "dam_break_height"
    band_dx: float = Field(2.0, gt=0, description="width of the band at the closed wall [dx]")

    def compute(self, ds, config):
        from sphkit.analysis.references import martin_moyce_height

        a, _, g = _case_scale(config)
        dx = float(ds.attrs["scale_dx"])
        fl = ds.tag.values == FLUID
        pos = ds.position.values[:, fl, :]
        lost = ds.lost.values[:, fl].astype(bool)
        up = pos[..., -1]
        at_wall = (pos[..., 0] < self.band_dx * dx) & ~lost
        h = np.where(at_wall, up, -np.inf).max(axis=1)
        eta = np.where(np.isfinite(h), h / (2 * a), np.nan)
        tau = ds.time.values * math.sqrt(g / a)
        err = _against(tau, eta, martin_moyce_height())
        return MetricValues(
            scalars={"height_error_martin_moyce": Scalar(_rms(err), "1", "RMS of η − η_ref against Martin & Moyce "
                                                         "1952 (η = column height / (2 × column width))",
                                                         error=True)},
            series={"column_height": Series(eta, "1", "column height at the closed wall / (2 × column width)")})


class HydrostaticPressure(Metric):
    """Pressure error against p = ρ0 g (H − z) in a still tank
    (:func:`sphkit.analysis.metrics.hydrostatic_errors`, normalised by ρ0 g H) at the last
    frame: L1 and L∞ over the interior (more than ``margin_dx``·dx from walls and surface)
    and L∞ over every particle more than the margin below the surface; the largest speed
    and the surface drift. Series: the interior L∞ per frame."""

    kind: Literal["hydrostatic_pressure"] = "hydrostatic_pressure"
    margin_dx: float = Field(3.0, ge=0, description="distance from walls and surface left out [dx]")

    def compute(self, ds, config):
        from sphkit.analysis.metrics import hydrostatic_errors

        case = config.case
        rho0 = float(ds.attrs.get("scale_rho0", 1000.0))
        breadth = float(case.tank[1]) if case.kind == "hydrostatic_tank_3d" else None
        kw = dict(depth=float(case.depth), gravity=float(case.gravity), rho0=rho0, margin_dx=self.margin_dx,
                  tank_width=float(case.tank[0]), tank_breadth=breadth)
        frames = [hydrostatic_errors(ds, k, **kw) for k in range(ds.time.size)]
        last = frames[-1]
        return MetricValues(
            scalars={
                "pressure_L1_interior": Scalar(last["L1_interior"], "1", "mean |p − p_hydrostatic| / (ρ0 g H), "
                                               "interior, last frame", error=True),
                "pressure_Linf_interior": Scalar(last["Linf_interior"], "1", "max |p − p_hydrostatic| / (ρ0 g H), "
                                                 "interior, last frame", error=True),
                "pressure_Linf_below_surface": Scalar(last["Linf_below_surface"], "1", "max |p − p_hydrostatic| / "
                                                      "(ρ0 g H), all below the surface margin, last frame",
                                                      error=True),
                "max_speed_last": Scalar(last["max_speed"], "m s-1", "largest fluid speed, last frame"),
                "surface_drift": Scalar(last["surface_drift"], "m", "mean height change of the top particle row"),
            },
            series={"pressure_Linf_interior": Series(np.array([f["Linf_interior"] for f in frames]), "1",
                                                     "max |p − p_hydrostatic| / (ρ0 g H), interior")})


class JetImpact(Metric):
    """Jet impact on the floor (face y = 0), from the frames: the fluid particles ever seen
    below the face, the closest approach of fluid to it [dx], and the largest fluid pressure
    within 1.5 dx of the face over the frames, against the water-hammer pressure ρ0 c0 U.
    Frames sample the impact: a peak between frames is missed (step-by-step monitors:
    ``tests/validation/test_jet_impact.py``)."""

    kind: Literal["jet_impact"] = "jet_impact"

    def compute(self, ds, config):
        dx = float(ds.attrs["scale_dx"])
        rho0, c0 = float(ds.attrs["scale_rho0"]), float(ds.attrs["scale_c0"])
        U = float(config.case.speed)
        fl = ds.tag.values == FLUID
        y = ds.position.values[:, fl, -1]
        p = ds.pressure.values[:, fl]
        crossed = (y < 0.0).any(axis=0)
        near = np.where(y < 1.5 * dx, p, -np.inf).max(axis=1)
        return MetricValues(
            scalars={
                "crossings": Scalar(float(crossed.sum()), "1", "fluid particles seen below the wall face", error=True),
                "closest_approach": Scalar(float(np.nanmin(y)) / dx, "1", "least fluid height above the face [dx]"),
                "peak_pressure_ratio": Scalar(float(np.max(near)) / (rho0 * c0 * U), "1",
                                              "largest fluid pressure within 1.5 dx of the face over the frames "
                                              "/ (ρ0 c0 U)"),
            },
            series={"near_wall_pressure": Series(np.where(np.isfinite(near), near, np.nan) / (rho0 * c0 * U), "1",
                                                 "largest fluid pressure within 1.5 dx of the face / (ρ0 c0 U)")})


class TaylorGreen(Metric):
    """Decay of the Taylor–Green vortex (:class:`~sphkit.physics.cases.TaylorGreen2D`) against
    the exact solution for the viscosity component's ν: the relative error of the kinetic
    energy's decay rate, fitted over the frames (:func:`sphkit.analysis.metrics.decay_rate`,
    exact 2b = −16π²ν/L²), and the RMS velocity error over U e^{bt} at the last frame
    (:func:`sphkit.analysis.metrics.taylor_green_velocity_error`). Series: the kinetic energy
    over its exact value and the velocity error, per frame."""

    kind: Literal["taylor_green"] = "taylor_green"

    def compute(self, ds, config):
        from sphkit.analysis.metrics import decay_rate, taylor_green_velocity_error

        case, nu = config.case, float(getattr(config.viscosity, "nu", 0.0))
        t, ke = ds.time.values, ds.kinetic_energy.values
        exact_rate = 2.0 * case.decay_rate(nu)
        l2 = np.array([taylor_green_velocity_error(ds, k, case, nu) for k in range(t.size)])
        return MetricValues(
            scalars={
                "decay_rate_error": Scalar(abs(decay_rate(t, ke) / exact_rate - 1.0) if exact_rate else math.nan,
                                           "1", "|fitted / exact kinetic-energy decay rate − 1|", error=True),
                "velocity_L2": Scalar(float(l2[-1]), "1", "RMS |v − v_exact| / (U e^{bt}), last frame", error=True),
            },
            series={"kinetic_energy_ratio": Series(ke / (ke[0] * np.exp(exact_rate * t)), "1",
                                                   "kinetic energy / exact"),
                    "velocity_L2": Series(l2, "1", "RMS |v − v_exact| / (U e^{bt})")})


class Poiseuille(Metric):
    """Channel flow (:class:`~sphkit.physics.cases.Poiseuille2D`) against the series solution
    for the viscosity component's ν: RMS and largest |v_x − v_exact| over the steady centre
    speed F L²/(8ν) at the last frame
    (:func:`sphkit.analysis.metrics.poiseuille_velocity_error`). Series: the RMS per frame."""

    kind: Literal["poiseuille"] = "poiseuille"

    def compute(self, ds, config):
        from sphkit.analysis.metrics import poiseuille_velocity_error

        case, nu = config.case, float(getattr(config.viscosity, "nu", 0.0))
        errors = [poiseuille_velocity_error(ds, k, case, nu) for k in range(ds.time.size)]
        rms, largest = errors[-1]
        return MetricValues(
            scalars={"velocity_rms": Scalar(rms, "1", "RMS |v_x − v_exact| / (F L²/8ν), last frame", error=True),
                     "velocity_max": Scalar(largest, "1", "max |v_x − v_exact| / (F L²/8ν), last frame",
                                            error=True)},
            series={"velocity_rms": Series(np.array([e[0] for e in errors]), "1",
                                           "RMS |v_x − v_exact| / (F L²/8ν)")})


class CavityFilling(Metric):
    """Filling of a cavity body: the time its fill fraction (diagnostic ``fill_fraction_BODY``)
    first reaches ``target`` (linear between frames; nan if never), the final fill fraction
    and the largest penetration count (``penetration_BODY``: fluid in the wall material)."""

    kind: Literal["cavity_filling"] = "cavity_filling"
    body: str = Field(description="name of the cavity body")
    target: float = Field(0.99, gt=0, le=1, description="fill fraction whose time is reported [-]")

    def compute(self, ds, config):
        fill_name, pen_name = f"fill_fraction_{self.body}", f"penetration_{self.body}"
        if fill_name not in ds:
            raise ValueError(f"the run has no diagnostic {fill_name!r} (is {self.body!r} a cavity body?)")
        t, fill = ds.time.values, ds[fill_name].values.astype(float)
        pen = ds[pen_name].values.astype(float)
        reached = np.flatnonzero(fill >= self.target)
        if reached.size == 0:
            t_fill = math.nan
        elif reached[0] == 0:
            t_fill = float(t[0])
        else:
            k = reached[0]
            t_fill = float(np.interp(self.target, fill[k - 1:k + 1], t[k - 1:k + 1]))
        return MetricValues(
            scalars={
                f"fill_time_{self.body}": Scalar(t_fill, "s", f"time {self.body} reaches fill fraction {self.target:g}"),
                f"final_fill_{self.body}": Scalar(float(fill[-1]), "1", f"fill fraction of {self.body}, last frame"),
                f"penetration_{self.body}": Scalar(float(pen.max()), "1", f"largest penetration count of {self.body}",
                                                   error=True),
            },
            series={f"fill_fraction_{self.body}": Series(fill, "1", f"fill fraction of {self.body}"),
                    f"penetration_{self.body}": Series(pen, "1", f"penetration count of {self.body}")})


class MassBalance(Metric):
    """Mass balance of a scene with inlets: |M(t) − M(0) − Σ inflow(t)| over the frames, M the
    fluid mass in play (diagnostic ``total_mass``: fluid, not lost, not in an inlet buffer)
    and inflow the inlets' ``inflow_mass_*`` diagnostics, relative to the mass at the end
    M(0) + Σ inflow. Fluid that leaves the domain (lost) counts as an imbalance."""

    kind: Literal["mass_balance"] = "mass_balance"

    def compute(self, ds, config):
        inflow_names = [v for v in ds.data_vars if v.startswith("inflow_mass_")]
        if not inflow_names:
            raise ValueError("mass_balance needs a run with an inlet (no inflow_mass_* diagnostic)")
        m = ds.total_mass.values.astype(float)
        inflow = sum(ds[v].values.astype(float) for v in inflow_names)
        imbalance = np.abs(m - m[0] - inflow) / max(float(m[0] + inflow[-1]), 1e-300)
        return MetricValues(
            scalars={"mass_imbalance": Scalar(float(np.max(imbalance)), "1", "largest |M − M0 − inflow| / "
                                              "(M0 + inflow at the end) over the frames", error=True)},
            series={"mass_imbalance": Series(imbalance, "1", "|M − M0 − inflow| / (M0 + inflow at the end)")})


METRICS = (DamBreakFront, DamBreakHeight, HydrostaticPressure, JetImpact, TaylorGreen, Poiseuille, CavityFilling,
           MassBalance)


@hookimpl
def sphkit_add_components(registry):
    for cls in METRICS:
        registry.add(cls)


def metric_components(specs: list[dict], registry=None) -> list[Metric]:
    """Metric components from ``{kind: ..., options}`` mappings; :class:`ConfigError` naming
    the entry, the kind and the allowed kinds, or the bad option."""
    from pydantic import ValidationError

    from sphkit.config.loading import ConfigError
    from sphkit.registry import default_registry

    registry = registry or default_registry()
    kinds = registry.kinds("metric")
    out = []
    for k, spec in enumerate(specs):
        kind = spec.get("kind")
        if kind not in kinds:
            raise ConfigError(f"metrics[{k}].kind = {kind!r}: unknown metric; allowed kinds: {sorted(kinds)}")
        try:
            out.append(kinds[kind].model_validate(spec))
        except ValidationError as exc:
            msgs = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors())
            raise ConfigError(f"metrics[{k}] ({kind}): {msgs}") from None
    return out


def compute_metrics(ds, config, specs: list[dict] | None = None, registry=None):
    """(scalars, series, problems) of the run in ``ds``: every metric of ``specs`` (default:
    the case's :meth:`~sphkit.physics.cases.Case.metrics`). A metric that raises is left out
    and its error is returned in ``problems`` (metric kind → message)."""
    comps = metric_components(config.case.metrics() if specs is None else specs, registry)
    scalars, series, problems = {}, {}, {}
    for comp in comps:
        try:
            values = comp.compute(ds, config)
        except Exception as exc:  # a metric that cannot be computed on this run is reported, not fatal
            problems[comp.kind] = f"{type(exc).__name__}: {exc}"
            continue
        scalars.update(values.scalars)
        series.update(values.series)
    return scalars, series, problems
