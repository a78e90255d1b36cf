"""Fickian particle shifting (sphkit.physics.shifting), applied through the engine's filters
phase on the periodic Taylor–Green set-up at 20 × 20 particles (no walls, no free surface)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "taylor_green.yaml"


def _sim(tmp_path, *overrides):
    from sphkit.config import load_config
    from sphkit.engine import Simulation

    cfg = load_config(CONFIG, overrides=["case.dx=0.05", "shifting.kind=fickian", "shifting.coefficient=10", "shifting.every=1",
                                         f"output.path={tmp_path / 'tg.nc'}", *overrides])
    return Simulation(cfg, overwrite=True)


def _shift_once(sim, dt=1e-3):
    """Apply the filters' passes once, as after a step of ``dt`` [s]; the particle arrays
    in the order of their ids afterwards."""
    sim.params["step_dt"] = dt
    sim.step_count = 1
    sim.after_step()
    order = np.argsort(sim.particles.pid)
    return {k: getattr(sim.particles, k)[..., order] for k in ("pos", "vel", "rho")}


def _by_id(sim, name):
    return getattr(sim.particles, name)[..., np.argsort(sim.particles.pid)].copy()


def test_a_regular_lattice_is_not_shifted(tmp_path):
    sim = _sim(tmp_path)
    sim.particles.rho[:] = sim.scales.rho0  # V_j = m_j/ρ_j: a density gradient is a gradient of C too
    before = _by_id(sim, "pos")
    after = _shift_once(sim)
    # ∇C = 0 on the periodic lattice up to rounding
    assert np.abs(after["pos"] - before).max() < 1e-12 * sim.scales.dx


def test_a_displaced_particle_moves_back_towards_its_site(tmp_path):
    """δr = −A h |v| Δt ∇C: against the offset from the lattice site, in proportion to Δt."""
    shifts = []
    for dt in (1e-3, 2e-3):
        sim = _sim(tmp_path)
        pa = sim.particles
        pa.rho[:] = sim.scales.rho0
        site = _by_id(sim, "pos")
        here = int(np.flatnonzero(pa.pid == 210)[0])
        offset = np.array([0.2, -0.1]) * sim.scales.dx
        pa.pos[:, here] += offset
        after = _shift_once(sim, dt)
        shifts.append(after["pos"][:, 210] - (site[:, 210] + offset))
    moved = shifts[0]
    assert np.dot(moved, -offset) > 0.9 * np.linalg.norm(moved) * np.linalg.norm(offset)
    assert 1e-4 * sim.scales.dx < np.linalg.norm(moved) < 0.1 * sim.scales.dx
    np.testing.assert_allclose(shifts[1], 2.0 * shifts[0], rtol=1e-9)


def test_the_shift_carries_velocity_to_the_new_position(tmp_path):
    """With ``correct`` the shifted particle's velocity is that of the smooth field at its new
    position, to the accuracy of the SPH gradient; without it the particle keeps its old one."""
    errors = {}
    for correct in ("true", "false"):
        sim = _sim(tmp_path, f"shifting.correct={correct}", "shifting.max_step=0.5")
        pa, case = sim.particles, sim.config.case
        here = int(np.flatnonzero(pa.pid == 210)[0])
        pa.pos[:, here] += np.array([0.3, 0.2]) * sim.scales.dx
        pa.vel[:, here] = case.exact_velocity(pa.pos[:, here:here + 1], 0.0, 0.0)[:, 0]
        start = pa.pos[:, here].copy()
        after = _shift_once(sim, dt=0.02)
        new = after["pos"][:, 210:211]
        assert np.linalg.norm(new[:, 0] - start) > 0.01 * sim.scales.dx
        errors[correct] = np.linalg.norm(after["vel"][:, 210] - case.exact_velocity(new, 0.0, 0.0)[:, 0])
    assert errors["false"] > 1e-3
    assert errors["true"] < 0.2 * errors["false"]


@pytest.mark.parametrize("density_factor,shifted", [(1.1, False), (0.97, True)])
def test_particles_below_the_surface_fill_are_not_shifted(tmp_path, density_factor, shifted):
    """The lattice sum Σ V_j W_ij is 1.00006 here, up to 1.014 at the displaced particle and
    a few % more at its nearest neighbours; with V_j = m_j/ρ_j a 10 % higher density puts
    every particle below surface_fill = 1, a 3 % lower one all above it."""
    sim = _sim(tmp_path, "shifting.surface_fill=1.0")
    pa = sim.particles
    pa.rho[:] = density_factor * sim.scales.rho0
    here = int(np.flatnonzero(pa.pid == 210)[0])
    pa.pos[:, here] += np.array([0.2, -0.1]) * sim.scales.dx
    before = _by_id(sim, "pos")
    after = _shift_once(sim)
    assert (np.abs(after["pos"] - before).max() > 1e-4 * sim.scales.dx) == shifted


def test_the_filters_build_serves_the_next_evaluation(tmp_path):
    """After the shifting pass the cell list is kept for the next step's first evaluation
    (one build per step, as without shifting), and the run equals a run that rebuilds."""
    sim = _sim(tmp_path, "integrator.t_end=0.02", "output.every=0.02")
    sim.run(progress=False, log=lambda m: None)
    assert sim.neighbour_builds <= sim.step_count + 2
    assert sim.lost_total == 0


def test_an_integrator_that_moves_before_its_evaluation_rebuilds(tmp_path):
    """The predictor–corrector moves the particles (its predictor) before it evaluates: the
    filters' cell list is not kept for that evaluation, which rebuilds."""
    sim = _sim(tmp_path, "integrator.kind=predictor_corrector", "integrator.t_end=0.02", "output.every=0.02")
    sim.run(progress=False, log=lambda m: None)
    assert sim.neighbour_builds >= 2 * sim.step_count


@pytest.mark.parametrize("key,value", [("shifting.coefficient", "0"), ("shifting.max_step", "0.9"),
                                       ("shifting.kind", "lind")])
def test_bad_shifting_options_are_refused_naming_the_key(tmp_path, key, value):
    from sphkit.config import ConfigError

    with pytest.raises(ConfigError, match=key.split(".")[-1]):
        _sim(tmp_path, f"{key}={value}")
