"""Lucy (1977) quartic kernel as an sphkit plugin (slot ``kernel``, kind ``lucy``).

Lucy, L. B. (1977), "A numerical approach to the testing of the fission hypothesis",
Astron. J. 82:1013. With q = r/h and support 1·h (note: h is the *support radius* here, not
half of it as for the cubic spline or the Wendland kernels in :mod:`sphkit.physics.kernels`):

    W(r, h) = σ_d / h^d · (1 + 3q)(1 − q)^3   for q < 1, else 0,
    σ_1 = 5/4,  σ_2 = 5/π,  σ_3 = 105/(16π).

The normalisations follow from ∫_0^1 (1+3q)(1−q)^3 q^(d−1) dq = 2/5, 1/10, 1/28
(the measure is 2, 2πq, 4πq² in 1-D, 2-D, 3-D); ``sphkit.testing.kernels.check_normalisation``
verifies them numerically.

Because the support is h (not 2h), pick ``h_factor`` about twice as large as for a 2h-support
kernel to get the same number of neighbours, e.g. ``h_factor: 2.6`` for the 2.6·dx support
radius of a Wendland C2 kernel at h = 1.3·dx.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

from numba import njit

from sphkit.physics.kernels import Kernel
from sphkit.plugins import hookimpl

__version__ = "0.1.0"

# The same options as the built-in kernels: the scheduler inlines these into its passes.
JIT = dict(cache=True, error_model="numpy", fastmath=False, inline="always")


@njit(**JIT)
def lucy_w(q):
    # (1 + 3q)(1 - q)^3
    if q >= 1.0:
        return 0.0
    t = 1.0 - q
    return (1.0 + 3.0 * q) * t * t * t


@njit(**JIT)
def lucy_dwdq(q):
    # d/dq = 3(1 - q)^3 - 3(1 + 3q)(1 - q)^2 = -12 q (1 - q)^2
    if q >= 1.0:
        return 0.0
    t = 1.0 - q
    return -12.0 * q * t * t


class LucyKernel(Kernel):
    """Lucy (1977) quartic kernel, support 1·h; σ = 5/4, 5/π, 105/(16π)."""

    kind: Literal["lucy"] = "lucy"
    support: ClassVar[float] = 1.0

    def norm(self, dim):
        return {1: 5.0 / 4.0, 2: 5.0 / math.pi, 3: 105.0 / (16.0 * math.pi)}[dim]

    def shape_functions(self, dim):
        # The same shape in every dimension; only σ_d changes.
        return lucy_w, lucy_dwdq


@hookimpl
def sphkit_add_components(registry):
    registry.add(LucyKernel)
