"""The counting-sort cell list (sphkit.neighbors) against a brute-force neighbour search, in
2-D and 3-D.

Every test builds a :class:`ParticleArrays`, sorts it with :meth:`CellList.build` and compares
``neighbour_pairs`` / ``neighbour_pairs_3d`` (mapped back to permanent ids through ``pid``)
with the set of ordered pairs {(i, j): i ≠ j, |x_i − x_j| < r} over the particles that are
still in the box.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sphkit.neighbors import ROUNDING_MARGIN, CellGrid, CellList, neighbour_pairs, neighbour_pairs_3d
from sphkit.particles import DUMMY, FLUID, INACTIVE, LOST, ParticleArrays

# --------------------------------------------------------------------------------------------
# helpers


def make_particles(pos, tag=None) -> ParticleArrays:
    """Particles at ``pos`` (d, n), d = 2 or 3, all FLUID unless ``tag`` is given, with pid and
    a 'rho' array equal to the pid (as float) so that the permutation can be checked."""
    pos = np.ascontiguousarray(np.asarray(pos, dtype=np.float64))
    assert pos.ndim == 2 and pos.shape[0] in (2, 3)
    n = pos.shape[1]
    pa = ParticleArrays(dim=pos.shape[0], n=n)
    pa.add("pos", pos.copy())
    pa.add("tag", np.full(n, FLUID, np.int8) if tag is None else np.asarray(tag, np.int8).copy())
    pa.add("pid", np.arange(n, dtype=np.int64))
    pa.add("rho", np.arange(n, dtype=np.float64))
    return pa


def brute_force_pairs(pos, ids, r) -> set[tuple[int, int]]:
    """Ordered pairs of original ids among ``ids`` closer than ``r`` (strictly)."""
    ids = np.asarray(sorted(ids), dtype=np.int64)
    if ids.size == 0:
        return set()
    p = pos[:, ids]
    d2 = sum((p[a][:, None] - p[a][None, :]) ** 2 for a in range(p.shape[0]))
    ii, jj = np.nonzero(d2 < r * r)
    keep = ii != jj
    return set(zip(ids[ii[keep]].tolist(), ids[jj[keep]].tolist()))


def cell_list_pairs(pa, cells, grid, r) -> set[tuple[int, int]]:
    if grid.dim == 3:
        i, j = neighbour_pairs_3d(pa.pos, pa.cell, cells.cell_start, grid.ncx, grid.ncy, r, grid.sub)
    else:
        i, j = neighbour_pairs(pa.pos, pa.cell, cells.cell_start, grid.ncx, r)
    pid = pa.pid
    pairs = list(zip(pid[i].tolist(), pid[j].tolist()))
    assert len(pairs) == len(set(pairs)), "neighbour_pairs returned a pair twice"
    return set(pairs)


def build(pos, lo, hi, r, tag=None, sub=1):
    grid = CellGrid.covering(lo, hi, r, sub=sub)
    pa = make_particles(pos, tag)
    cells = CellList(grid, pa.n)
    lost = cells.build(pa)
    return grid, pa, cells, lost


def key_to_cell(key, grid) -> list[np.ndarray]:
    """Padded cell indices (cx, cy[, cz]) of ``key``: 2-D key = cy·ncx + cx, 3-D key =
    (cz·ncy + cy)·ncx + cx (interior cells are 1 … nc − 2)."""
    row, cx = np.divmod(key, grid.ncx)
    if grid.dim == 2:
        return [cx, row]
    cz, cy = np.divmod(row, grid.ncy)
    return [cx, cy, cz]


def check_sorted_state(pa, cells, grid, pos0, tag_after):
    """Invariants after a build: cells sorted, cell_start consistent, arrays permuted with pid."""
    n = pa.n
    sentinel = grid.ncells
    # pid is a permutation and every array follows it
    assert sorted(pa.pid.tolist()) == list(range(n))
    np.testing.assert_array_equal(pa.rho, pa.pid.astype(np.float64))
    np.testing.assert_array_equal(pa.pos, pos0[:, pa.pid])
    np.testing.assert_array_equal(pa.tag, tag_after[pa.pid])
    # sorted by cell, lost/inactive at the end with the sentinel key
    assert np.all(np.diff(pa.cell) >= 0), "pa.cell is not non-decreasing"
    excluded = (pa.tag == LOST) | (pa.tag == INACTIVE)
    assert np.all(pa.cell[excluded] == sentinel)
    # every included particle's key is the cell its position lies in (interior only)
    inc = pa.cell != sentinel
    counts = (grid.ncx, grid.ncy, grid.ncz)
    tol = 1e-9 * grid.cell_size
    for a, c in enumerate(key_to_cell(pa.cell[inc], grid)):
        s = grid.slab if a == 0 else grid.cell_size
        assert np.all((c >= 1) & (c <= counts[a] - 2)), f"key outside the interior along axis {a}"
        x = pa.pos[a, inc]
        assert np.all(x >= grid.lo[a] + (c - 1) * s - tol) and np.all(x <= grid.lo[a] + c * s + tol)
    # cell_start: bucket c is exactly the particles whose key is c
    cs = cells.cell_start
    assert cs.shape == (grid.ncells + 2,)
    assert cs[0] == 0 and cs[-1] == n
    assert np.all(np.diff(cs) >= 0)
    counts = np.bincount(pa.cell, minlength=grid.ncells + 1)
    np.testing.assert_array_equal(np.diff(cs)[: grid.ncells + 1], counts)


# --------------------------------------------------------------------------------------------
# CellGrid.covering


@pytest.mark.parametrize("lo,hi,r", [((0.0, 0.0), (1.0, 1.0), 0.25), ((-1.5, 2.0), (2.3, 2.7), 0.3),
                                     ((0.0, 0.0), (1.0, 1.0), 1.0), ((0.0, 0.0), (0.1, 0.1), 1.0),
                                     ((0.0, 0.0), (1.0, 1.0), 0.1)])
def test_grid_covers_box_with_cells_no_smaller_than_radius(lo, hi, r):
    g = CellGrid.covering(lo, hi, r)
    assert g.cell_size >= r * (1.0 + 0.5 * ROUNDING_MARGIN)  # strictly larger: see ROUNDING_MARGIN
    assert g.lo == lo
    assert g.hi[0] >= hi[0] - 1e-12 and g.hi[1] >= hi[1] - 1e-12
    # no more interior cells than needed
    side = r * (1.0 + ROUNDING_MARGIN)
    assert g.ncx - 2 == max(1, math.ceil((hi[0] - lo[0]) / side))
    assert g.ncy - 2 == max(1, math.ceil((hi[1] - lo[1]) / side))
    assert g.ncells == g.ncx * g.ncy
    assert g.ncz == 1 and g.dim == 2 and len(g.hi) == 2


@pytest.mark.parametrize("lo,hi,r", [((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 0.25),
                                     ((-1.5, 2.0, -0.3), (2.3, 2.7, 0.2), 0.3),
                                     ((0.0, 0.0, 0.0), (0.1, 0.1, 0.1), 1.0),
                                     ((0.0, 0.0, 0.0), (0.6, 0.3, 0.9), 0.1)])
def test_grid_3d_covers_box_with_ghost_layers_in_z(lo, hi, r):
    g = CellGrid.covering(lo, hi, r)
    assert g.dim == 3 and g.lo == lo
    assert g.cell_size >= r * (1.0 + 0.5 * ROUNDING_MARGIN)
    assert len(g.hi) == 3 and all(g.hi[a] >= hi[a] - 1e-12 for a in range(3))
    side = r * (1.0 + ROUNDING_MARGIN)
    for a, nc in enumerate((g.ncx, g.ncy, g.ncz)):
        assert nc - 2 == max(1, math.ceil((hi[a] - lo[a]) / side))
    assert g.ncells == g.ncx * g.ncy * g.ncz


@pytest.mark.parametrize("lo,hi", [((0.0,), (1.0,)), ((0.0, 0.0), (1.0, 1.0, 1.0)),
                                   ((0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 1.0))])
def test_grid_rejects_other_dimensions(lo, hi):
    with pytest.raises(ValueError, match="2- or 3-tuples"):
        CellGrid.covering(lo, hi, 0.25)


# --------------------------------------------------------------------------------------------
# random point sets: cell list == brute force


@st.composite
def scenes(draw, dim=2):
    lo = tuple(draw(st.floats(-10, 10)) for _ in range(dim))
    w = tuple(draw(st.floats(0.05, 5.0)) for _ in range(dim))
    hi = tuple(lo[a] + w[a] for a in range(dim))
    r = draw(st.floats(0.02, 1.2)) * max(w)
    grid = CellGrid.covering(lo, hi, r)
    n = draw(st.integers(1, 400))
    s = grid.cell_size

    def coord(axis):
        lo_a, ncell = grid.lo[axis], (grid.ncx, grid.ncy, grid.ncz)[axis] - 2
        span = ncell * s
        return st.one_of(
            # anywhere in (and a little around) the grid interior
            st.floats(lo_a - 0.1 * span, lo_a + 1.1 * span),
            # exactly on a cell edge (a multiple of the cell size from lo, lo itself included)
            st.integers(0, ncell).map(lambda k: lo_a + k * s),
            # just inside the box
            st.floats(0.0, 1.0, exclude_max=True).map(lambda u: lo_a + u * span),
        )

    cs = [draw(st.lists(coord(a), min_size=n, max_size=n)) for a in range(dim)]
    # coincident points: repeat some earlier ones
    dup = draw(st.lists(st.integers(0, n - 1), max_size=min(n, 20)))
    for k, src in enumerate(dup):
        if k + 1 < n:
            for c in cs:
                c[-1 - k] = c[src]
    return lo, hi, r, np.array(cs, dtype=np.float64)


def _cell_list_equals_brute_force(scene, sub=1):
    lo, hi, r, pos = scene
    grid, pa, cells, lost = build(pos, lo, hi, r, sub=sub)
    n = pos.shape[1]
    tag_after = pa.tag[np.argsort(pa.pid)]
    kept = set(np.nonzero(tag_after != LOST)[0].tolist())

    # which particles may be kept: below lo → lost (exactly); clearly inside → kept
    ghi, tol = grid.hi, 1e-9 * grid.cell_size
    below = np.any([pos[a] < grid.lo[a] for a in range(grid.dim)], axis=0)
    above = np.any([pos[a] > ghi[a] + tol for a in range(grid.dim)], axis=0)
    inside = ~below & np.all([pos[a] < ghi[a] - tol for a in range(grid.dim)], axis=0)
    assert not (kept & set(np.nonzero(below | above)[0].tolist())), "a point outside the box was kept"
    assert set(np.nonzero(inside)[0].tolist()) <= kept, "a point inside the box was marked lost"
    assert lost == n - len(kept)

    check_sorted_state(pa, cells, grid, pos, tag_after)
    assert cell_list_pairs(pa, cells, grid, r) == brute_force_pairs(pos, kept, r)


@settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_cell_list_equals_brute_force(scene):
    _cell_list_equals_brute_force(scene)


@settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(dim=3))
def test_cell_list_3d_equals_brute_force(scene):
    _cell_list_equals_brute_force(scene)


@settings(deadline=None, max_examples=80, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(dim=3), st.integers(2, 6))
def test_cell_list_3d_with_x_slabs_equals_brute_force(scene, sub):
    """Cells split into ``sub`` x slabs (keys count slabs): the same pairs as brute force."""
    _cell_list_equals_brute_force(scene, sub)


def test_x_slabs_only_in_3d():
    with pytest.raises(ValueError, match="sub = 2"):
        CellGrid.covering((0.0, 0.0), (1.0, 1.0), 0.25, sub=2)
    g = CellGrid.covering((0.0, 0.0, 0.0), (1.0, 0.5, 0.75), 0.25, sub=4)
    assert (g.ncx, g.ncy, g.ncz) == (4 * 4 + 2, 4, 5) and g.slab == g.cell_size / 4
    assert g.hi == pytest.approx((1.0, 0.5, 0.75))


def _rebuild_after_moving_particles(scene, rnd):
    lo, hi, r, pos = scene
    grid = CellGrid.covering(lo, hi, r)
    pa = make_particles(pos)
    pa.add("p", -np.arange(pa.n, dtype=np.float64))
    pa.add("vel", np.vstack([(a + 1.0) * np.arange(pa.n) for a in range(pa.dim)]))
    cells = CellList(grid, pa.n)
    lost1 = cells.build(pa)
    # move every particle to a shuffled position of the original set (in id order)
    order = list(range(pa.n))
    rnd.shuffle(order)
    new_pos = pos[:, order]
    pa.pos[:] = new_pos[:, pa.pid]
    lost2 = cells.build(pa)
    tag_after = pa.tag[np.argsort(pa.pid)]
    kept = set(np.nonzero(tag_after != LOST)[0].tolist())
    assert lost1 + lost2 == pa.n - len(kept)
    np.testing.assert_array_equal(pa.p, -pa.pid.astype(np.float64))
    for a in range(pa.dim):
        np.testing.assert_array_equal(pa.vel[a], (a + 1.0) * pa.pid)
    check_sorted_state(pa, cells, grid, new_pos, tag_after)
    assert cell_list_pairs(pa, cells, grid, r) == brute_force_pairs(new_pos, kept, r)


@settings(deadline=None, max_examples=40)
@given(scenes(), st.randoms(use_true_random=False))
def test_rebuild_after_moving_particles(scene, rnd):
    """A second build of the same CellList (the engine's every-step path) is still exact, and
    every array — including two float arrays of the same shape — follows the permutation."""
    _rebuild_after_moving_particles(scene, rnd)


@settings(deadline=None, max_examples=40)
@given(scenes(dim=3), st.randoms(use_true_random=False))
def test_rebuild_3d_after_moving_particles(scene, rnd):
    """test_rebuild_after_moving_particles in 3-D."""
    _rebuild_after_moving_particles(scene, rnd)


# --------------------------------------------------------------------------------------------
# explicit cases


@pytest.mark.parametrize("lo", [(0.0, 0.0), (-0.5, 0.25)])
def test_points_on_cell_edges(lo):
    """Points exactly on cell edges (multiples of the cell size from lo, lo included) and at
    half-cell offsets; pairs at distance exactly r are excluded (strict <)."""
    r = 0.25  # exact in binary; the cell size is r (1 + ROUNDING_MARGIN)
    hi = (lo[0] + 1.0, lo[1] + 1.0)
    k = np.arange(0, 8) * 0.125  # 0, 1/8, ..., 7/8: edges and half-cells, all inside
    X, Y = np.meshgrid(lo[0] + k, lo[1] + k)
    pos = np.vstack([X.ravel(), Y.ravel()])
    grid, pa, cells, lost = build(pos, lo, hi, r)
    assert grid.cell_size == pytest.approx(r, rel=2 * ROUNDING_MARGIN) and grid.ncx == 6 and grid.ncy == 6
    assert lost == 0
    assert np.all(pa.tag == FLUID)
    got = cell_list_pairs(pa, cells, grid, r)
    want = brute_force_pairs(pos, range(pos.shape[1]), r)
    assert got == want
    # each interior lattice site has 8 neighbours closer than 0.25 (distances 1/8 and √2/8)
    assert sum(1 for (i, _) in got if i == 3 * 8 + 3) == 8
    check_sorted_state(pa, cells, grid, pos, np.full(pos.shape[1], FLUID))


def test_pair_one_ulp_closer_than_r_across_two_cell_edges():
    """Found by hypothesis (test_rebuild_after_moving_particles): with cells of exactly r, these
    two points (same x, |Δy| = r less an ulp) got keys two rows apart and the pair was missed."""
    lo, hi, r = (-2.080582694617787, 1.8079719811747551e-221), (-0.3234605957770216, 1.0621371557054275), \
        0.06128946818840381
    pos = np.array([[-1.5902669491105565, -1.5902669491105565], [0.5516052136956343, 0.4903157455072305]])
    d2 = (pos[1, 0] - pos[1, 1]) ** 2
    assert d2 < r * r  # closer than r in floating point
    grid, pa, cells, lost = build(pos, lo, hi, r)
    assert cell_list_pairs(pa, cells, grid, r) == brute_force_pairs(pos, range(2), r) == {(0, 1), (1, 0)}


def test_point_at_lo_is_kept_and_at_hi_is_lost():
    """The interior is [lo, grid.hi) (grid.hi ≥ the box's hi by the cells' rounding margin)."""
    lo, hi, r = (0.0, 0.0), (1.0, 1.0), 0.25
    gx, gy = CellGrid.covering(lo, hi, r).hi
    assert gx >= hi[0] and gy >= hi[1]
    pos = np.array([[0.0, gx, 0.0, 0.5, 1.0], [0.0, 0.5, gy, 0.5, 1.0]])
    grid, pa, cells, lost = build(pos, lo, hi, r)
    tag = pa.tag[np.argsort(pa.pid)]
    np.testing.assert_array_equal(tag, [FLUID, LOST, LOST, FLUID, FLUID])
    assert lost == 2
    assert pa.cell[pa.pid == 0][0] == 1 * grid.ncx + 1  # lo is in the first interior cell


def test_all_points_in_one_cell_of_a_larger_grid():
    rng = np.random.default_rng(1)
    lo, hi, r = (0.0, 0.0), (1.0, 1.0), 0.25
    pos = 0.5 + 0.25 * rng.random((2, 200))  # all in cell [0.5, 0.75)²
    grid, pa, cells, lost = build(pos, lo, hi, r)
    assert lost == 0
    assert np.unique(pa.cell).size == 1
    assert cell_list_pairs(pa, cells, grid, r) == brute_force_pairs(pos, range(200), r)


def test_grid_with_a_single_interior_cell():
    rng = np.random.default_rng(2)
    lo, hi, r = (0.0, 0.0), (0.8, 0.5), 1.0
    grid = CellGrid.covering(lo, hi, r)
    assert (grid.ncx, grid.ncy) == (3, 3)
    pos = rng.random((2, 150)) * [[1.0], [1.0]]
    grid, pa, cells, lost = build(pos, lo, hi, r)
    assert lost == 0
    assert np.all(pa.cell == 4)
    got = cell_list_pairs(pa, cells, grid, r)
    assert got == brute_force_pairs(pos, range(150), r)


def test_coincident_points_are_all_neighbours():
    lo, hi, r = (0.0, 0.0), (1.0, 1.0), 0.25
    # 5 copies on a cell corner, 4 copies in a cell interior, one far away
    pos = np.array([[0.5] * 5 + [0.1] * 4 + [0.9], [0.25] * 5 + [0.1] * 4 + [0.9]])
    grid, pa, cells, lost = build(pos, lo, hi, r)
    got = cell_list_pairs(pa, cells, grid, r)
    want = {(i, j) for i in range(5) for j in range(5) if i != j}
    want |= {(i, j) for i in range(5, 9) for j in range(5, 9) if i != j}
    assert got == want == brute_force_pairs(pos, range(10), r)


def test_points_outside_the_box_are_lost_and_counted():
    lo, hi, r = (0.0, 0.0), (1.0, 1.0), 0.25
    pos = np.array([[0.5, -0.01, 1.5, 0.5, 0.5, 0.55, -1e-300],
                    [0.5, 0.5, 0.5, -3.0, 7.0, 0.5, 0.5]])
    grid, pa, cells, lost = build(pos, lo, hi, r)
    assert lost == 5
    tag = pa.tag[np.argsort(pa.pid)]
    np.testing.assert_array_equal(tag, [FLUID, LOST, LOST, LOST, LOST, FLUID, LOST])
    # the lost particles are sorted to the end and excluded from every pair
    assert set(pa.pid[-5:].tolist()) == {1, 2, 3, 4, 6}
    assert cell_list_pairs(pa, cells, grid, r) == {(0, 5), (5, 0)}
    # already-lost particles are not counted again
    assert cells.build(pa) == 0
    assert np.count_nonzero(pa.tag == LOST) == 5


def test_nan_and_inf_positions_become_lost():
    lo, hi, r = (0.0, 0.0), (1.0, 1.0), 0.25
    nan, inf = float("nan"), float("inf")
    pos = np.array([[0.5, nan, 0.5, nan, inf, 0.6, -inf],
                    [0.5, 0.5, nan, nan, 0.5, 0.5, 0.5]])
    grid, pa, cells, lost = build(pos, lo, hi, r)
    assert lost == 5
    tag = pa.tag[np.argsort(pa.pid)]
    np.testing.assert_array_equal(tag, [FLUID, LOST, LOST, LOST, LOST, FLUID, LOST])
    assert np.all(pa.cell[pa.tag == LOST] == grid.ncells)
    assert cell_list_pairs(pa, cells, grid, r) == {(0, 5), (5, 0)}


def test_non_fluid_tags():
    """INACTIVE and already-LOST particles are excluded and not counted; a wall (DUMMY)
    particle outside the interior is excluded but keeps its tag (only fluid becomes LOST)."""
    lo, hi, r = (0.0, 0.0), (1.0, 1.0), 0.25
    pos = np.array([[0.5, 0.52, 0.54, 0.56, 0.58, 1.5], [0.5] * 6])
    tag = np.array([FLUID, DUMMY, INACTIVE, LOST, FLUID, DUMMY], np.int8)
    grid, pa, cells, lost = build(pos, lo, hi, r, tag=tag)
    assert lost == 0
    np.testing.assert_array_equal(pa.tag[np.argsort(pa.pid)], tag)
    got = cell_list_pairs(pa, cells, grid, r)
    assert got == {(a, b) for a in (0, 1, 4) for b in (0, 1, 4) if a != b}
    assert set(pa.pid[-3:].tolist()) == {2, 3, 5}


def test_single_particle_and_build_return_types():
    grid, pa, cells, lost = build(np.array([[0.3], [0.3]]), (0.0, 0.0), (1.0, 1.0), 0.5)
    assert lost == 0
    i, j = neighbour_pairs(pa.pos, pa.cell, cells.cell_start, grid.ncx, 0.5)
    assert i.size == 0 and j.size == 0
    assert pa.cell.dtype == np.int64


# --------------------------------------------------------------------------------------------
# explicit 3-D cases


def test_3d_keys_follow_the_formula():
    """key = ((cz + 1)·ncy + cy + 1)·ncx + cx + 1 for interior cell (cx, cy, cz); the sentinel
    is ncx·ncy·ncz."""
    lo, hi, r = (0.0, 0.0, 0.0), (1.0, 0.5, 0.75), 0.25
    grid = CellGrid.covering(lo, hi, r)
    assert (grid.ncx, grid.ncy, grid.ncz) == (6, 4, 5)
    cells = [(0, 0, 0), (3, 0, 0), (0, 1, 0), (0, 0, 2), (2, 1, 1), (3, 1, 2)]
    pos = np.array([[(c + 0.5) * 0.25 for c in cell] for cell in cells]).T
    grid, pa, cl, lost = build(pos, lo, hi, r)
    assert lost == 0
    key = pa.cell[np.argsort(pa.pid)]
    want = [((cz + 1) * grid.ncy + cy + 1) * grid.ncx + cx + 1 for cx, cy, cz in cells]
    np.testing.assert_array_equal(key, want)
    assert grid.ncells == 6 * 4 * 5


@pytest.mark.parametrize("lo", [(0.0, 0.0, 0.0), (-0.5, 0.25, -1.0)])
def test_3d_points_on_cell_edges(lo):
    """A 8³ lattice of spacing r/2 (points on cell edges and at half-cells): each interior
    site has 26 neighbours closer than r (the 3×3×3 block; the axis neighbours at 2·(r/2) = r
    are excluded by the strict <)."""
    r = 0.25
    hi = tuple(v + 1.0 for v in lo)
    k = np.arange(0, 8) * 0.125
    X, Y, Z = np.meshgrid(lo[0] + k, lo[1] + k, lo[2] + k, indexing="ij")
    pos = np.vstack([X.ravel(), Y.ravel(), Z.ravel()])
    grid, pa, cells, lost = build(pos, lo, hi, r)
    assert (grid.ncx, grid.ncy, grid.ncz) == (6, 6, 6) and lost == 0
    got = cell_list_pairs(pa, cells, grid, r)
    assert got == brute_force_pairs(pos, range(pos.shape[1]), r)
    centre = (3 * 8 + 3) * 8 + 3
    assert sum(1 for (i, _) in got if i == centre) == 26
    check_sorted_state(pa, cells, grid, pos, np.full(pos.shape[1], FLUID))


def test_3d_pairs_across_every_neighbour_cell():
    """One particle at the centre of an interior cell and one just across each of the 26
    faces, edges and corners of that cell: all 26 pairs are found, and none with particles two
    cells away."""
    lo, hi, r = (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 0.25
    s = CellGrid.covering(lo, hi, r).cell_size
    c = np.array([1.5, 1.5, 1.5]) * s  # centre of interior cell (1, 1, 1)
    offs = [np.array([dx, dy, dz]) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
            if (dx, dy, dz) != (0, 0, 0)]
    near = [c + o * 0.5 * s * 1.001 for o in offs]  # just across the face/edge/corner
    far = [c + o * 2.0 * s for o in offs[:3]]
    pos = np.array([c, *near, *far]).T
    r_pair = 0.5 * s * 1.001 * math.sqrt(3) * 1.0001
    grid, pa, cells, lost = build(pos, lo, hi, r)
    got = cell_list_pairs(pa, cells, grid, r_pair)
    assert {j for (i, j) in got if i == 0} == set(range(1, 27))
    assert got == brute_force_pairs(pos, range(pos.shape[1]), r_pair)


def test_3d_point_at_lo_is_kept_and_at_hi_is_lost():
    lo, hi, r = (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 0.25
    gx, gy, gz = CellGrid.covering(lo, hi, r).hi
    pos = np.array([[0.0, gx, 0.5, 0.5, 0.5],
                    [0.0, 0.5, gy, 0.5, 0.5],
                    [0.0, 0.5, 0.5, gz, 0.5]])
    grid, pa, cells, lost = build(pos, lo, hi, r)
    np.testing.assert_array_equal(pa.tag[np.argsort(pa.pid)], [FLUID, LOST, LOST, LOST, FLUID])
    assert lost == 3
    assert pa.cell[pa.pid == 0][0] == (1 * grid.ncy + 1) * grid.ncx + 1


def test_3d_points_outside_nan_and_non_fluid():
    """Outside along any axis (z included), NaN or ±inf in any coordinate: a fluid particle
    becomes LOST (counted once); a DUMMY outside keeps its tag; INACTIVE/LOST are excluded and
    not counted. Excluded particles get the sentinel key ncells and sort last."""
    lo, hi, r = (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 0.25
    nan, inf = float("nan"), float("inf")
    pos = np.array([[0.5, 0.52, 0.5, 0.5, 0.5, 0.5, -0.01, 0.5, 0.5, 0.54, 0.56],
                    [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.5, 0.5, 0.5, 0.5],
                    [0.5, 0.5, -1e-300, 7.0, nan, inf, 0.5, 0.5, 1.5, 0.5, 0.5]])
    tag = np.array([FLUID, FLUID, FLUID, FLUID, FLUID, FLUID, FLUID, FLUID, DUMMY, INACTIVE, LOST], np.int8)
    grid, pa, cells, lost = build(pos, lo, hi, r, tag=tag)
    assert lost == 6
    want = tag.copy()
    want[2:8] = LOST
    np.testing.assert_array_equal(pa.tag[np.argsort(pa.pid)], want)
    assert set(pa.pid[-9:].tolist()) == set(range(2, 11))
    assert np.all(pa.cell[-9:] == grid.ncells)
    assert cell_list_pairs(pa, cells, grid, r) == {(0, 1), (1, 0)}
    assert cells.build(pa) == 0


def test_3d_grid_with_a_single_interior_cell():
    rng = np.random.default_rng(3)
    lo, hi, r = (0.0, 0.0, 0.0), (0.8, 0.5, 0.3), 1.0
    pos = rng.random((3, 120)) * np.array([[0.8], [0.5], [0.3]])
    grid, pa, cells, lost = build(pos, lo, hi, r)
    assert (grid.ncx, grid.ncy, grid.ncz) == (3, 3, 3) and grid.ncells == 27
    assert lost == 0 and np.all(pa.cell == 13)  # ((0+1)·3 + 0+1)·3 + 0+1
    assert cell_list_pairs(pa, cells, grid, r) == brute_force_pairs(pos, range(120), r)


@pytest.mark.parametrize("dim", [2, 3])
def test_fluid_counts_per_cell_match_the_sorted_tags(dim):
    """fluid_start[c] is the number of FLUID particles the sorted list holds in the cells
    before c (an inlet's INLET particles not among them): the rates pass skips a continuity
    wall particle's neighbour loop, and each row of it, whose cells count 0."""
    from sphkit.neighbors import CellGrid, CellList
    from sphkit.particles import INLET

    rng = np.random.default_rng(7)
    n = 400
    pos = rng.uniform(0.0, 1.0, (dim, n))
    tags = rng.choice(np.array([FLUID, DUMMY, INACTIVE, INLET], dtype=np.int8), n)
    pa = ParticleArrays(dim, n)
    pa.add("pos", pos)
    pa.add("tag", tags.copy())
    pa.add("pid", np.arange(n))
    grid = CellGrid.covering((0.0,) * dim, (1.0,) * dim, 0.13)
    cells = CellList(grid, n)
    cells.build(pa)
    per_cell = np.bincount(pa.cell[pa.tag == FLUID], minlength=grid.ncells + 1)
    np.testing.assert_array_equal(cells.fluid_start, np.concatenate([[0], np.cumsum(per_cell)]))
    assert cells.fluid_start[-1] == np.count_nonzero(tags == FLUID)
