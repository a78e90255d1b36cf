"""The WCSPH formulation: source of the compiled passes for a set of components.

This module holds the physics of the passes; the scheduler (core) only collects what the
components contribute and :mod:`sphkit.codegen` caches the generated module. Every pass is one
``prange`` loop in gather form (each i writes only its own entries: no atomics, deterministic
for a given thread count). Components contribute jitted functions, which numba inlines, and
*terms*: code at named insertion points of the rates pass, extra arguments, and extra passes.
A component that is inactive contributes nothing, so its term is not compiled at all.

Equations (``reference/physics.md`` §0):
  continuity  dρ_i/dt = Σ_j m_j v_ij · ∇_i W_ij                         (Monaghan 1992 eq. 2.17)
  momentum    dv_i/dt = −Σ_j m_j (p_i/ρ_i² + p_j/ρ_j² + Π_ij) ∇_i W_ij + g   (Monaghan 1992 eq. 3.3)
with ∇_i W_ij = (dW/dr)(r) x_ij / r, x_ij = x_i − x_j.

Insertion points of the rates pass (fluid particle i, neighbour j with r < support):
  ``fluid_i``         after i's fields are loaded
  ``fluid_pair_pre``  first thing for each neighbour, after ``mj = m_j``: may set ``mj = 0``
                      to keep j out of every SPH sum (e.g. a wall row acting by a force only)
  ``fluid_grad``      after the raw gradient (gxij, gyij): may set the continuity gradient
                      (gcx, gcy) and the momentum gradient (gmx, gmy)
  ``fluid_continuity`` after d += m_j v_ij·∇W (δ-SPH diffusion adds to d)
  ``fluid_visc_velocity`` may set (vvx, vvy), the relative velocity the viscous term uses
                      (default v_ij; a no-slip wall model substitutes its ghost velocity)
  ``fluid_momentum``  after pij = p_i/ρ_i² + p_j/ρ_j² (viscosity adds Π_ij to pij)
  ``fluid_final``     after the neighbour loop (ax, ay, d before gravity)

Insertion point of the pressure pass (every particle i, any tag ``tag[i]``):
  ``pressure_rho``    may change ``rhoe``, the density (initially ρ_i) from which p_i is
                      evaluated; ρ_i itself is left alone (e.g. a wall clamp p(max(ρ, ρ0)))

Generated code may call ``eos_sound_speed(rho, ep)`` (c = √(dp/dρ)) when the equation of
state defines one (``EquationOfState.sound_speed_name``).
"""

from __future__ import annotations

import os
import textwrap
from dataclasses import dataclass, field

#: Pass loops allow floating-point reassociation and contraction (FMA) and nothing else of
#: fastmath: without 'reassoc' LLVM may not reorder the neighbour sums and so never vectorises
#: them (3.1–3.2× on the whole dam-break run, benchmarks/RESULTS.md); 'nnan'/'ninf' stay off so
#: NaN guards still work.
#: Results stay deterministic for a given build and thread count.
#: ``$SPHKIT_PASS_FASTMATH`` (comma list, default "reassoc,contract"; empty = off) overrides
#: it, for measurements; the flags are part of the generated source, hence of its cache key.
_FASTMATH = os.environ.get("SPHKIT_PASS_FASTMATH", "reassoc,contract")
_FLAGS = {f.strip() for f in _FASTMATH.split(",") if f.strip()} - {"nnan", "ninf", "fast"}
JIT_FLAGS = ("parallel=True, cache=True, error_model='numpy', fastmath="
             + (repr(sorted(_FLAGS)).replace("[", "{").replace("]", "}") if _FLAGS else "False"))

#: The neighbour index range of one row of 3 cells. Unsigned bounds: numba cannot prove a
#: signed j ≥ 0 and guards every a[j] against negative (wrap-around) indices, which kept the
#: pair loop from vectorising; with uint64 bounds the rates pass ran 1.57× faster (11.4 →
#: 7.3 ms, 43k particles, 1 thread, benchmarks/RESULTS.md). Pair code must not mix j with
#: signed integers in arithmetic (int64 ⊕ uint64 is float64 in numba); indexing is fine.
J_RANGE = "range(np.uint64(cell_start[base - 1]), np.uint64(cell_start[base + 2]))"

#: arguments of the rates pass every scene has; terms append theirs
BASE_ARGS = ("pos", "vel", "rho", "p", "pr2", "mass", "tag", "cell", "cell_start", "ncx", "kp",
             "ep", "gx", "gy", "drho", "acc")


@dataclass(frozen=True)
class PassSpec:
    """An extra compiled pass contributed by a component.

    ``when``: ``pre_rates`` (each evaluation, after the neighbour build and the pressure pass),
    ``post_rates`` (each evaluation, after the rates pass), or ``periodic`` (after every
    ``every``-th step, on a fresh neighbour build).
    """

    name: str
    func: str
    source: str
    args: tuple[str, ...]
    when: str
    description: str
    every: int = 1


@dataclass
class Term:
    """A component's contribution to the generated module."""

    name: str
    description: str = ""
    imports: tuple[str, ...] = ()
    dependencies: tuple[str, ...] = ()
    args: tuple[str, ...] = ()
    code: dict[str, str] = field(default_factory=dict)
    passes: tuple[PassSpec, ...] = ()
    #: runtime values of the extra arguments that are not particle arrays (tuples, floats)
    params: dict = field(default_factory=dict)
    #: extra per-particle arrays the term needs: name → (components, dtype); components is
    #: False for (n,), True for (dim, n) or an int k for (k, n)
    arrays: dict = field(default_factory=dict)
    #: per-frame scalar diagnostics: name → (units, long_name, function(sim) → float)
    diagnostics: dict = field(default_factory=dict)
    #: per-frame particle fields written to the output: output name → (array name, units, long_name)
    fields: dict = field(default_factory=dict)
    #: tags of non-fluid particles whose density the rates pass evolves by continuity
    continuity_tags: tuple[str, ...] = ()
    #: True if this term's pair code (fluid_pair_pre … fluid_momentum) adds exactly zero, and
    #: stays finite, for the self pair (r = 0) and for pairs beyond the support (where the
    #: gradient factor f is 0): the rates pass may then drop the per-pair branch (see
    #: :func:`generate`). Leave False if the code divides by r or r², or skips pairs.
    branch_free: bool = False
    #: tags (names in :mod:`sphkit.particles`) this term's pair code acts on, if it acts on
    #: no other neighbours (e.g. a wall force from the REPULSIVE row): the rates pass then
    #: runs a fluid particle's neighbour loop without that code when none of its candidates
    #: has such a tag (most particles, away from the walls)
    pair_near_tags: tuple[str, ...] = ()
    #: what this term's ``pressure_rho`` code does, for the step plan
    pressure_description: str = ""


@dataclass
class PassSource:
    """Generated module source, its dependencies, the stage list and the call signatures."""

    source: str
    dependencies: tuple[str, ...]
    passes: list[tuple[str, str]] = field(default_factory=list)
    rates_args: tuple[str, ...] = BASE_ARGS
    extra_passes: tuple[PassSpec, ...] = ()


def import_line(module: str, name: str, alias: str) -> str:
    return f"from {module} import {name} as {alias}"


def _indent(code: str, spaces: int) -> str:
    code = textwrap.dedent(code).strip("\n")
    return textwrap.indent(code, " " * spaces) + "\n" if code else ""


def _candidates(body: str, distances: bool = True) -> str:
    """Source, at indentation 0, of the loop over the candidates j of particle i (the 3×3
    cells around i's cell (cx, cy), a row of three cells at a time) with ``body`` inside;
    with ``distances`` it first sets rx, ry (x_i − x_j) and r2."""
    inner = "rx = xi - pos[0, j]\nry = yi - pos[1, j]\nr2 = rx * rx + ry * ry\n" if distances else ""
    inner += textwrap.dedent(body).strip("\n")
    return (f"for row in range(-1, 2):\n    base = (cy + row) * ncx + cx\n    for j in {J_RANGE}:\n"
            + textwrap.indent(inner, " " * 8) + "\n")


def neighbour_pass(func: str, args: tuple[str, ...], i_setup: str, pair: str, i_final: str,
                   i_filter: str = "True", radius: str = "kp[1]", branch_free: bool = False) -> str:
    """Source of a gather-form ``prange`` pass over particles i and their neighbours j.

    In ``pair`` the names rx, ry (x_i − x_j), r2, r (< ``radius``), i and j are defined;
    particles for which ``i_filter`` is false are skipped. ``args`` must include pos, cell,
    cell_start, ncx and whatever ``radius`` uses. With ``branch_free`` there is no distance
    test: ``pair`` runs for every candidate of the 3×3 cells, the self pair (r = 0)
    included, and must itself add zero beyond the support (e.g. through ``kernel_fq``).
    """
    pair = "r = sqrt(r2)\n" + textwrap.dedent(pair).strip("\n")
    body = pair if branch_free else "if r2 < rad2:\n" + textwrap.indent(pair, "    ")
    return f'''
@njit({JIT_FLAGS})
def {func}({", ".join(args)}):
    n = pos.shape[1]
    rad2 = ({radius}) * ({radius})
    sentinel = cell_start.shape[0] - 2
    for i in prange(n):
        c = cell[i]
        if c == sentinel or not ({i_filter}):
            continue
        xi = pos[0, i]
        yi = pos[1, i]
{_indent(i_setup, 8)}        cy = c // ncx
        cx = c - cy * ncx
{_indent(_candidates(body), 8)}{_indent(i_final, 8)}'''


_PAIR_POINTS = ("fluid_pair_pre", "fluid_grad", "fluid_continuity", "fluid_visc_velocity",
                "fluid_momentum")


def _code_at(terms: list[Term], point: str, spaces: int) -> str:
    return "".join(_indent(textwrap.dedent(t.code[point]).strip("\n"), spaces) for t in terms if point in t.code)


def _fluid_loop(terms: list[Term], spaces: int, with_i_code: bool = True) -> str:
    """The neighbour loop of a fluid particle i in the rates pass, with the terms' code at
    the insertion points; branch-free when every term with pair code allows it."""
    branch_free = all(t.branch_free for t in terms if any(pt in t.code for pt in _PAIR_POINTS))
    if branch_free:
        pair_test = "# branch-free: the self pair and pairs beyond the support add exactly 0\nif True:"
    else:
        pair_test = "if r2 < rs2 and r2 > 0.0:"
    grad = _code_at(terms, "fluid_grad", 0) or "gcx = gxij\ngcy = gyij\ngmx = gxij\ngmy = gyij\n"
    visc_velocity = _code_at(terms, "fluid_visc_velocity", 0) or "vvx = vx\nvvy = vy\n"
    body = (
        "r = sqrt(r2)\nmj = mass[j]\n"
        + _code_at(terms, "fluid_pair_pre", 0)
        + "f = dw_norm * inv_h * kernel_fq(r * inv_h)\ngxij = f * rx\ngyij = f * ry\n"
        + grad
        + "vx = vxi - vel[0, j]\nvy = vyi - vel[1, j]\nrhoj = rho[j]\nd += mj * (vx * gcx + vy * gcy)\n"
        + _code_at(terms, "fluid_continuity", 0)
        + visc_velocity
        + "pij = pi_r2 + pr2[j]\n"
        + _code_at(terms, "fluid_momentum", 0)
        + "ax -= mj * pij * gmx\nay -= mj * pij * gmy"
    )
    out = _indent(_candidates(pair_test + "\n" + textwrap.indent(body, "    ")), spaces)
    if with_i_code:
        out = _code_at(terms, "fluid_i", spaces) + out + _code_at(terms, "fluid_final", spaces)
    return out


def generate(components: dict, dim: int, terms: list[Term]) -> PassSource:
    """Source of ``pressure_pass``, ``rates_pass`` and the terms' passes for these components.

    The gradient factor (dW/dr)/r = σ/h^(d+2)·F(q), F = (dw/dq)/q, comes from the kernel's
    ``gradient_factor`` (division-free) or, if it has none, from a generated ``kernel_fq``
    that divides dw/dq by q (0 at q = 0, where it multiplies x_ii = 0). Both are zero beyond
    the support. The fluid neighbour loop is *branch-free* when every term with pair code
    declares ``branch_free``: every candidate of the 3×3 cells is then summed, the self pair
    and the pairs beyond the support adding exactly 0 (x_ii = 0, f = 0). Without the branch
    LLVM vectorises the whole pair body (packed sqrt and FMAs). Otherwise the loop keeps the
    test ``0 < r² < support²``.
    """
    if dim != 2:
        raise NotImplementedError(f"the compiled passes support dim = 2 only, got dim = {dim}")
    kernel, eos = components["kernel"], components["eos"]
    w_name, dwdq_name = kernel.shape_names(dim)
    kmod, emod = type(kernel).__module__, type(eos).__module__
    fq = kernel.gradient_factor(dim)
    imports = [
        import_line(kmod, w_name, "kernel_w"),
        import_line(kmod, dwdq_name, "kernel_dwdq"),
        import_line(emod, eos.pressure_name, "eos_pressure"),
        import_line(emod, eos.density_name, "eos_density"),
    ]
    if eos.sound_speed_name:
        imports.append(import_line(emod, eos.sound_speed_name, "eos_sound_speed"))
    else:
        users = [t.name for t in terms if any("eos_sound_speed" in c for c in t.code.values())
                 or any("eos_sound_speed" in ps.source for ps in t.passes)]
        if users:
            raise ValueError(f"term(s) {users} need the local sound speed c(ρ), which eos kind "
                             f"{eos.kind!r} does not define (EquationOfState.sound_speed_name); "
                             "choose an equation of state that does (tait, linear)")
    if fq is not None:
        imports.append(import_line(kmod, fq.__name__, "kernel_fq"))
        fq_source = ""
    else:
        fq_source = f'''

@njit(cache=True, error_model='numpy')
def kernel_fq(q):
    # F(q) = (dw/dq)/q of {type(kernel).__name__}, which supplies no division-free form; any
    # finite value at q = 0 will do, since it multiplies x_ii = 0
    return kernel_dwdq(q) / q if q > 0.0 else 0.0
'''
    deps = {kmod, emod, "sphkit.particles", __name__}
    args = list(BASE_ARGS)
    extra_passes: list[PassSpec] = []
    wall_tags: list[str] = []
    known = {"fluid_i", "fluid_pair_pre", "fluid_grad", "fluid_continuity", "fluid_visc_velocity",
             "fluid_momentum", "fluid_final", "pressure_rho"}
    for t in terms:
        imports += [i for i in t.imports if i not in imports]
        deps.update(t.dependencies)
        args += [a for a in t.args if a not in args]
        unknown = set(t.code) - known
        if unknown:
            raise ValueError(f"term {t.name!r}: unknown insertion point(s) {sorted(unknown)}; "
                             f"known: {sorted(known)}")
        extra_passes += t.passes
        wall_tags += [w for w in t.continuity_tags if w not in wall_tags]
    near_tags = [w for t in terms for w in t.pair_near_tags]
    near_tags = [w for i, w in enumerate(near_tags) if w not in near_tags[:i]]
    fluid_loop = _fluid_loop(terms, 12)
    if near_tags:
        # the near-only pair code is needed only where such a neighbour is a candidate
        far_terms = [t if not t.pair_near_tags else
                     Term(t.name, code={k: v for k, v in t.code.items() if k not in _PAIR_POINTS})
                     for t in terms]
        near_test = " or ".join(f"tag[j] == {w}" for w in near_tags)
        fluid_loop = (
            _indent("n_near = 0\n" + _candidates(f"n_near += 1 if ({near_test}) else 0", distances=False)
                    + "if n_near > 0:", 12)
            + _fluid_loop(terms, 16, with_i_code=False)
            + _indent("else:", 12)
            + _fluid_loop(far_terms, 16, with_i_code=False))
        fluid_loop = _code_at(terms, "fluid_i", 12) + fluid_loop + _code_at(terms, "fluid_final", 12)
    wall_test = " or ".join(f"ti == {w}" for w in wall_tags) or "False"
    wall_loop = ""
    # branch-free as the fluid loop: the fluid test is a select, not a branch
    wall_pair = _candidates("""
        mf = mass[j] if tag[j] == FLUID else 0.0
        f = mf * dw_norm * inv_h * kernel_fq(sqrt(r2) * inv_h)
        d += f * ((vxi - vel[0, j]) * rx + (vyi - vel[1, j]) * ry)
        """)
    if wall_tags:
        wall_loop = f'''        elif {wall_test}:
            # continuity-evolved wall particle: continuity from fluid neighbours only; most
            # wall particles have no fluid candidate, and a count of tags is cheaper than the sum
            n_fluid = 0
{_indent(_candidates("n_fluid += 1 if tag[j] == FLUID else 0", distances=False), 12)}            if n_fluid > 0:
{_indent(wall_pair, 16)}'''
    pass_sources = "\n".join(textwrap.dedent(ps.source) for ps in extra_passes)
    pressure_rho = _code_at(terms, "pressure_rho", 0)
    pressure_body = _indent("rhoe = rho[i]\n" + pressure_rho + "pi = eos_pressure(rhoe, ep)" if pressure_rho
                            else "pi = eos_pressure(rho[i], ep)", 8)
    source = f'''"""Generated by sphkit.physics.wcsph; do not edit.
components: {", ".join(f"{s}={c.kind}" for s, c in components.items())}
terms: {", ".join(t.name for t in terms) or "-"}
"""
from math import sqrt

import numpy as np
from numba import njit, prange

from sphkit.particles import FLUID, DUMMY, REPULSIVE, INLET, INACTIVE, LOST
{chr(10).join(imports)}
{fq_source}

@njit({JIT_FLAGS})
def pressure_pass(rho, p, pr2, tag, ep):
    n = rho.shape[0]
    for i in prange(n):
{pressure_body}        p[i] = pi
        pr2[i] = pi / (rho[i] * rho[i])


@njit({JIT_FLAGS})
def rates_pass({", ".join(args)}):
    n = rho.shape[0]
    inv_h = kp[0]
    rs2 = kp[1] * kp[1]
    dw_norm = kp[3]
    sentinel = cell_start.shape[0] - 2
    for i in prange(n):
        ti = tag[i]
        c = cell[i]
        drho[i] = 0.0
        acc[0, i] = 0.0
        acc[1, i] = 0.0
        if c == sentinel:
            continue
        xi = pos[0, i]
        yi = pos[1, i]
        vxi = vel[0, i]
        vyi = vel[1, i]
        rhoi = rho[i]
        pi_r2 = pr2[i]
        cy = c // ncx
        cx = c - cy * ncx
        d = 0.0
        ax = 0.0
        ay = 0.0
        if ti == FLUID:
{fluid_loop}            acc[0, i] = ax + gx
            acc[1, i] = ay + gy
{wall_loop}        drho[i] = d

{pass_sources}
'''
    pressure_what = "; ".join(t.pressure_description for t in terms if t.pressure_description)
    passes = [("pressure", f"p = {eos.kind}(ρ) for every particle" + (f"; {pressure_what}" if pressure_what else ""))]
    passes += [(ps.name, ps.description) for ps in extra_passes if ps.when == "pre_rates"]
    described = ["continuity Σ m_j v_ij·∇W", "pressure gradient"]
    described += [t.description for t in terms if t.description]
    described.append("gravity")
    walls = f"; walls ({', '.join(w.lower() for w in wall_tags)}): continuity from fluid neighbours" if wall_tags else ""
    passes.append(("rates", "fluid: " + " + ".join(described) + walls))
    passes += [(ps.name, ps.description) for ps in extra_passes if ps.when == "post_rates"]
    return PassSource(source, tuple(sorted(deps)), passes, tuple(args), tuple(extra_passes))
