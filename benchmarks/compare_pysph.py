"""sphkit against PySPH on the same 2-D or 3-D dam break (optional; not part of CI).

Installs PySPH (1.0b2, Cython extensions) in its own venv, outside the project's dependencies,
and runs ``benchmarks/pysph_dam_break.py`` (PySPH's ``dam_break_2d`` example with mass and h set
from dx and sphkit's lattice, see its docstring) and ``sphkit run configs/dam_break.yaml`` with
the same problem:

    column 1 × 2 m in a 4 × 4 m tank, dx (same particles: fluid at (i + ½)dx, ⌈2h/dx⌉ wall
    layers at (k + ½)dx), h = 1.3 dx, mass = ρ0 dx², Wendland C2 (PySPH WendlandQuintic),
    Tait γ = 7, c0 = 10√(2g·2) = 62.64 m/s, artificial viscosity α = 0.1, dummy (DBC) walls
    with ρ_w ≥ ρ0, hydrostatic start, predictor–corrector with one rate evaluation per step
    (PySPH PECIntegrator + WCSPHStep; sphkit integrator.kind = predictor_corrector), adaptive
    Δt with the same CFL number (PySPH cfl; sphkit integrator.cfl = force_factor), the same
    physical end time, the same thread count (OMP_NUM_THREADS + --openmp; NUMBA_NUM_THREADS +
    run.threads).

sphkit runs in two schemes, both against the same PySPH runs:

    ``pysph``    PySPH's WCSPHScheme equations: c̄_ij = ½(c_i + c_j) of the local sound speeds
                 in Π_ij (viscosity.sound_speed = local) and the Hughes–Graham wall clamp as
                 PySPH applies it, p_w = p(max(ρ_w, ρ0)) with ρ_w itself unclamped
                 (boundary.clamp_at = pressure). Its rates equal PySPH's to ≈ 1e-12 (relative)
                 on the same particle state (benchmarks/RESULTS.md).
    ``default``  sphkit's defaults: c̄ = c0, wall density kept ≥ ρ0 (DualSPHysics).

The target (≥ 3× faster, front no further from Martin & Moyce) is judged on the ``pysph``
scheme, the same problem solved the same way; the default scheme's front is printed beside it.
Left alone: the Δt rule (PySPH: cfl·h / max_ij(c0 + |h v_ij·x_ij|/r²); sphkit: cfl·h/(c0 +
|v|max)), which gives sphkit ≈ 3 % more steps; and PySPH's predictor moves particles with the
previous step's half-step velocity (sphkit: v_n), a difference below 0.1 mm in the front.

The codes are alternated (repeat r: PySPH first when r is even, sphkit first when odd), each
run in a fresh process, after one untimed warm-up of each (PySPH compiles its generated
extension into ~/.pysph, numba fills its cache). Wall time is that of the time-stepping loop
(PySPH ``solver.solve()``; sphkit's ``wall_seconds``), start-up and compilation excluded; the
whole process time is reported too. Medians over repeats. Fronts (x of the rightmost fluid
particle with y < 3 dx) at t_end are compared with Martin & Moyce (1952), Z = x/L at
T = t√(2g/L), L = 1 m.

    python benchmarks/compare_pysph.py                     # install PySPH (minutes), then compare
    python benchmarks/compare_pysph.py --skip-install --repeats 3 --threads 2 --dx 0.02 --t-end 0.45
    python benchmarks/compare_pysph.py --venv ~/pysph-venv --json out/pysph.json

The venv defaults to $SPHKIT_PYSPH_VENV or /tmp/sphkit-pysph-venv (a path under benchmarks/
would not be git-ignored: .gitignore ignores only directories named exactly .venv).

``--dim 3``: the same comparison on sphkit's ``dam_break_3d`` (``benchmarks/dam_break_3d.yaml``)
against ``benchmarks/pysph_dam_break_3d.py`` (PySPH's WCSPHScheme in 3-D on the same particles:
column 0.1 × 0.1 × 0.2 m against the x = 0 wall of an open 0.4 × 0.1 × 0.3 m box, gravity −z,
mass ρ0 dx³, c0 = 10√(2g·0.2) = 19.81 m/s, otherwise the settings above), front = x of the
rightmost fluid particle with z < 3 dx, Martin & Moyce with L = a = 0.1 m. ``--threads`` takes a
list (default 2 in 2-D, 1,2 in 3-D); each repeat runs every code at every thread count, the
order rotated from repeat to repeat. The speed figure is force-evaluations/s = particles ×
rate evaluations / wall time of the stepping loop (the 3-D target: sphkit ≥ 3× PySPH's).

    python benchmarks/compare_pysph.py --skip-install --dim 3 --threads 1,2 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
G = 9.81


class Problem:
    """What differs between the 2-D and the 3-D comparison."""

    def __init__(self, dim: int):
        self.dim = dim
        if dim == 2:
            self.config = ROOT / "configs" / "dam_break.yaml"
            self.pysph_script = HERE / "pysph_dam_break.py"
            self.column, self.tank = (1.0, 2.0), (4.0, 4.0)
            self.dx, self.t_end, self.threads = 0.02, 0.45, "2"
        elif dim == 3:
            self.config = HERE / "dam_break_3d.yaml"
            self.pysph_script = HERE / "pysph_dam_break_3d.py"
            self.column, self.tank = (0.1, 0.1, 0.2), (0.4, 0.1, 0.3)
            self.dx, self.t_end, self.threads = 0.00625, 0.1, "1,2"
        else:
            raise ValueError(f"dim must be 2 or 3, not {dim}")
        self.L = self.column[0]  # column width [m], Martin & Moyce's a
        self.c0 = 10.0 * math.sqrt(2.0 * G * self.column[-1])  # sphkit c0: auto


PROBLEM = Problem(2)  # set by main(--dim)
PYSPH_VERSION = "1.0b2"
BUILD_DEPS = ["cython", "numpy", "mako", "compyle", "cyarray", "setuptools", "wheel"]
DEFAULT_VENV = os.environ.get("SPHKIT_PYSPH_VENV", "/tmp/sphkit-pysph-venv")


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------- PySPH venv
def venv_python(venv: Path) -> Path:
    return venv / "bin" / "python"


def pysph_version(venv: Path) -> str | None:
    py = venv_python(venv)
    if not py.exists():
        return None
    r = subprocess.run([str(py), "-c", "import pysph, pysph.base.nnps; print(pysph.__version__)"],
                       capture_output=True, text=True)
    return r.stdout.strip() if r.returncode == 0 else None


def install_pysph(venv: Path) -> str:
    """Create ``venv`` and pip-install PySPH there (its Cython extensions build in minutes)."""
    have = pysph_version(venv)
    if have:
        log(f"PySPH {have} already in {venv}")
        return have
    if not venv_python(venv).exists():
        log(f"creating venv {venv}")
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [str(venv_python(venv)), "-m", "pip", "install"]
    subprocess.run([*pip, "--upgrade", "pip"], check=True)
    subprocess.run([*pip, *BUILD_DEPS], check=True)
    log(f"building PySPH {PYSPH_VERSION} (Cython; several minutes)")
    t0 = time.perf_counter()
    # no build isolation: build against the numpy/cython installed above
    subprocess.run([*pip, "--no-build-isolation", f"pysph=={PYSPH_VERSION}"], check=True)
    log(f"PySPH built in {time.perf_counter() - t0:.0f} s")
    have = pysph_version(venv)
    if not have:
        raise RuntimeError(f"PySPH does not import from {venv} after installing")
    return have


# ----------------------------------------------------------------------------- runs
def _run_json(cmd: list[str], env: dict, workdir: Path, what: str) -> tuple[dict, float]:
    """Run ``cmd``; (its last JSON line on stdout, process wall seconds)."""
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=workdir)
    process_s = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"{what} run failed ({r.returncode}):\n{r.stderr[-4000:]}")
    return json.loads([x for x in r.stdout.splitlines() if x.startswith("{")][-1]), process_s


def run_pysph(venv: Path, dx: float, t_end: float, threads: int, cfl: float, xsph: float, workdir: Path,
              dump_state: Path | None = None) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
    cmd = [str(venv_python(venv)), str(PROBLEM.pysph_script), "--dx", repr(dx), "--t-end", repr(t_end),
           "--cfl", repr(cfl), "--xsph", repr(xsph), "--n-damp", "0", "--quiet", "--disable-output",
           "-d", str(workdir / "pysph_out")]
    if dump_state is not None:
        cmd += ["--dump-state", str(dump_state)]
    if threads > 1:
        cmd.append("--openmp")
    res, process_s = _run_json(cmd, env, workdir, "PySPH")
    res["wall_seconds"] = res["solve_seconds"]
    res["process_seconds"] = process_s
    res["threads"] = threads
    return res


#: sphkit settings per scheme (see the module docstring)
SCHEMES = {
    "pysph": ["viscosity.sound_speed=local", "boundary.clamp_at=pressure"],
    "default": ["viscosity.sound_speed=reference", "boundary.clamp_at=state"],
}


def sphkit_overrides(dx: float, t_end: float, threads: int, cfl: float, out: Path,
                     scheme: str = "pysph") -> list[str]:
    return SCHEMES[scheme] + [
        f"case.dx={dx!r}", f"case.column={list(PROBLEM.column)}", f"case.tank={list(PROBLEM.tank)}",
        "kernel.kind=wendland_c2", "kernel.h_factor=1.3", "corrector.kind=none",
        "density_filter.kind=none", "diffusion.kind=none",
        "boundary.kind=dummy", "boundary.layers=auto", "boundary.clamp=true", "boundary.pressure=continuity",
        "eos.kind=tait", "eos.gamma=7", f"eos.c0={PROBLEM.c0!r}", "viscosity.kind=artificial", "viscosity.alpha=0.1",
        "viscosity.beta=0.0", "integrator.kind=predictor_corrector", f"integrator.cfl={cfl!r}",
        f"integrator.force_factor={cfl!r}", f"integrator.t_end={t_end!r}", f"output.every={t_end!r}",
        f"output.path={out}", f"run.threads={threads}", "run.progress=false",
    ]


def run_sphkit(dx: float, t_end: float, threads: int, cfl: float, workdir: Path,
               scheme: str = "pysph") -> dict:
    import sphkit
    from sphkit.analysis.metrics import front_position

    out = workdir / f"sphkit_{scheme}.nc"
    if out.exists():
        out.unlink()
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
    sphkit_exe = Path(sys.executable).with_name("sphkit")
    base = [str(sphkit_exe)] if sphkit_exe.exists() else [sys.executable, "-m", "sphkit.cli"]
    cmd = [*base, "run", str(PROBLEM.config), "--json", "--no-progress"]
    for o in sphkit_overrides(dx, t_end, threads, cfl, out, scheme):
        cmd += ["--set", o]
    res, process_s = _run_json(cmd, env, workdir, "sphkit")
    ds = sphkit.open_run(out)
    try:
        res["front"] = float(front_position(ds)[-1])
        res["t_end"] = float(ds.time.values[-1])
    finally:
        ds.close()
    res["code"] = f"sphkit_{scheme}"
    res["process_seconds"] = process_s
    res["threads"] = threads
    return res


def rates_parity(venv: Path, dx: float, t: float, cfl: float, workdir: Path, scheme: str = "pysph") -> dict:
    """Run PySPH to ``t``, then evaluate sphkit's compiled rates (``scheme``) on PySPH's final
    state (positions, velocities, fluid and wall densities) and compare them with PySPH's rates
    at that state. Returns the largest difference of each rate relative to its largest value."""
    import numpy as np

    from sphkit.config.loading import load_config
    from sphkit.engine import Simulation
    from sphkit.particles import DUMMY, FLUID

    path = workdir / "pysph_state.npz"
    run_pysph(venv, dx, t, 1, cfl, 0.0, workdir, dump_state=path)
    d = np.load(path)
    cfg = load_config(PROBLEM.config, sphkit_overrides(dx, t, 1, cfl, workdir / "unused.nc", scheme))
    sim = Simulation(cfg)
    pa = sim.particles
    fl = np.flatnonzero(pa.tag == FLUID)
    wall = np.flatnonzero(pa.tag == DUMMY)
    if fl.size != d["fluid_x"].size or wall.size != d["boundary_x"].size:
        raise RuntimeError("particle counts differ between the codes")
    axes, vels = "xyz"[:PROBLEM.dim], "uvw"[:PROBLEM.dim]
    # fluid: any order (sphkit's pid k ↔ PySPH's fluid index k); walls: matched by position
    for a, (x, u) in enumerate(zip(axes, vels)):
        pa.pos[a, fl], pa.vel[a, fl] = d[f"fluid_{x}"], d[f"fluid_{u}"]
    pa.rho[fl] = d["fluid_rho"]
    key = lambda cols: np.lexsort([np.round(c / dx, 6) for c in cols])  # noqa: E731
    ks = key([pa.pos[a, wall] for a in range(PROBLEM.dim)])
    kp = key([d[f"boundary_{x}"] for x in axes])
    gap = max(np.abs(pa.pos[a, wall][ks] - d[f"boundary_{x}"][kp]).max() for a, x in enumerate(axes))
    if gap > 1e-9 * dx:
        raise RuntimeError(f"wall particles differ between the codes (by up to {gap:.3g} m)")
    pa.rho[wall[ks]] = d["boundary_rho"][kp]
    fluid_pid, wall_pid = pa.pid[fl].copy(), pa.pid[wall[ks]].copy()
    sim.evaluate()
    pa = sim.particles  # evaluate() reorders by cell
    at = np.empty(pa.n, dtype=np.int64)
    at[pa.pid] = np.arange(pa.n)
    fi, wi = at[fluid_pid], at[wall_pid]
    pairs = {f"a{x}": (pa.acc[a, fi], d[f"fluid_a{u}"]) for a, (x, u) in enumerate(zip(axes, vels))}
    pairs.update(drho_fluid=(pa.drho[fi], d["fluid_arho"]), drho_wall=(pa.drho[wi], d["boundary_arho"][kp]))
    return {"t": float(d["t"]), "scheme": scheme, **{
        k: float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)) for k, (a, b) in pairs.items()}}


# ----------------------------------------------------------------------------- report
def martin_moyce_Z(t: float) -> float:
    from sphkit.analysis.metrics import interp_reference
    from sphkit.analysis.references import martin_moyce_front

    ref = martin_moyce_front()
    return float(interp_reference(ref[:, 0], ref[:, 1], t * math.sqrt(2.0 * G / PROBLEM.L)))


def force_evaluations_per_second(r: dict) -> float:
    """particles × rate evaluations / wall seconds of the stepping loop."""
    return r["particles"] * r["rate_evaluations"] / r["wall_seconds"]


def summarise(runs: list[dict]) -> dict:
    med = lambda k: statistics.median(r[k] for r in runs)  # noqa: E731
    return {"wall_s": med("wall_seconds"), "process_s": med("process_seconds"), "steps": med("steps"),
            "evals": med("rate_evaluations"), "front": med("front"), "particles": runs[0]["particles"],
            "fluid": runs[0]["fluid_particles"], "t_end": runs[0]["t_end"],
            "fe_per_s": statistics.median(force_evaluations_per_second(r) for r in runs),
            "wall_runs": [round(r["wall_seconds"], 3) for r in runs],
            "fe_runs": [round(force_evaluations_per_second(r) / 1e6, 4) for r in runs],
            "front_runs": [round(r["front"], 4) for r in runs]}


def report(summ: dict, codes: list[str], args, threads: int, version: str, z_ref: float) -> dict:
    """Print the table of one thread count; returns the ratios and the verdict."""
    p = summ["pysph"]
    for c in codes[1:]:
        s = summ[c]
        s["ratio_wall"] = p["wall_s"] / s["wall_s"]
        s["ratio_per_step"] = (p["wall_s"] / p["steps"]) / (s["wall_s"] / s["steps"])
        s["ratio_per_particle_evaluation"] = ((p["wall_s"] / (p["evals"] * p["particles"]))
                                              / (s["wall_s"] / (s["evals"] * s["particles"])))
        s["ratio_fe_per_s"] = s["fe_per_s"] / p["fe_per_s"]
        s["front_minus_pysph"] = s["front"] - p["front"]
    L = PROBLEM.L
    T = args.t_end * math.sqrt(2.0 * G / L)

    def row(name, fmt):
        return (name, *(fmt(summ[c]) for c in codes))

    rows = [
        row("wall time, stepping [s] (median)", lambda d: f"{d['wall_s']:.2f}"),
        row("  runs", lambda d: str(d["wall_runs"])),
        row("wall time, whole process [s]", lambda d: f"{d['process_s']:.2f}"),
        row("particles (fluid)", lambda d: f"{d['particles']} ({d['fluid']})"),
        row("steps", lambda d: f"{d['steps']:.0f}"),
        row("rate evaluations", lambda d: f"{d['evals']:.0f}"),
        row("ms per step", lambda d: f"{1e3 * d['wall_s'] / d['steps']:.3f}"),
        row("M force-evaluations/s (median)", lambda d: f"{d['fe_per_s'] / 1e6:.3f}"),
        row("  runs", lambda d: str(d["fe_runs"])),
        row("t_end reached [s]", lambda d: f"{d['t_end']:.6g}"),
        row("front x at t_end [m] (median)", lambda d: f"{d['front']:.4f}"),
        row(f"front/L − Martin & Moyce's Z ({z_ref:.3f} at T = {T:.3f}, L = {L:g} m)",
            lambda d: f"{d['error_vs_mm']:+.4f}"),
        row("front − PySPH's [m]", lambda d: f"{d.get('front_minus_pysph', 0.0):+.4f}"),
        row("wall-time ratio PySPH / this", lambda d: f"{d.get('ratio_wall', 1.0):.2f}x"),
        row("per-step cost ratio", lambda d: f"{d.get('ratio_per_step', 1.0):.2f}x"),
        row("force-evaluations/s ratio this / PySPH", lambda d: f"{d.get('ratio_fe_per_s', 1.0):.2f}x"),
    ]
    heads = ["PySPH", "sphkit (PySPH's scheme)", "sphkit (defaults)"]
    widths = [max(len(r[k]) for r in rows) for k in range(len(heads) + 1)]
    widths[1:] = [max(w, len(h)) for w, h in zip(widths[1:], heads)]
    print(f"dam break {PROBLEM.dim}-D, dx = {args.dx:g} m, t_end = {args.t_end:g} s, {threads} thread(s), "
          f"cfl {args.cfl:g}, {args.repeats} alternated repeats; PySPH {version} (XSPH ε = {args.xsph:g})")
    print(f"{'':{widths[0]}}  " + "  ".join(f"{h:>{w}}" for h, w in zip(heads, widths[1:])))
    for r in rows:
        print(f"{r[0]:{widths[0]}}  " + "  ".join(f"{x:>{w}}" for x, w in zip(r[1:], widths[1:])))
    s = summ["sphkit_pysph"]
    if PROBLEM.dim == 2:
        met = s["ratio_wall"] >= 3.0 and abs(s["error_vs_mm"]) <= abs(p["error_vs_mm"]) + 1e-9
        print(f"target on PySPH's scheme (sphkit >= 3x faster, front no further from Martin & Moyce): "
              f"{'MET' if met else 'NOT MET'} ({s['ratio_wall']:.2f}x, front "
              f"{s['front_minus_pysph'] * 1e3:+.1f} mm vs PySPH's)")
    else:
        met = s["ratio_fe_per_s"] >= 3.0
        print(f"target on PySPH's scheme (sphkit >= 3x PySPH's force-evaluations/s): "
              f"{'MET' if met else 'NOT MET'} ({s['ratio_fe_per_s']:.2f}x; front "
              f"{s['front_minus_pysph'] * 1e3:+.2f} mm vs PySPH's = {s['front_minus_pysph'] / args.dx:+.2f} dx)")
    d = summ["sphkit_default"]
    print(f"sphkit defaults: {d['ratio_wall']:.2f}x wall, {d['ratio_fe_per_s']:.2f}x force-evaluations/s, "
          f"front {d['front_minus_pysph'] * 1e3:+.1f} mm vs PySPH's")
    return met


def main(argv=None) -> int:
    global PROBLEM
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2, help="2-D (default) or 3-D dam break")
    ap.add_argument("--dx", type=float, default=None,
                    help="particle spacing [m] (2-D: 0.02, 5 000 fluid particles; 3-D: 0.00625, "
                         "8 192 fluid + 29 388 wall particles)")
    ap.add_argument("--t-end", type=float, default=None,
                    help="physical end time [s] (2-D: 0.45 s, T = t√(2g/L) ≈ 2; 3-D: 0.1 s, T ≈ 1.4)")
    ap.add_argument("--threads", default=None,
                    help="thread count, or a comma-separated list (default 2 in 2-D, 1,2 in 3-D)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of each code, alternated")
    ap.add_argument("--cfl", type=float, default=0.25, help="CFL number of both codes")
    ap.add_argument("--xsph", type=float, default=0.0,
                    help="PySPH XSPH ε (0: off, as sphkit; the example's scheme uses 0.5)")
    ap.add_argument("--venv", type=Path, default=Path(DEFAULT_VENV), help="PySPH venv (default %(default)s)")
    ap.add_argument("--skip-install", action="store_true", help="use the PySPH already in --venv")
    ap.add_argument("--no-warmup", action="store_true", help="skip the untimed warm-up run of each code")
    ap.add_argument("--json", type=Path, help="write every run and the summary here")
    ap.add_argument("--parity-time", type=float, default=None,
                    help="also compare the rates themselves on PySPH's state at this time [s] "
                         "(0: skip; default 0.3 in 2-D, 0.05 in 3-D)")
    args = ap.parse_args(argv)
    PROBLEM = Problem(args.dim)
    args.dx = PROBLEM.dx if args.dx is None else args.dx
    args.t_end = PROBLEM.t_end if args.t_end is None else args.t_end
    args.parity_time = (0.3 if args.dim == 2 else 0.05) if args.parity_time is None else args.parity_time
    thread_counts = [int(x) for x in str(args.threads or PROBLEM.threads).split(",") if x.strip()]

    venv = args.venv.expanduser().resolve()
    if args.skip_install:
        version = pysph_version(venv)
        if not version:
            log(f"no importable PySPH in {venv} (drop --skip-install to install it)")
            return 2
    else:
        version = install_pysph(venv)

    load_before = os.getloadavg()
    work = Path(tempfile.mkdtemp(prefix="compare_pysph_"))
    common = dict(dx=args.dx, t_end=args.t_end, cfl=args.cfl)
    if not args.no_warmup:
        log("warm-up (untimed): PySPH code generation/compilation, numba cache")
        for threads in sorted(set(thread_counts)):
            run_pysph(venv, **{**common, "t_end": min(args.t_end, 0.005)}, threads=threads, xsph=args.xsph,
                      workdir=work)
        for scheme in SCHEMES:
            run_sphkit(**{**common, "t_end": min(args.t_end, 0.005)}, threads=thread_counts[0], workdir=work,
                       scheme=scheme)
    codes = ["pysph", *(f"sphkit_{k}" for k in SCHEMES)]
    jobs = [(c, n) for n in thread_counts for c in codes]
    runs = {n: {c: [] for c in codes} for n in thread_counts}
    for rep in range(args.repeats):
        k = rep % len(codes)
        # rotate who goes first at each thread count; reverse the thread counts every other repeat
        order = [(c, n) for n in (thread_counts if rep % 2 == 0 else thread_counts[::-1])
                 for c in codes[k:] + codes[:k]]
        assert sorted(order) == sorted(jobs)
        for code, threads in order:
            if code == "pysph":
                res = run_pysph(venv, **common, threads=threads, xsph=args.xsph, workdir=work)
            else:
                res = run_sphkit(**common, threads=threads, workdir=work, scheme=code.removeprefix("sphkit_"))
            res["load1"] = os.getloadavg()[0]
            runs[threads][code].append(res)
            log(f"repeat {rep + 1}/{args.repeats} {code:14s} {threads} thr: {res['wall_seconds']:.2f} s stepping "
                f"({res['process_seconds']:.2f} s process), {res['steps']} steps, "
                f"{force_evaluations_per_second(res) / 1e6:.3f} M fe/s, front {res['front']:.4f} m, "
                f"load {res['load1']:.2f}")
    load_after = os.getloadavg()

    z_ref = martin_moyce_Z(args.t_end)
    summary, met = {}, {}
    for threads in thread_counts:
        summ = {c: summarise(runs[threads][c]) for c in codes}
        for d in summ.values():
            d["error_vs_mm"] = d["front"] / PROBLEM.L - z_ref
        met[threads] = report(summ, codes, args, threads, version, z_ref)
        summary[threads] = summ
        print()
    parity = []
    if args.parity_time > 0:
        log(f"rates on PySPH's state at t = {args.parity_time:g} s")
        for scheme in SCHEMES:
            parity.append(rates_parity(venv, args.dx, args.parity_time, args.cfl, work, scheme))
        names = [f"a{x}" for x in "xyz"[:PROBLEM.dim]] + ["drho_fluid", "drho_wall"]
        for r in parity:
            print(f"rates on PySPH's state at t = {r['t']:g} s, sphkit scheme {r['scheme']!r}: "
                  "max |sphkit − PySPH| / max |PySPH|: " + ", ".join(f"{k} {r[k]:.1e}" for k in names))
    print(f"load average 1/5/15 min: before {'/'.join(f'{x:.2f}' for x in load_before)}, "
          f"after {'/'.join(f'{x:.2f}' for x in load_after)}; cpus {os.cpu_count()}")
    # the load before the runs: afterwards it includes this script's own threads
    busy = load_before[0] + max(thread_counts) > (os.cpu_count() or 1) + 0.5
    if busy:
        print("WARNING: other jobs kept the CPUs busy (load average + threads > cpus): with more "
              "runnable threads than cores every parallel region waits for descheduled threads, "
              "so timings are noisy and multi-threaded runs can be slower than one thread")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        one = len(thread_counts) == 1
        args.json.write_text(json.dumps({
            "date": time.strftime("%Y-%m-%d %H:%M:%S"), "machine": platform.uname()._asdict(),
            "cpus": os.cpu_count(), "args": {k: str(v) for k, v in vars(args).items()}, "dim": PROBLEM.dim,
            "pysph_version": version, "load_before": load_before, "load_after": load_after,
            "martin_moyce_Z": z_ref, "busy": busy, "rates_parity": parity,
            # one thread count: the 2-D layout (summary/runs per code); several: keyed by threads
            "target_met": met[thread_counts[0]] if one else met,
            "summary": summary[thread_counts[0]] if one else summary,
            "runs": runs[thread_counts[0]] if one else runs}, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
