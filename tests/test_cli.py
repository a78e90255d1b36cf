"""The ``sphkit`` command line, run as a user would (subprocesses)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import sphkit

ROOT = Path(__file__).parents[1]
DAM_BREAK = str(ROOT / "configs" / "dam_break.yaml")
SHORT = ["--set", "case.dx=0.05", "--set", "integrator.t_end=0.03", "--set", "output.every=0.01"]


def sphkit_cli(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "sphkit.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env={**os.environ, **(env or {})})


def test_validate_ok():
    r = sphkit_cli("validate", DAM_BREAK)
    assert r.returncode == 0, r.stderr
    assert "valid" in r.stdout and "kernel=wendland_c2" in r.stdout


@pytest.mark.parametrize("override,expect", [
    ("boundary.kind=dumy", ["boundary.kind", "dumy", "dummy"]),
    ("kernel.h_fator=1.3", ["kernel.h_fator", "h_factor"]),
    ("case.dx=-1", ["case.dx", "-1", "greater than 0"]),
    ("integrator.t_end=soon", ["integrator.t_end", "soon"]),
])
def test_bad_config_exit_code_and_message(override, expect, tmp_path):
    out = tmp_path / "never.nc"
    r = sphkit_cli("run", DAM_BREAK, "--set", override, "--output", str(out))
    assert r.returncode == 2
    for word in expect:
        assert word in r.stderr
    assert not out.exists()  # rejected before anything ran


def test_plan_lists_passes_and_components():
    r = sphkit_cli("plan", DAM_BREAK, "--set", "viscosity.kind=none")
    assert r.returncode == 0, r.stderr
    assert "rates" in r.stdout and "neighbours" in r.stdout and "wendland_c2" in r.stdout
    assert "viscosity" not in r.stdout.split("step plan:")[1]  # α = 0 term not compiled


def test_plugins_json_names_providers():
    r = sphkit_cli("plugins", "--json")
    assert r.returncode == 0, r.stderr
    table = json.loads(r.stdout)
    assert table["kernel"]["wendland_c2"] == "sphkit.physics.kernels"
    assert {"case", "kernel", "boundary", "eos", "viscosity", "integrator", "corrector"} <= set(table)


def test_schema_is_json_schema_with_every_slot():
    r = sphkit_cli("schema")
    assert r.returncode == 0
    schema = json.loads(r.stdout)
    assert {"case", "kernel", "boundary", "output"} <= set(schema["properties"])


def test_run_writes_netcdf_and_summary(tmp_path):
    out = tmp_path / "run.nc"
    r = sphkit_cli("run", DAM_BREAK, *SHORT, "--output", str(out), "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert "force-evaluations/s" in r.stderr and str(out) in r.stderr
    ds = sphkit.open_run(out)
    assert ds.time.size == summary["frames"] == 4
    assert abs(float(ds.time[-1]) - 0.03) < 1e-12
    assert ds.attrs["component_kernel"] == "wendland_c2"
    assert "case:" in ds.attrs["config_yaml"]


def test_blow_up_stops_with_message_and_keeps_frames(tmp_path):
    out = tmp_path / "blowup.nc"
    # a fixed time step 40× beyond the acoustic limit must blow up within a few steps
    r = sphkit_cli("run", DAM_BREAK, *SHORT, "--set", "integrator.dt=0.01", "--set", "integrator.t_end=1.0",
                   "--set", "output.every=0.01", "--output", str(out))
    assert r.returncode == 3, r.stderr
    assert "STOPPED" in r.stderr and ("density" in r.stderr or "non-finite" in r.stderr or "left the domain" in r.stderr)
    ds = sphkit.open_run(out)
    assert ds.time.size >= 2  # the initial frame and the state at the stop
    assert float(ds.time[0]) == 0.0


def test_second_process_reuses_compiled_code(tmp_path):
    """A new process running the same scene loads every compiled pass from the cache."""
    script = (
        "import json, time; t = time.perf_counter()\n"
        "from sphkit.config import load_config\nfrom sphkit.engine import Simulation\n"
        f"cfg = load_config({DAM_BREAK!r}, ['case.dx=0.05'])\n"
        "sim = Simulation(cfg)\n"
        "d = sim.passes.rates_pass\n"
        "print(json.dumps({'hits': sum(d.stats.cache_hits.values()), 'misses': sum(d.stats.cache_misses.values()),"
        " 'startup': time.perf_counter() - t}))\n"
    )
    env = {"SPHKIT_CACHE_DIR": str(tmp_path / "cache")}
    runs = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env={**os.environ, **env},
                           timeout=600)
        assert r.returncode == 0, r.stderr
        runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    assert runs[0]["misses"] >= 1
    assert runs[1]["hits"] >= 1 and runs[1]["misses"] == 0
    assert runs[1]["startup"] < runs[0]["startup"]
