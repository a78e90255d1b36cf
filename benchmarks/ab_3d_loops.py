"""The 3-D rates-pass loop changes, each switched off again, in one process.

Builds one Simulation per variant of the generated source, from one config, and steps them
alternately in chunks of 50 steps (the order reverses every chunk), so that every variant
runs at the same physical state and in the same machine phase; prints the median ms per step
and the median per-chunk ratio to the first variant, and checks that all variants end with
bit-identical positions (the changes reorder work, not arithmetic).

Variants, as transforms of the source :func:`sphkit.physics.wcsph.generate` writes:
``new`` (as generated), ``plain`` (one contiguous ``prange`` instead of the spread blocks),
``noskip`` (wall rows without fluid not skipped), ``old`` (both).

    NUMBA_NUM_THREADS=2 python benchmarks/ab_3d_loops.py --threads 2 --chunks 16 old plain noskip new
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
import time
from pathlib import Path

import numpy as np

import sphkit.physics.wcsph as wcsph
from sphkit.config.loading import load_config
from sphkit.engine import Simulation

CONFIG = Path(__file__).resolve().parent / "dam_break_3d.yaml"
SPREAD_LOOP = re.compile(r"    bsz = .*\n    nblk = .*\n    stride = .*\n    while gcd.*\n        stride \+= 1\n"
                         r"    for slot in prange\(nblk\):\n        blk = .*\n        for i in range\(.*\):\n")
ROW_SKIP = "if fluid_start[jb + 1] - fluid_start[ja] > 0:"


def plain(src: str) -> str:
    """The spread-block loops back to ``for i in prange(n):`` with their bodies dedented."""
    while (m := SPREAD_LOOP.search(src)) is not None:
        lines = src[m.end():].split("\n")
        k = 0
        while k < len(lines) and (lines[k].startswith(" " * 12) or (not lines[k].strip() and k + 1 < len(lines)
                                                                    and lines[k + 1].startswith(" " * 12))):
            lines[k] = lines[k][4:]
            k += 1
        src = src[:m.start()] + "    for i in prange(n):\n" + "\n".join(lines)
    return src


VARIANTS = {"new": lambda s: s, "plain": plain,
            "noskip": lambda s: s.replace(ROW_SKIP, "if True:"),
            "old": lambda s: plain(s).replace(ROW_SKIP, "if True:")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("variants", nargs="+", choices=sorted(VARIANTS))
    ap.add_argument("--config", default=str(CONFIG))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--chunks", type=int, default=16)
    ap.add_argument("--chunk-steps", type=int, default=50)
    args = ap.parse_args(argv)
    generate = wcsph.generate
    sims = {}
    try:
        for v in args.variants:
            wcsph.generate = lambda *a, _v=v, **k: dataclasses.replace(ps := generate(*a, **k),
                                                                       source=VARIANTS[_v](ps.source))
            cfg = load_config(Path(args.config), overrides=[f"run.threads={args.threads}", f"output.path=/tmp/ab_{v}.nc"])
            sims[v] = Simulation(cfg)
    finally:
        wcsph.generate = generate
    ms = {v: [] for v in sims}
    stats = {v: sim.stats() for v, sim in sims.items()}
    for c in range(args.chunks):
        for v in (args.variants if c % 2 == 0 else args.variants[::-1]):
            sim, s = sims[v], sims[v].scales
            t0 = time.perf_counter()
            for _ in range(args.chunk_steps):
                dt = sim.integrator.time_step(s.h, s.c0, stats[v].vmax, stats[v].amax, s.nu)
                sim.integrator.step(sim, dt)
                sim.t += dt
                sim.step_count += 1
                stats[v] = sim.stats()
            ms[v].append(1e3 * (time.perf_counter() - t0) / args.chunk_steps)
    base = args.variants[0]
    print(f"{args.config}: {sims[base].n_total} particles, {args.threads} thread(s), "
          f"{args.chunks} × {args.chunk_steps} steps each")
    for v in args.variants:
        ratio = statistics.median(a / b for a, b in zip(ms[v], ms[base]))
        print(f"  {v:7s} {statistics.median(ms[v]):7.3f} ms/step   per-chunk ratio to {base}: {ratio:.3f}")
    same = all(np.array_equal(sims[v].particles.in_id_order("pos"), sims[base].particles.in_id_order("pos"))
               for v in sims)
    print("  positions bit-identical across variants:", same)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
