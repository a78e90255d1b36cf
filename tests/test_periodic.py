"""Periodic domain edges: the cell grid, the wrap of positions at every build and the passes'
candidate loops, which take the cells beyond a periodic edge from the other end with
nearest-image distances (:mod:`sphkit.neighbors`, :func:`sphkit.physics.wcsph.candidates`).

A generated neighbour pass counts, for every particle, the neighbours closer than r and the
sum of their ids; both must equal a brute-force nearest-image search on the current positions,
after every particle has moved up to (almost) half the cell slack since the build (how far the
engine lets particles move before it rebuilds), some of them across a periodic edge.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sphkit.codegen import expand_vectors, load_generated
from sphkit.neighbors import CellGrid, CellList, wrap_periodic
from sphkit.particles import FLUID, ParticleArrays
from sphkit.physics.wcsph import PERIODIC_MARK, grid_args, neighbour_pass


def _count_pass(dim, periods):
    args = ("pos", *grid_args(dim), "kp", "pid", "count", "idsum")
    body = neighbour_pass("count_pass", args, "nc = 0\nids = 0\n",
                          "if r2 > 0.0 or pid[j] != pid[i]:\n    nc += 1\n    ids += pid[j]\n",
                          "count[i] = nc\nidsum[i] = ids\n", dim=dim, periodic=periods)
    assert (PERIODIC_MARK in body) == any(p > 0 for p in periods)
    src = "from math import gcd, sqrt\nimport numpy as np\nfrom numba import njit, prange\n" + body
    return load_generated(expand_vectors(src, dim), (), prefix="test_periodic").count_pass


def _brute_force(pos, r, periods):
    d = pos[:, :, None] - pos[:, None, :]
    for a, period in enumerate(periods):
        if period > 0:
            d[a] -= period * np.round(d[a] / period)
    near = (d ** 2).sum(0) < r * r
    np.fill_diagonal(near, False)
    return near.sum(1), (near * np.arange(pos.shape[1])[None, :]).sum(1)


def _counts(dim, periods, lo, hi, r, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pos = lo[:, None] + rng.random((dim, n)) * (hi - lo)[:, None]
    sub = 4 if dim == 3 else 1
    grid = CellGrid.covering(tuple(lo), tuple(hi), r, skin=0.02, sub=sub, periods=periods)
    pa = ParticleArrays(dim=dim, n=n)
    pa.add("pos", pos.copy())
    pa.add("tag", np.full(n, FLUID, np.int8))
    pa.add("pid", np.arange(n, dtype=np.int64))
    cells = CellList(grid, n)
    cells.build(pa)
    # every particle moves up to 0.999 × half the slack: across the edges, without a rebuild
    move = rng.normal(size=(dim, n))
    move /= np.sqrt((move ** 2).sum(0))
    pa.pos[:] = pa.pos + 0.999 * 0.5 * grid.slack(r) * move[:, pa.pid]
    count, idsum = np.zeros(n, np.int64), np.zeros(n, np.int64)
    f = _count_pass(dim, periods)
    grid_params = (grid.ncx, grid.ncy, grid.window_params(r)) if dim == 3 else (grid.ncx,)
    f(pa.pos, pa.cell, cells.cell_start, *grid_params, (1.0, r), pa.pid, count, idsum)
    order = np.argsort(pa.pid)
    expect = _brute_force(pa.pos[:, order], r, periods)
    return count[order], idsum[order], expect


@pytest.mark.parametrize("periodic", [(True, False), (False, True), (True, True)])
def test_2d_candidates_wrap_around_periodic_axes(periodic):
    lo, hi, r = (0.0, -0.2), (0.7, 0.22), 0.1  # periods 5 and 3 cells of 0.14 m
    periods = tuple(h - l if p else 0.0 for l, h, p in zip(lo, hi, periodic))
    count, idsum, (n_bf, id_bf) = _counts(2, periods, lo, hi, r, 900, seed=1)
    np.testing.assert_array_equal(count, n_bf)
    np.testing.assert_array_equal(idsum, id_bf)
    assert n_bf.mean() > 10


# each combination compiles a pass of its own (about 3 s): x alone (two x segments), z alone
# (the layer wrap), and all three; in CI's slow step, as the other 3-D compiles
@pytest.mark.slow
@pytest.mark.parametrize("periodic", [(True, False, False), (False, False, True), (True, True, True)])
def test_3d_candidates_wrap_around_periodic_axes(periodic):
    lo, hi, r = (0.0, 0.1, -0.3), (0.44, 0.43, 0.03), 0.1  # 4, 3, 3 cells of 0.11 m
    periods = tuple(h - l if p else 0.0 for l, h, p in zip(lo, hi, periodic))
    count, idsum, (n_bf, id_bf) = _counts(3, periods, lo, hi, r, 1500, seed=2)
    np.testing.assert_array_equal(count, n_bf)
    np.testing.assert_array_equal(idsum, id_bf)
    assert n_bf.mean() > 20


def test_grid_cells_tile_the_periods():
    g = CellGrid.covering((0.0, 0.0), (1.0, 0.5), 0.052, skin=0.02, periods=(1.0, 0.5))
    assert g.cell_size >= 0.052 * 1.02
    for period, n in ((1.0, g.ncx - 2), (0.5, g.ncy - 2)):
        assert n >= 3 and abs(n * g.cell_size - period) < 1e-12
    with pytest.raises(ValueError, match="no cell side"):
        CellGrid.covering((0.0, 0.0), (0.1, 0.5), 0.052, periods=(0.1, 0.0))
    with pytest.raises(ValueError, match="hi − lo = the period"):
        CellGrid.covering((0.0, 0.0), (1.0, 0.5), 0.052, periods=(0.9, 0.0))


def test_wrap_moves_positions_and_start_positions_by_whole_periods():
    pos = np.array([[-0.25, 0.5, 1.0, 2.75, np.nan], [0.0, 0.0, 0.0, 0.0, 0.0]])
    pos0 = pos + 0.01
    moved = wrap_periodic(pos, pos0, 0, 0.0, 1.0)
    assert moved == 3
    np.testing.assert_allclose(pos[0, :4], [0.75, 0.5, 0.0, 0.75])
    np.testing.assert_allclose(pos0[0, :4] - pos[0, :4], 0.01)
    assert np.isnan(pos[0, 4])


def _taylor_green(tmp_path, *overrides):
    from sphkit.config import load_config
    from sphkit.engine import Simulation

    cfg = load_config(CONFIG, overrides=["case.dx=0.05", "shifting.kind=none", f"output.path={tmp_path / 'tg.nc'}",
                                         *overrides])
    return Simulation(cfg, overwrite=True)


CONFIG = Path(__file__).resolve().parents[1] / "configs" / "taylor_green.yaml"


def test_taylor_green_start_has_the_exact_acceleration_at_the_edges_too(tmp_path):
    """At t = 0 Du/Dt = −∇p/ρ0 + ν∇²u = −∇p/ρ0 + b u. Particles next to a periodic edge see
    their neighbours beyond it: their error is that of the interior (a missed wrap leaves
    half a stencil, an error of the order of p/(ρ h), over 10× the accelerations here)."""
    sim = _taylor_green(tmp_path)
    case, pa = sim.config.case, sim.particles
    nu = sim.config.viscosity.nu
    x = pa.pos
    k = 4.0 * np.pi / case.length
    grad_p = 0.25 * sim.scales.rho0 * case.speed ** 2 * k * np.stack([np.sin(k * x[0]), np.sin(k * x[1])])
    exact = -grad_p / sim.scales.rho0 + case.decay_rate(nu) * case.exact_velocity(x, 0.0, nu)
    err = np.sqrt(((pa.acc - exact) ** 2).sum(0)) / np.abs(exact).max()
    edge = ((x < sim.scales.support_radius) | (x > case.length - sim.scales.support_radius)).any(0)
    assert edge.sum() > 0.3 * x.shape[1]
    # the lattice is the same seen from every particle: the same error at the edges
    assert err[edge].max() < 1.01 * err[~edge].max()
    assert err[~edge].max() < MEASURED_START_ERROR + 0.02


#: max |a − a_exact| / max |a_exact| at t = 0, dx = L/20, quintic spline h = dx (measured
#: 0.1091: the kernel smooths the pressure wave of 10 dx)
MEASURED_START_ERROR = 0.1091


def test_taylor_green_particles_cross_the_edges_and_decay_at_the_exact_rate(tmp_path):
    """A short run (t = 0.1 s, 400 particles, no shifting): particles leave through every edge and come back
    at the other (none lost, all inside [0, L)²), the momentum stays zero, and the kinetic
    energy follows e^{2bt} while the particles are still ordered."""
    sim = _taylor_green(tmp_path, "integrator.t_end=0.1", "output.every=0.05")
    start = sim.particles.pos[:, np.argsort(sim.particles.pid)].copy()
    sim.run()
    pa = sim.particles
    order = np.argsort(pa.pid)
    pos, vel = pa.pos[:, order], pa.vel[:, order]
    L = sim.config.case.length
    assert sim.lost_total == 0
    assert pos.min() >= 0.0 and pos.max() < L
    jumped = (np.abs(pos - start) > 0.5 * L).any(0)
    assert jumped.sum() >= 10
    assert np.abs((pa.mass[order] * vel).sum(1)).max() < 1e-9 * pa.mass.sum()
    b = sim.config.case.decay_rate(sim.config.viscosity.nu)
    ke = 0.5 * (pa.mass * (pa.vel ** 2).sum(0)).sum()
    ke0 = 0.5 * pa.mass.sum() * sim.config.case.speed ** 2 / 2
    assert abs(ke / (ke0 * np.exp(2 * b * sim.t)) - 1.0) < MEASURED_KE_ERROR + 0.01


#: |KE / exact − 1| at t = 0.1 s, dx = L/20, no shifting (measured 0.0190)
MEASURED_KE_ERROR = 0.0190


def test_a_pass_looping_over_a_non_periodic_grid_is_refused():
    from sphkit.config import load_config
    from sphkit.physics.wcsph import PassSpec, Term, generate
    from sphkit.scheduler import components_of

    args = ("pos", *grid_args(2), "kp", "near_count")
    flat = neighbour_pass("near_count_pass", args, "nc = 0\n", "nc += 1\n", "near_count[i] = nc\n", dim=2)
    term = Term(name="near_count", arrays={"near_count": (False, np.float64)},
                passes=(PassSpec(name="near count", func="near_count_pass", source=flat, args=args, phase="fields",
                                     description="fluid particles near each one"),))
    components = components_of(load_config(CONFIG))
    generate(components, 2, [term])
    with pytest.raises(ValueError, match=r"\['near count'\].*periodic"):
        generate(components, 2, [term], periodic=(1.0, 1.0))


def test_config_errors_of_a_periodic_scene_name_the_key():
    from sphkit.config import ConfigError, load_config

    with pytest.raises(ConfigError, match=r"case\.dx = 5e-324: .*whole number.*allowed: dx = length / N"):
        load_config(CONFIG, overrides=["case.dx=5e-324"])
    with pytest.raises(ConfigError, match=r"case\.dx = 0\.03: .*whole number.*allowed: dx = length / N"):
        load_config(CONFIG, overrides=["case.dx=0.03"])
    with pytest.raises(ConfigError, match="probes: .*periodic axes.*allowed: no probes"):
        load_config(CONFIG, overrides=["probes=[{kind: pressure, name: p, at: [0.5, 0.5]}]"])


def test_the_plates_of_a_periodic_channel_tile_the_period():
    """Each wall layer of the Poiseuille channel is a row at its offset behind the face with
    particles at (i + ½)·spacing: no ends, so the rows continue across the periodic edge."""
    from sphkit.config import load_config
    from sphkit.scheduler import build_plan

    root = Path(__file__).resolve().parents[1]
    cfg = load_config(root / "configs" / "poiseuille.yaml")
    plan = build_plan(cfg)
    geo, dx = plan.geometry, cfg.case.dx
    assert plan.scales.periodic == (cfg.case.length, 0.0)
    assert geo.fluid.shape[1] == round(cfg.case.length / dx) * round(cfg.case.width / dx)
    walls = geo.walls
    for y in np.unique(np.round(walls[1] / dx, 6)):
        row = np.sort(walls[0][np.isclose(walls[1] / dx, y)])
        np.testing.assert_allclose(row, (np.arange(round(cfg.case.length / dx)) + 0.5) * dx, rtol=0, atol=1e-12)
        assert y < 0 or y > cfg.case.width / dx
    assert plan.scales.gravity == (cfg.case.force, 0.0)
