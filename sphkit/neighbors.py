"""Cell-linked list by counting sort (numba), in 2-D and 3-D.

The grid has cells no smaller than the kernel support and one ghost layer on every side, so
that the 3×3 (2-D) or 3×3×3 (3-D) block around any interior cell exists and no bounds test is
needed. Cells are numbered x fastest, then y, then z, so each row of neighbouring cells along
x is one contiguous index range once the particles are sorted by cell: a pass visits 3 such
rows in 2-D and 9 in 3-D.

In 3-D the cells may be split along x into ``sub`` slabs (``CellGrid.sub``; x keys count
slabs). A pass then takes from each of its 9 rows only the slabs within reach of particle i:
for the row whose (y, z) cross-section lies at distance e from (y_i, z_i) the x-window is
|x − x_i| < √(R² − e²), and rows with e ≥ R are skipped. With 4 slabs a fluid particle of
the 3-D dam break has about half the candidates of the 27 whole cells (469 → about 250, for
78 neighbours), and each row stays one contiguous index range.

Keys, with (cx, cy, cz) the interior cell indices counted from 0 and (ncx, ncy, ncz) the cell
counts including the ghost layers:

* 2-D: ``(cy + 1)·ncx + cx + 1``
* 3-D: ``((cz + 1)·ncy + cy + 1)·ncx + cx + 1``

and LOST / INACTIVE particles get the sentinel key ``ncells`` (= ncx·ncy·ncz, ncz = 1 in 2-D).

Periodic axes (``CellGrid.periods``): the period L is a whole number (≥ 3) of cells, the
particles are wrapped back into [lo, lo + L) at every build (:func:`wrap_periodic`), and the
passes take the cells beyond a periodic edge from the other end, with nearest-image distances
(:func:`sphkit.physics.wcsph.candidates`). The ghost layers of a periodic axis stay empty.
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
    ncx: int  # including the two ghost columns (counting x slabs when sub > 1)
    ncy: int
    ncz: int = 1  # 1 in 2-D; nz + 2 in 3-D
    sub: int = 1  # x slabs per cell (3-D only); a slab is cell_size / sub wide
    #: period [m] of every axis, 0 where the axis is not periodic; () = no periodic axis
    periods: tuple[float, ...] = ()

    @classmethod
    def covering(cls, lo, hi, support_radius: float, skin: float = 0.0, sub: int = 1,
                 periods: tuple[float, ...] = ()) -> "CellGrid":
        """The grid of cells ≥ ``support_radius`` × (1 + ``skin``) × (1 + ``ROUNDING_MARGIN``)
        [m] covering the box ``lo``–``hi`` [m] (2- or 3-tuples; the dimension is len(lo)),
        each split into ``sub`` slabs along x (3-D only).

        ``periods``: the period [m] of every axis, 0 where it is not periodic. A periodic
        axis must span exactly its period (hi − lo = L) and be a whole number of at least 3
        cells: the cell side is then the largest ≥ the minimum that divides every period."""
        d = len(lo)
        if d not in (2, 3) or len(hi) != d:
            raise ValueError(f"CellGrid.covering: lo {tuple(lo)} and hi {tuple(hi)} must both be 2- or 3-tuples")
        if sub < 1 or (sub > 1 and d != 3):
            raise ValueError(f"CellGrid.covering: sub = {sub}; allowed: 1, or an integer ≥ 1 in 3-D")
        side = support_radius * (1.0 + skin) * (1.0 + ROUNDING_MARGIN)
        periods = tuple(float(p) for p in periods)
        if periods and (len(periods) != d or not any(p > 0.0 for p in periods)):
            raise ValueError(f"CellGrid.covering: periods {list(periods)}; allowed: {d} values ≥ 0, at least one > 0")
        periodic = [a for a in range(len(periods)) if periods[a] > 0.0]
        for a in periodic:
            if abs((hi[a] - lo[a]) - periods[a]) > 1e-9 * periods[a]:
                raise ValueError(f"CellGrid.covering: axis {a} is periodic with period {periods[a]:g} m but the "
                                 f"box spans {hi[a] - lo[a]:g} m; allowed: hi − lo = the period")
        size = side
        if periodic:
            size = _periodic_cell_size([periods[a] for a in periodic], side)
        n = [max(1, int(math.ceil((hi[a] - lo[a]) / size))) for a in range(d)]
        if not periodic:
            size = max(*((hi[a] - lo[a]) / n[a] for a in range(d)), side)
        for a in periodic:
            n[a] = int(round(periods[a] / size))
        ncz = n[2] + 2 if d == 3 else 1
        return cls(tuple(float(v) for v in lo), float(size), n[0] * sub + 2, n[1] + 2, ncz, sub, periods)

    @property
    def slab(self) -> float:
        """Width [m] of a cell's x slab (cell_size / sub)."""
        return self.cell_size / self.sub

    def window_params(self, support_radius: float) -> np.ndarray:
        """The float parameters of the 3-D row windows (argument ``cell_grid`` of the passes):
        lo (3) [m], cell side [m], 1/slab [m-1], the half slack [m] by which a particle may
        have moved since the build (:meth:`slack`) and the slabs per cell."""
        if self.dim != 3:
            raise ValueError("window_params: the row windows are 3-D only")
        return np.array([*self.lo, self.cell_size, 1.0 / self.slab, 0.5 * self.slack(support_radius), self.sub])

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
        sizes = (self.slab, self.cell_size, self.cell_size)
        return tuple(self.lo[a] + (counts[a] - 2) * sizes[a] for a in range(self.dim))


def _periodic_cell_size(periods: list[float], side: float) -> float:
    """The largest cell side ≥ ``side`` [m] that divides every period [m] into a whole
    number (≥ 3) of cells; ValueError if there is none."""
    first = periods[0]
    for count in range(int(first / side), 2, -1):
        size = first / count
        if all(abs(p / size - round(p / size)) < 1e-9 * (p / size) and round(p / size) >= 3 for p in periods):
            return size
    raise ValueError(f"periods {periods} m: no cell side ≥ {side:.6g} m (the kernel support with its skin) "
                     "divides every period into 3 or more whole cells; allowed: periods of at least 3 supports "
                     "that are whole multiples of a common cell side")


@njit(parallel=True, **JIT)
def wrap_periodic(pos, pos0, axis, lo, period):
    """Move every particle whose coordinate ``axis`` lies outside [lo, lo + period) [m] back
    into it by a whole number of periods; ``pos0`` (the integrator's start-of-step positions,
    empty to skip) moves with it, so that updates from it keep the wrap. NaN stays NaN.
    Returns the number of particles moved."""
    n = pos.shape[1]
    hi = lo + period
    moved = 0
    for i in prange(n):
        x = pos[axis, i]
        if x >= lo and x < hi or x != x:
            continue
        wrapped = x - period * math.floor((x - lo) / period)
        if wrapped >= hi or wrapped < lo:  # rounding at the edge
            wrapped = lo
        shift = x - wrapped
        pos[axis, i] = wrapped
        if pos0.shape[1] == n:
            pos0[axis, i] -= shift
        moved += 1
    return moved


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
def assign_cells_3d(pos, tag, lo0, lo1, lo2, hi0, hi1, hi2, inv_slab, inv_size, ncx, ncy, ncz, keys):
    """3-D :func:`assign_cells`: key ((cz+1)·ncy + cy+1)·ncx + cx+1 of every particle, cx
    counting x slabs (width 1/``inv_slab``); a fluid particle outside the interior [lo, hi)
    becomes LOST.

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
            cx = min(int((x - lo0) * inv_slab), ncx - 3)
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
def counting_sort(keys, nkeys, perm, starts, tag, fluid_starts):
    """Stable counting sort of ``keys`` in [0, nkeys]: ``perm`` (new → old index) and
    ``starts`` (length nkeys + 2; bucket k is perm[starts[k]:starts[k+1]]). ``fluid_starts``
    (the same length) counts the FLUID particles (``tag``) before each bucket, so that a
    pass tells from two loads per row of cells, not from every candidate, whether a particle
    has fluid near: buckets a..b hold fluid_starts[b + 1] − fluid_starts[a]."""
    starts[:] = 0
    fluid_starts[:] = 0
    n = keys.shape[0]
    for i in range(n):
        starts[keys[i] + 1] += 1
        fluid_starts[keys[i] + 1] += 1 if tag[i] == FLUID else 0
    for k in range(nkeys + 1):
        starts[k + 1] += starts[k]
        fluid_starts[k + 1] += fluid_starts[k]
    fill = starts[:-1].copy()
    for i in range(n):
        k = keys[i]
        perm[fill[k]] = i
        fill[k] += 1


class CellList:
    """Builds the sorted cell list for a fixed grid; holds the work arrays between builds:
    ``cell_start`` (first particle of each cell, length ncells + 2) and ``fluid_start``
    (fluid particles before each cell, the same length)."""

    def __init__(self, grid: CellGrid, n: int):
        self.grid = grid
        self.keys = np.empty(n, dtype=np.int64)
        self.perm = np.empty(n, dtype=np.int64)
        self.cell_start = np.empty(grid.ncells + 2, dtype=np.int64)
        self.fluid_start = np.zeros(grid.ncells + 2, dtype=np.int64)

    def build(self, particles, skip: tuple[str, ...] = ()) -> int:
        """Sort ``particles`` (a :class:`ParticleArrays` with ``pos``, ``tag``) by cell; the
        arrays named in ``skip`` are not reordered (the caller overwrites them before reading).

        Afterwards ``particles.cell`` holds each particle's key, ``self.cell_start`` the
        first index of each cell and ``self.fluid_start`` the fluid count before it. Returns the number
        of particles newly marked lost.
        """
        g = self.grid
        hi = list(g.hi)
        if g.periods:
            pos0 = particles.pos0 if "pos0" in particles else np.empty((g.dim, 0))
            for axis, period in enumerate(g.periods):
                if period > 0.0:
                    wrap_periodic(particles.pos, pos0, axis, g.lo[axis], period)
                    # the interior is [lo, lo + L): the cells' n·size may round below lo + L
                    hi[axis] = max(hi[axis], g.lo[axis] + period)
        if g.dim == 2:
            lost = assign_cells(particles.pos, particles.tag, g.lo[0], g.lo[1], hi[0], hi[1],
                                1.0 / g.cell_size, g.ncx, g.ncy, self.keys)
        else:
            lost = assign_cells_3d(particles.pos, particles.tag, g.lo[0], g.lo[1], g.lo[2], hi[0], hi[1], hi[2],
                                   1.0 / g.slab, 1.0 / g.cell_size, g.ncx, g.ncy, g.ncz, self.keys)
        counting_sort(self.keys, g.ncells, self.perm, self.cell_start, particles.tag, self.fluid_start)
        if "cell" not in particles:
            particles.add("cell", self.keys.copy())
        else:
            particles.cell[:] = self.keys
        particles.permute(self.perm, skip)
        return lost

    def restore(self, particles) -> None:
        """The cell starts of the build whose keys ``particles.cell`` holds (the particles in
        that build's order, as a checkpoint keeps them), without sorting them again."""
        if not sorted_starts(particles.cell, self.grid.ncells, self.cell_start, particles.tag, self.fluid_start):
            raise ValueError("CellList.restore: the particles are not in the order of their cell keys")


@njit(**JIT)
def sorted_starts(keys, nkeys, starts, tag, fluid_starts):
    """``starts`` and ``fluid_starts`` (as :func:`counting_sort` makes them) of keys that are
    already sorted; False (and nothing meaningful written) if they are not."""
    starts[:] = 0
    fluid_starts[:] = 0
    n = keys.shape[0]
    for i in range(n):
        if i > 0 and keys[i] < keys[i - 1]:
            return False
        starts[keys[i] + 1] += 1
        fluid_starts[keys[i] + 1] += 1 if tag[i] == FLUID else 0
    for k in range(nkeys + 1):
        starts[k + 1] += starts[k]
        fluid_starts[k + 1] += fluid_starts[k]
    return True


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
def neighbour_pairs_3d(pos, cell, cell_start, ncx, ncy, radius, sub=1):
    """3-D :func:`neighbour_pairs`: all ordered pairs (i, j), i ≠ j, closer than ``radius``
    [m], from a built 3-D cell list of ``sub`` x slabs per cell, visiting the 9 rows (dz, dy ∈
    {−1, 0, 1}) of 2·sub + 1 contiguous slabs around each particle's slab (the passes narrow
    these rows further, see the module docstring)."""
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
                row_start = ((cz + dz) * ncy + cy + dy) * ncx
                for j in range(cell_start[row_start + max(cx - sub, 0)], cell_start[row_start + min(cx + sub, ncx - 1) + 1]):
                    if j == i:
                        continue
                    dx = pos[0, i] - pos[0, j]
                    dy_ = pos[1, i] - pos[1, j]
                    dz_ = pos[2, i] - pos[2, j]
                    if dx * dx + dy_ * dy_ + dz_ * dz_ < r2max:
                        out_i.append(i)
                        out_j.append(j)
    return np.array(out_i, dtype=np.int64), np.array(out_j, dtype=np.int64)
