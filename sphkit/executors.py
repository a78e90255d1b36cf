"""Where the variants of a study run: ``serial`` (this process, one after another), ``local``
(an embedded :class:`dask.distributed.LocalCluster` of worker processes) or ``dask`` (an
existing cluster, by scheduler address).

Each variant is one task, :func:`run_variant`, that takes a plain dict (the variant's config
and its file paths), re-validates the config on the worker, runs it, writes its own netCDF run
file, metrics file and JSON record, and returns the record. No particle data goes through the
scheduler. With ``dask`` the study directory must be on a file system every worker sees.

Threads: a worker runs one variant at a time with ``threads_per_worker`` numba threads, so
``workers × threads_per_worker`` threads run at once; ``local`` refuses more than the
machine's cores (numba's parallel regions collapse when oversubscribed).
"""

from __future__ import annotations

import json
import os
import socket
import time as _time
import traceback
from pathlib import Path
from typing import Iterable, Iterator

EXECUTORS = ("serial", "local", "dask")
#: record states: ``ok`` (ran to its end), ``blew_up`` (a guard stopped it), ``failed`` (an
#: error, or its worker died), ``running`` (started, not finished: rerun on resume)
FINISHED_STATES = ("ok", "blew_up", "failed")


class ExecutorError(ValueError):
    """Bad executor settings; the message names the option, its value and what is allowed."""


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` to ``path`` atomically (a reader sees the old or the new file, whole)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1, default=_json_default))
    os.replace(tmp, path)


def _json_default(value):
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {value!r}")


def read_record(path: Path) -> dict | None:
    """The JSON record at ``path``, or None if there is none (or it is unreadable)."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def run_variant(task: dict) -> dict:
    """Run one variant and return its record; never raises for the variant's own failure.

    ``task``: ``name``, ``config`` (plain dict), ``config_hash``, ``run_path``,
    ``metrics_path``, ``record_path``, ``log_path`` (strings), ``threads`` (numba threads),
    ``metrics`` (list of metric specs or None: the case's). The record holds ``state``
    (:data:`FINISHED_STATES`), ``error``, ``t_reached`` [s], ``t_end`` [s], ``steps``,
    ``wall_seconds`` (stepping, start-up excluded), ``startup_seconds``,
    ``force_evaluations_per_second``, ``particles``, ``threads``, ``frames``, ``n_lost``, the
    metrics' scalars (``metrics``: name → {value, units, long_name, error}) and problems.
    """
    import numba

    from sphkit.config import validate_config
    from sphkit.engine import RunAborted, Simulation

    threads = int(task["threads"])
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    record = {"name": task["name"], "config_hash": task["config_hash"], "state": "running",
              "host": socket.gethostname(), "pid": os.getpid(), "threads": threads,
              "started": _time.time(), "run_path": task["run_path"]}
    write_json(Path(task["record_path"]), record)
    log_path = Path(task["log_path"])
    sim = None
    cfg = None
    with open(log_path, "w") as log_file:
        def log(msg: str) -> None:
            log_file.write(msg + "\n")
            log_file.flush()

        wall0 = None
        try:
            cfg = validate_config(task["config"])
            run_path = Path(task["run_path"])
            run_path.unlink(missing_ok=True)  # an interrupted earlier attempt
            sim = Simulation(cfg, output_path=str(run_path))
            record.update(startup_seconds=sim.startup_seconds, particles=sim.n_total, fluid_particles=sim.n_fluid,
                          t_end=float(cfg.integrator.t_end))
            log(f"{task['name']}: {sim.n_fluid} fluid + {sim.n_total - sim.n_fluid} wall particles, "
                f"{threads} threads, start-up {sim.startup_seconds:.2f} s")
            wall0 = _time.perf_counter()
            summary = sim.run(progress=False, log=log)
            record.update(state="ok", error=None, until=summary.get("until"))
        except RunAborted as exc:
            record.update(state="blew_up", error=str(exc))
        except Exception as exc:  # the variant's failure is its result; the study goes on
            record.update(state="failed", error=f"{type(exc).__name__}: {exc}")
            log(traceback.format_exc())
        if sim is not None and wall0 is not None:
            wall = _time.perf_counter() - wall0
            record.update(t_reached=float(sim.t), steps=int(sim.step_count), wall_seconds=wall,
                          force_evaluations_per_second=(sim.n_total * sim.evaluations / wall if wall > 0
                                                        else float("nan")),
                          frames=int(sim.output.writer.n_frames) if sim.output is not None else 0,
                          n_lost=int(sim.stats().n_lost))
        if record["state"] != "ok":
            log(f"{record['state']}: {record['error']}")
        record["metrics"], record["metric_problems"] = ({}, {}) if cfg is None else compute_variant_metrics(task, cfg, log)
    record["finished"] = _time.time()
    write_json(Path(task["record_path"]), record)
    return record


def compute_variant_metrics(task: dict, cfg, log) -> tuple[dict, dict]:
    """Metric scalars of the run file (partial after a stop), the series written to
    ``metrics_path``; a run file that cannot be read gives no metrics and a problem."""
    import numpy as np
    import xarray as xr

    from sphkit.analysis.case_metrics import compute_metrics
    from sphkit.io.netcdf import open_run

    run_path = Path(task["run_path"])
    if not run_path.exists():
        return {}, {"run_file": "no run file was written"}
    try:
        with open_run(run_path) as ds:
            if ds.time.size == 0:
                return {}, {"run_file": "the run file has no frame"}
            ds = ds.load()
            scalars, series, problems = compute_metrics(ds, cfg, task.get("metrics"))
            out = xr.Dataset(
                {name: ("time", np.asarray(s.values, dtype=float), {"units": s.units, "long_name": s.long_name})
                 for name, s in series.items()},
                coords={"time": ("time", ds.time.values, {"units": "s", "long_name": "time"})},
                attrs={"variant": task["name"]})
            tmp = Path(task["metrics_path"]).with_suffix(".tmp.nc")
            out.to_netcdf(tmp, engine="netcdf4")
            os.replace(tmp, task["metrics_path"])
    except Exception as exc:  # unreadable run file: the record says so
        log(traceback.format_exc())
        return {}, {"run_file": f"{type(exc).__name__}: {exc}"}
    for kind, msg in problems.items():
        log(f"metric {kind}: {msg}")
    return ({name: {"value": float(s.value), "units": s.units, "long_name": s.long_name, "error": bool(s.error)}
             for name, s in scalars.items()}, problems)


def failed_record(task: dict, error: str) -> dict:
    """The record of a task whose worker died or that could not be run at all."""
    return {"name": task["name"], "config_hash": task["config_hash"], "state": "failed", "error": error,
            "threads": int(task["threads"]), "metrics": {}, "metric_problems": {}, "finished": _time.time(),
            "run_path": task["run_path"]}


# ---------------------------------------------------------------------------- executors
class Executor:
    """Runs tasks (:func:`run_variant` dicts), yielding each record as it completes."""

    #: numba threads per variant
    threads: int = 1
    #: variants that run at once
    slots: int = 1

    def map(self, tasks: list[dict]) -> Iterator[dict]:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError

    def close(self) -> None:
        pass


class SerialExecutor(Executor):
    """One variant after another in this process, with ``threads`` numba threads."""

    def __init__(self, threads: int | None = None):
        self.threads = threads or available_cores()
        self.slots = 1

    def map(self, tasks):
        for task in tasks:
            yield run_variant(task)

    def describe(self):
        return f"serial, {self.threads} thread{'s' if self.threads > 1 else ''}"


class DaskExecutor(Executor):
    """Tasks on a dask.distributed cluster: an embedded :class:`~dask.distributed.LocalCluster`
    of ``workers`` processes (``address`` None) or the cluster at ``address``. Every worker
    runs one task at a time with ``threads`` numba threads."""

    def __init__(self, workers: int | None = None, threads: int = 1, address: str | None = None):
        from dask.distributed import Client, LocalCluster

        self.threads = threads
        self.cluster = None
        env = {"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
               "MKL_NUM_THREADS": "1"}
        if address is None:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, env=env)
            self.client = Client(self.cluster)
        else:
            self.client = Client(address, timeout="20s")
        info = self.client.scheduler_info()["workers"]
        self.slots = sum(int(w.get("nthreads", 1)) for w in info.values()) or 1
        self.address = address

    def map(self, tasks):
        from dask.distributed import as_completed

        futures = {}
        for task in tasks:
            fut = self.client.submit(run_variant, task, key=f"sphkit-{task['stem']}-{task['config_hash']}",
                                     pure=False, retries=0)
            futures[fut] = task
        for fut in as_completed(futures):
            task = futures[fut]
            try:
                record = fut.result()
            except Exception as exc:  # the worker died (memory, signal) or the task could not run
                record = failed_record(task, f"{type(exc).__name__}: {exc}")
                write_json(Path(task["record_path"]), record)
            yield record

    def describe(self):
        where = f"dask cluster {self.address}" if self.address else "local dask cluster"
        return f"{where}, {self.slots} worker slot(s) × {self.threads} numba thread(s)"

    def close(self):
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_executor(kind: str = "local", workers: int | None = None, threads_per_worker: int | None = None,
                  address: str | None = None, n_tasks: int | None = None) -> Executor:
    """The executor of ``kind`` (:data:`EXECUTORS`); :class:`ExecutorError` for settings that
    do not fit: an unknown kind, an address without ``dask`` (or ``dask`` without one), or
    ``local`` with workers × threads per worker above the cores."""
    if kind not in EXECUTORS:
        raise ExecutorError(f"executor kind {kind!r}: unknown; allowed: {', '.join(EXECUTORS)}")
    for key, value in (("workers", workers), ("threads_per_worker", threads_per_worker)):
        if value is not None and (not isinstance(value, int) or isinstance(value, bool) or value < 1):
            raise ExecutorError(f"executor {key} = {value!r}: must be an integer ≥ 1")
    cores = available_cores()
    if kind == "serial":
        if address is not None or workers not in (None, 1):
            raise ExecutorError(f"executor serial takes no address and one worker (got workers = {workers!r}, "
                                f"address = {address!r}); use --executor local or dask")
        return SerialExecutor(threads_per_worker or cores)
    if kind == "local":
        if address is not None:
            raise ExecutorError(f"executor local starts its own cluster; address = {address!r} needs --executor dask")
        threads = threads_per_worker or 1
        if workers is None:
            workers = max(1, min(cores // threads, n_tasks or cores))
        if workers * threads > cores:
            raise ExecutorError(f"executor local: workers × threads_per_worker = {workers} × {threads} = "
                                f"{workers * threads} exceeds the {cores} cores of this machine; lower "
                                "--workers or --threads-per-worker (numba's parallel regions collapse when "
                                "oversubscribed)")
        return DaskExecutor(workers=workers, threads=threads)
    if address is None:
        raise ExecutorError("executor dask needs the scheduler's address (--address tcp://HOST:PORT)")
    if workers is not None:
        raise ExecutorError(f"executor dask: workers = {workers} is the cluster's own; leave it out")
    return DaskExecutor(threads=threads_per_worker or 1, address=address)


def running_names(record_paths: Iterable[Path]) -> list[str]:
    """Names of the variants whose record says ``running``."""
    out = []
    for path in record_paths:
        rec = read_record(path)
        if rec is not None and rec.get("state") == "running":
            out.append(rec["name"])
    return out
