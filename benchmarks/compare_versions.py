"""Two versions of sphkit side by side on ``bench_dam_break.py``, alternating run by run.

Each round runs ``benchmarks/bench_dam_break.py`` of both source trees (each with its own
numba cache and ``PYTHONPATH``, in that tree) beside the C step, A first in even rounds and
B first in odd ones, and records sphkit's particle force-evaluations/s and the ratio
sphkit/C of each run; the C step, rebuilt and run in the same process, measures how fast the
machine was at that moment. Medians over rounds.

    python benchmarks/compare_versions.py --a /tmp/oldtree --b . --c-step PATH/wcsph2d.c \\
        --sizes 140,280 --threads 2 --rounds 3 --json out/versions.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def run_bench(tree: Path, args, cache: Path) -> list[dict]:
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        out = Path(f.name)
    env = {**os.environ, "PYTHONPATH": str(tree), "SPHKIT_CACHE_DIR": str(cache)}
    cmd = [sys.executable, str(tree / "benchmarks" / "bench_dam_break.py"), "--sizes", args.sizes,
           "--threads", args.threads, "--repeats", "1", "--seconds", str(args.seconds),
           "--c-step", str(args.c_step), "--json", str(out)]
    subprocess.run(cmd, cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
    return json.loads(out.read_text())


def _rows(data):
    """"1/dx=…, threads=…" → {"sphkit": M fe/s, "c": M fe/s} from a bench_dam_break JSON file."""
    return {f"1/dx={r['inv_dx']} ({r['particles']} particles), threads={r['threads']}":
            {"sphkit": r["sphkit_Mfe_s"], "c": r["c_Mfe_s"]} for r in data["rows"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", type=Path, required=True, help="source tree A (e.g. the code before a change)")
    ap.add_argument("--b", type=Path, required=True, help="source tree B")
    ap.add_argument("--c-step", type=Path, required=True)
    ap.add_argument("--sizes", default="140,280")
    ap.add_argument("--threads", default="2")
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    trees = {"A": args.a.resolve(), "B": args.b.resolve()}
    caches = {k: Path(tempfile.mkdtemp(prefix=f"sphkit-cache-{k}-")) for k in trees}
    raw = {k: [] for k in trees}
    for r in range(args.rounds + 1):  # round 0 fills the caches, untimed
        order = ["A", "B"] if r % 2 == 0 else ["B", "A"]
        for k in order:
            data = run_bench(trees[k], args, caches[k])
            if r > 0:
                raw[k].append(data)
                print(f"round {r} {k}: {json.dumps(_rows(data))}", flush=True)
    summary = {}
    for k in trees:
        per = {}
        for data in raw[k]:
            for key, codes in _rows(data).items():
                per.setdefault(key, []).append(codes)
        summary[k] = {key: {"sphkit_Mfe_s": statistics.median(c["sphkit"] for c in v),
                            "c_Mfe_s": statistics.median(c["c"] for c in v),
                            "sphkit_over_c": statistics.median(c["sphkit"] / c["c"] for c in v),
                            "sphkit_over_c_runs": [round(c["sphkit"] / c["c"], 3) for c in v]}
                      for key, v in per.items()}
    print(json.dumps({"trees": {k: str(v) for k, v in trees.items()}, "summary": summary}, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"trees": {k: str(v) for k, v in trees.items()}, "summary": summary,
                                         "raw": raw}, indent=1, default=str))


if __name__ == "__main__":
    main()
