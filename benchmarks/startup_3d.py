"""Start-up of ``sphkit run`` on the 3-D dam break: a new scene (compile) and a cache hit.

Each round makes an empty ``SPHKIT_CACHE_DIR`` (where the generated pass modules and their
numba cache live) and runs the same scene twice in fresh processes: the first run generates
and compiles the scene's passes ("new scene"), the second loads them ("cache hit"). With
``--fresh-numba`` every round also gets an empty ``NUMBA_CACHE_DIR``, so sphkit's own jitted
functions (cell list, integrators, statistics) compile too ("very first run after
installing"); without it they come from a ``NUMBA_CACHE_DIR`` kept for all rounds and filled by
one untimed run first.

Reported per run: ``startup_seconds`` of the run's summary (``sphkit run --json``; the same
figure as "start-up X s" on its log line: ``Simulation`` construction up to the end of the
first evaluation), the whole process wall time, and ``wall_seconds`` of its 10-step loop
(larger on a new scene when jitted functions first called in the loop compile there). Medians
over ``--rounds``.

    python benchmarks/startup_3d.py                   # benchmarks/dam_break_3d.yaml, 3 rounds
    python benchmarks/startup_3d.py --fresh-numba --json out/startup_3d.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
CONFIG = HERE / "dam_break_3d.yaml"


def run_once(config: Path, env: dict, out: Path, t_end: float, sets: list[str]) -> dict:
    exe = Path(sys.executable).with_name("sphkit")
    base = [str(exe)] if exe.exists() else [sys.executable, "-m", "sphkit.cli"]
    cmd = [*base, "run", str(config), "--json", "--no-progress", "--set", f"integrator.t_end={t_end!r}",
           "--set", f"output.every={t_end!r}", "--set", f"output.path={out}"]
    for s in sets:
        cmd += ["--set", s]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    process_s = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"sphkit run failed ({r.returncode}):\n{r.stderr[-4000:]}")
    res = json.loads([x for x in r.stdout.splitlines() if x.startswith("{")][-1])
    log_line = [x for x in r.stderr.splitlines() if "start-up" in x]
    return {"startup_seconds": res["startup_seconds"], "process_seconds": process_s,
            "wall_seconds": res["wall_seconds"], "steps": res["steps"], "particles": res["particles"],
            "log_line": log_line[-1] if log_line else ""}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, default=CONFIG, help="scene (default %(default)s)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--t-end", type=float, default=0.001, help="physical time of each run [s] (10 steps)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--fresh-numba", action="store_true", help="an empty NUMBA_CACHE_DIR every round too")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="extra config override")
    ap.add_argument("--json", type=Path, help="write every run and the medians here")
    args = ap.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="startup_3d_"))
    out = work / "run.nc"
    base_env = {**os.environ, "NUMBA_NUM_THREADS": str(args.threads)}
    sets = [f"run.threads={args.threads}", "run.progress=false", *args.sets]
    if not args.fresh_numba:
        base_env["NUMBA_CACHE_DIR"] = str(work / "numba")
        warm = {**base_env, "SPHKIT_CACHE_DIR": str(work / "warm")}
        print("filling NUMBA_CACHE_DIR with sphkit's own functions (untimed)", file=sys.stderr, flush=True)
        run_once(args.config, warm, out, args.t_end, sets)
    load_before = os.getloadavg()
    runs = {"new_scene": [], "cache_hit": []}
    for k in range(args.rounds):
        env = {**base_env, "SPHKIT_CACHE_DIR": str(work / f"cache{k}")}
        if args.fresh_numba:
            env["NUMBA_CACHE_DIR"] = str(work / f"numba{k}")
        for what in ("new_scene", "cache_hit"):
            r = run_once(args.config, env, out, args.t_end, sets)
            r["load1"] = os.getloadavg()[0]
            runs[what].append(r)
            print(f"round {k + 1}/{args.rounds} {what:9s}: start-up {r['startup_seconds']:.2f} s, process "
                  f"{r['process_seconds']:.2f} s, loop {r['wall_seconds']:.2f} s ({r['steps']} steps), "
                  f"load {r['load1']:.2f}", file=sys.stderr, flush=True)
    load_after = os.getloadavg()
    med = {w: {k: statistics.median(r[k] for r in rs) for k in ("startup_seconds", "process_seconds",
                                                                  "wall_seconds")} for w, rs in runs.items()}
    print(f"{args.config.name}: {runs['new_scene'][0]['particles']} particles, {args.threads} thread(s), "
          f"{'empty' if args.fresh_numba else 'warm'} NUMBA_CACHE_DIR, medians of {args.rounds}")
    for w, m in med.items():
        each = ", ".join(f"{r['startup_seconds']:.2f}" for r in runs[w])
        print(f"  {w:9s}: startup_seconds {m['startup_seconds']:.2f} (runs {each}), "
              f"whole process {m['process_seconds']:.2f} s, 10-step loop {m['wall_seconds']:.2f} s")
    print(f"load average 1/5/15 min: before {'/'.join(f'{x:.2f}' for x in load_before)}, "
          f"after {'/'.join(f'{x:.2f}' for x in load_after)}; cpus {os.cpu_count()}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M:%S"),
                                         "args": {k: str(v) for k, v in vars(args).items()},
                                         "load_before": load_before, "load_after": load_after,
                                         "medians": med, "runs": runs}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
