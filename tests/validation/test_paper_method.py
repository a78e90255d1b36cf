"""2-D dam break with the paper's method (KGC + Shepard every 30 steps + coupled dynamic
boundary) at dx = 0.01 m, against Martin & Moyce (1952), n² = 2, and against the plain method.

Requirement: stable to T = t√(2g/L) = 8 (no NaN, fluid density within ±5 % of ρ0, nothing
lost, no fluid inside a wall, the column's mass still in play), and the front against Martin &
Moyce up to T = 2.5. The front reaches the far wall (x = 4 L) at T ≈ 3, so it is only compared
up to T = 2.5; after that only stability is checked. The front is judged on the distance it
has travelled, Z − Z0 (Z = x / L, Z0 = 1 the column's width): SPH leads the experiment (its
gate is not lifted at once), so the error must be positive and below the measured lead plus 5
percentage points. Config: ``configs/dam_break_paper_method.yaml``; measured numbers:
``docs/validation.md``.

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
Z0 = 1.0  # initial front: the column's width L, in units of L
#: upper bound on the travelled-distance error (Z − Z0) / (Z_ref − Z0) − 1 of either method at
#: dx = 0.01 m: the larger measured lead of the two (paper's method +61.8, +36.2, +19.4,
#: +15.0 %) plus 5 percentage points; the lower bound is 0 (the SPH front leads the experiment)
FRONT_LEAD_MAX = {1.0: 0.67, 1.5: 0.41, 2.0: 0.24, 2.5: 0.20}
#: bound on |travelled distance of the paper's method / that of the plain method − 1|: the
#: measured difference (under 1 %) plus 5 percentage points
METHOD_TOL = 0.06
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
    # the plain method: configs/dam_break.yaml without its gradient correction and density
    # diffusion (no corrector, no filter, no diffusion, dummy walls), same dx
    return _run(PLAIN, tmp_path_factory, "plain_method", T_FRONT,
                ["case.dx=0.01", "run.threads=2", "corrector.kind=none", "diffusion.kind=none"])


def _front_errors(ds) -> dict[float, tuple[float, float, float]]:
    """{T: (Z/L, Martin & Moyce Z/L, relative error of the travelled distance Z − Z0)} at the
    T_CHECK frames that exist."""
    T = ds.time.values * T_SCALE
    Z = front_position(ds) / L
    ref = martin_moyce_front()
    out = {}
    for Tc in T_CHECK:
        k = int(np.argmin(np.abs(T - Tc)))
        if abs(T[k] - Tc) > 1e-6:
            continue  # the run stopped before Tc
        z_ref = float(np.interp(Tc, ref[:, 0], ref[:, 1]))
        out[Tc] = (float(Z[k]), z_ref, (float(Z[k]) - Z0) / (z_ref - Z0) - 1)
    return out


def _max_height(ds) -> float:
    fl = ds.tag.values == 0
    y = np.where(ds.lost.values[:, fl].astype(bool), -np.inf, ds.position.values[:, fl, 1])
    return float(y.max())


def _fmt(e):
    return f"Z/L = {e[0]:.3f}, Martin & Moyce {e[1]:.3f}, travelled Z − Z0 {100 * e[2]:+.1f} %"


def _check_lead(e, Tc, what):
    assert 0.0 < e < FRONT_LEAD_MAX[Tc], (
        f"{what} front at T = {Tc} travelled {100 * e:+.1f} % from Martin & Moyce "
        f"(allowed 0 … +{100 * FRONT_LEAD_MAX[Tc]:g} %)")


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
    # mass: the fluid in play at each frame (not lost, finite position, above the floor: in the
    # tank or over its walls) is the column's ρ0 L × 2L [kg m-1], and the run's total_mass
    # diagnostic is that sum; one particle is 5e-5 of it, the tolerance covers only summation
    # round-off (measured 3.6e-13)
    fl = ds.tag.values == 0
    pos = ds.position.values[:, fl, :]
    in_play = ~ds.lost.values[:, fl].astype(bool) & np.isfinite(pos).all(axis=-1) & (pos[..., 1] >= 0)
    mass_in_play = (in_play * ds.mass.values[fl]).sum(axis=1)
    np.testing.assert_allclose(mass_in_play, RHO0 * L * 2 * L, rtol=1e-9)
    np.testing.assert_allclose(ds.total_mass.values, mass_in_play, rtol=1e-9)


def test_paper_method_front_against_martin_moyce(paper_run, validation_report):
    ds, _, _ = paper_run
    errors = _front_errors(ds)
    validation_report({f"T={Tc}": _fmt(e) for Tc, e in errors.items()})
    missing = [Tc for Tc in T_CHECK if Tc not in errors]
    assert not missing, f"no frame at T = {missing} (the run stopped)"
    for Tc, e in errors.items():
        _check_lead(e[2], Tc, "paper's method")


def test_paper_method_against_plain_method(paper_run, plain_run, validation_report):
    """Front of the paper's method next to the plain method (dam_break.yaml with no corrector,
    no filter, no diffusion, dummy walls) at dx = 0.01 m: both are reported; both must lead Martin & Moyce within
    FRONT_LEAD_MAX, and their travelled distances must agree within METHOD_TOL (the surge is
    driven by gravity and inertia; a larger method-dependent difference would point at the
    boundary or corrector)."""
    paper = _front_errors(paper_run[0])
    plain = _front_errors(plain_run[0])
    report = {"plain wall_s": round(plain_run[1]["wall_seconds"], 1)}
    for Tc in T_CHECK:
        a, b = paper.get(Tc), plain.get(Tc)
        report[f"T={Tc}"] = (f"paper {_fmt(a) if a else 'n/a'}; plain "
                             + (f"Z/L = {b[0]:.3f}, travelled {100 * b[2]:+.1f} %" if b else "n/a")
                             + (f"; travelled paper/plain − 1 = {100 * ((a[0] - Z0) / (b[0] - Z0) - 1):+.1f} %"
                                if a and b else ""))
    validation_report(report)
    assert plain_run[2] is None, plain_run[2]
    for Tc in T_CHECK:
        assert Tc in paper and Tc in plain, f"no frame at T = {Tc}"
        _check_lead(plain[Tc][2], Tc, "plain method")
        _check_lead(paper[Tc][2], Tc, "paper's method")
        diff = (paper[Tc][0] - Z0) / (plain[Tc][0] - Z0) - 1
        assert abs(diff) < METHOD_TOL, f"at T = {Tc} the two fronts' travelled distances differ by {100 * diff:+.1f} %"
