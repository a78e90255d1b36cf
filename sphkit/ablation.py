"""Ablation studies: run every variant of a study (:mod:`sphkit.config.variants`) on an
executor (:mod:`sphkit.executors`) and collect the results as an xarray Dataset.

A study directory holds::

    study.json          the expanded variants: name, file stem, coordinates, config, hash
    runs/STEM.nc        each variant's run file (sphkit.open_run)
    metrics/STEM.nc     its metrics' per-frame series (time axis of the run)
    records/STEM.json   its status, error, cost and metric scalars
    logs/STEM.log       its log
    report.md, figures/ written by ``sphkit report`` (:mod:`sphkit.analysis.report`)

Running the same study again skips every variant whose record is finished (``ok``,
``blew_up`` or ``failed``) for the same config; variants that were running when the study was
killed, and new or changed ones, run. ``retry_failed`` reruns the failed and blown-up ones.
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np

from sphkit.config.variants import Study
from sphkit.executors import FINISHED_STATES, make_executor, read_record, running_names, write_json

#: per-variant numbers of a record, with units and long names, in the results Dataset
RECORD_FIELDS = {
    "wall_seconds": ("s", "wall time of the stepping (start-up excluded)"),
    "startup_seconds": ("s", "start-up time (scene, compilation or cache load, first evaluation)"),
    "force_evaluations_per_second": ("s-1", "particle force evaluations per second of wall time"),
    "steps": ("1", "time steps taken"),
    "t_reached": ("s", "simulated time reached"),
    "t_end": ("s", "simulated time asked for (integrator.t_end)"),
    "particles": ("1", "particles (fluid and wall)"),
    "threads": ("1", "numba threads of the run"),
    "frames": ("1", "frames written"),
    "n_lost": ("1", "fluid particles lost at the end"),
}


def study_paths(out_dir: Path, stem: str) -> dict[str, str]:
    out_dir = Path(out_dir)
    return {"run_path": str(out_dir / "runs" / f"{stem}.nc"),
            "metrics_path": str(out_dir / "metrics" / f"{stem}.nc"),
            "record_path": str(out_dir / "records" / f"{stem}.json"),
            "log_path": str(out_dir / "logs" / f"{stem}.log")}


def _tasks(study: Study, out_dir: Path, threads: int = 1) -> list[dict]:
    """The :func:`~sphkit.executors.run_variant` task of every variant, its run writing into
    ``out_dir`` with ``threads`` numba threads (:func:`_with_threads` changes them)."""
    tasks = []
    for v in study.variants:
        paths = study_paths(out_dir, v.stem)
        config = dict(v.config)
        config["output"] = {**config["output"], "path": paths["run_path"]}
        config["run"] = {**config.get("run", {}), "progress": False}
        tasks.append(_with_threads({"name": v.name, "stem": v.stem, "config": config, "config_hash": v.config_hash,
                                    "metrics": study.metrics, **paths}, threads))
    return tasks


def _with_threads(task: dict, threads: int) -> dict:
    """``task`` with its run's numba thread count (``run.threads`` of its config) set."""
    task["threads"] = threads
    task["config"]["run"] = {**task["config"].get("run", {}), "threads": threads}
    return task


def write_manifest(study: Study, out_dir: Path) -> None:
    out_dir = Path(out_dir)
    for sub in ("runs", "metrics", "records", "logs"):
        (out_dir / sub).mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "study.json", {
        "name": study.name, "source": str(study.path), "varied_keys": study.varied_keys,
        "metrics": study.metrics,
        "variants": [{"name": v.name, "stem": v.stem, "coords": v.coords, "config_hash": v.config_hash,
                      "config": v.config} for v in study.variants]})


def pending(tasks: list[dict], retry_failed: bool = False) -> tuple[list[dict], list[dict]]:
    """(tasks to run, records of the variants skipped because they finished before)."""
    todo, done = [], []
    for task in tasks:
        rec = read_record(Path(task["record_path"]))
        finished = (rec is not None and rec.get("config_hash") == task["config_hash"]
                    and rec.get("state") in FINISHED_STATES
                    and not (retry_failed and rec.get("state") != "ok"))
        (done if finished else todo).append(rec if finished else task)
    return todo, done


class StudyProgress:
    """Variants done / running / failed: a rich bar on a terminal, else a line per variant."""

    def __init__(self, total: int, done: int, failed: int, record_paths: list[Path], show_bar: bool, log):
        self.total, self.done, self.failed = total, done, failed
        self.record_paths, self.show_bar, self.log = record_paths, show_bar, log
        self._stop = threading.Event()

    def _text(self) -> str:
        running = len(running_names(self.record_paths))
        return (f"variants: {self.done} done ({self.failed} failed or blown up), {running} running, "
                f"{self.total - self.done - running} waiting")

    def __enter__(self):
        if self.show_bar:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeElapsedColumn())
            self._bar.__enter__()
            self._task = self._bar.add_task(self._text(), total=self.total, completed=self.done)
            self._thread = threading.Thread(target=self._refresh, daemon=True)
            self._thread.start()
        return self

    def _refresh(self):
        while not self._stop.wait(1.0):
            self._bar.update(self._task, description=self._text())

    def record(self, rec: dict) -> None:
        self.done += 1
        self.failed += rec.get("state") != "ok"
        if self.show_bar:
            self._bar.update(self._task, completed=self.done, description=self._text())
        what = rec.get("state")
        detail = f" in {rec['wall_seconds']:.1f} s" if rec.get("wall_seconds") is not None else ""
        err = f": {rec['error']}" if rec.get("error") else ""
        self.log(f"[{self.done}/{self.total}] {rec['name']}: {what}{detail}{err}")

    def __exit__(self, *exc):
        self._stop.set()
        if self.show_bar:
            self._bar.__exit__(*exc)
        return False


def run_study(study: Study, out_dir: str | Path, executor: str | None = None, workers: int | None = None,
              threads_per_worker: int | None = None, address: str | None = None, retry_failed: bool = False,
              progress: bool | None = None, log=None) -> list[dict]:
    """Run the study's variants that have no finished record into ``out_dir``; return every
    variant's record in the study's order. Settings not given come from the study file's
    ``executor:`` section when its kind is the one used (``executor`` defaults to that kind,
    else ``local``): ``--executor serial`` on a study written for ``local`` takes none of its
    worker settings."""
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    out_dir = Path(out_dir)
    opts = dict(study.executor)
    kind = executor or opts.get("kind", "local")
    unknown = sorted(set(opts) - {"kind", "workers", "threads_per_worker", "address"})
    if unknown:
        from sphkit.executors import ExecutorError

        raise ExecutorError(f"executor: unknown key(s) {unknown}; allowed keys: kind, workers, "
                            "threads_per_worker, address")
    if kind != opts.get("kind", "local"):
        opts = {}
    workers = workers if workers is not None else opts.get("workers")
    threads = threads_per_worker if threads_per_worker is not None else opts.get("threads_per_worker")
    address = address if address is not None else opts.get("address")
    write_manifest(study, out_dir)
    todo, done = pending(_tasks(study, out_dir), retry_failed)
    records = {r["name"]: r for r in done}
    log(f"sphkit ablate: {study.name}: {len(study.variants)} variants, {len(done)} finished before, "
        f"{len(todo)} to run; results in {out_dir}")
    if todo:
        ex = make_executor(kind, workers=workers, threads_per_worker=threads, address=address, n_tasks=len(todo))
        try:
            log(f"sphkit ablate: executor {ex.describe()}")
            tasks = [_with_threads(t, ex.threads) for t in todo]
            show = progress if progress is not None else sys.stderr.isatty()
            failed_before = sum(r.get("state") != "ok" for r in done)
            with StudyProgress(len(study.variants), len(done), failed_before,
                               [Path(t["record_path"]) for t in tasks], show, log) as bar:
                for rec in ex.map(tasks):
                    records[rec["name"]] = rec
                    bar.record(rec)
        finally:
            ex.close()
    return [records[v.name] for v in study.variants]


def recompute_metrics(study: Study, out_dir: str | Path, log=None) -> list[dict]:
    """Compute the metrics of every finished variant again from its run file (after a metric
    changed or was added), updating its record and series; runs nothing. Returns the
    records in the study's order (unfinished variants' as they are, or None)."""
    from sphkit.config import validate_config
    from sphkit.executors import compute_variant_metrics

    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    out_dir = Path(out_dir)
    out = []
    for task in _tasks(study, out_dir):
        rec = read_record(Path(task["record_path"]))
        if rec is None or rec.get("state") not in FINISHED_STATES or rec.get("config_hash") != task["config_hash"]:
            log(f"{task['name']}: not finished for this config; left out")
            out.append(rec)
            continue
        with open(task["log_path"], "a") as fh:
            rec["metrics"], rec["metric_problems"] = compute_variant_metrics(task, validate_config(task["config"]),
                                                              lambda msg: fh.write(msg + "\n"))
        write_json(Path(task["record_path"]), rec)
        log(f"{task['name']}: {len(rec['metrics'])} metrics" + (f", problems: {rec['metric_problems']}"
                                                                  if rec["metric_problems"] else ""))
        out.append(rec)
    return out


# ---------------------------------------------------------------------------- results
def _manifest(out_dir: Path) -> dict:
    import json

    path = Path(out_dir) / "study.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{out_dir}: not a study directory (no study.json; run 'sphkit ablate' first)") from None


def _coord_values(values: list):
    """A coordinate's values as a numpy array: float where all are numbers, else strings
    ('' where a variant does not vary that key)."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values if v is not None):
        return np.array([np.nan if v is None else float(v) for v in values])
    return np.array(["" if v is None else str(v) for v in values], dtype=object)


def open_ablation(out_dir: str | Path):
    """The results of a study directory as an :class:`xarray.Dataset` along ``variant``.

    Coordinates: ``variant`` (names), one per varied key (``set`` for named sets, the dotted
    key of each grid key: numbers as floats, others as labels) and ``case`` (the case kind).
    Variables: ``status`` (ok, blew_up, failed, running, missing, or stale: the record is of
    another config than the study's now), ``error``, the cost
    figures of :data:`RECORD_FIELDS` and every metric scalar (nan where a variant lacks it),
    each with units and long_name; a metric that is an error against a reference carries
    ``error_metric = 1``. Attribute ``study``: the study's name.
    """
    import xarray as xr

    out_dir = Path(out_dir)
    man = _manifest(out_dir)
    variants = man["variants"]
    recs = [read_record(Path(study_paths(out_dir, v["stem"])["record_path"])) or {} for v in variants]
    names = [v["name"] for v in variants]
    coords = {"variant": ("variant", np.array(names, dtype=object))}
    for key in man["varied_keys"]:
        coords[key] = ("variant", _coord_values([v["coords"].get(key) for v in variants]))
    coords["case"] = ("variant", np.array([v["config"]["case"]["kind"] for v in variants], dtype=object))
    data = {
        "status": ("variant", np.array([r.get("state", "missing") if r.get("config_hash") in (None, v["config_hash"])
                                        else "stale" for r, v in zip(recs, variants)], dtype=object),
                   {"long_name": "ok, blew_up (a guard stopped it), failed, running, missing or stale "
                                 "(a record of another config)"}),
        "error": ("variant", np.array([r.get("error") or "" for r in recs], dtype=object),
                  {"long_name": "why the variant stopped or failed"}),
    }
    for key, (units, long_name) in RECORD_FIELDS.items():
        vals = [r.get(key) for r in recs]
        data[key] = ("variant", np.array([np.nan if x is None else float(x) for x in vals]),
                     {"units": units, "long_name": long_name})
    metric_names: list[str] = []
    for r in recs:
        metric_names += [m for m in r.get("metrics", {}) if m not in metric_names]
    for m in metric_names:
        meta = next(r["metrics"][m] for r in recs if m in r.get("metrics", {}))
        vals = [r.get("metrics", {}).get(m, {}).get("value") for r in recs]
        data[m] = ("variant", np.array([np.nan if x is None else float(x) for x in vals]),
                   {"units": meta["units"], "long_name": meta["long_name"], "error_metric": int(meta["error"])})
    return xr.Dataset(data, coords=coords, attrs={"study": man["name"], "source": man["source"]})


def open_ablation_runs(out_dir: str | Path, variants=None, combine: bool = False):
    """The run files of a study's variants (all, or the names in ``variants``): a dict name →
    :func:`sphkit.open_run` Dataset (close them when done), or with ``combine`` one Dataset
    along ``variant`` (:func:`sphkit.io.netcdf.open_runs`; variants of one case)."""
    from sphkit.io.netcdf import open_run, open_runs

    man = _manifest(out_dir)
    chosen = [v for v in man["variants"] if variants is None or v["name"] in set(variants)]
    missing = sorted(set(variants or ()) - {v["name"] for v in chosen})
    if missing:
        raise KeyError(f"no variant(s) {missing} in {out_dir}; variants: {[v['name'] for v in man['variants']]}")
    paths = {v["name"]: study_paths(Path(out_dir), v["stem"])["run_path"] for v in chosen}
    present = {n: p for n, p in paths.items() if Path(p).exists()}
    if combine:
        return open_runs(list(present.values()), list(present))
    return {n: open_run(p) for n, p in present.items()}


def open_metric_series(out_dir: str | Path) -> dict:
    """Each variant's metric series (the per-frame values, time axis of its run) as a dict
    name → :class:`xarray.Dataset`, for the variants that have them."""
    import xarray as xr

    man = _manifest(out_dir)
    out = {}
    for v in man["variants"]:
        path = Path(study_paths(Path(out_dir), v["stem"])["metrics_path"])
        if path.exists():
            with xr.open_dataset(path, engine="netcdf4") as ds:
                out[v["name"]] = ds.load()
    return out
