"""Property checks for smoothing kernels (slot ``kernel``), reusable by plugin authors.

Every ``check_*`` function raises :class:`AssertionError` with a readable message when the
property does not hold, and otherwise returns what it measured (so the numbers can be printed
or reported). ``run_all_checks(kernel)`` runs all of them in 1-D, 2-D and 3-D::

    from sphkit.testing.kernels import run_all_checks
    from my_plugin import MyKernel

    def test_my_kernel():
        run_all_checks(MyKernel())

Conventions are those of :mod:`sphkit.physics.kernels`: q = r/h, W(r, h) = σ_d/h^d · w(q),
support radius ``kernel.support``·h. Kernels are evaluated through the public helpers
:meth:`Kernel.w` and :meth:`Kernel.dwdr`; :func:`check_shape_functions` checks separately that
the jitted shape functions, their names and :meth:`Kernel.params` (what the compiled passes use)
agree with those helpers.

Lattice checks use a square/cubic lattice of spacing dx = 1, particle volumes V_j = dx^d = 1,
and the particle i at the origin (its own term j = i included in the sums). Their tolerances
depend on the support radius in units of dx, R/dx = ``kernel.support``·h/dx, not on h/dx
alone, so that a kernel with support 1·h (Lucy) or 3·h (quintic spline) is judged like a
2·h-support kernel with the same number of neighbours; see :func:`lattice_tolerances`.
"""

from __future__ import annotations

import importlib
import itertools
import math

import numpy as np

DIMS = (1, 2, 3)

#: Support radii R/dx (= support·h/dx) at which :func:`run_all_checks` tests lattice sums;
#: for a kernel with support 2h these are h/dx = 1.2, 1.3 and 2.0.
LATTICE_SUPPORT_OVER_DX = (2.4, 2.6, 4.0)


# --- evaluation helpers ------------------------------------------------------------------
def _W(kernel, r, h, dim) -> np.ndarray:
    return np.asarray(kernel.w(np.asarray(r, dtype=np.float64), h, dim), dtype=np.float64)


def _dWdr(kernel, r, h, dim) -> np.ndarray:
    return np.asarray(kernel.dwdr(np.asarray(r, dtype=np.float64), h, dim), dtype=np.float64)


def _name(kernel, dim) -> str:
    return f"{type(kernel).__name__} (kind {type(kernel).kind_name()!r}, {dim}-D)"


def _radial_measure(r: np.ndarray, dim: int) -> np.ndarray:
    """dV/dr of a ball of radius r: 2, 2πr, 4πr²."""
    if dim == 1:
        return np.full_like(r, 2.0)
    if dim == 2:
        return 2.0 * math.pi * r
    if dim == 3:
        return 4.0 * math.pi * r * r
    raise ValueError(f"dim must be 1, 2 or 3, not {dim!r}")


def kernel_gradient(kernel, dim: int, xi, xj, h: float) -> np.ndarray:
    """∇_i W_ij = dW/dr(r_ij) · (x_i − x_j)/r_ij, and 0 for r_ij = 0 [1/m^(d+1)]."""
    xij = np.asarray(xi, dtype=np.float64) - np.asarray(xj, dtype=np.float64)
    r = math.sqrt(float(np.dot(xij, xij)))
    if r == 0.0:
        return np.zeros(dim)
    return float(_dWdr(kernel, r, h, dim)) * xij / r


# --- checks ------------------------------------------------------------------------------
def check_shape_functions(kernel, dim: int, h: float = 0.7) -> dict:
    """The pieces the compiled passes use are consistent.

    * ``shape_functions(dim)`` returns two numba dispatchers that can be called from jitted
      code and agree with :meth:`Kernel.w` / :meth:`Kernel.dwdr`;
    * ``shape_names(dim)`` names them in one of the ``jit_sources()`` modules (the scheduler
      imports them from there by name);
    * ``params(h, dim)`` is ``(1/h, support·h, σ_d/h^d, σ_d/h^(d+1))``.
    """
    from numba import njit
    from numba.core.dispatcher import Dispatcher

    name = _name(kernel, dim)
    w, dwdq = kernel.shape_functions(dim)
    for label, f in (("w", w), ("dwdq", dwdq)):
        assert isinstance(f, Dispatcher), (
            f"{name}: shape function {label} is {f!r}, not a numba-jitted function "
            f"(decorate it with @numba.njit)"
        )
    names = kernel.shape_names(dim)
    modules = [importlib.import_module(m) for m in kernel.jit_sources()]
    for label, f, fname in (("w", w, names[0]), ("dwdq", dwdq, names[1])):
        found = [m.__name__ for m in modules if getattr(m, fname, None) is f]
        assert found, (
            f"{name}: shape function {label} is named {fname!r}, but no module in "
            f"jit_sources() = {kernel.jit_sources()} has it under that name; define the "
            f"jitted functions at module level in the component's module"
        )

    q = np.linspace(0.0, 1.1 * kernel.support, 23)
    jw, jd = _jit_probe(njit)(w, dwdq, q)
    s = kernel.norm(dim)
    np.testing.assert_allclose(
        s / h**dim * jw, _W(kernel, q * h, h, dim), rtol=1e-13, atol=0.0,
        err_msg=f"{name}: jitted w(q) and Kernel.w disagree",
    )
    np.testing.assert_allclose(
        s / h ** (dim + 1) * jd, _dWdr(kernel, q * h, h, dim), rtol=1e-13, atol=0.0,
        err_msg=f"{name}: jitted dwdq(q) and Kernel.dwdr disagree",
    )

    p = kernel.params(h, dim)
    expected = (1.0 / h, kernel.support * h, s / h**dim, s / h ** (dim + 1))
    assert len(p) == 4 and np.allclose(p, expected, rtol=1e-14, atol=0.0), (
        f"{name}: params({h}, {dim}) = {p}, expected (1/h, support·h, σ/h^d, σ/h^(d+1)) = "
        f"{expected}"
    )
    assert s > 0.0 and math.isfinite(s), f"{name}: norm({dim}) = {s} is not a positive number"
    return {"norm": s, "names": names}


_PROBE = None


def _jit_probe(njit):
    global _PROBE
    if _PROBE is None:

        @njit
        def probe(w, dwdq, q):
            a = np.empty_like(q)
            b = np.empty_like(q)
            for k in range(q.size):
                a[k] = w(q[k])
                b[k] = dwdq(q[k])
            return a, b

        _PROBE = probe
    return _PROBE


def check_normalisation(kernel, dim: int, tol: float = 1e-6, h: float = 1.0,
                        n: int = 200_000) -> float:
    """∫ W dV = 1, by composite Simpson quadrature over r ∈ [0, support·h] with ``n``
    intervals (radial measure 2, 2πr, 4πr²). Returns the integral."""
    if n % 2:
        n += 1
    R = kernel.support * h
    r = np.linspace(0.0, R, n + 1)
    f = _W(kernel, r, h, dim) * _radial_measure(r, dim)
    dr = R / n
    integral = dr / 3.0 * (f[0] + f[-1] + 4.0 * f[1:-1:2].sum() + 2.0 * f[2:-1:2].sum())
    assert abs(integral - 1.0) < tol, (
        f"{_name(kernel, dim)}: ∫W dV = {integral:.12g} (h = {h}), off from 1 by "
        f"{integral - 1.0:.3e} (tolerance {tol:g}); check norm({dim}) = {kernel.norm(dim)!r}"
    )
    return float(integral)


def check_compact_support(kernel, dim: int, h: float = 1.0) -> dict:
    """W and dW/dr are exactly 0 at and beyond support·h, and nonzero just inside
    (at (1 − 1e-3)·support·h). Returns the values just inside."""
    name = _name(kernel, dim)
    R = kernel.support * h
    outside = np.array([R, np.nextafter(R, np.inf), R * (1 + 1e-9), R * 1.001, R * 1.01,
                        R * 1.1, R * 1.5, R * 2.0, R * 4.0, R * 10.0])
    W_out, D_out = _W(kernel, outside, h, dim), _dWdr(kernel, outside, h, dim)
    for label, v in (("W", W_out), ("dW/dr", D_out)):
        bad = np.flatnonzero(v != 0.0)
        assert bad.size == 0, (
            f"{name}: {label} is not 0 at r/(support·h) = {outside[bad] / R} "
            f"(values {v[bad]}); support = {kernel.support}·h"
        )
    r_in = R * (1.0 - 1e-3)
    w_in, d_in = float(_W(kernel, r_in, h, dim)), float(_dWdr(kernel, r_in, h, dim))
    assert w_in > 0.0, (
        f"{name}: W((1-1e-3)·support·h) = {w_in!r}, expected > 0: is the support "
        f"{kernel.support}·h too large?"
    )
    assert d_in != 0.0, f"{name}: dW/dr((1-1e-3)·support·h) = {d_in!r}, expected nonzero"
    return {"W_just_inside": w_in, "dWdr_just_inside": d_in}


def check_positive_monotone(kernel, dim: int, h: float = 1.0, n: int = 20_001) -> dict:
    """W ≥ 0 and W non-increasing in r (and dW/dr ≤ 0) on a grid of ``n`` points over
    [0, 1.2·support·h]. Returns W(0), min W and the largest increase between grid points."""
    name = _name(kernel, dim)
    r = np.linspace(0.0, 1.2 * kernel.support * h, n)
    W, D = _W(kernel, r, h, dim), _dWdr(kernel, r, h, dim)
    assert np.all(np.isfinite(W)) and np.all(np.isfinite(D)), f"{name}: non-finite W or dW/dr"
    W0 = W[0]
    assert W0 > 0.0, f"{name}: W(0) = {W0!r}, expected > 0"
    k = int(np.argmin(W))
    assert W[k] >= 0.0, f"{name}: W(r = {r[k]:.6g}) = {W[k]:.6g} < 0 (h = {h})"
    inc = np.diff(W)
    k = int(np.argmax(inc))
    # a few ulp of W(0) for rounding in the polynomial evaluation
    assert inc[k] <= 4e-16 * W0, (
        f"{name}: W increases from r = {r[k]:.6g} to {r[k + 1]:.6g} by {inc[k]:.3e} (h = {h})"
    )
    k = int(np.argmax(D))
    assert D[k] <= 0.0, f"{name}: dW/dr(r = {r[k]:.6g}) = {D[k]:.6g} > 0 (h = {h})"
    return {"W0": float(W0), "min_W": float(W.min()), "max_increase": float(inc.max())}


def check_derivative(kernel, dim: int, r: float, h: float, rel_step: float = 1e-5,
                     rtol: float = 1e-6, atol_factor: float = 1e-6) -> tuple[float, float]:
    """dW/dr(r) equals the central difference (W(r + ε) − W(|r − ε|))/(2ε), ε = rel_step·h.

    W is radial, so W(|r − ε|) is used near r = 0. Tolerance: |dW/dr − FD| ≤
    atol_factor·W(0)/h + rtol·|FD|. With the defaults the truncation error
    (ε²/6·W''' ≈ 1e-11·W(0)/h) and rounding (≈ 1e-11·W(0)/h) are far below it for any kernel
    whose second derivative is continuous (C²); a kernel with a jump in W'' fails near the jump.
    Returns ``(dW/dr, FD)``.
    """
    eps = rel_step * h
    W0 = float(_W(kernel, 0.0, h, dim))
    a = float(_dWdr(kernel, r, h, dim))
    wp, wm = _W(kernel, np.array([r + eps, abs(r - eps)]), h, dim)
    fd = (wp - wm) / (2.0 * eps)
    tol = atol_factor * W0 / h + rtol * abs(fd)
    assert abs(a - fd) <= tol, (
        f"{_name(kernel, dim)}: dW/dr(r = {r!r}, h = {h!r}) = {a!r} but central difference "
        f"= {fd!r} (q = {r / h:.6g}, |error| = {abs(a - fd):.3e} > {tol:.3e})"
    )
    return a, float(fd)


def _gradient_factor_gradient(kernel, dim: int, d: np.ndarray, h: float):
    """∇_i W_ij = σ_d/h^(d+2)·F(q)·(x_i − x_j) from the kernel's optional jitted gradient factor
    F(q) = (dw/dq)/q (what the compiled passes use instead of dW/dr / r), or None if it has none."""
    fq = kernel.gradient_factor(dim)
    if fq is None:
        return None
    r = math.sqrt(float(np.dot(d, d)))
    return kernel.norm(dim) / h ** (dim + 2) * float(fq(r / h)) * d


def check_gradient(kernel, dim: int, xi, xj, h: float, rel_step: float = 1e-5,
                   rtol: float = 1e-6, atol_factor: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """∇_i W_ij equals the central finite difference of W(|x_i − x_j|) with respect to x_i.

    The analytic gradient is :func:`kernel_gradient`, dW/dr · (x_i − x_j)/r with dW/dr from
    the kernel's ``dwdq``; the difference quotient uses only W (the kernel's ``w`` and
    normalisation): per axis a, (W(|d + ε e_a|) − W(|d − ε e_a|))/(2ε) with d = x_i − x_j and
    ε = rel_step·h. If the kernel has a ``gradient_factor`` F(q) = (dw/dq)/q, the gradient
    σ_d/h^(d+2)·F(q)·d that the compiled passes compute from it is checked the same way.
    Tolerance, as in :func:`check_derivative`: max_a |∇_a W − FD_a| ≤ atol_factor·W(0)/h +
    rtol·|FD| (truncation ε²/6·|∂³W| and rounding are ~1e-11·W(0)/h for a C² kernel). Returns
    ``(∇_i W_ij, FD)``.
    """
    name = _name(kernel, dim)
    d = np.asarray(xi, dtype=np.float64) - np.asarray(xj, dtype=np.float64)
    assert d.shape == (dim,), f"{name}: x_i − x_j has shape {d.shape}, expected ({dim},)"
    eps = rel_step * h
    fd = np.empty(dim)
    for a in range(dim):
        dp, dm = d.copy(), d.copy()
        dp[a] += eps
        dm[a] -= eps
        rp, rm = math.sqrt(float(np.dot(dp, dp))), math.sqrt(float(np.dot(dm, dm)))
        wp, wm = _W(kernel, np.array([rp, rm]), h, dim)
        fd[a] = (wp - wm) / (dp[a] - dm[a])
    W0 = float(_W(kernel, 0.0, h, dim))
    tol = atol_factor * W0 / h + rtol * float(np.linalg.norm(fd))
    g = kernel_gradient(kernel, dim, d, np.zeros(dim), h)
    candidates = [("dW/dr·(x_i − x_j)/r (from dwdq)", g)]
    gf = _gradient_factor_gradient(kernel, dim, d, h)
    if gf is not None:
        candidates.append(("σ/h^(d+2)·F(q)·(x_i − x_j) (from gradient_factor)", gf))
    r = math.sqrt(float(np.dot(d, d)))
    for label, grad in candidates:
        err = float(np.abs(grad - fd).max())
        assert err <= tol, (
            f"{name}: ∇_i W_ij = {label} = {grad!r} but the central difference of W is {fd!r} "
            f"(x_i − x_j = {d!r}, r/h = {r / h:.6g}, h = {h!r}, |error| = {err:.3e} > {tol:.3e})"
        )
    return g, fd


def _integrate_radial(f: np.ndarray, R: float, n: int) -> float:
    """Composite Simpson rule for samples ``f`` on ``n`` (even) equal intervals of [0, R]."""
    dr = R / n
    return float(dr / 3.0 * (f[0] + f[-1] + 4.0 * f[1:-1:2].sum() + 2.0 * f[2:-1:2].sum()))


#: smoothing lengths at which :func:`check_scaling` integrates the kernel [m]
SCALING_H = (1e-3, 0.37, 1.0, 4.2, 100.0)


def check_scaling(kernel, dim: int, hs=SCALING_H, tol: float = 1e-6, n: int = 20_000) -> dict:
    """The h-scaling of W and dW/dr is right: for every h in ``hs``,

    * ∫ W dV = 1, with W from :meth:`Kernel.w` and, separately, as the compiled passes
      evaluate it from :meth:`Kernel.params`, ``params[2]``·w(r·``params[0]``);
    * −(1/d) ∫ r dW/dr dV = 1 (= ∫ W dV by parts, W vanishing at the support), with dW/dr
      from :meth:`Kernel.dwdr` and as ``params[3]``·dwdq(r·``params[0]``).

    A normalisation or a power of h that is wrong (σ_d/h^(d−1) for σ_d/h^d, say) makes these
    integrals differ from 1 at some h ≠ 1. Simpson quadrature over r ∈ [0, support·h] with
    ``n`` intervals; |integral − 1| < ``tol``. Returns ``{h: {"W": …, "W_params": …,
    "rdWdr": …, "rdWdr_params": …}}``.
    """
    name = _name(kernel, dim)
    if n % 2:
        n += 1
    w, dwdq = kernel.shape_functions(dim)
    report = {}
    for h in hs:
        h = float(h)
        R = kernel.support * h
        r = np.linspace(0.0, R, n + 1)
        meas = _radial_measure(r, dim)
        p = kernel.params(h, dim)
        q = r * p[0]
        values = {
            "W": _W(kernel, r, h, dim),
            "W_params": p[2] * np.vectorize(w, otypes=[float])(q),
            "rdWdr": -r / dim * _dWdr(kernel, r, h, dim),
            "rdWdr_params": -r / dim * p[3] * np.vectorize(dwdq, otypes=[float])(q),
        }
        what = {
            "W": "∫ W dV (Kernel.w)",
            "W_params": "∫ W dV (params()[2]·w(q), as the compiled passes)",
            "rdWdr": "−(1/d)∫ r dW/dr dV (Kernel.dwdr)",
            "rdWdr_params": "−(1/d)∫ r dW/dr dV (params()[3]·dwdq(q), as the compiled passes)",
        }
        out = {key: _integrate_radial(v * meas, R, n) for key, v in values.items()}
        for key, integral in out.items():
            assert abs(integral - 1.0) < tol, (
                f"{name}: {what[key]} = {integral:.12g} at h = {h:g}, off from 1 by "
                f"{integral - 1.0:.3e} (tolerance {tol:g}); check norm({dim}) = "
                f"{kernel.norm(dim)!r} and the powers of h in W = σ_d/h^d·w(r/h)"
            )
        report[h] = out
    return report


# --- lattice sums ------------------------------------------------------------------------
def lattice_tolerances(support_over_dx: float, perturb: float = 0.0) -> tuple[float, float]:
    """Default tolerances ``(tol_sum, tol_grad)`` for |Σ V W − 1| and |m − 1| (m: the diagonal
    of :func:`lattice_gradient_moment`) as a function of R/dx = support·h/dx.

    Measured on the unperturbed lattice for the built-in kernels and Lucy (worst case in 1-3-D):

    * R/dx ≥ 2.4 (h/dx ≥ 1.2 for support 2h): |Σ V W − 1| ≤ 1.8e-2 and |m − 1| ≤ 3.7e-2, both
      from Wendland C2 in 2-D at h/dx = 1.2 → (0.03, 0.05);
    * 2 ≤ R/dx < 2.4: |Σ V W − 1| ≤ 6.7e-2, |m − 1| ≤ 0.15 (Wendland C4, 3-D, h = dx)
      → (0.1, 0.2);
    * R/dx < 2: no default; the kernel has too few neighbours for a meaningful bound.

    A perturbed lattice (neighbour positions jittered uniformly by up to ``perturb``·dx per
    component) adds 2·perturb to the sum tolerance and 3·perturb to the gradient tolerance.
    Measured over 150 seeds (40 in 3-D) per kernel, dimension and R/dx ∈ {2.4, 2.6, 4}, for
    perturb = 0.05, 0.1, 0.2: |Σ V W − 1| ≤ 1.2·perturb and |m − 1| ≤ 1.6·perturb (these
    include the unperturbed error).
    """
    if support_over_dx >= 2.4 - 1e-12:
        tol_sum, tol_grad = 0.03, 0.05
    elif support_over_dx >= 2.0 - 1e-12:
        tol_sum, tol_grad = 0.1, 0.2
    else:
        raise ValueError(
            f"no default lattice tolerance for support radius {support_over_dx:g}·dx < 2·dx; "
            f"pass tol explicitly"
        )
    return tol_sum + 2.0 * perturb, tol_grad + 3.0 * perturb


def _lattice(kernel, dim: int, h_over_dx: float, perturb: float = 0.0, seed: int = 0):
    """Offsets x_j − x_i (dx = 1) of every lattice particle that can be within the support of
    particle i at the origin (i itself included, unperturbed), and their volumes V_j = 1."""
    R = kernel.support * h_over_dx
    n = int(math.ceil(R + perturb)) + 1
    ax = np.arange(-n, n + 1, dtype=np.float64)
    X = np.array(list(itertools.product(ax, repeat=dim)), dtype=np.float64).reshape(-1, dim)
    if perturb:
        rng = np.random.default_rng(seed)
        J = rng.uniform(-perturb, perturb, size=X.shape)
        J[np.all(X == 0.0, axis=1)] = 0.0
        X = X + J
    r = np.sqrt(np.einsum("ja,ja->j", X, X))
    keep = r < R + 1.0
    return X[keep], r[keep], np.ones(int(keep.sum()))


def lattice_gradient_moment(kernel, dim: int, h_over_dx: float, perturb: float = 0.0,
                            seed: int = 0) -> np.ndarray:
    """M = Σ_j V_j ∇_i W_ij ⊗ (x_j − x_i), the d×d matrix whose inverse is the kernel gradient
    correction (KGC) matrix L, for the particle at the origin of a lattice with dx = 1.

    With ∇_i W_ij = dW/dr · (x_i − x_j)/r, M_ab = −Σ_j V_j dW/dr r̂_a r̂_b r ≈ −(1/d)∫ r W' dV · δ_ab
    = δ_ab: on a perfect lattice M = m·I with m → 1 as h/dx grows (Wendland C2, 2-D:
    m = 0.9739 at h = 1.3·dx, 0.9992 at h = 2·dx).
    """
    h = float(h_over_dx)
    X, r, V = _lattice(kernel, dim, h, perturb, seed)
    D = _dWdr(kernel, r, h, dim)
    with np.errstate(invalid="ignore", divide="ignore"):
        G = np.where(r[:, None] > 0.0, D[:, None] * (-X) / np.where(r > 0.0, r, 1.0)[:, None], 0.0)
    return np.einsum("j,ja,jb->ab", V, G, X)


def check_lattice_moments(kernel, dim: int, h_over_dx: float, perturb: float = 0.0,
                          seed: int = 0, tol: float | None = None,
                          first_moment_tol: float = 1e-12) -> dict:
    """Zeroth and first lattice moments for the particle at the origin (dx = 1, V_j = 1):

    * |Σ_j V_j W_ij − 1| < ``tol`` (default from :func:`lattice_tolerances`);
    * on the unperturbed lattice, |Σ_j V_j (x_j − x_i) W_ij| < ``first_moment_tol``·W(0)·dx
      (zero by symmetry, up to rounding); on a perturbed one it is only reported.

    Returns ``{"h_over_dx", "support_over_dx", "perturb", "neighbours", "sum_VW",
    "sum_VW_error", "first_moment", "first_moment_max"}``.
    """
    name = _name(kernel, dim)
    h = float(h_over_dx)
    R_dx = kernel.support * h
    if tol is None:
        tol = lattice_tolerances(R_dx, perturb)[0]
    X, r, V = _lattice(kernel, dim, h, perturb, seed)
    W = _W(kernel, r, h, dim)
    m0 = float(np.dot(V, W))
    m1 = np.einsum("j,ja,j->a", V, X, W)
    out = {
        "h_over_dx": h,
        "support_over_dx": R_dx,
        "perturb": perturb,
        "neighbours": int(np.count_nonzero(W)),
        "sum_VW": m0,
        "sum_VW_error": m0 - 1.0,
        "first_moment": m1,
        "first_moment_max": float(np.abs(m1).max()),
    }
    assert abs(m0 - 1.0) < tol, (
        f"{name}: Σ V W = {m0:.6g} on a lattice with h = {h:g}·dx (support {R_dx:g}·dx, "
        f"perturb {perturb:g}), |error| {abs(m0 - 1.0):.3e} ≥ tolerance {tol:g}"
    )
    if perturb == 0.0:
        W0 = float(_W(kernel, 0.0, h, dim))
        assert out["first_moment_max"] < first_moment_tol * W0, (
            f"{name}: Σ V (x_j − x_i) W = {m1!r} on a perfect lattice with h = {h:g}·dx; "
            f"expected 0 by symmetry (tolerance {first_moment_tol:g}·W(0))"
        )
    return out


def check_lattice_gradient_moment(kernel, dim: int, h_over_dx: float, tol: float | None = None,
                                  perturb: float = 0.0, seed: int = 0) -> dict:
    """:func:`lattice_gradient_moment` M is m·I with |m − 1| < ``tol`` (default from
    :func:`lattice_tolerances`); on the unperturbed lattice M must be isotropic to 1e-12·m.
    Returns ``{"h_over_dx", "support_over_dx", "m", "M", "anisotropy"}`` with m the mean of
    the diagonal and anisotropy max |M − m I| / m."""
    name = _name(kernel, dim)
    h = float(h_over_dx)
    R_dx = kernel.support * h
    if tol is None:
        tol = lattice_tolerances(R_dx, perturb)[1]
    M = lattice_gradient_moment(kernel, dim, h, perturb, seed)
    m = float(np.trace(M) / dim)
    aniso = float(np.abs(M - m * np.eye(dim)).max() / abs(m)) if m else math.inf
    out = {"h_over_dx": h, "support_over_dx": R_dx, "m": m, "M": M, "anisotropy": aniso}
    if perturb == 0.0:
        assert aniso < 1e-12, f"{name}: gradient moment M = {M!r} is not isotropic (h = {h:g}·dx)"
    assert abs(m - 1.0) < tol, (
        f"{name}: gradient moment M = {m:.6g}·I on a lattice with h = {h:g}·dx (support "
        f"{R_dx:g}·dx), |m − 1| = {abs(m - 1.0):.3e} ≥ tolerance {tol:g}"
    )
    return out


# --- everything --------------------------------------------------------------------------
def run_all_checks(kernel, dims=DIMS, lattice_support_over_dx=LATTICE_SUPPORT_OVER_DX) -> dict:
    """Run every check for each dimension in ``dims``; return ``{dim: {check: measured}}``.

    Derivatives are checked at 45 radii in [0, 1.1·support·h] for h = 0.37, 1 and 4.2; the
    gradient vector at 20 random pairs within 1.1·support·h; the h-scaling at
    :data:`SCALING_H`; lattice moments at the support radii ``lattice_support_over_dx`` (in
    dx), i.e. h/dx = R/dx / support.
    """
    rng = np.random.default_rng(12345)
    report = {}
    for dim in dims:
        d = {}
        d["shape_functions"] = check_shape_functions(kernel, dim)
        d["normalisation"] = check_normalisation(kernel, dim)
        d["normalisation_h0.37"] = check_normalisation(kernel, dim, h=0.37)
        d["scaling"] = check_scaling(kernel, dim)
        d["compact_support"] = check_compact_support(kernel, dim)
        d["positive_monotone"] = check_positive_monotone(kernel, dim)
        worst = 0.0
        for h in (0.37, 1.0, 4.2):
            W0 = float(_W(kernel, 0.0, h, dim))
            for r in np.linspace(0.0, 1.1 * kernel.support * h, 45):
                a, fd = check_derivative(kernel, dim, float(r), h)
                worst = max(worst, abs(a - fd) / (W0 / h))
        d["derivative_max_error_over_W0_h"] = worst
        worst = 0.0
        for _ in range(20):
            h = float(rng.uniform(0.1, 3.0))
            xi = rng.uniform(-2.0, 2.0, dim)
            offset = rng.standard_normal(dim)
            offset *= rng.uniform(0.0, 1.1) * kernel.support * h / np.linalg.norm(offset)
            g, fd = check_gradient(kernel, dim, xi, xi - offset, h)
            worst = max(worst, float(np.abs(g - fd).max()) / (float(_W(kernel, 0.0, h, dim)) / h))
        d["gradient_max_error_over_W0_h"] = worst
        d["lattice"] = {}
        d["gradient_moment"] = {}
        for R_dx in lattice_support_over_dx:
            h_dx = R_dx / kernel.support
            d["lattice"][h_dx] = check_lattice_moments(kernel, dim, h_dx)
            d["gradient_moment"][h_dx] = check_lattice_gradient_moment(kernel, dim, h_dx)
        report[dim] = d
    return report


# --- hypothesis strategies ---------------------------------------------------------------
def radii(kernel, h: float):
    """Distances r in [0, 1.2·support·h] (inside and just outside the support)."""
    from hypothesis import strategies as st

    return st.floats(0.0, 1.2 * kernel.support * h, allow_nan=False, allow_infinity=False)


def smoothing_lengths(min_value: float = 1e-3, max_value: float = 10.0):
    """Smoothing lengths h in [1e-3, 10]."""
    from hypothesis import strategies as st

    return st.floats(min_value, max_value, allow_nan=False, allow_infinity=False)


def point_pairs(dim: int, max_abs: float = 10.0, max_separation: float | None = None):
    """Pairs ``(x_i, x_j)`` of float arrays of shape (dim,), components in [−max_abs, max_abs];
    with ``max_separation``, x_j = x_i + δ with each |δ_a| ≤ max_separation."""
    from hypothesis import strategies as st

    comp = st.floats(-max_abs, max_abs, allow_nan=False, allow_infinity=False)
    vec = st.lists(comp, min_size=dim, max_size=dim).map(lambda v: np.array(v, dtype=np.float64))
    if max_separation is None:
        return st.tuples(vec, vec)
    off = st.lists(
        st.floats(-max_separation, max_separation, allow_nan=False, allow_infinity=False),
        min_size=dim, max_size=dim,
    ).map(lambda v: np.array(v, dtype=np.float64))
    return st.tuples(vec, off).map(lambda p: (p[0], p[0] + p[1]))


__all__ = [
    "DIMS",
    "LATTICE_SUPPORT_OVER_DX",
    "SCALING_H",
    "check_compact_support",
    "check_derivative",
    "check_gradient",
    "check_lattice_gradient_moment",
    "check_lattice_moments",
    "check_normalisation",
    "check_positive_monotone",
    "check_scaling",
    "check_shape_functions",
    "kernel_gradient",
    "lattice_gradient_moment",
    "lattice_tolerances",
    "point_pairs",
    "radii",
    "run_all_checks",
    "smoothing_lengths",
]
