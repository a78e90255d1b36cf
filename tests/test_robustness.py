"""Run files, checkpoints, restart, signals, guards and determinism, through real runs.

The subprocess tests run ``sphkit run`` as a user would and kill or signal it; every comparison
between two runs is bit for bit (same thread count: one thread everywhere here).
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
import pytest

from sphkit.config import load_config
from sphkit.engine import RunAborted, Simulation
from sphkit.io.checkpoint import CheckpointError, checkpoint_path, read_checkpoint
from sphkit.io.netcdf import open_run
from sphkit.plugins import hookimpl, make_plugin_manager

ROOT = Path(__file__).resolve().parents[1]
DAM = str(ROOT / "configs" / "dam_break.yaml")
PAPER = str(ROOT / "configs" / "dam_break_paper_method.yaml")
#: a small dam break (1 418 particles): a second of stepping to t = 0.3 s
SMALL = ["case.dx=0.05", "integrator.t_end=0.3", "output.every=0.02", "run.threads=1", "run.progress=false"]
PER_FRAME = ("position", "velocity", "density", "pressure", "state", "time", "dt", "kinetic_energy", "n_lost")


def _env():
    return {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}


def _cli(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sphkit.cli", *args], capture_output=True, text=True,
                          env=_env(), timeout=300, **kw)


def _sets(sets) -> list[str]:
    return [a for s in sets for a in ("--set", s)]


def _frames(path) -> dict[str, np.ndarray]:
    with open_run(path) as ds:
        return {v: ds[v].values.copy() for v in PER_FRAME}


def _assert_identical(a: dict, b: dict) -> None:
    assert a["time"].shape == b["time"].shape, (a["time"], b["time"])
    for name in PER_FRAME:
        assert np.array_equal(a[name], b[name], equal_nan=True), f"{name} differs"


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small dam break run without interruption (in this process, one thread)."""
    path = tmp_path_factory.mktemp("ref") / "ref.nc"
    Simulation(load_config(DAM, SMALL), str(path)).run(progress=False)
    return _frames(path)


# ------------------------------------------------------------------ size guard
def test_a_runaway_dx_is_refused_by_validate_plan_and_run_before_anything_is_built(tmp_path):
    out = tmp_path / "huge.nc"
    for cmd in ("validate", "plan", "run"):
        t0 = time.perf_counter()
        r = _cli(cmd, DAM, "--set", "case.dx=1e-9", *(["-o", str(out)] if cmd == "run" else []))
        assert time.perf_counter() - t0 < 60  # the interpreter and imports; nothing of 1e18 particles
        assert r.returncode == 2, (cmd, r.stderr)
        assert "case.dx" in r.stderr and "--ignore-resource-limits" in r.stderr
        if cmd != "run":
            assert "particles: 2.0e18 fluid" in r.stdout and "memory ≈" in r.stdout and "per frame" in r.stdout
            assert "steps ≥" in r.stdout
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ output files
def test_existing_output_is_refused_then_replaced_with_overwrite(tmp_path):
    out = tmp_path / "run.nc"
    out.write_bytes(b"not a run")
    r = _cli("run", DAM, *_sets(SMALL), "-o", str(out))
    assert r.returncode == 2, r.stderr
    assert "--overwrite" in r.stderr and str(out) in r.stderr
    assert out.read_bytes() == b"not a run"  # untouched
    # the Python API refuses it too, before any step
    sim = Simulation(load_config(DAM, SMALL), str(out))
    with pytest.raises(FileExistsError, match="overwrite"):
        sim.run(progress=False)
    assert out.read_bytes() == b"not a run"
    r = _cli("run", DAM, *_sets(SMALL), "-o", str(out), "--overwrite")
    assert r.returncode == 0, r.stderr
    with open_run(out) as ds:
        assert ds.sizes["time"] == 16


def test_sigkill_at_random_moments_leaves_readable_files_and_resume_is_bit_identical(tmp_path, reference):
    """Kill ``sphkit run`` with SIGKILL at several moments (frames are written every step, so
    most kills land in or near a frame write); each time the file opens with complete frames.
    Resuming the last killed run gives the uninterrupted run's frames bit for bit."""
    out = tmp_path / "run.nc"
    rng = random.Random(12)
    # the file of a run whose frames are written every step (1.3 MB each) is mostly written
    big = ["case.dx=0.01", "integrator.t_end=0.2", "output.every=1e-5", "run.threads=1", "run.progress=false"]
    seen = []
    for k in range(6):
        proc = subprocess.Popen([sys.executable, "-m", "sphkit.cli", "run", DAM, *_sets(big), "-o", str(out),
                                 "--overwrite", "--no-progress"], env=_env(),
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            for line in proc.stderr:  # the start-up line: stepping begins
                if "start-up" in line:
                    break
            time.sleep(rng.uniform(0.05, 1.5))
        finally:
            proc.kill()
            proc.wait()
        with open_run(out) as ds:
            n = ds.sizes["time"]
            t = ds["time"].values
            assert np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)
            if n == 0:  # killed before frame 0 was complete: only the static variables
                assert "position" not in ds or ds["position"].shape[0] == 0
            else:
                pos = ds["position"].values
                assert np.isfinite(pos).all() and np.isfinite(ds["density"].values).all()
        seen.append(n)
    assert max(seen) > 1, seen  # the kills were not all before the first step
    # SIGKILL the small run part-way (after a few frames), then resume it
    small = tmp_path / "small.nc"
    proc = subprocess.Popen([sys.executable, "-m", "sphkit.cli", "run", DAM, *_sets(SMALL), "-o", str(small)],
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            time.sleep(0.05)
            if checkpoint_path(small).exists() and read_checkpoint(checkpoint_path(small))[1]["frames"] >= 4:
                break
    finally:
        proc.kill()
        proc.wait()
    frames_at_kill = read_checkpoint(checkpoint_path(small))[1]["frames"]
    assert 4 <= frames_at_kill < 16, "the kill came too late to test a restart"
    r = _cli("run", DAM, *_sets(SMALL), "--resume", str(small))
    assert r.returncode == 0, r.stderr
    assert "resuming at t" in r.stderr
    _assert_identical(_frames(small), reference)


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_sigterm_and_sigint_end_cleanly_with_a_checkpoint(tmp_path, reference, sig, code):
    out = tmp_path / "run.nc"
    # as a run started from a terminal: a test session started in the background ignores SIGINT,
    # and its children would inherit that
    proc = subprocess.Popen([sys.executable, "-m", "sphkit.cli", "run", DAM, *_sets(SMALL), "-o", str(out)],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
        if checkpoint_path(out).exists():
            break
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    name = signal.Signals(sig).name
    assert f"interrupted by {name}" in stderr and "--resume" in stderr
    _, header = read_checkpoint(checkpoint_path(out))
    with open_run(out) as ds:
        n = ds.sizes["time"]
        assert n == header["frames"] and ds["time"].values[-1] <= header["t"]
    assert header["t"] < 0.3
    if sig == signal.SIGTERM:
        r = _cli("run", DAM, *_sets(SMALL), "--resume", str(out))
        assert r.returncode == 0, r.stderr
        _assert_identical(_frames(out), reference)


def test_resume_refuses_a_checkpoint_of_another_config(tmp_path):
    out = tmp_path / "run.nc"
    Simulation(load_config(DAM, SMALL), str(out)).run(progress=False)
    r = _cli("run", DAM, *_sets(SMALL), "--set", "viscosity.alpha=0.2", "--set", "integrator.t_end=0.5",
             "--resume", str(out))
    assert r.returncode == 2
    assert "viscosity.alpha: checkpoint 0.1, this config 0.2" in r.stderr
    # a later t_end is allowed and continues the run
    cfg = load_config(DAM, [*SMALL, "integrator.t_end=0.4"])
    summary = Simulation(cfg, str(out), resume=True).run(progress=False)
    assert summary["resumed_from"]["t"] == pytest.approx(0.3)
    with open_run(out) as ds:
        assert ds.sizes["time"] == 21 and ds["time"].values[-1] == pytest.approx(0.4)


def test_resume_restores_filter_counter_and_paper_method_state(tmp_path):
    """The paper's method (KGC, Shepard filter every 30 steps, coupled dynamic walls): stop at
    a frame that is not a multiple of the filter period, resume, and compare with a straight run."""
    sets = ["case.dx=0.04", "output.every=0.01", "run.threads=1", "run.progress=false"]
    straight = tmp_path / "straight.nc"
    Simulation(load_config(PAPER, [*sets, "integrator.t_end=0.12"]), str(straight)).run(progress=False)
    part = tmp_path / "part.nc"
    first = Simulation(load_config(PAPER, [*sets, "integrator.t_end=0.05"]), str(part)).run(progress=False)
    assert first["steps"] % 30 != 0  # the filter's counter is mid-period at the checkpoint
    Simulation(load_config(PAPER, [*sets, "integrator.t_end=0.12"]), str(part), resume=True).run(progress=False)
    _assert_identical(_frames(part), _frames(straight))


# ------------------------------------------------------------------ guards
def test_density_guard_names_the_particles_out_of_band(tmp_path):
    out = tmp_path / "run.nc"
    cfg = load_config(DAM, [*SMALL, "run.guard.density_tolerance=0.002"])
    with pytest.raises(RunAborted) as info:
        Simulation(cfg, str(out)).run(progress=False)
    msg = str(info.value)
    assert "run.guard.density_tolerance = 0.002" in msg and "step" in msg
    ids = [int(x) for x in re.findall(r"\bid (\d+) at", msg.split("worst first: ")[1])]
    with open_run(out) as ds:
        last = ds.isel(time=-1)  # the state at the stop
        rho = last["density"].values
        fluid = last["state"].values == 0
    out_of_band = np.flatnonzero(fluid & (np.abs(rho / 1000.0 - 1) > 0.002))
    assert ids and set(ids) <= set(out_of_band.tolist())
    # the worst particle is named first
    assert abs(rho[ids[0]] - 1000.0) == np.abs(rho[out_of_band] - 1000.0).max()


class _Poison:
    """A plugin that sets one fluid particle's velocity to NaN after step 5."""

    @hookimpl
    def sphkit_step_done(self, run, step, time, dt):
        if step == 5:
            run.particles.vel[0, np.flatnonzero(run.particles.tag == 0)[0]] = np.nan


class _Stall:
    """A plugin that stalls step 60 for 1.2 s (a machine that swaps)."""

    @hookimpl
    def sphkit_step_done(self, run, step, time, dt):
        if step == 60:
            time_mod.sleep(1.2)


time_mod = time


def test_non_finite_guard_names_step_time_and_particles(tmp_path):
    out = tmp_path / "run.nc"
    pm = make_plugin_manager(extra_plugins=[_Poison()])
    with pytest.raises(RunAborted) as info:
        Simulation(load_config(DAM, SMALL), str(out), plugin_manager=pm).run(progress=False)
    msg = str(info.value)
    assert "step 6" in msg and "non-finite" in msg  # the step after the poison
    named = int(re.search(r"\bid (\d+) at", msg).group(1))
    with open_run(out) as ds:
        last = ds.isel(time=-1)
        bad = ~np.isfinite(last["velocity"].values).all(axis=1)
        assert bad[named]
        assert ds.sizes["time"] >= 2  # frame 0 and the state at the stop


def test_time_step_floor_and_stalled_step_guards(tmp_path):
    cfg = load_config(DAM, [*SMALL, "run.guard.min_dt_fraction=0.99"])
    with pytest.raises(RunAborted, match=r"time step .* fell below run.guard.min_dt_fraction .* largest speed .* id \d+"):
        Simulation(cfg, str(tmp_path / "a.nc")).run(progress=False)
    pm = make_plugin_manager(extra_plugins=[_Stall()])
    with pytest.raises(RunAborted, match=r"step 60 took 1.2 s, \d+× the median step time"):
        Simulation(load_config(DAM, SMALL), str(tmp_path / "b.nc"), plugin_manager=pm).run(progress=False)
    # the last good state stays as the checkpoint: the frame before the stop
    _, header = read_checkpoint(checkpoint_path(tmp_path / "b.nc"))
    with open_run(tmp_path / "b.nc") as ds:
        assert header["frames"] == ds.sizes["time"] - 1 and header["t"] == ds["time"].values[-2]


def test_disk_full_stops_with_a_clear_message_and_a_readable_file(tmp_path):
    """The file-size limit (RLIMIT_FSIZE, SIGXFSZ ignored) makes the writes fail as on a full disk."""
    import resource

    out = tmp_path / "run.nc"

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (400_000, 400_000))

    r = subprocess.run([sys.executable, "-m", "sphkit.cli", "run", DAM, *_sets(SMALL), "-o", str(out)],
                       capture_output=True, text=True, env=_env(), timeout=300, preexec_fn=limit)
    assert r.returncode == 3, r.stderr
    assert "writing frame" in r.stderr and "failed" in r.stderr and "frames kept" in r.stderr
    with open_run(out) as ds:
        n = ds.sizes["time"]
        assert 1 <= n < 16
        assert np.isfinite(ds["position"].values).all()


# ------------------------------------------------------------------ determinism
def test_same_config_and_threads_give_identical_output(tmp_path, reference):
    path = tmp_path / "again.nc"
    Simulation(load_config(DAM, SMALL), str(path)).run(progress=False)
    _assert_identical(_frames(path), reference)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
@pytest.mark.parametrize("config", [DAM, PAPER], ids=["default", "paper_method"])
def test_one_and_two_threads_agree(tmp_path, config):
    """Every pass computes a particle's sums from its neighbours in one fixed order, whatever
    thread runs it, and Δt depends only on maxima: the particle fields are bit-identical
    across thread counts. Summed diagnostics (kinetic energy, mass) add per-thread partial
    sums in another order: relative 1e-12."""
    sets = ["case.dx=0.05", "integrator.t_end=0.1", "run.progress=false"]
    runs = {}
    for threads in (1, 2):
        path = tmp_path / f"t{threads}.nc"
        Simulation(load_config(config, [*sets, f"run.threads={threads}"]), str(path)).run(progress=False)
        runs[threads] = _frames(path)
    for name in ("position", "velocity", "density", "pressure", "state", "time", "dt", "n_lost"):
        assert np.array_equal(runs[1][name], runs[2][name], equal_nan=True), name
    np.testing.assert_allclose(runs[1]["kinetic_energy"], runs[2]["kinetic_energy"], rtol=1e-12, atol=0)


def _inlet_config(path, t_end, threads=1):
    """A 2 m/s jet through a 40 mm inlet gate into open space (the set-up of tests/test_inlet.py)."""
    from sphkit.config import validate_config

    return validate_config({
        "case": {"kind": "scene", "dx": 0.002, "speed": 2.0, "depth": 0.04, "gravity": 0.0,
                 "domain_lo": [-0.05, -0.03], "domain_hi": [0.45, 0.07],
                 "bodies": [{"kind": "inlet", "name": "gate", "a": [0.0, 0.0], "b": [0.0, 0.04],
                             "direction": [1.0, 0.0], "speed": 2.0, "ramp": 0.02}]},
        "boundary": {"kind": "dummy"},
        "integrator": {"kind": "predictor_corrector", "t_end": t_end},
        "output": {"every": 0.005, "path": str(path)},
        "run": {"threads": threads, "progress": False, "guard": {"max_lost_fraction": 1.0}},
    })


class _SelfInterrupt:
    """A plugin that sends this process SIGINT after step ``at`` (Ctrl-C during a run)."""

    def __init__(self, at):
        self.at = at

    @hookimpl
    def sphkit_step_done(self, run, step, time, dt):
        if step == self.at:
            os.kill(os.getpid(), signal.SIGINT)


def test_resume_restores_the_inlet_state(tmp_path):
    """An inlet's buffer, pool and counters (created, inflow mass) come back: a run interrupted
    by SIGINT part-way and resumed writes the frames and inflow of a straight run."""
    straight = tmp_path / "straight.nc"
    s1 = Simulation(_inlet_config(straight, 0.05), str(straight))
    s1.run(progress=False)
    part = tmp_path / "part.nc"
    pm = make_plugin_manager(extra_plugins=[_SelfInterrupt(at=700)])
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal session
    try:
        summary = Simulation(_inlet_config(part, 0.05), str(part), plugin_manager=pm).run(progress=False)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handlers put back
    finally:
        signal.signal(signal.SIGINT, before)
    assert summary["interrupted"] == "SIGINT" and summary["steps"] == 700
    s2 = Simulation(_inlet_config(part, 0.05), str(part), resume=True)
    assert s2.step_count == 700 and s2.sources["gate"].created > 0 and s2.sources["gate"].inflow_mass > 0
    s2.run(progress=False)
    assert s2.sources["gate"].created == s1.sources["gate"].created
    assert s2.sources["gate"].inflow_mass == s1.sources["gate"].inflow_mass
    _assert_identical(_frames(part), _frames(straight))
    with open_run(part) as a, open_run(straight) as b:
        assert np.array_equal(a["inflow_mass_gate"].values, b["inflow_mass_gate"].values)
    # the pools are sized by t_end: another t_end is another scene, and the message says so
    with pytest.raises(CheckpointError, match="sized by integrator.t_end: resume with .* 0.05 s"):
        Simulation(_inlet_config(part, 0.08), str(part), resume=True)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_inlet_one_and_two_threads_agree(tmp_path):
    runs = {}
    for threads in (1, 2):
        path = tmp_path / f"t{threads}.nc"
        Simulation(_inlet_config(path, 0.04, threads), str(path)).run(progress=False)
        runs[threads] = _frames(path)
    for name in ("position", "velocity", "density", "pressure", "state", "time", "dt", "n_lost"):
        assert np.array_equal(runs[1][name], runs[2][name], equal_nan=True), name


class _SeeSigint:
    @hookimpl
    def sphkit_step_done(self, run, step, time, dt):
        if step == 1:
            self.seen = signal.getsignal(signal.SIGINT)


def test_a_run_started_with_sigint_ignored_keeps_ignoring_it(tmp_path):
    """A job started in the background (``&``, ``nohup``) ignores SIGINT; sphkit leaves it so."""
    see = _SeeSigint()
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        Simulation(load_config(DAM, [*SMALL, "integrator.t_end=0.01"]), str(tmp_path / "r.nc"),
                   plugin_manager=make_plugin_manager(extra_plugins=[see])).run(progress=False)
        assert see.seen is signal.SIG_IGN and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


def test_a_checkpoint_from_before_a_new_config_key_still_matches_its_config():
    """A key added to the config since the checkpoint was written reads as its default: the
    run resumes; a key set to another value than the default is still a difference."""
    from sphkit.config import load_config
    from sphkit.engine import _with_defaults
    from sphkit.io.checkpoint import config_differences

    root = Path(__file__).resolve().parents[1]
    current = load_config(root / "configs" / "dam_break.yaml").model_dump(mode="json")
    old = json.loads(json.dumps(current))
    del old["shifting"], old["output"]["static_walls"]
    assert config_differences(old, current)  # compared as written, the new keys differ
    assert config_differences(_with_defaults(old), current) == []
    assert config_differences(_with_defaults(old), load_config(
        root / "configs" / "dam_break.yaml", ["shifting.kind=fickian"]).model_dump(mode="json"))


def test_resume_right_after_a_filters_step_keeps_its_cell_list(tmp_path):
    """Shifting after every step: every checkpoint follows a filters step, whose cell list the
    next evaluation keeps; the resumed run restores that list and equals a straight run."""
    tg = Path(__file__).resolve().parents[1] / "configs" / "taylor_green.yaml"
    sets = ["case.dx=0.05", "shifting.every=1", "output.every=0.01", "run.threads=1", "run.progress=false"]
    straight = tmp_path / "straight.nc"
    whole = Simulation(load_config(tg, [*sets, "integrator.t_end=0.06"]), str(straight))
    whole.run(progress=False)
    part = tmp_path / "part.nc"
    first = Simulation(load_config(tg, [*sets, "integrator.t_end=0.03"]), str(part))
    first.run(progress=False)
    assert first._built_after_step
    resumed = Simulation(load_config(tg, [*sets, "integrator.t_end=0.06"]), str(part), resume=True)
    resumed.run(progress=False)
    _assert_identical(_frames(part), _frames(straight))
    # no extra build after the resume: the kept cell list was restored
    assert resumed.neighbour_builds == whole.neighbour_builds
