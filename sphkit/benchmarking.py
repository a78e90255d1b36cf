"""Helpers for the scripts in ``benchmarks/``: where the time of a step goes."""

from __future__ import annotations

import statistics
import time


def _median_time(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def stage_breakdown(sim, repeats: int = 20) -> dict:
    """Median seconds per call of each stage of one rate evaluation and of the step's updates.

    Stages: neighbour build (cell keys, counting sort, reorder), the pressure pass, each
    pre/post pass, the rates pass, the fluid statistics (dt and guards), the integrator's own
    updates (a step less its passes and neighbour builds) and one output frame.
    """
    out = {}
    out["neighbours"] = _median_time(sim.neighbours, repeats)
    out["pressure_pass"] = _median_time(sim.update_pressure, repeats)
    for func, names in sim._pre:
        out[func.__name__] = _median_time(lambda f=func, a=names: sim._call(f, a), repeats)
    out["rates_pass"] = _median_time(lambda: sim._call(*sim._rates), repeats)
    for func, names in sim._post:
        out[func.__name__] = _median_time(lambda f=func, a=names: sim._call(f, a), repeats)
    out["stats"] = _median_time(sim.stats, repeats)
    integ = sim.integrator
    dt = 1e-12
    # one evaluation without its neighbour build: the integrators may keep the cell list
    # between the evaluations of a step (Simulation.evaluate(moved=...)), so the builds a step
    # actually does are counted
    t_eval = out["pressure_pass"] + out["rates_pass"] + sum(
        v for k, v in out.items() if k not in ("neighbours", "pressure_pass", "rates_pass", "stats"))
    builds = sim.neighbour_builds
    t_step = _median_time(lambda: integ.step(sim, dt), repeats)
    per_step = (sim.neighbour_builds - builds) / (repeats + 1)
    out["neighbour_builds_per_step"] = per_step
    out["integrator_updates"] = max(
        t_step - integ.evaluations_per_step * t_eval - per_step * out["neighbours"], 0.0)
    out["step_total"] = t_step
    out["output_frame"] = _output_frame_time(sim, max(3, repeats // 4))
    out["particles"] = sim.n_total
    return out


def _output_frame_time(sim, repeats: int) -> float:
    """Median seconds to write one output frame (pressure, statistics, reordering to id
    order, netCDF append and sync) to the run's output path, which is overwritten."""
    from sphkit.io.frames import RunOutput

    sim.output = RunOutput(sim, overwrite=True)
    try:
        return _median_time(lambda: sim.write_frame(0.0), repeats)
    finally:
        sim.output.close()
        sim.output = None
