"""A boundary model as an sphkit plugin: a soft wall of linear springs.

The worked example of ``docs/plugins.md`` ("The term vocabulary"), written only against the
term vocabulary; ``tests/test_plugin_boundary_example.py`` registers and runs it.

One row of REPULSIVE particles, spacing dx/2, lies dx/2 behind every wall face, so that the
resting fluid (first row dx/2 inside the face) is r0 = dx from it. A fluid particle i closer
than r0 to a row particle j is pushed away from it by a linear spring,

    a_i = K (r0 − r) x_ij / r   for 0 < r < r0, else 0,   x_ij = x_i − x_j, r = |x_ij|,

a penalty force like Monaghan's (1994, JCP 110:399) repulsive boundary with a spring in place
of the Lennard-Jones profile: zero on resting fluid, continuous at r0. The row takes no part
in the SPH sums (m_j = 0). K = stiffness·(c0/dx)² [s-2]. The default 0.2 gives
√K·Δt = 0.15 at Δt = 0.25 h/c0, h = 1.3 dx (the contact oscillation is resolved) and, in the
still-water tanks of the test (H = 0.6 m in 2-D, 0.4 m in 3-D, c0 = 10√(gH)), keeps the
lowest fluid particle ≥ 0.39 dx above the floor face (0.5 dx at rest; with 0.04 it sinks to
0.09 dx in 0.3 s in 2-D).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from sphkit.geometry.lattice import WallLayer
from sphkit.particles import REPULSIVE
from sphkit.physics.boundaries import Boundary
from sphkit.physics.wcsph import Term
from sphkit.plugins import hookimpl

#: rates-pass code at ``fluid_pair_pre`` (fluid i, neighbour j). Reads tag[j], r and x_ij[k]
#: and the term's parameter spring_p = (K [s-2], r0 [m]); adds to acc_i[k] (+= only); sets
#: m_j = 0 for a row particle, which leaves it out of every SPH sum. Temporaries carry the
#: component's prefix (two terms may not share one).
PAIR_CODE = """
spring_row = tag[j] == REPULSIVE
spring_a = spring_p[0] * max(spring_p[1] - r, 0.0) / r if spring_row and r > 0.0 else 0.0
acc_i[k] += spring_a * x_ij[k]
m_j = 0.0 if spring_row else m_j
"""


class SpringWall(Boundary):
    """Soft wall: a REPULSIVE row dx/2 behind each face pushing fluid within r0 = dx away by
    a_i = K (r0 − r) x_ij / r, K = stiffness·(c0/dx)² [s-2]."""

    kind: Literal["spring_wall"] = "spring_wall"
    stiffness: float = Field(0.2, gt=0, le=1.0, description="spring constant K in units of "
                             "(c0/dx)² [-]; K [s-2] = stiffness·c0²/dx²")

    def n_layers(self, support_radius, dx):
        return 1

    def wall_layers(self, support_radius, dx):
        # WallLayer(offset behind the face [m], spacing along it [m], tag)
        return [WallLayer(0.5 * dx, 0.5 * dx, REPULSIVE)]

    def wcsph_terms(self, scales):
        K = self.stiffness * (scales.c0 / scales.dx) ** 2
        return [Term(
            name="spring_wall",
            description=f"spring wall force K (r0 − r) x_ij/r (K = {K:.4g} s-2, r0 = dx); "
                        "wall row not in the SPH sums",
            args=("spring_p",), params={"spring_p": (K, scales.dx)},
            code={"fluid_pair_pre": PAIR_CODE},
        )]


@hookimpl
def sphkit_add_components(registry):
    registry.add(SpringWall)
