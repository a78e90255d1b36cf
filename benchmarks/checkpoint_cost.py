"""Cost of checkpoints against frame writes and steps, measured side by side in one process.

    NUMBA_NUM_THREADS=1 python benchmarks/checkpoint_cost.py [--out benchmarks/results_checkpoint.json]

For the shipped dam break at dx = 0.02 and 0.01: the median wall time of a frame write
(netCDF append + sync), of a checkpoint (``sphkit.io.checkpoint``, atomic write, no fsync)
and of one predictor–corrector step, alternated 15 times; and the checkpoint's share of a run
that writes a frame and a checkpoint every ``output.every`` (the config's 0.02 s).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from sphkit.config import load_config
from sphkit.engine import Simulation
from sphkit.io.checkpoint import checkpoint_path
from sphkit.io.frames import RunOutput

ROOT = Path(__file__).resolve().parents[1]


def measure(dx: float, tmp: str, repeats: int = 15) -> dict:
    cfg = load_config(ROOT / "configs" / "dam_break.yaml", [f"case.dx={dx}", "run.progress=false",
                                                            "corrector.kind=none", "diffusion.kind=none"])
    sim = Simulation(cfg, f"{tmp}/cost_{dx}.nc", overwrite=True)
    sim.output = RunOutput(sim, overwrite=True)
    frame, ckpt, step = [], [], []
    dt = sim.scales.dt0
    for k in range(repeats):
        t0 = time.perf_counter()
        sim.write_frame(dt)
        frame.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        sim.write_checkpoint(k + 1, 1.0, dt)
        ckpt.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        sim.integrator.step(sim, dt)
        step.append(time.perf_counter() - t0)
    sim.output.close()
    steps_per_frame = cfg.output.every / dt  # at most: Δt shrinks as the flow speeds up
    f, c, s = (statistics.median(x) for x in (frame, ckpt, step))
    return {"dx": dx, "particles": sim.n_total, "frame_ms": f * 1e3, "checkpoint_ms": c * 1e3, "step_ms": s * 1e3,
            "checkpoint_MB": os.path.getsize(checkpoint_path(sim.output_path)) / 1e6,
            "checkpoint_per_frame_write": c / f,
            "checkpoint_share_of_run": c / (steps_per_frame * s + f + c)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the results as JSON")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(dx, tmp) for dx in (0.02, 0.01)]
    for r in rows:
        print(f"dx {r['dx']}: {r['particles']} particles; frame {r['frame_ms']:.1f} ms, checkpoint "
              f"{r['checkpoint_ms']:.1f} ms ({r['checkpoint_MB']:.2f} MB, {r['checkpoint_per_frame_write']:.2f}× a frame), "
              f"step {r['step_ms']:.2f} ms; checkpoint share of a run {100 * r['checkpoint_share_of_run']:.1f} %")
    if args.out:
        Path(args.out).write_text(json.dumps({"date": time.strftime("%Y-%m-%d"), "threads": os.environ.get(
            "NUMBA_NUM_THREADS"), "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
