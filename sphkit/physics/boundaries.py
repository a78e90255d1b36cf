"""Solid boundary models (slot ``boundary``).

A boundary model decides how the wall surfaces of a case are turned into particles (which
layers, at which offsets, with which tags) and which wall terms the passes compile.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

from pydantic import Field

from sphkit.config.base import Component
from sphkit.geometry.lattice import dummy_layers
from sphkit.particles import DUMMY
from sphkit.plugins import hookimpl


class Boundary(Component):
    """Base of every boundary model."""

    slot: ClassVar[str] = "boundary"

    def n_layers(self, support_radius: float, dx: float) -> int:
        """Number of wall-particle layers behind each wall face."""
        raise NotImplementedError

    def wall_layers(self, support_radius: float, dx: float) -> list:
        """The :class:`~sphkit.geometry.lattice.WallLayer` list a case turns into particles."""
        raise NotImplementedError


class Dummy(Boundary):
    """Dynamic boundary particles (DBC), Crespo, Gómez-Gesteira & Dalrymple (2007) CMC 5:173.

    Fixed wall particles whose density evolves by the fluid's continuity equation and whose
    pressure follows the same equation of state; they enter the fluid's continuity and momentum
    sums like fluid particles. ``clamp`` keeps ρ_wall ≥ ρ0 so that walls never attract fluid
    (DualSPHysics ``ComputeSymplecticCorr``).
    """

    kind: Literal["dummy"] = "dummy"
    layers: Annotated[int, Field(ge=1, le=12)] | Literal["auto"] = Field(
        "auto", description="layers of wall particles behind each face [-]; 'auto' fills the "
        "kernel support: ceil(support radius / dx)"
    )
    clamp: bool = Field(True, description="clamp wall density at ρ0 from below [-]")
    pressure: Literal["continuity"] = Field(
        "continuity", description="how wall pressure is obtained: 'continuity' = EOS of the "
        "wall density evolved by the continuity equation"
    )

    def wcsph_terms(self, scales):
        from sphkit.physics.wcsph import Term

        return [Term(name="dummy_walls", continuity_tags=("DUMMY",))]

    def n_layers(self, support_radius, dx):
        if self.layers == "auto":
            return int(math.ceil(support_radius / dx - 1e-9))
        return int(self.layers)

    def wall_layers(self, support_radius, dx):
        # lattice layers at (k + ½)dx behind the face: the fluid lattice continued
        return dummy_layers(self.n_layers(support_radius, dx), dx, DUMMY)


@hookimpl
def sphkit_add_components(registry):
    registry.add(Dummy)
