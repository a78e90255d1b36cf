"""Cell-linked list by counting sort (numba).

The grid has cells no smaller than the kernel support and one ghost ring on every side, so
that the 3×3 block around any interior cell exists and no bounds test is needed. Cells are
numbered row by row, so each row of 3 neighbouring cells is one contiguous index range once
the particles are sorted by cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from sphkit.particles import FLUID, INACTIVE, LOST

JIT = dict(cache=True, error_model="numpy")

#: relative margin by which cells exceed the requested size. With cells of exactly the search
#: radius r, a pair whose computed distance is below r by an ulp can straddle two cell edges
#: (each coordinate's key floor((x − lo)/size) rounds on its own), so it would be missed; found
#: by tests/test_neighbors.py (hypothesis): |Δy| = r·(1 − 2e-16) between rows 7 and 9. The
#: rounding of a key is a few ulps of the cell count (≤ 1e-11 for a million cells per axis).
ROUNDING_MARGIN = 1e-9


@dataclass(frozen=True)
class CellGrid:
    """A 2-D cell grid: ``lo`` [m] is the corner of the first interior cell."""

    lo: tuple[float, float]
    cell_size: float
    ncx: int  # including the two ghost columns
    ncy: int

    @classmethod
    def covering(cls, lo, hi, support_radius: float, skin: float = 0.0) -> "CellGrid":
        """The grid of cells ≥ ``support_radius`` × (1 + ``skin``) × (1 + ``ROUNDING_MARGIN``)
        [m] covering the box ``lo``–``hi`` [m]."""
        side = support_radius * (1.0 + skin) * (1.0 + ROUNDING_MARGIN)
        nx = max(1, int(math.ceil((hi[0] - lo[0]) / side)))
        ny = max(1, int(math.ceil((hi[1] - lo[1]) / side)))
        size = max((hi[0] - lo[0]) / nx, (hi[1] - lo[1]) / ny, side)
        return cls((float(lo[0]), float(lo[1])), float(size), nx + 2, ny + 2)

    def slack(self, support_radius: float) -> float:
        """Cell side minus the support radius [m]. A cell list built at positions x_b stays
        valid for pair searches with radius ``support_radius`` while every particle has
        moved less than slack/2 from x_b: a pair closer than the support now was closer
        than support + slack = cell side then, so it lies in adjacent cells."""
        return self.cell_size - support_radius

    @property
    def ncells(self) -> int:
        return self.ncx * self.ncy

    @property
    def hi(self) -> tuple[float, float]:
        return (self.lo[0] + (self.ncx - 2) * self.cell_size, self.lo[1] + (self.ncy - 2) * self.cell_size)


@njit(parallel=True, **JIT)
def assign_cells(pos, tag, lo0, lo1, hi0, hi1, inv_size, ncx, ncy, keys):
    """Cell key of every particle; a fluid particle outside the interior becomes LOST.

    LOST and INACTIVE particles get the sentinel key ncx*ncy (sorted after every cell).
    Returns the number of particles newly marked lost.
    """
    n = pos.shape[1]
    sentinel = ncx * ncy
    newly_lost = 0
    for i in prange(n):
        t = tag[i]
        if t == LOST or t == INACTIVE:
            keys[i] = sentinel
            continue
        x = pos[0, i]
        y = pos[1, i]
        # compare coordinates, not scaled offsets (which can round onto the edge);
        # NaN compares false, so a NaN position is also outside
        if x >= lo0 and x < hi0 and y >= lo1 and y < hi1:
            cx = min(int((x - lo0) * inv_size), ncx - 3)
            cy = min(int((y - lo1) * inv_size), ncy - 3)
            keys[i] = (cy + 1) * ncx + cx + 1
        else:
            keys[i] = sentinel
            if t == FLUID:
                tag[i] = LOST
                newly_lost += 1
    return newly_lost


@njit(**JIT)
def counting_sort(keys, nkeys, perm, starts):
    """Stable counting sort of ``keys`` in [0, nkeys]: ``perm`` (new → old index) and
    ``starts`` (length nkeys + 2; bucket k is perm[starts[k]:starts[k+1]])."""
    starts[:] = 0
    n = keys.shape[0]
    for i in range(n):
        starts[keys[i] + 1] += 1
    for k in range(nkeys + 1):
        starts[k + 1] += starts[k]
    fill = starts[:-1].copy()
    for i in range(n):
        k = keys[i]
        perm[fill[k]] = i
        fill[k] += 1


class CellList:
    """Builds the sorted cell list for a fixed grid; holds the work arrays between builds."""

    def __init__(self, grid: CellGrid, n: int):
        self.grid = grid
        self.keys = np.empty(n, dtype=np.int64)
        self.perm = np.empty(n, dtype=np.int64)
        self.cell_start = np.empty(grid.ncells + 2, dtype=np.int64)

    def build(self, particles) -> int:
        """Sort ``particles`` (a :class:`ParticleArrays` with ``pos``, ``tag``) by cell.

        Afterwards ``particles.cell`` holds each particle's key and ``self.cell_start`` the
        first index of each cell. Returns the number of particles newly marked lost.
        """
        g = self.grid
        hi = g.hi
        lost = assign_cells(particles.pos, particles.tag, g.lo[0], g.lo[1], hi[0], hi[1],
                            1.0 / g.cell_size, g.ncx, g.ncy, self.keys)
        counting_sort(self.keys, g.ncells, self.perm, self.cell_start)
        if "cell" not in particles:
            particles.add("cell", self.keys.copy())
        else:
            particles.cell[:] = self.keys
        particles.permute(self.perm)
        return lost


@njit(**JIT)
def neighbour_pairs(pos, cell, cell_start, ncx, radius):
    """All ordered pairs (i, j), i ≠ j, closer than ``radius`` [m], from a built cell list
    (a test and analysis helper; the passes loop over cells directly)."""
    n = pos.shape[1]
    r2max = radius * radius
    out_i = []
    out_j = []
    sentinel = cell_start.shape[0] - 2
    for i in range(n):
        c = cell[i]
        if c == sentinel:
            continue
        cy = c // ncx
        cx = c - cy * ncx
        for row in range(-1, 2):
            base = (cy + row) * ncx + cx
            for j in range(cell_start[base - 1], cell_start[base + 2]):
                if j == i:
                    continue
                dx = pos[0, i] - pos[0, j]
                dy = pos[1, i] - pos[1, j]
                if dx * dx + dy * dy < r2max:
                    out_i.append(i)
                    out_j.append(j)
    return np.array(out_i, dtype=np.int64), np.array(out_j, dtype=np.int64)
