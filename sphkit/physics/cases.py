"""Named cases (slot ``case``): geometry, initial state and scales of a scene.

A case owns ``dx`` (the particle spacing [m]); every other length the engine needs (h, mass,
the lattice, the cell grid, dt) is derived from it in :mod:`sphkit.scheduler`, so changing
``case.dx`` rescales the whole scene consistently.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field, PrivateAttr, model_validator

from sphkit.config.base import NO_VALUE, Component, InvalidValue
from sphkit.plugins import hookimpl

Positive = Annotated[float, Field(gt=0)]


def _does_not_fit(inner, outer, axes: str, inner_key: str, outer_key: str) -> str | None:
    """Why the box ``inner`` does not fit in ``outer`` (None: it fits), for the message of the
    key that holds ``inner``."""
    over = [f"{axis}: {i:g} > {o:g}" for axis, i, o in zip(axes, inner, outer) if i > o]
    if not over:
        return None
    return (f"does not fit in {outer_key} {list(outer)} m ({', '.join(over)}); "
            f"allowed: {inner_key} ≤ {outer_key} along every axis")


def _too_coarse(dx: float, what: str, lengths) -> InvalidValue | None:
    """The error on ``dx`` when it puts fewer than 4 particles across the smallest of
    ``lengths`` (None: fine)."""
    if min(lengths) >= 4 * dx:
        return None
    return InvalidValue("dx", dx, f"dx = {dx} m is too coarse for {what} (need at least 4 particles across); "
                        f"allowed: dx ≤ {min(lengths) / 4:g} m")


def _does_not_tile(dx: float, length: float, key: str, least: int) -> InvalidValue | None:
    """The error on ``dx`` when it does not divide ``length`` (the value of the case key
    ``key``) [m] into a whole number (≥ ``least``, ≤ 10⁷) of particles (None: it does)."""
    cells = length / dx
    if math.isfinite(cells) and cells <= 1e7 and abs(cells - round(cells)) <= 1e-9 * cells and round(cells) >= least:
        return None
    n = min(max(least, round(cells)) if math.isfinite(cells) else least, 10 ** 7)
    return InvalidValue("dx", dx, f"dx = {dx:g} m does not divide {key} = {length:g} m into a whole number "
                        f"({least} to 10⁷) of particles ({cells:.6g}), so the lattice would not tile the period; "
                        f"allowed: dx = {key} / N, {least} ≤ N ≤ 10⁷ (e.g. {length / n:g})")


@dataclass
class CaseGeometry:
    """What a case hands the scheduler. Positions are (dim, n) arrays [m]."""

    fluid: np.ndarray
    walls: np.ndarray
    #: tag of every wall particle (int8)
    wall_tags: np.ndarray
    #: box [m] that particles must stay in; a fluid particle leaving it is lost
    domain_lo: tuple[float, ...]
    domain_hi: tuple[float, ...]
    #: hydrostatic pressure p(x) [Pa] per unit ρ0 g, i.e. the depth [m] below the free surface
    fluid_depth: np.ndarray
    wall_depth: np.ndarray
    #: initial fluid velocity (dim, n_fluid) [m s-1]; None = at rest
    fluid_velocity: np.ndarray | None = None
    #: index into ``body_names`` of every particle, fluid first then walls (n,) int16
    body: np.ndarray | None = None
    body_names: tuple[str, ...] = ()
    #: volume of every particle, fluid first then walls (n,) [m^d]; mass = ρ0·volume
    volume: np.ndarray | None = None


class Case(Component):
    """Base of every case. ``dim`` is 2 or 3; gravity points along −y in 2-D and −z in 3-D."""

    slot: ClassVar[str] = "case"
    dim: ClassVar[int] = 2

    dx: float = Field(gt=0, le=10.0, description="initial particle spacing Δx [m]")
    gravity: float = Field(9.81, ge=0, description="gravitational acceleration g, pointing −y [m s-2]")

    def gravity_vector(self) -> tuple[float, ...]:
        """Gravity [m s-2] as a ``dim``-vector: (0, −g) in 2-D, (0, 0, −g) in 3-D."""
        return (0.0,) * (self.dim - 1) + (-float(self.gravity),)

    def expected_speed(self) -> float:
        """Largest speed expected in the flow [m s-1] (sets c0 when ``eos.c0`` is 'auto')."""
        raise NotImplementedError

    def reference_depth(self) -> float:
        """Depth H [m] used to scale hydrostatic pressure and times (√(H/g))."""
        raise NotImplementedError

    def bodies(self) -> list:
        """The scene's bodies (:mod:`sphkit.physics.bodies`): fluid regions and wall bodies."""
        raise NotImplementedError

    def hydrostatic_depth(self, pos: np.ndarray) -> np.ndarray:
        """Depth [m] below the free surface at positions (d, n), for the hydrostatic start
        p = ρ0 g·depth of fluid and wall particles; 0 = no initial pressure."""
        return np.zeros(pos.shape[1])

    def domain(self, margin: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The box (lo, hi) [m] particles must stay in (a fluid particle leaving it is lost);
        ``margin`` [m] is the depth of the wall layers behind the faces plus one dx."""
        raise NotImplementedError

    def initial_velocity(self, pos: np.ndarray) -> np.ndarray | None:
        """Initial velocity (d, n) [m s-1] of fluid particles at ``pos`` (d, n) [m], for cases
        whose flow starts from a velocity field; None (the default) = the fluid bodies' own
        uniform velocities."""
        return None

    def initial_pressure(self, pos: np.ndarray, rho0: float) -> np.ndarray | None:
        """Initial pressure (n,) [Pa] of fluid particles at ``pos`` (d, n) [m] for a fluid of
        reference density ``rho0`` [kg m-3], in place of the hydrostatic start; None (the
        default) = hydrostatic (:meth:`hydrostatic_depth`)."""
        return None

    def periods(self) -> tuple[float, ...]:
        """The period [m] of every axis, 0 where the axis is not periodic; () (the default)
        = no periodic axis. Along a periodic axis the domain box spans exactly the period and
        a particle leaving it re-enters at the other end."""
        return ()

    def metrics(self) -> list[dict]:
        """The metric components (``{kind: ...}``, slot ``metric``,
        :mod:`sphkit.analysis.case_metrics`) that compare a run of this case with its
        reference; ablation studies compute them for every variant. None by default."""
        return []

    def build(self, wall_layers: list) -> CaseGeometry:
        """The particles of the scene with one wall model for every wall body
        (``wall_layers`` from it; :func:`sphkit.scene.assemble` does the general case)."""
        from sphkit.scene import assemble_single

        return assemble_single(self, wall_layers)


class DamBreak2D(Case):
    """Water column against the left wall of an open tank (Martin & Moyce 1952; Koshizuka &
    Oka 1996). Column [width, height] and tank [width, height] in metres."""

    kind: Literal["dam_break_2d"] = "dam_break_2d"
    column: tuple[Positive, Positive] = Field((1.0, 2.0), description="water column [width, height] [m]")
    tank: tuple[Positive, Positive] = Field((4.0, 3.0), description="tank inner [width, height] [m]")
    headroom: Positive | None = Field(
        None, description="height of open air above the tank walls that belongs to the domain [m]; "
        "a fluid particle above it is lost. null = 3 × column height: the run-up jet at the far "
        "wall is launched at up to the surge speed 2√(gH) and rises ≤ (2√(gH))²/2g = 2H above it")

    @model_validator(mode="after")
    def _column_fits(self):
        why = _does_not_fit(self.column, self.tank, "xy", "column", "tank")
        if why:
            raise InvalidValue("column", list(self.column), f"column {list(self.column)} m {why}")
        err = _too_coarse(self.dx, f"column {list(self.column)} m", self.column)
        if err:
            raise err
        return self

    def expected_speed(self):
        # front speed of the dam-break surge ≈ 2√(gH) (Ritter); √(2gH) is the free-fall speed
        return math.sqrt(2.0 * self.gravity * self.column[1])

    def reference_depth(self):
        return float(self.column[1])

    def bodies(self):
        from sphkit.physics.bodies import FluidBlock, Tank

        return [FluidBlock(name="column", lo=(0.0, 0.0), size=self.column), Tank(name="tank", size=self.tank)]

    def metrics(self):
        return [{"kind": "dam_break_front"}, {"kind": "dam_break_height"}]

    def hydrostatic_depth(self, pos):
        # the column and the walls under it (x < column width) start hydrostatic
        under_column = pos[0] < self.column[0]
        return np.where(under_column, np.clip(self.column[1] - pos[1], 0.0, None), 0.0)

    def domain(self, margin):
        headroom = self.headroom if self.headroom is not None else 3.0 * self.column[1]
        return (-margin, -margin), (self.tank[0] + margin, self.tank[1] + headroom)

class HydrostaticTank2D(Case):
    """Still water of depth ``depth`` in an open tank (Adami, Hu & Adams 2012 §6)."""

    kind: Literal["hydrostatic_tank_2d"] = "hydrostatic_tank_2d"
    tank: tuple[Positive, Positive] = Field((2.0, 1.2), description="tank inner [width, height] [m]")
    depth: float = Field(1.0, gt=0, description="water depth H [m]")

    @model_validator(mode="after")
    def _depth_fits(self):
        if self.depth > self.tank[1]:
            raise InvalidValue("depth", self.depth, f"depth {self.depth} m exceeds the tank height tank[1] = "
                               f"{self.tank[1]} m; allowed: depth ≤ tank[1]")
        err = _too_coarse(self.dx, f"tank {list(self.tank)} m with depth {self.depth} m (width and depth)",
                          (self.tank[0], self.depth))
        if err:
            raise err
        return self

    def expected_speed(self):
        return math.sqrt(self.gravity * self.depth)

    def reference_depth(self):
        return float(self.depth)

    def bodies(self):
        from sphkit.physics.bodies import FluidBlock, Tank

        return [FluidBlock(name="water", lo=(0.0, 0.0), size=(self.tank[0], self.depth)),
                Tank(name="tank", size=self.tank)]

    def metrics(self):
        return [{"kind": "hydrostatic_pressure"}]

    def hydrostatic_depth(self, pos):
        return np.clip(self.depth - pos[1], 0.0, None)

    def domain(self, margin):
        return (-margin, -margin), (self.tank[0] + margin, 2.0 * self.tank[1])

class TaylorGreen2D(Case):
    """The Taylor–Green vortex in the periodic square [0, L)² (Taylor & Green 1937; the set-up of
    PySPH's ``taylor_green.py`` and Adami, Hu & Adams 2013 JCP 241:292 §4.2): no walls, no
    gravity, both axes periodic, started from the exact solution

        u = −U e^{bt} cos(2πx/L) sin(2πy/L),  v = U e^{bt} sin(2πx/L) cos(2πy/L),
        p = −ρ0 U² e^{2bt}/4 · (cos 4πx/L + cos 4πy/L),  b = −8π²ν/L²,

    at t = 0 on the lattice (i + ½)dx. ν is the viscosity component's (``laminar``); with L = 1 m,
    U = 1 m/s and ν = 0.01 m² s-1 the Reynolds number UL/ν is 100 and b = −0.7896 s-1. The
    kinetic energy decays as e^{2bt} (:meth:`decay_rate`). ``reference_depth`` is L.
    """

    kind: Literal["taylor_green_2d"] = "taylor_green_2d"
    gravity: float = Field(0.0, ge=0, le=0, description="gravitational acceleration [m s-2]; 0: the vortex "
                           "has no gravity")
    length: float = Field(1.0, gt=0, description="side L of the periodic square, one period of the vortex [m]")
    speed: float = Field(1.0, gt=0, le=1e4, description="velocity amplitude U at t = 0 [m s-1]")

    @model_validator(mode="after")
    def _lattice_tiles_the_period(self):
        err = _does_not_tile(self.dx, self.length, "length", 8)
        if err:
            raise err
        return self

    def expected_speed(self):
        return float(self.speed)

    def reference_depth(self):
        return float(self.length)

    def bodies(self):
        from sphkit.physics.bodies import FluidBlock

        return [FluidBlock(name="fluid", lo=(0.0, 0.0), size=(self.length, self.length))]

    def domain(self, margin):
        return (0.0, 0.0), (float(self.length), float(self.length))

    def periods(self):
        return (float(self.length), float(self.length))

    def decay_rate(self, nu: float) -> float:
        """b = −8π²ν/L² [s-1]: the velocity decays as e^{bt}, the kinetic energy as e^{2bt};
        ``nu`` [m² s-1] the kinematic viscosity."""
        return -8.0 * math.pi ** 2 * nu / self.length ** 2

    def exact_velocity(self, pos: np.ndarray, t: float, nu: float) -> np.ndarray:
        """The exact velocity (2, n) [m s-1] at positions ``pos`` (2, n) [m] and time ``t``
        [s] for kinematic viscosity ``nu`` [m² s-1]."""
        k = 2.0 * math.pi / self.length
        a = self.speed * math.exp(self.decay_rate(nu) * t)
        x, y = pos[0], pos[1]
        return np.stack([-a * np.cos(k * x) * np.sin(k * y), a * np.sin(k * x) * np.cos(k * y)])

    def exact_pressure(self, pos: np.ndarray, t: float, nu: float, rho0: float) -> np.ndarray:
        """The exact pressure (n,) [Pa] (mean 0 over the period) at ``pos`` (2, n) [m]."""
        k = 4.0 * math.pi / self.length
        a2 = (self.speed * math.exp(self.decay_rate(nu) * t)) ** 2
        return -0.25 * rho0 * a2 * (np.cos(k * pos[0]) + np.cos(k * pos[1]))

    def initial_velocity(self, pos):
        return self.exact_velocity(pos, 0.0, 0.0)

    def initial_pressure(self, pos, rho0):
        return self.exact_pressure(pos, 0.0, 0.0, rho0)

    def metrics(self):
        return [{"kind": "taylor_green"}]


class Poiseuille2D(Case):
    """Body-force-driven flow between two plates (Morris, Fox & Zhu 1997, JCP 136:214 §5.1),
    periodic along x: fluid fills 0 ≤ y ≤ ``width`` over one period ``length`` of x, at rest at
    t = 0, between plates (:class:`~sphkit.physics.bodies.Plate`) whose walls come from the
    boundary model; the body force ``force`` F per unit mass [m s-2] along +x replaces gravity.
    With ν the viscosity component's the velocity is the series

        v_x(y, t) = F y (L − y)/(2ν) − Σ_n 4FL²/(νπ³(2n+1)³) sin((2n+1)πy/L) e^{−(2n+1)²π²νt/L²}

    (L = ``width``; :meth:`exact_velocity`), tending to the parabola of centre speed FL²/(8ν).
    Defaults are Morris et al.'s: L = 1 mm, F = 2e-4 m s-2, which with ν = 1e-6 m² s-1 give
    2.5e-5 m s-1 at the centre (Re = 0.025). ``speed`` is the expected largest speed (sets c0
    when eos.c0 is 'auto'); ``reference_depth`` is L.
    """

    kind: Literal["poiseuille_2d"] = "poiseuille_2d"
    gravity: float = Field(0.0, ge=0, le=0, description="gravitational acceleration [m s-2]; 0: the "
                           "channel is driven by ``force``")
    width: float = Field(1.0e-3, gt=0, description="distance L between the plates [m]")
    length: float = Field(0.5e-3, gt=0, description="period of the channel along x [m]")
    force: float = Field(2.0e-4, gt=0, description="body force F per unit mass along +x [m s-2]")
    speed: float = Field(2.5e-5, gt=0, description="largest speed expected in the flow [m s-1] (the "
                         "steady centre speed FL²/(8ν) for the defaults)")

    @model_validator(mode="after")
    def _lattice_fits(self):
        for key in ("length", "width"):
            err = _does_not_tile(self.dx, getattr(self, key), key, 4)
            if err:
                raise err
        return self

    def gravity_vector(self):
        return (float(self.force), 0.0)

    def expected_speed(self):
        return float(self.speed)

    def reference_depth(self):
        return float(self.width)

    def bodies(self):
        from sphkit.physics.bodies import FluidBlock, Plate

        L, W = float(self.length), float(self.width)
        return [FluidBlock(name="fluid", lo=(0.0, 0.0), size=(L, W)),
                Plate(name="floor", height=0.0, length=L, side="below"),
                Plate(name="lid", height=W, length=L, side="above")]

    def domain(self, margin):
        return (0.0, -margin), (float(self.length), float(self.width) + margin)

    def periods(self):
        return (float(self.length), 0.0)

    def exact_velocity(self, y: np.ndarray, t: float, nu: float, terms: int = 200) -> np.ndarray:
        """v_x [m s-1] at heights ``y`` [m] and time ``t`` [s] for kinematic viscosity ``nu``
        [m² s-1] (the series above, ``terms`` of it)."""
        L, F = float(self.width), float(self.force)
        y = np.asarray(y, dtype=float)
        v = F * y * (L - y) / (2.0 * nu)
        for n in range(terms):
            k = 2 * n + 1
            v -= (4.0 * F * L * L / (nu * math.pi ** 3 * k ** 3) * np.sin(k * math.pi * y / L)
                  * math.exp(-k * k * math.pi ** 2 * nu * t / (L * L)))
        return v

    def metrics(self):
        return [{"kind": "poiseuille"}]


@hookimpl
def sphkit_add_components(registry):
    registry.add(Poiseuille2D)
    registry.add(TaylorGreen2D)
    registry.add(DamBreak2D)
    registry.add(HydrostaticTank2D)
    registry.add(JetImpact2D)
    registry.add(HydrostaticTank3D)
    registry.add(DamBreak3D)
    registry.add(Scene)


class JetImpact2D(Case):
    """A 2-D water slab hitting a flat rigid floor at speed U (water-hammer impact).

    Defaults: a 30 mm × 15 mm slab at 18 m/s onto a flat wall, dx = 0.75 mm, c0 = 180 m/s (the
    annular-cavity conditions, Kulasegaram et al. 2002).
    The slab [width, height] [m] starts ``gap``·dx above the floor face y = 0, centred in an
    open tank [width, height] [m] whose walls come from the boundary model, with the uniform
    velocity (0, −U). The acoustic (water-hammer) pressure at first contact is ρ0 c0 U
    (3.24 MPa, Δρ/ρ0 ≈ U/c0 = 10 % for the defaults). ``expected_speed`` = U, so c0 = 'auto'
    with c0_factor 10 gives c0 = 10 U = 180 m/s.

    Defaults: gravity 0 (over the ~2 ms of an impact g changes the speed by 0.02 m/s, 0.1 % of
    U; set ``gravity`` to 9.81 to include it); gap = 2 dx, so the lowest fluid row (at 2.5 dx)
    is outside the support of every wall particle for h ≤ 1.5 dx with the kernels of support 2h
    and contact begins at t = gap·dx/U (83 µs for the defaults); tank 240 mm × 30 mm: the sheets
    spreading along the floor (measured tip speed ≈ 40 m/s ≈ 2.2 U with dummy walls) reach
    ±96 mm from the centre 2 ms after contact and the side walls (±120 mm) after ≈ 2.6 ms.
    """

    kind: Literal["jet_impact_2d"] = "jet_impact_2d"
    gravity: float = Field(0.0, ge=0, description="gravitational acceleration g, pointing −y [m s-2]")
    slab: tuple[Positive, Positive] = Field((0.030, 0.015), description="water slab [width, height] [m]")
    speed: float = Field(18.0, gt=0, le=1000.0, description="initial downward slab speed U [m s-1]")
    gap: float = Field(2.0, ge=0, le=100.0, description="initial clearance between the slab's lower "
                       "edge and the floor face y = 0, in units of dx [-]")
    tank: tuple[Positive, Positive] = Field((0.24, 0.03), description="tank inner [width, height] [m]")

    @model_validator(mode="after")
    def _slab_fits(self):
        extent = (self.slab[0], self.gap * self.dx + self.slab[1])
        if extent[0] > self.tank[0] or extent[1] > self.tank[1]:
            raise InvalidValue("slab", list(self.slab), f"slab {list(self.slab)} m at gap × dx = {self.gap:g} × "
                               f"{self.dx:g} m above the floor (top at {extent[1]:g} m) does not fit in tank "
                               f"{list(self.tank)} m; allowed: slab width ≤ tank[0] and gap·dx + slab height ≤ tank[1]")
        err = _too_coarse(self.dx, f"slab {list(self.slab)} m", self.slab)
        if err:
            raise err
        return self

    def expected_speed(self):
        return float(self.speed)

    def reference_depth(self):
        return float(self.slab[1])

    def impact_time(self) -> float:
        """Time [s] at which the slab's lower edge reaches the floor face, gap·dx / U."""
        return self.gap * self.dx / self.speed

    def bodies(self):
        from sphkit.physics.bodies import FluidBlock, Tank

        dx = self.dx
        # centred, on the lattice of the floor's dummy rows (x = (i + ½) dx)
        x0 = round(0.5 * (self.tank[0] - self.slab[0]) / dx) * dx
        return [FluidBlock(name="slab", lo=(x0, self.gap * dx), size=self.slab, velocity=(0.0, -float(self.speed))),
                Tank(name="tank", size=self.tank)]

    def domain(self, margin):
        return (-margin, -margin), (self.tank[0] + margin, 2.0 * self.tank[1])

    def metrics(self):
        return [{"kind": "jet_impact"}]


_GRAVITY_3D = "gravitational acceleration g, pointing −z [m s-2]"


class HydrostaticTank3D(Case):
    """Still water of depth ``depth`` in an open box (the 3-D :class:`HydrostaticTank2D`).

    The tank [length Lx, breadth Ly, height Lz] [m] has inner faces x = 0, x = Lx, y = 0,
    y = Ly and the floor z = 0; gravity is −z. The water fills [0, Lx] × [0, Ly] × [0, H] on
    the lattice (i + ½)dx; fluid and wall particles start at the hydrostatic pressure
    p = ρ0 g (H − z) (depth clipped at 0 above the free surface). Defaults are small (a
    0.6 × 0.3 × 0.6 m tank, H = 0.4 m: 576 fluid particles at dx = 0.05 m).
    """

    kind: Literal["hydrostatic_tank_3d"] = "hydrostatic_tank_3d"
    dim: ClassVar[int] = 3
    gravity: float = Field(9.81, ge=0, description=_GRAVITY_3D)
    tank: tuple[Positive, Positive, Positive] = Field(
        (0.6, 0.3, 0.6), description="tank inner [length x, breadth y, height z] [m]")
    depth: float = Field(0.4, gt=0, description="water depth H [m]")

    @model_validator(mode="after")
    def _depth_fits(self):
        if self.depth > self.tank[2]:
            raise InvalidValue("depth", self.depth, f"depth {self.depth} m exceeds the tank height tank[2] = "
                               f"{self.tank[2]} m; allowed: depth ≤ tank[2]")
        err = _too_coarse(self.dx, f"tank {list(self.tank)} m with depth {self.depth} m (length, breadth and "
                          "depth)", (self.tank[0], self.tank[1], self.depth))
        if err:
            raise err
        return self

    def expected_speed(self):
        return math.sqrt(self.gravity * self.depth)

    def reference_depth(self):
        return float(self.depth)

    def bodies(self):
        from sphkit.physics.bodies import FluidBlock, Tank

        Lx, Ly, _ = self.tank
        return [FluidBlock(name="water", lo=(0.0, 0.0, 0.0), size=(Lx, Ly, self.depth)),
                Tank(name="tank", size=self.tank)]

    def metrics(self):
        return [{"kind": "hydrostatic_pressure"}]

    def hydrostatic_depth(self, pos):
        return np.clip(self.depth - pos[2], 0.0, None)

    def domain(self, margin):
        Lx, Ly, Lz = self.tank
        return (-margin, -margin, -margin), (Lx + margin, Ly + margin, 2.0 * Lz)

class DamBreak3D(Case):
    """Water column against the x = 0 wall of an open box (the 3-D :class:`DamBreak2D`).

    Column [width a (x), breadth b (y), height H (z)] and tank [length Lx, breadth Ly,
    height Lz] [m]; gravity is −z. The column fills [0, a] × [y0, y0 + b] × [0, H], centred
    across the channel on the lattice: y0 = round((Ly − b)/(2 dx))·dx (0 when b = Ly).

    Defaults: a = 0.1 m, H = 2a = 0.2 m (n² = H/a = 2, as in Martin & Moyce 1952) spanning
    the whole channel breadth b = Ly = 0.1 m, so the flow is the 2-D one between two side
    walls and its surge front x(t)/a against t√(2g/a) can be compared with Martin & Moyce;
    tank 0.4 × 0.1 × 0.3 m (length 4a, height 1.5 H as the 2-D default). ``dx`` is required;
    4 particles across every column dimension needs dx ≤ 0.025 m for the defaults.

    Initial pressure: hydrostatic p = ρ0 g (H − z) in the column and in the wall particles
    beside and under it (x < a, and y within the column's breadth or behind a side wall the
    column touches); 0 elsewhere.
    """

    kind: Literal["dam_break_3d"] = "dam_break_3d"
    dim: ClassVar[int] = 3
    gravity: float = Field(9.81, ge=0, description=_GRAVITY_3D)
    column: tuple[Positive, Positive, Positive] = Field(
        (0.1, 0.1, 0.2), description="water column [width x, breadth y, height z] [m]")
    tank: tuple[Positive, Positive, Positive] = Field(
        (0.4, 0.1, 0.3), description="tank inner [length x, breadth y, height z] [m]")
    headroom: Positive | None = Field(
        None, description="height of open air above the tank walls that belongs to the domain [m]; "
        "a fluid particle above it is lost. null = 3 × column height (as dam_break_2d)")

    @model_validator(mode="after")
    def _column_fits(self):
        why = _does_not_fit(self.column, self.tank, "xyz", "column", "tank")
        if why:
            raise InvalidValue("column", list(self.column), f"column {list(self.column)} m {why}")
        err = _too_coarse(self.dx, f"column {list(self.column)} m (width, breadth and height)", self.column)
        if err:
            raise err
        return self

    def expected_speed(self):
        # as DamBreak2D: the free-fall speed √(2gH) of the column height
        return math.sqrt(2.0 * self.gravity * self.column[2])

    def reference_depth(self):
        return float(self.column[2])

    def column_y0(self) -> float:
        """Lower y [m] of the column: centred across the channel, on the lattice."""
        return round(0.5 * (self.tank[1] - self.column[1]) / self.dx) * self.dx

    def bodies(self):
        from sphkit.physics.bodies import FluidBlock, Tank

        return [FluidBlock(name="column", lo=(0.0, self.column_y0(), 0.0), size=self.column),
                Tank(name="tank", size=self.tank)]

    def metrics(self):
        return [{"kind": "dam_break_front"}, {"kind": "dam_break_height"}]

    def hydrostatic_depth(self, pos):
        a, b, H = self.column
        Ly = self.tank[1]
        y0 = self.column_y0()
        tol = 1e-9 * self.dx
        y_lo = -math.inf if y0 <= tol else y0
        y_hi = math.inf if y0 + b >= Ly - tol else y0 + b
        beside = (pos[0] < a) & (pos[1] >= y_lo) & (pos[1] <= y_hi)
        return np.where(beside, np.clip(H - pos[2], 0.0, None), 0.0)

    def domain(self, margin):
        Lx, Ly, Lz = self.tank
        headroom = self.headroom if self.headroom is not None else 3.0 * self.column[2]
        return (-margin, -margin, -margin), (Lx + margin, Ly + margin, Lz + headroom)



def _body_error(msg: str, items: list) -> InvalidValue:
    """A :func:`sphkit.scene.validate_bodies` error ("bodies[i] (name).key: what") as an error
    of the scene whose path is that body's key (``case.bodies[i] (name).key: what``); ``items``
    are the scene's raw bodies."""
    m = re.match(r"(bodies(?:\[(\d+)\])?(?: \([^)]*\))?(?:\.[^\s:]+)?): (.*)", msg, re.S)
    if not m:
        return InvalidValue("bodies", NO_VALUE, msg)
    where, index, what = m.groups()
    where = re.sub(r"\.[a-z]+-[\w-]+(\[[^\]]*\])?", "", where)  # pydantic's labels of union members
    if where.endswith(".(body)"):  # an error of the whole body, whose value it repeats
        where, what = where[: -len(".(body)")], what.removeprefix("Value error, ").split(" (got {")[0]
    if where == "bodies":
        return InvalidValue("bodies", NO_VALUE, what)
    if what.startswith("Extra inputs are not permitted") and index is not None and "." in where:
        from sphkit.registry import default_registry

        item = items[int(index)]
        cls = default_registry().kinds("body").get(item.get("kind")) if isinstance(item, dict) else None
        if cls is not None and where.count(".") == 1:
            what += f"; allowed keys: {', '.join(sorted(f.alias or k for k, f in cls.model_fields.items()))}"
    # the path as validate_bodies writes it (with the body's name): a label, not a key to look up
    return InvalidValue((where,), NO_VALUE, what)


class Scene(Case):
    """A scene given as a list of bodies in the config (:mod:`sphkit.physics.bodies`): fluid
    regions (``fluid_block``) and wall bodies (``tank``, ``solid_block``, plugins' kinds),
    each wall body with its own boundary model (``boundary:``) or the config's ``boundary``
    slot. The dimension is that of the bodies' coordinates; gravity points along −y (2-D) or
    −z (3-D). ``surface`` gives a hydrostatic start p = ρ0 g (surface − height) of every
    particle below it; ``domain`` defaults to the bodies' bounding box, widened by the wall
    layers and one dx, with ``headroom`` above it.
    """

    kind: Literal["scene"] = "scene"
    bodies_: list[dict] = Field(alias="bodies", description="the bodies: a list of {kind: ..., options}; "
                                "kinds: the registry's slot 'body' (sphkit plugins)")
    speed: float = Field(gt=0, le=1e4, description="largest speed expected in the flow [m s-1] (sets c0 "
                         "when eos.c0 is 'auto')")
    depth: float = Field(gt=0, description="reference depth H [m] (scales pressure and time)")
    surface: float | None = Field(None, description="height of the free surface for a hydrostatic start "
                                  "[m]; null = start at p = 0")
    domain_lo: tuple[float, ...] | None = Field(None, description="lower corner of the domain [m]; null = auto")
    domain_hi: tuple[float, ...] | None = Field(None, description="upper corner of the domain [m]; null = auto")
    headroom: float = Field(0.0, ge=0, description="height of open air above the bodies that belongs to "
                            "the auto domain [m]")

    model_config = {**Case.model_config, "populate_by_name": True}

    @model_validator(mode="after")
    def _bodies_valid(self):
        from sphkit.scene import validate_bodies

        try:
            models = validate_bodies(self.bodies_)
        except ValueError as exc:
            raise _body_error(str(exc), self.bodies_) from None
        dims = {m.dim for m in models}
        if len(dims) != 1:
            raise InvalidValue("bodies", NO_VALUE, f"bodies have coordinates of different dimensions "
                               f"{sorted(dims)}; allowed: all 2-D or all 3-D")
        if not any(m.role in ("fluid", "source") for m in models):
            raise InvalidValue("bodies", NO_VALUE, "no fluid body and no source (add e.g. {kind: fluid_block, "
                               "lo: [...], size: [...]} or an inlet)")
        (d,) = dims
        for key in ("domain_lo", "domain_hi"):
            v = getattr(self, key)
            if v is not None and len(v) != d:
                raise InvalidValue(key, list(v), f"{key} has {len(v)} components, the bodies are {d}-D; "
                                   f"allowed: {d} components")
        self._check_domain(models)
        return self

    def _check_domain(self, models) -> None:
        """Contradictions of the explicit domain and of the inlets with the bodies that can be
        decided without building geometry: an empty domain box, a fluid block or an inlet
        gate outside the given domain side (its fluid would be lost at once), and an inlet
        gate inside a tank's or a solid block's solid (its fluid would start in the wall).
        Cavities are not checked: their outlines are only built with the scene."""
        from sphkit.physics.bodies import FluidBlock, SolidBlock, Tank
        from sphkit.physics.inlet import Inlet

        lo, hi = self.domain_lo, self.domain_hi
        if lo is not None and hi is not None and any(a >= b for a, b in zip(lo, hi)):
            raise InvalidValue("domain_hi", list(hi), f"the domain box is empty: domain_lo = {list(lo)}; "
                               "allowed: domain_hi > domain_lo along every axis")
        tol = 1e-9 * self.dx

        def outside(points) -> str | None:
            for x in points:
                for axis, v in enumerate(x):
                    if lo is not None and v < lo[axis] - tol:
                        return f"{v:g} < domain_lo[{axis}] = {lo[axis]:g}"
                    if hi is not None and v > hi[axis] + tol:
                        return f"{v:g} > domain_hi[{axis}] = {hi[axis]:g}"
            return None

        for i, body in enumerate(models):
            if isinstance(body, FluidBlock):
                far = tuple(a + s for a, s in zip(body.lo, body.size))
                why = outside([body.lo, far])
                if why:
                    raise InvalidValue(("bodies", i, "lo"), list(body.lo), f"fluid block {body.label()!r} "
                                       f"[lo, lo + size] leaves the domain ({why}); its particles would be "
                                       "lost at once; allowed: inside [domain_lo, domain_hi]")
            if not isinstance(body, Inlet):
                continue
            for key in ("a", "b"):
                why = outside([getattr(body, key)])
                if why:
                    raise InvalidValue(("bodies", i, key), list(getattr(body, key)), f"inlet {body.label()!r}: "
                                       f"the gate end {key} lies outside the domain ({why}); allowed: inside "
                                       "[domain_lo, domain_hi]")
            # points of the gate, its ends pulled in by dx/2: a gate may end on a wall face
            a, b, w = np.asarray(body.a, float), np.asarray(body.b, float), body.width()
            inset = min(0.5 * self.dx, 0.25 * w) / w
            gate = np.stack([a + t * (b - a) for t in np.linspace(inset, 1.0 - inset, 5)], axis=1)
            for j, wall in enumerate(models):
                if isinstance(wall, (Tank, SolidBlock)) and wall.dim == 2 and wall.inside(gate, self.dx).any():
                    raise InvalidValue(("bodies", i), NO_VALUE, f"inlet {body.label()!r}: the gate a = "
                                       f"{list(body.a)}, b = {list(body.b)} lies (partly) inside the solid of "
                                       f"bodies[{j}] ({wall.label()}), so its fluid would start in the wall; "
                                       "allowed: a gate in the fluid region or on a wall face")

    #: the validated bodies, built once: geometry bodies cache their outlines (CAD files are
    #: read once per scene, not once per call)
    _bodies: list | None = PrivateAttr(None)

    @property
    def dim(self) -> int:
        return self.bodies()[0].dim

    def gravity_vector(self):
        return (0.0,) * (self.dim - 1) + (-float(self.gravity),)

    def bodies(self):
        from sphkit.scene import validate_bodies

        if self._bodies is None:
            self._bodies = validate_bodies(self.bodies_)
        return self._bodies

    def expected_speed(self):
        return float(self.speed)

    def reference_depth(self):
        return float(self.depth)

    def metrics(self):
        """A :class:`~sphkit.analysis.case_metrics.CavityFilling` per cavity body, and the
        mass balance when the scene has inlets."""
        bodies = self.bodies()
        out = [{"kind": "cavity_filling", "body": b.label()} for b in bodies if b.kind == "cavity"]
        if any(b.role == "source" for b in bodies):
            out.append({"kind": "mass_balance"})
        return out

    def hydrostatic_depth(self, pos):
        if self.surface is None:
            return np.zeros(pos.shape[1])
        return np.clip(self.surface - pos[-1], 0.0, None)

    def domain(self, margin):
        from sphkit.scene import bounding_box

        lo, hi = bounding_box(self.bodies(), self.dx)
        lo = tuple(x - margin for x in lo)
        hi = tuple(x + margin for x in hi[:-1]) + (hi[-1] + margin + self.headroom,)
        return (self.domain_lo or lo), (self.domain_hi or hi)
