"""Property tests for every registered smoothing kernel (built-ins and installed plugins).

The checks themselves live in :mod:`sphkit.testing.kernels`, so plugin authors run the same
ones on their kernels; here they are parametrised over ``default_registry().kinds("kernel")``
(which includes entry-point plugins such as ``sphkit-lucy``) and dim 1, 2, 3.
"""

from __future__ import annotations

import importlib.metadata
import math
from typing import ClassVar, Literal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from sphkit.physics.kernels import (
    Kernel,
    WendlandC2,
    wendland_c2_1d_w,
    wendland_c2_dwdq,
    wendland_c2_fq,
    wendland_c2_w,
)
from sphkit.registry import default_registry
from sphkit.testing import kernels as kt

DIMS = (1, 2, 3)
BUILTIN_KERNELS = {"cubic_spline", "quintic_spline", "wendland_c2", "wendland_c4"}


KERNEL_CLASSES = default_registry().kinds("kernel")
KINDS = sorted(KERNEL_CLASSES)
CASES = [pytest.param(kind, dim, id=f"{kind}-{dim}d") for kind in KINDS for dim in DIMS]
HYP = settings(deadline=None, max_examples=40)


def _kernel(kind):
    return KERNEL_CLASSES[kind]()


# --- registry ----------------------------------------------------------------------------
def test_builtin_kernels_registered():
    assert BUILTIN_KERNELS <= set(KINDS)


def test_installed_plugin_kernels_registered():
    """Kernels from installed entry-point plugins are tested too (``lucy`` in CI)."""
    try:
        importlib.metadata.distribution("sphkit-lucy")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("sphkit-lucy is not installed")
    assert "lucy" in KINDS


# --- deterministic checks ----------------------------------------------------------------
@pytest.mark.parametrize("kind, dim", CASES)
def test_shape_functions(kind, dim):
    kt.check_shape_functions(_kernel(kind), dim)


@pytest.mark.parametrize("h", [1.0, 0.37])
@pytest.mark.parametrize("kind, dim", CASES)
def test_normalisation(kind, dim, h):
    kt.check_normalisation(_kernel(kind), dim, tol=1e-6, h=h)


@pytest.mark.parametrize("kind, dim", CASES)
def test_compact_support(kind, dim):
    kt.check_compact_support(_kernel(kind), dim)
    kt.check_compact_support(_kernel(kind), dim, h=0.25)


@pytest.mark.parametrize("kind, dim", CASES)
def test_positive_monotone(kind, dim):
    kt.check_positive_monotone(_kernel(kind), dim)


@pytest.mark.parametrize("support_over_dx", kt.LATTICE_SUPPORT_OVER_DX)
@pytest.mark.parametrize("kind, dim", CASES)
def test_lattice_moments(kind, dim, support_over_dx):
    k = _kernel(kind)
    h_over_dx = support_over_dx / k.support
    out = kt.check_lattice_moments(k, dim, h_over_dx)
    assert out["first_moment_max"] < 1e-12
    kt.check_lattice_gradient_moment(k, dim, h_over_dx)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("kind, dim", CASES)
def test_lattice_moments_perturbed(kind, dim, seed):
    k = _kernel(kind)
    h_over_dx = 2.6 / k.support
    out = kt.check_lattice_moments(k, dim, h_over_dx, perturb=0.1, seed=seed)
    assert out["first_moment_max"] > 0.0  # the symmetry really is broken
    kt.check_lattice_gradient_moment(k, dim, h_over_dx, perturb=0.1, seed=seed)


@pytest.mark.parametrize("h_over_dx, m", [(1.3, 0.97392), (2.0, 0.99920)])
def test_wendland_c2_gradient_moment_2d(h_over_dx, m):
    """Reference values of the KGC lattice moment for Wendland C2 in 2-D."""
    M = kt.lattice_gradient_moment(WendlandC2(), 2, h_over_dx)
    np.testing.assert_allclose(M, m * np.eye(2), atol=1e-5)


@pytest.mark.parametrize("kind", KINDS)
def test_run_all_checks(kind):
    report = kt.run_all_checks(_kernel(kind))
    assert sorted(report) == [1, 2, 3]
    for dim in DIMS:
        assert abs(report[dim]["normalisation"] - 1.0) < 1e-6
        assert len(report[dim]["lattice"]) == len(kt.LATTICE_SUPPORT_OVER_DX)


# --- hypothesis-driven -------------------------------------------------------------------
@pytest.mark.parametrize("kind, dim", CASES)
@HYP
@given(data=st.data())
def test_derivative_matches_finite_difference(kind, dim, data):
    k = _kernel(kind)
    h = data.draw(kt.smoothing_lengths(), label="h")
    r = data.draw(kt.radii(k, h), label="r")
    kt.check_derivative(k, dim, r, h)


@pytest.mark.parametrize("kind, dim", CASES)
@HYP
@given(data=st.data())
def test_gradient_matches_finite_difference(kind, dim, data):
    k = _kernel(kind)
    h = data.draw(kt.smoothing_lengths(), label="h")
    xi, xj = data.draw(kt.point_pairs(dim, max_separation=k.support * h), label="pair")
    kt.check_gradient(k, dim, xi, xj, h)


@pytest.mark.parametrize("kind, dim", CASES)
@HYP
@given(data=st.data())
def test_gradient_matches_finite_difference_far_pairs(kind, dim, data):
    k = _kernel(kind)
    h = data.draw(kt.smoothing_lengths(), label="h")
    xi, xj = data.draw(kt.point_pairs(dim), label="pair")
    kt.check_gradient(k, dim, xi, xj, h)


@pytest.mark.parametrize("kind, dim", CASES)
def test_scaling(kind, dim):
    """∫ W dV = 1 and −(1/d)∫ r dW/dr dV = 1 at h from 1e-3 to 100 (Kernel.w/dwdr and the
    params() route of the compiled passes)."""
    report = kt.check_scaling(_kernel(kind), dim)
    assert sorted(report) == sorted(kt.SCALING_H)


# --- the checks catch broken kernels -----------------------------------------------------
@njit(cache=False)
def _bad_dwdq(q):
    return 1.01 * wendland_c2_dwdq(q)


def _python_w(q):
    return wendland_c2_w(q)


class _WrongNorm(WendlandC2):
    kind: Literal["_wrong_norm"] = "_wrong_norm"

    def norm(self, dim):
        return 1.001 * super().norm(dim)


class _WrongNormIn3D(WendlandC2):
    """σ_3 off by 0.1 %; σ_1 and σ_2 right."""

    kind: Literal["_wrong_norm_3d"] = "_wrong_norm_3d"

    def norm(self, dim):
        return (1.001 if dim == 3 else 1.0) * super().norm(dim)


class _WrongPowerOfH(WendlandC2):
    """W = σ_d/h^(d−1)·w(q) in 2-D (and dW/dr = σ_d/h^d·dw/dq): right at h = 1 only."""

    kind: Literal["_wrong_power_of_h"] = "_wrong_power_of_h"

    def params(self, h, dim):
        p = super().params(h, dim)
        return (p[0], p[1], p[2] * h, p[3] * h) if dim == 2 else p

    def w(self, r, h, dim):
        return super().w(r, h, dim) * (h if dim == 2 else 1.0)

    def dwdr(self, r, h, dim):
        return super().dwdr(r, h, dim) * (h if dim == 2 else 1.0)


@njit(cache=False)
def _bad_1d_dwdq(q):
    # the 2-D/3-D derivative paired with the 1-D shape
    return wendland_c2_dwdq(q)


class _WrongDwdqIn1D(WendlandC2):
    """The 1-D Wendland C2 shape with the derivative of the 2-D/3-D shape."""

    kind: Literal["_wrong_dwdq_1d"] = "_wrong_dwdq_1d"

    def shape_functions(self, dim):
        return (wendland_c2_1d_w, _bad_1d_dwdq) if dim == 1 else super().shape_functions(dim)


@njit(cache=False)
def _bad_fq(q):
    return 1.01 * wendland_c2_fq(q)


class _WrongGradientFactor(WendlandC2):
    """Right w and dw/dq, but a gradient factor F(q) 1 % off (what the passes would use)."""

    kind: Literal["_wrong_gradient_factor"] = "_wrong_gradient_factor"

    def gradient_factor(self, dim):
        return None if dim == 1 else _bad_fq


class _WrongDerivative(WendlandC2):
    kind: Literal["_wrong_derivative"] = "_wrong_derivative"

    def shape_functions(self, dim):
        return wendland_c2_w, _bad_dwdq


class _NotJitted(WendlandC2):
    kind: Literal["_not_jitted"] = "_not_jitted"

    def shape_functions(self, dim):
        return _python_w, wendland_c2_dwdq


class _TooSmallSupport(WendlandC2):
    kind: Literal["_too_small_support"] = "_too_small_support"
    support: ClassVar[float] = 1.9


class _NotCompact(Kernel):
    kind: Literal["_not_compact"] = "_not_compact"
    support: ClassVar[float] = 1.8

    def norm(self, dim):
        return WendlandC2().norm(dim)

    def shape_functions(self, dim):
        return wendland_c2_w, wendland_c2_dwdq


def test_gradient_and_scaling_checks_detect_broken_kernels():
    """check_gradient and check_scaling fail for a wrong derivative, a wrong normalisation in
    one dimension and a wrong power of h, and pass where the kernel is right."""
    xi, xj = np.array([0.3, -0.2, 0.5]), np.array([-0.4, 0.1, 0.2])
    # dw/dq 1 % off in every dimension
    for dim in DIMS:
        with pytest.raises(AssertionError, match="central difference of W"):
            kt.check_gradient(_WrongDerivative(), dim, xi[:dim], xj[:dim], 1.0)
    # the wrong derivative in 1-D only
    with pytest.raises(AssertionError, match="from dwdq"):
        kt.check_gradient(_WrongDwdqIn1D(), 1, xi[:1], xj[:1], 0.8)
    for dim in (2, 3):
        kt.check_gradient(_WrongDwdqIn1D(), dim, xi[:dim], xj[:dim], 0.8)
    # dw/dq right, gradient factor wrong
    with pytest.raises(AssertionError, match="from gradient_factor"):
        kt.check_gradient(_WrongGradientFactor(), 2, xi[:2], xj[:2], 1.0)
    kt.check_gradient(_WrongGradientFactor(), 1, xi[:1], xj[:1], 1.0)
    # σ_3 wrong: scaling fails in 3-D only
    with pytest.raises(AssertionError, match="∫ W dV"):
        kt.check_scaling(_WrongNormIn3D(), 3)
    kt.check_scaling(_WrongNormIn3D(), 1)
    kt.check_scaling(_WrongNormIn3D(), 2)
    # σ_2/h^(d−1): invisible at h = 1, caught at the other h
    kt.check_normalisation(_WrongPowerOfH(), 2, h=1.0)
    kt.check_scaling(_WrongPowerOfH(), 2, hs=(1.0,))
    with pytest.raises(AssertionError, match=r"∫ W dV.*h = 0\.37"):
        kt.check_scaling(_WrongPowerOfH(), 2, hs=(1.0, 0.37))
    kt.check_scaling(_WrongPowerOfH(), 3)
    # the correct kernel passes both
    for dim in DIMS:
        kt.check_gradient(WendlandC2(), dim, xi[:dim], xj[:dim], 0.8)
        kt.check_scaling(WendlandC2(), dim)


def test_checks_detect_broken_kernels():
    with pytest.raises(AssertionError, match="∫W dV"):
        kt.check_normalisation(_WrongNorm(), 2)
    with pytest.raises(AssertionError, match="central difference"):
        kt.check_derivative(_WrongDerivative(), 3, 1.0, 1.0)
    with pytest.raises(AssertionError, match="not a numba-jitted"):
        kt.check_shape_functions(_NotJitted(), 2)
    with pytest.raises(AssertionError, match="not 0"):
        kt.check_compact_support(_TooSmallSupport(), 2)
    with pytest.raises(AssertionError, match="not 0"):
        kt.check_compact_support(_NotCompact(), 1)
    with pytest.raises(AssertionError, match="Σ V W"):
        kt.check_lattice_moments(_WrongNorm(), 2, 2.0, tol=1e-4)
    with pytest.raises(ValueError, match="no default lattice tolerance"):
        kt.check_lattice_moments(WendlandC2(), 2, 0.9)
    assert math.isclose(kt.check_normalisation(WendlandC2(), 3), 1.0, abs_tol=1e-12)
