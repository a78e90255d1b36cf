"""Containment metrics of sphkit.analysis.metrics on a hand-made frame."""

from __future__ import annotations

import numpy as np
import xarray as xr

from sphkit.analysis.metrics import particles_inside_walls, particles_over_walls
from sphkit.particles import DUMMY, FLUID


def _frame(points, tags):
    pos = np.asarray(points, dtype=float)[None]  # (time, particle, spatial)
    return xr.Dataset({"position": (("time", "particle", "spatial"), pos),
                       "tag": (("particle",), np.asarray(tags, dtype=np.int8))})


def test_inside_walls_counts_fluid_in_the_walls_not_over_them():
    pts = [(1.0, 1.0),    # in the tank
           (-0.01, 1.0),  # in the left wall
           (4.01, 2.9),   # in the right wall, below its top (3 m)
           (2.0, -0.01),  # in the floor
           (4.01, 3.5),   # over the right wall's top: overtopped, not in a wall
           (-0.5, 5.0),   # over the left wall's top
           (4.01, 1.0)]   # a wall particle in the wall: not fluid
    tags = [FLUID] * 6 + [DUMMY]
    ds = _frame(pts, tags)
    assert particles_inside_walls(ds, 0, 4.0, 3.0) == 3
    assert particles_over_walls(ds, 0, 4.0, 3.0) == 2
    # walls of unlimited height (the former rule): both overtopped particles count as inside
    assert particles_inside_walls(ds, 0, 4.0) == 5
