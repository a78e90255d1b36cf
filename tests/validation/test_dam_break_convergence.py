"""Convergence of the 2-D dam break (Martin & Moyce 1952, n² = 2) in dx, for the default
configuration (configs/dam_break.yaml) and the paper's method (configs/dam_break_paper_method.yaml).

Levels: the default at dx = 0.04, 0.02, 0.01 m, the paper's method at dx = 0.04, 0.02 m (its
0.01 level alone costs more than the rest together), each to T = t √(2g/a) = 3.5 with frames
every ΔT = 0.1, as configs/convergence_dam_break.yaml runs them. The front is judged on the
distance travelled, Z − Z0 (Z = x_front / a, Z0 = 1: the column's width), as
tests/validation/test_dam_break.py judges it, at the reference points with T = 1 … 2.55.

What the measurement supports (numbers, orders and the reproducing commands:
docs/validation.md, "Convergence of the dam break"):

* the front converges, but not to the experiment: every level leads Martin & Moyce, the finer
  the more; the change between successive levels shrinks. Asserted: a lead at every point, its
  RMS below the measured value plus 5 percentage points, growing with each refinement by less
  each time, the change between levels below 1.5× the measured one and, for the default, the
  change from 0.02 to 0.01 below 0.81× the change from 0.04 to 0.02: the test fails if
  refinement stops settling the front;
* the column height at the closed wall stays near the experiment: RMS below 1.5× measured.

Run single-threaded (NUMBA_NUM_THREADS=1) with ``pytest -m slow``; runtime in docs/validation.md.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import sphkit
from sphkit.analysis.case_metrics import DamBreakHeight
from sphkit.analysis.metrics import front_position
from sphkit.analysis.references import koshizuka_oka_front, martin_moyce_front
from sphkit.config import load_config
from sphkit.engine import Simulation

pytestmark = [pytest.mark.slow, pytest.mark.validation]

CONFIGS = Path(__file__).parents[2] / "configs"
METHODS = {"default": CONFIGS / "dam_break.yaml", "paper_method": CONFIGS / "dam_break_paper_method.yaml"}
LEVELS = {"default": (0.04, 0.02, 0.01), "paper_method": (0.04, 0.02)}
G, A = 9.81, 1.0  # column width a [m]
T_SCALE = math.sqrt(2 * G / A)  # T = t √(2g/a)
#: end time and frame interval [s] of configs/convergence_dam_break.yaml, the same literals so
#: these runs repeat the study's: steps land on the frames and the motion is chaotic at the
#: particle scale, so frame times a round-off apart lead to other particle positions
STUDY_SET = yaml.safe_load((CONFIGS / "convergence_dam_break.yaml").read_text())["variants"]["sets"][0]["set"]
WINDOW = (1.0, 2.55)  # reference points judged on Z − Z0
Z0 = 1.0

#: upper bounds on the RMS of (Z − Z0) / (Z_ref − Z0) − 1 against Martin & Moyce over the
#: window: measured + 5 percentage points
MM_RMS_MAX = {("default", 0.04): 0.25, ("default", 0.02): 0.33, ("default", 0.01): 0.37,
              ("paper_method", 0.04): 0.25, ("paper_method", 0.02): 0.32}
#: the same against Koshizuka & Oka
KO_RMS_MAX = {("default", 0.04): 0.19, ("default", 0.02): 0.26, ("default", 0.01): 0.31,
              ("paper_method", 0.04): 0.19, ("paper_method", 0.02): 0.26}
#: upper bounds on the RMS of η − η_ref (column height / 2a) against Martin & Moyce: 1.5× measured
HEIGHT_RMS_MAX = {("default", 0.04): 0.060, ("default", 0.02): 0.055, ("default", 0.01): 0.040,
                  ("paper_method", 0.04): 0.048, ("paper_method", 0.02): 0.047}
#: upper bounds on the RMS difference [a] of the fronts at dx = 0.04 and 0.02 over the window's
#: frames: 1.5× measured
STEP_MAX = {"default": 0.12, "paper_method": 0.11}
#: default: RMS difference 0.02 → 0.01 over that of 0.04 → 0.02; 1.5× the measured ratio would
#: exceed 1 (a change that does not shrink), so the bound is the measured ratio + 0.22, below 1
SETTLE_RATIO_MAX = 0.81


def _run(method, dx, tmp_path_factory):
    name = f"{method}_dx{dx:g}"
    out = tmp_path_factory.mktemp(name) / f"{name}.nc"
    cfg = load_config(METHODS[method], [
        f"case.dx={dx!r}", *(f"{k}={v!r}" for k, v in STUDY_SET.items()), f"output.path={out}", "run.threads=1",
    ])
    summary = Simulation(cfg).run(progress=False, log=lambda msg: None)
    ds = sphkit.open_run(out)
    T = ds.time.values * T_SCALE
    Z = front_position(ds) / A

    def travelled(ref):
        r = ref[(ref[:, 0] >= WINDOW[0]) & (ref[:, 0] <= WINDOW[1])]
        return (np.interp(r[:, 0], T, Z) - Z0) / (r[:, 1] - Z0) - 1

    height = DamBreakHeight().compute(ds, cfg).scalars["height_error_martin_moyce"].value
    return {"T": T, "Z": Z, "mm": travelled(martin_moyce_front()), "ko": travelled(koshizuka_oka_front()),
            "height": height, "steps": summary["steps"], "wall_s": summary["wall_seconds"]}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return {(m, dx): _run(m, dx, tmp_path_factory) for m, levels in LEVELS.items() for dx in levels}


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def _step(a, b):
    """RMS difference of two levels' fronts over the frames inside the window."""
    w = (a["T"] >= WINDOW[0] - 1e-9) & (a["T"] <= WINDOW[1])  # the frame at T = 1 despite round-off
    assert np.allclose(a["T"], b["T"])
    return _rms(a["Z"][w] - b["Z"][w])


def test_front_leads_martin_moyce_within_measured(runs, validation_report):
    report = {}
    for key, r in runs.items():
        report[f"{key[0]} dx={key[1]:g}"] = (
            f"Z − Z0 vs Martin & Moyce RMS {100 * _rms(r['mm']):.1f} %, min {100 * r['mm'].min():+.1f} %, "
            f"max {100 * r['mm'].max():+.1f} %; vs Koshizuka & Oka RMS {100 * _rms(r['ko']):.1f} %; "
            f"height RMS {r['height']:.4f}; {r['steps']} steps, {r['wall_s']:.1f} s")
    validation_report(report)
    for key, r in runs.items():
        assert r["mm"].min() > 0, f"{key}: the front falls behind Martin & Moyce ({r['mm'].round(3)})"
        assert _rms(r["mm"]) < MM_RMS_MAX[key], f"{key}: front lead RMS {_rms(r['mm']):.3f} ≥ {MM_RMS_MAX[key]}"
        assert _rms(r["ko"]) < KO_RMS_MAX[key], f"{key}: front vs K&O RMS {_rms(r['ko']):.3f} ≥ {KO_RMS_MAX[key]}"


def test_column_height_within_measured(runs):
    for key, r in runs.items():
        assert r["height"] < HEIGHT_RMS_MAX[key], f"{key}: height RMS {r['height']:.4f} ≥ {HEIGHT_RMS_MAX[key]}"


def test_front_settles_with_refinement(runs, validation_report):
    steps = {m: _step(runs[(m, 0.04)], runs[(m, 0.02)]) for m in LEVELS}
    fine = _step(runs[("default", 0.02)], runs[("default", 0.01)])
    validation_report({"front change 0.04 → 0.02 [a]": ", ".join(f"{m} {v:.4f}" for m, v in steps.items()),
                       "front change 0.02 → 0.01, default [a]": f"{fine:.4f} ({fine / steps['default']:.2f}×)"})
    for m, v in steps.items():
        assert v < STEP_MAX[m], f"{m}: front change 0.04 → 0.02 of {v:.4f} a ≥ {STEP_MAX[m]}"
    assert fine < SETTLE_RATIO_MAX * steps["default"], (
        f"default: front change 0.02 → 0.01 ({fine:.4f} a) is {fine / steps['default']:.2f}× that of "
        f"0.04 → 0.02 (allowed < {SETTLE_RATIO_MAX})")
    # the lead grows towards its limit: each finer level leads more, by less than the level before
    for m, levels in LEVELS.items():
        leads = [_rms(runs[(m, dx)]["mm"]) for dx in levels]
        gains = np.diff(leads)
        assert (gains > 0).all(), f"{m}: the lead no longer grows with refinement ({np.round(leads, 4)})"
        assert (gains[1:] < gains[:-1]).all(), f"{m}: the lead's growth does not shrink ({np.round(gains, 4)})"
