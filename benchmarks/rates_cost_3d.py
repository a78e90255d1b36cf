"""Where the 3-D dam break's evaluation time goes, and how many candidates the cell list gives.

In one process (``NUMBA_NUM_THREADS`` as set by the caller; 1 gives the single-thread cost):
median ms of a neighbour build, the pressure pass and the rates pass on the initial state of
``benchmarks/dam_break_3d.yaml``; per particle kind, the mean number of neighbours within the
support 2h against the candidates of the 27 cells the pass loops over (cells of 1.02 × support,
sphkit's NEIGHBOUR_SKIN); how many wall particles have a fluid particle within the support.
Then the rates pass of the same scene with a taller tank (``--tall``, default 0.6 m instead of
0.3 m: more wall particles, the same fluid and the same fluid–wall contacts), alternated, to
give the cost of a wall particle that has no fluid neighbour.

    NUMBA_NUM_THREADS=1 python benchmarks/rates_cost_3d.py
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from sphkit.config.loading import load_config
from sphkit.engine import Simulation
from sphkit.particles import FLUID

CONFIG = Path(__file__).resolve().parent / "dam_break_3d.yaml"


def median_ms(f, n: int = 21) -> float:
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return 1e3 * statistics.median(ts)


def rates(sim):
    return lambda: sim._call(*sim._rates)


def counts(sim) -> None:
    pa = sim.particles
    pos = pa.pos.T
    s = sim.scales.support_radius
    fl = pa.tag == FLUID
    keys = np.floor((pos - pos.min(0)) / (1.02 * s)).astype(int)
    cells = defaultdict(list)
    for i, k in enumerate(map(tuple, keys)):
        cells[k].append(i)
    cand, nb, nbf = (np.zeros(len(pos), int) for _ in range(3))
    offsets = [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)]
    for k, members in cells.items():
        near = np.concatenate([cells[c] for c in ((k[0] + a, k[1] + b, k[2] + e) for a, b, e in offsets)
                               if c in cells]).astype(int)
        m = np.array(members)
        inside = ((pos[m][:, None, :] - pos[near][None, :, :]) ** 2).sum(-1) < s * s
        cand[m], nb[m], nbf[m] = near.size, inside.sum(1), (inside & fl[near][None, :]).sum(1)
    for name, sel in (("fluid", fl), ("wall", ~fl)):
        print(f"{name:5s} {sel.sum():6d} particles: {nb[sel].mean():6.1f} neighbours within 2h, "
              f"{cand[sel].mean():6.1f} candidates ({nb[sel].mean() / cand[sel].mean():.1%})")
    print(f"wall particles with a fluid particle within 2h: {(nbf[~fl] > 0).sum()} of {(~fl).sum()}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--tall", type=float, default=0.6, help="tank height of the second scene [m]")
    args = ap.parse_args(argv)
    sets = ["output.path=/dev/null"]
    cfg = load_config(args.config, sets)
    sim = Simulation(cfg)
    print(f"{sim.n_total} particles ({sim.n_fluid} fluid)")
    print(f"neighbour build {median_ms(sim.neighbours):.2f} ms, pressure pass {median_ms(sim.update_pressure):.2f} ms, "
          f"rates pass {median_ms(rates(sim)):.2f} ms, whole evaluation {median_ms(sim.evaluate):.2f} ms")
    counts(sim)
    Lx, Ly, _ = cfg.case.tank
    tall = Simulation(load_config(args.config, [*sets, f"case.tank=[{Lx}, {Ly}, {args.tall}]"]))
    base_ms, tall_ms = [], []
    for _ in range(3):
        base_ms.append(median_ms(rates(sim)))
        tall_ms.append(median_ms(rates(tall)))
    extra = tall.n_total - sim.n_total
    d = statistics.median(tall_ms) - statistics.median(base_ms)
    print(f"rates pass: {statistics.median(base_ms):.2f} ms ({sim.n_total} particles) against "
          f"{statistics.median(tall_ms):.2f} ms with a {args.tall:g} m tank ({tall.n_total}): "
          f"{1e3 * d / extra:.3f} µs per extra wall particle without fluid neighbours")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
