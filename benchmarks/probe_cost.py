"""Cost of probes sampled every step: the dam-break impact (configs/dam_break_impact.yaml) at
a coarse dx, run without probes and with its 5 probes (3 wall sensors, the far-wall force, a
gauge), alternated, one thread; the ratio of the medians of the stepping wall time. The
method is pinned to the one the recorded results were measured with: no gradient correction,
no density diffusion, continuity dummy walls.

    NUMBA_NUM_THREADS=1 python benchmarks/probe_cost.py [--dx 0.005] [--t-end 0.1] [--repeats 5]

writes benchmarks/results_probe_cost.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

import yaml

from sphkit.config import validate_config
from sphkit.engine import Simulation

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "dam_break_impact.yaml"


def run(with_probes: bool, dx: float, t_end: float, out: Path) -> dict:
    data = yaml.safe_load(CONFIG.read_text())
    data["case"]["dx"] = dx
    data["integrator"]["t_end"] = t_end
    data["output"].update(every=t_end, path=str(out), checkpoint_every=0)
    data["run"] = {"threads": 1, "progress": False}
    data.update(corrector={"kind": "none"}, diffusion={"kind": "none"},
                boundary={"kind": "dummy", "layers": "auto", "clamp": True})
    if not with_probes:
        data.pop("probes")
    sim = Simulation(validate_config(data), overwrite=True)
    summary = sim.run(progress=False)
    return {"wall_seconds": summary["wall_seconds"], "steps": summary["steps"], "particles": summary["particles"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, default=0.005)
    parser.add_argument("--t-end", type=float, default=0.1)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default=str(Path(__file__).with_name("results_probe_cost.json")))
    args = parser.parse_args()
    times = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        run(True, args.dx, 0.01, Path(tmp) / "warm.nc")  # compile everything once
        for _ in range(args.repeats):
            for flag in (False, True):
                r = run(flag, args.dx, args.t_end, Path(tmp) / f"run{int(flag)}.nc")
                times[flag].append(r["wall_seconds"])
    plain, probed = statistics.median(times[False]), statistics.median(times[True])
    result = {"config": "configs/dam_break_impact.yaml", "dx": args.dx, "t_end": args.t_end,
              "steps": r["steps"], "particles": r["particles"], "probes": 5, "probe_every": "every step",
              "threads": 1, "repeats": args.repeats, "wall_plain_s": times[False], "wall_probes_s": times[True],
              "median_plain_s": plain, "median_probes_s": probed, "ratio": probed / plain}
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: result[k] for k in ("particles", "steps", "median_plain_s", "median_probes_s", "ratio")}))


if __name__ == "__main__":
    main()
