"""Time integrators (slot ``integrator``) and the adaptive time-step rule.

The plan's ``tag_mode`` says which tags move (fluid) and which only integrate their density
(continuity-evolved walls, clamped at their model's floor ``tag_floor[tag]`` from below). Every update loop is a
gather-free ``prange`` over particles, generated for the scene's dimension.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

from pydantic import Field

from sphkit.config.base import Component
from sphkit.plugins import hookimpl

#: Update loops, in the vector notation of :func:`sphkit.codegen.expand_vectors`, generated
#: into the scene's pass module (phase ``integrate``) so that they are unrolled for its d.
#: ``tag_mode[tag]`` says what an update does to a particle: MODE_MOVES (2) moves it and
#: integrates v and ρ, MODE_CONTINUITY (1) integrates ρ only, with the floor ``tag_floor[tag]``,
#: MODE_PRESCRIBED (3) moves it at its own velocity (no rates), MODE_FIXED (0) leaves it alone.
_PREDICT = """
@njit(parallel=True, cache=True, error_model='numpy')
def predict(pos, vel, rho, pos0, vel0, rho0, acc, drho, tag, tag_mode, dt_half, tag_floor):
    # Save the state at the start of the step (x0, v0, ρ0), then x = x0 + ½Δt v0,
    # v = v0 + ½Δt a, ρ = ρ0 + ½Δt Dρ. Returns the largest displacement ½Δt |v0| [m].
    n = rho.shape[0]
    v2max = 0.0
    for i in prange(n):
        mode = tag_mode[tag[i]]
        x0[k] = pos[k, i]
        u0[k] = vel[k, i]
        r0 = rho[i]
        pos0[k, i] = x0[k]
        vel0[k, i] = u0[k]
        rho0[i] = r0
        if mode == 2:
            pos[k, i] = x0[k] + dt_half * u0[k]
            vel[k, i] = u0[k] + dt_half * acc[k, i]
            rho[i] = r0 + dt_half * drho[i]
            v2max = max(v2max, dot(u0, u0))
        elif mode == 1:
            rho[i] = max(r0 + dt_half * drho[i], tag_floor[tag[i]])
        elif mode == 3:
            pos[k, i] = x0[k] + dt_half * u0[k]
            v2max = max(v2max, dot(u0, u0))
    return dt_half * sqrt(v2max)
"""

_MIDPOINT = """
@njit(parallel=True, cache=True, error_model='numpy')
def midpoint_correct(pos, vel, rho, pos0, vel0, rho0, acc, drho, tag, tag_mode, dt, tag_floor):
    # v = v0 + Δt a(n+½), x = x0 + Δt v(n+½), ρ = ρ0 + Δt Dρ(n+½)
    n = rho.shape[0]
    for i in prange(n):
        mode = tag_mode[tag[i]]
        if mode == 2:
            pos[k, i] = pos0[k, i] + dt * vel[k, i]
            vel[k, i] = vel0[k, i] + dt * acc[k, i]
            rho[i] = rho0[i] + dt * drho[i]
        elif mode == 1:
            rho[i] = max(rho0[i] + dt * drho[i], tag_floor[tag[i]])
        elif mode == 3:
            pos[k, i] = pos0[k, i] + dt * vel[k, i]
"""

_SYMPLECTIC = """
@njit(parallel=True, cache=True, error_model='numpy')
def symplectic_correct(pos, vel, rho, pos0, vel0, rho0, acc, drho, tag, tag_mode, dt, tag_floor):
    # v = v0 + Δt a(n+½); x = x(n+½) + ½Δt v(n+1); ρ = ρ0 (2 − ε)/(2 + ε), ε = −Dρ/ρ Δt
    n = rho.shape[0]
    for i in prange(n):
        mode = tag_mode[tag[i]]
        if mode == 3:
            pos[k, i] = pos[k, i] + 0.5 * dt * vel[k, i]
        elif mode != 0:
            eps = -drho[i] / rho[i] * dt
            rn = rho0[i] * (2.0 - eps) / (2.0 + eps)
            if mode == 2:
                vn[k] = vel0[k, i] + dt * acc[k, i]
                pos[k, i] = pos[k, i] + 0.5 * dt * vn[k]
                vel[k, i] = vn[k]
                rho[i] = rn
            else:
                rho[i] = max(rn, tag_floor[tag[i]])
"""

#: arguments of every update: particle arrays, the tag tables, the step dt [s] (or ½dt)
_UPDATE_ARGS = ("pos", "vel", "rho", "pos0", "vel0", "rho00", "acc", "drho", "tag", "tag_mode", "dt", "tag_floor")


def _update(sim, func, dt):
    """Call the generated update ``func`` on the simulation's arrays with step ``dt`` [s]."""
    s = sim.particles
    return getattr(sim.passes, func)(s.pos, s.vel, s.rho, s.pos0, s.vel0, s.rho00, s.acc, s.drho, s.tag,
                                     sim.tag_mode, dt, sim.tag_floor)


class Integrator(Component):
    """Base of every integrator, with the adaptive time-step rule shared by all."""

    slot: ClassVar[str] = "integrator"
    #: rate evaluations per step (the cost unit of a step)
    evaluations_per_step: ClassVar[int] = 1

    t_end: float = Field(gt=0, description="physical end time [s]")
    cfl: float = Field(0.25, gt=0, le=1.0, description="Courant number: Δt ≤ cfl·h/(c0 + |v|max) [-]")
    force_factor: float = Field(0.25, gt=0, le=1.0, description="Δt ≤ force_factor·√(h/|a|max) [-]")
    viscous_factor: float = Field(0.125, gt=0, le=1.0, description="Δt ≤ viscous_factor·h²/ν [-]")
    dt: float | None = Field(None, gt=0, description="fixed time step [s]; null = adaptive")

    def time_step(self, h: float, c0: float, vmax: float, amax: float, nu: float) -> float:
        """Δt [s] from the CFL, force and viscous limits (Monaghan 1992; Morris et al. 1997),
        or the fixed ``dt``."""
        if self.dt is not None:
            return float(self.dt)
        dt = self.cfl * h / (c0 + vmax)
        if amax > 0.0:
            dt = min(dt, self.force_factor * math.sqrt(h / amax))
        if nu > 0.0:
            dt = min(dt, self.viscous_factor * h * h / nu)
        return dt

    def step(self, sim, dt: float) -> None:
        raise NotImplementedError


class PredictorCorrector(Integrator):
    """Predictor–corrector with one rate evaluation per step (PySPH ``PECIntegrator`` with
    ``WCSPHStep``; Monaghan 1989): the predictor reuses the previous step's rates, the
    corrector uses the rates at the predicted half step."""

    kind: Literal["predictor_corrector"] = "predictor_corrector"
    evaluations_per_step: ClassVar[int] = 1

    def wcsph_terms(self, scales):
        return _update_terms(self, (("predict", _PREDICT), ("midpoint_correct", _MIDPOINT)))

    def step(self, sim, dt):
        _update(sim, "predict", 0.5 * dt)
        sim.evaluate()  # reorders the particles: _update reads the arrays afresh
        _update(sim, "midpoint_correct", dt)


class Symplectic(Integrator):
    """Symplectic position-Verlet predictor–corrector with the exact density update
    (Leimkuhler et al. 1996; DualSPHysics ``ComputeSymplecticPre/Corr``): two evaluations per step."""

    kind: Literal["symplectic"] = "symplectic"
    evaluations_per_step: ClassVar[int] = 2

    def wcsph_terms(self, scales):
        return _update_terms(self, (("predict", _PREDICT), ("symplectic_correct", _SYMPLECTIC)))

    def step(self, sim, dt):
        # nothing has moved since the previous step's filters built the cell list (if they did)
        sim.evaluate(moved=0.0 if sim.built_after_step else None)
        moved = _update(sim, "predict", 0.5 * dt)
        # the predictor moved every particle by at most `moved`: the cell list may be kept
        sim.evaluate(moved=moved)
        _update(sim, "symplectic_correct", dt)


def _update_terms(integrator, updates):
    """The integrator's update loops as ``integrate``-phase passes of the generated module."""
    from sphkit.physics.wcsph import PassSpec, Term

    what = {"predict": "x, v, ρ += ½Δt rates (moving tags); ρ of continuity tags",
            "midpoint_correct": "x = x0 + Δt v(n+½), v = v0 + Δt a(n+½), ρ = ρ0 + Δt Dρ(n+½)",
            "symplectic_correct": "v = v0 + Δt a, x += ½Δt v, ρ = ρ0 (2 − ε)/(2 + ε)"}
    return [Term(name=f"{integrator.kind}_updates", passes=tuple(
        PassSpec(name=func, func=func, source=src, args=_UPDATE_ARGS, phase="integrate",
                 description=what[func]) for func, src in updates))]


@hookimpl
def sphkit_add_components(registry):
    registry.add(PredictorCorrector)
    registry.add(Symplectic)
