"""Particle state as a structure of float64 arrays, and the particle tags.

Per-particle arrays are 1-D ``(n,)`` or ``(dim, n)`` (one contiguous row per component). The
engine reorders every array together by cell; ``pid`` keeps each particle's permanent id.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# Tags (int8). Walls of every boundary model are non-fluid tags; LOST marks a fluid particle
# that left the domain: it is frozen, counted and reported, never dropped.
FLUID = 0
DUMMY = 1
REPULSIVE = 2
INLET = 3
INACTIVE = 4
LOST = 5

TAG_NAMES = {FLUID: "fluid", DUMMY: "dummy", REPULSIVE: "repulsive", INLET: "inlet",
             INACTIVE: "inactive", LOST: "lost"}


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

    def permute(self, perm: np.ndarray) -> None:
        """Reorder every array so that new index k holds old particle ``perm[k]``."""
        for name, arr in self._fields.items():
            if name in self._transient:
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
