"""sphkit's kernel property checks, run on the Lucy kernel."""

import numpy as np
import pytest

from sphkit.physics.kernels import WendlandC2
from sphkit.testing.kernels import run_all_checks

LucyKernel = pytest.importorskip(
    "sphkit_lucy", reason="sphkit-lucy is not installed (pip install -e plugins/sphkit-lucy)"
).LucyKernel


def test_run_all_checks():
    report = run_all_checks(LucyKernel())
    for dim in (1, 2, 3):
        assert abs(report[dim]["normalisation"] - 1.0) < 1e-6


@pytest.mark.parametrize("dim, sigma", [(1, 5 / 4), (2, 5 / np.pi), (3, 105 / (16 * np.pi))])
def test_normalisation_constants(dim, sigma):
    assert LucyKernel().norm(dim) == pytest.approx(sigma, rel=1e-15)


def test_equals_1d_wendland_c2_at_twice_h():
    """In 1-D, Wendland C2 (support 2h) is the Lucy kernel with h doubled."""
    r = np.linspace(0.0, 1.2, 121)
    np.testing.assert_allclose(LucyKernel().w(r, 1.0, 1), WendlandC2().w(r, 0.5, 1), rtol=1e-13)
    np.testing.assert_allclose(
        LucyKernel().dwdr(r, 1.0, 1), WendlandC2().dwdr(r, 0.5, 1), rtol=1e-13, atol=1e-15
    )


def test_registered_through_entry_point():
    import importlib.metadata

    eps = importlib.metadata.entry_points(group="sphkit")
    assert any(ep.name == "lucy" and ep.value == "sphkit_lucy" for ep in eps)
