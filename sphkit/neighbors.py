"""Cell-linked list by counting sort (numba), in 2-D and 3-D.

The grid has cells no smaller than the kernel support and one ghost layer on every side, so
that the 3×3 (2-D) or 3×3×3 (3-D) block around any interior cell exists and no bounds test is
needed. Cells are numbered x fastest, then y, then z, so each row of 3 neighbouring cells
along x is one contiguous index range once the particles are sorted by cell: a pass visits
3 such rows in 2-D and 9 in 3-D.

Keys, with (cx, cy, cz) the interior cell indices counted from 0 and (ncx, ncy, ncz) the cell
counts including the ghost layers:

* 2-D: ``(cy + 1)·ncx + cx + 1``
* 3-D: ``((cz + 1)·ncy + cy + 1)·ncx + cx + 1``

and LOST / INACTIVE particles get the sentinel key ``ncells`` (= ncx·ncy·ncz, ncz = 1 in 2-D).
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
    """A 2-D or 3-D grid of cubic cells of side ``cell_size`` [m]; ``lo`` [m] (a d-tuple) is
    the corner of the first interior cell. ``ncx``, ``ncy``, ``ncz`` count the cells along x,
    y, z including the two ghost layers; ``ncz`` = 1 in 2-D (no z axis)."""

    lo: tuple[float, ...]
    cell_size: float
    ncx: int  # including the two ghost columns
    ncy: int
    ncz: int = 1  # 1 in 2-D; nz + 2 in 3-D

    @classmethod
    def covering(cls, lo, hi, support_radius: float, skin: float = 0.0) -> "CellGrid":
        """The grid of cells ≥ ``support_radius`` × (1 + ``skin``) × (1 + ``ROUNDING_MARGIN``)
        [m] covering the box ``lo``–``hi`` [m] (2- or 3-tuples; the dimension is len(lo))."""
        d = len(lo)
        if d not in (2, 3) or len(hi) != d:
            raise ValueError(f"CellGrid.covering: lo {tuple(lo)} and hi {tuple(hi)} must both be 2- or 3-tuples")
        side = support_radius * (1.0 + skin) * (1.0 + ROUNDING_MARGIN)
        n = [max(1, int(math.ceil((hi[a] - lo[a]) / side))) for a in range(d)]
        size = max(*((hi[a] - lo[a]) / n[a] for a in range(d)), side)
        ncz = n[2] + 2 if d == 3 else 1
        return cls(tuple(float(v) for v in lo), float(size), n[0] + 2, n[1] + 2, ncz)

    @property
    def dim(self) -> int:
        return len(self.lo)

    def slack(self, support_radius: float) -> float:
        """Cell side minus the support radius [m]. A cell list built at positions x_b stays
        valid for pair searches with radius ``support_radius`` while every particle has
        moved less than slack/2 from x_b: a pair closer than the support now was closer
        than support + slack = cell side then, so it lies in adjacent cells."""
        return self.cell_size - support_radius

    @property
    def ncells(self) -> int:
        """Number of cells, ghost layers included (also the sentinel key)."""
        return self.ncx * self.ncy * self.ncz

    @property
    def hi(self) -> tuple[float, ...]:
        """Upper corner [m] of the interior (a d-tuple); the interior is [lo, hi)."""
        counts = (self.ncx, self.ncy, self.ncz)
        return tuple(self.lo[a] + (counts[a] - 2) * self.cell_size for a in range(self.dim))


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


@njit(parallel=True, **JIT)
def assign_cells_3d(pos, tag, lo0, lo1, lo2, hi0, hi1, hi2, inv_size, ncx, ncy, ncz, keys):
    """3-D :func:`assign_cells`: key ((cz+1)·ncy + cy+1)·ncx + cx+1 of every particle; a fluid
    particle outside the interior [lo, hi) becomes LOST.

    LOST and INACTIVE particles get the sentinel key ncx*ncy*ncz (sorted after every cell).
    Returns the number of particles newly marked lost.
    """
    n = pos.shape[1]
    sentinel = ncx * ncy * ncz
    newly_lost = 0
    for i in prange(n):
        t = tag[i]
        if t == LOST or t == INACTIVE:
            keys[i] = sentinel
            continue
        x = pos[0, i]
        y = pos[1, i]
        z = pos[2, i]
        # compare coordinates, not scaled offsets (which can round onto the edge);
        # NaN compares false, so a NaN position is also outside
        if x >= lo0 and x < hi0 and y >= lo1 and y < hi1 and z >= lo2 and z < hi2:
            cx = min(int((x - lo0) * inv_size), ncx - 3)
            cy = min(int((y - lo1) * inv_size), ncy - 3)
            cz = min(int((z - lo2) * inv_size), ncz - 3)
            keys[i] = ((cz + 1) * ncy + cy + 1) * ncx + cx + 1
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


@njit(parallel=True, **JIT)
def count_fluid_per_cell(tag, cell_start, out):
    """``out[c]`` = number of FLUID particles in cell c of a sorted cell list (so that a pass
    can tell from 3^d counts, not from every candidate, whether a particle has fluid near)."""
    for c in prange(out.shape[0]):
        k = 0
        for j in range(cell_start[c], cell_start[c + 1]):
            k += 1 if tag[j] == FLUID else 0
        out[c] = k


class CellList:
    """Builds the sorted cell list for a fixed grid; holds the work arrays between builds:
    ``cell_start`` (first particle of each cell, length ncells + 2) and ``cell_nfluid``
    (fluid particles per cell, the sentinel cell included)."""

    def __init__(self, grid: CellGrid, n: int):
        self.grid = grid
        self.keys = np.empty(n, dtype=np.int64)
        self.perm = np.empty(n, dtype=np.int64)
        self.cell_start = np.empty(grid.ncells + 2, dtype=np.int64)
        self.cell_nfluid = np.zeros(grid.ncells + 1, dtype=np.int32)

    def build(self, particles) -> int:
        """Sort ``particles`` (a :class:`ParticleArrays` with ``pos``, ``tag``) by cell.

        Afterwards ``particles.cell`` holds each particle's key, ``self.cell_start`` the
        first index of each cell and ``self.cell_nfluid`` its fluid count. Returns the number
        of particles newly marked lost.
        """
        g = self.grid
        hi = g.hi
        if g.dim == 2:
            lost = assign_cells(particles.pos, particles.tag, g.lo[0], g.lo[1], hi[0], hi[1],
                                1.0 / g.cell_size, g.ncx, g.ncy, self.keys)
        else:
            lost = assign_cells_3d(particles.pos, particles.tag, g.lo[0], g.lo[1], g.lo[2], hi[0], hi[1], hi[2],
                                   1.0 / g.cell_size, g.ncx, g.ncy, g.ncz, self.keys)
        counting_sort(self.keys, g.ncells, self.perm, self.cell_start)
        if "cell" not in particles:
            particles.add("cell", self.keys.copy())
        else:
            particles.cell[:] = self.keys
        particles.permute(self.perm)
        count_fluid_per_cell(particles.tag, self.cell_start, self.cell_nfluid)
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



@njit(**JIT)
def neighbour_pairs_3d(pos, cell, cell_start, ncx, ncy, radius):
    """3-D :func:`neighbour_pairs`: all ordered pairs (i, j), i ≠ j, closer than ``radius``
    [m], from a built 3-D cell list, visiting the 9 rows (dz, dy ∈ {−1, 0, 1}) of 3 contiguous
    cells around each particle's cell (the loop structure of the 3-D passes)."""
    n = pos.shape[1]
    r2max = radius * radius
    out_i = []
    out_j = []
    sentinel = cell_start.shape[0] - 2
    for i in range(n):
        c = cell[i]
        if c == sentinel:
            continue
        row = c // ncx
        cx = c - row * ncx
        cz = row // ncy
        cy = row - cz * ncy
        for dz in range(-1, 2):
            for dy in range(-1, 2):
                base = ((cz + dz) * ncy + cy + dy) * ncx + cx
                for j in range(cell_start[base - 1], cell_start[base + 2]):
                    if j == i:
                        continue
                    dx = pos[0, i] - pos[0, j]
                    dy_ = pos[1, i] - pos[1, j]
                    dz_ = pos[2, i] - pos[2, j]
                    if dx * dx + dy_ * dy_ + dz_ * dz_ < r2max:
                        out_i.append(i)
                        out_j.append(j)
    return np.array(out_i, dtype=np.int64), np.array(out_j, dtype=np.int64)
