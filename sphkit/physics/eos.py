"""Equations of state (slot ``eos``).

Jitted functions take ``(rho, ep)`` where ``ep`` is the runtime tuple from
:meth:`EquationOfState.params`. An integral exponent is passed as an integer so that numba
evaluates ``x ** gamma`` by repeated multiplication, much faster than a runtime float power
(measurement: docs/physics.md §2).
"""

from __future__ import annotations

import sys
from typing import Annotated, ClassVar, Literal

from numba import njit
from pydantic import Field

from sphkit.config.base import Component
from sphkit.plugins import hookimpl

JIT = dict(cache=True, error_model="numpy", fastmath=False, inline="always")


class EquationOfState(Component):
    """Base of every equation of state."""

    slot: ClassVar[str] = "eos"

    rho0: float = Field(1000.0, gt=0, description="reference density ρ0 [kg m-3]")
    c0: Annotated[float, Field(gt=0)] | Literal["auto"] = Field(
        "auto",
        description="reference sound speed c0 [m s-1], or 'auto' = c0_factor × the case's "
        "expected maximum speed",
    )
    c0_factor: float = Field(10.0, gt=1.0, description="c0 / expected maximum speed when c0 is 'auto' [-]")

    def sound_speed(self, expected_speed: float) -> float:
        """The resolved c0 [m s-1] for a case whose expected maximum speed is given [m s-1]."""
        if self.c0 == "auto":
            return self.c0_factor * expected_speed
        return float(self.c0)

    def params(self, c0: float) -> tuple:
        raise NotImplementedError

    #: names of the jitted ``pressure(rho, ep)``, ``density(p, ep)`` and
    #: ``sound_speed(rho, ep)`` (c = √(dp/dρ) [m s-1]; "" if the equation has none), defined at
    #: module level in the module of the component class (which may be a plugin's module)
    pressure_name: ClassVar[str] = ""
    density_name: ClassVar[str] = ""
    sound_speed_name: ClassVar[str] = ""

    def _jitted(self, name: str):
        """The jitted function ``name`` from the module that defines this component's class."""
        module = sys.modules[type(self).__module__]
        try:
            return getattr(module, name)
        except AttributeError:
            raise AttributeError(
                f"eos kind {self.kind!r}: no function {name!r} in module {module.__name__!r} "
                f"(define the jitted function at module level next to the class)"
            ) from None

    def pressure(self, rho, c0: float):
        """p(ρ) [Pa] for a scalar or array ρ [kg m-3] (Python-side helper)."""
        import numpy as np

        f = self._jitted(self.pressure_name)
        ep = self.params(c0)
        return np.vectorize(lambda r: f(r, ep), otypes=[float])(rho)

    def density(self, p, c0: float):
        """ρ(p) [kg m-3], the inverse of :meth:`pressure` (Python-side helper)."""
        import numpy as np

        f = self._jitted(self.density_name)
        ep = self.params(c0)
        return np.vectorize(lambda x: f(x, ep), otypes=[float])(p)

    def local_sound_speed(self, rho, c0: float):
        """c(ρ) = √(dp/dρ) [m s-1] for a scalar or array ρ [kg m-3] (Python-side helper)."""
        import numpy as np

        if not self.sound_speed_name:
            raise NotImplementedError(f"eos kind {self.kind!r} defines no local sound speed")
        f = self._jitted(self.sound_speed_name)
        ep = self.params(c0)
        return np.vectorize(lambda r: f(r, ep), otypes=[float])(rho)


@njit(**JIT)
def tait_pressure(rho, ep):
    # p = B ((ρ/ρ0)^γ − 1); ep = (ρ0, B, γ, c0)
    return ep[1] * ((rho / ep[0]) ** ep[2] - 1.0)


@njit(**JIT)
def tait_density(p, ep):
    return ep[0] * (p / ep[1] + 1.0) ** (1.0 / ep[2])


@njit(**JIT)
def tait_sound_speed(rho, ep):
    # c² = dp/dρ = c0² (ρ/ρ0)^(γ−1) (Monaghan 1994 JCP 110:399 §4); ep[4] = (γ − 1)/2 is an
    # integer for odd integral γ (γ = 7: a cube, no pow call)
    return ep[3] * (rho / ep[0]) ** ep[4]


class Tait(EquationOfState):
    """Tait (Cole) equation p = B[(ρ/ρ0)^γ − 1], B = ρ0 c0²/γ (Monaghan 1994, JCP 110:399,
    eq. 4.2; Batchelor 1967)."""

    kind: Literal["tait"] = "tait"
    gamma: float = Field(7.0, ge=1.0, le=15.0, description="polytropic exponent γ [-]")
    pressure_name: ClassVar[str] = "tait_pressure"
    density_name: ClassVar[str] = "tait_density"
    sound_speed_name: ClassVar[str] = "tait_sound_speed"

    def params(self, c0):
        """``(ρ0, B, γ, c0, (γ − 1)/2)``; exponents are ints where integral (see module doc)."""
        def exponent(x: float):
            return int(x) if float(x).is_integer() else float(x)

        g = float(self.gamma)
        return (float(self.rho0), float(self.rho0) * c0 * c0 / g, exponent(g), float(c0),
                exponent(0.5 * (g - 1.0)))


@njit(**JIT)
def linear_pressure(rho, ep):
    # p = c0² (ρ − ρ0); ep = (ρ0, c0², c0)
    return ep[1] * (rho - ep[0])


@njit(**JIT)
def linear_density(p, ep):
    return ep[0] + p / ep[1]


@njit(**JIT)
def linear_sound_speed(rho, ep):
    # dp/dρ = c0² for every ρ
    return ep[2]


class Linear(EquationOfState):
    """Linear (γ = 1) equation p = c0²(ρ − ρ0), e.g. Morris, Fox & Zhu (1997) JCP 136:214."""

    kind: Literal["linear"] = "linear"
    pressure_name: ClassVar[str] = "linear_pressure"
    density_name: ClassVar[str] = "linear_density"
    sound_speed_name: ClassVar[str] = "linear_sound_speed"

    def params(self, c0):
        return (float(self.rho0), float(c0) * float(c0), float(c0))


@hookimpl
def sphkit_add_components(registry):
    registry.add(Tait)
    registry.add(Linear)
