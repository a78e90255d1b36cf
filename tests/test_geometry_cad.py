"""CAD import (sphkit.geometry.cad): DXF and SVG drawings written in the test, read back and
compared with exact areas; open and self-intersecting outlines; the shipped die cavity."""

from __future__ import annotations

import math
import re
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely

from sphkit.geometry.cad import read_dxf, read_svg
from sphkit.geometry.shapes import build_outline, parse_geometry

GEOMETRY_DIR = Path(__file__).resolve().parents[1] / "configs" / "geometry"
SLOT_AREA = 4.0 + math.pi  # a 2 × 2 square with a half disc of radius 1 on two opposite sides
SLOT_PERIMETER = 4.0 + 2 * math.pi


def dxf(tmp_path, draw, units=6, name="drawing.dxf") -> Path:
    doc = ezdxf.new("R2010", setup=False)
    doc.header["$INSUNITS"] = units
    draw(doc.modelspace())
    path = tmp_path / name
    doc.saveas(path)
    return path


def square_lines(msp, lo=(0, 0), size=1.0, layer="0"):
    x, y = lo
    pts = [(x, y), (x + size, y), (x + size, y + size), (x, y + size)]
    return [msp.add_line(pts[k], pts[(k + 1) % 4], dxfattribs={"layer": layer}) for k in range(4)]


def discretisation_bound(perimeter: float, res: float) -> float:
    """Area an inscribed discretisation of curves of this length may lose."""
    return perimeter * res


# ---------------------------------------------------------------- DXF

def test_line_loop(tmp_path):
    # lines in no particular order or direction still join into one loop
    def draw(msp):
        msp.add_line((3, 0), (3, 2))
        msp.add_line((0, 0), (3, 0))
        msp.add_line((0, 2), (3, 2))
        msp.add_line((0, 2), (0, 0))

    out = read_dxf(dxf(tmp_path, draw))
    assert out.region.geom_type == "Polygon" and out.region.area == pytest.approx(6.0, rel=1e-12)
    assert out.thin == () and sum(e.length for e in out.edges["0"]) == pytest.approx(10.0)


def test_arc_and_line_slot(tmp_path):
    def draw(msp):
        msp.add_line((0, 0), (2, 0))
        msp.add_arc((2, 1), 1, -90, 90)
        msp.add_line((2, 2), (0, 2))
        msp.add_arc((0, 1), 1, 90, 270)

    res = 1e-4
    out = read_dxf(dxf(tmp_path, draw), resolution=res)
    assert SLOT_AREA - discretisation_bound(2 * math.pi, res) <= out.region.area < SLOT_AREA
    assert out.region.bounds == pytest.approx((-1, 0, 3, 2), abs=1e-12)


def test_circle_annulus(tmp_path):
    def draw(msp):
        msp.add_circle((5, 5), 2.0)
        msp.add_circle((5, 5), 0.5)

    res = 1e-4
    out = read_dxf(dxf(tmp_path, draw), resolution=res)
    exact = math.pi * (2.0**2 - 0.5**2)
    assert out.region.geom_type == "Polygon" and len(out.region.interiors) == 1
    assert abs(out.region.area - exact) <= discretisation_bound(2 * math.pi * 2.5, res)
    assert not out.region.contains(shapely.Point(5, 5))


def test_nested_loops_alternate_region_and_hole(tmp_path):
    # even-odd: a square island inside the hole of an annulus is region again
    def draw(msp):
        msp.add_circle((0, 0), 3.0)
        msp.add_circle((0, 0), 2.0)
        square_lines(msp, (-0.5, -0.5), 1.0)

    res = 1e-5
    out = read_dxf(dxf(tmp_path, draw), resolution=res)
    assert out.region.geom_type == "MultiPolygon"
    assert abs(out.region.area - (math.pi * 5 + 1.0)) <= discretisation_bound(2 * math.pi * 5, res)
    assert out.region.contains(shapely.Point(0, 0)) and not out.region.contains(shapely.Point(1.5, 0))


def test_lwpolyline_with_bulges(tmp_path):
    def draw(msp):
        # bulge 1 = a half circle, counter-clockwise from the vertex that carries it
        msp.add_lwpolyline([(0, 0, 0), (2, 0, 1), (2, 2, 0), (0, 2, 1)], format="xyb", close=True)

    res = 1e-4
    out = read_dxf(dxf(tmp_path, draw), resolution=res)
    assert SLOT_AREA - discretisation_bound(2 * math.pi, res) <= out.region.area < SLOT_AREA
    assert SLOT_PERIMETER * (1 - 1e-4) < out.region.length < SLOT_PERIMETER  # inscribed: a little short


def test_lwpolyline_negative_bulge_curves_clockwise(tmp_path):
    # a quarter-circle bite: the arc from (1, 0) to (0, 1) clockwise about (1, 1)
    b = math.tan(math.radians(90) / 4)

    def draw(msp):
        msp.add_lwpolyline([(0, 0, 0), (1, 0, -b), (0, 1, 0)], format="xyb", close=True)

    out = read_dxf(dxf(tmp_path, draw), resolution=1e-5)
    assert out.region.area == pytest.approx(1.0 - math.pi / 4, rel=1e-4)


def test_polyline_2d_closed_with_bulge(tmp_path):
    def draw(msp):
        p = msp.add_polyline2d([(0, 0), (2, 0), (2, 2), (0, 2)], close=True)
        p.vertices[1].dxf.bulge = 1.0  # half disc on the right side

    out = read_dxf(dxf(tmp_path, draw), resolution=1e-5)
    assert out.region.area == pytest.approx(4.0 + math.pi / 2, rel=1e-5)


def test_open_lwpolyline_chains_with_lines(tmp_path):
    def draw(msp):
        msp.add_lwpolyline([(0, 0), (4, 0), (4, 1)], dxfattribs={"layer": "A"})
        msp.add_line((4, 1), (0, 1), dxfattribs={"layer": "B"})
        msp.add_line((0, 1), (0, 0), dxfattribs={"layer": "B"})

    out = read_dxf(dxf(tmp_path, draw))
    assert out.region.area == pytest.approx(4.0)
    assert sum(e.length for e in out.edges["A"]) == pytest.approx(5.0)
    assert sum(e.length for e in out.edges["B"]) == pytest.approx(5.0)


@pytest.mark.parametrize("units, factor", [(4, 1e-3), (5, 1e-2), (6, 1.0), (1, 0.0254), (2, 0.3048), (0, 1.0)])
def test_insunits(tmp_path, units, factor):
    path = dxf(tmp_path, lambda msp: square_lines(msp, (10, 0), 100.0), units=units)
    out = read_dxf(path)
    assert out.region.area == pytest.approx((100 * factor) ** 2, rel=1e-12)
    assert out.region.bounds[0] == pytest.approx(10 * factor, rel=1e-12)


def test_scale_multiplies_after_unit_conversion(tmp_path):
    path = dxf(tmp_path, lambda msp: square_lines(msp, (0, 0), 100.0), units=4)
    out = read_dxf(path, scale=2.5)
    assert out.region.area == pytest.approx((0.1 * 2.5) ** 2, rel=1e-12)


def test_unknown_insunits_code(tmp_path):
    with pytest.raises(ValueError, match=r"\$INSUNITS = 19 is not supported"):
        read_dxf(dxf(tmp_path, square_lines, units=19))


def test_layers_filter(tmp_path):
    def draw(msp):
        square_lines(msp, (0, 0), 1.0, layer="FLUID")
        square_lines(msp, (5, 0), 2.0, layer="Notes")

    path = dxf(tmp_path, draw)
    assert read_dxf(path).region.area == pytest.approx(5.0)
    assert read_dxf(path, layers=["fluid"]).region.area == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"layers \['GATE'\] have no entities.*'fluid', 'notes'"):
        read_dxf(path, layers=["GATE"])


def test_unintentionally_open_outline_names_the_entity_and_the_free_end(tmp_path):
    handles = {}

    def draw(msp):
        lines = square_lines(msp, (0, 0), 10.0, layer="WALL")
        lines[0].dxf.end = (9.5, 0)  # a 0.5 mm gap at the corner (10, 0)
        handles["a"], handles["b"] = lines[0].dxf.handle, lines[1].dxf.handle

    with pytest.raises(ValueError) as err:
        read_dxf(dxf(tmp_path, draw, units=4))
    msg = str(err.value)
    assert "unintentionally open outline" in msg
    assert f"free end (9.5, 0) mm (LINE handle {handles['a']} on layer 'WALL')" in msg
    assert f"free end (10, 0) mm (LINE handle {handles['b']} on layer 'WALL')" in msg


def test_ends_within_the_join_tolerance_are_joined(tmp_path):
    def draw(msp):
        lines = square_lines(msp, (0, 0), 10.0)
        lines[0].dxf.end = (10 + 1e-9, 0)

    assert read_dxf(dxf(tmp_path, draw)).region.area == pytest.approx(100.0)


def test_self_intersecting_outline_names_both_entities_and_the_point(tmp_path):
    handles = []

    def draw(msp):
        pts = [(0, 0), (2, 2), (2, 0), (0, 2)]  # a bow tie
        handles.extend(msp.add_line(pts[k], pts[(k + 1) % 4]).dxf.handle for k in range(4))

    with pytest.raises(ValueError) as err:
        read_dxf(dxf(tmp_path, draw))
    msg = str(err.value)
    assert "self-intersecting outline at (1, 1) m" in msg
    assert f"LINE handle {handles[0]}" in msg and f"LINE handle {handles[2]}" in msg


def test_self_intersecting_lwpolyline(tmp_path):
    def draw(msp):
        msp.add_lwpolyline([(0, 0), (2, 0), (0, 1), (2, 1)], close=True, dxfattribs={"layer": "X"})

    with pytest.raises(ValueError, match=r"at \(1, 0\.5\) m: LWPOLYLINE handle \w+ on layer 'X' crosses itself"):
        read_dxf(dxf(tmp_path, draw))


def test_crossing_loops_are_an_error(tmp_path):
    def draw(msp):
        msp.add_circle((0, 0), 1.0)
        msp.add_circle((1.5, 0), 1.0)

    with pytest.raises(ValueError, match="two closed outlines cross or touch.*CIRCLE handle.*CIRCLE handle"):
        read_dxf(dxf(tmp_path, draw))


def test_open_polyline_inside_a_region_is_a_thin_wall(tmp_path):
    def draw(msp):
        square_lines(msp, (0, 0), 10.0)
        msp.add_lwpolyline([(2, 2), (8, 2), (8, 8)])  # free-standing baffle
        msp.add_line((5, 10), (5, 6))  # hanging from the lid

    out = read_dxf(dxf(tmp_path, draw))
    assert out.region.area == pytest.approx(100.0)
    assert sorted(t.length for t in out.thin) == pytest.approx([4.0, 12.0])
    assert sum(e.length for e in out.edges["0"]) == pytest.approx(40.0)  # thin walls are not edges


def test_thin_wall_starting_at_a_corner_of_the_loop(tmp_path):
    # three pieces meet at (0, 0): the loop still closes and the third piece is a thin wall
    def draw(msp):
        square_lines(msp, (0, 0), 10.0)
        msp.add_line((0, 0), (5, 5))

    out = read_dxf(dxf(tmp_path, draw))
    assert out.region.area == pytest.approx(100.0)
    assert [t.length for t in out.thin] == pytest.approx([math.sqrt(50)])


def test_spline_is_an_error_text_is_ignored(tmp_path):
    made = {}

    def draw(msp):
        square_lines(msp)
        msp.add_text("label")
        msp.add_point((0.5, 0.5))
        made["handle"] = msp.add_spline([(0, 0), (1, 2), (2, 0), (3, 1)]).dxf.handle

    path = dxf(tmp_path, draw)
    with pytest.raises(ValueError, match=rf"SPLINE handle {made['handle']} on layer '0': entity type SPLINE is not supported"):
        read_dxf(path)

    def ok(msp):
        square_lines(msp)
        msp.add_text("label")
        msp.add_point((0.5, 0.5))

    assert read_dxf(dxf(tmp_path, ok, name="ok.dxf")).region.area == pytest.approx(1.0)


def test_ellipse_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="ELLIPSE handle .* not supported"):
        read_dxf(dxf(tmp_path, lambda msp: msp.add_ellipse((0, 0), major_axis=(2, 0), ratio=0.5)))


def test_block_insert_is_read(tmp_path):
    doc = ezdxf.new("R2010", setup=False)
    block = doc.blocks.new("SQ")
    square_lines(block, (0, 0), 1.0)
    doc.modelspace().add_blockref("SQ", (10, 0), dxfattribs={"xscale": 3, "yscale": 3})
    doc.saveas(tmp_path / "b.dxf")
    out = read_dxf(tmp_path / "b.dxf")
    assert out.region.area == pytest.approx(9.0) and out.region.bounds[0] == pytest.approx(10.0)


def test_not_a_dxf_file(tmp_path):
    (tmp_path / "bad.dxf").write_text("hello\n")
    with pytest.raises(ValueError, match="not a valid DXF file|cannot read DXF"):
        read_dxf(tmp_path / "bad.dxf")


def test_dxf_in_the_config_is_relative_to_the_base_dir(tmp_path):
    sub = tmp_path / "cad"
    sub.mkdir()
    dxf(sub, lambda msp: square_lines(msp, (0, 0), 100.0), units=4, name="box.dxf")
    spec = parse_geometry({"kind": "difference", "base": {"kind": "dxf", "path": "cad/box.dxf", "scale": 2},
                           "minus": [{"kind": "circle", "centre": [0.1, 0.1], "radius": 0.05}]})
    res = 1e-5
    out = build_outline(spec, tmp_path, res)
    exact = 0.2**2 - math.pi * 0.05**2
    assert exact <= out.region.area <= exact + discretisation_bound(2 * math.pi * 0.05, res)
    assert set(out.edges) == {"0", "geometry.minus[0]"}


# ---------------------------------------------------------------- SVG

def svg(tmp_path, body: str, name="drawing.svg") -> Path:
    path = tmp_path / name
    path.write_text(f'<svg xmlns="http://www.w3.org/2000/svg">{body}</svg>')
    return path


def test_svg_path_with_arcs(tmp_path):
    # the slot again; y points down in SVG, sweep-flag 1 bulges both ends outwards
    path = svg(tmp_path, '<path id="slot" d="M 0 0 L 2 0 A 1 1 0 0 1 2 2 L 0 2 A 1 1 0 0 1 0 0 Z"/>')
    res = 1e-4
    out = read_svg(path, scale=1.0, resolution=res)
    assert SLOT_AREA - discretisation_bound(2 * math.pi, res) <= out.region.area < SLOT_AREA
    assert out.region.bounds == pytest.approx((-1, -2, 3, 0), abs=1e-9)
    assert set(out.edges) == {"slot"}


def test_svg_rect_with_a_transform(tmp_path):
    path = svg(tmp_path, '<rect x="0" y="0" width="2" height="1" transform="translate(5,0) scale(3)"/>')
    out = read_svg(path, scale=1.0)
    assert out.region.area == pytest.approx(18.0, rel=1e-12)
    assert out.region.bounds == pytest.approx((5, -3, 11, 0), abs=1e-12)
    rotated = read_svg(svg(tmp_path, '<rect width="2" height="1" transform="rotate(30)"/>', "r.svg"), scale=1.0)
    assert rotated.region.area == pytest.approx(2.0, rel=1e-12)
    x, y = rotated.region.exterior.coords.xy
    assert max(np.hypot(x, y)) == pytest.approx(math.sqrt(5), rel=1e-12)


def test_svg_circle_with_a_hole_scale_and_flip(tmp_path):
    body = '<circle cx="10" cy="20" r="8"/><circle cx="10" cy="20" r="3"/>'
    res = 1e-5
    out = read_svg(svg(tmp_path, body), scale=1e-3, resolution=res)  # 1 user unit = 1 mm
    exact = math.pi * (8e-3**2 - 3e-3**2)
    assert out.region.geom_type == "Polygon" and len(out.region.interiors) == 1
    assert abs(out.region.area - exact) <= discretisation_bound(2 * math.pi * 11e-3, res)
    assert out.region.centroid.coords[0] == pytest.approx((10e-3, -20e-3), abs=1e-9)
    unflipped = read_svg(svg(tmp_path, body, "b.svg"), scale=1e-3, flip_y=False, resolution=res)
    assert unflipped.region.centroid.coords[0] == pytest.approx((10e-3, 20e-3), abs=1e-9)


def test_svg_ellipse_and_bezier_within_the_resolution(tmp_path):
    body = ('<ellipse cx="0" cy="0" rx="4" ry="1"/>'
            '<path d="M 10 0 C 12 -3 16 -3 18 0 Q 14 4 10 0 Z"/>')
    res = 1e-3
    out = read_svg(svg(tmp_path, body), scale=1.0, flip_y=False, resolution=res)
    assert out.region.geom_type == "MultiPolygon"
    ellipse, blob = sorted(out.region.geoms, key=lambda g: g.centroid.x)
    assert math.pi * 4 - discretisation_bound(2 * math.pi * 4, res) <= ellipse.area < math.pi * 4
    # every point of the exact curves lies within res of the discretised boundary
    t = np.linspace(0, 1, 2001)[:, None]
    p0, p1, p2, p3 = (np.array(v, float) for v in ((10, 0), (12, -3), (16, -3), (18, 0)))
    cubic = (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3
    q0, q1, q2 = (np.array(v, float) for v in ((18, 0), (14, 4), (10, 0)))
    quad = (1 - t) ** 2 * q0 + 2 * (1 - t) * t * q1 + t**2 * q2
    dist = shapely.distance(shapely.points(np.vstack([cubic, quad])), blob.exterior)
    assert dist.max() <= res
    assert dist.max() > res / 100  # discretised, not sampled so finely that the test is empty


def test_svg_open_subpath_inside_is_a_thin_wall(tmp_path):
    body = '<rect width="10" height="10"/><polyline points="2,5 8,5"/><path d="M 5 1 L 5 4 L 7 4"/>'
    out = read_svg(svg(tmp_path, body), scale=1.0)
    assert out.region.area == pytest.approx(100.0)
    assert sorted(t.length for t in out.thin) == pytest.approx([5.0, 6.0])


def test_svg_open_subpath_outside_names_the_element_and_position(tmp_path):
    body = '<rect width="10" height="10"/><path id="stray" d="M 20 5 L 30 5"/>'
    with pytest.raises(ValueError) as err:
        read_svg(svg(tmp_path, body), scale=1.0)
    msg = str(err.value)
    assert "unintentionally open outline" in msg
    assert "free end (20, 5) user units (path element 1 (id 'stray') subpath 0)" in msg


def test_svg_self_intersecting_path(tmp_path):
    body = '<path id="bow" d="M 0 0 L 2 2 L 2 0 L 0 2 Z"/>'
    with pytest.raises(ValueError, match=r"self-intersecting outline at \(1, 1\) user units: path element 0 \(id 'bow'\)"):
        read_svg(svg(tmp_path, body), scale=1.0)


def test_svg_needs_a_positive_scale(tmp_path):
    with pytest.raises(ValueError, match="scale"):
        read_svg(svg(tmp_path, '<rect width="1" height="1"/>'), scale=0.0)


# ---------------------------------------------------------------- the shipped die cavity

def readme_value(pattern: str) -> float:
    text = (GEOMETRY_DIR / "README.md").read_text()
    match = re.search(pattern, text)
    assert match, f"README.md states no {pattern!r}"
    return float(match.group(1))


def turning_angles(ring) -> np.ndarray:
    """Signed change of direction [deg] at each vertex of a closed ring."""
    xy = np.asarray(ring.coords)[:-1]
    d = np.roll(xy, -1, axis=0) - xy
    heading = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    return (heading - np.roll(heading, 1) + 180.0) % 360.0 - 180.0


@pytest.fixture(scope="module")
def die_cavity():
    return read_dxf(GEOMETRY_DIR / "die_cavity.dxf", resolution=1e-5)  # dx/100 at dx = 1 mm


def test_die_cavity_is_one_polygon_with_the_stated_area(die_cavity):
    region = die_cavity.region
    assert region.geom_type == "Polygon" and region.is_valid and len(region.interiors) == 0
    stated = readme_value(r"\*\*([0-9.]+) × 10⁻³ m²\*\*") * 1e-3
    assert region.area == pytest.approx(stated, rel=5e-3)
    assert die_cavity.thin == ()
    w, h = region.bounds[2] - region.bounds[0], region.bounds[3] - region.bounds[1]
    assert 0.1 <= max(w, h) <= 0.2


def test_die_cavity_has_arcs_and_right_angle_corners(die_cavity):
    turns = turning_angles(die_cavity.region.exterior)
    corners = np.count_nonzero(np.abs(np.abs(turns) - 90.0) < 1.0)
    assert corners >= 4
    # arc pieces: more than two points, all at one distance from their circumcentre
    arcs = []
    for piece in die_cavity.edges["WALL"]:
        xy = np.asarray(piece.coords)
        if len(xy) < 3:
            continue
        a, b, c = xy[0], xy[len(xy) // 2], xy[-1]
        m = np.array([b - a, c - a]) * 2
        centre = a + np.linalg.solve(m, [np.dot(b - a, b - a), np.dot(c - a, c - a)])
        r = np.hypot(*(xy - centre).T)
        assert np.ptp(r) < 1e-9 * r.mean()
        arcs.append(r.mean())
    assert len(arcs) >= 2
    # the README's 15 mm channel: eroding by 7 mm leaves one connected piece, so there is no
    # constriction narrower than 14 mm (14 particles at dx = 1 mm)
    assert die_cavity.region.buffer(-7e-3).geom_type == "Polygon"


def test_die_cavity_gate(die_cavity):
    (gate,) = die_cavity.edges["GATE"]
    stated = readme_value(r"length \*\*([0-9.]+) mm\*\*") * 1e-3
    assert gate.length == pytest.approx(stated, rel=1e-12)
    assert die_cavity.region.boundary.buffer(1e-9).covers(gate)
    (x0, y0), (x1, y1) = gate.coords
    assert y0 == y1 == pytest.approx(die_cavity.region.bounds[1])  # straight, on the lowest edge


def test_die_cavity_fill_time(die_cavity):
    # inflow at 8.7 m/s through the gate fills the channel in 60-66 ms, so the last frame
    # (53.64 ms) shows it about 85 % full
    (gate,) = die_cavity.edges["GATE"]
    fill = die_cavity.region.area / (gate.length * 8.7)
    assert 0.060 <= fill <= 0.066
    assert fill == pytest.approx(readme_value(r"fill time \*\*([0-9.]+) ms\*\*") * 1e-3, rel=5e-3)


def test_die_cavity_file_is_what_the_script_writes(tmp_path, monkeypatch):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_die_cavity", GEOMETRY_DIR / "make_die_cavity.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    doc = ezdxf.new("R2000", setup=False)
    doc.header["$INSUNITS"] = 4
    module.build(doc)
    doc.saveas(tmp_path / "fresh.dxf")
    fresh = read_dxf(tmp_path / "fresh.dxf", resolution=1e-5)
    shipped = read_dxf(GEOMETRY_DIR / "die_cavity.dxf", resolution=1e-5)
    assert fresh.region.symmetric_difference(shipped.region).area < 1e-12
