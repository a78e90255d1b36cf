"""The term vocabulary: the symbols a component's code may read and write at each insertion
point of the compiled passes, and the check of every snippet against it.

Snippets are Python statements in the *vector notation* of :mod:`sphkit.codegen`: a vector
symbol is written with the free index ``k`` (``acc_i[k] += fr * x_ij[k]`` is one statement
per component), ``dot(a, b)``, ``sum(e for m in dims)``, ``for m in dims:`` and ``dim``, so
that one snippet serves d = 2 and d = 3. The check runs when the module is generated, before
numba sees the code: a symbol that is unknown at that point, written where it is read-only,
or a temporary that two components both define is an error naming the component, the
insertion point and the symbol.

The table :data:`SYMBOLS` is the reference; ``docs/plugins.md`` prints it.
"""

from __future__ import annotations

import ast
import builtins
import textwrap
from dataclasses import dataclass

from sphkit.codegen import FREE_INDEX

#: insertion points of the rates pass, in the order their code runs for a fluid particle i
RATES_POINTS = ("fluid_i", "fluid_pair_pre", "fluid_grad", "fluid_continuity", "fluid_visc_velocity",
                "fluid_momentum", "fluid_final")
#: pair points: inside the loop over the neighbours j of i
PAIR_POINTS = RATES_POINTS[1:-1]
#: the insertion point of the pressure pass (every particle i)
PRESSURE_POINTS = ("pressure_rho",)
POINTS = RATES_POINTS + PRESSURE_POINTS


@dataclass(frozen=True)
class Symbol:
    """One symbol of the vocabulary.

    ``shape``: "scalar", "vector" (d components, written ``name[k]``) or "index".
    ``read``: insertion points where its value may be read. ``write``: points where a snippet
    may assign it (``accumulate``: only with ``+=``/``-=``).
    """

    name: str
    shape: str
    units: str
    meaning: str
    read: tuple[str, ...]
    write: tuple[str, ...] = ()
    accumulate: bool = False


_ALL_RATES = RATES_POINTS
_PAIRS_ON = PAIR_POINTS


def _from(point: str) -> tuple[str, ...]:
    """The pair points from ``point`` on."""
    return PAIR_POINTS[PAIR_POINTS.index(point):]


SYMBOLS: tuple[Symbol, ...] = (
    # particle i (rates pass)
    Symbol("i", "index", "1", "index of particle i", _ALL_RATES + PRESSURE_POINTS),
    Symbol("tag_i", "scalar", "1", "tag of particle i", _ALL_RATES + PRESSURE_POINTS),
    Symbol("x_i", "vector", "m", "position of i", _ALL_RATES),
    Symbol("v_i", "vector", "m s-1", "velocity of i", _ALL_RATES),
    Symbol("rho_i", "scalar", "kg m-3", "density of i", _ALL_RATES + PRESSURE_POINTS),
    Symbol("pr2_i", "scalar", "Pa m6 kg-2", "p_i / ρ_i²", _ALL_RATES),
    Symbol("inv_h", "scalar", "m-1", "1/h", _ALL_RATES),
    Symbol("acc_i", "vector", "m s-2", "acceleration of i without gravity (sum so far)",
           _ALL_RATES, _ALL_RATES, accumulate=True),
    Symbol("drho_i", "scalar", "kg m-3 s-1", "Dρ_i/Dt (sum so far)", _ALL_RATES, _ALL_RATES,
           accumulate=True),
    # the pair (i, j)
    Symbol("j", "index", "1", "index of neighbour j", _PAIRS_ON),
    Symbol("x_ij", "vector", "m", "x_i − x_j", _PAIRS_ON),
    Symbol("r2", "scalar", "m2", "|x_ij|²", _PAIRS_ON),
    Symbol("r", "scalar", "m", "|x_ij|", _PAIRS_ON),
    Symbol("rho_j", "scalar", "kg m-3", "density of j", _PAIRS_ON),
    Symbol("m_j", "scalar", "kg (m^(3−d))", "mass of j in every SPH sum; 0 keeps j out of them",
           _PAIRS_ON, ("fluid_pair_pre",)),
    Symbol("f", "scalar", "m-(d+2)", "gradient factor (dW/dr)/r, ∇_i W_ij = f x_ij",
           _from("fluid_grad")),
    Symbol("gradW", "vector", "m-(d+1)", "raw kernel gradient ∇_i W_ij", _from("fluid_grad")),
    Symbol("gradc", "vector", "m-(d+1)", "gradient used by the continuity sum",
           _from("fluid_continuity"), ("fluid_grad",)),
    Symbol("gradm", "vector", "m-(d+1)", "gradient used by the momentum sum",
           _from("fluid_continuity"), ("fluid_grad",)),
    Symbol("v_ij", "vector", "m s-1", "v_i − v_j", _from("fluid_continuity")),
    Symbol("vv_ij", "vector", "m s-1", "relative velocity seen by the viscous term (default v_ij)",
           ("fluid_momentum",), ("fluid_visc_velocity",)),
    Symbol("pij", "scalar", "Pa m6 kg-2", "p_i/ρ_i² + p_j/ρ_j² (+ Π_ij added by viscosity)",
           ("fluid_momentum",), ("fluid_momentum",), accumulate=True),
    # pressure pass
    Symbol("rhoe", "scalar", "kg m-3", "density from which the EOS evaluates p_i (initially ρ_i)",
           PRESSURE_POINTS, PRESSURE_POINTS),
)
SYMBOL = {s.name: s for s in SYMBOLS}

#: pass arguments every rates pass has (particle arrays, indexed [i], [j], [k, i], ...)
ARRAYS = {
    "pos": "positions (d, n) [m]", "vel": "velocities (d, n) [m s-1]", "rho": "density (n,) [kg m-3]",
    "p": "pressure (n,) [Pa]", "pr2": "p/ρ² (n,)", "mass": "mass (n,) [kg]", "tag": "tag (n,) int8",
    "tag_mode": "what the passes do with each tag (indexed by tag): 2 moves, 1 density only, 0 fixed",
    "fluid_start": "fluid particles in the cells before each cell key (cells a..b hold fluid_start[b + 1] − fluid_start[a])",
}
#: parameters every pass may read: the kernel's tuple, the EOS tuple, gravity (d,) [m s-2]
PARAMS = {"kp": "kernel (1/h [m-1], support radius [m], σ/h^d [m-d], σ/h^(d+1) [m-(d+1)])",
          "ep": "equation-of-state tuple (ρ0 first)",
          "g": "gravity vector (d,) [m s-2]"}
#: callable in every snippet
FUNCTIONS = {
    "kernel_w": "w(q), the kernel shape (unnormalised)", "kernel_dwdq": "dw/dq",
    "kernel_fq": "(dw/dq)/q, zero beyond the support", "eos_pressure": "p(ρ, ep) [Pa]",
    "eos_density": "ρ(p, ep) [kg m-3]", "eos_sound_speed": "c(ρ, ep) = √(dp/dρ) [m s-1] (if the EOS has one)",
    "sqrt": "math.sqrt", "dot": "dot(a, b) of two vectors",
}
#: tag constants (int8) usable in snippets
TAGS = ("FLUID", "DUMMY", "REPULSIVE", "INLET", "INACTIVE", "LOST")
_BUILTINS = {"min", "max", "abs", "float", "int", "bool", "range", "len", "sum", "np", "math", "True",
             "False", "None", "dims", "dim", FREE_INDEX}
#: locals of the pass templates themselves: no snippet may assign them
TEMPLATE_LOCALS = {"n", "c", "cx", "cy", "cz", "cxy", "ncxy", "base", "row", "layer", "sentinel", "rs2",
                   "dw_norm", "n_near", "n_fluid", "mf", "pi", "rad2", "ja", "jb", "q", "win", "win2", "zl", "ez",
                   "yl", "ey", "w2", "w", "row_start", "slabs", "bsz", "nblk", "stride", "slot", "blk"}


class TermError(ValueError):
    """A component's code does not fit the term vocabulary."""


def _names(code: str) -> tuple[set[str], set[str], set[str], set[str]]:
    """(loaded names, assigned names, names whose subscripts are assigned, names bound by
    ``for``/generators) of a snippet. ``v[k] = …`` and ``v[k] += …`` assign ``v``."""
    tree = ast.parse(textwrap.dedent(code))
    loads, stores, sub_stores, bound = set(), set(), set(), set()
    targets = set()
    for node in ast.walk(tree):
        tgts = node.targets if isinstance(node, ast.Assign) else (
            [node.target] if isinstance(node, (ast.AugAssign, ast.AnnAssign)) else [])
        for t in tgts:
            if isinstance(t, ast.Subscript) and isinstance(t.value, ast.Name):
                sub_stores.add(t.value.id)
                targets.add(id(t.value))
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and id(node) not in targets:
            (loads if isinstance(node.ctx, ast.Load) else stores).add(node.id)
        elif isinstance(node, (ast.For, ast.comprehension)):
            for t in ast.walk(node.target):
                if isinstance(t, ast.Name):
                    bound.add(t.id)
    return loads, stores, sub_stores, bound


def import_aliases(lines) -> set[str]:
    out = set()
    for line in lines:
        for node in ast.walk(ast.parse(line)):
            if isinstance(node, ast.alias):
                out.add(node.asname or node.name.split(".")[0])
    return out


def check_terms(terms, *, sound_speed: bool, tags=None) -> None:
    """Check every term's snippets against the vocabulary (see the module docstring).

    Raises :class:`TermError` naming the component, the insertion point and the symbol for:
    an unknown insertion point; a name that is neither a symbol readable there, an argument,
    parameter or array the term declares, a function, a tag constant nor a temporary of the
    same term; an assignment of a symbol that is read-only there (or not by ``+=``/``-=`` where
    it accumulates); a temporary two terms both assign; two terms declaring one parameter or
    array; a base array assigned by a snippet.
    """
    owner_of_param: dict[str, str] = {}
    owner_of_array: dict[str, str] = {}
    owner_of_temp: dict[str, str] = {}
    functions = set(FUNCTIONS) - ({"eos_sound_speed"} if not sound_speed else set())
    tag_names = set(tags) if tags else set(TAGS)
    for t in terms:
        who = term_label(t)
        for name in t.params:
            if name in owner_of_param or name in ARRAYS or name in PARAMS:
                other = owner_of_param.get(name, "the rates pass")
                raise TermError(f"{who} declares parameter {name!r}, which {other} already declares; "
                                "rename it (prefix it with the component's name)")
            owner_of_param[name] = who
        for name in t.arrays:
            if name in owner_of_array or name in ARRAYS:
                other = owner_of_array.get(name, "the particle state")
                raise TermError(f"{who} declares array {name!r}, which {other} already declares; "
                                "rename it (prefix it with the component's name)")
            owner_of_array[name] = who
    declared_args = set(ARRAYS) | set(PARAMS) | set(owner_of_param) | set(owner_of_array)
    for t in terms:
        who = term_label(t)
        unknown = set(t.code) - set(POINTS)
        if unknown:
            raise TermError(f"{who}: unknown insertion point(s) {sorted(unknown)}; known: {list(POINTS)}")
        for a in t.args:
            if a not in declared_args:
                raise TermError(f"{who} lists pass argument {a!r}, which no component declares as a "
                                "parameter (Term.params) or array (Term.arrays)")
        own = set(t.args) | set(t.params) | set(t.arrays) | import_aliases(t.imports)
        temps: set[str] = set()
        for point in POINTS:
            if point not in t.code:
                continue
            try:
                loads, stores, sub_stores, bound = _names(t.code[point])
            except SyntaxError as e:
                raise TermError(f"{who} at {point!r}: not valid Python: {e}") from None
            temps_here = set()
            for name in sub_stores:
                if name in ARRAYS:
                    raise TermError(f"{who} assigns entries of the particle array {name!r} at {point!r}; "
                                    "snippets may assign only the arrays their term declares (Term.arrays)")
                if name in t.arrays or (name in SYMBOL and SYMBOL[name].shape == "vector"):
                    stores_checked = name in SYMBOL
                    if stores_checked and point not in SYMBOL[name].write:
                        sym = SYMBOL[name]
                        where = f"writable at {list(sym.write)}" if sym.write else "read-only"
                        raise TermError(f"{who} assigns {name!r} at {point!r}; {name!r} ({sym.meaning}) is {where}")
                    continue
                stores = stores | {name}
            for name in stores:
                sym = SYMBOL.get(name)
                if sym is not None:
                    if point not in sym.write:
                        where = f"writable at {list(sym.write)}" if sym.write else "read-only"
                        raise TermError(f"{who} assigns {name!r} at {point!r}; {name!r} ({sym.meaning}) is {where}")
                    continue
                if name in ARRAYS or name in PARAMS or name in FUNCTIONS or name in tag_names or name in _BUILTINS:
                    raise TermError(f"{who} assigns {name!r} at {point!r}, which is not a local of the pass")
                if name in TEMPLATE_LOCALS:
                    raise TermError(f"{who} assigns {name!r} at {point!r}, a local of the pass template; "
                                    "choose another name")
                if name in own:
                    raise TermError(f"{who} assigns its argument {name!r} at {point!r}")
                other = owner_of_temp.get(name)
                if other is not None and other != who:
                    raise TermError(f"{who} and {other} both use the temporary {name!r}; "
                                    "prefix temporaries with the component's name")
                temps_here.add(name)
            _check_accumulation(who, point, t.code[point])
            written_symbols = (stores | sub_stores) & set(SYMBOL)  # readable once assigned
            known = (own | temps | temps_here | bound | functions | tag_names | _BUILTINS | written_symbols
                     | set(ARRAYS) | set(PARAMS)
                     | {s.name for s in SYMBOLS if point in s.read})
            for name in sorted(loads - known):
                if hasattr(builtins, name) and name not in {"print", "open", "exec", "eval"}:
                    continue
                sym = SYMBOL.get(name)
                hint = (f" ({name!r} is readable at {list(sym.read)})" if sym else
                        " (an array or parameter must be declared in Term.arrays/params and listed in Term.args)")
                raise TermError(f"{who} reads unknown symbol {name!r} at {point!r}{hint}")
            temps |= temps_here
            for name in temps_here:
                owner_of_temp[name] = who


def _check_accumulation(who: str, point: str, code: str) -> None:
    """An accumulating symbol (acc_i, drho_i, pij) is assigned only by += or −=."""
    for node in ast.walk(ast.parse(textwrap.dedent(code))):
        targets = node.targets if isinstance(node, ast.Assign) else []
        for tgt in targets:
            base = tgt.value if isinstance(tgt, ast.Subscript) else tgt
            if isinstance(base, ast.Name) and base.id in SYMBOL and SYMBOL[base.id].accumulate:
                raise TermError(f"{who} assigns {base.id!r} with '=' at {point!r}; it accumulates "
                                "the other terms' contributions: use += or -=")


def term_label(t) -> str:
    return f"term {t.name!r}" + (f" of {t.component}" if getattr(t, "component", "") else "")


def vocabulary_table() -> str:
    """The vocabulary as a Markdown table (for docs/plugins.md)."""
    rows = ["| symbol | shape | units | meaning | readable at | writable at |", "|---|---|---|---|---|---|"]
    for s in SYMBOLS:
        name = f"`{s.name}[k]`" if s.shape == "vector" else f"`{s.name}`"
        write = ", ".join(s.write) + (" (+=/−=)" if s.accumulate else "") if s.write else "—"
        read = "all rates points" if s.read[:len(RATES_POINTS)] == RATES_POINTS else ", ".join(s.read)
        meaning = s.meaning.replace("|", "\\|")  # a literal | inside a Markdown table cell
        rows.append(f"| {name} | {s.shape} | {s.units} | {meaning} | {read} | {write} |")
    return "\n".join(rows)
