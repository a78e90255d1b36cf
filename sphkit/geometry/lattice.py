"""Square (2-D) and cubic (3-D) lattice fills of boxes and of the wall layers around an
open-top tank.

Lattice sites sit at cell centres, (i + ½) dx, so a fluid block [0, w] × [0, h] has its outer
particles dx/2 inside its edges, and wall layer k (k = 0, 1, ...) sits at −(k + ½) dx behind
each wall face. Wall corners (and, in 3-D, edges) are filled by the same lattice, so they have
full kernel support. Gravity is −y in 2-D and −z in 3-D: the floor is y = 0 or z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def fill_rectangle(x0: float, y0: float, width: float, height: float, dx: float) -> np.ndarray:
    """Lattice sites of spacing ``dx`` [m] inside [x0, x0+width] × [y0, y0+height] [m].

    Returns an array of shape (2, n).
    """
    nx = int(round(width / dx))
    ny = int(round(height / dx))
    if nx < 1 or ny < 1:
        raise ValueError(f"rectangle {width} × {height} m holds no particle at dx = {dx} m")
    xs = x0 + (np.arange(nx) + 0.5) * dx
    ys = y0 + (np.arange(ny) + 0.5) * dx
    X, Y = np.meshgrid(xs, ys, indexing="xy")
    return np.vstack([X.ravel(), Y.ravel()])


def fill_box(lo, size, dx: float) -> np.ndarray:
    """Lattice sites of spacing ``dx`` [m] inside the box [lo, lo + size] [m] (3-tuples):
    lo_a + (i + ½) dx, i = 0 … round(size_a/dx) − 1 along each axis a.

    Returns an array of shape (3, n), x varying fastest, then y, then z.
    """
    if len(lo) != 3 or len(size) != 3:
        raise ValueError(f"fill_box needs 3-D lo and size, got {tuple(lo)} and {tuple(size)}")
    counts = [int(round(size[a] / dx)) for a in range(3)]
    if min(counts) < 1:
        raise ValueError(f"box {' × '.join(str(v) for v in size)} m holds no particle at dx = {dx} m")
    xs, ys, zs = (lo[a] + (np.arange(counts[a]) + 0.5) * dx for a in range(3))
    Z, Y, X = np.meshgrid(zs, ys, xs, indexing="ij")
    return np.vstack([X.ravel(), Y.ravel(), Z.ravel()])


@dataclass(frozen=True)
class WallLayer:
    """One layer of wall particles parallel to the wall faces.

    ``offset`` [m] is the distance behind the face (0 = on the face), ``spacing`` [m] the
    particle spacing along the layer, ``tag`` the particle tag of the layer: a built-in tag
    value, or the name of a tag the boundary model declares (``Boundary.tags``).
    """

    offset: float
    spacing: float
    tag: int | str


def dummy_layers(n: int, dx: float, tag: int, first: float = 0.5) -> list[WallLayer]:
    """``n`` lattice layers of spacing dx at offsets (first + k)·dx, k = 0 … n−1."""
    return [WallLayer((first + k) * dx, dx, tag) for k in range(n)]


def tank_walls(width: float, height: float, layers: list[WallLayer]) -> tuple[np.ndarray, np.ndarray]:
    """Wall particles of an open-top tank whose inner faces are x = 0, x = width and y = 0.

    Each layer at offset d is the contour y = −d (from x = −d to width + d) and x = −d,
    x = width + d (from y = −d up to, not including, the tank height), sampled every
    ``spacing`` from the corners; with offsets (k + ½)dx and spacing dx this is the square
    lattice continued around the corners, so a corner has full kernel support.
    Returns positions (2, n) [m] and tags (n,) int8.
    """
    xs, ys, tags = [], [], []
    for layer in layers:
        d, s = layer.offset, layer.spacing
        nb = int(round((width + 2 * d) / s))
        bx = -d + np.arange(nb + 1) * s
        ny = int(np.ceil((height + d) / s - 1e-9))
        sy = -d + np.arange(1, ny) * s
        sy = sy[sy < height - 1e-9 * s]
        lx = np.concatenate([bx, np.full(sy.size, -d), np.full(sy.size, width + d)])
        ly = np.concatenate([np.full(bx.size, -d), sy, sy])
        xs.append(lx)
        ys.append(ly)
        tags.append(np.full(lx.size, layer.tag, dtype=np.int8))
    return np.vstack([np.concatenate(xs), np.concatenate(ys)]), np.concatenate(tags)


def box_walls(size, layers: list[WallLayer]) -> tuple[np.ndarray, np.ndarray]:
    """Wall particles of an open-top box whose inner faces are x = 0, x = Lx, y = 0, y = Ly
    and the floor z = 0, with side walls up to (not including) the height z = Lz;
    ``size`` = (Lx, Ly, Lz) [m]. The 3-D :func:`tank_walls`.

    Each layer at offset d, spacing s is the surface of the box grown by d, sampled on square
    grids of spacing s that start at the corners (−d, −d, −d):

    * floor z = −d: x = −d + i·s (i = 0 … round((Lx + 2d)/s)), y likewise, edges and corners
      included;
    * walls x = −d and x = Lx + d: every y of the floor, z = −d + j·s (j ≥ 1) below Lz;
    * walls y = −d and y = Ly + d: the floor's x without its two ends (those lie on the x
      walls), the same z.

    So no point appears twice on a shared edge. With offsets (k + ½)dx, spacing dx and sides
    that are multiples of dx this is the fluid lattice (:func:`fill_box`) continued through
    the walls, edges and corners. Returns positions (3, n) [m] and tags (n,) int8.
    """
    Lx, Ly, Lz = (float(v) for v in size)
    xs, ys, zs, tags = [], [], [], []
    for layer in layers:
        d, s = layer.offset, layer.spacing
        ax = -d + np.arange(int(round((Lx + 2 * d) / s)) + 1) * s
        ay = -d + np.arange(int(round((Ly + 2 * d) / s)) + 1) * s
        nz = int(np.ceil((Lz + d) / s - 1e-9))
        az = -d + np.arange(1, nz) * s
        az = az[az < Lz - 1e-9 * s]
        parts = []
        # floor
        Y, X = np.meshgrid(ay, ax, indexing="ij")
        parts.append((X.ravel(), Y.ravel(), np.full(X.size, -d)))
        # x walls: all y, z above the floor
        Z, Y = np.meshgrid(az, ay, indexing="ij")
        for xw in (-d, Lx + d):
            parts.append((np.full(Y.size, xw), Y.ravel(), Z.ravel()))
        # y walls: x without the ends, z above the floor
        Z, X = np.meshgrid(az, ax[1:-1], indexing="ij")
        for yw in (-d, Ly + d):
            parts.append((X.ravel(), np.full(X.size, yw), Z.ravel()))
        for px, py, pz in parts:
            xs.append(px)
            ys.append(py)
            zs.append(pz)
            tags.append(np.full(px.size, layer.tag, dtype=np.int8))
    if not xs:
        return np.zeros((3, 0)), np.zeros(0, dtype=np.int8)
    return np.vstack([np.concatenate(xs), np.concatenate(ys), np.concatenate(zs)]), np.concatenate(tags)
