"""Jet impact on a flat wall for every boundary model (issue: boundary models).

A 30 mm × 15 mm water slab at U = 18 m/s hits the floor (face y = 0) with dx = 0.75 mm and
c0 = 180 m/s (``configs/jet_impact.yaml``), and runs to 1.5 ms after contact. Monitored after
every step: the fluid particles that ever cross the wall face (y < 0), the closest approach of
fluid to the face [dx], the peak fluid density error |ρ/ρ0 − 1|, the peak pressure of the wall
particles on the floor within dx/2 of the face and the peak fluid pressure within 1.5 dx of it.
Reference: a peer code's dummy walls give 0 crossings, closest approach 0.58 dx and a 12.8 %
peak density error at first contact; the acoustic (water-hammer) pressure is ρ0 c0 U = 3.24 MPa.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sphkit.config import load_config
from sphkit.engine import Simulation
from sphkit.particles import DUMMY, FLUID, LOST, REPULSIVE

CONFIG = Path(__file__).parents[2] / "configs" / "jet_impact.yaml"

MODELS = {
    "dummy_continuity": "{kind: dummy, pressure: continuity}",
    "dummy_adami": "{kind: dummy, pressure: adami}",
    "repulsive": "{kind: repulsive}",
    "coupled_dynamic": "{kind: coupled_dynamic, dummy_fields: continuity}",
    "coupled_dynamic_interpolate": "{kind: coupled_dynamic, dummy_fields: interpolate}",
}
#: models that must keep every fluid particle above the face
NO_CROSSING = ("dummy_continuity", "dummy_adami", "coupled_dynamic", "coupled_dynamic_interpolate")


def run_monitored(boundary: str, out: Path) -> dict:
    """Step the jet impact to ``integrator.t_end`` like :meth:`Simulation.run` (same time-step
    rule and guards), recording the impact figures after every step."""
    cfg = load_config(CONFIG, [f"boundary={boundary}", f"output.path={out}", "run.progress=false"])
    sim = Simulation(cfg)
    s, integ, case = sim.scales, sim.integrator, cfg.case
    t_end = integ.t_end
    t_contact = case.impact_time()
    W = case.tank[0]
    crossed = np.zeros(sim.n_fluid, dtype=bool)  # by permanent id (fluid ids are 0 … n_fluid−1)
    closest = np.inf
    side = np.inf
    rho_err, t_rho = 0.0, 0.0
    p_wall, t_wall = 0.0, 0.0
    p_near = 0.0
    reason = None
    st = sim.stats()
    while sim.t < t_end * (1 - 1e-12):
        dt = min(integ.time_step(s.h, s.c0, st.vmax, st.amax, s.nu), t_end - sim.t)
        integ.step(sim, dt)
        sim.t += dt
        sim.step_count += 1
        sim.after_step()
        st = sim.stats()
        pa = sim.particles
        fl = pa.tag == FLUID
        x, y = pa.pos[0, fl], pa.pos[1, fl]
        crossed[pa.pid[fl][y < 0.0]] = True
        closest = min(closest, float(y.min()))
        side = min(side, float(x.min()), float(W - x.max()))
        e = float(np.abs(pa.rho[fl] / s.rho0 - 1.0).max())
        if e > rho_err:
            rho_err, t_rho = e, sim.t
        wall = (pa.tag == DUMMY) | (pa.tag == REPULSIVE)
        # p of the last evaluation (the mid-step state for the predictor–corrector)
        floor = wall & (np.abs(pa.pos[1]) <= 0.5 * s.dx + 1e-12) & (pa.pos[0] > 0) & (pa.pos[0] < W)
        if floor.any():
            pm = float(pa.p[floor].max())
            if pm > p_wall:
                p_wall, t_wall = pm, sim.t
        near = fl & (pa.pos[1] < 1.5 * s.dx)
        if near.any():
            p_near = max(p_near, float(pa.p[near].max()))
        reason = sim.check(st)
        if reason:
            break
    has_wall_p = bool(np.any(sim.particles.tag == DUMMY))
    return {
        "stopped": reason,
        "steps": sim.step_count,
        "t_end": sim.t,
        "t_contact": t_contact,
        "crossings": int(crossed.sum()),
        "lost": int(np.count_nonzero(sim.particles.tag == LOST)),
        "closest_dx": closest / s.dx,
        "side_clearance_dx": side / s.dx,
        "rho_err": rho_err,
        "t_rho_us": 1e6 * (t_rho - t_contact),
        "p_wall": p_wall if has_wall_p else None,
        "t_wall_us": 1e6 * (t_wall - t_contact),
        "p_near": p_near,
        "water_hammer": s.rho0 * s.c0 * case.speed,
    }


@pytest.mark.slow
@pytest.mark.validation
@pytest.mark.parametrize("model", MODELS)
def test_jet_impact(model, tmp_path, validation_report):
    r = run_monitored(MODELS[model], tmp_path / f"{model}.nc")
    wh = r["water_hammer"]
    validation_report({
        "boundary": MODELS[model],
        "steps": r["steps"],
        "stopped": r["stopped"] or "no (ran to contact + 1.5 ms)",
        "fluid particles that crossed y < 0": r["crossings"],
        "closest approach to the face [dx]": f"{r['closest_dx']:.3f} (peer code, dummy walls: 0.58)",
        "peak fluid density error": f"{100 * r['rho_err']:.1f} % at contact + {r['t_rho_us']:.0f} µs "
                                    "(peer code: 12.8 %)",
        "peak floor wall-particle pressure": (
            f"{r['p_wall'] / 1e6:.2f} MPa = {r['p_wall'] / wh:.2f} ρ0c0U at contact + {r['t_wall_us']:.0f} µs"
            if r["p_wall"] is not None else "n/a (repulsive particles carry no pressure)"),
        "peak fluid pressure within 1.5 dx of the face": f"{r['p_near'] / 1e6:.2f} MPa = {r['p_near'] / wh:.2f} ρ0c0U",
        "sheet clearance from the side walls [dx]": f"{r['side_clearance_dx']:.1f}",
    })
    assert r["stopped"] is None, r["stopped"]
    assert r["lost"] == 0
    assert r["side_clearance_dx"] > 2.0, "the spreading sheet reached a side wall: widen the tank"
    if model in NO_CROSSING:
        assert r["crossings"] == 0
        assert r["closest_dx"] > 0.0
    # the first-contact density spike stays moderate (acoustic estimate U/c0 = 10 %)
    assert r["rho_err"] < 0.25
