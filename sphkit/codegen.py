"""Generated, cached numba modules: one ``.py`` file per component combination.

Factory closures over jitted functions are never numba cache hits in a new process (numba
issue #6264), and code made by ``exec`` cannot be cached at all. A real module file, named by a
hash of its own source, of the source of every module it imports jitted functions from, of the
sphkit and numba versions and of the jit flags, *is* a cache hit in a new process (~10 ms), and
any change to a component produces a new name and therefore a fresh compile (numba's own cache
index only checks the caller's file, not its callees).
"""

from __future__ import annotations

import ast
import copy
import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
import textwrap
from pathlib import Path

import numba

import sphkit


def cache_dir() -> Path:
    """Where generated modules (and numba's cache beside them) live.

    ``$SPHKIT_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/sphkit`` or ``~/.cache/sphkit``.
    """
    env = os.environ.get("SPHKIT_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sphkit"


def _module_source(name: str) -> str:
    return inspect.getsource(importlib.import_module(name))


def source_key(source: str, dependencies: tuple[str, ...]) -> str:
    """Hash of a generated module's source (which holds its jit flags), its dependencies'
    sources and the sphkit and numba versions."""
    h = hashlib.sha256()
    for part in (source, sphkit.__version__, numba.__version__, *sorted(set(dependencies))):
        h.update(part.encode())
        h.update(b"\0")
    for dep in sorted(set(dependencies)):
        h.update(_module_source(dep).encode())
    return h.hexdigest()[:20]


def load_generated(source: str, dependencies: tuple[str, ...], prefix: str = "pass"):
    """Write ``source`` to ``cache_dir()/sphkit_<prefix>_<hash>.py`` (once) and import it."""
    key = source_key(source, dependencies)
    modname = f"sphkit_gen_{prefix}_{key}"
    if modname in sys.modules:
        return sys.modules[modname]
    directory = cache_dir() / "generated"
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{modname}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(source)
        os.replace(tmp, path)  # atomic: parallel workers never see a half-written module
    spec = importlib.util.spec_from_file_location(modname, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[modname] = module
    spec.loader.exec_module(module)
    return module


# --------------------------------------------------------------------------------------------
# Dimension-generic source: vector notation expanded per component at generation time
# --------------------------------------------------------------------------------------------
#: the free index of the vector notation: a statement that uses it is repeated for k = 0 … d−1
FREE_INDEX = "k"


class _Substitute(ast.NodeTransformer):
    """Replace the names in ``values`` by integer constants."""

    def __init__(self, values: dict[str, int]):
        self.values = values

    def visit_Name(self, node):
        if node.id in self.values and isinstance(node.ctx, ast.Load):
            return ast.copy_location(ast.Constant(self.values[node.id]), node)
        return node


def _uses_name(node, name: str) -> bool:
    return any(isinstance(n, ast.Name) and n.id == name for n in ast.walk(node))


def _constant_index(node):
    """The int (or tuple of ints) a subscript slice is, or None."""
    if isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool):
        return (node.value,)
    if isinstance(node, ast.Tuple) and node.elts and all(
            isinstance(e, ast.Constant) and isinstance(e.value, int) for e in node.elts):
        return tuple(e.value for e in node.elts)
    return None


class VectorExpander(ast.NodeTransformer):
    """Expands the vector notation of generated pass source for dimension ``dim``:

    * ``for m in dims:`` (any loop name) is unrolled, ``m`` becoming 0 … d−1;
    * a simple statement (assignment, augmented assignment, expression) that uses the free
      index ``k`` is repeated for k = 0 … d−1;
    * ``sum(e for m in dims)`` becomes e(0) + … + e(d−1); ``dot(a, b)`` becomes
      a[0]·b[0] + …; ``dim`` becomes the integer d;
    * a subscript of a *local* name by integer constants, ``x_ij[1]`` or ``L[0, 1]``, becomes
      the scalar local ``x_ij_1`` / ``L_0_1`` (so that vectors stay in registers). Names in
      ``arrays`` (pass arguments: particle arrays and parameter tuples) keep their subscripts.
    """

    def __init__(self, dim: int, arrays):
        self.dim = dim
        self.arrays = set(arrays)

    # statements ----------------------------------------------------------------------------
    def _unroll(self, body, name):
        out = []
        for c in range(self.dim):
            for stmt in body:
                new = _Substitute({name: c}).visit(copy.deepcopy(stmt))
                res = self.visit(new)
                out.extend(res if isinstance(res, list) else [res])
        return out

    def visit_For(self, node):
        if isinstance(node.iter, ast.Name) and node.iter.id == "dims":
            if not isinstance(node.target, ast.Name) or node.orelse:
                raise SyntaxError("'for ... in dims' needs a plain loop name and no else")
            return self._unroll(node.body, node.target.id)
        return self.generic_visit(node)

    def _simple(self, node):
        if _uses_name(node, FREE_INDEX):
            return self._unroll([node], FREE_INDEX)
        return self.generic_visit(node)

    visit_Assign = visit_AugAssign = visit_Expr = visit_AnnAssign = _simple

    # expressions ---------------------------------------------------------------------------
    def visit_Name(self, node):
        if node.id == "dim" and isinstance(node.ctx, ast.Load):
            return ast.copy_location(ast.Constant(self.dim), node)
        return node

    def _sum(self, terms):
        expr = terms[0]
        for t in terms[1:]:
            expr = ast.BinOp(expr, ast.Add(), t)
        return self.visit(expr)

    def visit_Call(self, node):
        f = node.func
        if isinstance(f, ast.Name) and f.id == "dot" and len(node.args) == 2 and not node.keywords:
            a, b = node.args
            terms = [ast.BinOp(ast.Subscript(copy.deepcopy(a), ast.Constant(c), ast.Load()), ast.Mult(),
                               ast.Subscript(copy.deepcopy(b), ast.Constant(c), ast.Load()))
                     for c in range(self.dim)]
            return ast.copy_location(self._sum(terms), node)
        if (isinstance(f, ast.Name) and f.id == "sum" and len(node.args) == 1
                and isinstance(node.args[0], ast.GeneratorExp)):
            gen = node.args[0]
            (comp,) = gen.generators
            if isinstance(comp.iter, ast.Name) and comp.iter.id == "dims" and not comp.ifs:
                name = comp.target.id
                terms = [_Substitute({name: c}).visit(copy.deepcopy(gen.elt)) for c in range(self.dim)]
                return ast.copy_location(self._sum(terms), node)
        return self.generic_visit(node)

    def visit_Subscript(self, node):
        node = self.generic_visit(node)
        if isinstance(node.value, ast.Name) and node.value.id not in self.arrays:
            idx = _constant_index(node.slice)
            if idx is not None:
                name = node.value.id + "".join(f"_{c}" for c in idx)
                return ast.copy_location(ast.Name(name, node.ctx), node)
        return node


def expand_vectors(source: str, dim: int, arrays=()) -> str:
    """``source`` with the vector notation of :class:`VectorExpander` expanded for ``dim``.

    ``arrays``: names whose subscripts are array (or tuple) indexing, left as they are; in a
    module, every function's parameters are added to it automatically.
    """
    tree = ast.parse(textwrap.dedent(source))
    names = set(arrays)
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef):
            names.update(a.arg for a in fn.args.args)
    tree = VectorExpander(dim, names).visit(tree)
    ast.fix_missing_locations(tree)
    return ast.unparse(tree) + "\n"
