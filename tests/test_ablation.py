"""Ablation studies: variant expansion and validation, executors, resume, results, report."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit.ablation import open_ablation, open_ablation_runs, open_metric_series, recompute_metrics, run_study
from sphkit.analysis.report import fitted_order, pareto_front, series_difference, write_report
from sphkit.config import ConfigError
from sphkit.config.variants import load_study
from sphkit.executors import ExecutorError, available_cores, make_executor

CONFIGS = Path(__file__).parents[1] / "configs"


def _study(tmp_path, text: str, name: str = "study.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


BASE = f"""\
extends: {CONFIGS / 'dam_break.yaml'}
case: {{kind: dam_break_2d, dx: 0.1}}
boundary: {{kind: dummy, clamp: false}}
integrator: {{kind: predictor_corrector, cfl: 0.25, t_end: 0.1}}
output: {{every: 0.05}}
"""


# ------------------------------------------------------------------ expansion and validation
def test_product_zip_and_sets_expand_to_every_combination(tmp_path):
    path = _study(tmp_path, BASE + """\
variants:
  sets:
    - {name: plain}
    - {name: wide, set: {case.column: [1.2, 2.0]}}
  product:
    boundary: {dummy: {kind: dummy, pressure: adami}, repulsive: {kind: repulsive}}
    corrector.kind: [none, kgc]
  zip:
    case.dx: [0.1, 0.2]
    output.every: [0.05, 0.1]
""")
    study = load_study(path)
    assert len(study.variants) == 2 * 2 * 2 * 2
    names = [v.name for v in study.variants]
    assert names[0] == "plain+dummy+none+dx=0.1+every=0.05"
    assert len(set(names)) == len(names)
    assert study.varied_keys == ["set", "boundary", "corrector.kind", "case.dx", "output.every"]
    by_name = {v.name: v for v in study.variants}
    v = by_name["wide+repulsive+kgc+dx=0.2+every=0.1"]
    assert v.coords == {"set": "wide", "boundary": "repulsive", "corrector.kind": "kgc", "case.dx": 0.2,
                        "output.every": 0.1}
    assert v.config["case"]["column"] == [1.2, 2.0] and v.config["case"]["dx"] == 0.2
    assert v.config["output"]["every"] == 0.1
    # a mapping replaces the section: the dummy's layers/clamp are not carried to repulsive
    assert v.config["boundary"]["kind"] == "repulsive" and "clamp" not in v.config["boundary"]
    # ... and the base's clamp: false is not carried to the set's dummy, which takes its default
    d = by_name["plain+dummy+none+dx=0.1+every=0.05"].config["boundary"]
    assert d["pressure"] == "adami" and d["clamp"] is True


def test_a_dotted_key_changes_one_option_and_keeps_the_others(tmp_path):
    study = load_study(_study(tmp_path, BASE + """variants:
  product:
    boundary.pressure: [continuity, adami]
"""))
    assert [v.config["boundary"]["pressure"] for v in study.variants] == ["continuity", "adami"]
    assert all(v.config["boundary"]["clamp"] is False for v in study.variants)


def test_a_list_of_named_sets_alone_and_a_set_with_its_own_config(tmp_path):
    path = _study(tmp_path, BASE + f"""\
variants:
  - {{name: here}}
  - {{name: tank, config: {CONFIGS / 'hydrostatic_tank.yaml'}, set: {{case.dx: 0.05}}}}
""")
    study = load_study(path)
    assert [v.name for v in study.variants] == ["here", "tank"]
    assert study.variants[1].config["case"]["kind"] == "hydrostatic_tank_2d"
    assert study.variants[1].config["case"]["dx"] == 0.05
    assert study.variants[0].config["case"]["dx"] == 0.1


def test_every_invalid_variant_is_named_with_its_key_before_anything_runs(tmp_path):
    path = _study(tmp_path, BASE + """\
variants:
  product:
    kernel.h_factor: [1.3, -2.0, 1.5]
    boundary.kind: [dummy, dumy]
""")
    with pytest.raises(ConfigError) as exc:
        load_study(path)
    msg = str(exc.value)
    assert "4 of 6 variants invalid" in msg
    assert "variant 'h_factor=-2+dummy'" in msg and "kernel.h_factor" in msg
    assert "variant 'h_factor=1.3+dumy'" in msg and "boundary.kind" in msg and "allowed kinds" in msg
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("block, expected", [
    ("variants: {prodct: {case.dx: [0.1]}}", "unknown key(s) ['prodct']"),
    ("variants: {zip: {case.dx: [0.1, 0.2], output.every: [0.1]}}", "one length"),
    ("variants: {product: {case.dx: 0.1}}", "variants.product.case.dx = 0.1"),
    ("variants: {product: {case.dx: []}}", "the list is empty"),
    ("variants: [{set: {case.dx: 0.1}}]", "'name'"),
    ("variants: [{name: a, sett: {}}]", "unknown key(s) ['sett']"),
    ("variants: {product: {case.dx: [0.1, 0.1]}}", "same label"),
    ("metrics: [{kind: nope}]\nvariants: [{name: a}]", "allowed kinds"),
    ("", "variants: missing"),
])
def test_malformed_variant_blocks_are_rejected_with_the_key(tmp_path, block, expected):
    with pytest.raises(ConfigError, match=None) as exc:
        load_study(_study(tmp_path, BASE + block + "\n"))
    assert expected in str(exc.value)


def test_executor_settings_that_do_not_fit_are_refused():
    cores = available_cores()
    with pytest.raises(ExecutorError, match="exceeds the .* cores"):
        make_executor("local", workers=cores, threads_per_worker=2)
    with pytest.raises(ExecutorError, match="needs the scheduler's address"):
        make_executor("dask")
    with pytest.raises(ExecutorError, match="allowed: serial, local, dask"):
        make_executor("threads")
    with pytest.raises(ExecutorError, match="workers = 0"):
        make_executor("local", workers=0)


# ------------------------------------------------------------------ report helpers
def test_pareto_front_marks_the_points_nothing_beats():
    cost = np.array([1.0, 2.0, 3.0, 2.0, 5.0, np.nan])
    err = np.array([5.0, 3.0, 1.0, 4.0, 1.0, 0.1])
    # (2, 4) is beaten by (2, 3); (5, 1) by (3, 1); the NaN point is never on the front
    np.testing.assert_array_equal(pareto_front(cost, err), [True, True, True, False, False, False])


def test_fitted_order_recovers_a_power_law():
    dx = np.array([0.04, 0.02, 0.01, 0.005])
    assert fitted_order(dx, 3.0 * dx**1.5) == pytest.approx(1.5, abs=1e-12)
    assert fitted_order(dx, 0.2 * dx**-0.5) == pytest.approx(-0.5, abs=1e-12)
    assert math.isnan(fitted_order(np.array([0.01, 0.01]), np.array([1.0, 2.0])))


def test_series_difference_is_the_rms_over_the_shared_times():
    t_a = np.array([0.0, 1.0, 2.0, 3.0])
    t_b = np.array([0.5, 1.5, 2.5])  # covers t_a = 1, 2 only
    y_b = 2.0 * t_b
    y_a = 2.0 * t_a + np.array([9.0, 0.3, -0.4, 9.0])
    assert series_difference(t_a, y_a, t_b, y_b) == pytest.approx(math.sqrt((0.09 + 0.16) / 2))
    assert math.isnan(series_difference(t_a, y_a, t_b, np.full(3, np.nan)))


# ------------------------------------------------------------------ running studies
SMALL = BASE + """\
variants:
  sets:
    - {name: ok}
    # a guard band that the first steps leave: the variant blows up, the others go on
    - {name: blows_up, set: {run.guard.density_tolerance: 0.00001}}
  product:
    boundary.kind: [dummy, repulsive]
"""


@pytest.fixture(scope="module")
def cluster_study(tmp_path_factory):
    """The small study on a real LocalCluster of 2 worker processes × 1 thread."""
    tmp = tmp_path_factory.mktemp("ablation")
    path = _study(tmp, SMALL)
    out = tmp / "out"
    logs: list[str] = []
    records = run_study(load_study(path), out, executor="local", workers=2, threads_per_worker=1,
                        progress=False, log=logs.append)
    return path, out, records, logs


@pytest.mark.slow  # a dask LocalCluster study, ~20 s: in CI's slow step
def test_local_cluster_runs_every_variant_and_a_blow_up_is_a_result(cluster_study):
    path, out, records, logs = cluster_study
    assert any("local dask cluster, 2 worker slot(s) × 1 numba thread(s)" in line for line in logs)
    state = {r["name"]: r["state"] for r in records}
    assert state == {"ok+dummy": "ok", "ok+repulsive": "ok", "blows_up+dummy": "blew_up",
                     "blows_up+repulsive": "blew_up"}
    hosts = {(r["host"], r["pid"]) for r in records}
    assert all(pid != os.getpid() for _, pid in hosts)  # ran in the workers, not here
    for r in records:
        assert r["threads"] == 1
        if r["state"] == "ok":
            assert r["t_reached"] == pytest.approx(0.1)
            assert math.isfinite(r["metrics"]["front_error_martin_moyce"]["value"])
        else:
            assert "density" in r["error"] and r["t_reached"] < 0.1
            assert r["steps"] >= 1
        with sphkit.open_run(r["run_path"]) as ds:  # each variant wrote its own readable file
            assert ds.time.size == r["frames"] >= 1


def test_results_dataset_has_one_coordinate_per_varied_key(cluster_study):
    _, out, records, _ = cluster_study
    ds = open_ablation(out)
    assert list(ds.variant.values) == [r["name"] for r in records]
    assert list(ds["set"].values) == ["ok", "ok", "blows_up", "blows_up"]
    assert list(ds["boundary.kind"].values) == ["dummy", "repulsive", "dummy", "repulsive"]
    assert list(ds.status.values) == ["ok", "ok", "blew_up", "blew_up"]
    assert ds.wall_seconds.attrs["units"] == "s"
    assert ds.front_error_martin_moyce.attrs["error_metric"] == 1
    assert np.all(ds.force_evaluations_per_second.values[:2] > 0)
    runs = open_ablation_runs(out, ["ok+dummy"])
    try:
        assert runs["ok+dummy"].time.size == 3
    finally:
        runs["ok+dummy"].close()
    series = open_metric_series(out)
    assert series["ok+dummy"].front.size == 3


def test_metrics_are_recomputed_from_the_run_files_without_running(cluster_study):
    path, out, records, _ = cluster_study
    rec_path = out / "records" / "ok+dummy.json"
    rec = json.loads(rec_path.read_text())
    true_value = rec["metrics"]["front_error_martin_moyce"]["value"]
    rec["metrics"] = {}
    rec_path.write_text(json.dumps(rec))
    run_mtime = (out / "runs" / "ok+dummy.nc").stat().st_mtime_ns
    again = recompute_metrics(load_study(path), out, log=lambda m: None)
    assert again[0]["metrics"]["front_error_martin_moyce"]["value"] == true_value
    assert json.loads(rec_path.read_text())["metrics"]["front_error_martin_moyce"]["value"] == true_value
    assert (out / "runs" / "ok+dummy.nc").stat().st_mtime_ns == run_mtime
    assert again[2]["state"] == "blew_up" and "front_error_martin_moyce" in again[2]["metrics"]


def test_report_writes_tables_plots_and_the_pareto_front(cluster_study, tmp_path):
    _, out, _, _ = cluster_study
    report = write_report(out, tmp_path / "doc")
    text = report.read_text()
    assert "| ok+dummy |" in text and "blew_up" in text and "Pareto front" in text
    for line in text.splitlines():
        if line.startswith("!["):
            assert (report.parent / line.split("](")[1].rstrip(")")).stat().st_size > 1000
    assert "snapshots_speed.png" in text
    import xarray as xr

    with xr.open_dataset(tmp_path / "doc" / "results.nc") as res:
        assert res.sizes["variant"] == 4


RESUME = BASE.replace("dx: 0.1", "dx: 0.05").replace("t_end: 0.1", "t_end: 0.3") + """\
variants:
  product:
    viscosity.alpha: [0.1, 0.12, 0.14]
"""


def test_a_killed_study_resumes_and_skips_the_finished_variants(tmp_path):
    path = _study(tmp_path, RESUME)
    out = tmp_path / "out"
    records = out / "records"
    proc = subprocess.Popen([sys.executable, "-m", "sphkit.cli", "ablate", str(path), "--executor", "serial",
                             "--threads-per-worker", "1", "--out", str(out), "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240
        first = None
        while time.monotonic() < deadline and first is None and proc.poll() is None:
            for rec_path in records.glob("*.json") if records.exists() else []:
                rec = json.loads(rec_path.read_text())
                if rec["state"] == "ok":
                    first = rec
            time.sleep(0.05)
        assert first is not None, "no variant finished before the deadline"
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    before = {p.stem: json.loads(p.read_text()) for p in records.glob("*.json")}
    finished = [n for n, r in before.items() if r["state"] == "ok"]
    assert 1 <= len(finished) < 3, "the kill came after the whole study"
    logs: list[str] = []
    result = run_study(load_study(path), out, executor="serial", threads_per_worker=1, progress=False,
                       log=logs.append)
    assert [r["state"] for r in result] == ["ok"] * 3
    assert any(f"{len(finished)} finished before, {3 - len(finished)} to run" in line for line in logs)
    for name in finished:  # skipped: its record was not rewritten
        again = json.loads((records / f"{name}.json").read_text())
        assert again["finished"] == before[name]["finished"]
    assert list(open_ablation(out).status.values) == ["ok"] * 3


def test_the_study_executor_settings_apply_to_its_own_kind_only(tmp_path):
    path = _study(tmp_path, BASE + "executor: {kind: local, workers: 2, threads_per_worker: 1}\n"
                  "variants: [{name: one}]\n")
    logs: list[str] = []
    (rec,) = run_study(load_study(path), tmp_path / "out", executor="serial", progress=False, log=logs.append)
    assert rec["state"] == "ok" and rec["pid"] == os.getpid()
    assert any(f"executor serial, {available_cores()} thread" in line for line in logs)
    bad = _study(tmp_path, BASE + "executor: {kind: local, worker: 2}\nvariants: [{name: one}]\n", "bad.yaml")
    with pytest.raises(ExecutorError, match=r"unknown key\(s\) \['worker'\]"):
        run_study(load_study(bad), tmp_path / "out2", progress=False, log=logs.append)
    assert not (tmp_path / "out2").exists()


def test_cli_ablate_validate_only_lists_the_variants(tmp_path, capsys):
    from sphkit.cli import main

    path = _study(tmp_path, SMALL)
    assert main(["ablate", str(path), "--validate-only"]) == 0
    assert capsys.readouterr().out.split() == ["ok+dummy", "ok+repulsive", "blows_up+dummy", "blows_up+repulsive"]
    bad = _study(tmp_path, BASE + "variants: {product: {eos.gamma: [7, -1]}}\n", "bad.yaml")
    assert main(["ablate", str(bad), "--validate-only"]) == 2
    assert "variant 'gamma=-1'" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["ablation_boundaries.yaml", "convergence_dam_break.yaml"])
def test_shipped_studies_expand_and_validate(name):
    study = load_study(CONFIGS / name)
    assert len(study.variants) == {"ablation_boundaries.yaml": 32, "convergence_dam_break.yaml": 8}[name]
    assert study.executor == {"kind": "local", "workers": 2, "threads_per_worker": 1}


def test_dask_executor_runs_on_an_existing_cluster_by_address(tmp_path):
    from dask.distributed import LocalCluster

    path = _study(tmp_path, BASE + "variants: [{name: one}]\n")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        logs: list[str] = []
        (rec,) = run_study(load_study(path), tmp_path / "out", executor="dask", address=cluster.scheduler_address,
                           progress=False, log=logs.append)
    assert rec["state"] == "ok" and rec["pid"] != os.getpid()
    assert any(f"dask cluster {cluster.scheduler_address}" in line for line in logs)


def test_a_dx_study_reports_the_fitted_order_and_the_self_convergence(tmp_path):
    path = _study(tmp_path, BASE + "variants: {product: {case.dx: [0.2, 0.1, 0.05]}}\n")
    out = tmp_path / "out"
    run_study(load_study(path), out, executor="serial", threads_per_worker=1, progress=False, log=lambda m: None)
    text = write_report(out, snapshots=False).read_text()
    ds = open_ablation(out)
    assert ds["case.dx"].dtype.kind == "f"
    p = fitted_order(ds["case.dx"].values, ds.front_error_martin_moyce.values)
    assert "| front_error_martin_moyce | all | 0.05: " in text and f"| {p:.3g} |" in text
    assert "## Self-convergence" in text and "| front | all | 0.2 vs 0.1: " in text
    assert (out / "figures" / "dam_break_2d_selfconv_front.png").exists()
