"""Named cases (slot ``case``): geometry, initial state and scales of a scene.

A case owns ``dx`` (the particle spacing [m]); every other length the engine needs (h, mass,
the lattice, the cell grid, dt) is derived from it in :mod:`sphkit.scheduler`, so changing
``case.dx`` rescales the whole scene consistently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from sphkit.config.base import Component
from sphkit.geometry.lattice import fill_rectangle, tank_walls
from sphkit.plugins import hookimpl

Positive = Annotated[float, Field(gt=0)]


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


class Case(Component):
    """Base of every case."""

    slot: ClassVar[str] = "case"
    dim: ClassVar[int] = 2

    dx: float = Field(gt=0, le=10.0, description="initial particle spacing Δx [m]")
    gravity: float = Field(9.81, ge=0, description="gravitational acceleration g, pointing −y [m s-2]")

    def gravity_vector(self) -> tuple[float, ...]:
        return (0.0, -float(self.gravity))

    def expected_speed(self) -> float:
        """Largest speed expected in the flow [m s-1] (sets c0 when ``eos.c0`` is 'auto')."""
        raise NotImplementedError

    def reference_depth(self) -> float:
        """Depth H [m] used to scale hydrostatic pressure and times (√(H/g))."""
        raise NotImplementedError

    def build(self, wall_layers: list) -> CaseGeometry:
        """Particles of the scene; ``wall_layers`` (:class:`~sphkit.geometry.lattice.WallLayer`
        list) comes from the boundary model."""
        raise NotImplementedError


class DamBreak2D(Case):
    """Water column against the left wall of an open tank (Martin & Moyce 1952; Koshizuka &
    Oka 1996). Column [width, height] and tank [width, height] in metres."""

    kind: Literal["dam_break_2d"] = "dam_break_2d"
    column: tuple[Positive, Positive] = Field((1.0, 2.0), description="water column [width, height] [m]")
    tank: tuple[Positive, Positive] = Field((4.0, 3.0), description="tank inner [width, height] [m]")

    @model_validator(mode="after")
    def _column_fits(self):
        if self.column[0] > self.tank[0] or self.column[1] > self.tank[1]:
            raise ValueError(f"column {list(self.column)} does not fit in tank {list(self.tank)}")
        if min(self.column) < 4 * self.dx:
            raise ValueError(f"dx = {self.dx} m is too coarse for column {list(self.column)} m "
                             "(need at least 4 particles across)")
        return self

    def expected_speed(self):
        # front speed of the dam-break surge ≈ 2√(gH) (Ritter); √(2gH) is the free-fall speed
        return math.sqrt(2.0 * self.gravity * self.column[1])

    def reference_depth(self):
        return float(self.column[1])

    def build(self, wall_layers):
        dx = self.dx
        fluid = fill_rectangle(0.0, 0.0, self.column[0], self.column[1], dx)
        walls, wall_tags = tank_walls(self.tank[0], self.tank[1], wall_layers)
        H = self.column[1]
        fluid_depth = np.clip(H - fluid[1], 0.0, None)
        under_column = walls[0] < self.column[0]
        wall_depth = np.where(under_column, np.clip(H - walls[1], 0.0, None), 0.0)
        margin = _margin(wall_layers, dx)
        return CaseGeometry(fluid, walls, wall_tags, (-margin, -margin),
                            (self.tank[0] + margin, 2.0 * self.tank[1]), fluid_depth, wall_depth)


class HydrostaticTank2D(Case):
    """Still water of depth ``depth`` in an open tank (Adami, Hu & Adams 2012 §6)."""

    kind: Literal["hydrostatic_tank_2d"] = "hydrostatic_tank_2d"
    tank: tuple[Positive, Positive] = Field((2.0, 1.2), description="tank inner [width, height] [m]")
    depth: float = Field(1.0, gt=0, description="water depth H [m]")

    @model_validator(mode="after")
    def _depth_fits(self):
        if self.depth > self.tank[1]:
            raise ValueError(f"depth {self.depth} m exceeds tank height {self.tank[1]} m")
        if self.depth < 4 * self.dx:
            raise ValueError(f"dx = {self.dx} m is too coarse for depth {self.depth} m")
        return self

    def expected_speed(self):
        return math.sqrt(self.gravity * self.depth)

    def reference_depth(self):
        return float(self.depth)

    def build(self, wall_layers):
        dx = self.dx
        fluid = fill_rectangle(0.0, 0.0, self.tank[0], self.depth, dx)
        walls, wall_tags = tank_walls(self.tank[0], self.tank[1], wall_layers)
        H = self.depth
        margin = _margin(wall_layers, dx)
        return CaseGeometry(fluid, walls, wall_tags, (-margin, -margin), (self.tank[0] + margin, 2.0 * self.tank[1]),
                            np.clip(H - fluid[1], 0.0, None), np.clip(H - walls[1], 0.0, None))


def _margin(wall_layers, dx: float) -> float:
    """Domain margin [m] beyond the tank faces: the wall layers plus one dx."""
    return max((layer.offset for layer in wall_layers), default=0.0) + dx


@hookimpl
def sphkit_add_components(registry):
    registry.add(DamBreak2D)
    registry.add(HydrostaticTank2D)
