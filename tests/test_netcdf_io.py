"""Tests for sphkit.io.netcdf: run files written frame by frame and read back with xarray."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sphkit.io.netcdf import RunWriter, open_run, open_runs

N, DIM = 5, 2


def make_frame(k: int, n: int = N, dim: int = DIM, seed: int = 0):
    """Frame ``k`` of a deterministic fake run: (time [s], fields, diagnostics)."""
    rng = np.random.default_rng(seed * 1000 + k)
    fields = {
        "position": rng.random((n, dim)),
        "velocity": rng.standard_normal((n, dim)),
        "density": 1000.0 + rng.standard_normal(n),
        "pressure": 1e4 * rng.random(n),
    }
    diagnostics = {
        "kinetic_energy": float(rng.random()),
        "total_mass": 5.0,
        "max_speed": float(np.linalg.norm(fields["velocity"], axis=1).max()),
        "n_lost": k,
        "dt": 1e-4 * (k + 1),
    }
    return 0.01 * k, fields, diagnostics


def make_writer(path: Path, n: int = N, dim: int = DIM, **kwargs) -> RunWriter:
    static = {"mass": np.full(n, 1.0), "tag": np.arange(n, dtype=np.int8) % 2}
    attrs = {
        "case": "dam_break",
        "h": 0.012,
        "n_steps": 1000,
        "kgc": True,
        "config": {"kernel": "wendland_c2", "eos": {"c0": 30.0}},
    }
    return RunWriter(path, n, dim, static, attrs, **kwargs)


def test_round_trip(tmp_path):
    path = tmp_path / "sub" / "run.nc"
    frames = [make_frame(k) for k in range(3)]
    with make_writer(
        path, static_attrs={"tag": {"flag_values": [0, 1], "flag_meanings": "fluid wall"}}
    ) as writer:
        assert writer.n_frames == 0
        for k, (t, fields, diags) in enumerate(frames):
            assert writer.write_frame(t, fields, diags) == k
        assert writer.n_frames == 3

    with open_run(path) as ds:
        assert dict(ds.sizes) == {"time": 3, "particle": N, "spatial": DIM}
        assert ds.position.dims == ("time", "particle", "spatial")
        assert ds.velocity.dims == ("time", "particle", "spatial")
        assert ds.density.dims == ("time", "particle")
        assert ds.pressure.dims == ("time", "particle")
        assert ds.kinetic_energy.dims == ("time",)
        assert ds.mass.dims == ("particle",)

        np.testing.assert_array_equal(ds.time.values, [t for t, _, _ in frames])
        np.testing.assert_array_equal(ds.particle.values, np.arange(N))
        assert ds.particle.dtype == np.int64
        for k, (_, fields, diags) in enumerate(frames):
            for name, arr in fields.items():
                np.testing.assert_array_equal(ds[name].isel(time=k).values, arr)
            for name, value in diags.items():
                assert ds[name].values[k] == value
        assert ds.position.dtype == np.float64
        assert ds.n_lost.dtype == np.int64
        assert ds.tag.dtype == np.int8
        np.testing.assert_array_equal(ds.mass.values, np.ones(N))

        # spatial labels and selection by label
        assert list(ds.spatial.values) == ["x", "y"]
        assert ds.spatial.attrs["axes"] == "x y"
        np.testing.assert_array_equal(
            ds.position.sel(spatial="y").isel(time=2).values, frames[2][1]["position"][:, 1]
        )

        # units and long_name on every variable
        for name in [*ds.data_vars, *ds.coords]:
            assert "units" in ds[name].attrs, name
            assert ds[name].attrs.get("long_name"), name
        assert ds.time.attrs["units"] == "s"
        assert ds.particle.attrs["long_name"] == "permanent particle id"
        expected_units = {
            "position": "m", "velocity": "m s-1", "density": "kg m-3", "pressure": "Pa",
            "kinetic_energy": "J", "total_mass": "kg", "max_speed": "m s-1", "n_lost": "1",
            "dt": "s", "mass": "kg",
        }
        for name, units in expected_units.items():
            assert ds[name].attrs["units"] == units, name
        np.testing.assert_array_equal(ds.tag.attrs["flag_values"], [0, 1])
        assert ds.tag.attrs["flag_meanings"] == "fluid wall"

        # global attributes
        assert ds.attrs["case"] == "dam_break"
        assert ds.attrs["h"] == 0.012
        assert ds.attrs["n_steps"] == 1000
        assert ds.attrs["kgc"] == 1
        assert ds.attrs["config"] == '{"kernel": "wendland_c2", "eos": {"c0": 30.0}}'
        assert ds.attrs["Conventions"] == "CF-1.8"
        assert ds.attrs["title"]
        assert "created" in ds.attrs["history"]
        import sphkit

        assert ds.attrs["sphkit_version"] == sphkit.__version__


def test_readable_before_close(tmp_path):
    """A second handle sees every synced frame while the writer is still open."""
    path = tmp_path / "run.nc"
    writer = make_writer(path)
    try:
        frames = [make_frame(k) for k in range(2)]
        for t, fields, diags in frames:
            writer.write_frame(t, fields, diags)
        with open_run(path) as ds:
            assert ds.sizes["time"] == 2
            np.testing.assert_array_equal(ds.position.values[1], frames[1][1]["position"])
        # The writer keeps working after a reader has looked at the file.
        writer.write_frame(*make_frame(2))
    finally:
        writer.close()
    with open_run(path) as ds:
        assert ds.sizes["time"] == 3


WRITE_AND_DIE = """
import os, sys
sys.path.insert(0, {test_dir!r})
from test_netcdf_io import make_frame, make_writer
from pathlib import Path
writer = make_writer(Path({path!r}))
for k in range(2):
    writer.write_frame(*make_frame(k))
print("written", flush=True)
{after}
os._exit(1)
"""


def test_killed_process_keeps_frames(tmp_path):
    path = tmp_path / "killed.nc"
    script = WRITE_AND_DIE.format(test_dir=str(Path(__file__).parent), path=str(path), after="")
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 1, proc.stderr
    assert "written" in proc.stdout
    with open_run(path) as ds:
        assert ds.sizes["time"] == 2
        np.testing.assert_array_equal(ds.time.values, [0.0, 0.01])
        np.testing.assert_array_equal(ds.density.values[1], make_frame(1)[1]["density"])


def test_reader_in_other_process_while_writer_alive(tmp_path):
    """Another process can read a live run (needs HDF5_USE_FILE_LOCKING=FALSE)."""
    path = tmp_path / "live.nc"
    after = "sys.stdin.readline()"  # keep the file open until the test says so
    script = WRITE_AND_DIE.format(test_dir=str(Path(__file__).parent), path=str(path), after=after)
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(script)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "written", proc.stderr.read()
        with open_run(path) as ds:
            assert ds.sizes["time"] == 2
            np.testing.assert_array_equal(ds.pressure.values[0], make_frame(0)[1]["pressure"])
    finally:
        proc.communicate("\n", timeout=120)


def test_shape_error_names_field_and_shapes(tmp_path):
    with make_writer(tmp_path / "run.nc") as writer:
        t, fields, diags = make_frame(0)
        fields["velocity"] = np.zeros((N, 3))
        with pytest.raises(ValueError, match=r"velocity.*\(5, 2\).*\(5, 3\)"):
            writer.write_frame(t, fields, diags)
        fields["velocity"] = np.zeros((N, DIM))
        fields["density"] = np.zeros(N + 1)
        with pytest.raises(ValueError, match=r"density.*\(5,\).*\(6,\)"):
            writer.write_frame(t, fields, diags)
        del fields["density"]
        with pytest.raises(ValueError, match="density"):
            writer.write_frame(t, fields, diags)
        assert writer.n_frames == 0


def test_extra_int8_field_and_diagnostic(tmp_path):
    path = tmp_path / "run.nc"
    fields_names = ("position", "velocity", "density", "pressure", "lost", "vorticity", "shift")
    diag_names = ("kinetic_energy", "total_mass", "max_speed", "n_lost", "dt", "enstrophy")
    lost = [np.array([0, 0, 1, 0, 1], dtype=np.int8), np.array([1, 0, 1, 0, 1], dtype=np.int8)]
    with make_writer(
        path, fields=fields_names, diagnostics=diag_names,
        metadata={"vorticity": ("s-1", "vorticity z component")},
    ) as writer:
        for k in range(2):
            t, fields, diags = make_frame(k)
            fields["lost"] = lost[k]
            fields["vorticity"] = np.full(N, float(k))
            fields["shift"] = np.full((N, DIM), 0.5 * k)
            diags["enstrophy"] = 2.0 * k
            writer.write_frame(t, fields, diags)
        t, fields, diags = make_frame(2)
        fields.update(lost=lost[0], vorticity=np.zeros(N), shift=np.zeros((N, 1)))
        diags["enstrophy"] = 0.0
        with pytest.raises(ValueError, match=r"shift.*\(5, 2\).*\(5, 1\)"):
            writer.write_frame(t, fields, diags)

    with open_run(path) as ds:
        assert ds.sizes["time"] == 2
        assert ds.lost.dtype == np.int8
        assert ds.lost.dims == ("time", "particle")
        np.testing.assert_array_equal(ds.lost.values, np.stack(lost))
        assert ds.lost.attrs["units"] == "1"
        assert "left the domain" in ds.lost.attrs["long_name"]
        assert ds.vorticity.dims == ("time", "particle")
        assert ds.vorticity.attrs["units"] == "s-1"
        assert ds.vorticity.attrs["long_name"] == "vorticity z component"
        assert ds["shift"].dims == ("time", "particle", "spatial")
        np.testing.assert_array_equal(ds["shift"].values[1], np.full((N, DIM), 0.5))
        assert ds["shift"].attrs == {"units": "1", "long_name": "shift"}
        assert ds.enstrophy.dtype == np.float64
        np.testing.assert_array_equal(ds.enstrophy.values, [0.0, 2.0])
        assert ds.enstrophy.attrs["units"] == "1"


def test_dtypes_come_from_the_values_written(tmp_path):
    """Each field keeps its array's dtype and each diagnostic takes the type of its value:
    Python int → int64, numpy scalar → its dtype, bool → int8, float → float64."""
    path = tmp_path / "run.nc"
    fields_names = ("position", "velocity", "density", "pressure", "flag", "count_per_particle")
    diag_names = ("kinetic_energy", "total_mass", "max_speed", "n_lost", "dt",
                  "plugin_count", "plugin_count32", "plugin_flag")
    with make_writer(path, fields=fields_names, diagnostics=diag_names) as writer:
        for k in range(2):
            t, fields, diags = make_frame(k)
            fields["density"] = fields["density"].astype(np.float32)
            fields["flag"] = np.array([0, 1, 0, 1, k], dtype=np.int8)
            fields["count_per_particle"] = np.arange(N, dtype=np.int32) + k
            diags.update(plugin_count=3 + k, plugin_count32=np.int32(7 * k), plugin_flag=bool(k))
            writer.write_frame(t, fields, diags)
        # a float where the first frame gave an int is refused, not truncated
        t, fields, diags = make_frame(2)
        fields.update(density=fields["density"].astype(np.float32),
                      flag=np.zeros(N, dtype=np.int8), count_per_particle=np.zeros(N, dtype=np.int32))
        diags.update(plugin_count=2.5, plugin_count32=np.int32(0), plugin_flag=False)
        with pytest.raises(TypeError, match="plugin_count"):
            writer.write_frame(t, fields, diags)
        assert writer.n_frames == 2

    with open_run(path) as ds:
        assert ds.sizes["time"] == 2
        assert ds.flag.dtype == np.int8
        np.testing.assert_array_equal(ds.flag.values[1], [0, 1, 0, 1, 1])
        assert ds.count_per_particle.dtype == np.int32
        assert ds.density.dtype == np.float32
        assert ds.position.dtype == np.float64
        assert ds.plugin_count.dtype == np.int64
        np.testing.assert_array_equal(ds.plugin_count.values, [3, 4])
        assert ds.plugin_count32.dtype == np.int32
        assert ds.plugin_flag.dtype == np.int8
        np.testing.assert_array_equal(ds.plugin_flag.values, [0, 1])
        assert ds.n_lost.dtype == np.int64
        assert ds.kinetic_energy.dtype == np.float64


def test_declared_dtypes(tmp_path):
    path = tmp_path / "run.nc"
    diag_names = (*make_frame(0)[2], "plugin_count")
    with make_writer(path, diagnostics=diag_names,
                     dtypes={"plugin_count": "i8", "density": np.float32, "dt": "f4"}) as writer:
        t, fields, diags = make_frame(0)
        diags["plugin_count"] = 1.5  # a float for a declared integer variable
        with pytest.raises(TypeError, match=r"plugin_count.*float64.*int64"):
            writer.write_frame(t, fields, diags)
        assert writer.n_frames == 0
        diags["plugin_count"] = np.int16(4)
        writer.write_frame(t, fields, diags)
    with open_run(path) as ds:
        assert ds.plugin_count.dtype == np.int64 and ds.plugin_count.values[0] == 4
        assert ds.density.dtype == np.float32
        assert ds.dt.dtype == np.float32
    with pytest.raises(ValueError, match="undeclared"):
        make_writer(tmp_path / "bad.nc", dtypes={"nope": "i8"})


def test_writer_names_no_component():
    """The writer has no table of component-specific names: types come from its caller."""
    import sphkit.io.netcdf as module

    source = Path(module.__file__).read_text(encoding="utf-8").lower()
    assert "kgc" not in source


def test_engine_stores_term_fields_and_diagnostics_with_their_types(tmp_path):
    """Through the engine: a term diagnostic returning an int is an integer variable and a
    term field of an int8 array stays int8."""
    from sphkit.config import load_config
    from sphkit.engine import Simulation

    config = Path(__file__).resolve().parents[1] / "configs" / "dam_break.yaml"
    out = tmp_path / "engine.nc"
    cfg = load_config(config, ["case.dx=0.05", "integrator.t_end=0.004", "output.every=0.002",
                               "run.progress=false", "run.threads=1", f"output.path={out}"])
    sim = Simulation(cfg)
    sim._term_diagnostics["probe_count"] = ("1", "an integer diagnostic",
                                            lambda run: int(run.step_count))
    sim._term_diagnostics["probe_mean_rho"] = ("kg m-3", "a float diagnostic",
                                               lambda run: float(run.particles.rho.mean()))
    sim._term_fields["probe_tag"] = ("tag", "1", "particle tag as a field")
    summary = sim.run(progress=False)
    with open_run(out) as ds:
        assert ds.sizes["time"] == summary["frames"] >= 2
        assert ds.probe_count.dtype == np.int64
        assert ds.probe_count.values[0] == 0 and ds.probe_count.values[-1] == summary["steps"]
        assert ds.probe_mean_rho.dtype == np.float64
        assert ds.probe_tag.dtype == np.int8 and ds.probe_tag.dims == ("time", "particle")
        assert ds.probe_tag.attrs["long_name"] == "particle tag as a field"
        assert ds.lost.dtype == np.int8
        assert ds.n_lost.dtype == np.int64
        assert ds.density.dtype == np.float64


def test_open_runs_concatenates_variants(tmp_path):
    specs = {"coarse": (4, 2), "fine": (6, 3)}  # variant -> (n_particles, n_frames)
    paths = []
    for seed, (name, (n, n_frames)) in enumerate(specs.items()):
        path = tmp_path / f"{name}.nc"
        with make_writer(path, n=n) as writer:
            for k in range(n_frames):
                writer.write_frame(*make_frame(k, n=n, seed=seed))
        paths.append(path)

    ds = open_runs(paths, list(specs))
    try:
        assert list(ds.variant.values) == ["coarse", "fine"]
        assert dict(ds.sizes) == {"variant": 2, "time": 3, "particle": 6, "spatial": 2}
        assert ds.position.dims[0] == "variant"
        assert list(ds.spatial.values) == ["x", "y"]
        coarse = ds.sel(variant="coarse")
        np.testing.assert_array_equal(
            coarse.density.isel(time=1, particle=slice(0, 4)).values,
            make_frame(1, n=4, seed=0)[1]["density"],
        )
        assert np.isnan(coarse.density.isel(time=2).values).all()  # coarse has 2 frames
        assert np.isnan(coarse.density.isel(time=0, particle=slice(4, 6)).values).all()
        np.testing.assert_array_equal(
            ds.sel(variant="fine").position.sel(spatial="x").isel(time=2).values,
            make_frame(2, n=6, seed=1)[1]["position"][:, 0],
        )
        assert ds.attrs["case"] == "dam_break"
        assert ds.position.attrs["units"] == "m"
    finally:
        ds.close()
    with pytest.raises(ValueError, match="variant names"):
        open_runs(paths, ["only_one"])
