"""Wall particles and the fluid fill of arbitrary 2-D geometry given as shapely objects.

The geometry is a ``region`` (shapely Polygon or MultiPolygon, holes allowed), the cavity the
fluid may fill, and ``thin`` walls (LineStrings inside the region) with fluid on both sides.
Wall material is everything outside the region, plus the thin walls. A boundary model's
``list[WallLayer]`` (:meth:`sphkit.physics.boundaries.Boundary.wall_layers`) says which
layers of particles to put behind the faces; :func:`sample_walls` turns any such list into
particles for the same geometry and :func:`fill_fluid` fills the cavity with fluid.

Construction
------------
Two samplings, chosen per layer list by what the list asks for:

*Lattice bands* (every layer is a lattice layer: spacing dx, offset (k + ½)dx, as
:class:`~sphkit.physics.boundaries.Dummy` gives). Layer k is the set of fluid-lattice sites
(origin + (i + ½)dx) in the wall material whose distance behind the faces lies in
[k dx, (k + 1) dx), the idea of TrixiParticles' ``ComplexShape`` (sites of one lattice
sampled in a distance band, so arcs and corners stay on the lattice). The distance is the
mitre-offset distance (the region grown by shapely ``buffer`` with mitre joins), so at a
convex corner of the cavity the band fills the square corner exactly as
:func:`~sphkit.geometry.lattice.tank_walls` does; for an axis-aligned rectangle with faces on
lattice lines the bands *are* ``tank_walls``. Each site belongs to at most one band, so there
are neither gaps nor overlaps at convex corners, concave corners (material wedges), arcs or
holes, and two wall particles are never closer than dx. Fluid on the same lattice inside the
cavity and the bands are one lattice: the kernel sum Σ_j V_j W(x_i − x_j) (V = dx²) of a
fluid particle whose support the bands cover equals the interior value exactly, whatever the
shape, **if the fluid takes every lattice site of the cavity** (``fill_fluid(clearance=0)``,
the value :func:`fluid_clearance` gives for such lists). The bands cover the support
2h of every fluid particle when there are ⌈2h/dx⌉ layers, the ``auto`` count of the models.

*Offset curves* (any other layer: a face row at offset 0, a repulsive row, a layer off the
lattice; then every layer of the list, see below). The layer at offset d is the boundary of
the region grown by d (shapely ``buffer``, mitre joins: the level set of the distance to the
cavity, so layers at offsets d₁, d₂ are never closer than |d₂ − d₁|), every ring of it
(exteriors and holes). Each ring is cut at its corners (turns over 30°; a corner less than
s along the ring from the previous one is passed over) and each piece is divided exactly
into ⌊L/s⌋ arcs (s the layer spacing), one fewer while a chord would fall below s, so
corners carry a particle and no two neighbours are closer than s. Offset curves do not fold:
the grown region is a level set of the distance, so where the material is thinner than 2d
or a solid arc is tighter than d (a hole of radius below d) the layer ends or vanishes with
the material, and needs no error.
Where a layer comes back within min(s, dx/2) of itself (a corner sharper than
2 asin(min(s, dx/2)/(2s)), a neck of material, the end of a thin wall) the later particle
is dropped and its volume added to the one that stays. A list with a face row and dummy
layers (:class:`~sphkit.physics.boundaries.CoupledDynamic`) is sampled entirely on offset
curves: lattice sites lie at any distance behind an oblique face, so lattice bands would put
dummies closer than dx/2 to the face row.

Per-particle volume: dx² on a lattice band; ℓ_i·s on an offset curve, with ℓ_i the realised
arc spacing around particle i measured on the layer curve itself and the layer spacing s as
its thickness. Measured on the offset curve, ℓ needs no curvature correction: the band of
thickness s centred on a parallel curve of length L has area s·L exactly (Steiner's formula;
also for mitre offsets of polygons).

Thin walls are plates one lattice cell thick: the material is the set of points within dx/2
of the line (round caps at the ends). A lattice band then holds the sites nearest the line
(one row of the lattice, two where the line runs along a lattice line between site rows;
the caps are polygons, 64 segments a quarter circle),
and fluid on both sides continues the lattice through it, so the kernel sums stay exact. On
offset curves the face row runs along both faces and around the ends; no offset curve
exists deeper than dx/2 inside such a plate, so the first layer at offset ≥ dx/2 (the
repulsive row of :class:`~sphkit.physics.boundaries.Repulsive`, the first dummy row of
:class:`~sphkit.physics.boundaries.CoupledDynamic`) is put once on the line itself, and
deeper layers have no particles there. Fluid on one side of a thin wall lies within the
kernel support of fluid on the other side: thin walls block particles, not the kernel.

Fluid clearance and the limits of a fixed lattice: on an oblique or curved face, lattice
sites lie at every distance from the face. With lattice-band walls the fluid can take them
all (clearance 0) and the kernel sum is exact. A face row on the boundary, or a repulsive
row dx/2 behind it, needs fluid kept dx/2 off the face (``clearance = 0.5``, the tank
layout); the lattice sites closer than that are then missing, and on oblique or curved
faces the kernel sums of the fluid next to them fall short by up to about a third (with
Wendland C2, h = 1.3 dx). Axis-aligned faces on lattice lines lose nothing. The sites
:mod:`sphkit.geometry.packing` adds and moves off the lattice remove that deficit.

Lattice alignment: both functions use the sites origin + (i + ½)dx, i ∈ ℤ, per axis
(``origin`` [m], default (0, 0)); faces on the lines origin + i·dx get the rectangular-tank
layout (first fluid row dx/2 inside, dummy rows at (k + ½)dx behind). Pass the same
``origin`` to both.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, MultiLineString, MultiPolygon, Polygon

from sphkit.geometry.lattice import WallLayer

#: mitre ratio beyond which shapely clips a mitre corner (the clipped corner still contains
#: the round offset, so the bands keep covering the kernel support at sharp corners)
MITRE_LIMIT = 5.0
#: the ways :func:`sample_walls` can place a layer list
SAMPLINGS = ("auto", "lattice", "offset_curves")
#: a ring vertex turning by more than this is a corner, where a piece of a layer starts
CORNER_TURN = math.radians(30.0)
# geometric tolerance in units of dx: far above round-off of coordinates of a few thousand
# dx, far below any length that matters to the particles
_TOL = 1e-9


def _geos_flags_quiet(func):
    # GEOS can raise floating-point flags (divide, invalid) inside its predicates on nearly
    # degenerate vertices (coordinates ~1e-290 from a difference), which numpy would report
    # as warnings; the results are unaffected, and this module's own divisions are guarded
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with np.errstate(divide="ignore", invalid="ignore"):
            return func(*args, **kwargs)

    return wrapper


@dataclass(frozen=True)
class WallParticles:
    """Wall particles of one layer list on one geometry.

    ``pos`` (2, n) [m]; ``tag`` (n,) the layers' tags (int8 when every tag is an int, else an
    object array of ints and tag names); ``volume`` (n,) [m²]; ``layer`` (n,) int, index into
    the layer list; ``spacing`` (n,) [m] the realised spacing along the layer around each
    particle (dx on a lattice band); ``normal`` (2, n) unit normal pointing into the fluid
    (from the particle to its nearest point on the cavity boundary; on the boundary itself,
    towards the cavity; on the mid-line of a thin wall, towards one of its sides).
    """

    pos: np.ndarray
    tag: np.ndarray
    volume: np.ndarray
    layer: np.ndarray
    spacing: np.ndarray
    normal: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.pos.shape[1])


# ----------------------------------------------------------------------------- public API
def lattice_layer_index(layer: WallLayer, dx: float) -> int | None:
    """k if ``layer`` is the lattice layer at offset (k + ½)dx with spacing dx, else None."""
    if not math.isclose(layer.spacing, dx, rel_tol=1e-9):
        return None
    k = layer.offset / dx - 0.5
    if k < -1e-9 or abs(k - round(k)) > 1e-9:
        return None
    return int(round(k))


def fluid_clearance(layers: Sequence[WallLayer], dx: float, sampling: str = "auto") -> float:
    """The ``clearance`` [dx] for :func:`fill_fluid` that suits walls of these layers, sampled
    as ``sampling`` says (:func:`sample_walls`).

    0 when every layer is a lattice layer on lattice bands (fluid and walls one lattice, exact
    kernel sums); ½ otherwise, the tank layout, so that resting fluid is dx/2 from a face row,
    dx from a repulsive row or a first dummy row dx/2 behind the face."""
    layers = _check_layers(layers, dx)
    on_lattice = all(lattice_layer_index(la, dx) is not None for la in layers)
    return 0.0 if on_lattice and sampling != "offset_curves" else 0.5


@_geos_flags_quiet
def sample_walls(region, thin, layers: Sequence[WallLayer], dx: float, *,
                 open_edges=(), origin=(0.0, 0.0), sampling: str = "auto") -> WallParticles:
    """Wall particles of every layer in ``layers`` around the cavity ``region``.

    Parameters
    ----------
    region : Polygon | MultiPolygon
        The cavity the fluid may fill [m]; holes are solid islands.
    thin : LineString | MultiLineString | sequence of LineStrings | None
        Thin walls inside the region, fluid on both sides; plates dx thick (module docstring).
    layers : list of WallLayer
        The boundary model's layers (offset [m] behind the face, spacing [m], tag).
    dx : float
        Fluid particle spacing [m].
    open_edges : LineString | sequence of LineStrings
        Parts of the region boundary with no wall (an open top, an inlet gate): a particle
        whose nearest point on the boundary lies on such an edge (its ends included) is left
        out, so the wall runs up to the edge and not across it.
    origin : (float, float)
        Lattice origin [m]: sites at origin + (i + ½)dx; the same as for :func:`fill_fluid`.
    sampling : 'auto', 'lattice' or 'offset_curves'
        'auto': lists of lattice layers only on lattice bands, others on offset curves
        (module docstring); 'offset_curves': every list on offset curves (a smooth wall, each
        layer exactly its offset behind the face); 'lattice': lattice bands, for lists of
        lattice layers only.

    Raises ValueError on bad input, naming the argument.
    """
    dx = _check_dx(dx)
    region = _check_region(region)
    lines = _lines(thin, "thin", region, dx)
    layers = _check_layers(layers, dx)
    edges = _open_edges(open_edges, region, dx)
    ox, oy = _check_origin(origin)
    fluid = _cavity(region, lines, dx)
    ks = [lattice_layer_index(la, dx) for la in layers]
    if sampling not in SAMPLINGS:
        raise ValueError(f"sampling = {sampling!r}: allowed {list(SAMPLINGS)}")
    on_lattice = all(k is not None for k in ks)
    if sampling == "lattice" and not on_lattice:
        raise ValueError(f"sampling = 'lattice' needs lattice layers only (spacing dx, offsets (k + ½)dx); "
                         f"got offsets {[la.offset / dx for la in layers]} dx")
    if on_lattice and sampling != "offset_curves":
        pos, lay, ell = _lattice_bands(fluid, ks, dx, (ox, oy))
        vol = np.full(lay.size, dx * dx)
        pos, keep = _skip_open(pos, fluid, edges, dx)
        lay, ell, vol = lay[keep], ell[keep], vol[keep]
    else:
        parts = []
        mid_layer = _midline_layer(layers, dx) if lines else None
        for i, la in enumerate(layers):
            p, e = _offset_curve(fluid, la.offset, la.spacing, dx)
            if i == mid_layer:
                for line in lines:
                    q, f = _sample_path(np.asarray(line.coords), False, la.spacing)
                    p, e = np.vstack([p, q]), np.concatenate([e, f])
            p, keep = _skip_open(p.T, fluid, edges, dx)
            v = e[keep] * la.spacing
            p, v, e = _dedupe(p, v, e[keep], min(la.spacing, 0.5 * dx) * (1.0 - 1e-6))
            parts.append((p, np.full(v.size, i), e, v))
        pos = np.hstack([p for p, *_ in parts]) if parts else np.zeros((2, 0))
        lay = np.concatenate([q for _, q, *_ in parts]).astype(np.int64)
        ell = np.concatenate([e for *_, e, _ in parts])
        vol = np.concatenate([v for *_, v in parts])
    tags = [la.tag for la in layers]
    if all(isinstance(t, (int, np.integer)) for t in tags):
        tag = np.asarray(tags, dtype=np.int8)[lay] if lay.size else np.zeros(0, dtype=np.int8)
    else:
        tag = np.empty(lay.size, dtype=object)
        tag[:] = [tags[i] for i in lay]
    return WallParticles(pos=pos, tag=tag, volume=vol, layer=lay, spacing=ell,
                         normal=_normals(pos, fluid, dx))


@_geos_flags_quiet
def fill_fluid(region, dx: float, *, thin=(), level: float | None = None, origin=(0.0, 0.0),
               clearance: float = 0.5) -> np.ndarray:
    """Fluid particles on the lattice origin + (i + ½)dx inside the cavity ``region``.

    A site is fluid if it lies inside ``region``, outside the thin walls (plates dx thick,
    :func:`sample_walls`), at least ``clearance``·dx from the cavity boundary (thin-wall faces
    included), and below the free surface y < ``level`` [m] if given. ``clearance`` = ½
    (default) reproduces the tank layout on faces on lattice lines and keeps fluid dx/2 off a
    face row; with walls on lattice bands pass 0 (:func:`fluid_clearance`), which makes fluid
    and walls one lattice on any shape (module docstring). Returns (2, n) [m], x varying
    fastest, then y.
    """
    dx = _check_dx(dx)
    region = _check_region(region)
    lines = _lines(thin, "thin", region, dx)
    ox, oy = _check_origin(origin)
    if not (math.isfinite(clearance) and 0.0 <= clearance <= 10.0):
        raise ValueError(f"clearance = {clearance!r}: must be a number of dx in [0, 10]")
    if level is not None and not math.isfinite(level):
        raise ValueError(f"level = {level!r}: must be a finite height [m] or None")
    fluid = _cavity(region, lines, dx)
    pts = _sites(fluid.bounds, dx, (ox, oy))
    inside = shapely.contains_xy(fluid, pts[0], pts[1])
    if level is not None:
        inside &= pts[1] < level
    pts = pts[:, inside]
    if clearance > 0.0 and pts.size:
        # exact distances only in the skin where the eroded cavity's test is not conclusive
        core = fluid.buffer(-(clearance + 1e-6) * dx, join_style="round")
        shapely.prepare(core)
        skin = ~shapely.contains_xy(core, pts[0], pts[1])
        d = shapely.distance(fluid.boundary, shapely.points(pts[:, skin].T))
        ok = np.ones(pts.shape[1], dtype=bool)
        # the tolerance exceeds the hair by which a thin-wall plate exceeds dx/2
        ok[np.flatnonzero(skin)] = d >= (clearance - 1e-7) * dx
        pts = pts[:, ok]
    if pts.shape[1] == 0:
        where = f" below level = {level} m" if level is not None else ""
        raise ValueError(f"region {_short(region)} holds no fluid site{where} at dx = {dx} m "
                         f"with clearance = {clearance} dx")
    return pts


@_geos_flags_quiet
def cavity(region, dx: float, *, thin=()):
    """The cavity the fluid fills: ``region`` without the thin walls' plates (dx thick), as a
    prepared shapely Polygon or MultiPolygon [m]."""
    dx = _check_dx(dx)
    region = _check_region(region)
    return _cavity(region, _lines(thin, "thin", region, dx), dx)


# ----------------------------------------------------------------------------- checks
def _check_dx(dx) -> float:
    try:
        dx = float(dx)
    except (TypeError, ValueError):
        raise ValueError(f"dx = {dx!r}: must be a positive particle spacing [m]") from None
    if not (math.isfinite(dx) and dx > 0.0):
        raise ValueError(f"dx = {dx!r}: must be a positive particle spacing [m]")
    return dx


def _short(geom) -> str:
    text = geom.wkt if hasattr(geom, "wkt") else repr(geom)
    return text if len(text) <= 80 else text[:77] + "..."


def _check_region(region):
    if not isinstance(region, (Polygon, MultiPolygon)):
        raise ValueError(f"region = {_short(region)}: must be a shapely Polygon or MultiPolygon "
                         "(the cavity the fluid may fill)")
    if region.is_empty:
        raise ValueError(f"region = {_short(region)} is empty: the cavity needs an area")
    if not region.is_valid:
        raise ValueError(f"region = {_short(region)} is not a valid polygon: "
                         f"{shapely.is_valid_reason(region)}; shapely.make_valid can repair it")
    if region.area <= 0.0:
        raise ValueError(f"region = {_short(region)} has no area")
    return region


def _check_origin(origin) -> tuple[float, float]:
    try:
        ox, oy = (float(v) for v in origin)
    except (TypeError, ValueError):
        raise ValueError(f"origin = {origin!r}: must be two coordinates [m]") from None
    if not (math.isfinite(ox) and math.isfinite(oy)):
        raise ValueError(f"origin = {origin!r}: must be finite")
    return ox, oy


def _check_layers(layers, dx) -> list[WallLayer]:
    layers = list(layers)
    if not layers:
        raise ValueError("layers = []: a wall needs at least one WallLayer")
    for i, la in enumerate(layers):
        if not isinstance(la, WallLayer):
            raise ValueError(f"layers[{i}] = {la!r}: must be a WallLayer")
        if not (math.isfinite(la.offset) and la.offset >= 0.0):
            raise ValueError(f"layers[{i}].offset = {la.offset!r}: must be ≥ 0 [m] behind the face")
        if not (math.isfinite(la.spacing) and la.spacing > 0.0):
            raise ValueError(f"layers[{i}].spacing = {la.spacing!r}: must be > 0 [m]")
        for j in range(i):
            if abs(layers[j].offset - la.offset) <= _TOL * dx:
                raise ValueError(f"layers[{j}] and layers[{i}] are both at offset {la.offset} m: "
                                 "their particles would overlap; give each layer its own offset")
    return layers


def _parts(geom, name):
    if geom is None:
        return []
    if isinstance(geom, LineString):
        return [geom]
    if isinstance(geom, MultiLineString):
        return list(geom.geoms)
    if isinstance(geom, (Sequence, np.ndarray)) and not isinstance(geom, str):
        out = []
        for g in geom:
            if isinstance(g, MultiLineString):
                out.extend(g.geoms)
            elif isinstance(g, LineString):
                out.append(g)
            else:
                raise ValueError(f"{name} holds {_short(g)}: must be shapely LineStrings")
        return out
    raise ValueError(f"{name} = {_short(geom)}: must be a LineString, MultiLineString or a "
                     "sequence of LineStrings")


def _lines(thin, name, region, dx) -> list[LineString]:
    lines = _parts(thin, name)
    grown = region.buffer(_TOL * dx)
    for i, line in enumerate(lines):
        if line.is_empty or line.length <= 0.0:
            raise ValueError(f"{name}[{i}] = {_short(line)} has no length")
        if not grown.covers(line):
            raise ValueError(f"{name}[{i}] = {_short(line)} leaves the region: a thin wall must lie "
                             "inside it (walls of the region's own boundary need no thin wall)")
    return lines


def _open_edges(open_edges, region, dx) -> list[LineString]:
    edges = _parts(open_edges, "open_edges")
    boundary = region.boundary
    for i, e in enumerate(edges):
        if e.is_empty or e.length <= 0.0:
            raise ValueError(f"open_edges[{i}] = {_short(e)} has no length")
        pts = shapely.get_coordinates(shapely.segmentize(e, 0.25 * dx))
        off = float(shapely.distance(boundary, shapely.points(pts)).max())
        if off > 1e-6 * dx:
            raise ValueError(f"open_edges[{i}] = {_short(e)} is not on the region boundary: it "
                             f"runs up to {off:.3g} m from it; an open edge must follow the boundary")
    return edges


# ----------------------------------------------------------------------------- geometry
def _cavity(region, lines, dx):
    """The region without the thin walls' plates, oriented (exteriors counter-clockwise)."""
    if lines:
        # a hair over dx/2, so that sites exactly dx/2 from the line fall in the plate
        plate = shapely.union_all([ln.buffer((0.5 + _TOL) * dx, quad_segs=64) for ln in lines])
        fluid = region.difference(plate)
        if fluid.is_empty or fluid.area <= 0.0:
            raise ValueError("thin walls fill the whole region: no cavity is left")
        if not isinstance(fluid, (Polygon, MultiPolygon)):
            fluid = shapely.union_all([g for g in shapely.get_parts(fluid) if isinstance(g, Polygon)])
    else:
        fluid = shapely.from_wkb(shapely.to_wkb(region))  # a copy: prepare() caches on the object
    fluid = _without_specks(fluid, dx)
    fluid = shapely.orient_polygons(fluid)
    shapely.prepare(fluid)
    return fluid


#: parts of a cavity smaller than this [dx²] hold no fluid particle and get no wall: slivers
#: that polygon operations leave (a part needs a lattice site about ½ dx clear of its faces)
SPECK_AREA = 0.01


def _without_specks(fluid, dx):
    """``fluid`` without its polygon parts of area below ``SPECK_AREA``·dx² (all of it if
    every part is that small)."""
    parts = [g for g in shapely.get_parts(fluid) if isinstance(g, Polygon)]
    kept = [g for g in parts if g.area >= SPECK_AREA * dx * dx]
    if not kept or len(kept) == len(parts):
        return fluid
    return kept[0] if len(kept) == 1 else MultiPolygon(kept)


def _sites(bounds, dx, origin) -> np.ndarray:
    """Lattice sites origin + (i + ½)dx covering ``bounds`` (minx, miny, maxx, maxy)."""
    ox, oy = origin
    x0, y0, x1, y1 = bounds
    i = np.arange(math.floor((x0 - ox) / dx) - 1, math.ceil((x1 - ox) / dx) + 1)
    j = np.arange(math.floor((y0 - oy) / dx) - 1, math.ceil((y1 - oy) / dx) + 1)
    X, Y = np.meshgrid(ox + (i + 0.5) * dx, oy + (j + 0.5) * dx, indexing="xy")
    return np.vstack([X.ravel(), Y.ravel()])


def _grow(fluid, d):
    return fluid.buffer(d, join_style="mitre", mitre_limit=MITRE_LIMIT)


def _lattice_bands(fluid, ks, dx, origin):
    """Sites of the bands k dx ≤ mitre distance < (k + 1) dx behind the faces, for the bands
    ``ks`` (one per layer); returns positions (2, n), layer indices and spacings (dx)."""
    nband = max(ks) + 1
    outer = _grow(fluid, nband * dx)
    pts = _sites(outer.bounds, dx, origin)
    band = np.full(pts.shape[1], -1)
    rest = np.flatnonzero(~shapely.contains_xy(fluid, pts[0], pts[1]))
    for k in range(nband):
        # a hair short of the offset, so that a site exactly (k + 1) dx behind the face falls
        # in band k + 1 whatever the round-off of the buffer
        grown = _grow(fluid, (k + 1 - _TOL) * dx)
        shapely.prepare(grown)
        hit = shapely.contains_xy(grown, pts[0, rest], pts[1, rest])
        band[rest[hit]] = k
        rest = rest[~hit]
    of_band = np.full(nband, -1)
    for i, k in enumerate(ks):
        of_band[k] = i
    lay = np.where(band >= 0, of_band[np.maximum(band, 0)], -1)
    keep = lay >= 0
    return pts[:, keep], lay[keep], np.full(int(keep.sum()), dx)


def _midline_layer(layers, dx) -> int | None:
    """Index of the layer put on the mid-line of thin walls: the first at offset ≥ dx/2."""
    deep = [(la.offset, i) for i, la in enumerate(layers) if la.offset >= (0.5 - _TOL) * dx]
    return min(deep)[1] if deep else None


def _rings(geom):
    for poly in shapely.get_parts(geom):
        if isinstance(poly, Polygon) and not poly.is_empty:
            yield poly.exterior
            yield from poly.interiors


def _offset_curve(fluid, d, s, dx):
    """Particles of the layer at offset ``d`` [m], spacing ``s`` [m]: (m, 2) and their arc
    spacings (m,)."""
    if d > 0.0:
        grown = _grow(fluid, d)
        # a closing (grow, shrink) by a hair removes the slivers that remain where the offset
        # just closes a gap of width 2d (a thin-wall plate at d = dx/2)
        eps = 1e-6 * dx
        grown = _grow(_grow(grown, eps), -eps)
    else:
        grown = fluid
    pts, ell = [np.zeros((0, 2))], [np.zeros(0)]
    for ring in _rings(grown):
        xy = np.asarray(ring.coords)[:-1]
        if xy.shape[0] < 3:
            continue
        p, e = _sample_path(xy, True, s)
        pts.append(p)
        ell.append(e)
    return np.vstack(pts), np.concatenate(ell)


def _sample_path(xy, closed: bool, s: float):
    """Points every ≈ s [m] along the polyline ``xy`` (m, 2) (a ring if ``closed``, without the
    repeated first vertex), cut at corners; each piece divided exactly, no chord below s.
    Returns the points (n, 2) and the arc spacing around each (n,)."""
    xy = np.asarray(xy, dtype=float)
    keep = np.ones(len(xy), dtype=bool)
    step = np.diff(xy, axis=0, append=xy[:1] if closed else np.zeros((0, 2)))
    if closed:
        keep = np.hypot(*step.T) > 0.0
    else:
        keep[1:] = np.hypot(*step.T) > 0.0
    xy = xy[keep]
    if closed and len(xy) < 3:
        return np.zeros((0, 2)), np.zeros(0)
    loop = np.vstack([xy, xy[:1]]) if closed else xy
    seg = np.diff(loop, axis=0)
    seg_len = np.hypot(*seg.T)
    total = float(seg_len.sum())
    if total < s:
        # a ring or line shorter than one spacing: one particle standing for all of it
        if closed:
            return np.asarray(Polygon(xy).centroid.coords), np.array([total])
        return np.asarray(LineString(xy).interpolate(0.5, normalized=True).coords), np.array([s])
    ang = np.arctan2(seg[:, 1], seg[:, 0])
    if closed:
        turn = np.angle(np.exp(1j * (ang - np.roll(ang, 1))))
        corners = np.flatnonzero(np.abs(turn) > CORNER_TURN)
    else:
        turn = np.angle(np.exp(1j * (ang[1:] - ang[:-1])))
        corners = np.concatenate([[0], 1 + np.flatnonzero(np.abs(turn) > CORNER_TURN), [len(xy) - 1]])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    # corners closer than s along the path to the previous one kept are passed over, so that
    # every piece holds at least one whole spacing
    kept = []
    for t in cum[corners]:
        if not kept or t - kept[-1] >= s:
            kept.append(t)
    if closed:
        while len(kept) > 1 and kept[0] + total - kept[-1] < s:
            kept.pop()
    elif kept[-1] != total:
        # the end of an open path always ends a piece
        if len(kept) > 1 and total - kept[-1] < s:
            kept[-1] = total
        else:
            kept.append(total)
    if closed and not kept:
        pieces = [(0.0, total)]
    elif closed:
        pieces = [(a, b) for a, b in zip(kept, kept[1:] + [kept[0] + total])]
    else:
        pieces = list(zip(kept[:-1], kept[1:]))
    # arc length → point; a closed path is walked twice so that pieces may wrap around
    if closed:
        cum2 = np.concatenate([cum, total + cum[1:]])
        px = np.concatenate([loop[:, 0], loop[1:, 0]])
        py = np.concatenate([loop[:, 1], loop[1:, 1]])
    else:
        cum2, px, py = cum, loop[:, 0], loop[:, 1]

    def at(t):
        return np.column_stack([np.interp(t, cum2, px), np.interp(t, cum2, py)])

    out, gaps = [], []
    for a, b in pieces:
        length = b - a
        n = max(1, int(math.floor(length / s + 1e-9)))
        while True:
            t = a + np.arange(n + 1) * (length / n)
            p = at(t)
            chord = np.hypot(*np.diff(p, axis=0).T)
            if n == 1 or chord.min() >= s * (1.0 - 1e-9):
                break
            n -= 1
        out.append(p[:-1])
        gaps.append(np.full(n, length / n))
    if not closed:
        out.append(at(np.array([cum[-1]])))
    pts = np.vstack(out)
    g = np.concatenate(gaps)
    if closed:
        # the arc spacing around a point: the mean of the gaps before and after it
        ell = 0.5 * (g + np.roll(g, 1))
    else:
        # an open line (thin-wall mid-line) stands for its plate, whose round caps reach dx/2
        # beyond the ends: the end particles keep a whole gap
        ell = np.concatenate([g[:1], 0.5 * (g[:-1] + g[1:]), g[-1:]])
    return pts, ell


def _skip_open(pos, fluid, edges, dx):
    """Drop particles whose nearest boundary point lies on an open edge. ``pos`` (2, n);
    returns (2, m) and the mask of kept particles."""
    pos = np.asarray(pos, dtype=float)
    keep = np.ones(pos.shape[1], dtype=bool)
    if edges and pos.shape[1]:
        pts = shapely.points(pos.T)
        d_wall = shapely.distance(fluid.boundary, pts)
        d_open = shapely.distance(shapely.union_all(edges), pts)
        keep = d_open > d_wall + 1e-7 * dx
    return pos[:, keep], keep


def _dedupe(pos, vol, ell, thr):
    """Drop every particle closer than ``thr`` to an earlier kept one of the same layer; its
    volume goes to that one."""
    n = pos.shape[1]
    if n < 2:
        return pos, vol, ell
    pts = shapely.points(pos.T)
    tree = shapely.STRtree(pts)
    a, b = tree.query(pts, predicate="dwithin", distance=thr)
    close = a < b
    a, b = a[close], b[close]
    if a.size == 0:
        return pos, vol, ell
    order = np.lexsort((b, a))
    alive = np.ones(n, dtype=bool)
    vol = vol.copy()
    for i, j in zip(a[order], b[order]):
        if alive[i] and alive[j]:
            alive[j] = False
            vol[i] += vol[j]
    return pos[:, alive], vol[alive], ell[alive]


def _normals(pos, fluid, dx) -> np.ndarray:
    """Unit vectors from each particle to its nearest point on the cavity boundary; for a
    particle on the boundary, to the nearest point of the cavity shrunk by dx/4."""
    n = pos.shape[1]
    out = np.zeros((2, n))
    if n == 0:
        return out
    pts = shapely.points(pos.T)
    foot = shapely.get_coordinates(shapely.get_point(shapely.shortest_line(pts, fluid.boundary), 1)).T
    v = foot - pos
    r = np.hypot(*v)
    on = r <= 1e-6 * dx
    if on.any():
        inner = fluid.buffer(-0.25 * dx)
        if not inner.is_empty:
            f2 = shapely.get_coordinates(shapely.get_point(shapely.shortest_line(pts[on], inner.boundary), 1)).T
            v[:, on] = f2 - pos[:, on]
            r[on] = np.hypot(*v[:, on])
    ok = r > 0.0
    out[:, ok] = v[:, ok] / r[ok]
    return out
