"""Equations of state (sphkit.physics.eos): Tait and Linear, their inverses and parameters."""

from __future__ import annotations

import math
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from sphkit.physics.eos import (
    EquationOfState,
    Linear,
    Tait,
    linear_density,
    linear_pressure,
    tait_density,
    tait_pressure,
)
from sphkit.plugins import hookimpl, make_plugin_manager
from sphkit.registry import build_registry

C0 = 25.0
RHO0 = 1000.0

# (eos, B = the pressure scale) for every equation tested
EOSES = [
    pytest.param(Tait(gamma=7), id="tait-7"),
    pytest.param(Tait(gamma=7.5), id="tait-7.5"),
    pytest.param(Tait(gamma=1), id="tait-1"),
    pytest.param(Tait(gamma=3, rho0=1.2), id="tait-3-air"),
    pytest.param(Linear(), id="linear"),
    pytest.param(Linear(rho0=850.0), id="linear-850"),
]


def pressure_scale(eos, c0) -> float:
    """B: ρ0 c0²/γ for Tait, ρ0 c0² for Linear (γ = 1)."""
    gamma = eos.gamma if isinstance(eos, Tait) else 1.0
    return eos.rho0 * c0 * c0 / gamma


@pytest.mark.parametrize("eos", EOSES)
@settings(deadline=None, max_examples=200)
@given(frac=st.floats(-0.5, 5.0), c0=st.floats(1.0, 200.0))
def test_pressure_of_density_of_p_is_p(eos, frac, c0):
    B = pressure_scale(eos, c0)
    p = frac * B
    rho = eos.density(p, c0)
    assert rho > 0
    back = float(eos.pressure(rho, c0))
    assert abs(back - p) <= 1e-9 * max(abs(p), B), (p, rho, back)


@pytest.mark.parametrize("eos", EOSES)
@settings(deadline=None, max_examples=200)
@given(ratio=st.floats(0.9, 1.1), c0=st.floats(1.0, 200.0))
def test_density_of_pressure_of_rho_is_rho_near_rho0(eos, ratio, c0):
    rho = ratio * eos.rho0
    back = float(eos.density(eos.pressure(rho, c0), c0))
    assert back == pytest.approx(rho, rel=1e-9)


@pytest.mark.parametrize("eos", EOSES)
def test_pressure_values(eos):
    c0 = C0
    B = pressure_scale(eos, c0)
    assert float(eos.pressure(eos.rho0, c0)) == 0.0
    assert float(eos.density(0.0, c0)) == pytest.approx(eos.rho0, rel=1e-15)
    gamma = eos.gamma if isinstance(eos, Tait) else 1.0
    for ratio in (0.95, 1.0, 1.01, 1.1):
        expected = B * (ratio**gamma - 1.0)
        assert float(eos.pressure(ratio * eos.rho0, c0)) == pytest.approx(expected, rel=1e-12, abs=1e-12 * B)
    # dp/dρ at ρ0 is c0² (the sound speed is c0)
    d = 1e-6 * eos.rho0
    slope = (float(eos.pressure(eos.rho0 + d, c0)) - float(eos.pressure(eos.rho0 - d, c0))) / (2 * d)
    assert slope == pytest.approx(c0 * c0, rel=1e-6)
    # monotone increasing
    rhos = np.linspace(0.8, 1.2, 41) * eos.rho0
    assert np.all(np.diff(eos.pressure(rhos, c0)) > 0)


@pytest.mark.parametrize("eos", EOSES)
def test_vectorised_helpers(eos):
    rhos = np.array([[0.99, 1.0], [1.01, 1.05]]) * eos.rho0
    p = eos.pressure(rhos, C0)
    assert p.shape == (2, 2)
    np.testing.assert_allclose(eos.density(p, C0), rhos, rtol=1e-12)


@pytest.mark.parametrize("gamma", [1, 2, 7, 7.5, 1.4, 15])
def test_tait_params(gamma):
    eos = Tait(gamma=gamma, rho0=998.0)
    ep = eos.params(C0)
    assert ep[0] == 998.0
    assert ep[1] == pytest.approx(998.0 * C0**2 / gamma, rel=1e-15)
    assert ep[3] == C0
    assert ep[2] == gamma
    assert all(type(v) is float for v in (ep[0], ep[1], ep[3]))


def test_integer_gamma_is_passed_to_numba_as_int():
    assert type(Tait(gamma=7).params(10.0)[2]) is int
    assert type(Tait(gamma=7.0).params(10.0)[2]) is int  # YAML may give 7.0
    assert type(Tait(gamma=1).params(10.0)[2]) is int
    assert type(Tait().params(10.0)[2]) is int  # the default γ = 7
    assert type(Tait(gamma=7.5).params(10.0)[2]) is float
    assert Tait(gamma=7.5).params(10.0)[2] == 7.5


def test_jitted_functions_agree_with_int_and_float_gamma():
    """The int-γ specialisation (x**7 by multiplication) equals the float-power formula."""
    ep_int = Tait(gamma=7).params(C0)
    ep_float = ep_int[:2] + (7.0000000001,) + ep_int[3:]
    for ratio in (0.97, 1.0, 1.03):
        rho = ratio * RHO0
        assert tait_pressure(rho, ep_int) == pytest.approx(tait_pressure(rho, ep_float), rel=1e-7, abs=1e-6)
        assert tait_pressure(rho, ep_int) == pytest.approx(ep_int[1] * (ratio**7 - 1.0), rel=1e-12, abs=1e-9)
    assert tait_density(0.0, ep_int) == RHO0
    ep_lin = Linear().params(C0)
    assert ep_lin == (RHO0, C0 * C0, C0)
    assert linear_pressure(1010.0, ep_lin) == pytest.approx(C0 * C0 * 10.0)
    assert linear_density(C0 * C0 * 10.0, ep_lin) == pytest.approx(1010.0)


def test_linear_params():
    ep = Linear(rho0=850.0).params(12.0)
    assert ep == (850.0, 144.0, 12.0)
    assert all(type(v) is float for v in ep)


@pytest.mark.parametrize("cls", [Tait, Linear])
def test_sound_speed_auto_and_explicit(cls):
    assert cls().c0 == "auto" and cls().c0_factor == 10.0
    assert cls().sound_speed(3.0) == pytest.approx(30.0)
    assert cls(c0_factor=20).sound_speed(1.5) == pytest.approx(30.0)
    assert cls(c0="auto", c0_factor=12.5).sound_speed(2.0) == pytest.approx(25.0)
    assert cls(c0=50.0).sound_speed(3.0) == 50.0
    assert cls(c0=50.0, c0_factor=99).sound_speed(3.0) == 50.0


def test_auto_c0_in_a_plan():
    """c0 'auto' in a dam-break plan = c0_factor × √(2 g H) (the case's expected speed)."""
    from sphkit.config.loading import apply_overrides, read_yaml, validate_config
    from sphkit.scheduler import build_plan

    data = read_yaml(Path(__file__).resolve().parents[1] / "configs" / "dam_break.yaml")
    for factor in (10, 15):
        cfg = validate_config(apply_overrides(data, [f"eos.c0_factor={factor}"]))
        plan = build_plan(cfg)
        H, g = cfg.case.column[1], cfg.case.gravity
        assert plan.scales.c0 == pytest.approx(factor * math.sqrt(2 * g * H), rel=1e-12)
    cfg = validate_config(apply_overrides(data, ["eos.c0=77"]))
    assert build_plan(cfg).scales.c0 == 77.0


@pytest.mark.parametrize("bad", [dict(gamma=0.5), dict(gamma=16), dict(rho0=0), dict(rho0=-1),
                                 dict(c0_factor=1.0), dict(c0="fast")])
def test_invalid_parameters_are_rejected(bad):
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        Tait(**bad)


@pytest.mark.parametrize("c0", [0.0, -5.0])
def test_nonpositive_c0_is_rejected(c0):
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        Tait(c0=c0)


@pytest.mark.parametrize("eos", EOSES)
@settings(deadline=None, max_examples=100)
@given(ratio=st.floats(0.8, 1.3), c0=st.floats(1.0, 200.0))
def test_local_sound_speed_is_sqrt_dp_drho(eos, ratio, c0):
    """c(ρ)² = dp/dρ (central difference of the jitted pressure), c(ρ0) = c0."""
    rho = ratio * eos.rho0
    d = 1e-6 * rho
    slope = (float(eos.pressure(rho + d, c0)) - float(eos.pressure(rho - d, c0))) / (2 * d)
    c = float(eos.local_sound_speed(rho, c0))
    assert c * c == pytest.approx(slope, rel=1e-6)
    assert float(eos.local_sound_speed(eos.rho0, c0)) == pytest.approx(c0, rel=1e-15)


def test_tait_sound_speed_exponent_is_int_for_odd_gamma():
    """(γ − 1)/2 is passed as an int where integral (γ = 7: a cube, no pow call)."""
    assert Tait(gamma=7).params(C0)[4] == 3 and type(Tait(gamma=7).params(C0)[4]) is int
    assert Tait(gamma=8).params(C0)[4] == 3.5
    assert type(Tait(gamma=7.5).params(C0)[4]) is float


# --- an equation of state defined outside sphkit.physics.eos (as a plugin would) ----------
@njit(cache=False)
def probe_quadratic_pressure(rho, ep):
    # p = K (ρ − ρ0) + K (ρ − ρ0)²/ρ0; ep = (ρ0, K)
    x = rho - ep[0]
    return ep[1] * (x + x * x / ep[0])


@njit(cache=False)
def probe_quadratic_density(p, ep):
    # the positive root of x²/ρ0 + x − p/K = 0, x = ρ − ρ0
    return ep[0] + 0.5 * ep[0] * (math.sqrt(1.0 + 4.0 * p / (ep[1] * ep[0])) - 1.0)


@njit(cache=False)
def probe_quadratic_sound_speed(rho, ep):
    # dp/dρ = K (1 + 2 (ρ − ρ0)/ρ0)
    return math.sqrt(ep[1] * (1.0 + 2.0 * (rho - ep[0]) / ep[0]))


class ProbeQuadraticEOS(EquationOfState):
    """p = K[(ρ − ρ0) + (ρ − ρ0)²/ρ0], K = c0²: jitted functions live in this test module."""

    kind: Literal["probe_quadratic"] = "probe_quadratic"
    pressure_name: ClassVar[str] = "probe_quadratic_pressure"
    density_name: ClassVar[str] = "probe_quadratic_density"
    sound_speed_name: ClassVar[str] = "probe_quadratic_sound_speed"

    def params(self, c0):
        return (float(self.rho0), float(c0) * float(c0))


class _ProbeEOSPlugin:
    @hookimpl
    def sphkit_add_components(self, registry):
        registry.add(ProbeQuadraticEOS)


def _check_probe_eos(eos):
    c0 = C0
    K = c0 * c0
    rhos = np.array([0.95, 1.0, 1.02, 1.1]) * eos.rho0
    x = rhos - eos.rho0
    np.testing.assert_allclose(eos.pressure(rhos, c0), K * (x + x * x / eos.rho0), rtol=1e-14)
    np.testing.assert_allclose(eos.density(eos.pressure(rhos, c0), c0), rhos, rtol=1e-12)
    np.testing.assert_allclose(eos.local_sound_speed(rhos, c0),
                               np.sqrt(K * (1.0 + 2.0 * x / eos.rho0)), rtol=1e-14)
    assert float(eos.pressure(eos.rho0, c0)) == 0.0


def test_eos_defined_outside_sphkit_unregistered():
    """The Python-side helpers find the jitted functions in the module of the class."""
    _check_probe_eos(ProbeQuadraticEOS(rho0=998.0))


def test_eos_defined_outside_sphkit_registered_through_a_plugin():
    reg = build_registry(make_plugin_manager(load_entry_points=False, extra_plugins=[_ProbeEOSPlugin()]))
    cls = reg.get("eos", "probe_quadratic")
    assert cls is ProbeQuadraticEOS
    _check_probe_eos(cls(rho0=1000.0))


def test_missing_jitted_function_is_named():
    class Misnamed(ProbeQuadraticEOS):
        kind: Literal["probe_misnamed"] = "probe_misnamed"
        pressure_name: ClassVar[str] = "no_such_pressure"

    with pytest.raises(AttributeError, match="no_such_pressure"):
        Misnamed().pressure(1000.0, C0)
