"""Square-lattice fills of rectangles and of the wall layers around an open-top tank.

Lattice sites sit at cell centres, (i + ½) dx, so a fluid block [0, w] × [0, h] has its outer
particles dx/2 inside its edges, and wall layer k (k = 0, 1, ...) sits at −(k + ½) dx behind
each wall face. Wall corners are filled by the same lattice, so a corner has full support.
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


@dataclass(frozen=True)
class WallLayer:
    """One layer of wall particles parallel to the wall faces.

    ``offset`` [m] is the distance behind the face (0 = on the face), ``spacing`` [m] the
    particle spacing along the layer, ``tag`` the particle tag of the layer.
    """

    offset: float
    spacing: float
    tag: int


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
