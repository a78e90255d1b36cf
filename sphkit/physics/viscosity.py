"""Viscosity models (slot ``viscosity``)."""

from __future__ import annotations

from typing import ClassVar, Literal

from numba import njit
from pydantic import Field

from sphkit.config.base import Component
from sphkit.plugins import hookimpl

JIT = dict(cache=True, error_model="numpy", fastmath=False, inline="always")


class Viscosity(Component):
    """Base of every viscosity model. ``active`` False means no term is compiled."""

    slot: ClassVar[str] = "viscosity"
    #: name of the jitted pair function ``pi(vdotr, r2, rhobar, vp)`` in this module, or ""
    pair_name: ClassVar[str] = ""

    @property
    def active(self) -> bool:
        return bool(self.pair_name)

    def params(self, h: float, c0: float) -> tuple:
        return ()

    def kinematic_viscosity(self, h: float, c0: float, dim: int) -> float:
        """Equivalent kinematic viscosity ν [m² s-1], for the viscous time-step limit."""
        return 0.0


class NoViscosity(Viscosity):
    """No viscous term (inviscid)."""

    kind: Literal["none"] = "none"


@njit(**JIT)
def artificial_pi(vdotr, r2, rhobar, vp):
    # Monaghan (1992) ARA&A 30:543 eq. 4.2: Π = (−α c μ + β μ²)/ρ̄ for v·x < 0,
    # μ = h v·x/(r² + 0.01h²); vp = (α c0, β, h, 0.01 h²)
    # min() instead of a branch (μ = 0 for separating pairs) keeps the loop vectorisable, and
    # Π = h v·x (−α c (r² + η²) + β h v·x) / ((r² + η²)² ρ̄) needs one division, not two:
    # the divide/sqrt unit is what limits the pair loop.
    vr = vp[2] * min(vdotr, 0.0)
    den = r2 + vp[3]
    return vr * (vp[1] * vr - vp[0] * den) / (den * den * rhobar)


class Artificial(Viscosity):
    """Monaghan artificial viscosity Π_ij (Monaghan 1992, eq. 4.2) with c̄_ij = c0."""

    kind: Literal["artificial"] = "artificial"
    alpha: float = Field(0.1, ge=0.0, le=10.0, description="linear coefficient α [-]")
    beta: float = Field(0.0, ge=0.0, le=10.0, description="quadratic coefficient β [-]")
    pair_name: ClassVar[str] = "artificial_pi"

    @property
    def active(self) -> bool:
        return self.alpha > 0.0 or self.beta > 0.0

    def params(self, h, c0):
        return (float(self.alpha) * c0, float(self.beta), float(h), 0.01 * h * h)

    def wcsph_terms(self, scales):
        from sphkit.physics.wcsph import Term, import_line

        if not self.active:
            return []
        return [Term(
            name="artificial_viscosity",
            description=f"artificial viscosity Π_ij (α = {self.alpha}, β = {self.beta})",
            imports=(import_line(__name__, self.pair_name, "visc_pi"),),
            dependencies=(__name__,),
            args=("vp",),
            params={"vp": self.params(scales.h, scales.c0)},
            code={"fluid_momentum": "pij += visc_pi(vvx * rx + vvy * ry, r2, 0.5 * (rhoi + rhoj), vp)"},
            # Π is finite for r = 0 (r² + 0.01h² > 0) and enters only through f·x_ij
            branch_free=True,
        )]

    def kinematic_viscosity(self, h, c0, dim):
        # ν ≈ α h c0 / (2(d + 2)), Monaghan (2005) Rep. Prog. Phys. 68:1703 §5.
        return self.alpha * h * c0 / (2.0 * (dim + 2))


@hookimpl
def sphkit_add_components(registry):
    registry.add(NoViscosity)
    registry.add(Artificial)
