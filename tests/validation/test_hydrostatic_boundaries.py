"""Hydrostatic tank at t = 20 √(H/g) for every boundary model × gradient corrector
(Adami, Hu & Adams 2012, J. Comput. Phys. 231:7057, §6; ``docs/physics.md`` §8 and §11).

Still water of depth H = 0.5 m in a 1 m wide tank (``configs/hydrostatic_tank.yaml`` with
Wendland C2 at h = 2 dx and no density diffusion, so that the wall model and the corrector are
the only differences: dx = 0.02 m, Tait γ = 7, c0 = 10 √(gH), α = 0.1, predictor–corrector) starts
from the hydrostatic state and runs to t = 20 √(H/g) = 4.515 s. Reported for each run, against
p = ρ0 g (H − y) in units of ρ0 g H: L1 and L∞ over the *interior* (fluid particles more than
3 dx from the free surface and from the walls) and L∞ over every fluid particle more than 3 dx
below the surface (the rows next to the walls included), the maximum speed and the drift of
the free surface (``sphkit.analysis.metrics.hydrostatic_errors``).

Asserted: ``dummy`` with ``adami`` pressure and ``coupled_dynamic``
(both dummy-field modes) keep L∞ interior < 3 %, with and without KGC; every run is stable
(no guard stop, no particle lost). The other models are reported only. To fit the file in
about 6 minutes on 2 cores, the KGC column is run for the asserted models and plain dummy
walls only (``KGC_MODELS``), and the runs go to ``WORKERS`` single-threaded subprocesses at a
time (``run.threads = 1``; default 2, env ``SPHKIT_TEST_WORKERS``): one numba process per core
keeps both cores busy without the barrier stalls of a 2-thread ``prange`` on a shared machine.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

CONFIG = Path(__file__).parents[2] / "configs" / "hydrostatic_tank.yaml"

MODELS = {
    "dummy_continuity": "{kind: dummy, pressure: continuity}",
    "dummy_adami": "{kind: dummy, pressure: adami}",
    "repulsive": "{kind: repulsive}",
    "coupled_dynamic_continuity": "{kind: coupled_dynamic, dummy_fields: continuity}",
    "coupled_dynamic_interpolate": "{kind: coupled_dynamic, dummy_fields: interpolate}",
}
#: models held to a 3 % interior L∞ bound
ASSERTED = ("dummy_adami", "coupled_dynamic_continuity", "coupled_dynamic_interpolate")
#: models also run with KGC
KGC_MODELS = ("dummy_continuity", *ASSERTED)
CASES = [(m, c) for m in MODELS for c in ("none", "kgc") if c == "none" or m in KGC_MODELS]
LINF_INTERIOR_MAX = 0.03

WORKERS = max(1, int(os.environ.get("SPHKIT_TEST_WORKERS", min(2, os.cpu_count() or 1))))
#: relative cost of a run (single-threaded), to start the longest first
_COST = {"repulsive": 0.8, "dummy_continuity": 1.0, "dummy_adami": 1.2,
         "coupled_dynamic_continuity": 1.6, "coupled_dynamic_interpolate": 1.8}


def run_tank(model: str, corrector: str, out) -> dict:
    """One tank run to t = 20 √(H/g), single-threaded; the figures of its last frame."""
    import sphkit
    from sphkit.analysis.metrics import hydrostatic_errors, particles_inside_walls
    from sphkit.config import load_config
    from sphkit.engine import RunAborted, Simulation

    cfg = load_config(CONFIG, [
        f"boundary={MODELS[model]}", f"corrector.kind={corrector}", f"output.path={out}",
        "kernel.h_factor=2.0", "diffusion.kind=none",
        "run.threads=1", "run.progress=false",
    ])
    H, g, W = cfg.case.depth, cfg.case.gravity, cfg.case.tank[0]
    t_end = 20 * math.sqrt(H / g)
    assert abs(cfg.integrator.t_end - t_end) < 1e-3 * t_end
    # only the initial and the final frame: the metrics need no more
    cfg = cfg.model_copy(update={"output": cfg.output.model_copy(update={"every": cfg.integrator.t_end})})
    t0 = time.perf_counter()
    stopped, steps = None, None
    try:
        summary = Simulation(cfg).run(progress=False, log=lambda msg: None)
        steps = summary["steps"]
    except RunAborted as exc:
        stopped = str(exc)
    wall = time.perf_counter() - t0
    ds = sphkit.open_run(out)
    e = hydrostatic_errors(ds, -1, depth=H, gravity=g, tank_width=W)
    return e | {
        "t": float(ds.time.values[-1]), "stopped": stopped, "steps": steps, "wall_s": wall,
        "n_lost": int(ds.n_lost.values.max()), "inside_walls": particles_inside_walls(ds, -1, W),
    }


_CHILD = (
    "import importlib.util, json, sys\n"
    "spec = importlib.util.spec_from_file_location('hydrostatic_boundaries_child', sys.argv[1])\n"
    "mod = importlib.util.module_from_spec(spec)\n"
    "spec.loader.exec_module(mod)\n"
    "print(json.dumps(mod.run_tank(*sys.argv[2:5])))\n"
)


def _run_in_subprocess(model: str, corrector: str, out: Path) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", _CHILD, __file__, model, corrector, str(out)],
                          env=env, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"tank run {model}/{corrector} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def tank_runs(request, tmp_path_factory):
    """Start every selected tank run of this module at once (``WORKERS`` at a time, the most
    expensive first); maps (model, corrector) to a future of its figures."""
    selected = []
    for item in request.session.items:
        params = getattr(getattr(item, "callspec", None), "params", {})
        if item.module is request.module and "model" in params:
            selected.append((params["model"], params["corrector"]))
    selected.sort(key=lambda mc: _COST[mc[0]] * (1.5 if mc[1] == "kgc" else 1.0), reverse=True)
    base = tmp_path_factory.mktemp("hydrostatic_boundaries")
    pool = ThreadPoolExecutor(max_workers=WORKERS)
    futures = {mc: pool.submit(_run_in_subprocess, *mc, base / f"{mc[0]}-{mc[1]}.nc") for mc in selected}
    yield futures
    pool.shutdown(wait=True, cancel_futures=True)


@pytest.mark.slow
@pytest.mark.validation
@pytest.mark.parametrize(("model", "corrector"), CASES, ids=[f"{m}-{c}" for m, c in CASES])
def test_hydrostatic_boundary(model, corrector, tank_runs, validation_report):
    r = tank_runs[(model, corrector)].result()
    validation_report({
        "boundary": MODELS[model], "corrector": corrector,
        "stopped": r["stopped"] or f"no (t = {r['t']:.4g} s, {r['steps']} steps)",
        "L1 / Linf interior": f"{100 * r['L1_interior']:.2f} % / {100 * r['Linf_interior']:.2f} %",
        "Linf below surface": f"{100 * r['Linf_below_surface']:.2f} %",
        "max speed [m/s]": f"{r['max_speed']:.3g}",
        "surface drift [m]": f"{r['surface_drift']:+.2e}",
        "fluid inside walls / lost": f"{r['inside_walls']} / {r['n_lost']}",
        "wall time [s]": f"{r['wall_s']:.1f} (1 thread, {WORKERS} runs at a time)",
    })
    assert r["stopped"] is None, r["stopped"]
    assert r["n_lost"] == 0
    if model in ASSERTED:
        assert r["Linf_interior"] < LINF_INTERIOR_MAX, (
            f"{model} with corrector {corrector}: interior L∞ {100 * r['Linf_interior']:.2f} % "
            f"≥ {100 * LINF_INTERIOR_MAX:g} %")


@pytest.mark.slow
@pytest.mark.validation
def test_hydrostatic_boundary_table(tank_runs, validation_report):
    """The table of every selected run (printed with ``-s`` and in the validation summary)."""
    if not tank_runs:
        pytest.skip("no tank run selected")
    head = (f"{'boundary':<28} {'corr':<5} {'L1 int':>7} {'Linf int':>8} {'Linf below':>10} "
            f"{'max |v|':>9} {'drift':>9} {'wall':>6}  stopped")
    rows = [head]
    for model, corr in CASES:
        if (model, corr) not in tank_runs:
            continue
        try:
            r = tank_runs[(model, corr)].result()
        except Exception as exc:  # reported by its own test
            rows.append(f"{model:<28} {corr:<5} failed: {str(exc).splitlines()[0]}")
            continue
        rows.append(
            f"{model:<28} {corr:<5} {100 * r['L1_interior']:6.2f}% {100 * r['Linf_interior']:7.2f}% "
            f"{100 * r['Linf_below_surface']:9.2f}% {r['max_speed']:9.2e} {r['surface_drift']:+9.1e} "
            f"{r['wall_s']:5.0f}s  {'yes' if r['stopped'] else 'no'}")
    print("\n" + "\n".join(rows))
    validation_report({f"row {k:02d}": row for k, row in enumerate(rows)})
