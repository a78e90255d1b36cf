"""The WCSPH formulation: source of the compiled passes for a set of components.

This module holds the physics of the passes; the scheduler (core) only collects what the
components contribute and :mod:`sphkit.codegen` caches the generated module. Every pass is one
``prange`` loop in gather form (each i writes only its own entries: no atomics, deterministic
for a given thread count). Components contribute jitted functions, which numba inlines, and
*terms*: code at named insertion points of the rates pass, extra arguments, and extra passes.
A component that is inactive contributes nothing, so its term is not compiled at all.

Equations (Monaghan 1992, ARA&A 30:543):
  continuity  dρ_i/dt = Σ_j m_j v_ij · ∇_i W_ij                         (eq. 2.17)
  momentum    dv_i/dt = −Σ_j m_j (p_i/ρ_i² + p_j/ρ_j² + Π_ij) ∇_i W_ij + g   (eq. 3.3)
with ∇_i W_ij = (dW/dr)(r) x_ij / r, x_ij = x_i − x_j.

Components write their code against the term vocabulary of :mod:`sphkit.physics.vocabulary`
(insertion points ``fluid_i``, ``fluid_pair_pre``, ``fluid_grad``, ``fluid_continuity``,
``fluid_visc_velocity``, ``fluid_momentum``, ``fluid_final`` of the rates pass and
``pressure_rho`` of the pressure pass; the symbols each may read and write) in the vector
notation of :func:`sphkit.codegen.expand_vectors`, so that one term serves d = 2 and d = 3.
Extra passes are ordered by their :data:`PHASES`.
"""

from __future__ import annotations

import os
import textwrap
from dataclasses import dataclass, field

from sphkit.physics.vocabulary import PAIR_POINTS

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

#: The neighbour index range of one row of cells, keys ja to jb. Unsigned bounds: numba cannot prove a
#: signed j ≥ 0 and guards every a[j] against negative (wrap-around) indices, which kept the
#: pair loop from vectorising; with uint64 bounds the rates pass ran 1.57× faster (11.4 →
#: 7.3 ms, 43k particles, 1 thread, benchmarks/RESULTS.md). Pair code must not mix j with
#: signed integers in arithmetic (int64 ⊕ uint64 is float64 in numba); indexing is fine.
J_RANGE = "range(np.uint64(cell_start[ja]), np.uint64(cell_start[jb + 1]))"


def particle_loop(body: str, dim: int, n: str = "n") -> str:
    """The ``prange`` over particles i = 0 … ``n`` − 1 around ``body`` (source at 8 spaces,
    as directly under ``for i in prange(n):`` in a function).

    numba's OpenMP layer splits a ``prange`` statically into one contiguous range per
    thread. In 3-D, cell-sorted particles are far from uniform in cost along the index (a
    wall particle without fluid near costs a few % of a fluid particle; sorted z-major, the
    fluid sits in the low indices), so contiguous halves are unbalanced (measured in
    benchmarks/RESULTS.md, "3-D: spread blocks"). There
    iteration ``slot`` takes block (slot · stride) mod nblk of ``bsz`` particles (at most
    1024, at least 64, about n/32), stride ≈ 0.618 nblk coprime to nblk: a one-to-one map
    under which any contiguous range of iterations, whatever the thread count, covers
    blocks spread over the whole index range (the golden-ratio sequence). In 2-D the plain
    loop measured as fast or faster, so it stays. Every i is computed by the same code from
    the same inputs either way: results do not depend on the split.
    """
    if dim == 2:
        return f"    for i in prange({n}):\n" + body
    return (f"    bsz = min(1024, max(64, {n} // 32))\n"
            f"    nblk = ({n} + bsz - 1) // bsz\n"
            f"    stride = max(1, int(0.6180339887 * nblk))\n"
            f"    while gcd(stride, nblk) != 1:\n"
            f"        stride += 1\n"
            f"    for slot in prange(nblk):\n"
            f"        blk = (slot * stride) % nblk\n"
            f"        for i in range(blk * bsz, min(blk * bsz + bsz, {n})):\n"
            + textwrap.indent(body, "    "))


#: the tag modes the integrators and the rates pass act on (array ``tag_mode`` indexed by tag)
MODE_FIXED = 0  #: neither moved nor integrated (e.g. a repulsive row, Adami walls)
MODE_CONTINUITY = 1  #: density by the continuity equation from fluid neighbours, not moved
MODE_MOVES = 2  #: fluid: moved, velocity and density integrated
MODE_PRESCRIBED = 3  #: moved at its own velocity, no rates (an inlet's buffer)

#: phases of one rate evaluation, in the order their passes run; ``integrate`` and
#: ``filters`` follow the evaluation (the integrator's updates; periodic passes)
PHASES = ("eos", "wall_fields", "fields", "corrections", "rates", "post_rates", "integrate", "filters")
PHASE_MEANING = {
    "eos": "state from the EOS: p, p/ρ² of every particle",
    "wall_fields": "wall particles' fields from the fluid (pressure, density, ghost velocity)",
    "fields": "per-particle fields of the current state (e.g. the local sound speed)",
    "corrections": "kernel-gradient corrections from the current positions and volumes",
    "rates": "Dρ/Dt and dv/dt",
    "post_rates": "passes that read the rates",
    "integrate": "the integrator's updates (called by the integrator component)",
    "filters": "periodic passes after every N-th step, on a fresh neighbour build (a pass argument "
               "'step_dt' reads the step just taken [s])",
}


#: the rates pass's outputs: it zeroes both for every particle before any pair sum
RATES_OUTPUTS = ("drho", "acc")


def unread_before_rates(passes) -> tuple[str, ...]:
    """The rates pass's outputs that no pass of an earlier phase among ``passes`` (PassSpecs)
    reads: a neighbour build at the start of an evaluation need not reorder these, since the
    rates pass overwrites them before anything reads them."""
    before = PHASES.index("rates")
    read = set().union(*(pass_arrays(ps)[0] for ps in passes if PHASES.index(ps.phase) < before))
    return tuple(a for a in RATES_OUTPUTS if a not in read)


def base_args(dim: int) -> tuple[str, ...]:
    """Arguments of the rates pass every scene has; terms append theirs."""
    grid = ("ncx", "ncy", "cell_grid") if dim == 3 else ("ncx",)
    return ("pos", "vel", "rho", "p", "pr2", "mass", "tag", "tag_mode", "cell", "cell_start", "fluid_start",
            *grid, "kp", "ep", "g", "drho", "acc")


@dataclass(frozen=True)
class PassSpec:
    """A compiled pass contributed by a component.

    ``phase``: one of :data:`PHASES` (``eos`` is the pressure pass's own). Per-evaluation
    passes (``wall_fields`` … ``post_rates``) run in phase order; ``filters`` after every
    ``every``-th step; ``integrate`` passes are called by their integrator. ``source`` is
    written in the vector notation (:func:`sphkit.codegen.expand_vectors`). What a pass reads
    and writes is found from its source (arrays among ``args`` that it loads / assigns), so
    that :func:`check_phase_order` can check the order. ``displacement``: for a ``filters``
    pass, how far it moves particles: a bound [m] (0: it moves none) or the name of the
    (d, n) particle array of the displacements it applied, so that the cell list built for
    the filters serves the next evaluation while the total stays within the cell slack.
    """

    name: str
    func: str
    source: str
    args: tuple[str, ...]
    phase: str
    description: str
    every: int = 1
    displacement: float | str = 0.0


@dataclass
class Term:
    """A component's contribution to the generated module.

    ``code``: insertion point → snippet in the vocabulary of :mod:`sphkit.physics.vocabulary`
    (vector notation). ``args``: extra pass arguments the snippets read (names declared in
    ``params`` or ``arrays``, by this term or another). ``imports``: import lines for jitted
    functions the snippets call; ``dependencies``: modules whose source is part of the cache key.
    """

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
    #: per-frame scalar diagnostics: name → (units, long_name, function(sim) → float or int)
    diagnostics: dict = field(default_factory=dict)
    #: per-frame particle fields written to the output: output name → (array name, units, long_name)
    fields: dict = field(default_factory=dict)
    #: tags of non-fluid particles whose density the rates pass evolves by continuity
    continuity_tags: tuple[str, ...] = ()
    #: tags of particles that move at their own (prescribed) velocity, with no rates: the
    #: integrators advance x only (e.g. an inlet's buffer)
    prescribed_tags: tuple[str, ...] = ()
    #: True if this term's pair code adds exactly zero, and stays finite, for the self pair
    #: (r = 0) and for pairs beyond the support (where the gradient factor f is 0): the rates
    #: pass may then drop the per-pair branch (see :func:`generate`). Leave False if the code
    #: divides by r or r², or skips pairs.
    branch_free: bool = False
    #: tags (names in :mod:`sphkit.particles`) this term's pair code acts on, if it acts on
    #: no other neighbours (e.g. a wall force from the REPULSIVE row): the rates pass then
    #: runs a fluid particle's neighbour loop without that code when none of its candidates
    #: has such a tag (most particles, away from the walls)
    pair_near_tags: tuple[str, ...] = ()
    #: what this term's ``pressure_rho`` code does, for the step plan
    pressure_description: str = ""
    #: "slot=kind" of the component that made the term (set by the scheduler), for messages
    component: str = ""


@dataclass
class PassSource:
    """Generated module source, its dependencies, the stage list and the call signatures."""

    source: str
    dependencies: tuple[str, ...]
    passes: list[tuple[str, str, str]] = field(default_factory=list)
    rates_args: tuple[str, ...] = ()
    extra_passes: tuple[PassSpec, ...] = ()
    dim: int = 2


def import_line(module: str, name: str, alias: str) -> str:
    return f"from {module} import {name} as {alias}"


def _indent(code: str, spaces: int) -> str:
    code = textwrap.dedent(code).strip("\n")
    return textwrap.indent(code, " " * spaces) + "\n" if code else ""


def cell_of_i(dim: int) -> str:
    """Source that splits particle i's cell key ``c`` into (cx, cy[, cz])."""
    if dim == 2:
        return "cy = c // ncx\ncx = c - cy * ncx\n"
    return "ncxy = ncx * ncy\ncz = c // ncxy\ncxy = c - cz * ncxy\ncy = cxy // ncx\ncx = cxy - cy * ncx\n"


def candidates(body: str, dim: int, distances: bool = True, radius: str = "kp[1]",
               periodic: tuple[float, ...] = ()) -> str:
    """Source, at indentation 0, of the loop over the candidates j of particle i with
    ``body`` inside; with ``distances`` it first sets x_ij[k] (x_i − x_j, the nearest image
    on ``periodic`` axes: :func:`separation`) and r2.

    2-D: the 3 rows of 3 contiguous cells around i's cell. 3-D: of the 9 rows of cells
    around i's cell, those whose (y, z) cross-section comes within R = ``radius`` + half the
    cell slack of (y_i, z_i), and in each only the x slabs within √(R² − e²) of x_i, e being
    that distance (see :mod:`sphkit.neighbors`). R covers a pair that is within ``radius``
    now and whose j has moved up to half the slack since the build. ``periodic``: the period
    [m] of every axis, 0 where the axis is not periodic (empty: none is); rows and cells
    beyond a periodic edge are those at the other end (:func:`row_ranges`).
    """
    inner = separation(periodic) + "r2 = dot(x_ij, x_ij)\n" if distances else ""
    inner += textwrap.dedent(body).strip("\n")
    return row_ranges(dim, f"for j in {J_RANGE}:\n" + textwrap.indent(inner, "    ") + "\n", radius, periodic)


#: the comment that every candidate loop generated for a periodic scene carries: a pass that
#: reads cell_start without it was written for a non-periodic grid (``generate`` refuses it)
PERIODIC_MARK = "# candidate rows wrap around the periodic axes"


def separation(periodic: tuple[float, ...] = ()) -> str:
    """Source setting x_ij[k] = x_i[k] − pos[k, j], on each periodic axis a (period L_a =
    ``periodic[a]`` > 0 [m]) the nearest image x_ij − L_a·round(x_ij / L_a): particles are
    wrapped into the period at every neighbour build and move less than the cell slack in
    between, so |x_ij| < L_a/2 picks the image within the support (L_a ≥ 3 cells)."""
    code = "x_ij[k] = x_i[k] - pos[k, j]\n"
    for axis, period in enumerate(periodic):
        if period > 0.0:
            code += f"x_ij[{axis}] -= {float(period)!r} * np.floor(x_ij[{axis}] * {1.0 / period!r} + 0.5)\n"
    return code


def _wrap(var: str, count: str) -> str:
    """Source putting the interior cell index ``var`` back into 1 … ``count`` after a step of
    ±1 beyond an edge (the ghost layers of a periodic axis are empty)."""
    return f"if {var} < 1:\n    {var} += {count}\nelif {var} > {count}:\n    {var} -= {count}\n"


def _x_segments(row_start: str, a: str, b: str, code: str) -> str:
    """Source running ``code`` for the one or two key ranges ``ja``…``jb`` of the interior x
    cells (slabs) ``a``…``b`` (unwrapped indices, within one period) of a row starting at key
    ``row_start`` whose x axis is periodic: the part inside 1 … ncx − 2 and the part beyond an
    edge, wrapped to the other end."""
    return (f"for seg in range(2):\n"
            f"    if seg == 0:\n"
            f"        ja = {row_start} + max({a}, 1)\n"
            f"        jb = {row_start} + min({b}, ncx - 2)\n"
            f"    elif {a} < 1:\n"
            f"        ja = {row_start} + {a} + ncx - 2\n"
            f"        jb = {row_start} + ncx - 2\n"
            f"    elif {b} > ncx - 2:\n"
            f"        ja = {row_start} + 1\n"
            f"        jb = {row_start} + {b} - (ncx - 2)\n"
            f"    else:\n"
            f"        continue\n" + textwrap.indent(code, "    "))


def _is_periodic(periodic: tuple[float, ...], axis: int) -> bool:
    return axis < len(periodic) and periodic[axis] > 0.0


def row_ranges(dim: int, code: str, radius: str = "kp[1]", periodic: tuple[float, ...] = ()) -> str:
    """Source, at indentation 0, of ``code`` run for every row of candidate cells of particle
    i (see :func:`candidates`), with the row's first and last cell keys in ``ja``, ``jb``. On
    ``periodic`` axes (periods [m], 0 = not periodic) the rows and cells beyond an edge are
    those at the other end: a row of x cells crossing a periodic x edge is run as two key
    ranges (:func:`_x_segments`)."""
    if not any(p > 0.0 for p in periodic):
        if dim == 2:
            return ("for row in range(-1, 2):\n    base = (cy + row) * ncx + cx\n    ja = base - 1\n    jb = base + 1\n"
                    + textwrap.indent(code, "    "))
        return (f"win = ({radius} + cell_grid[5]) * (1.0 + 1e-9)\nwin2 = win * win\n"
                "for layer in range(-1, 2):\n"
                "    zl = cell_grid[2] + (cz - 1 + layer) * cell_grid[3]\n"
                "    ez = max(zl - x_i[2], x_i[2] - zl - cell_grid[3], 0.0)\n"
                "    for row in range(-1, 2):\n"
                "        yl = cell_grid[1] + (cy - 1 + row) * cell_grid[3]\n"
                "        ey = max(yl - x_i[1], x_i[1] - yl - cell_grid[3], 0.0)\n"
                "        w2 = win2 - ey * ey - ez * ez\n"
                "        if w2 > 0.0:\n"
                "            w = sqrt(w2)\n"
                "            row_start = ((cz + layer) * ncy + cy + row) * ncx\n"
                "            ja = row_start + max(int((x_i[0] - w - cell_grid[0]) * cell_grid[4]) + 1, 0)\n"
                "            jb = row_start + min(int((x_i[0] + w - cell_grid[0]) * cell_grid[4]) + 1, ncx - 1)\n"
                + textwrap.indent(code, "            "))
    px, py = _is_periodic(periodic, 0), _is_periodic(periodic, 1)
    if dim == 2:
        # a 2-D pass has no ncy argument: the key count is ncx·ncy
        rows = "ry = cy + row\n" + (_wrap("ry", "(cell_start.shape[0] - 2) // ncx - 2") if py else "")
        if px:
            rows += _x_segments("ry * ncx", "cx - 1", "cx + 1", code)
        else:
            rows += "base = ry * ncx + cx\nja = base - 1\njb = base + 1\n" + code
        return f"{PERIODIC_MARK}\nfor row in range(-1, 2):\n" + textwrap.indent(rows, "    ")
    pz = _is_periodic(periodic, 2)
    # the distances e to a row's (y, z) cross-section are those of its image beyond the edge,
    # which the unwrapped index gives; only the keys are wrapped
    if px:
        # floor, not truncation: a window may begin below the first interior slab
        xs = ("sa = int(np.floor((x_i[0] - w - cell_grid[0]) * cell_grid[4])) + 1\n"
              "sb = int(np.floor((x_i[0] + w - cell_grid[0]) * cell_grid[4])) + 1\n"
              + _x_segments("row_start", "sa", "sb", code))
    else:
        xs = ("ja = row_start + max(int((x_i[0] - w - cell_grid[0]) * cell_grid[4]) + 1, 0)\n"
              "jb = row_start + min(int((x_i[0] + w - cell_grid[0]) * cell_grid[4]) + 1, ncx - 1)\n" + code)
    row = ("yl = cell_grid[1] + (cy - 1 + row) * cell_grid[3]\n"
           "ey = max(yl - x_i[1], x_i[1] - yl - cell_grid[3], 0.0)\n"
           "w2 = win2 - ey * ey - ez * ez\n"
           "if w2 > 0.0:\n"
           "    w = sqrt(w2)\n"
           "    ry = cy + row\n" + textwrap.indent(_wrap("ry", "ncy - 2") if py else "", "    ")
           + "    row_start = (rz * ncy + ry) * ncx\n" + textwrap.indent(xs, "    "))
    layer = ("zl = cell_grid[2] + (cz - 1 + layer) * cell_grid[3]\n"
             "ez = max(zl - x_i[2], x_i[2] - zl - cell_grid[3], 0.0)\n"
             "rz = cz + layer\n" + (_wrap("rz", "(cell_start.shape[0] - 2) // (ncx * ncy) - 2") if pz else "")
             + "for row in range(-1, 2):\n" + textwrap.indent(row, "    "))
    return (f"{PERIODIC_MARK}\nwin = ({radius} + cell_grid[5]) * (1.0 + 1e-9)\nwin2 = win * win\n"
            "for layer in range(-1, 2):\n" + textwrap.indent(layer, "    "))


def grid_args(dim: int) -> tuple[str, ...]:
    """The cell-grid arguments of a neighbour pass: cell, cell_start and the grid widths."""
    return ("cell", "cell_start", "ncx", "ncy", "cell_grid") if dim == 3 else ("cell", "cell_start", "ncx")


def neighbour_pass(func: str, args: tuple[str, ...], i_setup: str, pair: str, i_final: str,
                   i_filter: str = "True", radius: str = "kp[1]", branch_free: bool = False,
                   dim: int = 2, periodic: tuple[float, ...] = ()) -> str:
    """Source (vector notation) of a gather-form ``prange`` pass over particles i and their
    neighbours j.

    In ``pair`` the names x_ij[k] (x_i − x_j), r2, r (< ``radius``), i and j are defined,
    in ``i_setup`` and ``i_final`` x_i[k]; particles for which ``i_filter`` is false are
    skipped. ``args`` must include pos and :func:`grid_args` and whatever ``radius`` uses.
    With ``branch_free`` there is no distance test: ``pair`` runs for every candidate of the
    3^d cells, the self pair (r = 0) included, and must itself add zero beyond the support
    (e.g. through ``kernel_fq``). ``periodic``: the scene's periods [m] per axis, 0 where
    an axis is not periodic (:func:`candidates`; ``Scales.periodic``).
    """
    missing = [a for a in ("pos", *grid_args(dim)) if a not in args]
    if missing:
        raise ValueError(f"neighbour pass {func!r} needs argument(s) {missing}")
    pair = "r = sqrt(r2)\n" + textwrap.dedent(pair).strip("\n")
    body = pair if branch_free else "if r2 < rad2:\n" + textwrap.indent(pair, "    ")
    loop_body = (f"        c = cell[i]\n"
                 f"        if c == sentinel or not ({i_filter}):\n"
                 f"            continue\n"
                 f"        x_i[k] = pos[k, i]\n"
                 f"{_indent(i_setup, 8)}{_indent(cell_of_i(dim), 8)}"
                 f"{_indent(candidates(body, dim, radius=radius, periodic=periodic), 8)}{_indent(i_final, 8)}")
    return f'''
@njit({JIT_FLAGS})
def {func}({", ".join(args)}):
    n = pos.shape[1]
    rad2 = ({radius}) * ({radius})
    sentinel = cell_start.shape[0] - 2
{particle_loop(loop_body, dim)}'''


def _code_at(terms: list[Term], point: str, spaces: int) -> str:
    return "".join(_indent(textwrap.dedent(t.code[point]).strip("\n"), spaces) for t in terms if point in t.code)


def _fluid_loop(terms: list[Term], spaces: int, dim: int, with_i_code: bool = True,
                periodic: tuple[float, ...] = ()) -> str:
    """The neighbour loop of a fluid particle i in the rates pass, with the terms' code at
    the insertion points; branch-free when every term with pair code allows it."""
    branch_free = all(t.branch_free for t in terms if any(pt in t.code for pt in PAIR_POINTS))
    if branch_free:
        pair_test = "# branch-free: the self pair and pairs beyond the support add exactly 0\nif True:"
    else:
        pair_test = "if r2 < rs2 and r2 > 0.0:"
    grad = _code_at(terms, "fluid_grad", 0) or "gradc[k] = gradW[k]\ngradm[k] = gradW[k]\n"
    visc_velocity = _code_at(terms, "fluid_visc_velocity", 0) or "vv_ij[k] = v_ij[k]\n"
    body = (
        "r = sqrt(r2)\nm_j = mass[j]\nrho_j = rho[j]\n"
        + _code_at(terms, "fluid_pair_pre", 0)
        + "f = dw_norm * inv_h * kernel_fq(r * inv_h)\ngradW[k] = f * x_ij[k]\n"
        + grad
        + "v_ij[k] = v_i[k] - vel[k, j]\ndrho_i += m_j * dot(v_ij, gradc)\n"
        + _code_at(terms, "fluid_continuity", 0)
        + visc_velocity
        + "pij = pr2_i + pr2[j]\n"
        + _code_at(terms, "fluid_momentum", 0)
        + "acc_i[k] -= m_j * pij * gradm[k]"
    )
    out = _indent(candidates(pair_test + "\n" + textwrap.indent(body, "    "), dim, periodic=periodic), spaces)
    if with_i_code:
        out = _code_at(terms, "fluid_i", spaces) + out + _code_at(terms, "fluid_final", spaces)
    return out


def pass_arrays(spec: PassSpec) -> tuple[set[str], set[str]]:
    """(arguments the pass reads, arguments it assigns) from its source: an argument that is
    subscript-assigned anywhere in the source is written, every other one read."""
    from sphkit.physics.vocabulary import _names

    written = _names(spec.source)[2]
    args = set(spec.args)
    return args - written, args & written


def check_phase_order(passes: list[PassSpec]) -> list[PassSpec]:
    """The per-evaluation passes sorted by phase (stable within a phase), checked so that
    every pass reads fields of the current evaluation: a pass that reads an array which a
    later pass assigns is an error, and so is a pass that assigns ρ without p and p/ρ² (the
    ``eos`` phase's outputs, which every later pass reads)."""
    for ps in passes:
        if ps.phase not in PHASES or ps.phase in ("eos", "rates"):
            raise ValueError(f"pass {ps.name!r}: phase {ps.phase!r} is not one a component may use; "
                             f"allowed: {[p for p in PHASES if p not in ('eos', 'rates')]}")
    order = sorted((ps for ps in passes if ps.phase not in ("integrate", "filters")),
                   key=lambda ps: PHASES.index(ps.phase))
    for a_idx, a in enumerate(order):
        reads, writes = pass_arrays(a)
        if "rho" in writes and not {"p", "pr2"} <= writes:
            raise ValueError(f"pass {a.name!r} ({a.phase}) assigns rho but not p and pr2: later passes "
                             "would read a pressure of another density")
        for b in order[a_idx + 1:]:
            stale = reads & pass_arrays(b)[1]
            if stale:
                raise ValueError(f"pass {a.name!r} (phase {a.phase}) reads {sorted(stale)}, which pass "
                                 f"{b.name!r} (phase {b.phase}) assigns later in the evaluation: "
                                 "declare the passes' phases so that fields are written before they are read")
    return order


def _kernel_and_eos(components: dict, dim: int, terms: list[Term]) -> tuple[list[str], str]:
    """Import lines of the kernel's and the EOS's jitted functions, and the source of a
    generated ``kernel_fq`` where the kernel has no division-free gradient factor."""
    kernel, eos = components["kernel"], components["eos"]
    w_name, dwdq_name = kernel.shape_names(dim)
    kmod, emod = type(kernel).__module__, type(eos).__module__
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
    fq = kernel.gradient_factor(dim)
    if fq is not None:
        imports.append(import_line(kmod, fq.__name__, "kernel_fq"))
        return imports, ""
    return imports, f'''

@njit(cache=True, error_model='numpy')
def kernel_fq(q):
    # F(q) = (dw/dq)/q of {type(kernel).__name__}, which supplies no division-free form; any
    # finite value at q = 0 will do, since it multiplies x_ii = 0
    return kernel_dwdq(q) / q if q > 0.0 else 0.0
'''


def _fluid_source(terms: list[Term], dim: int, periodic: tuple[float, ...] = ()) -> str:
    """The code of a fluid particle i in the rates pass (indentation 12). Where terms act
    only on neighbours of some tags (``pair_near_tags``), their pair code runs in a second
    copy of the loop, taken only by particles with such a candidate."""
    near_tags = [w for t in terms for w in t.pair_near_tags]
    near_tags = [w for i, w in enumerate(near_tags) if w not in near_tags[:i]]
    if not near_tags:
        return _fluid_loop(terms, 12, dim, periodic=periodic)
    far_terms = [t if not t.pair_near_tags else
                 Term(t.name, code={k: v for k, v in t.code.items() if k not in PAIR_POINTS})
                 for t in terms]
    near_test = " or ".join(f"tag[j] == {w}" for w in near_tags)
    loops = (
        _indent("n_near = 0\n" + candidates(f"n_near += 1 if ({near_test}) else 0", dim, distances=False,
                                             periodic=periodic)
                + "if n_near > 0:", 12)
        + _fluid_loop(terms, 16, dim, with_i_code=False, periodic=periodic)
        + _indent("else:", 12)
        + _fluid_loop(far_terms, 16, dim, with_i_code=False, periodic=periodic))
    return _code_at(terms, "fluid_i", 12) + loops + _code_at(terms, "fluid_final", 12)


def _fluid_count(dim: int, periodic: tuple[float, ...] = ()) -> str:
    """Source setting ``n_fluid``, the fluid particles in the 3^d cells around i's cell
    (whole rows, no narrowing), from the prefix counts ``fluid_start`` (two loads per row);
    on ``periodic`` axes the cells beyond an edge are those at the other end."""
    if not any(p > 0.0 for p in periodic):
        if dim == 2:
            row = "n_fluid += fluid_start[base + 2] - fluid_start[base - 1]"
            return f"n_fluid = 0\nfor row in range(-1, 2):\n    base = (cy + row) * ncx + cx\n    {row}\n"
        row = ("n_fluid += fluid_start[row_start + min(cx + slabs, ncx - 1) + 1]"
               " - fluid_start[row_start + max(cx - slabs, 0)]")
        return ("n_fluid = 0\nslabs = int(cell_grid[6])\nfor layer in range(-1, 2):\n    for row in range(-1, 2):\n"
                f"        row_start = ((cz + layer) * ncy + cy + row) * ncx\n        {row}\n")
    px, py = _is_periodic(periodic, 0), _is_periodic(periodic, 1)
    count = "n_fluid += fluid_start[jb + 1] - fluid_start[ja]\n"
    reach = "1" if dim == 2 else "slabs"
    if px:
        xs = _x_segments("row_start", f"cx - {reach}", f"cx + {reach}", count)
    else:
        xs = (f"ja = row_start + max(cx - {reach}, 0)\njb = row_start + min(cx + {reach}, ncx - 1)\n" + count)
    ny = "(cell_start.shape[0] - 2) // ncx - 2" if dim == 2 else "ncy - 2"
    rows = "ry = cy + row\n" + (_wrap("ry", ny) if py else "")
    if dim == 2:
        return ("n_fluid = 0\nfor row in range(-1, 2):\n"
                + textwrap.indent(rows + "row_start = ry * ncx\n" + xs, "    "))
    layer = ("rz = cz + layer\n"
             + (_wrap("rz", "(cell_start.shape[0] - 2) // (ncx * ncy) - 2") if _is_periodic(periodic, 2) else "")
             + "for row in range(-1, 2):\n"
             + textwrap.indent(rows + "row_start = (rz * ncy + ry) * ncx\n" + xs, "    "))
    return "n_fluid = 0\nslabs = int(cell_grid[6])\nfor layer in range(-1, 2):\n" + textwrap.indent(layer, "    ")


def _wall_source(wall_tags: list[str], dim: int, skip_dry_rows: bool = True,
                 periodic: tuple[float, ...] = ()) -> str:
    """The ``elif`` branch of the rates pass for continuity-evolved wall particles: Dρ/Dt from
    fluid neighbours only; '' if no tag is continuity-evolved. A wall particle with no FLUID
    particle in its 3^d cells is skipped; with ``skip_dry_rows`` so is each row of cells
    without one. A scene with an inlet sums every row: its buffer particles (not counted in
    ``fluid_start``) enter the sums of a wall that fluid has reached."""
    if not wall_tags:
        return ""
    # branch-free as the fluid loop: the fluid test is a select, not a branch; a row whose
    # cells hold no FLUID particle (behind the wall face) is skipped from the prefix counts
    row_test = "if fluid_start[jb + 1] - fluid_start[ja] > 0:" if skip_dry_rows else "if True:"
    wall_pair = row_ranges(dim, f"""{row_test}
    for j in {J_RANGE}:
{textwrap.indent(separation(periodic), "        ")}        r2 = dot(x_ij, x_ij)
        mf = mass[j] if tag[j] == FLUID else 0.0
        f = mf * dw_norm * inv_h * kernel_fq(sqrt(r2) * inv_h)
        drho_i += f * sum((v_i[m] - vel[m, j]) * x_ij[m] for m in dims)
""", periodic=periodic)
    return f'''        elif tag_mode[tag_i] == {MODE_CONTINUITY}:
            # continuity-evolved wall particle: continuity from fluid neighbours only; most
            # wall particles have no fluid in the cells around them, which the per-cell counts tell
{_indent(_fluid_count(dim, periodic), 12)}            if n_fluid > 0:
{_indent(wall_pair, 16)}'''


def _pressure_body(terms: list[Term]) -> str:
    """The body of the pressure pass's loop (indentation 8), with ``pressure_rho`` code."""
    pressure_rho = _code_at(terms, "pressure_rho", 0)
    if not pressure_rho:
        return _indent("pi = eos_pressure(rho[i], ep)", 8)
    return _indent("tag_i = tag[i]\nrho_i = rho[i]\nrhoe = rho_i\n" + pressure_rho + "pi = eos_pressure(rhoe, ep)", 8)


def _stages(eos, terms: list[Term], order: list[PassSpec], wall_tags: list[str]) -> list[tuple[str, str, str]]:
    """(phase, name, description) of the evaluation's passes, for the step plan."""
    pressure_what = "; ".join(t.pressure_description for t in terms if t.pressure_description)
    stages = [("eos", "pressure", f"p = {eos.kind}(ρ) for every particle" + (f"; {pressure_what}" if pressure_what else ""))]
    stages += [(ps.phase, ps.name, ps.description) for ps in order if PHASES.index(ps.phase) < PHASES.index("rates")]
    described = ["continuity Σ m_j v_ij·∇W", "pressure gradient"]
    described += [t.description for t in terms if t.description]
    described.append("gravity")
    walls = f"; walls ({', '.join(w.lower() for w in wall_tags)}): continuity from fluid neighbours" if wall_tags else ""
    stages.append(("rates", "rates", "fluid: " + " + ".join(described) + walls))
    stages += [(ps.phase, ps.name, ps.description) for ps in order if ps.phase == "post_rates"]
    return stages


def generate(components: dict, dim: int, terms: list[Term], tags=None,
             periodic: tuple[float, ...] = ()) -> PassSource:
    """Source of ``pressure_pass``, ``rates_pass`` and the terms' passes for these components.

    ``tags``: the scene's :class:`~sphkit.particles.TagTable` (tags beyond the built-in ones
    become module constants). ``periodic``: the period [m] of every axis, 0 where it is not
    periodic (empty: none is); the candidate loops then wrap around those axes
    (:func:`candidates`), and a term's pass that loops over cells without that wrap is
    refused. The terms' snippets are first checked against the vocabulary
    (:func:`sphkit.physics.vocabulary.check_terms`); then the whole module is written in the
    vector notation and expanded for ``dim`` (:func:`sphkit.codegen.expand_vectors`).

    The gradient factor (dW/dr)/r = σ/h^(d+2)·F(q), F = (dw/dq)/q, comes from the kernel's
    ``gradient_factor`` (division-free) or, if it has none, from a generated ``kernel_fq``
    that divides dw/dq by q (0 at q = 0, where it multiplies x_ii = 0). Both are zero beyond
    the support. The fluid neighbour loop is *branch-free* when every term with pair code
    declares ``branch_free``: every candidate of the 3^d cells is then summed, the self pair
    and the pairs beyond the support adding exactly 0 (x_ii = 0, f = 0). Without the branch
    LLVM vectorises the whole pair body (packed sqrt and FMAs). Otherwise the loop keeps the
    test ``0 < r² < support²``.
    """
    from sphkit.codegen import expand_vectors
    from sphkit.physics.vocabulary import check_terms

    if dim not in (2, 3):
        raise ValueError(f"the compiled passes support dim = 2 or 3, got dim = {dim}")
    eos = components["eos"]
    imports, fq_source = _kernel_and_eos(components, dim, terms)
    check_terms(terms, sound_speed=bool(eos.sound_speed_name), tags=tuple(tags.values) if tags else None)
    deps = {type(components["kernel"]).__module__, type(eos).__module__, "sphkit.particles", __name__}
    for comp in components.values():
        deps.update(comp.jit_sources())
    args = list(base_args(dim))
    extra_passes: list[PassSpec] = []
    wall_tags: list[str] = []
    for t in terms:
        imports += [i for i in t.imports if i not in imports]
        deps.update(t.dependencies)
        args += [a for a in t.args if a not in args]
        extra_passes += t.passes
        wall_tags += [w for w in t.continuity_tags if w not in wall_tags]
    names = [ps.func for ps in extra_passes]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise ValueError(f"two passes are both named {dup}: " + ", ".join(
            f"{ps.name!r}" for ps in extra_passes if ps.func in dup))
    order = check_phase_order(extra_passes)
    if any(p > 0.0 for p in periodic):
        flat = [ps.name for ps in extra_passes if "cell_start[" in ps.source and PERIODIC_MARK not in ps.source]
        if flat:
            raise ValueError(f"passes {flat} loop over the cells of a non-periodic grid, and this scene has periodic "
                             f"axes (periods {list(periodic)} m): build their loops with neighbour_pass(..., "
                             "periodic=scales.periodic) or candidates(..., periodic=...)")
    pass_sources = "\n".join(textwrap.dedent(ps.source) for ps in extra_passes)
    inlet_scene = any(t.prescribed_tags for t in terms)
    rates_body = f"""        tag_i = tag[i]
        c = cell[i]
        drho[i] = 0.0
        acc[k, i] = 0.0
        if c == sentinel:
            continue
        x_i[k] = pos[k, i]
        v_i[k] = vel[k, i]
        rho_i = rho[i]
        pr2_i = pr2[i]
{_indent(cell_of_i(dim), 8)}        drho_i = 0.0
        acc_i[k] = 0.0
        if tag_mode[tag_i] == {MODE_MOVES}:
{_fluid_source(terms, dim, periodic)}            acc[k, i] = acc_i[k] + g[k]
{_wall_source(wall_tags, dim, skip_dry_rows=not inlet_scene, periodic=periodic)}        drho[i] = drho_i
"""
    source = f'''"""Generated by sphkit.physics.wcsph; do not edit.
dim: {dim}
components: {", ".join(f"{s}={c.kind}" for s, c in components.items())}
terms: {", ".join(t.name for t in terms) or "-"}
"""
from math import sqrt, acos, cos, gcd

import numpy as np
from numba import njit, prange

from sphkit.particles import FLUID, DUMMY, REPULSIVE, INLET, INACTIVE, LOST
{tags.constants_source() if tags else ""}{chr(10).join(imports)}
{fq_source}

@njit({JIT_FLAGS})
def pressure_pass(rho, p, pr2, tag, ep):
    n = rho.shape[0]
    for i in prange(n):
{_pressure_body(terms)}        p[i] = pi
        pr2[i] = pi / (rho[i] * rho[i])


@njit({JIT_FLAGS})
def rates_pass({", ".join(args)}):
    n = rho.shape[0]
    inv_h = kp[0]
    rs2 = kp[1] * kp[1]
    dw_norm = kp[3]
    sentinel = cell_start.shape[0] - 2
{particle_loop(rates_body, dim)}
{pass_sources}
'''
    if inlet_scene:
        # particles of prescribed motion (an inlet's buffer) are fluid fed into the scene: the
        # sums over fluid neighbours (wall pressure and density, filters) include them
        source = source.replace("tag[j] == FLUID", "(tag[j] == FLUID or tag[j] == INLET)")
    return PassSource(expand_vectors(source, dim), tuple(sorted(deps)), _stages(eos, terms, order, wall_tags),
                      tuple(args), tuple(order) + tuple(ps for ps in extra_passes if ps.phase in ("integrate", "filters")),
                      dim)
