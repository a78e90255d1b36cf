"""Artificial viscosity (``sphkit.physics.viscosity``): Π_ij with c̄ = c0 or the local mean
½(c_i + c_j), in the jitted function and through the generated rates pass."""

from __future__ import annotations

import math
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


@pytest.mark.slow  # ~20 s of compilation: in CI's slow step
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


# --- laminar viscosity (Morris, Fox & Zhu 1997; Lo & Shao 2002) ---------------------------

def _block(dim, visc, n_inner):
    from sphkit.testing.scenes import BlockScene

    return BlockScene(dim, {"viscosity": visc}, n_inner=n_inner)


_N_INNER = {2: 24, 3: 10}
_LAMINAR_SCENES: dict = {}


def _laminar_scenes(dim):
    """(inviscid, laminar ν = NU_TEST) block scenes of ``dim``: one lattice block of fluid,
    no walls, no gravity, Wendland C2 at h = 1.3 dx, dx = 0.02 m."""
    if dim not in _LAMINAR_SCENES:
        _LAMINAR_SCENES[dim] = (_block(dim, {"kind": "none"}, _N_INNER[dim]),
                                _block(dim, {"kind": "laminar", "nu": NU_TEST}, _N_INNER[dim]))
    return _LAMINAR_SCENES[dim]


NU_TEST = 1.0e-3  # [m² s-1]


def _viscous_acc(dim, **state):
    """dv/dt of the laminar term alone (laminar run − inviscid run, same state), by permanent
    id, (n, d); and the scene."""
    none, lam = _laminar_scenes(dim)
    out = []
    for sc in (none, lam):
        sc.set_state(**state)
        sc.evaluate()
        out.append(sc.by_id("acc").copy())
    return out[1] - out[0], lam


def _random_state(dim, seed, drho):
    """Density ρ0 (1 ± ``drho``) and velocity N(0, 0.3 m s-1) per particle, by permanent id,
    the same for every scene of ``dim`` (keyword arguments of ``set_state``)."""
    n = _laminar_scenes(dim)[0].pos0.shape[1]
    rng = np.random.default_rng(seed)
    rho = 1000.0 * (1.0 + drho * rng.uniform(-1.0, 1.0, n))
    vel = rng.normal(0.0, 0.3, size=(dim, n))
    return {"density": rho, "velocity": lambda pos: vel}


@settings(deadline=None, max_examples=200)
@given(xdotgrad=st.floats(-1e5, 0.0), r2=st.floats(0.0, 4e-3), rho_i=st.floats(900.0, 1100.0),
       rho_j=st.floats(900.0, 1100.0), nu=st.floats(0.0, 1e-2))
def test_laminar_factor_is_the_morris_lo_shao_coefficient(xdotgrad, r2, rho_i, rho_j, nu):
    from sphkit.physics.viscosity import Laminar, laminar_factor

    h = 0.026
    lp = Laminar(nu=nu).params(h, 20.0)
    s = laminar_factor(xdotgrad, r2, rho_i + rho_j, lp)
    assert s == pytest.approx(4.0 * nu * xdotgrad / ((rho_i + rho_j) * (r2 + 0.01 * h * h)), rel=1e-12, abs=1e-300)
    assert s <= 0.0  # x_ij·∇_i W_ij = r dW/dr ≤ 0: the term opposes v_ij


# the 3-D case compiles a pass of its own (~17 s cold): in CI's slow step
@pytest.mark.parametrize("dim", [2, pytest.param(3, marks=pytest.mark.slow)])
def test_laminar_shear_wave_decays_at_nu_k2(dim):
    """A shear wave v_x = U sin(k y) (divergence free), λ = 2π/k = 20 dx: the laminar term
    gives dv_x/dt = −ν k² v_x, the decay rate of the wave in a viscous fluid. On the lattice
    (Wendland C2, h = 1.3 dx, interior particles with a full support) the least-squares ratio
    of the SPH rate to −ν k² v_x measured 0.951 (2-D) and 0.959 (3-D). The shortfall is the
    discretisation (the lattice sum of the Laplacian with few neighbours, and η² = 0.01 h²):
    in 2-D 0.919 / 0.951 / 0.960 at λ = 10 / 20 / 40 dx, 0.958 / 0.978 at h = 2 dx and
    λ = 20 / 40 dx. The test allows 0.92–1.0, so a factor 2 or a wrong sign fails. The
    transverse rate is zero (≤ 1e-9 of the axial one) and a uniform shift of the velocity
    changes nothing."""
    dx = 0.02
    k = 2.0 * math.pi / (20 * dx)
    U = 0.1

    def shear(pos, shift=0.0):
        v = np.zeros_like(pos)
        v[0] = U * np.sin(k * pos[1]) + shift
        v[1] = 0.5 * shift
        return v

    acc, sc = _viscous_acc(dim, velocity=shear)
    inner = sc.interior()
    v = shear(sc.pos0)[0][inner]
    a = acc[inner, 0]
    ratio = float(np.dot(a, -NU_TEST * k * k * v) / np.dot(NU_TEST * k * k * v, NU_TEST * k * k * v))
    assert 0.92 < ratio < 1.0, ratio
    scale = np.abs(a).max()
    assert scale > 0.5 * NU_TEST * k * k * U
    assert np.abs(acc[inner, 1:]).max() < 1e-9 * scale
    shifted, _ = _viscous_acc(dim, velocity=lambda p: shear(p, shift=0.3))
    np.testing.assert_allclose(shifted[inner], acc[inner], rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("dim", [2, 3])
def test_laminar_term_vanishes_for_uniform_velocity(dim):
    """Uniform velocity on a jittered block with random masses and densities: v_ij = 0 for
    every pair, so the laminar term adds nothing."""
    def uniform(pos):
        return np.tile(np.array([0.7, -0.4, 0.2][:dim])[:, None], (1, pos.shape[1]))

    acc, _ = _viscous_acc(dim, seed=5, jitter=0.2, volume_noise=0.1,
                          density=lambda pos: 1000.0 + 20.0 * np.sin(7.0 * pos[0]), velocity=uniform)
    assert np.abs(acc).max() < 1e-12


@pytest.mark.parametrize("dim", [2, 3])
def test_laminar_term_conserves_momentum(dim):
    """Random velocities, densities and masses on a jittered block: the pair force
    m_i m_j s_ij v_ij is antisymmetric, so Σ_i m_i dv_i/dt of the laminar term is zero (to
    rounding, 1e-10 of Σ_i m_i |dv_i/dt|), while the term itself is not small."""
    acc, sc = _viscous_acc(dim, seed=7, jitter=0.25, volume_noise=0.2, **_random_state(dim, 11, 0.05))
    m = sc.by_id("mass")
    total = (m[:, None] * acc).sum(axis=0)
    gross = (m[:, None] * np.abs(acc)).sum(axis=0)
    assert gross.min() > 1.0
    assert np.abs(total).max() < 1e-10 * gross.max()


def test_laminar_rates_match_a_direct_pair_sum():
    """The compiled term equals Σ_j m_j 4ν (x_ij·∇_i W_ij) v_ij / ((ρ_i + ρ_j)(r² + 0.01 h²))
    summed here in numpy (Wendland C2, 2-D, jittered block, random state)."""
    from sphkit.physics.kernels import wendland_c2_dwdq

    acc, sc = _viscous_acc(2, seed=3, jitter=0.2, volume_noise=0.1, **_random_state(2, 2, 0.03))
    pos, vel, rho, m = sc.by_id("pos").T, sc.by_id("vel").T, sc.by_id("rho"), sc.by_id("mass")
    h = sc.h
    sigma = 7.0 / (4.0 * math.pi) / h**2
    inner = np.flatnonzero(sc.interior())[::7]
    for i in inner:
        x_ij = pos[:, i:i + 1] - pos
        r = np.sqrt((x_ij**2).sum(axis=0))
        near = (r > 0) & (r < 2.0 * h)
        dwdr = np.array([wendland_c2_dwdq(q) for q in r[near] / h]) * sigma / h
        xdotgrad = r[near] * dwdr
        s = 4.0 * NU_TEST * xdotgrad / ((rho[i] + rho[near]) * (r[near] ** 2 + 0.01 * h * h))
        ref = ((m[near] * s)[None, :] * (vel[:, i:i + 1] - vel[:, near])).sum(axis=1)
        np.testing.assert_allclose(acc[i], ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_laminar_is_compiled_only_when_chosen_and_adds_to_artificial():
    """Default and artificial configs generate no laminar code; ``laminar`` with ν = 0 and
    α > 0 generates exactly the artificial kind's rates pass; ``nu`` and ``alpha`` enter the
    viscous time step as ν + α h c0/(2(d + 2))."""
    from sphkit.scheduler import build_plan

    def rates_source(*overrides):
        plan = build_plan(load_config(DAM, list(overrides)))
        src = plan.pass_source.source
        return plan, src[src.index("def rates_pass"):]

    plan_art, art = rates_source()
    assert "lam_" not in art
    plan_mix, mix = rates_source("viscosity.kind=laminar", "viscosity.nu=0", "viscosity.alpha=0.1")
    assert mix == art
    # the dam-break config's alpha = 0.1 carries over to the laminar kind unless set to 0
    plan_lam, lam = rates_source("viscosity.kind=laminar", "viscosity.nu=2e-4", "viscosity.alpha=0")
    assert "lam_factor" in lam and "visc_pi" not in lam
    s = plan_lam.scales
    assert s.nu == pytest.approx(2e-4)
    plan_both, _ = rates_source("viscosity.kind=laminar", "viscosity.nu=2e-4", "viscosity.alpha=0.1")
    assert plan_both.scales.nu == pytest.approx(2e-4 + plan_art.scales.nu, rel=1e-12)
    assert plan_art.scales.nu == pytest.approx(0.1 * s.h * s.c0 / 8.0, rel=1e-12)


def test_laminar_plus_alpha_is_the_sum_of_both_terms():
    """``laminar`` with ν and α gives the laminar term plus the artificial kind's Π_ij with
    that α (dam-break scene with its walls, random velocities)."""
    rng = np.random.default_rng(8)
    ref = _sim("viscosity.kind=none")
    vel = rng.normal(0.0, 0.5, size=(2, ref.particles.n))
    a_none, fluid = _rates_at(ref, 1000.0, vel)
    a_art, _ = _rates_at(_sim("viscosity.alpha=0.1"), 1000.0, vel)
    a_lam, _ = _rates_at(_sim("viscosity.kind=laminar", "viscosity.nu=1e-3", "viscosity.alpha=0"), 1000.0, vel)
    a_both, _ = _rates_at(_sim("viscosity.kind=laminar", "viscosity.nu=1e-3", "viscosity.alpha=0.1"), 1000.0, vel)
    expect = a_none + (a_art - a_none) + (a_lam - a_none)
    scale = np.abs(a_lam - a_none)[:, fluid].max()
    assert scale > 0.1
    np.testing.assert_allclose(a_both[:, fluid], expect[:, fluid], rtol=0, atol=1e-9 * np.abs(a_art).max())
