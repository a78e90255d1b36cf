"""2-D dam break with the paper's method (KGC + Shepard every 30 steps + coupled dynamic
boundary) at dx = 0.01 m, against Martin & Moyce (1952), n² = 2, and against the plain method.

Issue requirement: stable to T = t√(2g/L) = 8 (no NaN, fluid density within ±5 % of ρ0,
nothing lost, no fluid inside a wall), front within 20 % of Martin & Moyce up to T = 2.5.
The front reaches the far wall (x = 4 L) at T ≈ 3, so it is only compared up to T = 2.5;
after that only stability is checked. Config: ``configs/dam_break_paper_method.yaml``;
measured numbers: ``docs/validation.md``.

Both runs are slow (dx = 0.01 m, 25 000 particles, tens of thousands of steps): about 5 minutes
on two cores, in CI's slow step (``pytest -m slow tests/validation/test_paper_method.py``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit.analysis.metrics import front_position, particles_inside_walls, particles_over_walls
from sphkit.analysis.references import martin_moyce_front
from sphkit.config import load_config
from sphkit.engine import RunAborted, Simulation

pytestmark = [pytest.mark.slow, pytest.mark.validation]

CONFIGS = Path(__file__).parents[2] / "configs"
PAPER = CONFIGS / "dam_break_paper_method.yaml"
PLAIN = CONFIGS / "dam_break.yaml"
G, L = 9.81, 1.0
T_SCALE = math.sqrt(2 * G / L)  # T = t √(2g/L)
T_END = 8.0  # stability to T = 8
T_FRONT = 2.5  # front compared up to T = 2.5 (it hits the far wall at T ≈ 3)
DT_OUT = 0.1  # frame interval in T
T_CHECK = (1.0, 1.5, 2.0, 2.5)
FRONT_TOL = 0.20
DENSITY_TOL = 0.05
RHO0 = 1000.0
TANK_WIDTH = 4.0
TANK_HEIGHT = 3.0  # open tank: the run-up jet overtops the walls


def _run(config, tmp_path_factory, name, t_end_T, overrides=()):
    """Run ``config`` to T = ``t_end_T``; (Dataset, summary, RunAborted message or None).

    A stopped run keeps its frames, so the front can still be judged on what was written."""
    out = tmp_path_factory.mktemp(name) / f"{name}.nc"
    cfg = load_config(config, [
        *overrides, f"integrator.t_end={t_end_T / T_SCALE!r}", f"output.every={DT_OUT / T_SCALE!r}",
        f"output.path={out}",
    ])
    sim = Simulation(cfg)
    aborted = None
    try:
        summary = sim.run(progress=False, log=lambda msg: None)
    except RunAborted as exc:
        aborted, summary = str(exc), {"steps": sim.step_count, "wall_seconds": float("nan"), "t_end": sim.t}
    return sphkit.open_run(out), summary, aborted


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    return _run(PAPER, tmp_path_factory, "paper_method", T_END)


@pytest.fixture(scope="module")
def plain_run(tmp_path_factory):
    # the plain method of configs/dam_break.yaml (no corrector, no filter, dummy walls), same dx
    return _run(PLAIN, tmp_path_factory, "plain_method", T_FRONT, ["case.dx=0.01", "run.threads=2"])


def _front_errors(ds) -> dict[float, tuple[float, float, float]]:
    """{T: (Z/L, Martin & Moyce Z/L, relative error)} at the T_CHECK frames that exist."""
    T = ds.time.values * T_SCALE
    Z = front_position(ds) / L
    ref = martin_moyce_front()
    out = {}
    for Tc in T_CHECK:
        k = int(np.argmin(np.abs(T - Tc)))
        if abs(T[k] - Tc) > 1e-6:
            continue  # the run stopped before Tc
        z_ref = float(np.interp(Tc, ref[:, 0], ref[:, 1]))
        out[Tc] = (float(Z[k]), z_ref, (float(Z[k]) - z_ref) / z_ref)
    return out


def _max_height(ds) -> float:
    fl = ds.tag.values == 0
    y = np.where(ds.lost.values[:, fl].astype(bool), -np.inf, ds.position.values[:, fl, 1])
    return float(y.max())


def _fmt(e):
    return f"Z/L = {e[0]:.3f}, Martin & Moyce {e[1]:.3f}, {100 * e[2]:+.1f} %"


def test_paper_method_stable_to_T8(paper_run, validation_report):
    ds, summary, aborted = paper_run
    T = ds.time.values * T_SCALE
    rho_min = float(np.nanmin(ds.density_min.values))
    rho_max = float(np.nanmax(ds.density_max.values))
    inside = [particles_inside_walls(ds, k, TANK_WIDTH, TANK_HEIGHT) for k in range(ds.time.size)]
    over = [particles_over_walls(ds, k, TANK_WIDTH, TANK_HEIGHT) for k in range(ds.time.size)]
    report = {
        "reached T": f"{T[-1]:.3f}" + (f" (STOPPED: {aborted})" if aborted else ""),
        "steps": summary["steps"],
        "wall_s": round(summary["wall_seconds"], 1),
        "fluid density range [kg/m3]": f"{rho_min:.1f} … {rho_max:.1f} "
                                       f"({100 * (rho_min / RHO0 - 1):+.2f} % … {100 * (rho_max / RHO0 - 1):+.2f} %)",
        "max n_lost": int(ds.n_lost.max()),
        "max fluid particles inside walls": max(inside),
        "max fluid particles over the wall tops (outside the tank footprint, y >= 3 m)": max(over),
        "highest fluid particle [m]": f"{_max_height(ds):.2f} (tank walls 3 m, domain top 9 m)",
    }
    if "kgc_fallback_count" in ds:
        fb = ds.kgc_fallback_count.values
        report["KGC fallback count (max over frames)"] = f"{int(fb.max())} of {int((ds.tag.values == 0).sum())} fluid"
    validation_report(report)
    assert aborted is None, aborted
    assert abs(T[-1] - T_END) < 1e-6, f"run ended at T = {T[-1]}"
    assert np.all(np.isfinite(ds.density_min.values)) and np.all(np.isfinite(ds.density_max.values))
    assert np.all(np.isfinite(ds.position.values[:, ds.tag.values == 0, :]))
    assert (1 - DENSITY_TOL) * RHO0 <= rho_min and rho_max <= (1 + DENSITY_TOL) * RHO0, \
        f"fluid density left ±{100 * DENSITY_TOL:g} % of ρ0: {rho_min:.1f} … {rho_max:.1f} kg/m3"
    assert int(ds.n_lost.max()) == 0, f"{int(ds.n_lost.max())} fluid particles lost"
    bad = [(round(float(T[k]), 2), n) for k, n in enumerate(inside) if n]
    assert not bad, f"fluid inside a wall at (T, count) = {bad[:10]}"
    np.testing.assert_allclose(ds.total_mass.values, ds.total_mass.values[0], rtol=1e-12)


def test_paper_method_front_against_martin_moyce(paper_run, validation_report):
    ds, _, _ = paper_run
    errors = _front_errors(ds)
    validation_report({f"T={Tc}": _fmt(e) for Tc, e in errors.items()})
    missing = [Tc for Tc in T_CHECK if Tc not in errors]
    assert not missing, f"no frame at T = {missing} (the run stopped)"
    for Tc, e in errors.items():
        assert abs(e[2]) < FRONT_TOL, f"front at T = {Tc} is {100 * e[2]:+.1f} % from Martin & Moyce"


def test_paper_method_against_plain_method(paper_run, plain_run, validation_report):
    """Front of the paper's method next to the plain method (dam_break.yaml: no corrector, no
    filter, dummy walls) at dx = 0.01 m: both are reported; both must meet the 20 % requirement,
    and the two fronts must agree within 10 % of each other (the surge is driven by gravity and
    inertia; a larger method-dependent difference would point at the boundary or corrector)."""
    paper = _front_errors(paper_run[0])
    plain = _front_errors(plain_run[0])
    report = {"plain wall_s": round(plain_run[1]["wall_seconds"], 1)}
    for Tc in T_CHECK:
        a, b = paper.get(Tc), plain.get(Tc)
        report[f"T={Tc}"] = (f"paper {_fmt(a) if a else 'n/a'}; plain "
                             + (f"Z/L = {b[0]:.3f}, {100 * b[2]:+.1f} %" if b else "n/a")
                             + (f"; paper/plain − 1 = {100 * (a[0] / b[0] - 1):+.1f} %" if a and b else ""))
    validation_report(report)
    assert plain_run[2] is None, plain_run[2]
    for Tc in T_CHECK:
        assert Tc in paper and Tc in plain, f"no frame at T = {Tc}"
        assert abs(plain[Tc][2]) < FRONT_TOL, f"plain method front at T = {Tc}: {100 * plain[Tc][2]:+.1f} %"
        assert abs(paper[Tc][2]) < FRONT_TOL, f"paper method front at T = {Tc}: {100 * paper[Tc][2]:+.1f} %"
        diff = paper[Tc][0] / plain[Tc][0] - 1
        assert abs(diff) < 0.10, f"at T = {Tc} the two fronts differ by {100 * diff:+.1f} %"
