"""The cost of Fickian particle shifting (sphkit.physics.shifting): the Taylor–Green vortex
(configs/taylor_green.yaml, 50 × 50 particles) to t = 0.3 s without and with shifting, and
the 2-D dam break (configs/dam_break.yaml, dx = 0.02) to t = 0.5 s without and with it.

    NUMBA_NUM_THREADS=1 python benchmarks/shifting_cost.py

One thread (run.threads = 1). Each pair is run REPEATS times alternated (plain, shifted,
plain, ...), so that a change in the shared machine's load hits both alike; the stepping's wall
time (``wall_seconds`` of the run summary, compilation excluded) gives the medians and their
ratio. Writes benchmarks/results_shifting_cost.json.
"""

from __future__ import annotations

import json
import statistics
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results_shifting_cost.json"
REPEATS = 5

CASES = {
    "taylor_green_50x50": ("configs/taylor_green.yaml", ["integrator.t_end=0.3"]),
    "dam_break_dx0.02": ("configs/dam_break.yaml", ["integrator.t_end=0.5", "corrector.kind=none", "diffusion.kind=none"]),
}
#: the shipped Taylor–Green config shifts; the plain variant turns it off
VARIANTS = {"plain": ["shifting.kind=none"],
            "fickian": ["shifting.kind=fickian", "shifting.coefficient=10", "shifting.every=4"]}


def timed(config: str, overrides: list[str], tmp: str) -> dict:
    from sphkit.config import load_config
    from sphkit.engine import Simulation

    cfg = load_config(ROOT / config, [*overrides, "run.threads=1", f"output.path={tmp}/run.nc", "output.every=1"])
    sim = Simulation(cfg, overwrite=True)
    summary = sim.run(progress=False, log=lambda m: None)
    return {"wall_s": float(summary["wall_seconds"]), "steps": sim.step_count, "builds": sim.neighbour_builds}


def main() -> None:
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for case, (config, base) in CASES.items():
            runs = {name: [] for name in VARIANTS}
            for _ in range(REPEATS):
                for name, extra in VARIANTS.items():
                    runs[name].append(timed(config, [*base, *extra], tmp))
            med = {name: statistics.median(r["wall_s"] for r in rs) for name, rs in runs.items()}
            results[case] = {
                "median_wall_s": med,
                "ratio_fickian_to_plain": med["fickian"] / med["plain"],
                "steps": {name: rs[0]["steps"] for name, rs in runs.items()},
                "neighbour_builds": {name: rs[0]["builds"] for name, rs in runs.items()},
                "runs": runs,
            }
            print(case, json.dumps({k: v for k, v in results[case].items() if k != "runs"}), flush=True)
    OUT.write_text(json.dumps({"repeats": REPEATS, "threads": 1, "cases": results}, indent=1) + "\n")


if __name__ == "__main__":
    main()
