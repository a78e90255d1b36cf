"""Particle shifting (slot ``shifting``): after each step, fluid particles move a little down
the gradient of the particle concentration, which keeps the particle distribution regular
where the flow stretches it (stagnation points, shear layers).

Fickian shifting (Lind, Xu, Stansby & Rogers 2012, JCP 231:1499, eqs. 21–24; the coefficient of
Skillen, Lind, Stansby & Rogers 2013, CMAME 265:163, eq. 13):

    δr_i = −A h |v_i| Δt ∇C_i,   ∇C_i = Σ_j V_j (1 + R (W_ij / W(Δx))^n) ∇_i W_ij,

V_j = m_j/ρ_j, with the tensile term R = 0.2, n = 4 of Lind et al. (their eq. 24, after
Monaghan 2000). Δt is the step just taken, so δr scales with the distance a particle travels.
The gradient is summed at the positions after the step, on a fresh neighbour build (the
``filters`` phase), over fluid and wall particles (repulsive rows aside: they take no part in
the SPH sums); then every shifted particle moves at once. With ``correct`` (the default) its
velocity and density are carried to the new position to first order, φ_i ← φ_i + δr_i·∇φ_i,
∇φ_i = Σ_j V_j (φ_j − φ_i) ∇_i W_ij (Xu, Stansby & Laurence 2009, JCP 228:6703, eq. 34): without
it a shifted particle keeps the velocity of the place it left, which dissipates kinetic
energy. Near a free surface ∇C points into the fluid and would pull particles out of
it, so particles whose kernel sum Σ_j V_j W_ij is below ``surface_fill`` (the truncated
support of the surface rows) are not shifted (a simplification of Lind et al.'s §3.3
surface treatment).
"""

from __future__ import annotations

import textwrap
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from sphkit.config.base import Component
from sphkit.plugins import hookimpl

#: name of the compiled shifting pass in the generated module
SHIFT_PASS = "fickian_shifting_pass"

# second loop of the pass: move the shifted particles only after every ∇C has been summed
# (appended to the body of the function that ``neighbour_pass`` generates)
_APPLY = '''
    for i in prange(n):
        if tag[i] == FLUID and cell[i] != sentinel:
            for c in range(pos.shape[0]):
                pos[c, i] += shift_dr[c, i]
                vel[c, i] += shift_dv[c, i]
            rho[i] += shift_drho[i]
'''


class Shifting(Component):
    """Base of the particle-shifting components (slot ``shifting``)."""

    slot: ClassVar[str] = "shifting"


class NoShifting(Shifting):
    """No particle shifting."""

    kind: Literal["none"] = "none"


class FickianShifting(Shifting):
    """Fickian particle shifting δr_i = −A h |v_i| Δt ∇C_i after every ``every`` steps (Lind et al. 2012,
    JCP 231:1499, eqs. 21–24; A of Skillen et al. 2013, CMAME 265:163, eq. 13; module doc)."""

    kind: Literal["fickian"] = "fickian"
    coefficient: float = Field(10.0, gt=0.0, le=100.0, description="A in δr = −A h |v| Δt ∇C [-]; 10 keeps "
                               "the Taylor–Green vortex ordered in weakly compressible SPH, whose steps are "
                               "shorter than those of the incompressible SPH Skillen et al. (2013) chose 1 to 6 for")
    tensile: float = Field(0.2, ge=0.0, le=1.0, description="R of the tensile term (1 + R (W_ij/W(Δx))^n) [-]")
    exponent: int = Field(4, ge=1, le=8, description="n of the tensile term [-]")
    surface_fill: float = Field(0.9, ge=0.0, le=1.0, description="particles whose kernel sum Σ V_j W_ij is "
                                "below this are not shifted (the rows at a free surface) [-]")
    max_step: float = Field(0.1, gt=0.0, le=0.5, description="largest shift of a particle in one step, in "
                            "units of dx [-]")
    every: int = Field(1, ge=1, le=100, description="shift after every this many steps, by the displacement "
                       "of as many steps (Δt in δr becomes every × the last step's Δt) [-]")
    correct: bool = Field(True, description="carry velocity and density to the shifted position to first "
                          "order (Xu et al. 2009, eq. 34); false: keep them")

    def wcsph_terms(self, scales):
        from sphkit.physics.wcsph import PassSpec, Term, grid_args, neighbour_pass

        dim = scales.dim
        params = {"shift_p": (float(self.coefficient), float(self.surface_fill), float(self.tensile),
                              scales.dx / scales.h, float(self.every), float(self.max_step) * scales.dx),
                  "shift_wall_floor": float(scales.wall_volume_floor), "step_dt": 0.0}
        args = ("pos", "vel", "rho", "mass", "tag", *grid_args(dim), "kp", "shift_p", "shift_wall_floor",
                "step_dt", "shift_dr", "shift_dv", "shift_drho")
        i_setup = "gc[k] = 0.0\nfill = 0.0\ninv_w_dx = 1.0 / kernel_w(shift_p[3])\n"
        if self.correct:
            i_setup += "gr[k] = 0.0\nrho_i = rho[i]\nfor a in dims:\n    for b in dims:\n        gv[a, b] = 0.0\n"
        # branch-free: selects, not branches, and every candidate summed (w = F = 0 beyond the
        # support; the self pair adds V_i W(0) to the fill and 0 to the gradients); the tensile
        # power is an integer literal, i.e. multiplications
        pair = textwrap.dedent(f"""
            rho_j = rho[j] if tag[j] == FLUID else max(rho[j], shift_wall_floor)
            v_j = 0.0 if tag[j] == REPULSIVE else mass[j] / rho_j
            q = r * kp[0]
            w = kernel_w(q)
            fill += v_j * w
            tens = 1.0 + shift_p[2] * (w * inv_w_dx) ** {int(self.exponent)}
            fq = kernel_fq(q)
            gc[k] += v_j * tens * fq * x_ij[k]
        """)
        if self.correct:
            pair += textwrap.dedent("""
                gr[k] += v_j * (rho_j - rho_i) * fq * x_ij[k]
                for a in dims:
                    for b in dims:
                        gv[a, b] += v_j * (vel[a, j] - vel[a, i]) * fq * x_ij[b]
            """)
        # ∇W = (σ/h^(d+2)) F(q) x_ij = kp[3]·kp[0]·F(q)·x_ij, and A h = A/kp[0]
        i_final = textwrap.dedent("""
            shift_dr[k, i] = 0.0
            shift_dv[k, i] = 0.0
            shift_drho[i] = 0.0
            if fill * kp[2] >= shift_p[1]:
                speed = sqrt(sum(vel[m, i] * vel[m, i] for m in dims))
                fac = -shift_p[0] * speed * shift_p[4] * step_dt * kp[3]
                dr[k] = fac * gc[k]
                size = sqrt(dot(dr, dr))
                scale = min(1.0, shift_p[5] / size) if size > 0.0 else 0.0
                shift_dr[k, i] = scale * dr[k]
        """)
        if self.correct:
            # the gradients' factor kp[3]·kp[0] (see ∇W above)
            i_final += textwrap.indent(textwrap.dedent("""
                g_f = kp[3] * kp[0] * scale
                shift_drho[i] = g_f * dot(gr, dr)
                for a in dims:
                    shift_dv[a, i] = g_f * sum(gv[a, m] * dr[m] for m in dims)
            """), "    ")
        source = neighbour_pass(SHIFT_PASS, args, i_setup, pair, i_final, i_filter="tag[i] == FLUID", dim=dim,
                                branch_free=True, periodic=scales.periodic) + _APPLY
        what = (f"Fickian shifting δr = −{self.coefficient:g} h|v|Δt ∇C after every {self.every} step(s) (Lind "
                f"et al. 2012; |δr| ≤ {self.max_step:g} dx; not where Σ V W < {self.surface_fill:g})")
        spec = PassSpec(name="fickian shifting", func=SHIFT_PASS, source=source, args=args, phase="filters",
                        every=int(self.every), displacement="shift_dr", description=what)
        return [Term(name="fickian_shifting", passes=(spec,), params=params,
                     arrays={"shift_dr": (True, np.float64), "shift_dv": (True, np.float64),
                             "shift_drho": (False, np.float64)})]


@hookimpl
def sphkit_add_components(registry):
    registry.add(NoShifting)
    registry.add(FickianShifting)
