"""Generated, cached numba modules: one ``.py`` file per component combination.

Factory closures over jitted functions are never numba cache hits in a new process (numba
issue #6264), and code made by ``exec`` cannot be cached at all. A real module file, named by a
hash of its own source, of the source of every module it imports jitted functions from, of the
sphkit and numba versions and of the jit flags, *is* a cache hit in a new process (~10 ms), and
any change to a component produces a new name and therefore a fresh compile (numba's own cache
index only checks the caller's file, not its callees).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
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


def source_key(source: str, dependencies: tuple[str, ...], flags: str = "") -> str:
    """Hash of a generated module's source, its dependencies' sources, versions and flags."""
    h = hashlib.sha256()
    for part in (source, sphkit.__version__, numba.__version__, flags, *sorted(set(dependencies))):
        h.update(part.encode())
        h.update(b"\0")
    for dep in sorted(set(dependencies)):
        h.update(_module_source(dep).encode())
    return h.hexdigest()[:20]


def load_generated(source: str, dependencies: tuple[str, ...], prefix: str = "pass", flags: str = ""):
    """Write ``source`` to ``cache_dir()/sphkit_<prefix>_<hash>.py`` (once) and import it."""
    key = source_key(source, dependencies, flags)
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
