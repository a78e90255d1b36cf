"""The run loop: neighbour build → compiled passes → integrator, outputs, guards, progress.

The engine knows no physics: it calls the compiled passes of the plan and the integrator
component, and checks the state against the run's guards after every step.
"""

from __future__ import annotations

import math
import sys
import time as _time
from dataclasses import dataclass

import numba
import numpy as np
import yaml
from numba import njit, prange

from sphkit.neighbors import CellGrid, CellList
from sphkit.particles import FLUID, LOST
from sphkit.physics.wcsph import PHASES
from sphkit.scheduler import build_plan, initial_particles, tag_arrays


#: cells are this fraction larger than the kernel support, so that the cell list of a step's
#: first evaluation serves its second (symplectic: particles move ½Δt·|v| ≈ 0.01 support in
#: between). It costs (1.02)² − 1 ≈ 4 % more candidate pairs and saves a build and a
#: reordering of every array per step (benchmarks/RESULTS.md).
NEIGHBOUR_SKIN = 0.02


class RunAborted(RuntimeError):
    """A guard stopped the run (NaN, density out of bounds, particles lost). Frames written
    before the stop are kept; the final state is written as the last frame."""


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


class Simulation:
    """One run of one config. ``run()`` steps to ``integrator.t_end`` writing frames."""

    def __init__(self, config, output_path=None, plugin_manager=None):
        from sphkit.plugins import default_plugin_manager

        self.config = config
        self.pm = plugin_manager or default_plugin_manager()
        if config.run.threads:
            numba.set_num_threads(min(config.run.threads, numba.config.NUMBA_NUM_THREADS))
        self.plan = build_plan(config)
        self.scales = self.plan.scales
        self.output_path = output_path or config.output.path
        t0 = _time.perf_counter()
        self.passes = self.plan.compile()
        self.particles = initial_particles(self.plan)
        s = self.scales
        geo = self.plan.geometry
        self.n_fluid = int(geo.fluid.shape[1])
        self.n_total = self.particles.n
        self.grid = CellGrid.covering(geo.domain_lo, geo.domain_hi, s.support_radius, skin=NEIGHBOUR_SKIN)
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
        ps = self.plan.pass_source
        self._rates = (self.passes.rates_pass, ps.rates_args)
        # extra_passes are in phase order (wcsph.check_phase_order)
        before = PHASES.index("rates")
        self._pre = [(getattr(self.passes, x.func), x.args) for x in ps.extra_passes
                     if PHASES.index(x.phase) < before]
        self._post = [(getattr(self.passes, x.func), x.args) for x in ps.extra_passes if x.phase == "post_rates"]
        self._periodic = [(getattr(self.passes, x.func), x.args, x.every) for x in ps.extra_passes
                          if x.phase == "filters"]
        self._term_diagnostics = {k: v for t in self.plan.terms for k, v in t.diagnostics.items()}
        self._term_fields = {k: v for t in self.plan.terms for k, v in t.fields.items()}
        for name in ("pos0", "vel0"):
            self.particles.zeros(name, vector=True)
        self.particles.zeros("rho00")
        self.t = 0.0
        self.step_count = 0
        self.evaluations = 0
        self.lost_total = 0
        self.writer = None
        # warm-up: the first call of each jitted function loads it from numba's cache or compiles it
        self.evaluate()
        self.evaluations = 0
        self.startup_seconds = _time.perf_counter() - t0

    # ----------------------------------------------------------------- physics calls
    def _call(self, func, names) -> None:
        pa, params = self.particles, self.params
        args = []
        for name in names:
            if name in pa:
                args.append(getattr(pa, name))
            elif name == "cell_start":
                args.append(self.cells.cell_start)
            else:
                args.append(params[name])
        func(*args)

    def neighbours(self) -> None:
        """Rebuild the cell list (and reorder the particles by cell)."""
        self.lost_total += self.cells.build(self.particles)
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
        below half the cell slack (:meth:`CellGrid.slack`); None = always rebuild.
        """
        if moved is not None and self._moved_since_build + moved < self._reuse_limit:
            self._moved_since_build += moved
        else:
            self.neighbours()
        pa = self.particles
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

    def stats(self) -> Stats:
        pa = self.particles
        return Stats(*fluid_stats(pa.vel, pa.acc, pa.rho, pa.mass, pa.tag))

    # ----------------------------------------------------------------- output
    def _open_writer(self):
        from sphkit.io.netcdf import RunWriter

        pa = self.particles
        cfg = self.config
        attrs = {
            "config_yaml": yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False),
            "run_name": cfg.name or "",
        }
        for slot, comp in self.plan.components.items():
            attrs[f"component_{slot}"] = comp.kind
        for key, value in self.scales.__dict__.items():
            if key != "tags":
                attrs[f"scale_{key}"] = list(value) if isinstance(value, tuple) else value
        table = self.scales.tags
        tags = sorted(table.values.items(), key=lambda kv: kv[1])
        flags = {"flag_values": np.array([v for _, v in tags], dtype=np.int8),
                 "flag_meanings": " ".join(k.lower() for k, _ in tags)}
        geo = self.plan.geometry
        static = {"mass": pa.in_id_order("mass"), "tag": pa.in_id_order("tag")}
        static_attrs = {"tag": flags}
        if geo.body is not None:
            static["body"] = geo.body  # particle ids are the initial order, fluid then walls
            static_attrs["body"] = {"flag_values": np.arange(len(geo.body_names), dtype=np.int16),
                                    "flag_meanings": " ".join(geo.body_names)}
        self.writer = RunWriter(
            self.output_path, self.n_total, self.scales.dim,
            static=static,
            attrs=attrs,
            fields=("position", "velocity", "density", "pressure", "lost", "state", *self._term_fields),
            diagnostics=("kinetic_energy", "total_mass", "max_speed", "n_lost", "dt",
                         "density_min", "density_max", *self._term_diagnostics),
            metadata={"density_min": ("kg m-3", "minimum fluid density"),
                      "state": ("1", "current tag of each particle (values and meanings as for tag: "
                                + ", ".join(f"{v} {k.lower()}" for k, v in tags) + ")"),
                      "body": ("1", "index of the particle's body (meanings: its flag_meanings)"),
                      "density_max": ("kg m-3", "maximum fluid density"),
                      **{k: v[:2] for k, v in self._term_diagnostics.items()},
                      **{k: v[1:] for k, v in self._term_fields.items()}},
            static_attrs=static_attrs,
            # the engine's own integer variables; a term's field or diagnostic is stored with
            # the dtype of its array or of the value its function returns (int → int64)
            dtypes={"lost": np.int8, "state": np.int8, "n_lost": np.int64},
        )

    def write_frame(self, dt: float) -> None:
        pa = self.particles
        self.update_pressure()  # p of the current ρ
        st = self.stats()
        state = pa.in_id_order("tag")
        lost = (state == LOST).astype(np.int8)
        self.writer.write_frame(
            self.t,
            {"position": pa.in_id_order("pos"), "velocity": pa.in_id_order("vel"),
             "density": pa.in_id_order("rho"), "pressure": pa.in_id_order("p"), "lost": lost, "state": state,
             **{k: pa.in_id_order(v[0]) for k, v in self._term_fields.items()}},
            {"kinetic_energy": st.kinetic_energy, "total_mass": st.fluid_mass, "max_speed": st.vmax,
             "n_lost": st.n_lost, "dt": dt, "density_min": st.rho_min, "density_max": st.rho_max,
             **{k: v[2](self) for k, v in self._term_diagnostics.items()}},
        )
        self.pm.hook.sphkit_frame_written(run=self, frame_index=self.writer.n_frames - 1, time=self.t)

    # ----------------------------------------------------------------- guards
    def check(self, st: Stats) -> str | None:
        """The reason to stop, or None."""
        g = self.config.run.guard
        rho0 = self.scales.rho0
        if st.n_bad:
            return f"{st.n_bad} fluid particle(s) have non-finite velocity, acceleration or density"
        if st.rho_min < (1 - g.density_tolerance) * rho0 or st.rho_max > (1 + g.density_tolerance) * rho0:
            return (f"fluid density left [{(1 - g.density_tolerance) * rho0:g}, {(1 + g.density_tolerance) * rho0:g}] "
                    f"kg/m3 (run.guard.density_tolerance = {g.density_tolerance}): min {st.rho_min:.6g}, max {st.rho_max:.6g}")
        n_fluid = st.n_fluid + st.n_lost  # fluid now, including particles that left the domain
        if st.n_lost > g.max_lost_fraction * n_fluid:
            return (f"{st.n_lost} of {n_fluid} fluid particles left the domain "
                    f"(run.guard.max_lost_fraction = {g.max_lost_fraction})")
        return None

    # ----------------------------------------------------------------- main loop
    def run(self, progress: bool | None = None, log=None) -> dict:
        """Step to ``t_end``; returns a summary dict. Raises :class:`RunAborted` on a guard."""
        integ = self.integrator
        t_end = integ.t_end
        every = self.config.output.every
        log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        s = self.scales
        self._open_writer()
        self.pm.hook.sphkit_run_start(run=self)
        self.write_frame(0.0)
        next_out = every
        reason = None
        wall0 = _time.perf_counter()
        st = self.stats()
        dt = s.dt0
        show_bar = progress if progress is not None else (self.config.run.progress and sys.stderr.isatty())
        bar = _Progress(t_end, show_bar, log)
        try:
            with bar:
                while self.t < t_end * (1 - 1e-12):
                    dt = integ.time_step(s.h, s.c0, st.vmax, st.amax, s.nu)
                    # land exactly on output times (and on t_end)
                    dt = min(dt, next_out - self.t, t_end - self.t)
                    integ.step(self, dt)
                    self.t += dt
                    self.step_count += 1
                    self.after_step()
                    st = self.stats()
                    reason = self.check(st)
                    self.pm.hook.sphkit_step_done(run=self, step=self.step_count, time=self.t, dt=dt)
                    if reason:
                        break
                    if self.t >= next_out * (1 - 1e-9) or self.t >= t_end * (1 - 1e-12):
                        self.write_frame(dt)
                        next_out = (round(self.t / every) + 1) * every
                    bar.update(self.t, self.step_count, st)
            if reason:
                self.write_frame(dt)
        finally:
            wall = _time.perf_counter() - wall0
            n_frames = self.writer.n_frames
            self.writer.close()
        summary = {
            "steps": self.step_count,
            "t_end": self.t,
            "wall_seconds": wall,
            "startup_seconds": self.startup_seconds,
            "rate_evaluations": self.evaluations,
            "particles": self.n_total,
            "fluid_particles": st.n_fluid,
            "force_evaluations_per_second": self.n_total * self.evaluations / wall if wall > 0 else float("nan"),
            "frames": n_frames,
            "n_lost": st.n_lost,
            "output": str(self.output_path),
            "stopped": reason,
        }
        self.pm.hook.sphkit_run_end(run=self, summary=summary)
        if reason:
            raise RunAborted(f"run stopped at t = {self.t:.6g} s, step {self.step_count}: {reason}. "
                             f"{n_frames} frames kept in {self.output_path} (the last is the state at the stop).")
        return summary


class _Progress:
    """A rich progress bar on a terminal, else a log line every few seconds."""

    def __init__(self, t_end, rich_bar: bool, log, every_seconds: float = 5.0):
        self.t_end, self.rich_bar, self.log, self.every = t_end, rich_bar, log, every_seconds
        self._last = _time.perf_counter()
        self._start = self._last
        self._steps0 = 0

    def __enter__(self):
        if self.rich_bar:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self._p = Progress(TextColumn("t = {task.completed:.4g} / {task.total:.4g} s"), BarColumn(),
                               TextColumn("{task.fields[rate]}"), TimeRemainingColumn(), transient=False)
            self._p.__enter__()
            self._task = self._p.add_task("run", total=self.t_end, rate="")
        return self

    def update(self, t, steps, st):
        self._t = t
        now = _time.perf_counter()
        if self.rich_bar:
            if now - self._last > 0.2:
                rate = steps / max(now - self._start, 1e-9)
                self._p.update(self._task, completed=t, rate=f"{rate:.0f} steps/s  vmax {st.vmax:.3g} m/s")
                self._last = now
        elif now - self._last > self.every:
            rate = steps / (now - self._start)
            eta = (self.t_end - t) / max(t, 1e-30) * (now - self._start)
            self.log(f"t = {t:.5g} / {self.t_end:g} s, step {steps}, {rate:.0f} steps/s, "
                     f"vmax {st.vmax:.3g} m/s, ETA {eta:.0f} s")
            self._last = now

    def __exit__(self, *exc):
        if self.rich_bar:
            self._p.update(self._task, completed=getattr(self, "_t", 0.0))
            self._p.__exit__(*exc)
        return False
