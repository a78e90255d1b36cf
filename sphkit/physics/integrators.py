"""Time integrators (slot ``integrator``) and the adaptive time-step rule.

Only fluid particles move; continuity-evolved wall particles (tag DUMMY) update their density
and may clamp it at ρ0 from below. Every update loop is a gather-free ``prange`` over particles.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

from numba import njit, prange
from pydantic import Field

from sphkit.config.base import Component
from sphkit.particles import DUMMY, FLUID
from sphkit.plugins import hookimpl

JIT = dict(cache=True, error_model="numpy", fastmath=False)


@njit(parallel=True, **JIT)
def predict(pos, vel, rho, pos0, vel0, rho0, acc, drho, tag, dt_half, rho_floor):
    """Save the state at the start of the step (x0, v0, ρ0), then x = x0 + ½Δt v0,
    v = v0 + ½Δt a, ρ = ρ0 + ½Δt Dρ: the predictor of both schemes, in one loop.
    Returns the largest displacement ½Δt |v0| [m] of a fluid particle."""
    n = rho.shape[0]
    v2max = 0.0
    for i in prange(n):
        t = tag[i]
        x0 = pos[0, i]
        y0 = pos[1, i]
        u0 = vel[0, i]
        w0 = vel[1, i]
        r0 = rho[i]
        pos0[0, i] = x0
        pos0[1, i] = y0
        vel0[0, i] = u0
        vel0[1, i] = w0
        rho0[i] = r0
        if t == FLUID:
            pos[0, i] = x0 + dt_half * u0
            pos[1, i] = y0 + dt_half * w0
            vel[0, i] = u0 + dt_half * acc[0, i]
            vel[1, i] = w0 + dt_half * acc[1, i]
            rho[i] = r0 + dt_half * drho[i]
            v2max = max(v2max, u0 * u0 + w0 * w0)
        elif t == DUMMY:
            rho[i] = max(r0 + dt_half * drho[i], rho_floor)
    return dt_half * math.sqrt(v2max)


@njit(parallel=True, **JIT)
def midpoint_correct(pos, vel, rho, pos0, vel0, rho0, acc, drho, tag, dt, rho_floor):
    """v = v0 + Δt a(n+½), x = x0 + Δt v(n+½), ρ = ρ0 + Δt Dρ(n+½)."""
    n = rho.shape[0]
    for i in prange(n):
        t = tag[i]
        if t == FLUID:
            pos[0, i] = pos0[0, i] + dt * vel[0, i]
            pos[1, i] = pos0[1, i] + dt * vel[1, i]
            vel[0, i] = vel0[0, i] + dt * acc[0, i]
            vel[1, i] = vel0[1, i] + dt * acc[1, i]
            rho[i] = rho0[i] + dt * drho[i]
        elif t == DUMMY:
            rho[i] = max(rho0[i] + dt * drho[i], rho_floor)


@njit(parallel=True, **JIT)
def symplectic_correct(pos, vel, rho, pos0, vel0, rho0, acc, drho, tag, dt, rho_floor):
    """v = v0 + Δt a(n+½); x = x(n+½) + ½Δt v(n+1); ρ = ρ0 (2 − ε)/(2 + ε), ε = −Dρ/ρ Δt
    (DualSPHysics ``ComputeSymplecticCorr``)."""
    n = rho.shape[0]
    for i in prange(n):
        t = tag[i]
        if t == FLUID or t == DUMMY:
            eps = -drho[i] / rho[i] * dt
            r = rho0[i] * (2.0 - eps) / (2.0 + eps)
            if t == FLUID:
                vx = vel0[0, i] + dt * acc[0, i]
                vy = vel0[1, i] + dt * acc[1, i]
                pos[0, i] = pos[0, i] + 0.5 * dt * vx
                pos[1, i] = pos[1, i] + 0.5 * dt * vy
                vel[0, i] = vx
                vel[1, i] = vy
                rho[i] = r
            else:
                rho[i] = max(r, rho_floor)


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

    def needs_initial_rates(self) -> bool:
        return False

    def step(self, sim, dt: float) -> None:
        raise NotImplementedError


class PredictorCorrector(Integrator):
    """Predictor–corrector with one rate evaluation per step (PySPH ``PECIntegrator`` with
    ``WCSPHStep``; Monaghan 1989): the predictor reuses the previous step's rates, the
    corrector uses the rates at the predicted half step."""

    kind: Literal["predictor_corrector"] = "predictor_corrector"
    evaluations_per_step: ClassVar[int] = 1

    def needs_initial_rates(self):
        return True

    def step(self, sim, dt):
        s = sim.particles
        predict(s.pos, s.vel, s.rho, s.pos0, s.vel0, s.rho00, s.acc, s.drho, s.tag, 0.5 * dt, sim.rho_floor)
        sim.evaluate()
        s = sim.particles  # evaluate() reorders: re-read the arrays
        midpoint_correct(s.pos, s.vel, s.rho, s.pos0, s.vel0, s.rho00, s.acc, s.drho, s.tag, dt, sim.rho_floor)


class Symplectic(Integrator):
    """Symplectic position-Verlet predictor–corrector with the exact density update
    (Leimkuhler et al. 1996; DualSPHysics ``ComputeSymplecticPre/Corr``): two evaluations per step."""

    kind: Literal["symplectic"] = "symplectic"
    evaluations_per_step: ClassVar[int] = 2

    def step(self, sim, dt):
        sim.evaluate()
        s = sim.particles
        moved = predict(s.pos, s.vel, s.rho, s.pos0, s.vel0, s.rho00, s.acc, s.drho, s.tag, 0.5 * dt,
                        sim.rho_floor)
        # the predictor moved every particle by at most `moved`: the cell list may be kept
        sim.evaluate(moved=moved)
        s = sim.particles
        symplectic_correct(s.pos, s.vel, s.rho, s.pos0, s.vel0, s.rho00, s.acc, s.drho, s.tag, dt, sim.rho_floor)


@hookimpl
def sphkit_add_components(registry):
    registry.add(PredictorCorrector)
    registry.add(Symplectic)
