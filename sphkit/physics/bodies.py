"""Bodies of a scene (registry slot ``body``): fluid regions and wall bodies.

A scene is a list of bodies. A *fluid* body gives lattice sites to fill with fluid; a *wall*
body gives the wall particles of whatever boundary model it uses, from the model's
:class:`~sphkit.geometry.lattice.WallLayer` list (offset behind the face, spacing along it,
tag), and may name its own model in ``boundary`` (otherwise the config's ``boundary`` slot
applies to it). Fluid sites inside a wall body's solid are left out. Named cases are
generators of bodies (:meth:`sphkit.physics.cases.Case.bodies`); the ``scene`` case lists
them in the config. Lengths in metres; lattice sites at (i + ½)dx.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from sphkit.config.base import Component
from sphkit.geometry.lattice import box_walls, fill_box, fill_rectangle, tank_walls
from sphkit.plugins import hookimpl

Positive = Annotated[float, Field(gt=0)]


class Body(Component):
    """Base of every body. ``role`` is "fluid" or "wall" (particle sources: "source")."""

    slot: ClassVar[str] = "body"
    role: ClassVar[str] = ""

    name: str = Field("", description="the body's name, used in the plan and the output ('' = the kind)")

    def label(self) -> str:
        return self.name or self.kind

    @model_validator(mode="after")
    def _dimensions(self):
        # bodies given by a lower corner and/or an extent: 2 or 3 components, the same number
        lo, size = getattr(self, "lo", None), getattr(self, "size", None)
        for key, v in (("lo", lo), ("size", size)):
            if v is not None and len(v) not in (2, 3):
                raise ValueError(f"{key} must have 2 or 3 components (the dimension), got {len(v)}")
        if lo is not None and size is not None and len(lo) != len(size):
            raise ValueError(f"lo has {len(lo)} components and size {len(size)}: give both in 2-D or both in 3-D")
        return self

    @property
    def dim(self) -> int:
        """2 or 3: the number of components of the body's extent."""
        return len(self.size)

    def bounds(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(lo, hi) [m] of the body's extent (its lo/size; a tank's inner box from 0)."""
        lo = tuple(getattr(self, "lo", None) or (0.0,) * self.dim)
        return lo, tuple(x + s for x, s in zip(lo, self.size))

    def wcsph_terms(self, scales) -> list:
        """Terms the body adds to the scene (per-frame diagnostics, tag modes); none by default."""
        return []

    def link(self, bodies) -> None:
        """Resolve references to other bodies of the scene (``bodies``: all of them, validated);
        called once when the scene is validated. Nothing to resolve by default."""


class FluidBody(Body):
    """A region filled with fluid on the lattice."""

    role: ClassVar[str] = "fluid"

    velocity: tuple[float, ...] | None = Field(None, description="initial velocity [m s-1]; null = at rest")

    def sites(self, dx: float) -> np.ndarray:
        """Lattice sites (d, n) [m] of the fluid."""
        raise NotImplementedError

    def sites_in_scene(self, dx: float, layers_of, packing=None) -> np.ndarray:
        """:meth:`sites`, for bodies whose fill depends on a wall body's model (``layers_of(body)``
        gives the wall layers of a wall body's model) or on the run's kernel (``packing``: a
        :class:`~sphkit.geometry.packing.PackingContext`, or None where the kernel is not
        known)."""
        return self.sites(dx)


class WallBody(Body):
    """A solid whose surface is turned into wall particles by a boundary model."""

    role: ClassVar[str] = "wall"

    boundary: dict[str, Any] | None = Field(
        None, description="this body's boundary model ({kind: ..., options}); null = the config's "
        "boundary slot")

    def particles(self, layers: list, dx: float) -> tuple:
        """Wall particles (d, n) [m] and their tags (n,) int8 (each layer's ``tag``) for
        these ``layers`` at particle spacing ``dx`` [m]; optionally a third array, each
        particle's volume (n,) [m^d] (otherwise dx^d)."""
        raise NotImplementedError

    def inside(self, points: np.ndarray, dx: float | None = None) -> np.ndarray:
        """Mask of ``points`` (d, n) inside the solid, where no fluid is placed (``dx`` [m]:
        the particle spacing, for solids without an interior such as thin walls)."""
        return np.zeros(points.shape[1], dtype=bool)

    def faces(self) -> list[tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]]:
        """The flat faces the fluid wets, as (centre [m], unit normal into the fluid, extent
        [m]: length in 2-D, two edges in 3-D as :class:`sphkit.physics.probes.ForceProbe`
        orders them), for the ``body_force`` probe; NotImplementedError for a body without
        flat faces."""
        raise NotImplementedError(f"body kind {self.kind!r} lists no flat faces")


class FluidBlock(FluidBody):
    """Fluid filling the box [lo, lo + size] (2-D rectangle or 3-D box) on the lattice."""

    kind: Literal["fluid_block"] = "fluid_block"
    lo: tuple[float, ...] = Field(description="lower corner [m] (2 or 3 components)")
    size: tuple[Positive, ...] = Field(description="extent [m] along each axis")

    @model_validator(mode="after")
    def _velocity_dim(self):
        if self.velocity is not None and len(self.velocity) != len(self.size):
            raise ValueError(f"velocity has {len(self.velocity)} components and size {len(self.size)}; "
                             f"allowed: velocity with {len(self.size)} components (the dimension) or null")
        return self

    def sites(self, dx):
        if self.dim == 2:
            return fill_rectangle(self.lo[0], self.lo[1], self.size[0], self.size[1], dx)
        return fill_box(self.lo, self.size, dx)


class Tank(WallBody):
    """An open-top tank whose inner faces are x = 0, x = size[0], the floor (y = 0 in 2-D,
    z = 0 in 3-D) and, in 3-D, y = 0 and y = size[1]; walls up to the height size[-1]."""

    kind: Literal["tank"] = "tank"
    size: tuple[Positive, ...] = Field(description="inner [width, height] (2-D) or [length, breadth, height] (3-D) [m]")

    def particles(self, layers, dx):
        if self.dim == 2:
            return tank_walls(self.size[0], self.size[1], layers)
        return box_walls(self.size, layers)

    def faces(self):
        """The inner faces: the floor and the side walls up to the tank's height."""
        if self.dim == 2:
            w, h = self.size
            return [((0.5 * w, 0.0), (0.0, 1.0), (w,)), ((0.0, 0.5 * h), (1.0, 0.0), (h,)),
                    ((w, 0.5 * h), (-1.0, 0.0), (h,))]
        lx, ly, lz = self.size
        return [((0.5 * lx, 0.5 * ly, 0.0), (0.0, 0.0, 1.0), (lx, ly)),
                ((0.0, 0.5 * ly, 0.5 * lz), (1.0, 0.0, 0.0), (ly, lz)),
                ((lx, 0.5 * ly, 0.5 * lz), (-1.0, 0.0, 0.0), (ly, lz)),
                ((0.5 * lx, 0.0, 0.5 * lz), (0.0, 1.0, 0.0), (lx, lz)),
                ((0.5 * lx, ly, 0.5 * lz), (0.0, -1.0, 0.0), (lx, lz))]

    def inside(self, points, dx=None):
        """Points (d, n) beyond an inner face: below the floor or outside the side walls (at
        any height: the tank's walls and what lies behind them are no place for fluid)."""
        lateral = self.size[:-1]
        out = points[-1] < 0.0
        for a, width in enumerate(lateral):
            out |= (points[a] < 0.0) | (points[a] > width)
        return out


class SolidBlock(WallBody):
    """A solid rectangle [lo, lo + size] (2-D) inside the fluid, e.g. an obstacle or an
    insert of a mould; its wall layers lie inside it, at each layer's offset behind the faces
    (an offset beyond half the block's width is left out). No fluid is placed inside."""

    kind: Literal["solid_block"] = "solid_block"
    lo: tuple[float, float] = Field(description="lower corner [m]")
    size: tuple[Positive, Positive] = Field(description="extent [m]")

    def particles(self, layers, dx):
        xs, ys, which = [], [], []
        for layer in layers:
            d, s = layer.offset, layer.spacing
            w, h = self.size[0] - 2 * d, self.size[1] - 2 * d
            if w < -1e-9 * s or h < -1e-9 * s:
                continue
            x0, y0 = self.lo[0] + d, self.lo[1] + d
            nx, ny = max(int(round(w / s)), 0), max(int(round(h / s)), 0)
            if nx == 0 or ny == 0:  # a line (or point) of particles
                px = x0 + np.arange(nx + 1) * s
                py = y0 + np.arange(ny + 1) * s
                X, Y = np.meshgrid(px, py, indexing="xy")
                px, py = X.ravel(), Y.ravel()
            else:
                bx = x0 + np.arange(nx + 1) * s
                sy = y0 + np.arange(1, ny) * s
                px = np.concatenate([bx, bx, np.full(sy.size, x0), np.full(sy.size, x0 + nx * s)])
                py = np.concatenate([np.full(bx.size, y0), np.full(bx.size, y0 + ny * s), sy, sy])
            xs.append(px)
            ys.append(py)
            which.append(np.full(px.size, layer.tag, dtype=np.int8))
        if not xs:
            return np.zeros((2, 0)), np.zeros(0, dtype=np.int8)
        return np.vstack([np.concatenate(xs), np.concatenate(ys)]), np.concatenate(which)

    def faces(self):
        """The four faces of the rectangle, normals outward (into the fluid)."""
        (x0, y0), (w, h) = self.lo, self.size
        return [((x0 + 0.5 * w, y0), (0.0, -1.0), (w,)), ((x0 + 0.5 * w, y0 + h), (0.0, 1.0), (w,)),
                ((x0, y0 + 0.5 * h), (-1.0, 0.0), (h,)), ((x0 + w, y0 + 0.5 * h), (1.0, 0.0), (h,))]

    def inside(self, points, dx=None):
        x, y = points[0], points[1]
        return ((x > self.lo[0]) & (x < self.lo[0] + self.size[0])
                & (y > self.lo[1]) & (y < self.lo[1] + self.size[1]))


class Plate(WallBody):
    """A flat 2-D wall y = ``height`` along x from ``start`` over ``length`` [m], solid on one
    ``side`` (below or above the face), with no ends: the wall of a channel that is periodic
    along x. Each layer is a row at its offset behind the face, its particles at
    start + (i + ½)·spacing, so that the rows tile the period when ``length`` is a whole number
    of spacings."""

    kind: Literal["plate"] = "plate"
    height: float = Field(description="height y of the face [m]")
    start: float = Field(0.0, description="x where the plate begins [m]")
    length: Positive = Field(description="extent along x [m]")
    side: Literal["below", "above"] = Field(description="where the solid is, relative to the face")

    @property
    def dim(self) -> int:
        return 2

    def bounds(self):
        return (self.start, self.height), (self.start + self.length, self.height)

    def particles(self, layers, dx):
        sign = -1.0 if self.side == "below" else 1.0
        xs, ys, which = [], [], []
        for layer in layers:
            count = int(round(self.length / layer.spacing))
            x = self.start + (np.arange(count) + 0.5) * (self.length / count)
            xs.append(x)
            ys.append(np.full(count, self.height + sign * layer.offset))
            which.append(np.full(count, layer.tag, dtype=np.int8))
        if not xs:
            return np.zeros((2, 0)), np.zeros(0, dtype=np.int8)
        return np.vstack([np.concatenate(xs), np.concatenate(ys)]), np.concatenate(which)

    def faces(self):
        normal = (0.0, 1.0) if self.side == "below" else (0.0, -1.0)
        return [((self.start + 0.5 * self.length, self.height), normal, (self.length,))]

    def inside(self, points, dx=None):
        beyond = points[1] < self.height if self.side == "below" else points[1] > self.height
        return beyond & (points[0] >= self.start) & (points[0] <= self.start + self.length)


@hookimpl
def sphkit_add_components(registry):
    registry.add(FluidBlock)
    registry.add(Tank)
    registry.add(SolidBlock)
    registry.add(Plate)
