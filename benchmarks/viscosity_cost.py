"""Quiet pressure at h = 1.3 dx: the hydrostatic tank, the cost of each kind and the
dam-break front, for the viscosity and density-diffusion kinds (docs/validation.md,
"Quiet pressure at h = 1.3 dx").

    python benchmarks/viscosity_cost.py tank [NAME ...]   # tank rows (all, or those named)
    python benchmarks/viscosity_cost.py cost              # rate-evaluation cost per kind
    python benchmarks/viscosity_cost.py front [NAME ...]  # dam-break front, dx = 0.02, to T = 3

Single thread (run.threads = 1; set NUMBA_NUM_THREADS=1 too). Each part merges its entries
into benchmarks/results_viscosity_cost.json.

Every row starts from the plain method, ``PLAIN``: the shipped config without its gradient
correction and density diffusion (corrector and diffusion ``none``), so that a row names every
kind it adds; ``lattice+fourtakas_0.05`` is the shipped default.

``tank``: configs/hydrostatic_tank.yaml with h = 1.3 dx (Wendland C2) and the row's overrides,
to t = 20 √(H/g); :func:`sphkit.analysis.metrics.hydrostatic_errors` of the last frame
(interior: > 3 dx from the surface and the walls; below surface: every particle > 3 dx below
the surface), the wall time of the run without its compilation, its steps, and the run's
equivalent ν. A run that a guard stops is recorded with the time and reason.

``cost``: one rate evaluation (neighbour build and every pass of the step's evaluation,
``Simulation.evaluate``) of the 2-D dam break at dx = 0.01 (20 000 fluid particles, h = 1.3 dx)
at its hydrostatic start with a random velocity field (N(0, 0.1 m s-1)), for each row;
medians of REPEATS timings of BATCH evaluations after a warm-up, and their ratio to the
plain method's (artificial viscosity α = 0.1, no correction, no diffusion). The rows are timed
interleaved (round-robin), so that a change in the shared machine's load hits all alike. A
row's time also depends on its simulation's own allocation (within one process, two rows
whose passes differ by one multiplication per pair have differed by 15–25 %, either way),
so every simulation is built afresh in each of ROUNDS rounds; the ratio recorded is the
median of the rounds' ratios, with their range.

``front``: the 2-D dam break (configs/dam_break.yaml, dx = 0.02) to T = t √(2g/L) = 3, plain
and with each named tank row's overrides; the front Z = x/L of
:func:`sphkit.analysis.metrics.front_position` at T = 1, 1.5, 2, 2.5, 3 and its change
from the plain method's.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results_viscosity_cost.json"
TANK = ROOT / "configs" / "hydrostatic_tank.yaml"
DAM = ROOT / "configs" / "dam_break.yaml"

#: laminar viscosity without / with the artificial viscosity (the tank config's α = 0.1
#: carries over to the laminar kind unless set)
LAM = ["viscosity.kind=laminar", "viscosity.alpha=0"]
LAM_A = ["viscosity.kind=laminar", "viscosity.alpha=0.1"]
KGC = ["corrector.kind=kgc", "corrector.apply_to=both", "corrector.min_det=0.8"]
#: the paper's method (configs/dam_break_paper_method.yaml): KGC + Shepard/30 + coupled_dynamic
PAPER = KGC + ["density_filter.kind=shepard", "density_filter.every=30", "density_filter.include_walls=true",
               "boundary.kind=coupled_dynamic", "boundary.layers=auto", "boundary.cutoff=0.5",
               "boundary.repulsive_spacing=0.5", "boundary.dummy_fields=continuity", "boundary.clamp=true"]
FO = ["diffusion.kind=fourtakas"]
LATTICE = ["corrector.kind=lattice"]
MC = ["diffusion.kind=molteni_colagrossi"]
#: the base of every row: the shipped configs without their corrector and density diffusion
PLAIN = ["corrector.kind=none", "diffusion.kind=none"]

#: name → overrides of the tank at h = 1.3 dx
TANK_ROWS = {
    "plain": [],
    "no_viscosity": ["viscosity.kind=none"],
    "molteni_colagrossi": MC,
    "fourtakas": FO,
    "laminar_1e-6": LAM + ["viscosity.nu=1e-6"],
    "laminar_1e-4": LAM + ["viscosity.nu=1e-4"],
    "laminar_1e-3": LAM + ["viscosity.nu=1e-3"],
    "laminar_3e-3": LAM + ["viscosity.nu=3e-3"],
    "laminar_1e-2": LAM + ["viscosity.nu=1e-2"],
    "laminar_1e-4+alpha": LAM_A + ["viscosity.nu=1e-4"],
    "laminar_1e-3+alpha": LAM_A + ["viscosity.nu=1e-3"],
    "fourtakas+laminar_1e-3": FO + LAM + ["viscosity.nu=1e-3"],
    "fourtakas+laminar_1e-3+alpha": FO + LAM_A + ["viscosity.nu=1e-3"],
    "kgc": KGC,
    "kgc+fourtakas": KGC + FO,
    "kgc+molteni_colagrossi": KGC + MC,
    "kgc+fourtakas+laminar_1e-3+alpha": KGC + FO + LAM_A + ["viscosity.nu=1e-3"],
    "lattice": LATTICE,
    "lattice+fourtakas": LATTICE + FO,
    "lattice+fourtakas_0.05": LATTICE + FO + ["diffusion.delta=0.05"],
    "lattice+fourtakas_0.07": LATTICE + FO + ["diffusion.delta=0.07"],
    "lattice+fourtakas_0.03": LATTICE + FO + ["diffusion.delta=0.03"],
    "lattice+fourtakas+laminar_1e-3+alpha": LATTICE + FO + LAM_A + ["viscosity.nu=1e-3"],
    "paper": PAPER,
    "paper+laminar_1e-3+alpha": PAPER + LAM_A + ["viscosity.nu=1e-3"],
    "paper+fourtakas": PAPER + FO,
    "paper+fourtakas+laminar_1e-3+alpha": PAPER + FO + LAM_A + ["viscosity.nu=1e-3"],
}

#: name → overrides of the dam break (dx = 0.01) for the cost of one evaluation
COST_ROWS = {
    "plain (artificial α = 0.1)": [],
    "no viscosity": ["viscosity.kind=none"],
    "artificial α = 0.1, c̄ local": ["viscosity.sound_speed=local"],
    "laminar ν = 1e-3": LAM + ["viscosity.nu=1e-3"],
    "laminar ν = 1e-3 + α = 0.1": LAM_A + ["viscosity.nu=1e-3"],
    "molteni_colagrossi": MC,
    "fourtakas": FO,
    "kgc": KGC,
    "kgc + fourtakas": KGC + FO,
    "lattice": LATTICE,
    "lattice + fourtakas": LATTICE + FO,
    "kgc + fourtakas + laminar ν = 1e-3 + α": KGC + FO + LAM_A + ["viscosity.nu=1e-3"],
    "paper's method": PAPER,
    "paper's method + fourtakas": PAPER + FO,
    "paper's method + fourtakas + laminar ν = 1e-3 + α": PAPER + FO + LAM_A + ["viscosity.nu=1e-3"],
}
REPEATS, BATCH, ROUNDS = 7, 20, 9


def _merge(part: str, entries: dict) -> None:
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    data.setdefault(part, {}).update(entries)
    data["machine"] = {"threads": 1, "cpu": os.uname().machine, "numba_threads": os.environ.get("NUMBA_NUM_THREADS")}
    OUT.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")


def tank(names) -> None:
    import sphkit
    from sphkit.analysis.metrics import hydrostatic_errors
    from sphkit.config import load_config
    from sphkit.engine import RunAborted, Simulation

    for name in names or TANK_ROWS:
        ov = TANK_ROWS[name]
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "tank.nc"
            cfg = load_config(TANK, [f"output.path={out}", "run.threads=1", "run.progress=false",
                                     "kernel.h_factor=1.3", *PLAIN, *ov])
            H, g, W = cfg.case.depth, cfg.case.gravity, cfg.case.tank[0]
            assert abs(cfg.integrator.t_end - 20 * math.sqrt(H / g)) < 1e-3 * cfg.integrator.t_end
            sim = Simulation(cfg)
            row = {"overrides": ov, "nu_equiv": sim.scales.nu, "h": sim.scales.h, "c0": sim.scales.c0}
            t0 = time.perf_counter()
            try:
                sim.run(progress=False)
            except RunAborted as e:
                row["aborted"] = str(e).split(". ")[0]
            row["wall_s"] = time.perf_counter() - t0
            row["steps"] = sim.step_count
            ds = sphkit.open_run(out)
            row["t"] = float(ds.time.values[-1])
            row.update(hydrostatic_errors(ds, -1, depth=H, gravity=g, tank_width=W))
            ds.close()
        print(json.dumps({name: row}), flush=True)
        _merge("tank", {name: row})


def _cost_round():
    """One round of ``cost``: every row's simulation built afresh, then REPEATS timings of
    BATCH evaluations per row, interleaved; returns row → per-evaluation times [s]."""
    from sphkit.config import load_config
    from sphkit.engine import Simulation
    from sphkit.particles import FLUID

    sims = {}
    for name, ov in COST_ROWS.items():
        cfg = load_config(DAM, ["case.dx=0.01", "run.threads=1", "output.path=unused.nc", *PLAIN, *ov])
        sim = Simulation(cfg)
        pa = sim.particles
        rng = np.random.default_rng(1)
        fl = pa.tag == FLUID
        pa.vel[:, fl] = rng.normal(0.0, 0.1, size=(2, int(fl.sum())))
        for _ in range(3):
            sim.evaluate()
        sims[name] = sim
    times = {name: [] for name in sims}
    for _ in range(REPEATS):
        for name, sim in sims.items():
            t0 = time.perf_counter()
            for _ in range(BATCH):
                sim.evaluate()
            times[name].append((time.perf_counter() - t0) / BATCH)
    return times, {name: int(sim.particles.n) for name, sim in sims.items()}


def cost() -> None:
    rounds, n = [], {}
    for _ in range(ROUNDS):
        times, n = _cost_round()
        rounds.append({name: float(np.median(ts)) for name, ts in times.items()})
    first = next(iter(COST_ROWS))
    entries = {}
    for name in COST_ROWS:
        ratios = [r[name] / r[first] for r in rounds]
        med = float(np.median([r[name] for r in rounds]))
        entries[name] = {"overrides": COST_ROWS[name], "median_ms": 1e3 * med, "ratio": float(np.median(ratios)),
                         "round_ratios": ratios, "round_ms": [1e3 * r[name] for r in rounds], "n": n[name]}
        print(f"{name:34s} {1e3 * med:8.2f} ms  {np.median(ratios):5.3f}  "
              f"({min(ratios):.3f} … {max(ratios):.3f})", flush=True)
    _merge("cost", entries)


def front(names) -> None:
    import sphkit
    from sphkit.analysis.metrics import front_position
    from sphkit.config import load_config
    from sphkit.engine import Simulation

    L, g = 1.0, 9.81
    T_end = 3.0
    t_end = T_end / math.sqrt(2 * g / L)
    T_at = np.array([1.0, 1.5, 2.0, 2.5, 3.0])
    rows = {"plain": []} | {n: TANK_ROWS[n] for n in names}
    result = {}
    for name, ov in rows.items():
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "dam.nc"
            cfg = load_config(DAM, [f"output.path={out}", "run.threads=1", "run.progress=false",
                                    f"integrator.t_end={t_end}", f"output.every={t_end / 30}", *PLAIN, *ov])
            sim = Simulation(cfg)
            t0 = time.perf_counter()
            sim.run(progress=False)
            wall = time.perf_counter() - t0
            ds = sphkit.open_run(out)
            T = ds.time.values * math.sqrt(2 * g / L)
            Z = front_position(ds) / L
            ds.close()
        result[name] = {"overrides": ov, "T": T_at.tolist(), "Z": np.interp(T_at, T, Z).tolist(),
                        "wall_s": wall, "steps": sim.step_count}
    base = np.array(result["plain"]["Z"])
    for name, row in result.items():
        row["dZ"] = (np.array(row["Z"]) - base).tolist()
        print(name, " ".join(f"T={t:g}: Z={z:.4f} ({d:+.4f})" for t, z, d in zip(row["T"], row["Z"], row["dZ"])),
              f"wall {row['wall_s']:.0f} s", flush=True)
    _merge("front", result)


if __name__ == "__main__":
    part, names = sys.argv[1], sys.argv[2:]
    {"tank": lambda: tank(names), "cost": cost, "front": lambda: front(names)}[part]()
