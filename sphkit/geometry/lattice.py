"""Square-lattice fills of rectangles and of the wall layers around an open-top tank.

Lattice sites sit at cell centres, (i + ½) dx, so a fluid block [0, w] × [0, h] has its outer
particles dx/2 inside its edges, and wall layer k (k = 0, 1, ...) sits at −(k + ½) dx behind
each wall face. Wall corners are filled by the same lattice, so a corner has full support.
"""

from __future__ import annotations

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


def tank_walls(width: float, height: float, dx: float, layers: int) -> np.ndarray:
    """Wall particles of an open-top tank whose inner faces are x = 0, x = width and y = 0.

    ``layers`` rows of spacing ``dx`` behind each face, up to the tank height [m]. Returns (2, n).
    """
    nx = int(round(width / dx))
    ny = int(round(height / dx))
    i = np.arange(-layers, nx + layers)
    j = np.arange(-layers, ny)
    I, J = np.meshgrid(i, j, indexing="xy")
    inside = (I >= 0) & (I < nx) & (J >= 0)
    I, J = I[~inside], J[~inside]
    return np.vstack([(I + 0.5) * dx, (J + 0.5) * dx])
