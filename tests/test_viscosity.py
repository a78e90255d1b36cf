"""Artificial viscosity (``sphkit.physics.viscosity``): Π_ij with c̄ = c0 or the local mean
½(c_i + c_j), in the jitted function and through the generated rates pass."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sphkit.config import load_config
from sphkit.particles import FLUID
from sphkit.physics.viscosity import Artificial, artificial_pi, artificial_pi_local

ROOT = Path(__file__).resolve().parents[1]
DAM = ROOT / "configs" / "dam_break.yaml"


@settings(deadline=None, max_examples=200)
@given(vdotr=st.floats(-5.0, 5.0), r2=st.floats(0.0, 4e-3), rhobar=st.floats(900.0, 1100.0),
       cbar=st.floats(1.0, 200.0), alpha=st.floats(0.0, 1.0), beta=st.floats(0.0, 2.0))
def test_local_pi_is_reference_pi_with_c0_replaced_by_cbar(vdotr, r2, rhobar, cbar, alpha, beta):
    h = 0.026
    ref = artificial_pi(vdotr, r2, rhobar, (alpha * cbar, beta, h, 0.01 * h * h))
    loc = artificial_pi_local(vdotr, r2, rhobar, cbar, (alpha, beta, h, 0.01 * h * h))
    assert loc == pytest.approx(ref, rel=1e-12, abs=1e-300)
    if vdotr >= 0.0:
        assert loc == 0.0  # separating pairs are not damped


def _sim(*overrides):
    from sphkit.engine import Simulation

    return Simulation(load_config(DAM, ["run.threads=1", "output.path=unused.nc", *overrides]))


def _rates_at(sim, rho, vel_of_pid):
    """Rates of one evaluation with every density = ``rho`` and fluid velocity by pid."""
    pa = sim.particles
    pa.rho[:] = rho
    fl = pa.tag == FLUID
    pa.vel[:, fl] = vel_of_pid[:, pa.pid[fl]]
    sim.evaluate()
    pa = sim.particles
    acc = np.empty_like(pa.acc)
    acc[:, pa.pid] = pa.acc
    return acc, pa.pid[pa.tag == FLUID]


def test_local_sound_speed_in_the_rates_pass():
    """With every density at ρ = ρ0·2^(1/3) (Tait γ = 7: c = 2 c0 for every particle) the
    local-c̄ viscous acceleration is twice the c0 one: a_local − a_inviscid = 2 (a_c0 − a_inviscid)
    (β = 0, so Π is linear in c̄); the pressure term is the same in all three runs."""
    rng = np.random.default_rng(3)
    ref = _sim()
    n = ref.particles.n
    vel = rng.normal(0.0, 0.5, size=(2, n))
    rho = 1000.0 * 2.0 ** (1.0 / 3.0)
    a_ref, fluid = _rates_at(ref, rho, vel)
    a_none, _ = _rates_at(_sim("viscosity.kind=none"), rho, vel)
    loc = _sim("viscosity.sound_speed=local")
    assert "½(c_i + c_j)" in loc.plan.describe() and "eos_sound_speed" in loc.plan.pass_source.source
    a_loc, _ = _rates_at(loc, rho, vel)
    visc_ref = (a_ref - a_none)[:, fluid]
    visc_loc = (a_loc - a_none)[:, fluid]
    scale = np.abs(visc_ref).max()
    assert scale > 1.0  # the random velocities make Π matter
    np.testing.assert_allclose(visc_loc, 2.0 * visc_ref, rtol=0, atol=1e-9 * scale)


def test_local_sound_speed_at_rho0_equals_reference():
    """At ρ = ρ0 (c = c0 everywhere) both settings give the same rates."""
    rng = np.random.default_rng(4)
    ref = _sim()
    vel = rng.normal(0.0, 0.5, size=(2, ref.particles.n))
    a_ref, fluid = _rates_at(ref, 1000.0, vel)
    a_loc, _ = _rates_at(_sim("viscosity.sound_speed=local"), 1000.0, vel)
    np.testing.assert_allclose(a_loc[:, fluid], a_ref[:, fluid], rtol=0, atol=1e-10 * np.abs(a_ref).max())


def test_local_sound_speed_needs_an_eos_that_defines_it():
    from sphkit.physics.eos import Tait
    from sphkit.physics.wcsph import generate
    from sphkit.scheduler import build_plan

    class NoSoundSpeed(Tait):
        sound_speed_name = ""

    plan = build_plan(load_config(DAM, ["viscosity.sound_speed=local"]))
    comps = dict(plan.components, eos=NoSoundSpeed())
    terms = Artificial(sound_speed="local").wcsph_terms(plan.scales)
    with pytest.raises(ValueError, match="local sound speed"):
        generate(comps, 2, terms)


def test_bad_sound_speed_is_rejected_with_the_key():
    from sphkit.config import ConfigError

    with pytest.raises(ConfigError, match="viscosity.sound_speed"):
        load_config(DAM, ["viscosity.sound_speed=fast"])
