"""The inflow buffer (``inlet`` body, :mod:`sphkit.physics.inlet`).

A gate 40 mm wide at x = 0 feeds a 2 m/s jet along +x into open space without gravity (the
buffer alone decides what leaves it), and the same gate feeds a channel between two solid
plates with dummy walls. Measured on this set-up: the free jet leaves the buffer at
u = 2.000 m/s with |v| < 1e-6 m/s, 200 particles per 20 mm of jet (the lattice count) and a
mass flux of ρ0 U w = 80 kg s-1 m-1 to 0.3 %.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from sphkit.config import validate_config
from sphkit.engine import RunAborted, Simulation
from sphkit.particles import FLUID, INACTIVE, INLET, LOST

DX, W, U = 0.002, 0.04, 2.0
RHO0 = 1000.0


def config(tmp_path, name, walls=False, threads=1, t_end=0.1, ramp=0.02, capacity_factor=1.1, slip="no_slip",
           boundary=None):
    bodies = [{"kind": "inlet", "name": "gate", "a": [0.0, 0.0], "b": [0.0, W], "direction": [1.0, 0.0],
               "speed": U, "ramp": ramp, "capacity_factor": capacity_factor}]
    if walls:
        bodies += [{"kind": "solid_block", "name": "floor", "lo": [-0.05, -0.02], "size": [0.5, 0.02]},
                   {"kind": "solid_block", "name": "roof", "lo": [-0.05, W], "size": [0.5, 0.02]}]
    return validate_config({
        "name": name,
        "case": {"kind": "scene", "dx": DX, "speed": U, "depth": W, "gravity": 0.0,
                 "domain_lo": [-0.05, -0.03], "domain_hi": [0.45, W + 0.03], "bodies": bodies},
        "kernel": {"kind": "wendland_c2", "h_factor": 1.3},
        "boundary": boundary or {"kind": "dummy"},
        "eos": {"kind": "tait", "c0": "auto", "c0_factor": 10},
        "viscosity": {"kind": "artificial", "alpha": 0.1, "walls": slip},
        "integrator": {"kind": "predictor_corrector", "t_end": t_end},
        "output": {"every": 0.005, "path": str(tmp_path / f"{name}.nc")},
        "run": {"threads": threads, "progress": False, "guard": {"max_lost_fraction": 1.0}},
    })


def run(cfg):
    sim = Simulation(cfg)
    sim.run(progress=False)
    return xr.open_dataset(cfg.output.path), sim


def flux_through(ds, x_section: float) -> np.ndarray:
    """Mass flux [kg s-1 m-1] through x = x_section between frames: the change of the fluid mass
    beyond it (lost particles, which have left the box, still count)."""
    st, pos, m, t = ds.state.values, ds.position.values, ds.mass.values, ds.time.values
    beyond = [(m * (((st[f] == FLUID) | (st[f] == LOST)) & (pos[f, :, 0] > x_section))).sum() for f in range(len(t))]
    return np.diff(beyond) / np.diff(t)


@pytest.fixture(scope="module")
def jets(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("inlet")
    return {n: run(config(tmp, f"jet{n}", threads=n)) for n in (1, 2)}


@pytest.mark.parametrize("threads", [1, 2])
def test_free_jet_mass_flux_and_clean_flow(jets, threads, validation_report):
    ds, sim = jets[threads]
    t = ds.time.values
    flux = flux_through(ds, 0.05)
    # the ramp's particles (entering in the first 0.02 s, overtaken by faster ones) have passed
    # x = 0.05 m by t ≈ 0.05 s; frames from 0.06 s on see the steady jet
    steady = flux[t[:-1] >= 0.06]
    want = RHO0 * U * W
    validation_report({"threads": threads, "flux / (rho0 U w)": (steady / want).round(4).tolist()})
    assert abs(steady.mean() / want - 1) < 0.01
    f = len(t) - 1
    st, pos, vel = ds.state.values[f], ds.position.values[f], ds.velocity.values[f]
    fl = st == FLUID
    core = fl & (pos[:, 0] > 0.0) & (pos[:, 0] < 0.1)
    u, v, y = vel[core, 0], vel[core, 1], pos[core, 1]
    assert np.all(np.abs(u / U - 1) < 0.05), (u.min(), u.max())
    assert np.abs(v).max() < 0.01 * U  # no curl where the jet leaves the buffer
    assert y.min() > 0.0 and y.max() < W  # no spreading past the gate's edges
    for x0 in np.arange(0.0, 0.1, 0.02):  # no gaps: the lattice's 200 particles per 20 mm
        n = int(((pos[core, 0] >= x0) & (pos[core, 0] < x0 + 0.02)).sum())
        assert abs(n - 200) <= 10, (x0, n)


@pytest.mark.parametrize("threads", [1, 2])
def test_new_particles_never_overlap(jets, threads):
    """Around the gate (the buffer and 10 mm past it), every active particle is at least
    0.5 dx from every other at every frame, and the buffer keeps its size: each crossing
    particle is replaced at once, one buffer depth upstream. (Downstream, the ramp's slower
    particles are overtaken by faster ones, which is the jet's own physics.)"""
    ds, sim = jets[threads]
    n_buffer = None
    for f in range(len(ds.time)):
        st, pos = ds.state.values[f], ds.position.values[f]
        act = (st == FLUID) | (st == INLET)
        p = pos[act]
        p = p[(p[:, 0] < 0.01)]
        d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
        np.fill_diagonal(d2, np.inf)
        assert np.sqrt(d2.min()) >= 0.5 * DX, f
        nb = int((st == INLET).sum())
        n_buffer = n_buffer or nb
        assert nb == n_buffer


def test_threads_agree(jets):
    """1 and 2 threads give the same inflow: the same number of particles created and the same
    particles in the same places (every pass sums a particle's neighbours in one fixed order
    whatever thread runs it; docs/robustness.md, Determinism)."""
    (d1, s1), (d2, s2) = jets[1], jets[2]
    assert s1.sources["gate"].created == s2.sources["gate"].created
    assert np.array_equal(d1.state.values, d2.state.values)
    assert np.array_equal(d1.position.values, d2.position.values)


def test_inflow_mass_diagnostic(jets):
    ds, sim = jets[1]
    m_in = ds["inflow_mass_gate"].values
    fluid = np.array([ds.mass.values[(s == FLUID) | (s == LOST)].sum() for s in ds.state.values])
    np.testing.assert_allclose(m_in, fluid, rtol=0, atol=1e-12)
    assert ds["inflow_mass_gate"].attrs["units"] == "kg m-1"
    # ∫U dt w ρ0 with the ramp, to within the particles in flight across the gate (one row)
    t_end = float(ds.time[-1])
    want = RHO0 * W * U * (t_end - 0.01)
    assert abs(m_in[-1] - want) <= RHO0 * W * DX * 1.01


CHANNEL_WALLS = {  # name: (boundary, viscosity.walls, plug flow expected)
    "dummy": ({"kind": "dummy"}, "no_slip", False),
    "adami_free_slip": ({"kind": "dummy", "pressure": "adami"}, "free_slip", True),
    "coupled_dynamic_dry_start_free_slip": ({"kind": "coupled_dynamic", "dry_start": True}, "free_slip", True),
}


@pytest.mark.parametrize("walls", list(CHANNEL_WALLS))
def test_channel_mass_flux(tmp_path, validation_report, walls):
    """Between two plates: the flux downstream of the gate is ρ0 U w within 1 %.

    With walls that read ρ0 once fluid rests next to them (Adami et al. 2012 extrapolated
    walls, or the paper's coupled dynamic walls with ``dry_start``) and no artificial
    viscosity against the walls, the flow leaving the buffer stays a plug: the core runs at U
    within 5 %, every lattice row across the channel is filled (no gap at the walls) and the
    cross-stream velocity stays small. Continuity walls that start at ρ0 (default ``dummy``)
    gain density as the fluid arrives. They push the stream off: it leaves a gap of 2 dx at
    each wall and runs faster in what is left (1.15 U measured;
    docs/user_guide.md). That is reported, not asserted."""
    b, slip, plug = CHANNEL_WALLS[walls]
    ds, sim = run(config(tmp_path, "channel", walls=True, t_end=0.2, slip=slip, boundary=b))
    t = ds.time.values
    flux = flux_through(ds, 0.1)
    steady = flux[t[:-1] >= 0.1]
    f = len(t) - 1
    st, pos, vel = ds.state.values[f], ds.position.values[f], ds.velocity.values[f]
    section = (st == FLUID) & (pos[:, 0] > 0.05) & (pos[:, 0] < 0.15)
    core = section & (pos[:, 1] > 0.25 * W) & (pos[:, 1] < 0.75 * W)
    u_core = float(vel[core, 0].mean() / U)
    rows = np.histogram(pos[section, 1], np.arange(0.0, W + 1e-9, DX))[0] / (0.1 / DX)
    validation_report({"flux / (rho0 U w)": round(float(steady.mean() / (RHO0 * U * W)), 4),
                       "core u / U": round(u_core, 3), "emptiest row / lattice": round(float(rows.min()), 2)})
    assert abs(steady.mean() / (RHO0 * U * W) - 1) < 0.01
    if plug:
        assert abs(u_core - 1.0) < 0.05
        assert rows.min() > 0.9
        assert np.abs(vel[section, 1]).max() < 0.05 * U


def test_pool_exhausted_stops_the_run_and_keeps_frames(tmp_path):
    cfg = config(tmp_path, "short_pool", t_end=0.05, capacity_factor=1.0)
    sim = Simulation(cfg)
    pool = int((sim.particles.tag == INACTIVE).sum())
    # shrink the pool to a few rows: the run must stop with the inlet's message
    sim.particles.tag[np.flatnonzero(sim.particles.tag == INACTIVE)[100:]] = LOST
    with pytest.raises(RunAborted, match="capacity_factor"):
        sim.run(progress=False)
    ds = xr.open_dataset(cfg.output.path)
    assert len(ds.time) >= 2 and pool > 100


def test_capacity_follows_the_run(tmp_path):
    """The pool holds capacity_factor × the particles that enter up to t_end, plus one row."""
    for t_end in (0.05, 0.1):
        sim = Simulation(config(tmp_path, f"cap{t_end}", t_end=t_end, capacity_factor=1.2))
        pool = int((sim.particles.tag == INACTIVE).sum())
        entering = (W / DX) * U * (t_end - 0.01) / DX  # ramp 0.02 s: ∫U dt = U (t_end − 0.01)
        assert abs(pool - (1.2 * entering + W / DX)) <= 2


def test_scene_without_inlet_has_no_sources(tmp_path):
    cfg = config(tmp_path, "walls_only", walls=True)
    sim = Simulation(cfg)
    assert "gate" in sim.sources
    plan_stages = [s[0] for s in sim.plan.stages]
    assert "sources" in plan_stages
    from sphkit.config import load_config

    plain = Simulation(load_config("configs/hydrostatic_tank.yaml", [f"output.path={tmp_path / 'h.nc'}"]))
    assert plain.sources == {} and "sources" not in [s[0] for s in plain.plan.stages]


@pytest.mark.parametrize("bad, match", [
    ({"a": [0.0, 0.0], "b": [0.0, 0.0]}, "no length"),
    ({"direction": [0.0, 1.0]}, "runs along the gate"),
    ({"table": [[0.0, 1.0], [0.0, 2.0]]}, "increase strictly"),
    ({"speed": -1.0}, "greater than 0"),
])
def test_bad_inlets_are_rejected(tmp_path, bad, match):
    cfg = config(tmp_path, "x").model_dump(mode="json", by_alias=True)
    cfg["case"]["bodies"][0].update(bad)
    with pytest.raises(ValueError, match=match):
        validate_config(cfg)


def test_buffer_outside_the_domain_is_named(tmp_path):
    cfg = config(tmp_path, "x").model_dump(mode="json", by_alias=True)
    cfg["case"]["domain_lo"] = [-0.002, -0.03]  # the buffer reaches 3 dx = 6 mm upstream
    from sphkit.scheduler import build_plan

    with pytest.raises(ValueError, match="inlet 'gate': its buffer .* reaches outside the domain"):
        build_plan(validate_config(cfg))
