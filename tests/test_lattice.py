"""Lattices of fluid blocks and tank walls (sphkit.geometry.lattice): the 3-D box fill and box
walls are one cubic lattice of spacing dx through fluid, walls, edges and corners."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sphkit.geometry.lattice import WallLayer, box_walls, dummy_layers, fill_box, fill_rectangle, tank_walls

DUMMY_TAG, FACE_TAG = 1, 2


def min_distance(pos: np.ndarray) -> float:
    """Smallest distance between two points of ``pos`` (d, n), by brute force in chunks."""
    p = pos.T
    best = np.inf
    for a in range(0, p.shape[0], 512):
        d2 = ((p[a:a + 512, None, :] - p[None, :, :]) ** 2).sum(-1)
        idx = np.arange(a, min(a + 512, p.shape[0]))
        d2[idx - a, idx] = np.inf
        best = min(best, float(d2.min()))
    return float(np.sqrt(best))


def lattice_index(pos: np.ndarray, dx: float) -> np.ndarray:
    """Integer i with x = (i + ½) dx for every coordinate; fails if a point is off the lattice."""
    f = pos / dx - 0.5
    i = np.rint(f)
    assert np.max(np.abs(f - i)) < 1e-9, "a point is not on the lattice (i + ½) dx"
    return i.astype(np.int64)


# --------------------------------------------------------------------------------------------
# fill_rectangle (2-D) and fill_box (3-D)


def test_fill_rectangle_sites():
    p = fill_rectangle(1.0, -0.5, 0.3, 0.2, 0.1)
    assert p.shape == (2, 6)
    np.testing.assert_allclose(p[0], 1.0 + np.array([0.05, 0.15, 0.25] * 2))
    np.testing.assert_allclose(p[1], -0.5 + np.array([0.05] * 3 + [0.15] * 3))


@pytest.mark.parametrize("lo,size,dx", [((0.0, 0.0, 0.0), (0.6, 0.3, 0.4), 0.05),
                                        ((-1.0, 0.5, 2.0), (0.2, 0.1, 0.3), 0.02),
                                        ((0.0, 0.0, 0.0), (0.1, 0.1, 0.1), 0.1)])
def test_fill_box_is_the_cell_centred_lattice(lo, size, dx):
    p = fill_box(lo, size, dx)
    counts = [round(v / dx) for v in size]
    assert p.shape == (3, counts[0] * counts[1] * counts[2])
    idx = lattice_index(p - np.array(lo)[:, None], dx)
    # every site (i, j, k) of the block exactly once, x fastest, then y, then z
    want = np.array([(i, j, k) for k in range(counts[2]) for j in range(counts[1]) for i in range(counts[0])]).T
    np.testing.assert_array_equal(idx, want)
    for a in range(3):
        assert np.all(p[a] > lo[a]) and np.all(p[a] < lo[a] + size[a])
        assert p[a].min() == pytest.approx(lo[a] + 0.5 * dx) and p[a].max() == pytest.approx(lo[a] + size[a] - 0.5 * dx)


def test_fill_box_errors():
    with pytest.raises(ValueError, match="holds no particle"):
        fill_box((0.0, 0.0, 0.0), (1.0, 1.0, 0.01), 0.1)
    with pytest.raises(ValueError, match="3-D"):
        fill_box((0.0, 0.0), (1.0, 1.0), 0.1)


# --------------------------------------------------------------------------------------------
# box_walls with lattice layers: the fluid lattice continued


@pytest.mark.parametrize("size_cells,dx,n_layers", [((12, 6, 12), 0.05, 3), ((4, 4, 6), 0.1, 1),
                                                    ((5, 3, 4), 0.02, 4), ((3, 7, 2), 0.05, 2)])
def test_box_walls_continue_the_fluid_lattice(size_cells, dx, n_layers):
    """Fluid (filling the box) + n lattice wall layers = every lattice site of the box and of
    the shell n·dx thick around its floor and four sides, below z = Lz, each exactly once."""
    nx, ny, nz = size_cells
    size = (nx * dx, ny * dx, nz * dx)
    fluid = fill_box((0.0, 0.0, 0.0), size, dx)
    walls, tags = box_walls(size, dummy_layers(n_layers, dx, DUMMY_TAG))
    assert walls.shape == (3, tags.size) and tags.dtype == np.int8 and np.all(tags == DUMMY_TAG)
    every = np.hstack([fluid, walls])
    idx = lattice_index(every, dx)
    sites = set(map(tuple, idx.T.tolist()))
    assert len(sites) == every.shape[1], "a lattice site appears twice"
    assert min_distance(every) > 0.99 * dx
    n = n_layers
    want = {(i, j, k) for i in range(-n, nx + n) for j in range(-n, ny + n) for k in range(-n, nz)}
    assert sites == want
    # walls only outside the box: behind a side face, or below the floor
    w = lattice_index(walls, dx)
    outside = (w[0] < 0) | (w[0] >= nx) | (w[1] < 0) | (w[1] >= ny) | (w[2] < 0)
    assert np.all(outside) and np.all(walls[2] < size[2])


def test_box_walls_layer_counts_and_tags():
    """Layer k at offset (k + ½)dx: floor (nx + 2k + 2)(ny + 2k + 2) points, and a ring of
    2(nx + 2k + 2) + 2(ny + 2k + 2) − 4 points on each of the nz + k rows above it; layers
    keep their own tags, in order."""
    dx, (nx, ny, nz) = 0.1, (4, 2, 3)
    layers = [WallLayer((k + 0.5) * dx, dx, 10 + k) for k in range(3)]
    walls, tags = box_walls((nx * dx, ny * dx, nz * dx), layers)
    for k in range(3):
        fx, fy = nx + 2 * k + 2, ny + 2 * k + 2
        assert np.count_nonzero(tags == 10 + k) == fx * fy + (2 * fx + 2 * fy - 4) * (nz + k)
        sel = tags == 10 + k
        d = (k + 0.5) * dx
        # every point of layer k is on the grown box's surface
        on = (np.isclose(walls[0, sel], -d) | np.isclose(walls[0, sel], nx * dx + d)
              | np.isclose(walls[1, sel], -d) | np.isclose(walls[1, sel], ny * dx + d)
              | np.isclose(walls[2, sel], -d))
        assert np.all(on)
    assert np.all(np.diff(tags) >= 0), "layers are concatenated in the given order"


def test_box_walls_height_not_a_multiple_of_dx():
    """Side walls stop below Lz (sites with z < Lz only), as tank_walls does in 2-D."""
    dx = 0.1
    walls, _ = box_walls((0.4, 0.3, 0.25), dummy_layers(2, dx, DUMMY_TAG))
    assert walls[2].max() == pytest.approx(0.15) and np.all(walls[2] < 0.25)  # 0.25 is not < Lz
    walls, _ = box_walls((0.4, 0.3, 0.3), dummy_layers(2, dx, DUMMY_TAG))
    assert walls[2].max() == pytest.approx(0.25)


# --------------------------------------------------------------------------------------------
# box_walls with a face row of another spacing (coupled_dynamic / repulsive rows)


@pytest.mark.parametrize("offset,spacing", [(0.0, 0.025), (0.0, 0.05), (0.025, 0.025), (0.05, 0.0125)])
def test_face_row_is_a_square_grid_without_duplicates(offset, spacing):
    """A layer of spacing s ≠ dx at offset d: points on the 5 planes of the box grown by d,
    no two closer than s (no duplicate on the shared edges and corners), and the count of a
    square grid of spacing s on the floor plus the 4 walls (z = −d + s … below Lz)."""
    size = (0.3, 0.2, 0.25)
    walls, tags = box_walls(size, [WallLayer(offset, spacing, FACE_TAG)])
    assert np.all(tags == FACE_TAG)
    assert min_distance(walls) > 0.99 * spacing
    mx, my = (round((size[a] + 2 * offset) / spacing) for a in range(2))
    nzr = len([j for j in range(1, 1000) if -offset + j * spacing < size[2] - 1e-9 * spacing])
    assert walls.shape[1] == (mx + 1) * (my + 1) + (2 * (my + 1) + 2 * (mx - 1)) * nzr
    lo = np.array([-offset, -offset, -offset])
    hi = np.array([size[0] + offset, size[1] + offset, size[2]])
    assert np.all(walls >= lo[:, None] - 1e-12) and np.all(walls[:2] <= hi[:2, None] + 1e-12)
    assert np.all(walls[2] < size[2])
    on = np.zeros(walls.shape[1], bool)
    for a, v in ((0, -offset), (0, size[0] + offset), (1, -offset), (1, size[1] + offset), (2, -offset)):
        on |= np.isclose(walls[a], v, atol=1e-12)
    assert np.all(on)
    # the grid: every coordinate is −d + integer·s (or a wall plane)
    for a in range(3):
        f = (walls[a] + offset) / spacing
        assert np.all(np.abs(f - np.rint(f)) < 1e-9)


def test_coupled_dynamic_layers_in_3d():
    """The coupled_dynamic set — a face row (offset 0, spacing dx/2) and dummy rows at
    (k + ½)dx — keeps the fluid ≥ dx/2 from the face row and the dummies on the lattice."""
    dx = 0.05
    size = (0.3, 0.15, 0.3)
    layers = [WallLayer(0.0, 0.5 * dx, FACE_TAG), *dummy_layers(3, dx, DUMMY_TAG)]
    walls, tags = box_walls(size, layers)
    face = walls[:, tags == FACE_TAG]
    dummies = walls[:, tags == DUMMY_TAG]
    fluid = fill_box((0.0, 0.0, 0.0), size, dx)
    assert min_distance(face) > 0.99 * 0.5 * dx
    assert min_distance(np.hstack([fluid, dummies])) > 0.99 * dx
    assert min_distance(np.hstack([fluid, face])) == pytest.approx(0.5 * dx)
    lattice_index(dummies, dx)


@pytest.mark.parametrize("layers", [
    [WallLayer((k + 0.5) * 0.05, 0.05, 10 + k) for k in range(3)],
    [WallLayer(0.0, 0.025, FACE_TAG), WallLayer(0.025, 0.05, 10), WallLayer(0.075, 0.05, 11)],
    [WallLayer(0.025, 0.025, FACE_TAG)]])
def test_box_walls_slice_is_tank_walls(layers):
    """A plane y = const through the interior of a layer's floor grid cuts that layer in the
    2-D tank_walls contour of the x–z section (same sampling from the corners)."""
    size = (0.3, 0.2, 0.25)
    walls, tags = box_walls(size, layers)
    w2, t2 = tank_walls(size[0], size[2], layers)
    for layer in layers:
        d, s = layer.offset, layer.spacing
        ys = -d + np.arange(1, round((size[1] + 2 * d) / s)) * s  # interior y of the floor grid
        for y in (ys[0], ys[len(ys) // 2], ys[-1]):
            cut = (tags == layer.tag) & np.isclose(walls[1], y, rtol=0.0, atol=1e-12)
            got = sorted(zip(np.round(walls[0, cut], 12).tolist(), np.round(walls[2, cut], 12).tolist()))
            sel = t2 == layer.tag
            want = sorted(zip(np.round(w2[0, sel], 12).tolist(), np.round(w2[1, sel], 12).tolist()))
            assert got == want


def test_box_walls_without_layers():
    walls, tags = box_walls((1.0, 1.0, 1.0), [])
    assert walls.shape == (3, 0) and tags.shape == (0,)


def test_corner_support_is_full():
    """Near a bottom corner of the box every lattice site within 3 dx (the support of
    h = 1.5 dx kernels at 2h) is a fluid or wall particle: no hole at edges or corners."""
    dx = 0.05
    size = (0.3, 0.2, 0.3)
    every = np.hstack([fill_box((0.0, 0.0, 0.0), size, dx), box_walls(size, dummy_layers(3, dx, DUMMY_TAG))[0]])
    sites = set(map(tuple, lattice_index(every, dx).T.tolist()))
    for corner in itertools.product((0, 5), (0, 3), (0,)):
        for off in itertools.product(range(-3, 4), repeat=3):
            i, j, k = (corner[a] + off[a] for a in range(3))
            if off[0] ** 2 + off[1] ** 2 + off[2] ** 2 <= 9 and k < 6:
                assert (i, j, k) in sites
