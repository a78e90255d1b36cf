"""Particle state as a structure of float64 arrays, and the particle tags.

Per-particle arrays are 1-D ``(n,)`` or ``(dim, n)`` (one contiguous row per component). The
engine reorders every array together by cell; ``pid`` keeps each particle's permanent id.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# Tags (int8). The core's own: FLUID, INACTIVE (a preallocated slot not in play) and LOST (a
# fluid particle that left the domain: frozen, counted and reported, never dropped). The
# built-in wall tags DUMMY, REPULSIVE and INLET are registered by the components that make
# such particles; a component may register more (:class:`TagTable`).
FLUID = 0
DUMMY = 1
REPULSIVE = 2
INLET = 3
INACTIVE = 4
LOST = 5

TAG_NAMES = {FLUID: "fluid", DUMMY: "dummy", REPULSIVE: "repulsive", INLET: "inlet",
             INACTIVE: "inactive", LOST: "lost"}

#: tags of particles that take part in the SPH sums of fluid neighbours (m_j ≠ 0), by name
_BUILTIN_IN_SUMS = {"FLUID": True, "DUMMY": True, "REPULSIVE": False, "INLET": True,
                    "INACTIVE": False, "LOST": False}


class TagTable:
    """The tags of one scene: name → int8 value, with what each means.

    The built-in names keep their values (above); every further name (a component's own tag,
    or the copy of a built-in wall tag for a second wall model in the scene, e.g.
    ``DUMMY_1``) gets the next free value. ``in_sums`` says whether particles of the tag
    enter the SPH sums of their fluid neighbours (REPULSIVE rows act by a force only).
    """

    def __init__(self):
        self.values: dict[str, int] = {name.upper(): v for v, name in TAG_NAMES.items()}
        self.in_sums: dict[str, bool] = dict(_BUILTIN_IN_SUMS)
        self.owner: dict[str, str] = {}

    def add(self, name: str, in_sums: bool = True, owner: str = "") -> int:
        """Register tag ``name`` (upper case, a Python identifier); returns its value."""
        if not name.isidentifier() or name != name.upper():
            raise ValueError(f"tag name {name!r} must be an upper-case identifier")
        if name in self.values:
            if name in self.owner and self.owner[name] != owner:
                raise ValueError(f"tag {name!r} is registered by {self.owner[name]} and {owner}")
            return self.values[name]
        value = max(self.values.values()) + 1
        if value > 127:
            raise ValueError("more than 128 tags in one scene")
        self.values[name] = value
        self.in_sums[name] = in_sums
        self.owner[name] = owner
        return value

    def name(self, value: int) -> str:
        for k, v in self.values.items():
            if v == value:
                return k
        raise KeyError(value)

    def names_not_in_sums(self) -> tuple[str, ...]:
        return tuple(k for k, v in self.values.items() if not self.in_sums[k] and k not in ("INACTIVE", "LOST"))

    def constants_source(self) -> str:
        """Python source defining the non-built-in tags as module constants."""
        return "".join(f"{k} = {v}\n" for k, v in self.values.items() if v not in TAG_NAMES)


@njit(parallel=True, cache=True, error_model="numpy")
def _gather_1d(src, perm, out):
    for k in prange(perm.shape[0]):
        out[k] = src[perm[k]]


def gather(src: np.ndarray, perm: np.ndarray, out: np.ndarray) -> None:
    """out[..., k] = src[..., perm[k]], row by row, in parallel over particles.

    np.take along the last axis is serial, and for (k, n) arrays 3× slower than a
    contiguous row at a time (the reordering was 80 % of a neighbour build)."""
    if src.ndim == 1:
        _gather_1d(src, perm, out)
    else:
        for c in range(src.shape[0]):
            _gather_1d(src[c], perm, out[c])


class ParticleArrays:
    """Named per-particle arrays that are permuted together.

    >>> pa = ParticleArrays(dim=2, n=3)
    >>> pa.add("rho", np.ones(3)); pa.rho.shape
    (3,)
    """

    def __init__(self, dim: int, n: int):
        self.dim = dim
        self.n = n
        self._fields: dict[str, np.ndarray] = {}
        self._scratch: dict[tuple, np.ndarray] = {}
        self._transient: set[str] = set()

    def add(self, name: str, array: np.ndarray, transient: bool = False) -> np.ndarray:
        """Add a per-particle array. A ``transient`` array is recomputed after every
        reordering before it is read (e.g. pressure), so :meth:`permute` skips it."""
        if array.shape[-1] != self.n:
            raise ValueError(f"array {name!r} has {array.shape[-1]} particles, expected {self.n}")
        self._fields[name] = np.ascontiguousarray(array)
        if transient:
            self._transient.add(name)
        return self._fields[name]

    def zeros(self, name: str, vector: bool | int = False, dtype=np.float64) -> np.ndarray:
        """A zero array: ``(n,)``; ``(dim, n)`` if ``vector`` is True; ``(k, n)`` if it is an int k."""
        if vector is True:
            shape = (self.dim, self.n)
        elif vector:
            shape = (int(vector), self.n)
        else:
            shape = (self.n,)
        return self.add(name, np.zeros(shape, dtype=dtype))

    def __getattr__(self, name):
        try:
            return self.__dict__["_fields"][name]
        except KeyError:
            raise AttributeError(name) from None

    def __contains__(self, name):
        return name in self._fields

    def names(self):
        return list(self._fields)

    def permute(self, perm: np.ndarray, skip: tuple[str, ...] = ()) -> None:
        """Reorder every array so that new index k holds old particle ``perm[k]``; arrays
        named in ``skip`` (and transient ones) are left as they are, for a caller that
        overwrites them before reading them."""
        for name, arr in self._fields.items():
            if name in self._transient or name in skip:
                continue
            key = (arr.shape, arr.dtype.str)
            out = self._scratch.pop(key, None)
            if out is None:
                out = np.empty_like(arr)
            gather(arr, perm, out)
            self._fields[name] = out
            self._scratch[key] = arr

    def in_id_order(self, name: str) -> np.ndarray:
        """A copy of array ``name`` ordered by permanent id, with the particle axis first."""
        arr = self._fields[name]
        pid = self._fields["pid"]
        out = np.empty_like(arr)
        out[..., pid] = arr
        return out.T.copy() if out.ndim == 2 else out
