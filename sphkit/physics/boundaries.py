"""Solid boundary models (slot ``boundary``).

A boundary model decides how the wall surfaces of a case are turned into particles (which
layers, at which offsets, with which tags) and which wall terms the passes compile. Only the
selected model's code is generated: a model contributes :class:`~sphkit.physics.wcsph.Term`
objects (rates-pass snippets, extra passes in named phases) for what its options select.

Models:

``dummy``            layers of fixed dummy particles (tag DUMMY) at (k + ½)dx behind the face,
                     the fluid lattice continued. Wall pressure by the continuity equation (DBC,
                     Crespo et al. 2007) or by the extrapolation of Adami, Hu & Adams (2012);
                     optional no-slip ghost velocity (Adami et al. 2012) in the viscous term.
``repulsive``        one row of REPULSIVE particles dx/2 behind the face (resting fluid r0 = dx
                     from it) exerting the Lennard-Jones-like force of Monaghan (1994) on fluid;
                     no SPH interaction.
``coupled_dynamic``  the coupled dynamic solid boundary treatment (CDSBT) of Liu, Shao & Chang
                     (2012) and Shao et al. (2012): a REPULSIVE row on the face exerting a soft,
                     kernel-shaped force within Δd = dx/2 (the resting distance of the fluid),
                     plus dummy layers behind it that enter the fluid sums.

Both wall forces vanish on fluid at rest on the lattice: their cut-off (r0, Δd) equals the
distance of the first fluid row from the repulsive row, as in the layouts of Monaghan (1994)
and Liu, Shao & Chang (2012), so they act only on fluid that approaches the wall.

Units: SI throughout (m, s, kg m-3, Pa); force functions return the coefficient F [s-2] of the
acceleration a_i = F(r) x_ij [m s-2] of fluid particle i due to wall particle j.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

import numpy as np
from numba import njit
from pydantic import Field, model_validator

from sphkit.config.base import Component
from sphkit.geometry.lattice import WallLayer, dummy_layers
from sphkit.particles import DUMMY, REPULSIVE
from sphkit.plugins import hookimpl

JIT = dict(cache=True, error_model="numpy", fastmath=False, inline="always")

#: the wall-field pre-pass (Adami pressure, ghost velocity, Shepard-interpolated fields)
WALL_PASS = "wall_fields_pass"


# ----------------------------------------------------------------------------- forces
@njit(**JIT)
def lj_force(r, lp):
    """Monaghan (1994) JCP 110:399 (as in Liu & Liu 2003, "Smoothed Particle Hydrodynamics", and
    their ``ext_force.f``):

        f_ij = D [(r0/r)^p1 − (r0/r)^p2] x_ij / r²  for r < r0, 0 otherwise, p1 = 12, p2 = 4.

    ``lp = (D [m² s-2], r0 [m])``. Returns F(r) [s-2] with a_i = F x_ij; F(r0) = 0, so the
    force is continuous at the cut-off, and F > 0 (repulsive) for r < r0. The integer powers
    are written as products.
    """
    # selects instead of branches, so that the fluid pair loop it is inlined into vectorises
    r0 = lp[1]
    inside = r < r0 and r > 0.0
    rs = r if inside else r0  # any r in (0, r0] keeps the unselected lane finite
    s = r0 / rs
    s2 = s * s
    s4 = s2 * s2
    s12 = s4 * s4 * s4
    return lp[0] * (s12 - s4) / (rs * rs) if inside else 0.0


@njit(**JIT)
def cdsbt_force(r, cp):
    """Soft repulsive force of the coupled dynamic solid boundary treatment (Liu, Shao & Chang
    2012, Sci. China Tech. Sci. 55:244; as restated by Chalk et al. 2020):

        F_ij = 0.01 c0² χ(r) f(η) x_ij / r²,  η = r / (0.75 h),
        χ = 1 − r/Δd (r < Δd), 0 otherwise;
        f = 2/3 (η ≤ 2/3), 2η − 1.5η² (2/3 < η ≤ 1), 0.5 (2 − η)² (1 < η < 2), 0 (η ≥ 2).

    ``cp = (0.01 c0² [m² s-2], 1/Δd [1/m], 1/(0.75 h) [1/m])`` (inverses, so that the pair
    loop does one division here, 1/r², not three: divisions and square roots are what limit
    that loop). Returns F(r) [s-2] with
    a_i = F x_ij. f is continuous (f(2/3) = 2/3, f(1) = ½, f(2) = 0) and χ(Δd) = 0, so F is
    continuous in r and vanishes beyond min(Δd, 1.5 h).
    """
    # selects instead of branches, so that the fluid pair loop it is inlined into vectorises
    chi = max(1.0 - r * cp[1], 0.0)
    eta = r * cp[2]
    t = max(2.0 - eta, 0.0)
    f = 0.5 * t * t
    f = 2.0 * eta - 1.5 * eta * eta if eta <= 1.0 else f
    f = 2.0 / 3.0 if eta <= 2.0 / 3.0 else f
    inv_r2 = 1.0 / (r * r) if r > 0.0 else 0.0
    return cp[0] * chi * f * inv_r2


# ----------------------------------------------------------------------------- generated code
def _repulsive_pair(func: str, params: str) -> str:
    """``fluid_pair_pre`` snippet: a REPULSIVE neighbour adds its force and takes no part in
    the SPH sums (``m_j = 0``: each sum term carries m_j). The force functions return 0 beyond
    their cut-off and at r = 0, so the snippet is branch-free-safe."""
    return f"""
wall_row = tag[j] == REPULSIVE
fr = {func}(r, {params}) if wall_row else 0.0
acc_i[k] += fr * x_ij[k]
m_j = 0.0 if wall_row else m_j
"""


def _wall_pass(i_filter: str, pressure: str, gravity: bool, ghost_velocity: bool, clamp: bool,
               dim: int, periodic: tuple[float, ...] = ()):
    """A ``wall_fields`` pass over wall particles (``i_filter``) summing their fluid neighbours.

    ``pressure``: "" (leave p, ρ alone), "shepard" (p_w = Σ p_f W / Σ W) or, with ``gravity``,
    Adami's extrapolation p_w = [Σ p_f W + g·Σ ρ_f x_wf W] / Σ W; then ρ_w = EOS⁻¹(p_w) and
    p_w/ρ_w², so that the rates pass of the same evaluation reads them.
    ``ghost_velocity``: wall_vel = 2 v_wall − Σ v_f W / Σ W (Adami et al. 2012).
    A wall particle without fluid neighbours gets p = 0, ρ = ρ0, wall_vel = v_wall. Returns
    (source, args). The kernel normalisation cancels in every ratio, so only w(q) is used.
    """
    from sphkit.physics.wcsph import grid_args, neighbour_pass

    args = ["pos", "vel", "rho", "p", "pr2", "tag", *grid_args(dim), "kp", "ep"]
    setup = ["sw = 0.0"]
    pair = ["w = kernel_w(r * kp[0])", "sw += w"]
    ok, none = [], []
    if pressure:
        setup.append("sp = 0.0")
        pair.append("sp += p[j] * w")
        expr = "sp"
        if gravity:
            args += ["g"]
            setup += ["sg[k] = 0.0"]
            # x_wf = x_w − x_f = x_ij since i is the wall particle
            pair += ["sg[k] += rho[j] * x_ij[k] * w"]
            expr = "sp + dot(g, sg)"
        floor = "0.0" if clamp else "eos_pressure(0.5 * ep[0], ep)"
        ok += [f"pw = max(({expr}) / sw, {floor})", "rw = eos_density(pw, ep)", "p[i] = pw",
               "rho[i] = rw", "pr2[i] = pw / (rw * rw)"]
        none += ["p[i] = 0.0", "rho[i] = ep[0]", "pr2[i] = 0.0"]
    if ghost_velocity:
        args.append("wall_vel")
        setup += ["sv[k] = 0.0"]
        pair += ["sv[k] += vel[k, j] * w"]
        ok += ["wall_vel[k, i] = 2.0 * vel[k, i] - sv[k] / sw"]
        none += ["wall_vel[k, i] = vel[k, i]"]
    pair_src = "if tag[j] == FLUID:\n" + "".join(f"    {s}\n" for s in pair)
    final = ("if sw > 0.0:\n" + "".join(f"    {s}\n" for s in ok)
             + "else:\n" + "".join(f"    {s}\n" for s in none))
    args = tuple(args)
    return neighbour_pass(WALL_PASS, args, "\n".join(setup), pair_src, final, i_filter=i_filter,
                          dim=dim, periodic=periodic), args


def _no_slip_code() -> str:
    """``fluid_visc_velocity`` snippet: a wall neighbour's velocity in the viscous term is its
    ghost velocity ``wall_vel`` (Adami et al. 2012)."""
    return """
fluid_j = tag[j] == FLUID
vv_ij[k] = v_ij[k] if fluid_j else v_i[k] - wall_vel[k, j]
"""


# ----------------------------------------------------------------------------- models
class Boundary(Component):
    """Base of every boundary model."""

    slot: ClassVar[str] = "boundary"
    #: tags this model registers beyond the built-in DUMMY/REPULSIVE (name → whether its
    #: particles enter the SPH sums of fluid neighbours); a WallLayer may then carry the name
    tags: ClassVar[dict[str, bool]] = {}

    def n_layers(self, support_radius: float, dx: float) -> int:
        """Number of wall-particle rows per wall (the face row included, if any)."""
        raise NotImplementedError

    def wall_layers(self, support_radius: float, dx: float) -> list:
        """The :class:`~sphkit.geometry.lattice.WallLayer` list a case turns into particles."""
        raise NotImplementedError

    def wall_density_floor(self, rho0: float) -> float:
        """Lower bound [kg m-3] the integrators keep on the density of continuity-evolved wall
        particles (tag DUMMY) after every update; −∞ = none."""
        return -math.inf

    def wall_volume_floor_of(self, rho0: float) -> float:
        """Least density [kg m-3] with which the kernel-gradient correction (volume m/ρ) and the
        density filters (a neighbour's volume and density) take this model's wall particles;
        −∞ = their own density."""
        return -math.inf


_DRY_START_DOC = (
    "continuity-evolved walls start at the hydrostatic density minus ρ0 Σ_j dx^d W(x_w − x_j) over the "
    "lattice sites on the fluid side that hold no fluid at the start, so that a wall that fluid "
    "reaches later reads ρ0 once the fluid rests on the lattice next to it; their pressure is then "
    "clamped, p(max(ρ, ρ0)), not their density. false = they start at the hydrostatic density "
    "(ρ0 where dry) and gain the density of the fluid that arrives, about 0.2–0.5 ρ0, which pushes "
    "it off, by 2 dx beside an inflow at 2 m/s [-]")


def dry_site_density(wall_pos: np.ndarray, occupied: np.ndarray, solid, lo, hi, dx: float,
                     kernel, h: float) -> np.ndarray:
    """Σ_j dx^d W(x_w − x_j) [-] for each wall particle x_w of ``wall_pos`` (d, n) [m] over the
    dry lattice sites x_j = (i + ½)dx in the box ``lo``–``hi`` [m]: those where ``solid``
    (points (d, m) → mask of points in wall material) is false and that no particle of
    ``occupied`` (d, k) [m] (the fluid and an inlet's buffer at the start) sits on (within
    dx/4). ``kernel``: the kernel component, ``h`` [m] its smoothing length."""
    dim = wall_pos.shape[0]
    axes = [np.arange(math.ceil(lo[a] / dx - 0.5), math.floor(hi[a] / dx - 0.5) + 1) for a in range(dim)]
    shape = tuple(len(ax) for ax in axes)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(dim, -1)
    sites = (grid + 0.5) * dx
    dry = ~solid(sites)
    if occupied.size:
        k = np.rint(occupied / dx - 0.5).astype(np.int64)
        on_site = np.all(np.abs(occupied - (k + 0.5) * dx) < 0.25 * dx, axis=0)
        k -= np.array([ax[0] for ax in axes])[:, None]
        inside = on_site & np.all((k >= 0) & (k < np.array(shape)[:, None]), axis=0)
        dry.reshape(shape)[tuple(k[:, inside])] = False
    dry = dry.reshape(shape)
    reach = int(math.ceil(kernel.support * h / dx)) + 1
    offsets = np.stack(np.meshgrid(*([np.arange(-reach, reach + 1)] * dim), indexing="ij"), axis=0).reshape(dim, -1)
    out = np.zeros(wall_pos.shape[1])
    first = np.array([ax[0] for ax in axes])[:, None, None]
    base = np.rint(wall_pos / dx - 0.5).astype(np.int64) - first[:, :, 0]
    radius = kernel.support * h
    chunk = max(64, 2 ** 20 // offsets.shape[1])  # bounded memory: about 10^6 sites at a time
    for start in range(0, wall_pos.shape[1], chunk):
        idx = base[:, start:start + chunk, None] + offsets[:, None, :]
        valid = np.all((idx >= 0) & (idx < np.array(shape)[:, None, None]), axis=0)
        idx = np.where(valid, idx, 0)
        r = np.sqrt((((idx + first + 0.5) * dx - wall_pos[:, start:start + chunk, None]) ** 2).sum(axis=0))
        use = valid & dry[tuple(idx)] & (r < radius)
        w = np.zeros(r.shape)
        w[use] = kernel.w(r[use], h, dim)
        out[start:start + chunk] = w.sum(axis=1) * dx ** dim
    return out


def _auto_layers(layers, support_radius: float, dx: float) -> int:
    # lattice rows at (k + ½)dx, k = 0 … n−1, reach (n − ½)dx behind the face: n = ⌈support/dx⌉
    # rows give a fluid particle at the face (y → 0) its full support
    if layers == "auto":
        return int(math.ceil(support_radius / dx - 1e-9))
    return int(layers)


class Dummy(Boundary):
    """Fixed dummy wall particles (tag DUMMY) filling the kernel support behind each face.

    Layout: ``layers`` lattice rows at (k + ½)dx behind the face, the fluid lattice (whose
    first row sits dx/2 inside the face) continued, corners included.

    ``pressure``:

    * ``continuity`` (default): dynamic boundary particles (DBC), Crespo, Gómez-Gesteira &
      Dalrymple (2007) CMC 5:173: the wall density evolves by the continuity equation (fluid
      neighbours only) and the pressure follows the same equation of state.
    * ``adami``: Adami, Hu & Adams (2012) JCP 231:7057, in a ``wall_fields`` pass after
      the pressure pass: p_w = [Σ_f p_f W_wf + (g − a_w)·Σ_f ρ_f x_wf W_wf] / Σ_f W_wf with
      a_w = 0 (fixed walls), x_wf = x_w − x_f, and ρ_w = EOS⁻¹(p_w) from the same equation of state. A wall
      particle without fluid neighbours gets p = 0, ρ = ρ0. The walls are then not evolved by
      continuity.

    Wall particles enter the fluid's continuity and momentum sums like fluid particles.
    ``clamp`` keeps walls from attracting fluid: with ``continuity`` by ``clamp_at``; with
    ``adami`` p_w ≥ 0 (without clamp, p_w ≥ p(ρ0/2) so that the inverse EOS stays defined).

    ``clamp_at`` (``continuity`` with ``clamp`` only):

    * ``state`` (default): ρ_wall ← max(ρ_wall, ρ0) after every integrator update (DualSPHysics
      ``ComputeSymplecticCorr``, "to prevent absorption of fluid particles by boundaries").
    * ``pressure``: the wall density evolves unclamped and its pressure is p(max(ρ_wall, ρ0)),
      the Hughes & Graham (2010) J. Hydraul. Res. 48:105 correction as PySPH 1.0b2
      applies it (``TaitEOSHGCorrection`` clamps the density it evaluates, and its
      ``WCSPHStep`` corrector starts again from the unclamped density of the step's start). A
      wall that fluid has pulled on (Dρ < 0) then stays below ρ0 and must be compressed back
      before it pushes (measurements: docs/physics.md §8.1). Offered to reproduce PySPH's
      scheme.

    ``velocity`` (the wall velocity seen by the viscous term only):

    * ``free_slip`` (default): the wall particles' own velocity (0 for fixed walls), the DBC
      treatment; no ghost velocity. Note that this is not Adami's strict free slip (which drops
      the wall–fluid viscous interaction): artificial viscosity still damps approaching pairs.
    * ``no_slip``: Adami et al. (2012), v_w = 2 v_wall − Σ_f v_f W_wf / Σ_f W_wf,
      computed in the same pre-pass into the per-particle array ``wall_vel``.
    """

    kind: Literal["dummy"] = "dummy"
    layers: Annotated[int, Field(ge=1, le=12)] | Literal["auto"] = Field(
        "auto", description="layers of wall particles behind each face [-]; 'auto' fills the "
        "kernel support: ceil(support radius / dx)"
    )
    clamp: bool = Field(True, description="continuity: clamp wall density at ρ0 from below "
                        "(see clamp_at); adami: clamp wall pressure at 0 from below [-]")
    clamp_at: Literal["state", "pressure"] = Field(
        "state", description="continuity with clamp: 'state' = keep the wall density ≥ ρ0 after "
        "every update (DualSPHysics); 'pressure' = the density evolves unclamped, its pressure "
        "is p(max(ρ, ρ0)) (Hughes & Graham 2010 as in PySPH's TaitEOSHGCorrection)"
    )
    pressure: Literal["continuity", "adami"] = Field(
        "continuity", description="how wall pressure is obtained: 'continuity' = EOS of the "
        "wall density evolved by the continuity equation (DBC, Crespo et al. 2007); 'adami' = "
        "extrapolated from the fluid with the hydrostatic correction (Adami et al. 2012)"
    )
    velocity: Literal["free_slip", "no_slip"] = Field(
        "free_slip", description="wall velocity in the viscous term: 'free_slip' = the wall's "
        "own velocity; 'no_slip' = Adami et al. (2012) ghost velocity 2 v_wall − ṽ_fluid"
    )
    dry_start: bool = Field(False, description="pressure: continuity with clamp_at: pressure only: "
                            + _DRY_START_DOC)

    @model_validator(mode="after")
    def _clamp_at_needs_continuity(self):
        if self.clamp_at == "pressure" and self.pressure != "continuity":
            raise ValueError(f"clamp_at = 'pressure' applies to pressure: continuity only, got "
                             f"pressure: {self.pressure!r} (adami walls clamp their pressure "
                             "with clamp: true); allowed with adami: clamp_at: state")
        if self.dry_start and not (self.pressure == "continuity" and self.clamp and self.clamp_at == "pressure"):
            raise ValueError(f"dry_start = true needs pressure: continuity, clamp: true and clamp_at: pressure "
                             f"(a density floor would undo the start), got pressure: {self.pressure!r}, "
                             f"clamp: {self.clamp}, clamp_at: {self.clamp_at!r}")
        return self

    def wall_density_floor(self, rho0):
        if self.clamp and self.pressure == "continuity" and self.clamp_at == "state":
            return rho0
        return -math.inf

    def wall_volume_floor_of(self, rho0):
        # a dry-started wall's density is offset by its dry kernel sum: below ρ0 it is no
        # fluid density to interpolate (its pressure reads it as ρ0 too)
        return rho0 if self.dry_start else -math.inf

    def wcsph_terms(self, scales):
        adami = self.pressure == "adami"
        no_slip = self.velocity == "no_slip"
        terms = []
        if adami or no_slip:
            terms.append(_dummy_wall_fields_term(adami, no_slip, self.clamp, scales.dim, scales.periodic))
        if not adami:
            terms.append(_dummy_continuity_term(self.clamp and self.clamp_at == "pressure"))
        return terms

    def n_layers(self, support_radius, dx):
        return _auto_layers(self.layers, support_radius, dx)

    def wall_layers(self, support_radius, dx):
        # lattice layers at (k + ½)dx behind the face: the fluid lattice continued
        return dummy_layers(self.n_layers(support_radius, dx), dx, DUMMY)


def _dummy_wall_fields_term(adami: bool, no_slip: bool, clamp: bool, dim: int, periodic: tuple[float, ...] = ()):
    """Term of :class:`Dummy` walls with a ``wall_fields`` pass over DUMMY particles: Adami's
    wall pressure and density (``adami``; p_w ≥ 0 with ``clamp``, else p_w ≥ p(ρ0/2)) and/or
    the no-slip ghost velocity ``wall_vel`` in the viscous term (``no_slip``), Adami, Hu &
    Adams (2012) JCP 231:7057; ``dim`` the dimension of the pass, ``periodic`` the periods
    [m] of its axes (0: not periodic)."""
    from sphkit.physics.wcsph import PassSpec, Term

    src, args = _wall_pass("tag[i] == DUMMY", "adami" if adami else "", gravity=adami,
                           ghost_velocity=no_slip, clamp=clamp, dim=dim, periodic=periodic)
    what = []
    if adami:
        what.append("p_w = [Σ_f p_f W + g·Σ_f ρ_f x_wf W]/Σ_f W, ρ_w = EOS⁻¹(p_w) "
                    f"(Adami et al. 2012{', p_w ≥ 0' if clamp else ''})")
    if no_slip:
        what.append("ghost velocity v_w = 2 v_wall − Σ_f v_f W/Σ_f W (Adami et al. 2012)")
    return Term(
        name="adami_walls" if adami else "no_slip_walls",
        description="no-slip wall velocity in the viscous term" if no_slip else "",
        args=("wall_vel",) if no_slip else (),
        arrays={"wall_vel": (True, np.float64)} if no_slip else {},
        code={"fluid_visc_velocity": _no_slip_code()} if no_slip else {},
        branch_free=True,  # a velocity only, multiplied by m_j f x_ij
        passes=(PassSpec("wall fields", WALL_PASS, src, args, "wall_fields",
                         "dummy walls: " + "; ".join(what)),),
    )


def _dummy_continuity_term(pressure_clamp: bool, name: str = "dummy_walls"):
    """Term of walls whose DUMMY density is continuity-evolved (DBC, Crespo et al. 2007); with
    ``pressure_clamp`` their pressure is p(max(ρ, ρ0)) with ρ unclamped (Hughes & Graham
    2010), at the pressure pass's ``pressure_rho`` insertion point."""
    from sphkit.physics.wcsph import Term

    return Term(
        name=name, continuity_tags=("DUMMY",),
        code={"pressure_rho": "rhoe = max(rhoe, ep[0]) if tag_i == DUMMY else rhoe"}
        if pressure_clamp else {},
        pressure_description="walls: p = p(max(ρ, ρ0)), ρ unclamped (Hughes & Graham 2010)"
        if pressure_clamp else "",
    )


class Repulsive(Boundary):
    """Repulsive boundary particles, Monaghan (1994) JCP 110:399 (Liu & Liu 2003).

    One row of REPULSIVE particles per wall, ``offset`` behind the face, exerts on every fluid
    particle within r0 the Lennard-Jones-like acceleration (:func:`lj_force`)
    f_ij = D [(r0/r)^12 − (r0/r)^4] x_ij / r². The wall particles take no part in the SPH sums
    (the fluid near a wall has a truncated kernel support), carry no pressure (p = 0) and do
    not move.

    Layout (``offset = 0.5``, ``r0 = 1.0``, in dx): as in Monaghan's layout, the fluid at rest
    sits r0 from the row, where F(r0) = 0, so the force acts only on fluid that comes closer
    than its resting position. sphkit's first fluid row is dx/2 inside the face, so the row
    sits dx/2 *behind* the face (where the first dummy row of the other models sits), at
    offset + ½ = 1 dx = r0 from the resting fluid; the face is r0/2 from the row, where
    (r0/r)^12 = 4096: fluid does not cross it. The rule for any other choice is
    r0 = offset + ½ (row on the face: r0 = ½). r0 must not exceed the kernel support.

    Defaults:

    * ``D = 'auto'`` = U² [m² s-2], U = c0/10, the speed at Mach 0.1 (the WCSPH rule
      c0 ≈ 10 U_max, Monaghan 1994), the case's expected maximum speed when ``eos.c0`` is
      'auto' with the default c0_factor = 10 (Liu & Liu 2003: D "in the same scale as the
      square of the largest velocity"). Fluid arriving head-on at U stops at r = 0.82 r0, well
      outside the face (0.5 r0); a larger D only stiffens the wall. The contact oscillation
      ω = √(8D)/r0 is resolved by Δt = cfl·h/c0: ωΔt = 0.25·√8/10·h/r0 = 0.14 at h = 2 dx for
      every c0 and dx, and ωΔt, not D itself, is what matters (derivation, and why not
      Monaghan's 5gH: docs/physics.md §12).
    * ``spacing = 0.5`` dx along the row: with spacing dx (and r0 = dx) a fluid particle
      midway between two row particles is repelled only below 0.87 dx, so the barrier is
      corrugated; dx/2 (as for the wall row of Chalk et al. 2020) gives a nearly uniform one.

    No wall particle is in the fluid's sums, so within one support of a wall the pressure term
    pushes the fluid into the wall and the force of the row alone holds it: use
    ``coupled_dynamic`` or ``dummy`` where pressure near a wall matters. Measurements of the
    layouts, strengths and spacings: docs/physics.md §8.3.
    """

    kind: Literal["repulsive"] = "repulsive"
    D: Annotated[float, Field(gt=0)] | Literal["auto"] = Field(
        "auto", description="force strength D [m2 s-2]; 'auto' = (c0/10)², the square of the "
        "expected maximum speed")
    r0: float = Field(1.0, gt=0, le=4.0, description="cut-off distance r0 in units of dx [-]")
    offset: float = Field(0.5, ge=0.0, le=4.0, description="distance of the repulsive row behind "
                          "the wall face, in units of dx [-]; resting fluid is (offset + ½) dx from it")
    spacing: float = Field(0.5, gt=0.05, le=2.0,
                           description="spacing of the repulsive particles along the face, in units of dx [-]")

    def strength(self, scales) -> float:
        """D [m² s-2] for a scene with these scales."""
        if self.D != "auto":
            return float(self.D)
        u = scales.c0 / 10.0
        return u * u

    def force_params(self, scales) -> tuple[float, float]:
        """``lp`` of :func:`lj_force`: (D [m² s-2], r0 [m])."""
        return (self.strength(scales), float(self.r0) * scales.dx)

    def wcsph_terms(self, scales):
        from sphkit.physics.wcsph import Term, import_line

        lp = self.force_params(scales)
        return [Term(
            name="repulsive_walls",
            description=f"Lennard-Jones wall force (Monaghan 1994; D = {lp[0]:.4g} m2/s2, "
                        f"r0 = {self.r0:g} dx, p1 = 12, p2 = 4); wall particles not in the SPH sums",
            imports=(import_line(__name__, "lj_force", "lj_force"),),
            dependencies=(__name__,),
            args=("ljp",),
            params={"ljp": lp},
            code={"fluid_pair_pre": _repulsive_pair("lj_force", "ljp")},
            branch_free=True,
            pair_near_tags=("REPULSIVE",),
        )]

    def n_layers(self, support_radius, dx):
        return 1

    def wall_layers(self, support_radius, dx):
        if self.r0 * dx > support_radius * (1 + 1e-12):
            raise ValueError(f"boundary.r0 = {self.r0} dx exceeds the kernel support "
                             f"{support_radius / dx:.3g} dx; the force would be truncated")
        return [WallLayer(float(self.offset) * dx, float(self.spacing) * dx, REPULSIVE)]


class CoupledDynamic(Boundary):
    """Coupled dynamic solid boundary treatment (CDSBT), Liu, Shao & Chang (2012) Sci. China
    Tech. Sci. 55:244; Shao, Li, Liu & Liu (2012) Comput. Struct. 100–101:18.

    * One row of REPULSIVE particles on the face (offset 0, spacing ``repulsive_spacing``)
      exerts the soft kernel-shaped force F = 0.01 c0² χ(r) f(η) x_ij/r² (:func:`cdsbt_force`)
      on approaching fluid particles.
    * ``layers`` rows of DUMMY particles behind it at (k + ½)dx, k = 0 … n−1 (the fluid lattice
      continued around the corners), fill the kernel support and enter the fluid's continuity
      and momentum sums like fluid particles (velocity 0).

    With the dummy rows at (k + ½)dx (not k·dx, which would put solid dx/2 into the first fluid
    row's volume) a wall particle stands for exactly the solid behind the face and the wall has
    the fluid's number density. The repulsive row is therefore *not* in the SPH sums: adding it
    would put 1 + dx/spacing rows in the first dx behind the face, an over-dense wall (layout
    choices: docs/physics.md §12). Its fields are estimated all the same (the "field functions of virtual solid particles" of the CDSBT
    abstract): p = Shepard interpolation Σ_f p_f W/Σ_f W of the fluid, ρ = EOS⁻¹(p), in the
    ``wall_fields`` pass, in both ``dummy_fields`` modes (integrators evolve only DUMMY density,
    and these values are only read out, e.g. as the pressure on the face).

    ``dummy_fields``:

    * ``continuity`` (default): DBC-like, the dummies' density evolves by the continuity
      equation over their fluid neighbours, p = EOS(ρ), ρ ≥ ρ0 if ``clamp``.
    * ``interpolate``: p_D = Σ_f p_f W_Df / Σ_f W_Df (Adami's formula without the gravity term),
      ρ_D = EOS⁻¹(p_D); p ≥ 0 if ``clamp``; p = 0, ρ = ρ0 without fluid neighbours.
    * ``adami``: Adami, Hu & Adams (2012) JCP 231:7057, eq. 27 with a_w = 0, for the dummies and
      the repulsive row: p_D = [Σ_f p_f W_Df + g·Σ_f ρ_f x_Df W_Df] / Σ_f W_Df, ρ_D = EOS⁻¹(p_D);
      p ≥ 0 if ``clamp``. The dummies then carry the fluid's pressure continued into the wall,
      so their pressure is a wall load (docs/validation.md, "Dam-break impact on the far wall").

    ``cutoff`` Δd = 0.5 dx (default), the resting distance of the first fluid row from the face
    row, so χ = 0 at rest and the force acts only on fluid that approaches closer than its
    resting position, as in the layout of Liu, Shao & Chang (Δd the initial particle spacing
    [M], resting fluid Δd from the boundary particles; cf. Liu & Liu's r0 = dx/2 for fluid dx/2
    from their boundary row). Chalk et al. (2020) use 1.5 dx (face spacing dx/2). With Δd = dx
    or 1.5 dx the force acts on fluid at rest (≈ 1.05 or 1.66 × 0.01 c0²/dx on a first-row
    particle, 26 g in the tank) and pushes it off the wall, where the dummy walls were already
    holding it (measurements of the cut-offs: docs/physics.md §8.4).
    ``repulsive_spacing`` = 0.5 dx (Chalk et al. 2020: "dummy and repulsive particles at the
    wall boundary ... spaced apart by Δx/2") keeps the force field along the face smooth.
    """

    kind: Literal["coupled_dynamic"] = "coupled_dynamic"
    layers: Annotated[int, Field(ge=1, le=12)] | Literal["auto"] = Field(
        "auto", description="dummy rows behind each face [-]; 'auto' fills the kernel support: "
        "ceil(support radius / dx)")
    cutoff: float = Field(0.5, gt=0, le=3.0, description="cut-off Δd of χ = 1 − r/Δd, in units of dx [-]; "
                          "0.5 = the resting distance of the first fluid row from the face row")
    repulsive_spacing: float = Field(0.5, gt=0.05, le=2.0,
                                     description="spacing of the repulsive row on the face, in units of dx [-]")
    dummy_fields: Literal["continuity", "interpolate", "adami"] = Field(
        "continuity", description="dummy density/pressure: 'continuity' = evolved by the "
        "continuity equation (DBC-like); 'interpolate' = Shepard-interpolated fluid pressure, "
        "ρ = EOS⁻¹(p); 'adami' = the same with Adami's hydrostatic term g·Σ ρ_f x_Df W / Σ W")
    clamp: bool = Field(True, description="continuity: clamp dummy density at ρ0 from below "
                        "(with dry_start: their pressure, p(max(ρ, ρ0))); interpolate, adami: clamp "
                        "interpolated pressure at 0 from below [-]")
    dry_start: bool = Field(False, description="dummy_fields: continuity with clamp only: " + _DRY_START_DOC)

    @model_validator(mode="after")
    def _dry_start_needs_continuity(self):
        if self.dry_start and not (self.dummy_fields == "continuity" and self.clamp):
            raise ValueError(f"dry_start = true needs dummy_fields: continuity and clamp: true, got "
                             f"dummy_fields: {self.dummy_fields!r}, clamp: {self.clamp}")
        return self

    def wall_density_floor(self, rho0):
        return rho0 if self.clamp and self.dummy_fields == "continuity" and not self.dry_start else -math.inf

    def wall_volume_floor_of(self, rho0):
        return rho0 if self.dry_start else -math.inf

    def force_params(self, scales) -> tuple[float, float, float]:
        """``cp`` of :func:`cdsbt_force`: (0.01 c0² [m² s-2], 1/Δd [1/m], 1/(0.75 h) [1/m])."""
        return (0.01 * scales.c0 * scales.c0, 1.0 / (float(self.cutoff) * scales.dx), 1.0 / (0.75 * scales.h))

    def wcsph_terms(self, scales):
        from sphkit.physics.wcsph import Term, import_line

        cp = self.force_params(scales)
        interp = self.dummy_fields != "continuity"
        return [Term(
            name="coupled_dynamic_walls",
            description=f"CDSBT soft wall force 0.01 c0² χ f(η) x/r² (Liu, Shao & Chang 2012; "
                        f"Δd = {self.cutoff:g} dx); repulsive row not in the SPH sums",
            imports=(import_line(__name__, "cdsbt_force", "cdsbt_force"),),
            dependencies=(__name__,),
            args=("cdp",),
            params={"cdp": cp},
            code={"fluid_pair_pre": _repulsive_pair("cdsbt_force", "cdp")},
            branch_free=True,
            pair_near_tags=("REPULSIVE",),
            passes=(_cdsbt_wall_fields_pass(interp, self.clamp, scales.dim, scales.periodic,
                                            gravity=self.dummy_fields == "adami"),),
            continuity_tags=() if interp else ("DUMMY",),
        )] + ([_dummy_continuity_term(True, name="coupled_dynamic_dry_start")] if self.dry_start else [])

    def n_dummy_layers(self, support_radius, dx) -> int:
        return _auto_layers(self.layers, support_radius, dx)

    def n_layers(self, support_radius, dx):
        return 1 + self.n_dummy_layers(support_radius, dx)

    def wall_layers(self, support_radius, dx):
        face = WallLayer(0.0, float(self.repulsive_spacing) * dx, REPULSIVE)
        return [face, *dummy_layers(self.n_dummy_layers(support_radius, dx), dx, DUMMY)]


def _cdsbt_wall_fields_pass(interpolate: bool, clamp: bool, dim: int, periodic: tuple[float, ...] = (),
                            gravity: bool = False):
    """The ``wall_fields`` pass of :class:`CoupledDynamic`: p = Σ_f p_f W/Σ_f W (Shepard
    interpolation of the fluid pressure) or, with ``gravity``, Adami et al. (2012) eq. 27
    p = [Σ_f p_f W + g·Σ_f ρ_f x_wf W]/Σ_f W; ρ = EOS⁻¹(p), for the repulsive face row and,
    with ``interpolate``, the dummies too; p ≥ 0 with ``clamp``; ``dim`` the dimension of the
    pass, ``periodic`` the periods [m] of its axes (0: not periodic)."""
    from sphkit.physics.wcsph import PassSpec

    i_filter = "tag[i] == REPULSIVE or tag[i] == DUMMY" if interpolate else "tag[i] == REPULSIVE"
    src, args = _wall_pass(i_filter, "adami" if gravity else "shepard", gravity=gravity, ghost_velocity=False,
                           clamp=clamp, dim=dim, periodic=periodic)
    who = "repulsive row and dummies" if interpolate else "repulsive row"
    formula = "[Σ_f p_f W + g·Σ_f ρ_f x_wf W]/Σ_f W" if gravity else "Σ_f p_f W/Σ_f W"
    return PassSpec("wall fields", WALL_PASS, src, args, "wall_fields",
                    f"CDSBT {who}: p = {formula}, ρ = EOS⁻¹(p)" + (", p ≥ 0" if clamp else ""))


@hookimpl
def sphkit_add_components(registry):
    registry.add(Dummy)
    registry.add(Repulsive)
    registry.add(CoupledDynamic)
