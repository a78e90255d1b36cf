"""Geometry in the config (sphkit.geometry.shapes): validation messages, areas and lengths
against exact values, the chord error of discretised arcs, thin walls and composition."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from sphkit.config.loading import ConfigError
from sphkit.geometry.shapes import Outline, arc_points, build_outline, circle_points, parse_geometry

HERE = Path(".")


def build(data, resolution=1e-4) -> Outline:
    return build_outline(parse_geometry(data), HERE, resolution)


def rect(lo, hi):
    return {"kind": "rectangle", "lo": list(lo), "hi": list(hi)}


def circle(c, r):
    return {"kind": "circle", "centre": list(c), "radius": r}


# ---------------------------------------------------------------- areas and lengths

def test_annulus_area_within_the_discretisation_bound():
    R, r, res = 2.0, 0.5, 1e-3
    out = build({"kind": "difference", "base": circle((1, 1), R), "minus": [circle((1, 1), r)]}, res)
    exact = math.pi * (R**2 - r**2)
    # inscribed polygons lose at most perimeter × chord error: the disc loses up to 2πR res,
    # the hole up to 2πr res (which adds area back)
    assert out.region.geom_type == "Polygon" and len(out.region.interiors) == 1
    assert exact - 2 * math.pi * R * res <= out.region.area <= exact + 2 * math.pi * r * res
    assert out.region.area != pytest.approx(exact, abs=1e-12)  # discretised, not exact


def test_rectangle_minus_circle():
    res = 1e-4
    out = build({"kind": "difference", "base": rect((0, 0), (3, 2)), "minus": [circle((1.5, 1), 0.6)]}, res)
    exact = 6.0 - math.pi * 0.36
    assert exact <= out.region.area <= exact + 2 * math.pi * 0.6 * res
    assert not out.region.contains(shapely.Point(1.5, 1.0))
    assert out.region.contains(shapely.Point(0.5, 1.0))


def test_union_of_overlapping_rectangles():
    out = build({"kind": "union", "parts": [rect((0, 0), (2, 1)), rect((1, 0.5), (3, 2))]})
    assert out.region.area == pytest.approx(2 + 3 - 0.5, rel=1e-12)
    assert out.region.geom_type == "Polygon"
    assert out.region.length == pytest.approx(2 * 3 + 2 * 2, rel=1e-12)  # the L-shape's perimeter


def test_disjoint_union_is_a_multipolygon_and_edges_name_the_parts():
    out = build({"kind": "union", "parts": [rect((0, 0), (1, 1)), circle((5, 0), 1)]})
    assert out.region.geom_type == "MultiPolygon"
    assert set(out.edges) == {"geometry.parts[0]", "geometry.parts[1]"}
    assert sum(e.length for e in out.edges["geometry.parts[0]"]) == pytest.approx(4.0)


def test_edges_are_clipped_to_the_final_boundary():
    # the right half of the square lies under the second rectangle: its left edge and the left
    # halves of its top and bottom edges stay on the union's boundary
    out = build({"kind": "union", "parts": [rect((0, 0), (1, 1)), rect((0.5, -1), (2, 2))]})
    assert sum(e.length for e in out.edges["geometry.parts[0]"]) == pytest.approx(0.5 + 1 + 0.5, rel=1e-12)
    assert sum(e.length for e in out.edges["geometry.parts[1]"]) == pytest.approx(2 * 1.5 + 2 * 3 - 1, rel=1e-12)
    # a hole's edges become part of the boundary; the cut-away part of the base's edge does not
    res = 1e-4
    out = build({"kind": "difference", "base": rect((0, 0), (2, 1)),
                 "minus": [circle((1, 0.5), 0.25), rect((1.5, -1), (3, 3))]}, res)
    assert sum(e.length for e in out.edges["geometry.base"]) == pytest.approx(1.5 * 2 + 1, rel=1e-12)
    hole = sum(e.length for e in out.edges["geometry.minus[0]"])
    ring = circle_points((1, 0.5), 0.25, res)
    assert hole == pytest.approx(shapely.LinearRing(ring).length, rel=1e-12)
    assert sum(e.length for e in out.edges["geometry.minus[1]"]) == pytest.approx(1.0, rel=1e-12)


def test_polygon_and_closed_polyline_bound_the_same_region():
    pts = [[0, 0], [4, 0], [4, 3]]
    a = build({"kind": "polygon", "points": pts})
    b = build({"kind": "polyline", "points": pts, "closed": True})
    assert a.region.area == pytest.approx(6.0) and b.region.equals(a.region)
    assert a.thin == () and b.thin == ()


# ---------------------------------------------------------------- chord error

def chord_error(points: np.ndarray, centre, radius: float, start: float, sweep: float) -> float:
    """Largest distance from the exact arc (densely sampled) to the polyline."""
    t = start + sweep * np.linspace(0, 1, 4001)
    dense = shapely.points(np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)]))
    return float(shapely.distance(dense, shapely.LineString(points)).max())


@settings(max_examples=60, deadline=None)
@given(radius=st.floats(1e-3, 10.0), rel_res=st.floats(1e-5, 0.5),
       start=st.floats(-360, 360), sweep=st.floats(1.0, 359.0))
def test_arc_chord_error_is_below_the_resolution(radius, rel_res, start, sweep):
    res = rel_res * radius
    pts = arc_points((0.3, -0.2), radius, math.radians(start), math.radians(sweep), res)
    assert np.allclose(np.hypot(pts[:, 0] - 0.3, pts[:, 1] + 0.2), radius)  # vertices on the arc
    assert chord_error(pts, (0.3, -0.2), radius, math.radians(start), math.radians(sweep)) <= res * (1 + 1e-9)
    # and not much finer than needed: one chord fewer would exceed the resolution
    n = len(pts) - 1
    if n > 1:
        step = math.radians(sweep) / (n - 1)
        assert radius * (1 - math.cos(step / 2)) > res


@settings(max_examples=30, deadline=None)
@given(radius=st.floats(1e-2, 5.0), rel_res=st.floats(1e-5, 0.05))
def test_circle_chord_error_is_below_the_resolution(radius, rel_res):
    res = rel_res * radius
    pts = circle_points((0, 0), radius, res)
    ring = np.vstack([pts, pts[:1]])
    assert chord_error(ring, (0, 0), radius, 0.0, 2 * math.pi) <= res * (1 + 1e-9)


def test_config_arc_runs_counter_clockwise_from_start_to_end():
    # 350° → 10° is the short 20° arc through 0°, not the 340° one
    out = build({"kind": "union", "parts": [
        circle((0, 0), 2),
        {"kind": "arc", "centre": [0, 0], "radius": 1, "start_deg": 350, "end_deg": 10}]}, 1e-5)
    (arc,) = out.thin
    assert math.radians(20) * (1 - 1e-5) < arc.length < math.radians(20)  # inscribed: a little short
    assert arc.coords[0] == pytest.approx((math.cos(math.radians(-10)), math.sin(math.radians(-10))))
    assert max(x for x, _ in arc.coords) == pytest.approx(1.0, abs=1e-5)  # passes through (1, 0)


# ---------------------------------------------------------------- thin walls

def test_open_curves_inside_the_region_are_thin_walls():
    out = build({"kind": "union", "parts": [
        rect((0, 0), (4, 2)),
        {"kind": "segment", "a": [1, 0], "b": [1, 1.5]},  # a baffle standing on the floor
        {"kind": "polyline", "points": [[2, 0.5], [3, 0.5], [3, 1.5]]},
    ]})
    assert out.region.area == pytest.approx(8.0)
    assert sorted(round(t.length, 9) for t in out.thin) == [1.5, 2.0]
    assert all(t.geom_type == "LineString" for t in out.thin)


def test_open_curve_outside_the_region_is_an_error_naming_it():
    with pytest.raises(ValueError) as err:
        build({"kind": "union", "parts": [rect((0, 0), (1, 1)), {"kind": "segment", "a": [0.5, 0.5], "b": [2, 0.5]}]})
    assert "geometry.parts[1]" in str(err.value) and "outside the region" in str(err.value)


def test_thin_wall_cut_away_by_a_difference_is_an_error():
    spec = {"kind": "difference",
            "base": {"kind": "union", "parts": [rect((0, 0), (2, 1)), {"kind": "segment", "a": [0.2, 0.5], "b": [1.8, 0.5]}]},
            "minus": [rect((1, 0), (2, 1))]}
    with pytest.raises(ValueError, match=r"geometry\.base\.parts\[1\]"):
        build(spec)


def test_open_curve_in_difference_minus_is_an_error():
    spec = {"kind": "difference", "base": rect((0, 0), (2, 1)),
            "minus": [circle((1, 0.5), 0.2), {"kind": "arc", "centre": [1, 0.5], "radius": 0.3,
                                              "start_deg": 0, "end_deg": 90}]}
    with pytest.raises(ValueError, match=r"geometry\.minus\[1\]: an open curve cannot be subtracted"):
        build(spec)


def test_a_lone_open_curve_has_no_region_to_lie_in():
    with pytest.raises(ValueError, match="outside the region"):
        build({"kind": "segment", "a": [0, 0], "b": [1, 0]})


def test_thin_wall_ending_on_a_curved_boundary_is_accepted():
    # the wall reaches the exact circle, which the inscribed polygon misses by up to res
    res = 1e-3
    out = build({"kind": "union", "parts": [circle((0, 0), 1), {"kind": "segment", "a": [0, 0],
                                                              "b": [math.cos(0.1), math.sin(0.1)]}]}, res)
    assert len(out.thin) == 1


# ---------------------------------------------------------------- validation

BAD = [
    ({"kind": "circle", "centre": [0, 0], "radius": -1.0}, "geometry.radius = -1.0", "greater than 0"),
    ({"kind": "circle", "centre": [0, 0], "radius": 0}, "geometry.radius = 0", "greater than 0"),
    ({"kind": "union", "parts": [rect((0, 0), (1, 1)), {"kind": "difference", "base": rect((0, 0), (1, 1)),
                                                       "minus": [circle((0, 0), -2)]}]},
     "geometry.parts[1].minus[0].radius = -2", "greater than 0"),
    ({"kind": "rectangle", "lo": [0, 0], "hi": [1, 0]}, "geometry = ", "hi = (1, 0) must exceed lo = (0, 0)"),
    ({"kind": "union", "parts": [rect((0, 0), (1, 1)), rect((2, 2), (1, 3))]},
     "geometry.parts[1] = ", "hi = (1, 3) must exceed lo = (2, 2)"),
    ({"kind": "polygon", "points": [[0, 0], [1, 1]]}, "geometry = ", "2 distinct points"),
    ({"kind": "polygon", "points": [[0, 0], [1, 1], [1, 0], [0, 1]]}, "geometry = ", "crosses itself at (0.5, 0.5)"),
    ({"kind": "polyline", "points": [[0, 0], [2, 0], [2, 1], [1, -1]]}, "geometry = ", "crosses itself at (1.5, 0)"),
    ({"kind": "polyline", "closed": True, "points": [[0, 0], [2, 0], [0, 1], [2, 1]]}, "geometry = ",
     "crosses itself at (1, 0.5)"),
    ({"kind": "polyline", "points": [[0, 0], [1, 0], [1, 1], [0, 0]]}, "geometry = ", "set closed: true"),
    ({"kind": "polyline", "points": [[3, 3]]}, "geometry = ", "1 distinct points"),
    ({"kind": "segment", "a": [1, 2], "b": [1, 2]}, "geometry = ", "zero length: a = b = (1, 2)"),
    ({"kind": "arc", "centre": [0, 0], "radius": 1, "start_deg": 30, "end_deg": 30}, "geometry = ",
     "start_deg = 30.0 and end_deg = 30.0 are the same angle"),
    ({"kind": "arc", "centre": [0, 0], "radius": 1, "start_deg": -90, "end_deg": 270}, "geometry = ",
     "same angle (mod 360)"),
    ({"kind": "circle", "centre": [0, float("nan")], "radius": 1}, "geometry.centre[1] = nan",
     "give a finite number"),
    ({"kind": "rectangle", "lo": [0, 0], "hi": [float("inf"), 1]}, "geometry.hi[0] = inf", "give a finite number"),
    ({"kind": "arc", "centre": [0, 0], "radius": 1, "start_deg": float("inf"), "end_deg": 1},
     "geometry.start_deg = inf", "finite"),
    ({"kind": "circle", "centre": [0, 0], "radius": 1, "radus": 2}, "geometry.radus = 2",
     "unknown key 'radus'; allowed keys: centre, kind, radius"),
    ({"kind": "square", "lo": [0, 0]}, "geometry.kind = 'square'", "unknown kind"),
    ({"kind": "circle", "centre": [0, 0, 1], "radius": 1}, "geometry.centre", "at most 2 items"),
    ({"kind": "union", "parts": []}, "geometry.parts = []", "at least 1 item"),
    ({"kind": "svg", "path": "a.svg"}, "geometry.scale", "required key is missing"),
    ({"kind": "dxf", "path": "a.dxf", "scale": -2}, "geometry.scale = -2", "greater than 0"),
]


@pytest.mark.parametrize("data, where, what", BAD, ids=[f"bad{k}" for k in range(len(BAD))])
def test_validation_errors_name_the_key_path_and_the_value(data, where, what):
    with pytest.raises(ConfigError) as err:
        parse_geometry(data)
    msg = str(err.value)
    assert where in msg and what in msg, msg


def test_build_outline_validates_a_raw_mapping_and_the_resolution():
    with pytest.raises(ConfigError, match=r"geometry\.radius"):
        build_outline({"kind": "circle", "centre": [0, 0], "radius": -1}, HERE, 1e-3)
    for res in (0.0, -1e-3, float("nan")):
        with pytest.raises(ValueError, match="resolution"):
            build_outline({"kind": "circle", "centre": [0, 0], "radius": 1}, HERE, res)


def test_outline_is_frozen():
    out = build(rect((0, 0), (1, 1)))
    with pytest.raises(AttributeError):
        out.region = shapely.Polygon()


def test_missing_cad_file_names_the_element():
    with pytest.raises(ValueError, match=r"geometry\.parts\[1\] \(dxf 'nope\.dxf'\): cannot read"):
        build({"kind": "union", "parts": [rect((0, 0), (1, 1)), {"kind": "dxf", "path": "nope.dxf"}]})
