"""The 3-D passes' candidate loop (``sphkit.physics.wcsph.candidates``): rows of cells
narrowed to the x slabs within reach of particle i.

A generated neighbour pass counts, for every particle, the neighbours closer than r and the
sum of their ids; both must equal a brute-force search on the *current* positions after every
particle has moved up to (almost) half the cell slack since the cell list was built, which is
how far the engine lets particles move before it rebuilds.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sphkit.codegen import expand_vectors, load_generated
from sphkit.neighbors import CellGrid, CellList
from sphkit.particles import FLUID, LOST, ParticleArrays
from sphkit.physics.wcsph import grid_args, neighbour_pass

ARGS = ("pos", *grid_args(3), "kp", "pid", "count", "idsum")


@pytest.fixture(scope="module")
def count_pass():
    body = neighbour_pass("count_pass", ARGS, "nc = 0\nids = 0\n",
                          "if r2 > 0.0 or pid[j] != pid[i]:\n    nc += 1\n    ids += pid[j]\n",
                          "count[i] = nc\nidsum[i] = ids\n", dim=3)
    src = "from math import gcd, sqrt\nimport numpy as np\nfrom numba import njit, prange\n" + body
    return load_generated(expand_vectors(src, 3), (), prefix="test_windows").count_pass


def brute_force(pos, kept, r):
    d2 = ((pos[:, :, None] - pos[:, None, :]) ** 2).sum(0)
    near = (d2 < r * r) & kept[None, :] & kept[:, None]
    np.fill_diagonal(near, False)
    return near.sum(1), (near * np.arange(pos.shape[1])[None, :]).sum(1)


def built(pos, lo, hi, r, sub, skin):
    """(grid, particles, cell list) of fluid particles at ``pos`` sorted on a grid of ``sub``
    x slabs per cell."""
    grid = CellGrid.covering(lo, hi, r, skin=skin, sub=sub)
    n = pos.shape[1]
    pa = ParticleArrays(dim=3, n=n)
    pa.add("pos", pos.copy())
    pa.add("tag", np.full(n, FLUID, np.int8))
    pa.add("pid", np.arange(n, dtype=np.int64))
    cells = CellList(grid, n)
    cells.build(pa)
    return grid, pa, cells


def run_pass(count_pass, pos0, move, lo, hi, r, sub, skin):
    grid, pa, cells = built(pos0, lo, hi, r, sub, skin)
    n = pos0.shape[1]
    # every particle moves by up to 0.999 × half the slack after the build
    pa.pos[:] = pa.pos + 0.999 * 0.5 * grid.slack(r) * move[:, pa.pid]
    count = np.zeros(n, np.int64)
    idsum = np.zeros(n, np.int64)
    count_pass(pa.pos, pa.cell, cells.cell_start, grid.ncx, grid.ncy, grid.window_params(r), (1.0, r),
               pa.pid, count, idsum)
    order = np.argsort(pa.pid)
    kept = pa.tag[order] != LOST
    return count[order], idsum[order], pa.pos[:, order], kept


@st.composite
def moved_scenes(draw):
    w = np.array([draw(st.floats(0.2, 3.0)) for _ in range(3)])
    r = draw(st.floats(0.05, 0.6)) * float(w.max())
    n = draw(st.integers(2, 300))
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    # a jittered lattice (many pairs near r) or uniform random points
    if draw(st.booleans()):
        dx = r / draw(st.floats(1.2, 3.5))
        axes = [np.arange(0.5 * dx, wa, dx) for wa in w]
        grid = np.stack(np.meshgrid(*axes, indexing="ij")).reshape(3, -1)[:, :400]
        pos = grid + rng.normal(0.0, 0.05 * dx, grid.shape)
    else:
        pos = rng.uniform(0.0, 1.0, (3, n)) * w[:, None]
    direction = rng.normal(size=pos.shape)
    move = direction / np.linalg.norm(direction, axis=0) * rng.uniform(0.0, 1.0, pos.shape[1])
    return pos, move, (0.0, 0.0, 0.0), tuple(w), r


@settings(deadline=None, max_examples=120, suppress_health_check=[HealthCheck.too_slow])
@given(moved_scenes(), st.sampled_from([1, 2, 4, 5]), st.sampled_from([0.02, 0.3]))
def test_windowed_rows_find_every_neighbour_after_moving(count_pass, scene, sub, skin):
    pos0, move, lo, hi, r = scene
    count, idsum, pos, kept = run_pass(count_pass, pos0, move, lo, hi, r, sub, skin)
    want_count, want_ids = brute_force(pos, kept, r)
    np.testing.assert_array_equal(count[kept], want_count[kept])
    np.testing.assert_array_equal(idsum[kept], want_ids[kept])


def test_windows_drop_candidates_of_the_27_cells(count_pass):
    """On a lattice with the dam break's spacing (support 2.6 dx), 4 slabs per cell leave at
    most 60 % of the 27 whole cells' candidates per interior particle (measured: 54 %), for
    the same neighbours."""
    dx, r = 1.0, 2.6
    axes = [np.arange(0.5, 30.0, dx)] * 3
    pos = np.stack(np.meshgrid(*axes, indexing="ij")).reshape(3, -1)
    lo, hi = (0.0, 0.0, 0.0), (30.0, 30.0, 30.0)
    none = np.zeros_like(pos)
    n4 = _candidates(pos, lo, hi, r, 4)
    interior = np.all((pos > 2 * r) & (pos < 30.0 - 2 * r), axis=0)
    # candidates of the 27 whole cells around each particle's cell
    side = CellGrid.covering(lo, hi, r, skin=0.02).cell_size
    key = np.floor(pos.T / side).astype(int)
    occupancy = {}
    for c in map(tuple, key):
        occupancy[c] = occupancy.get(c, 0) + 1
    offsets = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)]
    n27 = np.array([sum(occupancy.get((k[0] + a, k[1] + b, k[2] + c), 0) for a, b, c in offsets) for k in key])
    assert n4[interior].mean() < 0.6 * n27[interior].mean()
    c1, _, _, kept = run_pass(count_pass, pos, none, lo, hi, r, 1, 0.02)
    c4, _, _, _ = run_pass(count_pass, pos, none, lo, hi, r, 4, 0.02)
    np.testing.assert_array_equal(c1, c4)


def _candidates(pos, lo, hi, r, sub):
    """Candidates per particle of the generated loop (its j-ranges, summed), from a pass with
    no distance test."""
    body = neighbour_pass("candidate_pass", ("pos", *grid_args(3), "kp", "out"), "nc = 0\n", "nc += 1\n",
                          "out[i] = nc\n", branch_free=True, dim=3)
    src = "from math import gcd, sqrt\nimport numpy as np\nfrom numba import njit, prange\n" + body
    f = load_generated(expand_vectors(src, 3), (), prefix="test_windows").candidate_pass
    grid, pa, cells = built(pos, lo, hi, r, sub, 0.02)
    out = np.zeros(pos.shape[1], np.int64)
    f(pa.pos, pa.cell, cells.cell_start, grid.ncx, grid.ncy, grid.window_params(r), (1.0, r), out)
    return out[np.argsort(pa.pid)]
