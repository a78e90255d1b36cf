"""Hard-case stability suite: each case runs to its end time and must not blow up.

Criteria for every case (numbers and reproduction commands: ``docs/stability.md``):

* the run reaches its end time (or its ``run.until``) without a guard stop and without an
  exception; no non-finite position, velocity or density (the engine's guard checks every
  step, the monitor below records the count);
* the fluid density stays inside a band around ρ0, checked after **every step** (not only at the
  frames): the band is the measured range of docs/stability.md with a margin, much tighter than
  the run's guard (``run.guard.density_tolerance`` = 0.5);
* no fluid particle is lost except fluid that physically left an open tank over its walls:
  every lost particle must have been above the wall tops when it left
  (``analysis.metrics.particles_over_walls`` counts the fluid above the wall tops outside the
  tank's footprint), and no fluid is inside a wall at any frame;
* a cavity fill has no penetration of the wall material.

Markers: ``slow`` for the cases that take up to ~3 min on 2 cores and are not already run in the
slow step by another test; ``long`` (plus ``slow``) for the rest, run by hand
(``python -m pytest -m long tests/validation/test_stability.py -rA``). Cases whose run at the
same settings is already in the slow step are ``long`` here and name the slow test that covers
them:

* the paper's method at dx = 0.01 to T = 8: ``test_paper_method.py::test_paper_method_stable_to_T8``;
* the 3-D dam break: ``test_3d.py::test_dam_break_3d_density_and_containment``;
* the annular and the die cavity at the paper's resolution:
  ``test_annular_cavity.py::test_annular_cavity_paper_resolution[coupled_dynamic]`` and
  ``test_die_cavity.py::test_die_cavity_paper_resolution[coupled_dynamic]``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit.analysis.metrics import particles_inside_walls, particles_over_walls
from sphkit.config import load_config
from sphkit.engine import RunAborted, Simulation
from sphkit.particles import FLUID, LOST
from sphkit.plugins import hookimpl, make_plugin_manager

pytestmark = [pytest.mark.validation]

CONFIGS = Path(__file__).parents[2] / "configs"
G = 9.81
#: dam break: t_end = T / √(2g/L), L = 1 m (the column width of configs/dam_break.yaml)
T_DAM = 8.0
DAM_T_END = T_DAM / math.sqrt(2 * G / 1.0)
DAM_EVERY = 0.1 / math.sqrt(2 * G / 1.0)
#: hydrostatic tank: t_end = 40 √(H/g), H = 0.5 m (configs/hydrostatic_tank.yaml)
TANK_T_END = 40 * math.sqrt(0.5 / G)
TANK_EVERY = math.sqrt(0.5 / G)


class StepMonitor:
    """Fluid density extremes and non-finite values after every step (``sphkit_step_done``)."""

    def __init__(self):
        self.rho_min, self.rho_max = math.inf, -math.inf
        self.t_min = self.t_max = None
        self.n_bad = 0

    @hookimpl
    def sphkit_step_done(self, run, step, time, dt):
        pa = run.particles
        fl = pa.tag == FLUID
        if not fl.any():
            return
        rho = pa.rho[fl]
        bad = int(np.count_nonzero(~np.isfinite(rho)) + np.count_nonzero(~np.isfinite(pa.pos[:, fl]))
                  + np.count_nonzero(~np.isfinite(pa.vel[:, fl])))
        self.n_bad = max(self.n_bad, bad)
        lo, hi = float(np.nanmin(rho)), float(np.nanmax(rho))
        if lo < self.rho_min:
            self.rho_min, self.t_min = lo, time
        if hi > self.rho_max:
            self.rho_max, self.t_max = hi, time


def run_case(config, overrides, out: Path):
    """Run ``config`` with ``overrides``; (config, Dataset, summary, monitor, guard message or None)."""
    cfg = load_config(config, [*overrides, f"output.path={out}", "run.progress=false"])
    monitor = StepMonitor()
    sim = Simulation(cfg, plugin_manager=make_plugin_manager(extra_plugins=[monitor]))
    aborted = None
    wall0 = time.perf_counter()
    try:
        summary = sim.run(progress=False, log=lambda msg: None)
    except RunAborted as exc:
        aborted = str(exc)
        summary = {"steps": sim.step_count, "t_end": sim.t, "stopped": aborted}
    summary = dict(summary, wall_total=time.perf_counter() - wall0, particles=sim.n_total)
    return cfg, sphkit.open_run(out), summary, monitor, aborted


def _lost_not_overtopped(ds, tank) -> list[int]:
    """Fluid ids that are lost at the last frame without having left over the wall tops: at the
    frame it was first flagged lost (frozen where it left the domain) the particle must be at or
    above the wall top (the last spatial axis ≥ tank height)."""
    fl = ds.tag.values == FLUID
    lost = ds.lost.values[:, fl].astype(bool)
    pos = ds.position.values[:, fl, :]
    out = []
    for i in np.where(lost[-1])[0]:
        k = int(np.argmax(lost[:, i]))
        if not pos[k, i, -1] >= tank[-1]:
            out.append(int(i))
    return out


def _over_walls_3d(ds, frame, tank) -> int:
    fl = ds.tag.values == FLUID
    p = ds.position.values[frame][fl]
    W, B, H = tank
    beside = (p[:, 0] < 0) | (p[:, 0] > W) | (p[:, 1] < 0) | (p[:, 1] > B)
    return int(np.sum(beside & (p[:, 2] >= H)))


def _inside_box_walls_3d(ds, frame, tank) -> int:
    fl = ds.tag.values == FLUID
    lost = ds.lost.values[frame][fl].astype(bool)
    p = ds.position.values[frame][fl][~lost]
    W, B, H = tank
    beside = (p[:, 0] < 0) | (p[:, 0] > W) | (p[:, 1] < 0) | (p[:, 1] > B)
    return int(np.sum((p[:, 2] < 0) | (beside & (p[:, 2] < H))))


def check_stable(cfg, ds, summary, monitor, aborted, band, report, t_end=None):
    """The common criteria; ``band`` = (lo, hi) for ρ/ρ0 − 1 after every step. Returns the
    figures reported."""
    rho0 = cfg.eos.rho0
    state = ds.state.values
    fl = ((state == FLUID) | (state == LOST)).any(axis=0)  # ever fluid (a cavity's come from its inlet)
    nt = ds.time.size
    figures = {
        "reached t [s]": f"{float(ds.time.values[-1]):.6g}" + (f" (STOPPED: {aborted})" if aborted else ""),
        "steps": summary["steps"],
        "wall_s (incl. frames)": round(summary["wall_total"], 1),
        "particles (allocated)": summary["particles"],
        "fluid density per step [kg/m3]": f"{monitor.rho_min:.1f} … {monitor.rho_max:.1f} "
                                          f"({100 * (monitor.rho_min / rho0 - 1):+.2f} % at t = {monitor.t_min:.4g} s, "
                                          f"{100 * (monitor.rho_max / rho0 - 1):+.2f} % at t = {monitor.t_max:.4g} s)",
        "max n_lost": int(ds.n_lost.values.max()),
    }
    tank = getattr(cfg.case, "tank", None) if cfg.case.kind != "scene" else None
    over = inside = None
    if tank is not None:
        if len(tank) == 2:
            over = [particles_over_walls(ds, k, tank[0], tank[1]) for k in range(nt)]
            inside = [particles_inside_walls(ds, k, tank[0], tank[1]) for k in range(nt)]
        else:
            over = [_over_walls_3d(ds, k, tank) for k in range(nt)]
            inside = [_inside_box_walls_3d(ds, k, tank) for k in range(nt)]
        figures["max fluid over the wall tops"] = max(over)
        figures["max fluid inside walls"] = max(inside)
    pen = [v for v in ds.data_vars if v.startswith("penetration_")]
    for v in pen:
        figures[f"max {v}"] = int(ds[v].values.max())
    report(figures)

    assert aborted is None, aborted
    if t_end is not None:
        assert abs(float(ds.time.values[-1]) - t_end) <= 1e-9 * t_end, f"run ended at t = {float(ds.time.values[-1])}"
    assert monitor.n_bad == 0, f"{monitor.n_bad} non-finite fluid values"
    assert np.all(np.isfinite(ds.position.values[:, fl, :])) and np.all(np.isfinite(ds.density.values[:, fl]))
    lo, hi = monitor.rho_min / rho0 - 1, monitor.rho_max / rho0 - 1
    assert band[0] <= lo and hi <= band[1], \
        f"fluid density left [{100 * band[0]:+g} %, {100 * band[1]:+g} %] of ρ0: {100 * lo:+.2f} % … {100 * hi:+.2f} %"
    n_lost = int(ds.n_lost.values.max())
    if tank is not None:
        assert max(inside) == 0, f"fluid inside a wall: max {max(inside)} particles"
        bad = _lost_not_overtopped(ds, tank)
        assert not bad, f"{len(bad)} lost fluid particles had not overtopped the walls (ids {bad[:10]})"
    else:
        assert n_lost == 0, f"{n_lost} fluid particles lost"
    for v in pen:
        assert int(ds[v].values.max()) == 0, f"{v}: fluid in the wall material"
    return figures


# ------------------------------------------------------------------------------- dam break
#: Density bands (ρ/ρ0 − 1, checked after every step): the measured per-step extremes of
#: docs/stability.md (single-threaded, 2026-12-19) widened by about 1.5×, rounded out; the
#: guard's own band is ±0.5. Per-step extremes are single particles at an impact, which move
#: with any small change of the method or the scene, hence the margin.
DAM_CASES = {
    # name: (config, overrides, density band, marks); measured per step:
    # default dx 0.01: −6.89 / +7.10 % (at the far-wall impact, T ≈ 3.0); 220–390 s on 1 thread
    "default_dx0.01": ("dam_break.yaml", ["case.dx=0.01"], (-0.11, 0.11), [pytest.mark.slow]),
    # paper's method dx 0.01: −7.31 / +8.67 %; in the slow step as test_paper_method.py (frames, ±5 %)
    "paper_dx0.01": ("dam_break_paper_method.yaml", [], (-0.11, 0.13), [pytest.mark.slow, pytest.mark.long]),
    # default dx 0.005: not measured with the lattice gradient and Fourtakas diffusion; without
    # them −9.89 / +11.38 %, 1 811 s on 1 thread (long)
    "default_dx0.005": ("dam_break.yaml", ["case.dx=0.005"], (-0.15, 0.17), [pytest.mark.slow, pytest.mark.long]),
    # paper's method dx 0.005: −7.86 / +10.07 % (at the far-wall impact); 2 611 s on 1 thread (long)
    "paper_dx0.005": ("dam_break_paper_method.yaml", ["case.dx=0.005"], (-0.12, 0.15), [pytest.mark.slow, pytest.mark.long]),
}


@pytest.mark.parametrize("name", [pytest.param(k, marks=v[3]) for k, v in DAM_CASES.items()])
def test_dam_break_stable_to_T8(name, tmp_path, validation_report):
    """2-D dam break (L = 1 m column in the open 4 m × 3 m tank) to T = t √(2g/L) = 8."""
    config, overrides, band, _ = DAM_CASES[name]
    run = run_case(CONFIGS / config, [*overrides, f"integrator.t_end={DAM_T_END!r}", f"output.every={DAM_EVERY!r}"],
                   tmp_path / f"{name}.nc")
    check_stable(*run, band, validation_report, t_end=DAM_T_END)


# ------------------------------------------------------------------------- hydrostatic tank
#: measured per step: h = 1.3 dx +0.01 / +1.01 %, h = 2 dx +0.02 / +0.99 % (the +1 % is the
#: hydrostatic compression at the bed, ρ0 g H / (ρ0 c0²)); 22 s and 20 s on 1 thread
TANK_BANDS = {1.3: (-0.01, 0.02), 2.0: (-0.01, 0.015)}


@pytest.mark.slow
@pytest.mark.parametrize("h_factor", sorted(TANK_BANDS))
def test_hydrostatic_tank_stable_to_40(h_factor, tmp_path, validation_report):
    """Still water (H = 0.5 m, dx = 0.02 m) to t = 40 √(H/g), twice the validation run's time,
    at h = 1.3 dx and h = 2 dx: no overtopping, nothing lost."""
    run = run_case(CONFIGS / "hydrostatic_tank.yaml",
                   [f"kernel.h_factor={h_factor}", f"integrator.t_end={TANK_T_END!r}", f"output.every={TANK_EVERY!r}"],
                   tmp_path / "tank.nc")
    figures = check_stable(*run, TANK_BANDS[h_factor], validation_report, t_end=TANK_T_END)
    assert figures["max fluid over the wall tops"] == 0


# ------------------------------------------------------------------------------- jet impact
#: measured per step −9.40 / +14.05 % (the water-hammer spike at first contact); 2 s
JET_BAND = (-0.15, 0.21)


@pytest.mark.slow
def test_jet_impact_stable(tmp_path, validation_report):
    """configs/jet_impact.yaml as shipped (18 m/s slab, coupled dynamic walls, dx = 0.75 mm),
    to contact + 1.5 ms. The peak density error of the first contact is ~14 % (U/c0 = 10 %)."""
    cfg = load_config(CONFIGS / "jet_impact.yaml")
    run = run_case(CONFIGS / "jet_impact.yaml", [], tmp_path / "jet.nc")
    check_stable(*run, JET_BAND, validation_report, t_end=cfg.integrator.t_end)


# ------------------------------------------------------------------- 3-D dam break, cavities
#: measured per step −2.37 / +2.79 %; 87 s on 1 thread
DAM3D_BAND = (-0.04, 0.045)
#: measured per step: annular −29.17 / +29.52 % (220 s on 1 thread, 99 % full at 18.49 ms),
#: die −25.41 / +29.51 % (64 s); single particles for a step or a few
CAVITY_BANDS = {"annular_cavity": (-0.44, 0.45), "die_cavity": (-0.40, 0.45)}


@pytest.mark.slow
@pytest.mark.long
def test_dam_break_3d_stable(tmp_path, validation_report):
    """configs/dam_break_3d.yaml as shipped (to T = 2.5). In the slow step the same run is checked
    by test_3d.py::test_dam_break_3d_density_and_containment."""
    cfg = load_config(CONFIGS / "dam_break_3d.yaml")
    run = run_case(CONFIGS / "dam_break_3d.yaml", [], tmp_path / "dam3d.nc")
    check_stable(*run, DAM3D_BAND, validation_report, t_end=cfg.integrator.t_end)


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.parametrize("case", ["annular_cavity", "die_cavity"])
def test_cavity_fill_stable(case, tmp_path, validation_report):
    """The cavity fills at their shipped settings (the paper's method; the annular one until 99 %
    full). In the slow step the same runs are checked by test_annular_cavity.py /
    test_die_cavity.py (paper resolution, coupled_dynamic)."""
    run = run_case(CONFIGS / f"{case}.yaml", [], tmp_path / f"{case}.nc")
    cfg, summary = run[0], run[2]
    check_stable(*run, CAVITY_BANDS[case], validation_report,
                 t_end=None if cfg.run.until else cfg.integrator.t_end)
    if cfg.run.until:
        assert summary.get("until"), "the fill did not reach run.until"
