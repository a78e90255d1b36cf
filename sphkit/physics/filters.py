"""Periodic density re-initialisation (slot ``density_filter``).

An active filter contributes one pass of phase ``filters`` (:class:`~sphkit.physics.wcsph.PassSpec`),
which the engine runs after every ``every``-th step on a fresh neighbour build (phase
``filters``):

``shepard``  zeroth order, ρ_i ← Σ_j m_j W_ij / Σ_j V_j W_ij, V_j = m_j/ρ_j
             (Panizzo 2004; the SPHysics-family Shepard filter).
``mls``      first order, ρ_i ← Σ_j m_j W^MLS_ij, W^MLS_ij = β(x_i)·p_ij W_ij,
             p_ij = (1, x_i − x_j, …), β = A⁻¹(1, 0, …)ᵀ, A = Σ_j V_j W_ij p_ij p_ijᵀ
             (Dilts 1999 IJNME 44:1115; Colagrossi & Landrini 2003 JCP 191:448).

Both sums run over every neighbour j within the kernel support, i itself included (the self
term W(0)); only fluid particles are re-initialised, wall densities are left to the boundary
model. The pass is race-free: a gather loop reads the pre-filter ρ_j of every neighbour and
writes ``rho_filtered``; a second ``prange`` loop in the same compiled function copies it back.

The kernel normalisation σ/h^d cancels in both filters, so the passes use the shape function
w(q) alone; MLS works in the coordinates (x_i − x_j)/R, R the support radius, which leaves ρ_i
unchanged (the first component of A⁻¹b is invariant under diag(1, 1/R, 1/R) scaling) and
keeps A of order one.
"""

from __future__ import annotations

import textwrap
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from sphkit.config.base import Component
from sphkit.plugins import hookimpl


class DensityFilter(Component):
    """Base of every density filter; an active filter contributes a ``filters``-phase pass."""

    slot: ClassVar[str] = "density_filter"


class NoFilter(DensityFilter):
    """No density re-initialisation."""

    kind: Literal["none"] = "none"


def _args(dim: int) -> tuple[str, ...]:
    """Arguments of a filter pass (before the filter's own parameters)."""
    from sphkit.physics.wcsph import grid_args

    return ("pos", "rho", "mass", "tag", *grid_args(dim), "kp", "rho_filtered")


# second loop of a filter pass: copy the gathered densities back (appended to the body of the
# function that ``neighbour_pass`` generates, whose n and sentinel it reuses)
_COPY_BACK = '''
    for i in prange(n):
        if tag[i] == FLUID and cell[i] != sentinel:
            rho[i] = rho_filtered[i]
'''


class PeriodicDensityFilter(DensityFilter):
    """Common options of the summation filters (not a selectable kind itself).

    ``include_walls`` (default True) lets wall particles (every non-fluid tag in the neighbour
    lists: DUMMY, REPULSIVE, INLET) enter the sums with their current mass and density (at least
    the scene's ``wall_volume_floor``: ρ0 for dry-started walls, whose density carries the dry
    offset). This is
    the practice of SPHysics-family codes with their dynamic (DBC) boundary particles, and it
    matches this code's dummy walls: they already enter the fluid's continuity and momentum sums
    as ordinary particles, and their density follows the continuity equation (clamped ≥ ρ0).
    Including them keeps the stencil of a fluid particle next to a wall complete, so the filter
    does not pull the near-wall density towards that of the fluid above it (a hydrostatic
    gradient would otherwise be biased low at the bed). ``include_walls: false`` sums over
    fluid neighbours only, as Panizzo's (2004) filter for a free fluid and PySPH's
    ``density_correction.py`` with the fluid as the only source; use it with a wall model
    whose densities are not meaningful. Shepard's (and MLS's) normalisation makes either choice exact for a
    constant field, near the free surface as well: the truncated support is renormalised.
    """

    every: int = Field(30, ge=1, description="apply the filter after every this many steps [-] "
                       "(SPHysics ndt_FilterPerform default 30)")
    include_walls: bool = Field(True, description="wall particles enter the filter sums with "
                                "their current density (SPHysics/DualSPHysics); false: fluid "
                                "neighbours only (Panizzo 2004)")

    #: name of the compiled pass function in the generated module
    func_name: ClassVar[str] = ""

    def pass_params(self) -> dict:
        """Runtime parameters of the pass (pass argument name → value)."""
        return {}

    def pass_code(self, dim: int) -> tuple[str, str, str]:
        """``(i_setup, pair, i_final)`` snippets of the gather loop (see ``neighbour_pass``)
        for dimension ``dim``."""
        raise NotImplementedError

    def pass_description(self) -> str:
        raise NotImplementedError

    def _pair(self, body: str) -> str:
        body = textwrap.dedent(body).strip("\n")
        if self.include_walls:
            # a wall neighbour's density, at least the scene's wall_volume_floor (ρ0 for dry-started walls)
            return ("rho_j = rho[j]\nif tag[j] != FLUID and rho_j < wall_volume_floor:\n"
                    "    rho_j = wall_volume_floor\n" + body)
        # fluid neighbours only (i itself is fluid, so the self term stays)
        return "if tag[j] == FLUID:\n" + textwrap.indent("rho_j = rho[j]\n" + body, "    ")

    def wcsph_terms(self, scales):
        from sphkit.physics.wcsph import PassSpec, Term, neighbour_pass

        params = self.pass_params()
        if self.include_walls:
            params["wall_volume_floor"] = float(scales.wall_volume_floor)
        args = _args(scales.dim) + tuple(params)
        i_setup, pair, i_final = self.pass_code(scales.dim)
        source = neighbour_pass(self.func_name, args, i_setup, self._pair(pair), i_final,
                                i_filter="tag[i] == FLUID", dim=scales.dim, periodic=scales.periodic) + _COPY_BACK
        spec = PassSpec(name=f"{self.kind} filter", func=self.func_name, source=source, args=args,
                        phase="filters", every=int(self.every), description=self.pass_description())
        # no Term.description: that text would be listed under the rates pass
        return [Term(name=f"{self.kind}_density_filter", passes=(spec,), params=params,
                     arrays={"rho_filtered": (False, np.float64)})]

    def _over(self) -> str:
        return "fluid + wall neighbours" if self.include_walls else "fluid neighbours only"


class ShepardFilter(PeriodicDensityFilter):
    """Shepard (zeroth-order) density re-initialisation, ρ_i ← Σ_j m_j W_ij / Σ_j V_j W_ij.

    Panizzo (2004) PhD thesis; the SPHysics-family Shepard filter; PySPH
    ``ShepardFilterPreStep``/``ShepartFilter``. Reproduces a constant density exactly for any particle arrangement,
    including a truncated support at the free surface. Applied to fluid particles every
    ``every`` steps; see :class:`PeriodicDensityFilter` for ``include_walls``.
    """

    kind: Literal["shepard"] = "shepard"
    func_name: ClassVar[str] = "shepard_filter_pass"

    def pass_code(self, dim):
        i_setup = "num = 0.0\nden = 0.0"
        pair = """
            mw = mass[j] * kernel_w(r * kp[0])
            num += mw
            den += mw / rho_j
        """
        # den > 0: the self term m_i W(0)/ρ_i is always there
        i_final = "rho_filtered[i] = num / den"
        return i_setup, pair, i_final

    def pass_description(self):
        return f"Shepard density filter ρ_i = Σ m_j W_ij / Σ V_j W_ij over {self._over()} (fluid i)"


class MLSFilter(PeriodicDensityFilter):
    """First-order moving-least-squares density re-initialisation (Dilts 1999; Colagrossi &
    Landrini 2003), ρ_i ← Σ_j m_j β(x_i)·p_ij W_ij; reproduces linear density fields exactly.

    A ((d+1)×(d+1), symmetric) is solved per particle in closed form, in coordinates
    (x_i − x_j)/R, R the support radius. Where A is ill-conditioned the particle gets the
    Shepard value instead. With a = A_00 (the Shepard sum Σ V_j W_ij), μ = (A_01, A_02)/a the
    offset of the weighted neighbour cloud and Σ = A_xx/a − μμᵀ its 2×2 weighted covariance,
    det A = a³ det Σ and the MLS value is the Shepard value b_0/a minus μᵀΣ⁻¹(b_x − b_0 μ)/a
    (b = Σ_j m_j W_ij p_ij): the solve degrades exactly when the cloud is thin in some
    direction. The criterion is therefore on the cloud's standard
    deviation in its thinnest direction, σ_min = √λ_min(Σ): MLS is used where
    σ_min > ``min_spread``·R, else Shepard. It is dimensionless and independent of the particle
    volume; in units of R it depends little on the kernel. It tends to 0 for an isolated
    particle, a pair, a single-file filament or a nearly collinear splash, where the linear fit
    would extrapolate noise. The default 0.05 keeps MLS on every regular or disordered surface
    and corner and falls back only for such degenerate stencils (measured σ_min/R:
    docs/physics.md §6).
    """

    kind: Literal["mls"] = "mls"
    min_spread: float = Field(0.05, gt=0.0, lt=0.25, description="MLS where the neighbours' "
                              "weighted standard deviation in their thinnest direction exceeds "
                              "this × support radius, else Shepard [-]")
    func_name: ClassVar[str] = "mls_filter_pass"

    def pass_params(self):
        return {"mls_min_var": float(self.min_spread) ** 2}

    def pass_code(self, dim):
        from sphkit.physics.smallmat import adjugate, determinant, entry, min_eigenvalue, upper

        # moments of the neighbour cloud in units of R = kp[1]: a0 = Σ V_j W, am = Σ V_j W s,
        # aq = Σ V_j W s sᵀ; b0 = Σ m_j W, bm = Σ m_j W s, s = x_ij / R
        i_setup = "a0 = 0.0\nb0 = 0.0\nam[k] = 0.0\nbm[k] = 0.0\n" + "".join(
            f"{entry('aq', a, b)} = 0.0\n" for a, b in upper(dim))
        pair = ("wij = kernel_w(r * kp[0])\ns[k] = x_ij[k] / kp[1]\nmw = mass[j] * wij\nvw = mw / rho_j\n"
                "a0 += vw\nb0 += mw\nam[k] += vw * s[k]\nbm[k] += mw * s[k]\n"
                + "".join(f"{entry('aq', a, b)} += vw * s[{a}] * s[{b}]\n" for a, b in upper(dim)))
        # μ = am/a0, Σ = aq/a0 − μμᵀ; ρ_i = b0/a0 − μᵀ Σ⁻¹ (bm − b0 μ)/a0 (the first row of
        # A⁻¹ by its Schur complement), MLS only where λ_min(Σ) > min_spread²
        cov = "".join(f"{entry('cv', a, b)} = {entry('aq', a, b)} / a0 - mu[{a}] * mu[{b}]\n"
                      for a, b in upper(dim))
        solve = (adjugate("cv", "ci", dim) + f"cdet = {determinant('cv', dim)}\n"
                 + "rr[k] = bm[k] - b0 * mu[k]\n"
                 + "".join(f"z[{a}] = (" + " + ".join(f"{entry('ci', a, b)} * rr[{b}]" for b in range(dim))
                           + ") / cdet\n" for a in range(dim))
                 + "rho_filtered[i] = (b0 - dot(mu, z)) / a0\n")
        i_final = ("mu[k] = am[k] / a0\n" + cov + min_eigenvalue("cv", "lam_min", dim)
                   + "if lam_min > mls_min_var:\n" + textwrap.indent(solve, "    ")
                   + "else:\n    rho_filtered[i] = b0 / a0\n")
        return i_setup, pair, i_final

    def pass_description(self):
        return (f"MLS (first-order) density filter ρ_i = Σ m_j β·p_ij W_ij over {self._over()} "
                f"(fluid i; Shepard where the neighbours' spread σ_min ≤ {self.min_spread:g} R)")


@hookimpl
def sphkit_add_components(registry):
    registry.add(NoFilter)
    registry.add(ShepardFilter)
    registry.add(MLSFilter)
