"""Pictures of a run's frame (:mod:`sphkit.io.plotting`, ``sphkit plot``), on tiny runs: a
hydrostatic tank (walls as particles), a ring cavity (walls from its outline), a box cavity fed
through an inlet gate (buffer particles, the gate left open) and a hand-written 3-D file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
import xarray as xr
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba
from matplotlib.image import imread

from sphkit.cli import main
from sphkit.config import load_config, validate_config
from sphkit.engine import Simulation
from sphkit.io.netcdf import RunWriter
from sphkit.io.plotting import INLET_COLOUR, render_frame
from sphkit.particles import DUMMY, FLUID, INACTIVE, INLET, LOST

RING = {"kind": "difference", "base": {"kind": "circle", "centre": [0.0, 0.0], "radius": 0.2},
        "minus": [{"kind": "circle", "centre": [0.0, 0.0], "radius": 0.06}]}
BOX = {"kind": "rectangle", "lo": [0.0, 0.0], "hi": [0.3, 0.15]}
GATE = (0.04, 0.08)  # the inlet's gate on the box's left side x = 0 [m]


def scene(tmp, name, dx, bodies):
    return validate_config({
        "name": name,
        "case": {"kind": "scene", "dx": dx, "speed": 1.0, "depth": 0.2, "bodies": bodies},
        "kernel": {"kind": "wendland_c2", "h_factor": 1.3},
        "boundary": {"kind": "dummy"},
        "eos": {"kind": "tait", "c0": "auto"},
        "viscosity": {"kind": "artificial", "alpha": 0.1},
        "integrator": {"kind": "predictor_corrector", "t_end": 0.01},
        "output": {"every": 0.005, "path": str(tmp / f"{name}.nc")},
        "run": {"threads": 1, "progress": False},
    })


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("plot")
    cfgs = {
        "tank": load_config("configs/hydrostatic_tank.yaml", ["case.dx=0.05", "integrator.t_end=0.01",
                                                               "output.every=0.005", f"output.path={tmp}/h.nc"]),
        "ring": scene(tmp, "ring", 0.02, [{"kind": "cavity", "name": "mould", "geometry": RING},
                                          {"kind": "fluid_region", "name": "water", "of": "mould", "level": 0.0}]),
        "gate": scene(tmp, "gate", 0.01, [
            {"kind": "cavity", "name": "mould", "geometry": BOX},
            {"kind": "inlet", "name": "gate", "a": [0.0, GATE[0]], "b": [0.0, GATE[1]], "direction": [1.0, 0.0],
             "speed": 1.0},
            {"kind": "fluid_region", "name": "water", "of": "mould", "level": 0.02}]),
    }
    for cfg in cfgs.values():
        Simulation(cfg).run(progress=False)
    return {k: Path(cfg.output.path) for k, cfg in cfgs.items()}


def scatter(fig, label):
    (sc,) = [c for c in fig.axes[0].collections if c.get_label() == label]
    return sc


def walls(fig):
    return [c for c in fig.axes[0].collections if isinstance(c, LineCollection) and c.get_label() == "walls"]


@pytest.mark.parametrize("field, label", [("speed", "particle speed [m s-1]"),
                                          ("pressure", "particle pressure [Pa]"),
                                          ("density", "particle density [kg m-3]")])
def test_png_size_colour_range_and_wall_particles(runs, tmp_path, field, label):
    png = tmp_path / "f.png"
    fig = render_frame(runs["tank"], time=0.0062, field=field, out=png, size=(640, 480), dpi=80)
    assert imread(png).shape[:2] == (480, 640)
    with xr.open_dataset(runs["tank"]) as ds:
        f = ds.isel(time=1)  # t = 5 ms, the frame nearest 6.2 ms
        fl = f.state.values == FLUID
        values = np.linalg.norm(f.velocity.values, axis=-1) if field == "speed" else f[field].values
        want = values[fl]
        wall_xy = f.position.values[f.state.values == DUMMY]
    sc = scatter(fig, "fluid")
    assert (sc.norm.vmin, sc.norm.vmax) == (want.min(), want.max())
    assert want.max() > want.min()
    np.testing.assert_array_equal(np.sort(sc.get_array()), np.sort(want))
    assert fig.axes[1].get_ylabel() == label  # the colour bar
    ax = fig.axes[0]
    assert ax.get_aspect() == 1.0 and ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert ax.get_title() == "hydrostatic_tank: t = 5 ms"
    # no geometry walls in a named case: the wall particles of the frame, as grey dots
    assert not walls(fig)
    np.testing.assert_array_equal(scatter(fig, "wall particles").get_offsets(), wall_xy)


def test_cavity_walls_drawn_from_its_outline(runs):
    fig = render_frame(runs["ring"], field="pressure")
    (lines,) = walls(fig)
    xy = np.vstack(lines.get_segments())
    r = np.hypot(xy[:, 0], xy[:, 1])
    # every vertex on one of the two circles, and both drawn all round (chord error 0.01 dx)
    on_outer, on_inner = np.abs(r - 0.2) < 1e-9, np.abs(r - 0.06) < 1e-9
    assert np.all(on_outer | on_inner)
    length = sum(shapely.LineString(s).length for s in lines.get_segments())
    assert abs(length / (2 * math.pi * (0.2 + 0.06)) - 1) < 1e-3
    # the cavity's wall particles are not drawn as well
    assert len(scatter(fig, "wall particles").get_offsets()) == 0
    with xr.open_dataset(runs["ring"]) as ds:
        assert len(scatter(fig, "fluid").get_offsets()) == int((ds.state.values[-1] == FLUID).sum())
    assert fig.axes[0].get_title() == "ring: t = 10 ms"


def test_inlet_buffer_coloured_and_gate_left_open(runs):
    fig = render_frame(runs["gate"], time=0.01)
    with xr.open_dataset(runs["gate"]) as ds:
        st, pos = ds.state.values[-1], ds.position.values[-1]
    assert (st == INACTIVE).sum() > 0  # the pool, not drawn
    buffer = scatter(fig, "inlet buffer")
    np.testing.assert_array_equal(buffer.get_offsets(), pos[st == INLET])
    assert tuple(buffer.get_facecolor()[0]) == to_rgba(INLET_COLOUR)
    drawn = sum(len(scatter(fig, k).get_offsets()) for k in ("fluid", "inlet buffer", "wall particles"))
    assert drawn == int(((st == FLUID) | (st == INLET)).sum())
    # the box's outline but the gate, where the buffer cleared the wall (cut on a dx/8 sampling)
    (lines,) = walls(fig)
    outline = shapely.MultiLineString(lines.get_segments())
    box = shapely.box(0.0, 0.0, 0.3, 0.15)
    assert outline.hausdorff_distance(box.boundary) < 0.03  # all of it but the gap (0.04 m)
    assert shapely.distance(outline, box.boundary) == 0
    gate = shapely.LineString([(0.0, GATE[0] + 0.002), (0.0, GATE[1] - 0.002)])
    assert outline.intersection(gate).length == 0
    gap = GATE[1] - GATE[0]
    assert abs(outline.length - (box.length - gap)) < 0.01 / 4


def test_wrong_field_and_time_are_named(runs):
    with pytest.raises(ValueError, match=r"field 'vorticity' is not in the run file; fields: speed, .*pressure"):
        render_frame(runs["tank"], field="vorticity")
    with pytest.raises(ValueError, match=r"time 0.5 s is outside the run's frames: 0 s to 0.01 s \(3 frames\)"):
        render_frame(runs["tank"], time=0.5)


def test_cli_writes_the_png(runs, capsys):
    assert main(["plot", str(runs["tank"]), "--time", "0.01", "--field", "density"]) == 0
    out = capsys.readouterr().out.strip()
    assert out.endswith("h_10ms_density.png")
    assert imread(out).shape[:2] == (700, 1000)
    png = runs["tank"].parent / "sub" / "x.png"
    assert main(["plot", str(runs["tank"]), "-o", str(png), "--size", "300x200"]) == 0
    assert imread(png).shape[:2] == (200, 300)


@pytest.mark.parametrize("args, message", [
    (["--field", "nope"], "field 'nope' is not in the run file"),
    (["--time", "-1"], "outside the run's frames"),
    (["--size", "big"], "give WIDTHxHEIGHT in pixels"),
])
def test_cli_bad_arguments(runs, capsys, args, message):
    assert main(["plot", str(runs["tank"]), *args]) == 2
    assert message in capsys.readouterr().err


def test_cli_missing_file_and_bad_option(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "none.nc")]) == 2
    assert "No such file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["plot", str(tmp_path / "none.nc"), "--time", "soon"])
    assert exc.value.code == 2


def test_3d_run_is_projected_onto_xz(tmp_path):
    """A file written by hand: fluid, a wall particle, a lost and an inactive one, no config."""
    tags = np.array([FLUID, FLUID, FLUID, DUMMY, LOST, INACTIVE], dtype=np.int8)
    pos = np.array([[0.0, 0.2, 0.0], [0.1, 0.0, 0.1], [0.1, 0.1, 0.1], [0.2, 0.0, -0.1],
                    [5.0, 5.0, 5.0], [-5.0, 0.0, 0.0]])
    path = tmp_path / "cube.nc"
    flags = {"flag_values": [0, 1, 2, 3, 4, 5], "flag_meanings": "fluid dummy repulsive inlet inactive lost"}
    with RunWriter(path, 6, 3, static={"mass": np.full(6, 1e-3), "tag": tags}, attrs={"run_name": "cube"},
                   fields=("position", "velocity", "density", "pressure", "state"), diagnostics=(),
                   static_attrs={"tag": flags}, dtypes={"state": np.int8}) as w:
        w.write_frame(0.002, {"position": pos, "velocity": np.zeros((6, 3)), "density": np.full(6, 1000.0),
                              "pressure": np.arange(6.0), "state": tags}, {})
    with xr.open_dataset(path) as ds:
        fig = render_frame(ds, field="pressure")
        assert ds.position.shape == (1, 6, 3)  # the caller's dataset is left open
    ax = fig.axes[0]
    assert ax.get_title() == "cube: t = 2 ms, projection onto x–z" and ax.get_ylabel() == "z [m]"
    sc = scatter(fig, "fluid")
    # nearest the viewer on the −y side last: y = 0.2, 0.1, 0.0
    np.testing.assert_array_equal(sc.get_offsets(), [[0.0, 0.0], [0.1, 0.1], [0.1, 0.1]])
    np.testing.assert_array_equal(sc.get_array(), [0.0, 2.0, 1.0])
    np.testing.assert_array_equal(scatter(fig, "wall particles").get_offsets(), [[0.2, -0.1]])
    # lost and inactive particles neither drawn nor in the limits
    assert ax.get_xlim()[1] < 1 and ax.get_ylim()[0] > -1
