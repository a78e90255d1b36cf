"""Particle sources (bodies of role "source"): the inflow buffer of a 2-D gate.

An ``inlet`` is a buffer of particles (tag INLET) on the lattice upstream of a gate segment
a–b: ``layers`` rows at (j + ½)dx behind the gate, spaced w/m ≈ dx along it (w the gate's
length). Buffer particles move at the prescribed velocity U(t)·n (n the inflow direction)
and keep the prescribed density; they enter the SPH sums of the fluid next to the gate, so
that it has a full support. After every step a buffer particle that has crossed the gate
becomes fluid, and a particle from the preallocated pool (tag INACTIVE) enters the buffer
exactly ``layers``·dx upstream of it, so the buffer stays a lattice without gaps or overlaps.
The pool holds capacity_factor × the particles the inflow brings in up to t_end, plus one
row. This follows the buffer of TrixiParticles' ``SystemBuffer`` (preallocated capacity, an
active flag, parked inactive particles); the activation is a serial pass because the
gather-form passes have no shared counters.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from numba import njit
from pydantic import Field, model_validator

from sphkit.physics.bodies import Body
from sphkit.plugins import hookimpl


class Inlet(Body):
    """Inflow through the gate segment ``a``–``b`` (2-D) at the speed ``speed`` [m s-1]
    (optionally ramped from 0 over ``ramp`` [s], or a piecewise-linear ``table`` of [t, U]
    pairs), along ``direction`` (default: the normal of a→b turned +90°, i.e. to its left)."""

    role: ClassVar[str] = "source"

    kind: Literal["inlet"] = "inlet"
    a: tuple[float, float] = Field(description="one end of the gate [m]")
    b: tuple[float, float] = Field(description="the other end of the gate [m]")
    direction: tuple[float, float] | None = Field(None, description="inflow direction (normalised); "
                                                  "null = a→b turned +90° (counter-clockwise)")
    speed: float = Field(gt=0, le=1e4, description="inflow speed U [m s-1]")
    ramp: float = Field(0.0, ge=0, description="U rises linearly from 0 to speed over this time [s]")
    table: list[tuple[float, float]] | None = Field(None, description="[t, U] pairs [s, m s-1], linear "
                                                    "between them and constant outside (instead of speed/ramp)")
    density: float | None = Field(None, gt=0, description="density of the inflow [kg m-3]; null = ρ0")
    layers: int | Literal["auto"] = Field("auto", description="buffer rows behind the gate; auto = "
                                          "⌈support/dx⌉ (one kernel support)")
    capacity_factor: float = Field(1.1, ge=1.0, le=100.0, description="preallocated pool = this × the "
                                   "particles that enter up to t_end, plus one row")

    @model_validator(mode="after")
    def _gate(self):
        w = math.dist(self.a, self.b)
        if not w > 0:
            raise ValueError(f"a {self.a} and b {self.b}: the gate has no length")
        if self.direction is not None:
            d = math.hypot(*self.direction)
            if not d > 0:
                raise ValueError(f"direction {self.direction}: must not be zero")
            t = ((self.b[0] - self.a[0]) / w, (self.b[1] - self.a[1]) / w)
            if abs(t[0] * self.direction[0] + t[1] * self.direction[1]) / d > 1 - 1e-6:
                raise ValueError(f"direction {self.direction}: runs along the gate, must cross it")
        if self.table is not None:
            ts = [row[0] for row in self.table]
            if len(ts) < 1 or any(b <= a for a, b in zip(ts, ts[1:])):
                raise ValueError(f"table: times must increase strictly, got {ts}")
            if any(not (math.isfinite(u) and u >= 0) for _, u in self.table):
                raise ValueError(f"table: speeds must be finite and ≥ 0, got {[u for _, u in self.table]}")
        return self

    @property
    def dim(self) -> int:
        return 2

    # ------------------------------------------------------------------ geometry
    def width(self) -> float:
        """Gate length w [m]."""
        return math.dist(self.a, self.b)

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a, unit tangent a→b, unit inflow direction n)."""
        a = np.asarray(self.a, float)
        t = (np.asarray(self.b, float) - a) / self.width()
        if self.direction is None:
            n = np.array([-t[1], t[0]])
        else:
            n = np.asarray(self.direction, float) / math.hypot(*self.direction)
        return a, t, n

    def n_layers(self, support: float, dx: float) -> int:
        return int(math.ceil(support / dx - 1e-9)) if self.layers == "auto" else int(self.layers)

    def spacing(self, dx: float) -> float:
        """Spacing along the gate [m]: w/m with m = round(w/dx) ≥ 1 particles per row."""
        return self.width() / max(int(round(self.width() / dx)), 1)

    def buffer_sites(self, support: float, dx: float) -> np.ndarray:
        """The buffer's initial sites (2, m·layers) [m]: rows at (j + ½)dx upstream of the
        gate, (i + ½)·spacing along it."""
        a, t, n = self.frame()
        s = self.spacing(dx)
        m = int(round(self.width() / s))
        i = (np.arange(m) + 0.5) * s
        j = (np.arange(self.n_layers(support, dx)) + 0.5) * dx
        I, J = np.meshgrid(i, j, indexing="xy")
        return a[:, None] + t[:, None] * I.ravel() - n[:, None] * J.ravel()

    def bounds(self):
        pts = np.array([self.a, self.b]).T
        a, t, n = self.frame()
        # the buffer's depth is not known here (it depends on dx); one gate width upstream
        # bounds it for every sensible dx and is only used for the domain box
        pts = np.hstack([pts, pts - n[:, None] * self.width()])
        return tuple(pts.min(1)), tuple(pts.max(1))

    # ------------------------------------------------------------------ inflow
    def speed_at(self, t: float) -> float:
        """U(t) [m s-1]."""
        if self.table is not None:
            ts = [row[0] for row in self.table]
            us = [row[1] for row in self.table]
            return float(np.interp(t, ts, us))
        if self.ramp > 0 and t < self.ramp:
            return self.speed * max(t, 0.0) / self.ramp
        return self.speed

    def inflow_length(self, t_end: float) -> float:
        """∫_0^t_end U dt [m] (the length of fluid column that enters)."""
        ts = np.linspace(0.0, t_end, 2001)
        us = np.array([self.speed_at(t) for t in ts])
        return float(np.trapezoid(us, ts))

    def capacity(self, support: float, dx: float, t_end: float) -> int:
        """Pool size: capacity_factor × the particles that enter up to ``t_end`` [s], plus a row."""
        m = int(round(self.width() / self.spacing(dx)))
        return int(math.ceil(self.capacity_factor * m * self.inflow_length(t_end) / dx)) + m

    def clears(self, points: np.ndarray, support: float, dx: float) -> np.ndarray:
        """Mask of ``points`` (2, n) inside the buffer's band (gate × layers·dx upstream), where
        no wall particle may stay."""
        a, t, n = self.frame()
        rel = points[:2] - a[:, None]
        along = rel.T @ t
        depth = -(rel.T @ n)
        eps = 1e-9 * dx
        return ((along > eps) & (along < self.width() - eps) & (depth > -eps)
                & (depth < self.n_layers(support, dx) * dx - eps))

    def upstream(self, length: float):
        """The gate swept upstream by ``length`` [m] (a shapely Polygon): where the buffer and
        its feed lie, not part of what a cavity fills."""
        import shapely

        a, t, n = self.frame()
        b = a + t * self.width()
        return shapely.Polygon([a, b, b - n * length, a - n * length])

    # ------------------------------------------------------------------ run time
    def wcsph_terms(self, scales):
        """The buffer's tag moves at its prescribed velocity (integrators), and the inflow mass
        is a per-frame diagnostic."""
        from sphkit.physics.wcsph import Term

        return [Term(name=f"inlet_{self.label()}", prescribed_tags=("INLET",),
                     description=f"inflow through {self.label()} at {self.speed:g} m/s",
                     diagnostics={f"inflow_mass_{self.label()}": (
                         "kg m-1", f"fluid mass that entered through {self.label()}",
                         lambda sim, name=self.label(): sim.sources[name].inflow_mass)})]

    def runtime(self, sim) -> "InletState":
        return InletState(self, sim)


class InletState:
    """The run-time side of an :class:`Inlet`: its frame, prescribed state and counters."""

    def __init__(self, inlet: Inlet, sim):
        s = sim.scales
        self.inlet = inlet
        self.a, self.t, self.n = inlet.frame()
        self.width = inlet.width()
        self.depth = inlet.n_layers(s.support_radius, s.dx) * s.dx
        self.rho_in = float(inlet.density or s.rho0)
        self.mass = s.rho0 * inlet.spacing(s.dx) * s.dx
        self.inflow_mass = 0.0
        self.created = 0
        pa = sim.particles
        mine = _of_gate(pa.pos, pa.tag, self.a, self.t, self.width)
        from sphkit.particles import INACTIVE, INLET

        pa.rho[(pa.tag == INLET) & mine] = self.rho_in
        pa.rho[pa.tag == INACTIVE] = self.rho_in
        u = inlet.speed_at(0.0)
        pa.vel[:, (pa.tag == INLET) & mine] = u * self.n[:, None]

    def after_step(self, sim) -> None:
        """Turn crossed buffer particles into fluid and refill the buffer from the pool; set
        the buffer's velocity to U(t). Raises ``RuntimeError`` when the pool is exhausted."""
        from sphkit.particles import FLUID, INACTIVE, INLET

        pa = sim.particles
        u = self.inlet.speed_at(sim.t)
        crossed, missing = inlet_step(pa.pos, pa.vel, pa.rho, pa.mass, pa.tag, self.a, self.t, self.n,
                                      self.width, self.depth, u, self.rho_in, self.mass, INLET, FLUID, INACTIVE)
        self.inflow_mass += crossed * self.mass
        self.created += crossed - missing
        if missing:
            raise RuntimeError(
                f"inlet {self.inlet.label()!r}: its pool of preallocated particles is exhausted at t = {sim.t:.6g} s "
                f"({self.created} created); the pool is capacity_factor = {self.inlet.capacity_factor} × the "
                f"inflow up to integrator.t_end: raise bodies[...].capacity_factor")


def _of_gate(pos, tag, a, t, width) -> np.ndarray:
    """Mask of the particles whose position projects onto the gate a + [0, width]·t."""
    along = (pos[:2] - a[:, None]).T @ t
    return (along >= -1e-9 * width) & (along <= width * (1 + 1e-9))


@njit(cache=True, error_model="numpy")
def inlet_step(pos, vel, rho, mass, tag, a, t, n, width, depth, u, rho_in, m_in, inlet_tag, fluid_tag, inactive_tag):
    """One inlet's update after a step (serial: it shares a pool cursor).

    Buffer particles (``inlet_tag``) of this gate (0 ≤ (x − a)·t ≤ width) get velocity u·n;
    those with (x − a)·n ≥ 0 become ``fluid_tag``, and for each a pool particle
    (``inactive_tag``) enters at x − depth·n with velocity u·n, density ``rho_in`` and mass
    ``m_in``. Returns (crossed, not refilled for want of pool particles).
    """
    d = pos.shape[0]
    N = tag.shape[0]
    crossed = 0
    missing = 0
    cursor = 0
    for i in range(N):
        if tag[i] != inlet_tag:
            continue
        along = 0.0
        s = 0.0
        for k in range(d):
            rel = pos[k, i] - a[k]
            along += rel * t[k]
            s += rel * n[k]
        if along < -1e-9 * width or along > width * (1.0 + 1e-9):
            continue  # another inlet's buffer
        for k in range(d):
            vel[k, i] = u * n[k]
        if s < 0.0:
            continue
        tag[i] = fluid_tag
        crossed += 1
        while cursor < N and tag[cursor] != inactive_tag:
            cursor += 1
        if cursor == N:
            missing += 1
            continue
        j = cursor
        for k in range(d):
            pos[k, j] = pos[k, i] - depth * n[k]
            vel[k, j] = u * n[k]
        rho[j] = rho_in
        mass[j] = m_in
        tag[j] = inlet_tag
    return crossed, missing


@hookimpl
def sphkit_add_components(registry):
    registry.add(Inlet)
