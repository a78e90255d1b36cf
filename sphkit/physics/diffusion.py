"""δ-SPH density diffusion terms in the continuity equation (slot ``diffusion``).

Antuono, Colagrossi & Marrone (2012); the continuity equation of a fluid particle i gains

  D_i = δ h c0 Σ_j V_j ψ_ij · ∇_i W_ij,   V_j = m_j/ρ_j,   x_ij = x_i − x_j,

summed over *fluid* neighbours j only (DualSPHysics switches the term off for pairs with
dynamic (DBC) boundary particles, whose density would otherwise leak into the fluid). With
∇_i W_ij = (dW/dr) x_ij/r and dW/dr ≤ 0, ψ_ij = 2 Δ_ij x_ij/r² gives
ψ_ij·∇_i W_ij = 2 Δ_ij (dW/dr)/r, so the sign of Δ_ij decides whether the term smooths:

* ``molteni_colagrossi`` (Molteni & Colagrossi 2009, TrixiParticles' form):
  Δ_ij = ρ_i − ρ_j. A density peak (ρ_i > ρ_j) has D_i < 0 and decays; it is the SPH
  Laplacian 2 Σ_j V_j (ρ_i − ρ_j) x_ij·∇_i W_ij / r² ≈ ∇²ρ, times δ h c0.
* ``fourtakas`` (Fourtakas, Dominguez, Vacondio & Rogers 2019, DualSPHysics DDT 2):
  Δ_ij = (ρ_i − ρ_j) − (ρ_i^H − ρ_j^H), the density difference less its hydrostatic part.

Hydrostatic part (``fourtakas``). The hydrostatic pressures of the pair differ by
Δp^H_ij = p_i^H − p_j^H = ρ0 g·x_ij (g the gravity vector, so ρ0 g·x_ij = −ρ0 g (z_i − z_j)
for g pointing −z). It is converted to a density difference with the pair's own EOS secant,
c²_ij = (p_i − p_j)/(ρ_i − ρ_j), p = p_EOS(ρ) of the run:

  ρ_i^H − ρ_j^H = Δp^H_ij / c²_ij,   so   Δ_ij = (ρ_i − ρ_j) (1 − Δp^H_ij / (p_i − p_j)).

* For the hydrostatic state the scheduler sets up, p = ρ0 g (H − z) and ρ = ρ_EOS(p),
  p_i − p_j = Δp^H_ij, so Δ_ij = 0 to round-off for every pair at every depth.
* It is exactly antisymmetric in (i, j), so Σ_i V_i D_i = 0 over the fluid.
* Where |ρ_i − ρ_j| ≤ η = 10⁻⁶ ρ0 (e.g. a lattice row at one depth) the secant is 0/0 and
  c²_ij is the central difference of p_EOS over ρ̄_ij ± η instead.
* Linear EOS: c²_ij = c0², ρ_i^H − ρ_j^H = ρ0 g·x_ij / c0².
* Tait: DualSPHysics uses ρ_j^H − ρ_i^H = ρ0[(1 + ρ0 g (z_i − z_j)/B)^{1/γ} − 1], the EOS
  evaluated from the free-surface pressure p = 0. It agrees to first order in ρ0 g Δz/B but
  leaves a residual of relative size ≈ (1 − 1/γ) ρ0 g (H − z)/B below the surface (≈ 6 % at the
  bottom of a 0.5 m tank with c0 = 10√(gH)), and costs a float power per pair; the secant needs
  only p_EOS(ρ_j) (an integer power for γ = 7) and one division.

Runtime parameters ``diff_p`` = (2 δ h c0, ρ0, η): changing δ does not recompile the passes.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field

from sphkit.config.base import Component
from sphkit.plugins import hookimpl

_DELTA = Field(0.1, ge=0.0, le=1.0,
               description="δ-SPH coefficient δ of D_i = δ h c0 Σ_j V_j ψ_ij·∇W_ij (0.1 typical) [-]")


class Diffusion(Component):
    """Base of every density-diffusion term; an active one adds to the continuity sum."""

    slot: ClassVar[str] = "diffusion"

    @property
    def active(self) -> bool:
        return False

    def params(self, scales) -> tuple:
        """Runtime tuple ``diff_p`` of the compiled term."""
        return ()


class NoDiffusion(Diffusion):
    """No density diffusion."""

    kind: Literal["none"] = "none"


class _DeltaSPH(Diffusion):
    """Common part of the δ-SPH terms: D_i = δ h c0 Σ_j V_j 2Δ_ij x_ij·∇_i W_ij / r²."""

    delta: float = _DELTA
    #: one-line description of Δ_ij for the plan
    label: ClassVar[str] = ""
    #: code at ``fluid_i`` (per-particle set-up)
    code_i: ClassVar[str] = ""
    #: code computing ``dd_drho`` = Δ_ij for a neighbour (wall neighbours get V_j = 0 after it)
    code_delta: ClassVar[str] = "dd_drho = rho_i - rho_j"
    #: the pair code may run for every candidate of the 3×3 cells (see ``Term.branch_free``)
    branch_free_pair: ClassVar[bool] = True

    @property
    def active(self) -> bool:
        return self.delta > 0.0

    def params(self, scales):
        rho0 = float(scales.rho0)
        return (2.0 * float(self.delta) * float(scales.h) * float(scales.c0), rho0, 1e-6 * rho0)

    def wcsph_terms(self, scales):
        from sphkit.physics.wcsph import Term

        if not self.active:
            return []
        # x_ij·∇W_ij / r² = f (∇W_ij = f x_ij): no division, and finite for the self pair;
        # fluid–fluid pairs only, by a select (V_j = 0 for a wall j)
        pair = ("dd_v = m_j / rho_j if tag[j] == FLUID else 0.0\n" + self.code_delta.strip("\n") + "\n"
                "drho_i += diff_p[0] * dd_v * dd_drho * f\n")
        code = {"fluid_continuity": pair}
        if self.code_i:
            code["fluid_i"] = self.code_i
        return [Term(
            # Δ_ij is 0 for the self pair (ρ_i − ρ_j = 0, x_ii = 0) and f = 0 beyond the support
            branch_free=self.branch_free_pair,
            name=f"delta_sph_{self.kind}",
            description=f"δ-SPH density diffusion {self.label} (δ = {self.delta}, fluid–fluid pairs)",
            args=("diff_p",),
            params={"diff_p": self.params(scales)},
            code=code,
        )]


class MolteniColagrossi(_DeltaSPH):
    """δ-SPH density diffusion of Molteni & Colagrossi (2009), ψ_ij = 2(ρ_i − ρ_j) x_ij/r²
    (smooths density; does not preserve a hydrostatic density gradient)."""

    kind: Literal["molteni_colagrossi"] = "molteni_colagrossi"
    label: ClassVar[str] = "Molteni–Colagrossi, ψ = 2(ρ_i − ρ_j) x_ij/r²"


class Fourtakas(_DeltaSPH):
    """δ-SPH density diffusion of Fourtakas et al. (2019), ψ_ij = 2[(ρ_i − ρ_j) − (ρ_i^H − ρ_j^H)]
    x_ij/r² with the hydrostatic difference from the run's EOS (zero for a hydrostatic state)."""

    kind: Literal["fourtakas"] = "fourtakas"
    label: ClassVar[str] = "Fourtakas, ψ = 2[(ρ_i − ρ_j) − (ρ_i^H − ρ_j^H)] x_ij/r²"
    code_i: ClassVar[str] = "dd_pi = p[i]"
    # the central-difference branch calls the EOS twice: keep the distance test, so that it
    # runs only for pairs inside the support
    branch_free_pair: ClassVar[bool] = False
    # dd_h = Δp^H_ij = ρ0 g·x_ij; c²_ij = (p_i − p_j)/(ρ_i − ρ_j), or the central difference of
    # p_EOS about ρ̄_ij (step η = diff_p[2]) where ρ_i ≈ ρ_j
    code_delta: ClassVar[str] = (
        "dd_r = rho_i - rho_j\n"
        "dd_h = diff_p[1] * dot(g, x_ij)\n"
        "if abs(dd_r) > diff_p[2]:\n"
        "    dd_drho = dd_r - dd_h * dd_r / (dd_pi - p[j])\n"
        "else:\n"
        "    dd_rm = 0.5 * (rho_i + rho_j)\n"
        "    dd_drho = dd_r - dd_h * (2.0 * diff_p[2]) / (eos_pressure(dd_rm + diff_p[2], ep)\n"
        "                                                - eos_pressure(dd_rm - diff_p[2], ep))"
    )


@hookimpl
def sphkit_add_components(registry):
    registry.add(NoDiffusion)
    registry.add(MolteniColagrossi)
    registry.add(Fourtakas)
