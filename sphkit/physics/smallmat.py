"""Source generators for small symmetric d×d matrices (d = 2, 3) held in scalar locals.

A symmetric matrix named ``m`` is the locals ``m_a_b`` for a ≤ b (``m_0_0``, ``m_0_1``, …),
so that a per-particle matrix stays in registers inside a compiled pass. Used by the KGC pass
(inverse of the gradient moment, Bonet & Lok 1999) and the MLS density filter (inverse and
smallest eigenvalue of the neighbours' covariance). Closed forms: the adjugate for the
inverse; for the 3×3 eigenvalue the trigonometric solution of the characteristic cubic
(Smith 1961, Commun. ACM 4:168).
"""

from __future__ import annotations


def upper(dim: int) -> list[tuple[int, int]]:
    """Index pairs (a, b), a ≤ b, of a symmetric d×d matrix."""
    return [(a, b) for a in range(dim) for b in range(a, dim)]


def entry(name: str, a: int, b: int) -> str:
    """The local holding entry (a, b) of symmetric matrix ``name``."""
    a, b = min(a, b), max(a, b)
    return f"{name}_{a}_{b}"


def determinant(name: str, dim: int) -> str:
    """Expression of det of symmetric ``name``."""
    e = lambda a, b: entry(name, a, b)  # noqa: E731
    if dim == 2:
        return f"({e(0, 0)} * {e(1, 1)} - {e(0, 1)} * {e(0, 1)})"
    return (f"({e(0, 0)} * ({e(1, 1)} * {e(2, 2)} - {e(1, 2)} * {e(1, 2)})"
            f" + {e(0, 1)} * ({e(0, 2)} * {e(1, 2)} - {e(0, 1)} * {e(2, 2)})"
            f" + {e(0, 2)} * ({e(0, 1)} * {e(1, 2)} - {e(0, 2)} * {e(1, 1)}))")


def adjugate(name: str, out: str, dim: int) -> str:
    """Statements setting the symmetric adjugate ``out`` (locals ``out_a_b``, a ≤ b) of
    ``name``: name⁻¹ = out / det."""
    e = lambda a, b: entry(name, a, b)  # noqa: E731
    o = lambda a, b: entry(out, a, b)  # noqa: E731
    if dim == 2:
        return f"{o(0, 0)} = {e(1, 1)}\n{o(0, 1)} = -{e(0, 1)}\n{o(1, 1)} = {e(0, 0)}\n"
    return (f"{o(0, 0)} = {e(1, 1)} * {e(2, 2)} - {e(1, 2)} * {e(1, 2)}\n"
            f"{o(0, 1)} = {e(0, 2)} * {e(1, 2)} - {e(0, 1)} * {e(2, 2)}\n"
            f"{o(0, 2)} = {e(0, 1)} * {e(1, 2)} - {e(0, 2)} * {e(1, 1)}\n"
            f"{o(1, 1)} = {e(0, 0)} * {e(2, 2)} - {e(0, 2)} * {e(0, 2)}\n"
            f"{o(1, 2)} = {e(0, 1)} * {e(0, 2)} - {e(0, 0)} * {e(1, 2)}\n"
            f"{o(2, 2)} = {e(0, 0)} * {e(1, 1)} - {e(0, 1)} * {e(0, 1)}\n")


def min_eigenvalue(name: str, out: str, dim: int) -> str:
    """Statements setting ``out`` to the smallest eigenvalue of symmetric ``name``
    (needs ``sqrt``, ``acos`` and ``cos`` from :mod:`math`)."""
    e = lambda a, b: entry(name, a, b)  # noqa: E731
    if dim == 2:
        return (f"{out}_hd = 0.5 * ({e(0, 0)} - {e(1, 1)})\n"
                f"{out} = 0.5 * ({e(0, 0)} + {e(1, 1)}) - sqrt({out}_hd * {out}_hd + {e(0, 1)} * {e(0, 1)})\n")
    t = f"{out}_"
    return (
        f"{t}q = ({e(0, 0)} + {e(1, 1)} + {e(2, 2)}) / 3.0\n"
        f"{t}p1 = {e(0, 1)} * {e(0, 1)} + {e(0, 2)} * {e(0, 2)} + {e(1, 2)} * {e(1, 2)}\n"
        f"{t}d0 = {e(0, 0)} - {t}q\n{t}d1 = {e(1, 1)} - {t}q\n{t}d2 = {e(2, 2)} - {t}q\n"
        f"{t}p = sqrt(({t}d0 * {t}d0 + {t}d1 * {t}d1 + {t}d2 * {t}d2 + 2.0 * {t}p1) / 6.0)\n"
        f"if {t}p > 0.0:\n"
        f"    {t}det = ({t}d0 * ({t}d1 * {t}d2 - {e(1, 2)} * {e(1, 2)}) + {e(0, 1)} * ({e(0, 2)} * {e(1, 2)}"
        f" - {e(0, 1)} * {t}d2) + {e(0, 2)} * ({e(0, 1)} * {e(1, 2)} - {e(0, 2)} * {t}d1))\n"
        f"    {t}h = min(max(0.5 * {t}det / ({t}p * {t}p * {t}p), -1.0), 1.0)\n"
        f"    {out} = {t}q + 2.0 * {t}p * cos(acos({t}h) / 3.0 + 2.0943951023931957)\n"
        f"else:\n"
        f"    {out} = {t}q\n")
