"""Wall time of the two mould-filling showcase runs at the paper's resolution, on this machine.

Runs ``sphkit run configs/annular_cavity.yaml`` (dx = 0.75 mm, until 99 % full) and
``sphkit run configs/die_cavity.yaml`` (dx = 1 mm, to 53.64 ms), each with ``run.threads``
from the config (2), one after the other, ``--repeats`` times alternated, and records the
stepping-loop wall time, steps, particles and force-evaluations/s of each run, with the
machine's load average before and after, in a JSON file:

    python benchmarks/mould_filling.py --json benchmarks/results_mould_filling.json

Target: the full annular fill in under 3 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = {"annular_cavity": ROOT / "configs" / "annular_cavity.yaml", "die_cavity": ROOT / "configs" / "die_cavity.yaml"}


def run_case(config: Path, out: Path) -> dict:
    proc = subprocess.run([sys.executable, "-m", "sphkit.cli", "run", str(config), "--json", "--no-progress",
                           "--set", f"output.path={out}"], capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise RuntimeError(f"{config.name}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    results = {name: [] for name in CASES}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for name, cfg in CASES.items():
                s = run_case(cfg, Path(tmp) / f"{name}.nc")
                row = {k: s[k] for k in ("wall_seconds", "steps", "particles", "fluid_particles", "t_end",
                                         "force_evaluations_per_second", "until")}
                row["load_after"] = os.getloadavg()[0]
                results[name].append(row)
                print(f"repeat {r + 1}: {name}: {s['wall_seconds']:.1f} s stepping, {s['steps']} steps, "
                      f"{s['fluid_particles']} fluid / {s['particles']} particles, "
                      f"{s['force_evaluations_per_second'] / 1e6:.2f} M fe/s, load {row['load_after']:.2f}")
    summary = {name: {"median_wall_seconds": statistics.median(r["wall_seconds"] for r in rows), "runs": rows}
               for name, rows in results.items()}
    summary["machine"] = {"nproc": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                          "load_before": load_before, "load_after": os.getloadavg()}
    target = summary["annular_cavity"]["median_wall_seconds"] < 180.0
    print(f"annular fill at dx = 0.75 mm: {summary['annular_cavity']['median_wall_seconds']:.1f} s "
          f"(target < 180 s on 2 cores: {'met' if target else 'NOT met'})")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
