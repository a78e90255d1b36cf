"""Two-dimensional geometry given in the config, and its conversion to shapely.

A geometry is one element of a discriminated union on ``kind``; lengths are in metres and
points are ``[x, y]`` lists:

* open curves: ``segment`` (``a``, ``b``), ``polyline`` (``points``, ``closed: false``),
  ``arc`` (``centre``, ``radius``, ``start_deg``, ``end_deg``; counter-clockwise from start
  to end);
* closed outlines: ``circle`` (``centre``, ``radius``), ``rectangle`` (``lo``, ``hi``),
  ``polygon`` (``points``), ``polyline`` with ``closed: true``;
* composition: ``union`` (``parts``), ``difference`` (``base``, ``minus``);
* CAD files: ``dxf`` (``path``, ``scale``, ``layers``) and ``svg`` (``path``, ``scale``,
  ``flip_y``), read by :mod:`sphkit.geometry.cad`; paths are relative to the config file's
  directory.

:func:`build_outline` turns a geometry into an :class:`Outline`: the *region* bounded by the
closed outlines, and the *thin* walls, open curves inside the region with fluid on both sides.

Curves are discretised into inscribed polylines whose vertices lie on the curve and whose
chord error (the largest distance between the curve and its chords) is at most the
``resolution`` passed in [m]; a region bounded by arcs is therefore slightly smaller than the
exact one, by at most its perimeter × resolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import shapely
from pydantic import AfterValidator, BaseModel, Field, ValidationError, ValidationInfo, model_validator

from sphkit.config.base import Section


def _finite(value: float, info: ValidationInfo) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{info.field_name} = {value!r} is not allowed: give a finite number")
    return value


Finite = Annotated[float, AfterValidator(_finite)]
Positive = Annotated[float, AfterValidator(_finite), Field(gt=0)]
Point = tuple[Finite, Finite]


def _fmt(p) -> str:
    return f"({p[0]:.6g}, {p[1]:.6g})"


class Shape(Section):
    """Base of every geometry element (strict: unknown keys are rejected)."""


class Segment(Shape):
    """An open straight segment from ``a`` to ``b`` [m]: a thin wall."""

    kind: Literal["segment"] = "segment"
    a: Point = Field(description="start point [m]")
    b: Point = Field(description="end point [m]")

    @model_validator(mode="after")
    def _not_degenerate(self):
        if self.a == self.b:
            raise ValueError(f"segment has zero length: a = b = {_fmt(self.a)}; give two distinct points")
        return self


class Polyline(Shape):
    """A chain of straight pieces through ``points`` [m]; closed: a polygon's outline,
    open: a thin wall. It may not cross itself."""

    kind: Literal["polyline"] = "polyline"
    points: list[Point] = Field(description="vertices [m]")
    closed: bool = Field(False, description="join the last point to the first and bound a region")

    @model_validator(mode="after")
    def _simple(self):
        _check_vertices(self.points, closed=self.closed, what="polyline")
        return self


class Arc(Shape):
    """A circular arc counter-clockwise from ``start_deg`` to ``end_deg``: a thin wall."""

    kind: Literal["arc"] = "arc"
    centre: Point = Field(description="centre [m]")
    radius: Positive = Field(description="radius [m], > 0")
    start_deg: Finite = Field(description="start angle [deg], from +x, counter-clockwise")
    end_deg: Finite = Field(description="end angle [deg]; the arc runs counter-clockwise to it")

    @model_validator(mode="after")
    def _has_sweep(self):
        if self.sweep_deg() == 0.0:
            raise ValueError(
                f"arc start_deg = {self.start_deg!r} and end_deg = {self.end_deg!r} are the same angle "
                "(mod 360), so the arc is empty; give different angles (for a full circle use kind: circle)")
        return self

    def sweep_deg(self) -> float:
        """The counter-clockwise angle from start to end [deg], in [0, 360)."""
        return (self.end_deg - self.start_deg) % 360.0


class Circle(Shape):
    """The disc of ``radius`` around ``centre`` [m]."""

    kind: Literal["circle"] = "circle"
    centre: Point = Field(description="centre [m]")
    radius: Positive = Field(description="radius [m], > 0")


class Rectangle(Shape):
    """The axis-aligned rectangle [lo, hi] [m]."""

    kind: Literal["rectangle"] = "rectangle"
    lo: Point = Field(description="lower-left corner [m]")
    hi: Point = Field(description="upper-right corner [m]")

    @model_validator(mode="after")
    def _ordered(self):
        if not (self.hi[0] > self.lo[0] and self.hi[1] > self.lo[1]):
            raise ValueError(f"rectangle hi = {_fmt(self.hi)} must exceed lo = {_fmt(self.lo)} in both x and y")
        return self


class Polygon(Shape):
    """The region inside the closed outline through ``points`` [m] (at least 3, not crossing
    itself; the closing edge from the last point to the first is implied)."""

    kind: Literal["polygon"] = "polygon"
    points: list[Point] = Field(description="vertices [m]")

    @model_validator(mode="after")
    def _simple(self):
        _check_vertices(self.points, closed=True, what="polygon")
        return self


class Union(Shape):
    """The union of the parts' regions; open curves among the parts become thin walls."""

    kind: Literal["union"] = "union"
    parts: list[Geometry] = Field(min_length=1, description="geometry elements")


class Difference(Shape):
    """The region of ``base`` less the regions of ``minus`` (which must all be closed)."""

    kind: Literal["difference"] = "difference"
    base: Geometry = Field(description="the geometry to cut from")
    minus: list[Geometry] = Field(min_length=1, description="closed geometry to remove")


class DxfFile(Shape):
    """Outlines read from a DXF drawing (:func:`sphkit.geometry.cad.read_dxf`)."""

    kind: Literal["dxf"] = "dxf"
    path: str = Field(min_length=1, description="DXF file, relative to the config file's directory")
    scale: Positive = Field(1.0, description="factor applied after converting the drawing's $INSUNITS to metres")
    layers: list[str] | None = Field(None, description="read only these layers; null = all")


class SvgFile(Shape):
    """Outlines read from an SVG drawing (:func:`sphkit.geometry.cad.read_svg`)."""

    kind: Literal["svg"] = "svg"
    path: str = Field(min_length=1, description="SVG file, relative to the config file's directory")
    scale: Positive = Field(description="metres per SVG user unit (SVG lengths carry no physical unit)")
    flip_y: bool = Field(True, description="negate y, so that the drawing's up (−y in SVG) is +y")


Geometry = Annotated[
    Segment | Polyline | Arc | Circle | Rectangle | Polygon | Union | Difference | DxfFile | SvgFile,
    Field(discriminator="kind"),
]
Union.model_rebuild()
Difference.model_rebuild()


class _Root(Section):
    geometry: Geometry


def parse_geometry(data) -> Shape:
    """Validate a raw mapping (from YAML) into a geometry element.

    Raises :class:`sphkit.config.loading.ConfigError` (a ``ValueError``) whose lines name each
    bad key by its path from ``geometry`` (``geometry.parts[2].minus[0].radius``), its value
    and what is allowed.
    """
    from sphkit.config.loading import ConfigError, format_validation_error

    try:
        return _Root.model_validate({"geometry": data}).geometry
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, {"geometry": data}, _Root)) from None


# ---------------------------------------------------------------- discretisation

def arc_steps(radius: float, sweep: float, resolution: float) -> int:
    """The number of equal chords that approximate an arc of ``radius`` [m] and ``sweep``
    [rad] with a chord error r (1 − cos(Δ/2)) ≤ ``resolution`` [m] (at least 1)."""
    if resolution <= 0 or not math.isfinite(resolution):
        raise ValueError(f"resolution = {resolution!r} m: must be a finite number > 0")
    if resolution >= radius:
        return max(1, math.ceil(abs(sweep) / (math.pi / 2)))
    max_step = 2.0 * math.acos(1.0 - resolution / radius)
    return max(1, math.ceil(abs(sweep) / max_step - 1e-12))


def arc_points(centre, radius: float, start: float, sweep: float, resolution: float) -> np.ndarray:
    """Vertices (n + 1, 2) [m] of the inscribed polyline of the arc from angle ``start``
    [rad] through ``sweep`` [rad] (positive: counter-clockwise), chord error ≤ ``resolution``."""
    n = arc_steps(radius, sweep, resolution)
    t = start + sweep * np.linspace(0.0, 1.0, n + 1)
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])


def circle_points(centre, radius: float, resolution: float) -> np.ndarray:
    """Vertices (n, 2) [m] of the inscribed polygon of a circle (counter-clockwise, at least
    8 of them, not repeating the first), chord error ≤ ``resolution`` [m]."""
    n = max(8, arc_steps(radius, 2.0 * math.pi, resolution))
    t = 2.0 * math.pi * np.arange(n) / n
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])


def self_crossings(coords: np.ndarray, closed: bool) -> list[tuple[int, int, tuple[float, float]]]:
    """Where a polyline through ``coords`` (n, 2) touches or crosses itself.

    ``closed``: ``coords`` ends with its first point. Returns (i, j, point) for each pair of
    segments i < j (segment k joins ``coords[k]`` to ``coords[k + 1]``) that meet other than at
    the vertex joining neighbours; neighbours that fold back over each other count too.
    """
    segs = shapely.linestrings(np.stack([coords[:-1], coords[1:]], axis=1))
    n = len(segs)
    if n < 2:
        return []
    i, j = shapely.STRtree(segs).query(segs, predicate="intersects")
    keep = i < j
    i, j = i[keep], j[keep]
    out = []
    for a, b in zip(i.tolist(), j.tolist()):
        hit = segs[a].intersection(segs[b])
        neighbours = b - a == 1 or (closed and a == 0 and b == n - 1)
        if neighbours and (hit.geom_type == "Point" or hit.is_empty):
            continue
        p = hit.representative_point()
        out.append((a, b, (p.x, p.y)))
    return out


def _dedup(coords: np.ndarray) -> np.ndarray:
    keep = np.ones(len(coords), bool)
    keep[1:] = np.any(coords[1:] != coords[:-1], axis=1)
    return coords[keep]


def _check_vertices(points, closed: bool, what: str) -> None:
    coords = _dedup(np.asarray(points, float).reshape(-1, 2))
    if closed and len(coords) > 1 and np.all(coords[0] == coords[-1]):
        coords = coords[:-1]
    need = 3 if closed else 2
    if len(coords) < need:
        raise ValueError(f"{what} has {len(coords)} distinct points; a {'closed' if closed else 'open'} "
                         f"{what} needs at least {need}")
    if closed:
        ring = np.vstack([coords, coords[:1]])
    else:
        ring = coords
        if np.all(coords[0] == coords[-1]):
            raise ValueError(f"{what} starts and ends at {_fmt(coords[0])}: set closed: true for a closed outline")
    hits = self_crossings(ring, closed)
    if hits:
        a, b, p = hits[0]
        raise ValueError(
            f"{what} crosses itself at {_fmt(p)} m: the edge {_fmt(ring[a])} → {_fmt(ring[a + 1])} meets "
            f"the edge {_fmt(ring[b])} → {_fmt(ring[b + 1])}; an outline must not cross itself")
    if closed and shapely.Polygon(ring).area == 0.0:
        raise ValueError(f"{what} points {[_fmt(p) for p in coords]} enclose no area (they are collinear)")


# ---------------------------------------------------------------- outline

@dataclass(frozen=True)
class Outline:
    """A built geometry [m].

    ``region``: the area bounded by the closed outlines (a shapely Polygon or MultiPolygon,
    possibly empty). ``thin``: open curves lying in the region, walls with fluid on both sides.
    ``edges``: pieces of the region's boundary by origin: a CAD layer name (DXF) or element id
    (SVG), or for config primitives the element's path in the spec (``geometry.parts[0]``).
    """

    region: shapely.Polygon | shapely.MultiPolygon
    thin: tuple[shapely.LineString, ...] = ()
    edges: dict[str, tuple[shapely.LineString, ...]] = field(default_factory=dict)


@dataclass
class _Built:
    region: object
    thin: list  # (LineString, where)
    edges: dict  # key -> list[LineString]


def _as_region(geom) -> shapely.Polygon | shapely.MultiPolygon:
    polys = [g for g in getattr(geom, "geoms", [geom]) if g.geom_type in ("Polygon", "MultiPolygon") and not g.is_empty]
    if not polys:
        return shapely.Polygon()
    merged = shapely.unary_union(polys)
    return merged if merged.geom_type in ("Polygon", "MultiPolygon") else shapely.Polygon()


def _clip_edges(edges: dict, region, tol: float) -> dict:
    """Keep the parts of each edge that lie on ``region``'s boundary (pieces shorter than
    ``tol`` dropped). The overlay keeps the input vertices on the result's boundary, so the
    surviving parts coincide with it exactly."""
    boundary = region.boundary
    out: dict[str, list] = {}
    for key, lines in edges.items():
        kept = []
        for line in lines:
            part = shapely.line_merge(line.intersection(boundary)) if not region.is_empty else shapely.Point()
            kept += [g for g in getattr(part, "geoms", [part]) if g.geom_type == "LineString" and g.length > tol]
        if kept:
            out[key] = kept
    return out


def _merge_edges(target: dict, source: dict) -> None:
    for key, lines in source.items():
        target.setdefault(key, []).extend(lines)


def _polygon_built(coords, where: str) -> _Built:
    poly = shapely.Polygon(coords)
    if not poly.exterior.is_ccw:
        poly = shapely.Polygon(coords[::-1])
    return _Built(poly, [], {where: [shapely.LineString(poly.exterior.coords)]})


def _build(spec: Shape, where: str, base_dir: Path, resolution: float, tol: float) -> _Built:
    if isinstance(spec, Segment):
        return _Built(shapely.Polygon(), [(shapely.LineString([spec.a, spec.b]), where)], {})
    if isinstance(spec, Arc):
        pts = arc_points(spec.centre, spec.radius, math.radians(spec.start_deg),
                         math.radians(spec.sweep_deg()), resolution)
        return _Built(shapely.Polygon(), [(shapely.LineString(pts), where)], {})
    if isinstance(spec, Polyline):
        if spec.closed:
            return _polygon_built(spec.points, where)
        return _Built(shapely.Polygon(), [(shapely.LineString(spec.points), where)], {})
    if isinstance(spec, Polygon):
        return _polygon_built(spec.points, where)
    if isinstance(spec, Rectangle):
        return _polygon_built([spec.lo, (spec.hi[0], spec.lo[1]), spec.hi, (spec.lo[0], spec.hi[1])], where)
    if isinstance(spec, Circle):
        return _polygon_built(circle_points(spec.centre, spec.radius, resolution), where)
    if isinstance(spec, Union):
        parts = [_build(p, f"{where}.parts[{k}]", base_dir, resolution, tol) for k, p in enumerate(spec.parts)]
        region = _as_region(shapely.unary_union([p.region for p in parts]))
        thin, edges = [], {}
        for p in parts:
            thin += p.thin
            _merge_edges(edges, p.edges)
        return _Built(region, thin, _clip_edges(edges, region, tol))
    if isinstance(spec, Difference):
        base = _build(spec.base, f"{where}.base", base_dir, resolution, tol)
        cuts = [_build(m, f"{where}.minus[{k}]", base_dir, resolution, tol) for k, m in enumerate(spec.minus)]
        for cut in cuts:
            if cut.thin:
                line, at = cut.thin[0]
                raise ValueError(f"{at}: an open curve cannot be subtracted (difference.minus takes closed "
                                 f"outlines: circle, rectangle, polygon, closed polyline, closed CAD loops)")
        region = _as_region(base.region.difference(shapely.unary_union([c.region for c in cuts])))
        edges = dict(base.edges)
        for cut in cuts:
            _merge_edges(edges, cut.edges)
        return _Built(region, list(base.thin), _clip_edges(edges, region, tol))
    if isinstance(spec, (DxfFile, SvgFile)):
        from sphkit.geometry import cad

        path = Path(base_dir) / spec.path
        try:
            if isinstance(spec, DxfFile):
                out = cad.read_dxf(path, scale=spec.scale, layers=spec.layers, resolution=resolution)
            else:
                out = cad.read_svg(path, scale=spec.scale, flip_y=spec.flip_y, resolution=resolution)
        except ValueError as exc:
            raise ValueError(f"{where} ({spec.kind} {spec.path!r}): {exc}") from None
        thin = [(line, f"{where} ({spec.path}, open chain {k})") for k, line in enumerate(out.thin)]
        return _Built(out.region, thin, {k: list(v) for k, v in out.edges.items()})
    raise TypeError(f"{where}: not a geometry element: {spec!r}")


def _extent(spec: Shape) -> float:
    """A length scale of the config primitives [m] (0 where only CAD files are given)."""
    pts = []
    for name in ("a", "b", "centre", "lo", "hi"):
        if hasattr(spec, name):
            pts.append(getattr(spec, name))
    pts += list(getattr(spec, "points", []))
    size = getattr(spec, "radius", 0.0) * 2
    for child in list(getattr(spec, "parts", [])) + list(getattr(spec, "minus", [])) + \
            ([spec.base] if isinstance(spec, Difference) else []):
        size = max(size, _extent(child))
    if pts:
        arr = np.asarray(pts, float)
        size = max(size, float(np.hypot(*(arr.max(0) - arr.min(0)))))
    return size


def build_outline(spec, base_dir: Path, resolution: float, where: str = "geometry") -> Outline:
    """Build a geometry element into an :class:`Outline` [m].

    ``spec``: a geometry element (or its raw mapping, validated with :func:`parse_geometry`);
    ``base_dir``: the directory that ``dxf``/``svg`` paths are relative to (the config file's);
    ``resolution`` [m]: the largest chord error of discretised arcs and circles (dx/100 is a
    good choice); ``where``: the spec's name in error messages.

    Open curves (segments, open polylines, arcs, open CAD chains) become thin walls and must lie
    in the final region, within ``resolution`` plus 1e-9 of the geometry's size.

    Raises ``ValueError`` naming the element by its path in the spec (``geometry.parts[2]``):
    an open curve outside the region or in ``difference.minus``, an unreadable or invalid CAD
    file; invalid raw mappings raise :class:`sphkit.config.loading.ConfigError`.
    """
    if not isinstance(spec, BaseModel):
        spec = parse_geometry(spec)
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution = {resolution!r} m: must be a finite number > 0")
    tol = resolution + 1e-9 * _extent(spec)
    built = _build(spec, where, Path(base_dir), float(resolution), tol)
    region = _as_region(built.region)
    covering = region.buffer(tol)
    outside = [(line, at) for line, at in built.thin if not covering.covers(line)]
    if outside:
        lines = []
        for line, at in outside:
            stray = line.difference(covering).representative_point()
            lines.append(f"  {at}: reaches {_fmt((stray.x, stray.y))} m, outside the region")
        raise ValueError("open curves are thin walls and must lie inside the region bounded by the closed "
                         "outlines:\n" + "\n".join(lines))
    return Outline(region=region, thin=tuple(line for line, _ in built.thin),
                   edges={k: tuple(v) for k, v in built.edges.items()})
