"""Throughput of the 2-D dam break, optionally beside the C reference step.

Physics as the C step from the project's shared reference material (its C source, passed with
--c-step, is not in this repository): Wendland C2, h = 1.3 dx, dummy (DBC) walls with the ρ0
clamp, α = 0.1, Tait γ = 7, c0 = 10√(gH) = 44.3 m/s (eos.c0_factor chosen so), no corrector,
fixed Δt = 0.25 h / (1.2 c0), symplectic integrator (2 rate evaluations per step).

A "particle force-evaluation" is one particle (fluid + wall) in one rate pass:
N × rate evaluations / wall seconds of the stepping loop (start-up and compilation excluded,
one output frame at the start and one at the end included).

    python benchmarks/bench_dam_break.py                       # sphkit only
    python benchmarks/bench_dam_break.py --c-step PATH         # also the C step, same run (PATH: its C source)
    python benchmarks/bench_dam_break.py --sizes 70 --threads 2 --repeats 3 --breakdown

Each measurement runs in a fresh subprocess (its own NUMBA_NUM_THREADS); medians of --repeats.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "dam_break.yaml"
G, H = 9.81, 2.0


def overrides(inv_dx: int, steps: int, out: str, integrator: str = "symplectic", extra=()):
    dx = 1.0 / inv_dx
    h = 1.3 * dx
    c0 = 10 * math.sqrt(G * H)
    dt = 0.25 * h / (1.2 * c0)
    return [
        f"case.dx={dx!r}", "kernel.kind=wendland_c2", "kernel.h_factor=1.3", "boundary.kind=dummy",
        "viscosity.alpha=0.1", "corrector.kind=none", "diffusion.kind=none", f"eos.c0={c0!r}", f"integrator.kind={integrator}",
        f"integrator.dt={dt!r}", f"integrator.t_end={steps * dt!r}", f"output.every={steps * dt!r}",
        f"output.path={out}", "run.progress=false", *extra,
    ]


CHILD = r"""
import json, sys, time
from sphkit.config import load_config
from sphkit.engine import Simulation
args = json.loads(sys.argv[1])
t0 = time.perf_counter()
sim = Simulation(load_config(args["config"], args["overrides"]))
startup = time.perf_counter() - t0
result = {"startup_s": startup}
if args.get("breakdown"):
    from sphkit.benchmarking import stage_breakdown
    result["breakdown"] = stage_breakdown(sim, repeats=args["breakdown"])
else:
    s = sim.run(progress=False, log=lambda m: None)
    result.update(s)
print("RESULT " + json.dumps(result, default=str))
"""


def run_sphkit(inv_dx, steps, threads, breakdown=0, integrator="symplectic", extra=()):
    with tempfile.TemporaryDirectory() as tmp:
        args = {"config": str(CONFIG), "overrides": overrides(inv_dx, steps, f"{tmp}/b.nc", integrator, extra),
                "breakdown": breakdown}
        env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
        r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(args)], capture_output=True, text=True, env=env)
        if r.returncode != 0:
            raise RuntimeError(r.stderr[-3000:])
        line = [x for x in r.stdout.splitlines() if x.startswith("RESULT ")][-1]
        return json.loads(line[7:])


def build_c(src: Path, workdir: Path) -> Path | None:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return None
    exe = workdir / "wcsph2d"
    subprocess.run([cc, "-O3", "-march=native", "-fopenmp", "-fno-math-errno", "-o", str(exe), str(src), "-lm"],
                   check=True)
    return exe


def run_c(exe: Path, inv_dx, steps, threads):
    env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
    r = subprocess.run([str(exe), f"1/{inv_dx}", str(steps)], capture_output=True, text=True, env=env, check=True)
    m = re.search(r"force_evals_per_s=([0-9.eE+-]+)", r.stdout)
    return float(m.group(1)) if m else float("nan"), r.stdout


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="70,140,280", help="1/dx values (70 → 9 800 fluid, 140 → 39 200, 280 → 156 800)")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=6.0, help="target stepping time per run")
    ap.add_argument("--c-step", type=Path, help="path to wcsph2d.c: build it and run it beside sphkit")
    ap.add_argument("--breakdown", action="store_true", help="also time each stage separately")
    ap.add_argument("--json", type=Path, help="write raw results here")
    ap.add_argument("--variants", default="", help="also compare cost per evaluation of: kgc, coupled "
                    "(comma list), at the largest size below 200 and the most threads, medians side by side")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    threads = [int(t) for t in args.threads.split(",")]
    exe = None
    tmp = Path(tempfile.mkdtemp())
    if args.c_step:
        exe = build_c(args.c_step, tmp)
        if exe is None:
            print("no C compiler: skipping the C step", file=sys.stderr)
    rows = []
    for inv_dx in sizes:
        n_est = 2 * inv_dx * inv_dx
        for th in threads:
            # calibrate the step count from a short run so that each run takes ~args.seconds
            probe = run_sphkit(inv_dx, 20, th)
            rate = probe["force_evaluations_per_second"]
            steps = max(20, int(args.seconds * rate / (2 * probe["particles"])))
            fe, c_fe = [], []
            for _ in range(args.repeats):
                fe.append(run_sphkit(inv_dx, steps, th)["force_evaluations_per_second"])
                if exe is not None:
                    c_fe.append(run_c(exe, inv_dx, steps, th)[0])
            row = {"inv_dx": inv_dx, "fluid": n_est, "particles": probe["particles"], "threads": th,
                   "steps": steps, "sphkit_Mfe_s": statistics.median(fe) / 1e6,
                   "sphkit_runs": [round(x / 1e6, 3) for x in fe], "startup_s": probe["startup_s"]}
            if c_fe:
                row["c_Mfe_s"] = statistics.median(c_fe) / 1e6
                row["ratio_sphkit_over_c"] = row["sphkit_Mfe_s"] / row["c_Mfe_s"]
            if args.breakdown:
                row["breakdown"] = run_sphkit(inv_dx, steps, th, breakdown=max(10, steps // 10))["breakdown"]
            rows.append(row)
            print(json.dumps(row), flush=True)
    variants = {"kgc": ["corrector.kind=kgc"], "coupled": ["boundary.kind=coupled_dynamic"]}
    ratios = {}
    if args.variants:
        inv_dx = max([s for s in sizes if s < 200] or sizes)
        th = max(threads)
        probe = run_sphkit(inv_dx, 20, th)
        steps = max(20, int(args.seconds * probe["force_evaluations_per_second"] / (2 * probe["particles"])))
        names = ["plain"] + [v for v in args.variants.split(",") if v]
        samples = {n: [] for n in names}
        for _ in range(args.repeats):  # alternate the variants so drifts in machine load hit all alike
            for n in names:
                r = run_sphkit(inv_dx, steps, th, extra=variants.get(n, []))
                samples[n].append(r["wall_seconds"] / r["rate_evaluations"])
        base = statistics.median(samples["plain"])
        for n in names:
            ratios[n] = {"seconds_per_evaluation": statistics.median(samples[n]),
                         "ratio_to_plain": statistics.median(samples[n]) / base, "runs": samples[n]}
            print(json.dumps({"variant": n, "inv_dx": inv_dx, "threads": th, **ratios[n]}), flush=True)
    if args.json:
        args.json.write_text(json.dumps({"machine": platform.uname()._asdict(), "cpus": os.cpu_count(),
                                         "date": time.strftime("%Y-%m-%d"), "rows": rows,
                                         "variants": ratios}, indent=2))


if __name__ == "__main__":
    main()
