"""Output options: the fields written, float32 storage, zlib compression, windows of denser
frames and static walls written once (the ``output`` section), and the size estimate that
follows them."""

from __future__ import annotations

from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr

import sphkit
from sphkit.config import ConfigError, load_config
from sphkit.engine import Simulation
from sphkit.io.netcdf import RunWriter
from sphkit.resources import STATIC_LAYOUT_BYTES, estimate_resources

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "dam_break.yaml"
BASE = ["case.dx=0.05", "integrator.t_end=0.05", "output.every=0.01", "run.progress=false", "run.threads=1"]


def _run(tmp_path, name, *overrides):
    path = tmp_path / f"{name}.nc"
    cfg = load_config(CONFIG, [*BASE, f"output.path={path}", *overrides])
    sim = Simulation(cfg)
    sim.run(progress=False)
    return path, cfg


def test_float32_compressed_and_selected_fields_hold_the_same_values(tmp_path):
    full, cfg = _run(tmp_path, "full")
    small, _ = _run(tmp_path, "small", "output.fields=[position, density, state]", "output.precision=float32",
                    "output.compression=4")
    with sphkit.open_run(full) as a, sphkit.open_run(small) as b:
        assert set(b.data_vars) & {"velocity", "pressure", "lost"} == set()
        assert b.position.dtype == np.float32 and b.density.dtype == np.float32 and b.state.dtype == np.int8
        assert np.array_equal(b.position.values, a.position.values.astype(np.float32))
        assert np.array_equal(b.density.values, a.density.values.astype(np.float32))
        assert np.array_equal(b.state.values, a.state.values)
        assert np.array_equal(b.time.values, a.time.values)
        nc_b = b.encoding.get("source")
        assert nc_b and Path(nc_b).samefile(small)
        assert b.position.encoding.get("zlib") and not a.position.encoding.get("zlib")
    # lossless compression alone gives the very same values
    packed, _ = _run(tmp_path, "packed", "output.compression=6")
    with sphkit.open_run(full) as a, sphkit.open_run(packed) as c:
        for name in ("position", "velocity", "density", "pressure", "state"):
            assert np.array_equal(a[name].values, c[name].values)
    sizes = {p.stem: p.stat().st_size for p in (full, small, packed)}
    assert sizes["packed"] < sizes["full"] and sizes["small"] < 0.4 * sizes["full"]


def test_the_estimate_follows_the_fields_and_the_precision(tmp_path):
    full = load_config(CONFIG, BASE)
    small = load_config(CONFIG, [*BASE, "output.fields=[position, density]", "output.precision=float32"])
    a, b = estimate_resources(full), estimate_resources(small)
    n = a.n_fluid + a.n_wall
    # float64: position 16, velocity 16, density 8, pressure 8, lost 1, state 1 bytes a particle
    assert a.frame_data_bytes - b.frame_data_bytes == n * ((16 + 16 + 8 + 8 + 1 + 1) - (8 + 4))
    path, _ = _run(tmp_path, "est", "output.fields=[position, density]", "output.precision=float32")
    est = estimate_resources(small, path)
    # a 0.2 MB file, where the fixed header part of the estimate weighs most: measured +7 %
    assert 0 <= est.run_file_bytes / path.stat().st_size - 1 < 0.1


def test_windows_add_denser_frames_and_the_steps_land_on_them(tmp_path):
    path, cfg = _run(tmp_path, "win", "output.windows=[{start: 0.02, end: 0.03, every: 0.0025}]")
    expected = np.unique(np.round(np.r_[np.arange(6) * 0.01, 0.02 + np.arange(5) * 0.0025], 12))
    with sphkit.open_run(path) as ds:
        assert np.allclose(ds.time.values, expected, rtol=0, atol=1e-12)
    assert cfg.output.frame_count(0.05) >= expected.size
    assert cfg.output.next_frame_time(0.0) == 0.01
    assert cfg.output.next_frame_time(0.02) == pytest.approx(0.0225)
    assert cfg.output.next_frame_time(0.03) == pytest.approx(0.04)


@pytest.mark.parametrize("override, key", [
    ("output.windows=[{start: 0.03, end: 0.02, every: 0.001}]", "output.windows[0].end"),
    ("output.precision=float16", "output.precision"),
    ("output.compression=10", "output.compression"),
    ("output.fields=[density, density]", "output.fields"),
    ("output.static_walls=sometimes", "output.static_walls = 'sometimes': Input should be 'every_frame' or 'once'"),
])
def test_bad_output_options_are_refused(override, key):
    with pytest.raises(ConfigError) as err:
        load_config(CONFIG, [*BASE, override])
    assert key in str(err.value)


def test_an_unknown_field_is_refused_before_the_run(tmp_path):
    cfg = load_config(CONFIG, [*BASE, f"output.path={tmp_path / 'x.nc'}", "output.fields=[position, vorticity]"])
    with pytest.raises(ValueError, match=r"output\.fields: \['vorticity'\].*allowed: \['position', 'velocity'"):
        Simulation(cfg)
    assert not (tmp_path / "x.nc").exists()


def _same_run(a, b) -> None:
    """The datasets of two runs of one config but for the output options are identical: every
    variable, coordinate and attribute (the config text aside, which names the options)."""
    assert {k: v for k, v in a.attrs.items() if k not in ("config_yaml", "history")} == \
        {k: v for k, v in b.attrs.items() if k not in ("config_yaml", "history")}
    xr.testing.assert_identical(a.load().drop_attrs(deep=False), b.load().drop_attrs(deep=False))
    assert list(a.data_vars) == list(b.data_vars)


def test_static_walls_once_reads_back_the_same_run_from_a_smaller_file(tmp_path):
    full, cfg = _run(tmp_path, "full")
    once, cfg_once = _run(tmp_path, "once", "output.static_walls=once")
    with sphkit.open_run(full) as a, sphkit.open_run(once) as b:
        _same_run(a, b)
        walls = int((a.tag.values != 0).sum())
        n, frames = a.sizes["particle"], a.sizes["time"]
    with netCDF4.Dataset(once) as nc:  # the walls are not in the frames
        assert nc.variables["position"].dimensions == ("time", "moving_particle", "spatial")
        assert nc.dimensions["static_particle"].size == walls and nc.dimensions["moving_particle"].size == n - walls
        assert nc.variables["density"].dimensions == ("time", "particle")
    # position and velocity (2 × 16 bytes), lost and state (2 × 1) of each wall, in all frames
    # but the first, less the ids of the two particle axes and their headers
    saved = full.stat().st_size - once.stat().st_size
    assert saved >= (frames - 1) * walls * 34 - 8 * n - STATIC_LAYOUT_BYTES
    # the estimate: each frame lacks exactly those bytes, and it still bounds the file from above
    a, b = estimate_resources(cfg), estimate_resources(cfg_once)
    assert b.n_wall == walls
    assert a.frame_data_bytes - b.frame_data_bytes == walls * (16 + 16 + 1 + 1)
    assert b.static_bytes - a.static_bytes == walls * 34 + 8 * n + STATIC_LAYOUT_BYTES
    assert 0 <= b.run_file_bytes / once.stat().st_size - 1 < 0.1


def test_static_walls_once_resumes_to_the_uninterrupted_run(tmp_path):
    straight, _ = _run(tmp_path, "straight", "output.static_walls=once")
    part = tmp_path / "part.nc"
    sets = [*BASE, f"output.path={part}", "output.static_walls=once"]
    Simulation(load_config(CONFIG, [*sets, "integrator.t_end=0.02"])).run(progress=False)
    Simulation(load_config(CONFIG, sets), resume=True).run(progress=False)
    with sphkit.open_run(straight) as a, sphkit.open_run(part) as b:
        assert b.sizes["time"] == 6
        _same_run(a, b)


def _frame(n, pos):
    return {"position": pos, "density": np.full(n, 1000.0), "state": (np.arange(n) % 3).astype(np.int8)}


def test_the_writer_keeps_static_particles_once_and_open_run_joins_any_selection(tmp_path):
    n, static = 9, np.array([0, 4, 5, 8])
    rng = np.random.default_rng(1)
    pos = rng.random((n, 2)).astype(np.float32)
    frames = []
    path = tmp_path / "split.nc"
    with RunWriter(path, n, 2, {"mass": np.ones(n)}, {}, fields=("position", "density", "state"),
                   diagnostics=("dt",), static_particles=static, static_fields=("position", "state")) as w:
        for k in range(4):
            pos = pos.copy()
            pos[np.setdiff1d(np.arange(n), static)] += np.float32(0.25)
            frames.append(pos)
            w.write_frame(0.1 * k, _frame(n, pos), {"dt": 0.1})
        moved = pos.copy()
        moved[4, 1] += 1e-3
        with pytest.raises(ValueError, match=r"field 'position': 1 static particle\(s\) changed .*ids \[4\]"):
            w.write_frame(0.5, _frame(n, moved), {"dt": 0.1})
        assert w.n_frames == 4  # nothing of the refused frame is written
    expected = np.stack(frames)
    with sphkit.open_run(path) as ds:
        assert ds.position.dims == ("time", "particle", "spatial") and ds.position.dtype == np.float32
        assert set(ds.sizes) == {"time", "particle", "spatial"}
        assert np.array_equal(ds.position.values, expected)
        for key in [(-1,), (slice(None, None, -1), [8, 1, 4]), (2, slice(1, 8, 3), 1), ([0, 3], 5)]:
            assert np.array_equal(ds.position.values[key], expected[key]), key
        assert np.array_equal(ds.state.values, np.tile((np.arange(n) % 3).astype(np.int8), (4, 1)))
    # appending needs the same static particles
    with pytest.raises(ValueError, match="written with 4 static particles"):
        RunWriter(path, n, 2, {}, {}, fields=("position", "density", "state"), diagnostics=("dt",), append_at=4)
    with RunWriter(path, n, 2, {}, {}, fields=("position", "density", "state"), diagnostics=("dt",), append_at=4,
                   static_particles=static, static_fields=("position", "state")) as w:
        with pytest.raises(ValueError, match="static particle"):
            w.write_frame(0.4, _frame(n, moved), {"dt": 0.1})
        w.write_frame(0.4, _frame(n, pos), {"dt": 0.1})
    with sphkit.open_run(path) as ds:
        assert np.array_equal(ds.position.values[-1], pos)
