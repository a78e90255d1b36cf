"""Two-dimensional outlines read from CAD drawings: DXF (with ezdxf) and SVG (with svgelements).

Both readers turn the drawing into curve pieces, discretise arcs and Béziers with a chord error
of at most ``resolution``, join pieces whose ends meet into chains, and build an
:class:`~sphkit.geometry.shapes.Outline` [m]:

* a chain that closes on itself (or a closed entity: CIRCLE, closed polyline, SVG subpath
  ending in ``Z``) is a loop; loops bound the region by the even-odd rule, so a loop inside
  another is a hole (two concentric circles give an annulus);
* a chain that stays open is a thin wall when it lies inside the region, and otherwise an
  error (an unintentionally open outline) that names its entities and free ends;
* loops and chains may not cross themselves or each other.

Error messages give coordinates in the drawing's own units, so that they can be found in the
CAD program.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from functools import reduce
from pathlib import Path

import numpy as np
import shapely
from shapely import affinity

from sphkit.geometry.shapes import Outline, arc_points, arc_steps, circle_points, self_crossings

#: DXF $INSUNITS code → metres per drawing unit (0, unitless, is taken as metres)
INSUNITS_TO_METRES: dict[int, float] = {
    0: 1.0, 1: 0.0254, 2: 0.3048, 3: 1609.344, 4: 1e-3, 5: 1e-2, 6: 1.0, 7: 1e3, 8: 2.54e-8,
    9: 2.54e-5, 10: 0.9144, 11: 1e-10, 12: 1e-9, 13: 1e-6, 14: 0.1, 15: 10.0, 16: 100.0,
}
_UNIT_NAMES = {0: "drawing units", 1: "in", 2: "ft", 3: "mi", 4: "mm", 5: "cm", 6: "m", 7: "km",
               8: "microinch", 9: "mil", 10: "yd", 11: "Å", 12: "nm", 13: "µm", 14: "dm", 15: "dam",
               16: "hm"}

#: DXF entities without outline geometry, skipped
IGNORED_DXF_TYPES = frozenset({"TEXT", "MTEXT", "DIMENSION", "HATCH", "POINT", "VIEWPORT", "ATTDEF",
                               "ATTRIB", "LEADER", "MLEADER", "MULTILEADER", "IMAGE", "WIPEOUT"})
#: DXF entities read as outlines
SUPPORTED_DXF_TYPES = ("LINE", "ARC", "CIRCLE", "LWPOLYLINE", "POLYLINE", "INSERT")

#: chain ends closer than this fraction of the drawing's diagonal are joined
JOIN_TOLERANCE = 1e-6
#: default chord error, as a fraction of the drawing's diagonal
DEFAULT_RESOLUTION = 1e-4


@dataclass
class _Piece:
    points: np.ndarray  # (n, 2), drawing units; closed pieces end with their first point
    closed: bool
    key: str  # the Outline.edges key: a layer name or SVG element id
    label: str  # names the piece in messages


@dataclass
class _Chain:
    coords: np.ndarray  # (m, 2); closed chains end with their first point
    owners: np.ndarray  # (m - 1,) index into the piece list of each segment
    parts: list  # (piece index, its oriented coordinates)
    closed: bool
    ends: tuple = ()  # node ids of the two ends (open chains)
    degrees: tuple = ()  # how many pieces meet at each end (1: a free end)


def _fmt(p, unit: str) -> str:
    return f"({p[0]:.6g}, {p[1]:.6g}) {unit}"


def _dedup(coords: np.ndarray, tol: float) -> np.ndarray:
    """Drop points closer than ``tol`` to the previous kept one (the last point is kept)."""
    if len(coords) < 2:
        return coords
    keep = [0]
    for k in range(1, len(coords)):
        if np.hypot(*(coords[k] - coords[keep[-1]])) > tol:
            keep.append(k)
    if keep[-1] != len(coords) - 1:
        keep[-1] = len(coords) - 1
    return coords[keep]


def _clusters(points: np.ndarray, tol: float) -> np.ndarray:
    """A cluster id per point: points within ``tol`` of each other, transitively."""
    geoms = shapely.points(points)
    a, b = shapely.STRtree(geoms).query(geoms, predicate="dwithin", distance=tol)
    parent = list(range(len(points)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in zip(a.tolist(), b.tolist()):
        ri, rj = root(i), root(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    return np.array([root(i) for i in range(len(points))])


def _chain_pieces(pieces: list[_Piece], tol: float) -> list[_Chain]:
    """Join the open pieces end to end (breaking at branch points) and add the closed ones."""
    chains = []
    for k, p in enumerate(pieces):
        if p.closed:
            chains.append(_Chain(p.points, np.full(len(p.points) - 1, k), [(k, p.points)], True))
    open_ids = [k for k, p in enumerate(pieces) if not p.closed]
    if not open_ids:
        return chains
    ends = np.array([[pieces[k].points[0], pieces[k].points[-1]] for k in open_ids]).reshape(-1, 2)
    node = _clusters(ends, tol)
    node_xy = {n: ends[node == n].mean(axis=0) for n in np.unique(node)}
    nodes = {}  # piece index -> (start node, end node)
    incident = defaultdict(list)  # node -> [(piece index, which end)]
    for slot, k in enumerate(open_ids):
        u, v = int(node[2 * slot]), int(node[2 * slot + 1])
        pts = pieces[k].points.copy()
        pts[0], pts[-1] = node_xy[u], node_xy[v]
        pieces[k].points = pts
        nodes[k] = (u, v)
        incident[u].append((k, 0))
        incident[v].append((k, 1))
    degree = {n: len(inc) for n, inc in incident.items()}
    used: set[int] = set()

    def walk(start: int, k: int, end: int) -> _Chain:
        parts, here = [], start
        while True:
            used.add(k)
            pts = pieces[k].points if end == 0 else pieces[k].points[::-1]
            parts.append((k, pts))
            here = nodes[k][1 - end]
            if here == start or degree[here] != 2:
                break
            nxt = [(kk, ee) for kk, ee in incident[here] if kk not in used]
            if not nxt:
                break
            k, end = nxt[0]
        coords = np.vstack([parts[0][1]] + [pts[1:] for _, pts in parts[1:]])
        owners = np.concatenate([np.full(len(pts) - 1, kk) for kk, pts in parts])
        return _Chain(coords, owners, parts, here == start, (start, here))

    for n in sorted(incident, key=lambda n: (degree[n] == 2, n)):
        if degree[n] == 2:
            break
        for k, end in incident[n]:
            if k not in used:
                chains.append(walk(n, k, end))
    for k in open_ids:
        if k not in used:
            chains.append(walk(nodes[k][0], k, 0))
    for c in chains:
        c.degrees = tuple(degree.get(n, 0) for n in c.ends)
    return chains


def _piece_near(chain: _Chain, point, pieces: list[_Piece]) -> str:
    segs = shapely.linestrings(np.stack([chain.coords[:-1], chain.coords[1:]], axis=1))
    k = int(np.argmin(shapely.distance(segs, shapely.Point(point))))
    return pieces[int(chain.owners[k])].label


def _assemble(pieces: list[_Piece], resolution: float, unit: str, source: str):
    """Region, thin walls and edges (drawing units) of ``pieces``; ``resolution`` in drawing units."""
    if not pieces:
        raise ValueError(f"{source}: no outline found (nothing of the supported kinds)")
    allpts = np.vstack([p.points for p in pieces])
    diag = float(np.hypot(*(allpts.max(axis=0) - allpts.min(axis=0))))
    if diag == 0.0:
        raise ValueError(f"{source}: the drawing has no extent (every point is at {_fmt(allpts[0], unit)})")
    tol = JOIN_TOLERANCE * diag
    for p in pieces:
        p.points = _dedup(p.points, tol)
        if len(p.points) < 2 or (p.closed and len(p.points) < 4):
            raise ValueError(f"{source}: {p.label} has zero length (at {_fmt(p.points[0], unit)}); remove it")

    chains = _chain_pieces(pieces, tol)
    for c in chains:
        hits = self_crossings(c.coords, c.closed)
        if hits:
            a, b, p = hits[0]
            la, lb = pieces[int(c.owners[a])].label, pieces[int(c.owners[b])].label
            who = f"{la} crosses itself" if la == lb else f"{la} meets {lb}"
            raise ValueError(f"{source}: self-intersecting outline at {_fmt(p, unit)}: {who}; "
                             "an outline must not cross or touch itself")
    loops = [c for c in chains if c.closed]
    rings = [shapely.LinearRing(c.coords) for c in loops]
    if len(rings) > 1:
        a, b = shapely.STRtree(rings).query(rings, predicate="intersects")
        for i, j in zip(a.tolist(), b.tolist()):
            if i < j:
                p = rings[i].intersection(rings[j]).representative_point()
                raise ValueError(
                    f"{source}: two closed outlines cross or touch at {_fmt((p.x, p.y), unit)}: "
                    f"{_piece_near(loops[i], (p.x, p.y), pieces)} and {_piece_near(loops[j], (p.x, p.y), pieces)}; "
                    "closed outlines must be disjoint or nested")
    polys = [shapely.Polygon(r) for r in rings]
    region = reduce(shapely.symmetric_difference, polys) if polys else shapely.Polygon()
    region = shapely.unary_union([g for g in getattr(region, "geoms", [region]) if g.geom_type == "Polygon"]) \
        if not region.is_empty else shapely.Polygon()

    covering = region.buffer(resolution + tol)
    thin, stray = [], []
    for c in chains:
        if c.closed:
            continue
        line = shapely.LineString(c.coords)
        if covering.covers(line):
            thin.append(line)
        else:
            stray.append(c)
    if stray:
        lines = []
        for c in stray:
            first, last = pieces[c.parts[0][0]].label, pieces[c.parts[-1][0]].label
            ends = []
            for pt, deg, who in ((c.coords[0], c.degrees[0], first), (c.coords[-1], c.degrees[1], last)):
                kind = "free end" if deg == 1 else "branch point"
                ends.append(f"{kind} {_fmt(pt, unit)} ({who})")
            n = len(c.parts)
            lines.append(f"  a chain of {n} piece{'s' if n > 1 else ''} is not closed and lies outside every "
                         f"closed outline: {ends[0]}, {ends[1]}")
        raise ValueError(f"{source}: unintentionally open outline:\n" + "\n".join(lines)
                         + "\n  close each chain (ends within "
                         f"{tol:.3g} {unit} are joined), or draw it inside a closed outline to make it a thin wall")

    edges: dict[str, list] = defaultdict(list)
    for c in loops:
        for k, pts in c.parts:
            edges[pieces[k].key].append(shapely.LineString(pts))
    return region, thin, dict(edges)


def _to_metres(region, thin, edges, sx: float, sy: float) -> Outline:
    def t(g):
        return affinity.scale(g, xfact=sx, yfact=sy, origin=(0.0, 0.0))

    region = t(region)
    if sy < 0 and not region.is_empty:
        region = shapely.normalize(region)
    return Outline(region=region, thin=tuple(t(g) for g in thin),
                   edges={k: tuple(t(g) for g in v) for k, v in edges.items()})


# ---------------------------------------------------------------- DXF

def _bulge_vertices(vertices, closed: bool, resolution: float) -> np.ndarray:
    """Points of a polyline given as (x, y, bulge) vertices, bulges discretised as arcs."""
    from ezdxf.math import Vec2, bulge_to_arc

    out = [np.array(vertices[0][:2], float)]
    n = len(vertices)
    for k in range(n if closed else n - 1):
        p, q = vertices[k], vertices[(k + 1) % n]
        bulge = p[2]
        if bulge == 0 or p[:2] == q[:2]:
            out.append(np.array(q[:2], float))
            continue
        centre, _, _, radius = bulge_to_arc(Vec2(p[:2]), Vec2(q[:2]), bulge)
        start = math.atan2(p[1] - centre.y, p[0] - centre.x)
        pts = arc_points((centre.x, centre.y), radius, start, 4.0 * math.atan(bulge), resolution)
        pts[-1] = q[:2]
        out.extend(pts[1:])
    return np.array(out)


def _to_wcs(entity, pts: np.ndarray, label: str, elevation: float = 0.0) -> np.ndarray:
    extrusion = entity.dxf.get("extrusion", None)
    if extrusion is None or (extrusion[0] == 0 and extrusion[1] == 0 and extrusion[2] > 0):
        return pts
    if abs(extrusion[0]) > 1e-12 or abs(extrusion[1]) > 1e-12:
        raise ValueError(f"{label} is not in the XY plane (extrusion {tuple(extrusion)}); "
                         "only 2-D drawings in the XY plane are read")
    ocs = entity.ocs()
    from ezdxf.math import Vec3

    return np.array([[v.x, v.y] for v in ocs.points_to_wcs([Vec3(x, y, elevation) for x, y in pts])])


def _dxf_pieces(entities, resolution: float, prefix: str = "") -> list[_Piece]:
    pieces = []
    for e in entities:
        kind = e.dxftype()
        layer = e.dxf.get("layer", "0")
        label = f"{prefix}{kind} handle {e.dxf.get('handle', '?')} on layer {layer!r}"
        if kind in IGNORED_DXF_TYPES:
            continue
        if kind == "LINE":
            s, t = e.dxf.start, e.dxf.end
            pieces.append(_Piece(np.array([[s.x, s.y], [t.x, t.y]]), False, layer, label))
        elif kind == "ARC":
            r = e.dxf.radius
            sweep = (e.dxf.end_angle - e.dxf.start_angle) % 360.0
            if r <= 0 or sweep == 0:
                raise ValueError(f"{label}: a degenerate arc (radius {r}, from {e.dxf.start_angle}° to "
                                 f"{e.dxf.end_angle}°); an ARC needs radius > 0 and distinct angles")
            c = e.dxf.center
            pts = arc_points((c.x, c.y), r, math.radians(e.dxf.start_angle), math.radians(sweep), resolution)
            pieces.append(_Piece(_to_wcs(e, pts, label, c.z), False, layer, label))
        elif kind == "CIRCLE":
            r, c = e.dxf.radius, e.dxf.center
            if r <= 0:
                raise ValueError(f"{label}: radius {r}; a CIRCLE needs radius > 0")
            pts = circle_points((c.x, c.y), r, resolution)
            pts = np.vstack([pts, pts[:1]])
            pieces.append(_Piece(_to_wcs(e, pts, label, c.z), True, layer, label))
        elif kind == "LWPOLYLINE":
            verts = [tuple(v) for v in e.get_points("xyb")]
            if len(verts) < 2:
                raise ValueError(f"{label}: {len(verts)} vertex; a polyline needs at least 2")
            pts = _bulge_vertices(verts, e.closed, resolution)
            pieces.append(_Piece(_to_wcs(e, pts, label, e.dxf.get("elevation", 0.0)), bool(e.closed), layer, label))
        elif kind == "POLYLINE":
            if not e.is_2d_polyline:
                raise ValueError(f"{label}: a 3-D polyline or mesh; only 2-D POLYLINEs are read")
            verts = [(v.dxf.location.x, v.dxf.location.y, v.dxf.get("bulge", 0.0)) for v in e.vertices]
            if len(verts) < 2:
                raise ValueError(f"{label}: {len(verts)} vertex; a polyline needs at least 2")
            pts = _bulge_vertices(verts, e.is_closed, resolution)
            z = e.dxf.elevation.z if e.dxf.hasattr("elevation") else 0.0
            pieces.append(_Piece(_to_wcs(e, pts, label, z), bool(e.is_closed), layer, label))
        elif kind == "INSERT":
            pieces += _dxf_pieces(e.virtual_entities(), resolution,
                                  f"{prefix}INSERT handle {e.dxf.handle} of block {e.dxf.name!r}: ")
        else:
            raise ValueError(
                f"{label}: entity type {kind} is not supported; convert it to {', '.join(SUPPORTED_DXF_TYPES[:-1])} "
                f"(ignored: {', '.join(sorted(IGNORED_DXF_TYPES))})")
    return pieces


def read_dxf(path, scale: float = 1.0, layers: list[str] | None = None,
             resolution: float | None = None) -> Outline:
    """Read the outlines in a DXF drawing's model space into an :class:`Outline` [m].

    ``path``: the DXF file. ``scale``: a factor applied after converting the drawing units to
    metres by ``$INSUNITS`` (mm = 4, cm = 5, m = 6, inch = 1, foot = 2, and the other
    AutoCAD codes; 0, unitless, is taken as metres). ``layers``: read only these layers (names
    compared case-insensitively, as in CAD); None reads all. ``resolution`` [m]: the largest
    chord error of arcs and circles; None: 1e-4 of the drawing's diagonal.

    Reads LINE, ARC, CIRCLE, LWPOLYLINE and 2-D POLYLINE (bulges as arcs; the closed flag
    makes a loop) and INSERT (the block's entities). Skips TEXT, MTEXT, DIMENSION, HATCH,
    POINT and the other annotation types in :data:`IGNORED_DXF_TYPES`. Coordinates are taken
    in the XY plane (z dropped). Loose pieces whose ends are within 1e-6 of the drawing's
    diagonal are joined. ``Outline.edges`` maps each layer name to the region's boundary
    pieces drawn on it (thin walls excluded).

    Raises ``ValueError`` naming the entity (type, handle, layer): an unreadable file, an
    unsupported entity (SPLINE, ELLIPSE, ...), an unknown ``$INSUNITS`` code or layer, an
    outline that crosses itself (with the point), an unintentionally open outline (with its
    free ends, in drawing units).
    """
    import ezdxf
    from ezdxf import bbox

    path = Path(path)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale = {scale!r}: must be a finite number > 0")
    try:
        doc = ezdxf.readfile(path)
    except OSError as exc:
        raise ValueError(f"cannot read DXF file {str(path)!r}: {exc}") from None
    except ezdxf.DXFError as exc:
        raise ValueError(f"{str(path)!r} is not a valid DXF file: {exc}") from None
    code = int(doc.header.get("$INSUNITS", 0))
    if code not in INSUNITS_TO_METRES:
        raise ValueError(f"{path.name}: $INSUNITS = {code} is not supported; use one of "
                         f"{', '.join(f'{k} ({_UNIT_NAMES[k]})' for k in INSUNITS_TO_METRES)}")
    unit = _UNIT_NAMES[code]
    metres = INSUNITS_TO_METRES[code] * scale
    entities = list(doc.modelspace())
    if layers is not None:
        present = {e.dxf.get("layer", "0").lower() for e in entities}
        missing = [name for name in layers if name.lower() not in present]
        if missing:
            raise ValueError(f"{path.name}: layers {missing} have no entities; the drawing's layers with "
                             f"entities are {sorted(present)}")
        wanted = {name.lower() for name in layers}
        entities = [e for e in entities if e.dxf.get("layer", "0").lower() in wanted]
    if resolution is None:
        box = bbox.extents(entities)
        size = float(np.hypot(box.size.x, box.size.y)) if box.has_data else 1.0
        res_units = DEFAULT_RESOLUTION * (size or 1.0)
    else:
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution = {resolution!r} m: must be a finite number > 0")
        res_units = resolution / metres
    pieces = _dxf_pieces(entities, res_units)
    region, thin, edges = _assemble(pieces, res_units, unit, path.name)
    return _to_metres(region, thin, edges, metres, metres)


# ---------------------------------------------------------------- SVG

def _flatten_bezier(ctrl: np.ndarray, tol: float, depth: int = 0) -> list[np.ndarray]:
    """Points (after the first) of a Bézier curve with control points ``ctrl`` (k, 2) whose
    chords are within ``tol`` of it: a piece is flat when every control point lies within
    ``tol`` of its chord, which bounds the curve (it lies in the control points' convex hull)."""
    a, b = ctrl[0], ctrl[-1]
    ab = b - a
    length2 = float(ab @ ab)
    inner = ctrl[1:-1]
    if length2 == 0.0:
        dist = np.hypot(*(inner - a).T)
    else:
        t = np.clip((inner - a) @ ab / length2, 0.0, 1.0)
        dist = np.hypot(*(inner - (a + t[:, None] * ab)).T)
    if depth >= 24 or float(dist.max(initial=0.0)) <= tol:
        return [b]
    left, right = [ctrl[0]], [ctrl[-1]]
    level = ctrl
    while len(level) > 1:
        level = 0.5 * (level[:-1] + level[1:])
        left.append(level[0])
        right.append(level[-1])
    return _flatten_bezier(np.array(left), tol, depth + 1) + _flatten_bezier(np.array(right[::-1]), tol, depth + 1)


def _svg_subpath_points(subpath, resolution: float) -> tuple[np.ndarray, bool]:
    import svgelements as se

    pts, closed = [], False
    for seg in subpath:
        if isinstance(seg, se.Move):
            pts.append(np.array([seg.end.x, seg.end.y], float))
        elif isinstance(seg, (se.Line, se.Close)):
            if isinstance(seg, se.Close):
                closed = True
            pts.append(np.array([seg.end.x, seg.end.y], float))
        elif isinstance(seg, se.Arc):
            n = arc_steps(max(seg.rx, seg.ry), abs(seg.sweep), resolution)
            xy = np.asarray(seg.npoint(np.linspace(0.0, 1.0, n + 1)), float)
            pts.extend(xy[1:])
        elif isinstance(seg, (se.CubicBezier, se.QuadraticBezier)):
            ctrl = [seg.start] + ([seg.control1, seg.control2] if isinstance(seg, se.CubicBezier) else [seg.control])
            ctrl = np.array([[q.x, q.y] for q in ctrl + [seg.end]], float)
            pts.extend(_flatten_bezier(ctrl, resolution))
        else:
            raise ValueError(f"path segment {type(seg).__name__} is not supported")
    return np.array(pts), closed


def read_svg(path, scale: float, flip_y: bool = True, resolution: float | None = None) -> Outline:
    """Read the outlines in an SVG drawing into an :class:`Outline` [m].

    ``path``: the SVG file. ``scale``: metres per SVG user unit, after svgelements has applied
    the transforms and the root ``viewBox``/``width``/``height`` mapping (CSS px, 96 per inch).
    ``flip_y``: negate y, since SVG's y axis points down. ``resolution`` [m]: the largest chord
    error of arcs, circles, ellipses and Béziers; None: 1e-4 of the drawing's diagonal.

    Reads ``path``, ``rect``, ``circle``, ``ellipse``, ``polygon``, ``polyline`` and ``line``
    elements (others, such as ``text`` and ``image``, are skipped). A subpath ending in ``Z``
    (and every closed shape) is a loop; other subpaths are joined end to end like DXF pieces.
    ``Outline.edges`` maps each element's ``id`` (or ``element <index>`` without one) to the
    region's boundary pieces it drew.

    Raises ``ValueError`` naming the element (index and id) and the position in SVG user units:
    an unreadable file, an outline that crosses itself, an unintentionally open outline.
    """
    import xml.etree.ElementTree as ET

    import svgelements as se

    path = Path(path)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale = {scale!r}: must be a finite number > 0 (metres per SVG user unit)")
    try:
        doc = se.SVG.parse(str(path), reify=True)
    except OSError as exc:
        raise ValueError(f"cannot read SVG file {str(path)!r}: {exc}") from None
    except ET.ParseError as exc:
        raise ValueError(f"{str(path)!r} is not a valid SVG file: {exc}") from None
    shapes = [e for e in doc.elements() if isinstance(e, se.Shape)]
    paths = []
    for index, element in enumerate(shapes):
        name = f"element {index}" if not element.id else f"element {index} (id {element.id!r})"
        tag = type(element).__name__.lower()
        paths.append((f"{tag} {name}", element.id or f"element {index}", se.Path(element)))
    if resolution is None:
        boxes = np.array([p.bbox() for _, _, p in paths if p.bbox() is not None], float).reshape(-1, 4)
        size = float(np.hypot(boxes[:, 2].max() - boxes[:, 0].min(), boxes[:, 3].max() - boxes[:, 1].min())) \
            if len(boxes) else 1.0
        res_units = DEFAULT_RESOLUTION * (size or 1.0)
    else:
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution = {resolution!r} m: must be a finite number > 0")
        res_units = resolution / scale
    pieces = []
    for name, key, p in paths:
        for k, sub in enumerate(p.as_subpaths()):
            if len(sub) == 0:
                continue
            pts, closed = _svg_subpath_points(sub, res_units)
            if len(pts) < 2:
                continue
            if closed and np.any(pts[0] != pts[-1]):
                pts = np.vstack([pts, pts[:1]])
            pieces.append(_Piece(pts, closed, key, f"{name} subpath {k}"))
    region, thin, edges = _assemble(pieces, res_units, "user units", path.name)
    return _to_metres(region, thin, edges, scale, -scale if flip_y else scale)
