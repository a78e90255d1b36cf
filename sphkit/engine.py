"""The run loop: neighbour build → compiled passes → integrator, outputs, guards, progress.

The engine knows no physics: it calls the compiled passes of the plan and the integrator
component, and checks the state against the run's guards after every step.
"""

from __future__ import annotations

import math
import signal
import statistics
import sys
import threading
import time as _time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

from sphkit.io.checkpoint import (CheckpointError, checkpoint_path, config_differences, read_checkpoint,
                                  write_checkpoint)
from sphkit.io.frames import RunOutput
from sphkit.io.netcdf import open_run
from sphkit.neighbors import CellGrid, CellList
from sphkit.particles import FLUID, LOST
from sphkit.physics.wcsph import PHASES, unread_before_rates
from sphkit.plugins import call_hook
from sphkit.progress import Progress
from sphkit.scheduler import build_plan, initial_particles, tag_arrays


#: cells are this fraction larger than the kernel support, so that the cell list of a step's
#: first evaluation serves its second (symplectic: particles move ½Δt·|v| ≈ 0.01 support in
#: between). It costs (1.02)² − 1 ≈ 4 % more candidate pairs and saves a build and a
#: reordering of every array per step (benchmarks/RESULTS.md).
NEIGHBOUR_SKIN = 0.02
#: x slabs per cell in 3-D (:class:`sphkit.neighbors.CellGrid`): the passes then take from each
#: row of cells only the slabs within reach, about half the candidates of 27 whole cells
#: (measurements in benchmarks/RESULTS.md)
X_SLABS_3D = 4


#: exit status of ``sphkit run`` after SIGINT / SIGTERM: 128 + the signal's number, as a shell
#: reports a process ended by it (130, 143)
INTERRUPT_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: steps before the step-time guard starts comparing with the median
STEP_TIME_WARMUP = 20
#: [s] a step shorter than this never trips the step-time guard: the operating system's
#: scheduling on a busy machine makes single millisecond steps 100× slower now and then
STEP_TIME_FLOOR = 1.0


class RunAborted(RuntimeError):
    """A guard stopped the run (NaN, density out of bounds, particles lost, Δt floor, a stalled
    step, a failed write). Frames written before the stop are kept; the final state is written
    as the last frame (unless writing failed), and the checkpoint keeps the last good frame."""


@njit(parallel=True, cache=True, error_model="numpy")
def fluid_stats(vel, acc, rho, mass, tag):
    """(max |v| [m/s], max |a| [m/s²], min ρ, max ρ, kinetic energy [J], fluid mass, n lost,
    n non-finite, n fluid) over fluid particles, in any dimension (vel, acc: (d, n))."""
    n = rho.shape[0]
    dim = vel.shape[0]
    vmax2 = 0.0
    amax2 = 0.0
    rmin = np.inf
    rmax = -np.inf
    ke = 0.0
    mtot = 0.0
    lost = 0
    bad = 0
    nf = 0
    for i in prange(n):
        t = tag[i]
        if t == LOST:
            lost += 1
        if t != FLUID:
            continue
        nf += 1
        v2 = 0.0
        a2 = 0.0
        for c in range(dim):
            v2 += vel[c, i] * vel[c, i]
            a2 += acc[c, i] * acc[c, i]
        if not (np.isfinite(v2) and np.isfinite(a2) and np.isfinite(rho[i])):
            bad += 1
            continue
        vmax2 = max(vmax2, v2)
        amax2 = max(amax2, a2)
        rmin = min(rmin, rho[i])
        rmax = max(rmax, rho[i])
        ke += 0.5 * mass[i] * v2
        mtot += mass[i]
    return math.sqrt(vmax2), math.sqrt(amax2), rmin, rmax, ke, mtot, lost, bad, nf


@dataclass
class Stats:
    vmax: float
    amax: float
    rho_min: float
    rho_max: float
    kinetic_energy: float
    fluid_mass: float
    n_lost: int
    n_bad: int
    n_fluid: int


def _with_defaults(saved: dict) -> dict:
    """A checkpoint's config dump validated again, so that keys added to the config since it
    was written read as their defaults rather than as differences; the dump as it is if it
    no longer validates (its differences then name what changed)."""
    from sphkit.config.loading import ConfigError, validate_config

    try:
        return validate_config(saved).model_dump(mode="json")
    except ConfigError:
        return saved


class Simulation:
    """One run of one config. ``run()`` steps to ``integrator.t_end`` writing frames."""

    def __init__(self, config, output_path=None, plugin_manager=None, overwrite: bool = False,
                 resume: bool = False, check_resources: bool = True):
        """``output_path``: the run file (default ``output.path``); ``overwrite``: replace an
        existing run file (else :meth:`run` refuses it); ``resume``: continue the run file at
        ``output_path`` from its checkpoint (:mod:`sphkit.io.checkpoint`), which must have been
        written for this config (CheckpointError names what differs); ``check_resources``:
        refuse, before allocating anything, a scene whose memory or disk estimate
        (:mod:`sphkit.resources`) exceeds what the machine has (ResourceError)."""
        from sphkit.plugins import default_plugin_manager

        self.config = config
        self.overwrite = overwrite
        self.output_path = output_path or config.output.path
        self._resume_from = self._checked_checkpoint() if resume else None
        #: the size and resource estimate of this run (sphkit.resources.ResourceEstimate)
        self.estimate = None
        if check_resources:
            from sphkit.resources import check_resources as check, estimate_resources

            self.estimate = estimate_resources(config, self.output_path)
            check(self.estimate)
        self.pm = plugin_manager or default_plugin_manager()
        #: third-party lifecycle hooks that raised and were unregistered (PluginProblem)
        self.plugin_problems = []
        if config.run.threads:
            numba.set_num_threads(min(config.run.threads, numba.config.NUMBA_NUM_THREADS))
        self.plan = build_plan(config)
        self.scales = self.plan.scales
        t0 = _time.perf_counter()
        s = self.scales
        geo = self.plan.geometry
        # before compiling: a periodic box the cells cannot tile is refused at once
        self.grid = CellGrid.covering(geo.domain_lo, geo.domain_hi, s.support_radius, skin=NEIGHBOUR_SKIN,
                                      sub=X_SLABS_3D if s.dim == 3 else 1, periods=s.periodic)
        self.passes = self.plan.compile()
        self.particles = initial_particles(self.plan)
        self.n_fluid = int(geo.fluid.shape[1])
        self.n_total = self.particles.n
        self.cells = CellList(self.grid, self.n_total)
        self._reuse_limit = 0.5 * self.grid.slack(s.support_radius)
        self._moved_since_build = math.inf
        self.neighbour_builds = 0
        comps = self.plan.components
        self.integrator = comps["integrator"]
        kernel = comps["kernel"]
        self.tag_mode, self.tag_floor = tag_arrays(self.plan)
        self.params = {"kp": kernel.params(s.h, s.dim), "ep": comps["eos"].params(s.c0),
                       "g": tuple(float(x) for x in s.gravity), "ncx": self.grid.ncx, "ncy": self.grid.ncy,
                       "tag_mode": self.tag_mode, **self.plan.params}
        if s.dim == 3:
            self.params["cell_grid"] = self.grid.window_params(s.support_radius)
        self._bind_passes()
        #: run-time state of the scene's particle sources (inlets), by body name
        self.sources = {b.label(): b.runtime(self) for b in getattr(self.plan, "sources", [])}
        #: run-time watchers of other bodies (a cavity's thin-wall crossings), by body name
        self.monitors = {b.label(): m for b in self.config.case.bodies()
                         if b.role != "source" and hasattr(b, "runtime") and (m := b.runtime(self)) is not None}
        self._term_diagnostics = {k: v for t in self.plan.terms for k, v in t.diagnostics.items()}
        self._until = self._until_conditions()
        self.stopped_by = None  # the 'until' condition that ended the run, if one did
        self._term_fields = {k: v for t in self.plan.terms for k, v in t.fields.items()}
        self._check_output_fields()
        #: the sampler of the config's probes (None without probes: nothing of them is compiled)
        self.probes = None
        if getattr(config, "probes", None):
            from sphkit.probing import ProbeRecorder

            self.probes = ProbeRecorder(self)
        for name in ("pos0", "vel0"):
            self.particles.zeros(name, vector=True)
        self.particles.zeros("rho00")
        self.t = 0.0
        self.step_count = 0
        self.evaluations = 0
        self.lost_total = 0
        self.output = None  # the run's RunOutput, while run() writes
        # warm-up: the first call of each jitted function loads it from numba's cache or compiles it
        self.evaluate()
        self.evaluations = 0
        self._warm_updates()
        self._warm_periodic()
        if self._resume_from is not None:
            self._restore(*self._resume_from)
        self.startup_seconds = _time.perf_counter() - t0

    # ----------------------------------------------------------------- physics calls
    def _bind_passes(self) -> None:
        """The compiled passes of an evaluation, in phase order (wcsph.check_phase_order),
        with the names of their arguments."""
        ps = self.plan.pass_source
        self._rates = (self.passes.rates_pass, ps.rates_args)
        before = PHASES.index("rates")
        self._pre = [(getattr(self.passes, x.func), x.args) for x in ps.extra_passes
                     if PHASES.index(x.phase) < before]
        self._post = [(getattr(self.passes, x.func), x.args) for x in ps.extra_passes if x.phase == "post_rates"]
        self._periodic = [(getattr(self.passes, x.func), x.args, x.every) for x in ps.extra_passes
                          if x.phase == "filters"]
        self._filter_displacement = {x.func: x.displacement for x in ps.extra_passes if x.phase == "filters"}
        #: set by after_step when its filters rebuilt the cell list: the next evaluation may keep it
        self._built_after_step = False
        # the build of an evaluation need not reorder what the rates pass overwrites unread
        self._rewritten_after_build = unread_before_rates(ps.extra_passes)

    def _warm_updates(self) -> None:
        """Load (or compile) the integrator's generated updates now, not in the first step:
        each is called once on one-particle copies of its arrays (numba compiles by type)."""
        pa = self.particles
        for spec in self.plan.pass_source.extra_passes:
            if spec.phase != "integrate":
                continue
            args = []
            for name in spec.args:
                if name in pa:
                    a = getattr(pa, name)
                    args.append(np.zeros(a.shape[:-1] + (1,), dtype=a.dtype))
                elif name == "dt":
                    args.append(0.0)
                else:
                    args.append(getattr(self, name))
            getattr(self.passes, spec.func)(*args)

    def _warm_periodic(self) -> None:
        """Load (or compile) the periodic passes now, not at their first due step: run them once
        on the initial state, then put every array and counter back as it was."""
        if not self._periodic:
            return
        pa = self.particles
        saved = {k: v.copy() for k, v in pa._fields.items()}
        counters = (self.neighbour_builds, self.lost_total)
        self.neighbours()
        self.update_pressure()
        for func, names, _ in self._periodic:
            self._call(func, names)
        pa._fields.update(saved)
        self.neighbour_builds, self.lost_total = counters
        self._moved_since_build = math.inf

    def _call(self, func, names) -> None:
        pa, params = self.particles, self.params
        args = []
        for name in names:
            if name in pa:
                args.append(getattr(pa, name))
            elif name == "cell_start":
                args.append(self.cells.cell_start)
            elif name == "fluid_start":
                args.append(self.cells.fluid_start)
            else:
                args.append(params[name])
        func(*args)

    def neighbours(self, skip: tuple[str, ...] = ()) -> None:
        """Rebuild the cell list and reorder the particles by cell, except the arrays named
        in ``skip`` (which the caller overwrites before reading)."""
        self.lost_total += self.cells.build(self.particles, skip)
        self._moved_since_build = 0.0
        self.neighbour_builds += 1

    def update_pressure(self) -> None:
        """p = EOS(ρ) and p/ρ² for every particle (after every reordering and before output)."""
        pa = self.particles
        self.passes.pressure_pass(pa.rho, pa.p, pa.pr2, pa.tag, self.params["ep"])

    def evaluate(self, moved: float | None = None) -> None:
        """Neighbour build, then every compiled pass of an evaluation: fills ``drho`` and ``acc``.

        ``moved`` [m]: an exact bound on how far any particle moved since the previous
        evaluation (the integrator knows it: ½Δt·max|v| after a predictor). The cell list is
        then kept, without a rebuild or reordering, while the total since the last build is
        below half the cell slack (:meth:`CellGrid.slack`); None = always rebuild. After a step
        whose filters rebuilt the list (:attr:`built_after_step`), ``moved`` counts from that
        build, whose own displacement ``_moved_since_build`` already holds.
        """
        self._built_after_step = False
        if moved is not None and self._moved_since_build + moved < self._reuse_limit:
            self._moved_since_build += moved
        else:
            self.neighbours(skip=self._rewritten_after_build)
        self.update_pressure()
        for func, names in self._pre:
            self._call(func, names)
        self._call(*self._rates)
        for func, names in self._post:
            self._call(func, names)
        self.evaluations += 1

    def after_step(self) -> None:
        """Periodic passes (density filters, ...) due after this step."""
        due = [(f, a) for f, a, every in self._periodic if self.step_count % every == 0]
        if due:
            self.neighbours()
            self.update_pressure()
            for func, names in due:
                self._call(func, names)
            # the next evaluation keeps this build while the particles stay within the slack
            self._moved_since_build = sum(self._displacement(self._filter_displacement[f.__name__]) for f, _ in due)
            self._built_after_step = True

    @property
    def built_after_step(self) -> bool:
        """True between a step whose filters rebuilt the cell list (and moved the particles by
        at most what ``_moved_since_build`` holds) and the next evaluation: an integrator that
        has moved nothing since may call ``evaluate(moved=0.0)`` to keep that list."""
        return self._built_after_step

    def _displacement(self, spec: float | str) -> float:
        """How far [m] a filters pass moved any particle: its bound, or the largest length
        of the displacement vectors in the particle array it names."""
        if isinstance(spec, str):
            d = getattr(self.particles, spec)
            return float(np.sqrt((d * d).sum(axis=0).max())) if d.size else 0.0
        return float(spec)

    def stats(self) -> Stats:
        pa = self.particles
        return Stats(*fluid_stats(pa.vel, pa.acc, pa.rho, pa.mass, pa.tag))

    # ----------------------------------------------------------------- output
    def write_frame(self, dt: float) -> None:
        """Write the pending probe samples and the current state as a frame (``dt`` [s]: the
        last step), and fire the hook."""
        if self.probes:
            self.probes.flush(self.output.writer)
        self.update_pressure()  # p of the current ρ
        self.output.write_frame(self, self.stats(), dt)
        call_hook(self.pm, "sphkit_frame_written", self.plugin_problems, run=self, frame_index=self.output.writer.n_frames - 1, time=self.t)

    # ----------------------------------------------------------------- stop conditions
    def _check_output_fields(self) -> None:
        """ValueError naming ``output.fields`` if it lists a field this run does not have."""
        from sphkit.config.model import ENGINE_FIELDS

        chosen = self.config.output.fields
        allowed = [*ENGINE_FIELDS, *self._term_fields]
        unknown = [f for f in chosen or () if f not in allowed]
        if unknown:
            raise ValueError(f"output.fields: {unknown} not a per-frame field of this run; allowed: {allowed}")

    def _until_conditions(self) -> list[tuple[str, float]]:
        """(diagnostic, value) pairs of ``run.until``; ``fill_fraction`` expands to every cavity's."""
        out = []
        known = sorted(self._term_diagnostics)
        for key, value in self.config.run.until.items():
            names = [k for k in known if k.startswith("fill_fraction_")] if key == "fill_fraction" else [key]
            if not names or any(n not in self._term_diagnostics for n in names):
                raise ValueError(f"run.until.{key}: not a per-frame diagnostic of this scene; allowed: "
                                 f"{(['fill_fraction'] if any(k.startswith('fill_fraction_') for k in known) else []) + known}")
            out += [(n, float(value)) for n in names]
        return out

    def _until_reached(self) -> str | None:
        values = {name: self._term_diagnostics[name][2](self) for name, _ in self._until}
        if all(values[name] >= target for name, target in self._until):
            return ", ".join(f"{name} = {values[name]:.4g} ≥ {target:g}" for name, target in self._until)
        return None

    # ----------------------------------------------------------------- checkpoints
    def _checked_checkpoint(self):
        """(arrays, header) of the checkpoint of ``output_path``, refused unless it was written
        for this config (the keys of :data:`~sphkit.io.checkpoint.RESUME_MAY_DIFFER` aside)."""
        run_file = Path(self.output_path)
        if not run_file.exists():
            raise CheckpointError(f"--resume {run_file}: no such run file")
        arrays, header = read_checkpoint(checkpoint_path(run_file))
        with open_run(run_file) as ds:
            frames = ds.sizes.get("time", 0)
        if frames < header["frames"]:
            raise CheckpointError(f"{run_file} has {frames} complete frames, its checkpoint was written after "
                                  f"{header['frames']}: they do not belong together")
        diff = config_differences(_with_defaults(header["config"]), self.config.model_dump(mode="json"))
        if diff:
            raise CheckpointError(f"the checkpoint of {run_file} was written for another config; it differs in "
                                  f"{len(diff)} key(s):\n  " + "\n  ".join(diff))
        if self.config.integrator.t_end < header["t"]:
            raise CheckpointError(f"integrator.t_end = {self.config.integrator.t_end:g} s is before the checkpoint's "
                                  f"time {header['t']:.6g} s: a resumed run can only go on")
        return arrays, header

    def _runtime_objects(self):
        objects = [("source", k, v) for k, v in self.sources.items()] + [("monitor", k, v) for k, v in self.monitors.items()]
        if self.probes:
            objects.append(("recorder", "probes", self.probes))
        return objects

    def checkpoint_state(self, n_frames: int, next_out: float, dt: float) -> tuple[dict, dict]:
        """(arrays, header) of the full state: every particle array in its current order, the
        counters, and the numeric attributes of the scene's sources and monitors (inlet
        counters, thin-wall crossings)."""
        arrays = {f"particles:{k}": v for k, v in self.particles._fields.items()}
        objects = {}
        for role, name, obj in self._runtime_objects():
            scalars = {}
            for attr, value in vars(obj).items():
                if isinstance(value, (bool, int, float)):
                    scalars[attr] = value
                elif isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
                    arrays[f"{role}:{name}:{attr}"] = value
            objects[f"{role}:{name}"] = scalars
        header = {"config": self.config.model_dump(mode="json"), "t": self.t, "step": self.step_count,
                  "evaluations": self.evaluations, "lost_total": self.lost_total,
                  "neighbour_builds": self.neighbour_builds, "frames": n_frames, "next_out": next_out, "dt": dt,
                  "objects": objects, "threads": numba.get_num_threads(), "n_particles": self.n_total,
                  "built_after_step": self._built_after_step, "moved_since_build": self._moved_since_build}
        return arrays, header

    def _restore(self, arrays: dict, header: dict) -> None:
        """Load a checkpoint's state into this (freshly built) simulation."""
        pa = self.particles
        mine = {f"particles:{k}" for k in pa._fields}
        theirs = {k for k in arrays if k.startswith("particles:")}
        if header["n_particles"] != self.n_total:
            why = ""
            if self.sources:
                why = (f"; the inlets' particle pools are sized by integrator.t_end: resume with the t_end the run "
                       f"was started with, {header['config']['integrator']['t_end']:g} s")
            raise CheckpointError(f"the checkpoint of {self.output_path} holds {header['n_particles']} particles, "
                                  f"this scene {self.n_total}{why}")
        if mine != theirs:
            raise CheckpointError(f"the checkpoint of {self.output_path} does not hold the particle arrays of this "
                                  f"scene: {sorted(k.split(':', 1)[1] for k in theirs ^ mine)} differ")
        for key in theirs:
            name = key[len("particles:"):]
            old = pa._fields[name]
            if arrays[key].shape != old.shape or arrays[key].dtype != old.dtype:
                raise CheckpointError(f"checkpoint of {self.output_path}: array {name!r} is {arrays[key].dtype}"
                                      f"{arrays[key].shape}, this scene's {old.dtype}{old.shape}")
            pa._fields[name] = np.ascontiguousarray(arrays[key]).copy()
        for role, name, obj in self._runtime_objects():
            for attr, value in header["objects"].get(f"{role}:{name}", {}).items():
                setattr(obj, attr, value)
            prefix = f"{role}:{name}:"
            for key in arrays:
                if key.startswith(prefix):
                    setattr(obj, key[len(prefix):], arrays[key].copy())
        self.t = float(header["t"])
        self.step_count = int(header["step"])
        self.evaluations = int(header["evaluations"])
        self.lost_total = int(header["lost_total"])
        self.neighbour_builds = int(header["neighbour_builds"])
        self._moved_since_build = math.inf
        if header.get("built_after_step"):
            # the step after the checkpoint keeps the filters' cell list, as it would have
            self.cells.restore(self.particles)
            self._moved_since_build = float(header["moved_since_build"])
            self._built_after_step = True

    def write_checkpoint(self, n_frames: int, next_out: float, dt: float) -> Path:
        """Write the pending probe samples, then the checkpoint of the run file (atomically;
        :mod:`sphkit.io.checkpoint`)."""
        if self.probes:
            self.probes.flush(self.output.writer)
        return write_checkpoint(checkpoint_path(self.output_path), *self.checkpoint_state(n_frames, next_out, dt))

    # ----------------------------------------------------------------- guards
    def _describe_particles(self, mask: np.ndarray, limit: int = 5, order: np.ndarray | None = None) -> str:
        """'id a at (x, y) m, id b at (...) m and k more' for the first ``limit`` particles of
        ``mask`` (in the current order), or of the indices ``order`` if given; ids are the
        permanent ids of the run file's ``particle`` coordinate."""
        pa = self.particles
        idx = np.flatnonzero(mask) if order is None else np.asarray(order)
        shown = idx[:limit]
        where = ", ".join(f"id {int(pa.pid[i])} at ({', '.join(f'{x:.4g}' for x in pa.pos[:, i])}) m" for i in shown)
        more = f" and {idx.size - shown.size} more" if idx.size > shown.size else ""
        return where + more

    def check(self, st: Stats) -> str | None:
        """The reason to stop after a step, naming the quantity and the particles, or None."""
        g = self.config.run.guard
        rho0 = self.scales.rho0
        pa = self.particles
        if st.n_lost > self._lost_checked:
            # a particle whose position went non-finite leaves every cell: the neighbour build
            # marks it lost, but it is a blow-up, not fluid that left the domain
            lost = np.flatnonzero(pa.tag == LOST)
            broken = lost[~np.isfinite(pa.pos[:, lost]).all(axis=0) | ~np.isfinite(pa.vel[:, lost]).all(axis=0)]
            if broken.size:
                return (f"{broken.size} fluid particle(s) have non-finite position or velocity: "
                        + self._describe_particles(None, order=broken))
            self._lost_checked = st.n_lost
        if st.n_bad:
            finite = np.isfinite(pa.rho) & np.isfinite(pa.vel).all(axis=0) & np.isfinite(pa.acc).all(axis=0)
            return (f"{st.n_bad} fluid particle(s) have non-finite velocity, acceleration or density: "
                    + self._describe_particles((pa.tag == FLUID) & ~finite))
        lo, hi = (1 - g.density_tolerance) * rho0, (1 + g.density_tolerance) * rho0
        if st.rho_min < lo or st.rho_max > hi:
            out = (pa.tag == FLUID) & ((pa.rho < lo) | (pa.rho > hi))
            worst = np.flatnonzero(out)[np.argsort(-np.abs(pa.rho[out] - rho0))]
            return (f"fluid density left [{lo:g}, {hi:g}] kg/m3 (run.guard.density_tolerance = {g.density_tolerance}): "
                    f"min {st.rho_min:.6g}, max {st.rho_max:.6g}; {out.sum()} particle(s), worst first: "
                    + self._describe_particles(out, order=worst))
        n_fluid = st.n_fluid + st.n_lost  # fluid now, including particles that left the domain
        if st.n_lost > g.max_lost_fraction * n_fluid:
            lost = pa.tag == LOST
            return (f"{st.n_lost} of {n_fluid} fluid particles left the domain "
                    f"(run.guard.max_lost_fraction = {g.max_lost_fraction}), last seen: " + self._describe_particles(lost))
        return None

    def check_time_step(self, dt: float) -> str | None:
        """The reason to stop if Δt [s] fell below ``run.guard.min_dt_fraction`` × Δt0 (the step
        of the fluid at rest), naming the particle that sets it, or None."""
        g = self.config.run.guard
        floor = g.min_dt_fraction * self.scales.dt0
        if not dt >= floor:
            pa = self.particles
            fluid = np.flatnonzero(pa.tag == FLUID)
            a = np.sqrt((pa.acc[:, fluid] ** 2).sum(axis=0))
            v = np.sqrt((pa.vel[:, fluid] ** 2).sum(axis=0))
            ia, iv = fluid[np.argmax(a)], fluid[np.argmax(v)]
            return (f"time step {dt:.3g} s fell below run.guard.min_dt_fraction × Δt0 = {g.min_dt_fraction:g} × "
                    f"{self.scales.dt0:.3g} s; largest acceleration {a.max():.4g} m/s2 at "
                    f"{self._describe_particles(None, order=[ia])}, largest speed {v.max():.4g} m/s at "
                    f"{self._describe_particles(None, order=[iv])}")
        return None

    # ----------------------------------------------------------------- main loop
    def _install_signal_handlers(self):
        """SIGINT and SIGTERM set ``self.interrupted`` (the loop then ends after the step in
        hand); a second one acts as it would without sphkit. Only in the main thread (a
        worker thread cannot take signals), and not for a signal the process ignores (a job
        started in the background with ``&`` or ``nohup`` ignores SIGINT, as it should stay).
        Returns the previous handlers."""
        self.interrupted = None
        if threading.current_thread() is not threading.main_thread():
            return {}
        previous = {}

        def handler(signum, frame):
            self.interrupted = signal.Signals(signum).name
            for sig, old in previous.items():
                signal.signal(sig, old)

        for sig in INTERRUPT_SIGNALS:
            if signal.getsignal(sig) is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, handler)
        return previous

    def _write(self, what: str, func, *args):
        """Call a writer; an OSError or a netCDF/HDF5 error (a full disk) becomes the reason to stop."""
        try:
            func(*args)
        except (OSError, RuntimeError) as exc:
            import shutil

            try:
                free = f"{shutil.disk_usage(Path(self.output_path).resolve().parent).free / 1e6:.1f} MB free"
            except OSError:
                free = "free space unknown"
            self._write_failed = True
            return (f"writing {what} to {self.output_path} failed ({type(exc).__name__}: {exc}; {free} on its disk); "
                    f"the frames before it are kept")
        return None

    def run(self, progress: bool | None = None, log=None) -> dict:
        """Step to ``t_end`` (from the checkpoint if resuming); returns a summary dict. Raises
        :class:`RunAborted` on a guard, FileExistsError before any step if the run file exists
        and neither ``overwrite`` nor ``resume`` was given. After SIGINT/SIGTERM the step in
        hand and any frame due are finished, a checkpoint is written, and the summary (with
        ``interrupted`` = the signal's name) is returned."""
        integ = self.integrator
        t_end = integ.t_end
        cfg = self.config
        ckpt_every = cfg.output.checkpoint_every
        g = cfg.run.guard
        log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        s = self.scales
        resumed = self._resume_from is not None
        header = self._resume_from[1] if resumed else None
        self._resume_from = None  # the arrays are loaded; a second run() starts where this one ends
        self.output = RunOutput(self, overwrite=self.overwrite, append_at=header["frames"] if resumed else None)
        if not resumed:
            checkpoint_path(self.output_path).unlink(missing_ok=True)  # of the run file just replaced
        self._write_failed = False
        self._lost_checked = 0  # lost particles already checked for non-finite positions
        previous_handlers = self._install_signal_handlers()
        call_hook(self.pm, "sphkit_run_start", self.plugin_problems, run=self)
        reason = None
        if resumed:
            next_out, dt = float(header["next_out"]), float(header["dt"])
        else:
            next_out, dt = cfg.output.next_frame_time(0.0), s.dt0
            if self.probes:
                self.probes.sample(self)
            reason = self._write("frame 0", self.write_frame, 0.0)
            if reason is None and ckpt_every:
                reason = self._write("the checkpoint", self.write_checkpoint, 1, next_out, dt)
        wall0 = _time.perf_counter()
        evaluations0 = self.evaluations
        st = self.stats()
        step_times = deque(maxlen=1000)
        median_step = math.inf
        show_bar = progress if progress is not None else (cfg.run.progress and sys.stderr.isatty())
        bar = Progress(t_end, show_bar, log)
        try:
            with bar:
                while reason is None and self.interrupted is None and self.t < t_end * (1 - 1e-12):
                    step_start = _time.perf_counter()
                    dt_free = integ.time_step(s.h, s.c0, st.vmax, st.amax, s.nu)
                    reason = self.check_time_step(dt_free)
                    if reason:
                        break
                    # land exactly on output times (and on t_end)
                    dt = min(dt_free, next_out - self.t, t_end - self.t)
                    integ.step(self, dt)
                    self.t += dt
                    self.step_count += 1
                    if "step_dt" in self.params:
                        self.params["step_dt"] = dt
                    self.after_step()
                    try:
                        for source in self.sources.values():
                            source.after_step(self)
                    except RuntimeError as exc:
                        reason = str(exc)
                    if self.sources:
                        # sources activate and retag particles after the filters' build
                        self._built_after_step = False
                    for monitor in self.monitors.values():
                        monitor.after_step(self)
                    st = self.stats()
                    reason = reason or self.check(st)
                    if self.probes and reason is None:
                        reason = self._write("probe samples", self.probes.after_step, self)
                    call_hook(self.pm, "sphkit_step_done", self.plugin_problems, run=self, step=self.step_count, time=self.t, dt=dt)
                    elapsed = _time.perf_counter() - step_start
                    if (reason is None and g.max_step_time_ratio and elapsed > STEP_TIME_FLOOR
                            and elapsed > g.max_step_time_ratio * median_step):
                        reason = (f"step {self.step_count} took {elapsed:.3g} s, {elapsed / median_step:.0f}× the median "
                                  f"step time {median_step:.3g} s (run.guard.max_step_time_ratio = "
                                  f"{g.max_step_time_ratio:g}): the machine may be swapping or oversubscribed")
                    step_times.append(elapsed)
                    if len(step_times) >= STEP_TIME_WARMUP and self.step_count % STEP_TIME_WARMUP == 0:
                        median_step = statistics.median(step_times)
                    if reason:
                        break
                    if self._until and self.step_count % cfg.run.until_every == 0:
                        self.stopped_by = self._until_reached()
                        if self.stopped_by:
                            reason = self._write(f"frame {self.output.writer.n_frames}", self.write_frame, dt)
                            if reason is None and ckpt_every:
                                reason = self._write("the checkpoint", self.write_checkpoint,
                                                     self.output.writer.n_frames, next_out, dt)
                            break
                    if self.t >= next_out * (1 - 1e-9) or self.t >= t_end * (1 - 1e-12):
                        reason = self._write(f"frame {self.output.writer.n_frames}", self.write_frame, dt)
                        next_out = cfg.output.next_frame_time(self.t)
                        n = self.output.writer.n_frames
                        if reason is None and ckpt_every and (n % ckpt_every == 0 or self.t >= t_end * (1 - 1e-12)):
                            reason = self._write("the checkpoint", self.write_checkpoint, n, next_out, dt)
                    bar.update(self.t, self.step_count, st)
            if reason and not self._write_failed:
                # the state at the stop, for diagnosis; the checkpoint keeps the last good frame
                self._write("the final frame", self.write_frame, dt)
            elif self.interrupted and not reason:
                reason = self._write("the checkpoint", self.write_checkpoint, self.output.writer.n_frames, next_out, dt)
        finally:
            for sig, old in previous_handlers.items():
                if signal.getsignal(sig) is not old:
                    signal.signal(sig, old)
            wall = _time.perf_counter() - wall0
            n_frames = self.output.writer.n_frames
            try:
                if self.probes and not self._write_failed:
                    self.probes.flush(self.output.writer)
                self.output.close()
            except (OSError, RuntimeError) as exc:
                reason = reason or f"closing {self.output_path} failed: {exc}"
        summary = {
            "steps": self.step_count,
            "t_end": self.t,
            "wall_seconds": wall,
            "startup_seconds": self.startup_seconds,
            "rate_evaluations": self.evaluations,
            "particles": self.n_total,
            "fluid_particles": st.n_fluid,
            "force_evaluations_per_second": (self.n_total * (self.evaluations - evaluations0) / wall if wall > 0
                                             else float("nan")),
            "frames": n_frames,
            "n_lost": st.n_lost,
            "output": str(self.output_path),
            "checkpoint": str(checkpoint_path(self.output_path)) if checkpoint_path(self.output_path).exists() else None,
            "stopped": reason,
            "until": self.stopped_by,
            "interrupted": self.interrupted,
            "resumed_from": {"t": header["t"], "step": header["step"]} if resumed else None,
            "plugin_errors": [p.describe() for p in self.plugin_problems],
        }
        call_hook(self.pm, "sphkit_run_end", self.plugin_problems, run=self, summary=summary)
        if reason:
            kept = "the last is the state at the stop" if not self._write_failed else "the write that failed is not among them"
            raise RunAborted(f"run stopped at t = {self.t:.6g} s, step {self.step_count}: {reason}. "
                             f"{n_frames} frames kept in {self.output_path} ({kept}).")
        return summary
