"""Density filters (slot ``density_filter``): Shepard and first-order MLS re-initialisation.

The compiled passes are tested through the engine: a :class:`~sphkit.engine.Simulation` of the
hydrostatic tank (``configs/hydrostatic_tank.yaml``) is built once per filter, its particle
state is overwritten with a perturbed lattice and a test density field, and the periodic pass
is run by ``sim.after_step()`` at a step count that is a multiple of ``every``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from sphkit.config import ConfigError, validate_config
from sphkit.engine import Simulation
from sphkit.particles import FLUID
from sphkit.scheduler import build_plan

CONFIGS = Path(__file__).parents[1] / "configs"
HYP = settings(deadline=None, max_examples=25)
EVERY = 5


def _config(name: str, density_filter: dict, tmp: Path | None = None, **sections):
    data = yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())
    data["density_filter"] = density_filter
    data["output"]["path"] = str((tmp or Path("out")) / f"{name}.nc")
    data["run"] = {"progress": False}
    for key, value in sections.items():
        data[key] = {**data[key], **value}
    return validate_config(data)


class Tank:
    """A hydrostatic-tank simulation whose particle state the tests overwrite."""

    def __init__(self, density_filter: dict):
        self.sim = Simulation(_config("hydrostatic_tank", density_filter))
        pa = self.sim.particles
        self.pos0 = pa.in_id_order("pos").T.copy()  # (2, n) by permanent id
        self.tag0 = pa.in_id_order("tag")
        self.mass0 = float(pa.mass[0])
        s = self.sim.scales
        self.dx, self.h, self.support = s.dx, s.h, s.support_radius
        fluid = self.tag0 == FLUID
        self.y_surface = float(self.pos0[1, fluid].max())

    def set_state(self, rng, amplitude: float, mass_spread: float):
        """Fluid positions perturbed by up to ``amplitude``·dx (walls stay on their lattice),
        masses m0·(1 ± mass_spread); returns (is_fluid, is_interior) by permanent id."""
        n = self.pos0.shape[1]
        fluid = self.tag0 == FLUID
        pert = rng.uniform(-amplitude, amplitude, size=(2, n)) * self.dx * fluid
        mass = self.mass0 * (1.0 + rng.uniform(-mass_spread, mass_spread, size=n))
        pa = self.sim.particles
        pid = pa.pid
        pa.pos[:] = (self.pos0 + pert)[:, pid]
        pa.tag[:] = self.tag0[pid]
        pa.mass[:] = mass[pid]
        interior = fluid & (self.pos0[1] < self.y_surface - self.support - self.dx)
        return fluid, interior

    def apply(self) -> None:
        """Run the periodic passes as the engine does after step 3·every."""
        every = self.sim.plan.components["density_filter"].every
        self.sim.step_count = 3 * every
        self.sim.after_step()


@pytest.fixture(scope="module")
def tanks():
    cache: dict = {}

    def get(**density_filter) -> Tank:
        key = tuple(sorted(density_filter.items()))
        if key not in cache:
            cache[key] = Tank({"every": EVERY, **density_filter})
        return cache[key]

    return get


def _by_id(sim, name):
    return sim.particles.in_id_order(name)


# --- Shepard ------------------------------------------------------------------------------
@pytest.mark.parametrize("include_walls", [True, False])
@HYP
@given(seed=st.integers(0, 2**32 - 1), amplitude=st.floats(0.0, 0.4),
       rho_c=st.floats(500.0, 2000.0), mass_spread=st.floats(0.0, 0.5))
def test_shepard_keeps_constant_density(tanks, include_walls, seed, amplitude, rho_c, mass_spread):
    tank = tanks(kind="shepard", include_walls=include_walls)
    fluid, _ = tank.set_state(np.random.default_rng(seed), amplitude, mass_spread)
    pa = tank.sim.particles
    is_fluid = pa.tag == FLUID
    # walls out of the sums: give them another density, which must not leak into the fluid
    wall_rho = rho_c if include_walls else 1.7 * rho_c
    pa.rho[:] = np.where(is_fluid, rho_c, wall_rho)
    tank.apply()
    rho = _by_id(tank.sim, "rho")
    # every fluid particle, the free surface (truncated support) and the walls included
    np.testing.assert_allclose(rho[fluid], rho_c, rtol=1e-12, atol=0)
    assert np.all(rho[~fluid] == wall_rho), "a filter must not change wall densities"


def test_shepard_include_walls_uses_wall_density(tanks):
    """With ``include_walls`` the wall densities enter the sums; without, they do not."""
    results = {}
    for include_walls in (True, False):
        tank = tanks(kind="shepard", include_walls=include_walls)
        fluid, _ = tank.set_state(np.random.default_rng(1), 0.0, 0.0)
        pa = tank.sim.particles
        pa.rho[:] = np.where(pa.tag == FLUID, 1000.0, 1100.0)
        tank.apply()
        results[include_walls] = _by_id(tank.sim, "rho")[fluid]
    near_wall = results[True] > 1000.0 + 1e-9
    assert near_wall.any() and not near_wall.all()
    assert np.all(results[True] <= 1100.0)
    np.testing.assert_allclose(results[False], 1000.0, rtol=1e-12)


def test_shepard_formula_on_two_particles(tanks):
    """An isolated pair: ρ_new = Σ m_j W_ij / Σ V_j W_ij with the self term."""
    tank = tanks(kind="shepard", include_walls=True)
    tank.set_state(np.random.default_rng(0), 0.0, 0.0)
    _isolated_pair_check(tank)


# --- MLS ----------------------------------------------------------------------------------
@pytest.mark.parametrize("include_walls", [True, False])
@HYP
@given(seed=st.integers(0, 2**32 - 1), amplitude=st.floats(0.0, 0.4),
       a=st.floats(-200.0, 200.0), b=st.floats(-200.0, 200.0), mass_spread=st.floats(0.0, 0.5))
def test_mls_reproduces_linear_density(tanks, include_walls, seed, amplitude, a, b, mass_spread):
    tank = tanks(kind="mls", include_walls=include_walls)
    _, interior = tank.set_state(np.random.default_rng(seed), amplitude, mass_spread)
    pa = tank.sim.particles
    linear = 1000.0 + a * pa.pos[0] + b * pa.pos[1]
    # with include_walls the walls carry the same linear field; without, nonsense that must
    # not matter (the fluid-only fit is one-sided next to a wall but still exact)
    pa.rho[:] = np.where((pa.tag == FLUID) | include_walls, linear, 3000.0)
    tank.apply()
    rho = _by_id(tank.sim, "rho")
    pos = _by_id(tank.sim, "pos").T
    expected = 1000.0 + a * pos[0] + b * pos[1]
    np.testing.assert_allclose(rho[interior], expected[interior], rtol=1e-10, atol=0)


def test_mls_exact_at_lattice_surface_and_corners(tanks):
    """The ill-conditioning fallback does not trigger on a regular free surface or corner:
    the linear field is reproduced for every fluid particle of the unperturbed tank."""
    tank = tanks(kind="mls", include_walls=False)
    fluid, _ = tank.set_state(np.random.default_rng(0), 0.0, 0.0)
    pa = tank.sim.particles
    pa.rho[:] = 1000.0 + 40.0 * pa.pos[0] - 70.0 * pa.pos[1]
    tank.apply()
    rho, pos = _by_id(tank.sim, "rho"), _by_id(tank.sim, "pos").T
    expected = 1000.0 + 40.0 * pos[0] - 70.0 * pos[1]
    np.testing.assert_allclose(rho[fluid], expected[fluid], rtol=1e-10, atol=0)


def test_mls_falls_back_to_shepard(tanks):
    """A lone particle (A of rank 1) keeps its density; a lone pair (rank 2) gets Shepard."""
    tank = tanks(kind="mls", include_walls=True)
    tank.set_state(np.random.default_rng(0), 0.0, 0.0)
    _isolated_pair_check(tank)


def _isolated_pair_check(tank: Tank):
    sim, pa = tank.sim, tank.sim.particles
    lone, p1, p2 = np.flatnonzero(pa.tag == FLUID)[:3]
    # well above the water and away from the walls: nobody else within the support
    top = tank.y_surface + 2.5 * tank.support
    pa.pos[:, lone] = (0.2, top)
    pa.pos[:, p1] = (0.6, top)
    pa.pos[:, p2] = (0.6 + 0.7 * tank.h, top)
    ids = pa.pid[[lone, p1, p2]]
    pa.rho[:] = 1000.0
    pa.rho[[lone, p1, p2]] = (1010.0, 990.0, 1030.0)
    m1, m2 = pa.mass[p1], pa.mass[p2]
    tank.apply()
    rho = _by_id(sim, "rho")
    kernel = sim.plan.components["kernel"]
    w0, w1 = kernel.w(np.array([0.0, 0.7 * tank.h]), tank.h, 2)
    for mi, mj, ri, rj, k in ((m1, m2, 990.0, 1030.0, ids[1]), (m2, m1, 1030.0, 990.0, ids[2])):
        shepard = (mi * w0 + mj * w1) / (mi * w0 / ri + mj * w1 / rj)
        assert rho[k] == pytest.approx(shepard, rel=1e-12)
    assert rho[ids[0]] == pytest.approx(1010.0, rel=1e-14)


# --- against a NumPy reference -------------------------------------------------------------
def _reference(sim, kind: str, include_walls: bool, min_spread: float = 0.05) -> np.ndarray:
    """The filtered density by NumPy from the current (pre-filter) state, in index order."""
    from sphkit.neighbors import neighbour_pairs

    pa, s = sim.particles, sim.scales
    R = s.support_radius
    I, J = neighbour_pairs(pa.pos, pa.cell, sim.cells.cell_start, sim.grid.ncx, R)
    I, J = np.concatenate([I, np.arange(pa.n)]), np.concatenate([J, np.arange(pa.n)])
    keep = (pa.tag[I] == FLUID) & ((pa.tag[J] == FLUID) | include_walls)
    I, J = I[keep], J[keep]
    d = (pa.pos[:, I] - pa.pos[:, J]) / R
    w = sim.plan.components["kernel"].w(np.hypot(*d) * R, s.h, 2)
    mw, vw = pa.mass[J] * w, pa.mass[J] * w / pa.rho[J]
    out = pa.rho.copy()
    fluid = pa.tag == FLUID
    shepard = np.bincount(I, mw, pa.n) / np.where(fluid, np.bincount(I, vw, pa.n), 1.0)
    if kind == "shepard":
        out[fluid] = shepard[fluid]
        return out, 0
    p = np.vstack([np.ones_like(w), d])
    A = np.stack([np.stack([np.bincount(I, vw * p[k] * p[l], pa.n) for l in range(3)], -1)
                  for k in range(3)], -2)[fluid]
    b = np.stack([np.bincount(I, mw * p[k], pa.n) for k in range(3)], -1)[fluid]
    mu = A[:, 0, 1:] / A[:, :1, 0]
    cov = A[:, 1:, 1:] / A[:, :1, :1] - mu[:, :, None] * mu[:, None, :]
    ok = np.linalg.eigvalsh(cov)[:, 0] > min_spread**2
    filtered = shepard[fluid]
    filtered[ok] = np.linalg.solve(A[ok], b[ok][..., None])[:, 0, 0]
    out[fluid] = filtered
    return out, (~ok).sum()


@pytest.mark.parametrize("kind", ["shepard", "mls"])
@pytest.mark.parametrize("include_walls", [True, False])
def test_matches_numpy_reference_on_noisy_field(tanks, kind, include_walls):
    """A noisy field: every fluid density from the *pre-filter* densities (no read-after-
    write between particles), walls untouched; MLS includes its Shepard fallback."""
    tank = tanks(kind=kind, include_walls=include_walls)
    rng = np.random.default_rng(11)
    tank.set_state(rng, 0.35, 0.3)
    sim, pa = tank.sim, tank.sim.particles
    sim.neighbours()  # the order the filter will see (the build is deterministic)
    pa.rho[:] = 1000.0 + 50.0 * pa.pos[1] + rng.uniform(-8.0, 8.0, pa.n)
    if kind == "mls":  # degenerate stencils above the water: a nearly collinear triple
        top = tank.y_surface + 2.5 * tank.support
        for k, idx in enumerate(np.flatnonzero(pa.tag == FLUID)[:3]):
            pa.pos[:, idx] = (0.3 + 0.5 * k * tank.h, top + 0.02 * tank.h * (k == 1))
        sim.neighbours()
    ref, n_fallback = _reference(sim, kind, include_walls)
    assert n_fallback == (3 if kind == "mls" else 0)
    expected = dict(zip(pa.pid, ref))
    tank.apply()
    got = sim.particles.rho
    np.testing.assert_allclose(got, [expected[k] for k in sim.particles.pid], rtol=1e-12, atol=0)


# --- engine and plan ------------------------------------------------------------------------
def test_filter_runs_only_every_nth_step(tanks):
    tank = tanks(kind="shepard", include_walls=True)
    tank.set_state(np.random.default_rng(3), 0.3, 0.0)
    sim, pa = tank.sim, tank.sim.particles
    rng = np.random.default_rng(4)
    pa.rho[:] = 1000.0 + rng.uniform(-5, 5, pa.n)
    before = _by_id(sim, "rho")
    sim.step_count = 3 * EVERY + 1
    sim.after_step()
    np.testing.assert_array_equal(_by_id(sim, "rho"), before)
    sim.step_count = 3 * EVERY
    sim.after_step()
    after = _by_id(sim, "rho")
    fluid = tank.tag0 == FLUID
    assert np.all(after[~fluid] == before[~fluid])
    assert np.std(after[fluid]) < 0.5 * np.std(before[fluid])  # the noise is smoothed


def test_periodic_pass_is_registered_with_engine(tanks):
    sim = tanks(kind="mls", include_walls=True).sim
    assert [(f.__name__, every) for f, _, every in sim._periodic] == [("mls_filter_pass", EVERY)]
    assert "rho_filtered" in sim.particles


def test_none_contributes_no_code():
    plan = build_plan(_config("dam_break", {"kind": "none"}))
    ps = plan.pass_source
    assert "filter_pass" not in ps.source and "rho_filtered" not in ps.source
    assert not [x for x in ps.extra_passes if x.phase == "filters"]
    assert all("filter" not in name for _, name, _ in plan.stages)


@pytest.mark.parametrize("kind", ["shepard", "mls"])
def test_plan_describes_filter_with_interval(kind):
    plan = build_plan(_config("dam_break", {"kind": kind, "every": 7, "include_walls": False}))
    (line,) = [x for x in plan.describe().splitlines() if f"{kind} filter:" in x]
    assert "every 7 steps" in line and "fluid neighbours only" in line
    (spec,) = [x for x in plan.pass_source.extra_passes if x.phase == "filters"]
    assert spec.every == 7 and f"def {kind}_filter_pass(" in plan.pass_source.source
    # the filter is not listed as part of the rates pass
    assert all(kind not in what.lower() for _, name, what in plan.stages if name == "rates")


def test_default_interval_and_validation():
    cfg = _config("dam_break", {"kind": "mls"})
    assert cfg.density_filter.every == 30 and cfg.density_filter.include_walls
    with pytest.raises(ConfigError):
        _config("dam_break", {"kind": "shepard", "every": 0})
    with pytest.raises(ConfigError):
        _config("dam_break", {"kind": "mls", "min_spread": 0.0})


# --- integration ----------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["shepard", "mls"])
def test_dam_break_with_filter_is_stable(kind, tmp_path):
    cfg = _config("dam_break", {"kind": kind, "every": 10}, tmp_path,
                  integrator={"t_end": 0.05}, output={"every": 0.025})
    sim = Simulation(cfg)
    summary = sim.run(progress=False)
    assert summary["stopped"] is None and summary["n_lost"] == 0
    assert summary["steps"] >= 30  # the filter ran at least 3 times
    st_ = sim.stats()
    assert st_.n_bad == 0
    assert 980.0 < st_.rho_min and st_.rho_max < 1030.0
    assert st_.vmax < 2.0  # 0.05 s of free fall: g t ≈ 0.5 m/s
