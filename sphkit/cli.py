"""The ``sphkit`` command line: run, ablate, report, validate, plan, plugins, schema, plot, export, animate."""

from __future__ import annotations

import argparse
import json
import sys
import warnings


def _load(args):
    from sphkit.config import load_config

    return load_config(args.config, args.set or [])


def _add_resource_arg(p):
    p.add_argument("--ignore-resource-limits", action="store_true",
                   help="go on although the memory or disk estimate exceeds what this machine has")


def _add_config_args(p):
    p.add_argument("config", help="YAML config file")
    p.add_argument("--set", action="append", metavar="dotted.key=value",
                   help="override a config value (parsed as YAML), e.g. --set case.dx=0.01")


def cmd_run(args) -> int:
    from pathlib import Path

    from sphkit.engine import RunAborted, Simulation
    from sphkit.io.checkpoint import CheckpointError
    from sphkit.resources import ResourceError

    cfg = _load(args)
    if args.resume:
        if args.output and Path(args.output).resolve() != Path(args.resume).resolve():
            print(f"sphkit run: --resume {args.resume} appends to that file; --output {args.output} names another",
                  file=sys.stderr)
            return 2
        out = args.resume
    else:
        out = args.output or cfg.output.path
        if Path(out).exists() and not args.overwrite:
            print(f"sphkit run: {out} exists: pass --overwrite to replace it, --resume {out} to continue it from "
                  f"its checkpoint, or choose another output.path / --output", file=sys.stderr)
            return 2
    try:
        sim = Simulation(cfg, output_path=out, overwrite=args.overwrite, resume=bool(args.resume),
                         check_resources=not args.ignore_resource_limits)
    except CheckpointError as exc:
        print(f"sphkit run: cannot resume: {exc}", file=sys.stderr)
        return 2
    except ResourceError as exc:
        print(f"sphkit run: {exc}", file=sys.stderr)
        return 2
    if sim.estimate is not None:
        print(sim.estimate.describe(), file=sys.stderr)
    print(f"sphkit run: {cfg.name or args.config}: {sim.n_fluid} fluid + {sim.n_total - sim.n_fluid} "
          f"wall particles, t_end = {cfg.integrator.t_end:g} s, start-up {sim.startup_seconds:.2f} s"
          + (f"; resuming at t = {sim.t:.6g} s, step {sim.step_count}" if args.resume else ""),
          file=sys.stderr)
    try:
        summary = sim.run(progress=False if args.no_progress else None)
    except RunAborted as exc:
        print(f"sphkit run: STOPPED: {exc}", file=sys.stderr)
        return 3
    print(
        f"{'interrupted by ' + summary['interrupted'] if summary['interrupted'] else 'done'}: "
        f"{summary['steps']} steps to t = {summary['t_end']:.6g} s in {summary['wall_seconds']:.2f} s; "
        f"{summary['force_evaluations_per_second'] / 1e6:.2f} M particle force-evaluations/s; "
        f"{summary['frames']} frames, {summary['n_lost']} lost; output {summary['output']}"
        + (f"; ended by run.until: {summary['until']}" if summary.get("until") else ""),
        file=sys.stderr,
    )
    if args.json:
        print(json.dumps(summary))
    if summary["interrupted"]:
        import shlex
        import signal

        print(f"sphkit run: checkpoint {summary['checkpoint']}; continue with: sphkit run {shlex.quote(args.config)} "
              + "".join(f"--set {shlex.quote(s)} " for s in (args.set or [])) + f"--resume {shlex.quote(out)}",
              file=sys.stderr)
        return 128 + int(getattr(signal, summary["interrupted"]))
    return 0


def cmd_ablate(args) -> int:
    from sphkit.ablation import run_study
    from sphkit.config.variants import load_study
    from sphkit.executors import ExecutorError

    study = load_study(args.config, args.set or [])
    if args.validate_only:
        for v in study.variants:
            print(v.name)
        print(f"{args.config}: {len(study.variants)} variants, all valid", file=sys.stderr)
        return 0
    out = args.out or f"out/ablation/{study.name}"
    if args.metrics_only:
        from sphkit.ablation import recompute_metrics

        recompute_metrics(study, out)
        return 0
    try:
        records = run_study(study, out, executor=args.executor, workers=args.workers,
                            threads_per_worker=args.threads_per_worker, address=args.address,
                            retry_failed=args.retry_failed, progress=False if args.no_progress else None)
    except ExecutorError as exc:
        print(f"sphkit ablate: {exc}", file=sys.stderr)
        return 2
    bad = [f"{r['name']} ({r['state']})" for r in records if r.get("state") != "ok"]
    print(f"sphkit ablate: {len(records) - len(bad)} of {len(records)} variants ok"
          + (f"; not ok: {', '.join(bad)}" if bad else "")
          + f"; results: sphkit.open_ablation({out!r}), report: sphkit report {out}", file=sys.stderr)
    return 0


def cmd_report(args) -> int:
    from sphkit.analysis.report import write_report

    try:
        path = write_report(args.dir, out_dir=args.out, snapshot_field=args.field)
    except FileNotFoundError as exc:
        print(f"sphkit report: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


def _resources(cfg, args, cmd: str) -> bool:
    """Print the size and resource estimate of ``cfg``; False (after printing why) if the machine
    lacks them and --ignore-resource-limits was not given."""
    from sphkit.resources import ResourceError, check_resources, estimate_resources

    est = estimate_resources(cfg, getattr(args, "output", None))
    print(est.describe())
    if args.ignore_resource_limits:
        return True
    try:
        check_resources(est)
    except ResourceError as exc:
        print(f"sphkit {cmd}: {exc}", file=sys.stderr)
        return False
    return True


def cmd_validate(args) -> int:
    cfg = _load(args)
    print(f"{args.config}: valid ({', '.join(f'{s}={getattr(cfg, s).kind}' for s in _slots())})")
    return 0 if _resources(cfg, args, "validate") else 2


def cmd_plan(args) -> int:
    from sphkit.scheduler import build_plan

    cfg = _load(args)
    if not _resources(cfg, args, "plan"):  # before the scene is built
        return 2
    print(build_plan(cfg).describe())
    return 0


def cmd_plugins(args) -> int:
    from sphkit.registry import default_registry

    reg = default_registry()
    table = reg.as_table()
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    for slot, kinds in table.items():
        print(f"{slot}:")
        for kind, provider in kinds.items():
            print(f"  {kind:<24} {provider}")
    if reg.problems:
        print("not in use:")
        for p in reg.problems:
            print(f"  {p.describe()}")
    return 0


def cmd_schema(args) -> int:
    from sphkit.config import run_config_model

    print(json.dumps(run_config_model().model_json_schema(), indent=2))
    return 0


def cmd_plot(args) -> int:
    from sphkit.io.netcdf import open_run
    from sphkit.io.plotting import default_plot_path, pick_frame, render_frame

    size = None
    if args.size is not None:
        try:
            size = tuple(int(v) for v in args.size.lower().split("x"))
        except ValueError:
            size = ()
        if len(size) != 2 or min(size) < 16:
            print(f"sphkit plot: --size {args.size!r}: give WIDTHxHEIGHT in pixels, e.g. 1000x700",
                  file=sys.stderr)
            return 2
    if args.dpi <= 0:
        print(f"sphkit plot: --dpi {args.dpi}: must be > 0", file=sys.stderr)
        return 2
    try:
        with open_run(args.run) as ds:
            _, t = pick_frame(ds, args.time)
            out = args.out or default_plot_path(args.run, t, args.field)
            render_frame(ds, time=t, field=args.field, out=out, size=size or (1000, 700), dpi=args.dpi,
                         cmap=args.cmap)
    except (OSError, ValueError) as exc:
        print(f"sphkit plot: {args.run}: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


def _size_arg(cmd: str, text: str | None, default: tuple[int, int]):
    """``WxH`` in pixels, or None after printing what is allowed."""
    if text is None:
        return default
    try:
        size = tuple(int(v) for v in text.lower().split("x"))
    except ValueError:
        size = ()
    if len(size) != 2 or min(size) < 16:
        print(f"sphkit {cmd}: --size {text!r}: give WIDTHxHEIGHT in pixels (each at least 16), e.g. 800x560",
              file=sys.stderr)
        return None
    return size


def cmd_export(args) -> int:
    from sphkit.io.export import ExportError, export_run

    try:
        res = export_run(args.run, args.format, args.out, fields=args.fields, every=args.every,
                         time_range=args.time_range, overwrite=args.overwrite,
                         progress=False if args.no_progress else None)
    except ExportError as exc:
        print(f"sphkit export: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"sphkit export: cannot write the export: {exc}", file=sys.stderr)
        return 1
    print(f"sphkit export: {len(res.frames)} frames (t = {res.times[0]:g} s to {res.times[-1]:g} s), "
          f"point data: {', '.join(res.fields)}; open {res.path} in ParaView", file=sys.stderr)
    print(res.path)
    return 0


def cmd_animate(args) -> int:
    from sphkit.io.animate import animate_run
    from sphkit.io.export import ExportError

    size = _size_arg("animate", args.size, (800, 560))
    if size is None:
        return 2
    try:
        res = animate_run(args.run, args.field, args.out, fps=args.fps, every=args.every,
                          time_range=args.time_range, dpi=args.dpi, size=size, cmap=args.cmap,
                          vmin=args.vmin, vmax=args.vmax, overwrite=args.overwrite,
                          progress=False if args.no_progress else None)
    except ExportError as exc:
        print(f"sphkit animate: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"sphkit animate: cannot write the animation: {exc}", file=sys.stderr)
        return 1
    print(f"sphkit animate: {len(res.frames)} frames (t = {res.times[0]:g} s to {res.times[-1]:g} s), "
          f"{args.field} from {res.vmin:.4g} to {res.vmax:.4g}", file=sys.stderr)
    print(res.path)
    return 0


def _slots():
    from sphkit.config.model import SLOTS

    return list(SLOTS)


def build_parser() -> argparse.ArgumentParser:
    from sphkit import __version__

    parser = argparse.ArgumentParser(prog="sphkit", description=__doc__)
    parser.add_argument("--version", action="version", version=f"sphkit {__version__}")
    parser.add_argument("-p", dest="plugin_options", action="append", default=[], metavar="no:NAME",
                        help="block the plugin NAME (an entry-point name, as 'sphkit plugins' shows it, or a "
                        "built-in module); repeatable; also SPHKIT_BLOCK_PLUGINS=NAME,NAME. "
                        "SPHKIT_DISABLE_PLUGIN_AUTOLOAD=1 loads no entry-point plugin")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser(
        "run", help="run a config, writing a netCDF4 file",
        description="Run a config, writing frames to a netCDF4 file and a checkpoint beside it. Exit status: "
        "0 done; 2 bad input (config, existing output, checkpoint of another config, resources); 3 stopped by a "
        "guard (every frame so far kept); 130 / 143 interrupted by SIGINT / SIGTERM (checkpoint written: "
        "continue with --resume).")
    _add_config_args(p)
    p.add_argument("--output", "-o", help="output path (overrides output.path)")
    p.add_argument("--no-progress", action="store_true", help="log lines instead of a progress bar")
    p.add_argument("--json", action="store_true", help="print the run summary as JSON on stdout")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file (and its checkpoint)")
    _add_resource_arg(p)
    p.add_argument("--resume", metavar="RUN.nc",
                   help="continue RUN.nc from its checkpoint (RUN.nc.checkpoint.npz) and append to it; the config "
                   "must be the one it was written with (name, output.path, run.threads, run.progress may differ; "
                   "integrator.t_end may grow)")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser(
        "ablate", help="run every variant of a study (a config with a variants: block)",
        description="Expand and validate every variant of the study, then run those without a finished "
        "result in DIR (resume: a killed study loses only the runs in flight). Each variant writes "
        "DIR/runs/NAME.nc, its metrics and a record; 'sphkit report DIR' draws the comparison.")
    _add_config_args(p)
    p.add_argument("--executor", choices=("serial", "local", "dask"),
                   help="serial (this process), local (an embedded dask LocalCluster of processes) or dask "
                   "(an existing cluster at --address); default: the study's executor.kind, else local")
    p.add_argument("--address", metavar="tcp://HOST:PORT", help="scheduler address for --executor dask")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local: worker processes (default: cores / threads per worker, at most the variants)")
    p.add_argument("--threads-per-worker", type=int, metavar="K",
                   help="numba threads of each variant's run (default: 1 on a cluster, all cores serial); "
                   "local: workers × K must not exceed the cores")
    p.add_argument("--out", metavar="DIR", help="study directory (default: out/ablation/STUDY)")
    p.add_argument("--retry-failed", action="store_true", help="rerun variants that failed or blew up before")
    p.add_argument("--validate-only", action="store_true", help="expand and validate, print the variants, run nothing")
    p.add_argument("--metrics-only", action="store_true",
                   help="compute the finished variants' metrics again from their run files; run nothing")
    p.add_argument("--no-progress", action="store_true", help="a line per finished variant instead of a bar")
    p.set_defaults(func=cmd_ablate)
    p = sub.add_parser("report", help="write DIR/report.md with tables and plots of a study's results")
    p.add_argument("dir", metavar="DIR", help="study directory written by 'sphkit ablate'")
    p.add_argument("--out", metavar="OUTDIR", help="where report.md, figures/ and results.nc go (default: DIR)")
    p.add_argument("--field", default="speed", help="field of the side-by-side snapshots (default: speed)")
    p.set_defaults(func=cmd_report)
    p = sub.add_parser("validate", help="check a config without running it; print its size and resource estimate")
    _add_config_args(p)
    _add_resource_arg(p)
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("plan", help="print the size and resource estimate, the resolved components, scales and step plan")
    _add_config_args(p)
    _add_resource_arg(p)
    p.set_defaults(func=cmd_plan)
    p = sub.add_parser("plugins", help="list every slot, its kinds and their providers")
    p.add_argument("--json", action="store_true", help="print {slot: {kind: provider}}")
    p.set_defaults(func=cmd_plugins)
    p = sub.add_parser(
        "plot", help="draw one frame of a run file as a PNG",
        description="Draw the fluid particles of one frame of a run file coloured by a field, with the "
        "walls (cavity outlines as lines, other walls as grey particles) and inlet buffers (red); "
        "inactive and lost particles are left out. 2-D runs; a 3-D run is projected onto x-z.")
    p.add_argument("run", help="run file (netCDF4) written by 'sphkit run'")
    p.add_argument("--time", "-t", type=float, metavar="T",
                   help="time [s]; the frame nearest it is drawn (default: the last frame)")
    p.add_argument("--field", "-f", default="speed", metavar="F",
                   help="colour of the fluid: speed (|velocity|), pressure, density or any per-particle "
                   "variable of the file (default: speed)")
    p.add_argument("--out", "-o", metavar="FILE.png",
                   help="image to write (default: RUN_<time>ms_<field>.png next to the run file)")
    p.add_argument("--size", metavar="WxH", help="image size in pixels (default: 1000x700)")
    p.add_argument("--dpi", type=int, default=100, help="dots per inch of the image (default: 100)")
    p.add_argument("--cmap", default="viridis", help="matplotlib colour map of the field (default: viridis)")
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser(
        "export", help="write a run file as VTU frames + .pvd, or XDMF + HDF5, for ParaView",
        description="Write the frames of a run file for ParaView: --format vtu gives a .vtu per frame "
        "(in PATH_vtu/) and the collection PATH.pvd with the frames' times; --format xdmf gives one XDMF "
        "time series PATH.xdmf with its HDF5 file PATH.h5. Points are the particle positions (z = 0 in "
        "2-D); point data every per-particle variable of the run (velocity as a 3-vector), speed, id and "
        "active (0 for inactive and lost particles, which are kept, at the place they are). Nothing is "
        "written if an argument is wrong or an output file exists (unless --overwrite).")
    p.add_argument("run", metavar="RUN", help="run file (netCDF4) written by 'sphkit run'")
    p.add_argument("--format", default="vtu", metavar="vtu|xdmf", help="output format (default: vtu)")
    p.add_argument("--out", "-o", metavar="PATH",
                   help="the .pvd (vtu) or .xdmf (xdmf) to write, or a directory for it "
                   "(default: beside the run file, named after it)")
    p.add_argument("--fields", nargs="+", metavar="F",
                   help="point data to write (names or comma lists; default: all; an unknown name lists the run's)")
    p.add_argument("--every", type=int, default=1, metavar="N", help="write every N-th frame (default: 1)")
    p.add_argument("--time-range", nargs=2, type=float, metavar=("T0", "T1"),
                   help="only frames with T0 <= t <= T1 [s]")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an earlier export")
    p.add_argument("--no-progress", action="store_true", help="log lines instead of a progress bar")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser(
        "animate", help="draw a run file's frames as a GIF or MP4",
        description="Draw every frame (or every N-th) as 'sphkit plot' does, fluid coloured by a field "
        "on one colour scale for the whole animation (its range over all frames drawn), walls, inlet "
        "buffers and the time in the title, and write a GIF (no ffmpeg needed) or an MP4 (needs "
        "imageio-ffmpeg). 2-D runs; a 3-D run is projected onto x-z.")
    p.add_argument("run", metavar="RUN", help="run file (netCDF4) written by 'sphkit run'")
    p.add_argument("--field", "-f", default="speed", metavar="F",
                   help="colour of the fluid: speed, pressure, density or any per-particle variable (default: speed)")
    p.add_argument("--out", "-o", metavar="FILE.gif|FILE.mp4",
                   help="animation to write (default: RUN_<field>.gif next to the run file)")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second (default: 10)")
    p.add_argument("--every", type=int, default=1, metavar="N", help="draw every N-th frame (default: 1)")
    p.add_argument("--time-range", nargs=2, type=float, metavar=("T0", "T1"),
                   help="only frames with T0 <= t <= T1 [s]")
    p.add_argument("--size", metavar="WxH", help="frame size in pixels (default: 800x560)")
    p.add_argument("--dpi", type=int, default=100, help="dots per inch of the frames (default: 100)")
    p.add_argument("--cmap", default="viridis", help="matplotlib colour map (default: viridis)")
    p.add_argument("--vmin", type=float, help="bottom of the colour scale (default: the field's minimum)")
    p.add_argument("--vmax", type=float, help="top of the colour scale (default: the field's maximum)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing animation")
    p.add_argument("--no-progress", action="store_true", help="log lines instead of a progress bar")
    p.set_defaults(func=cmd_animate)
    p = sub.add_parser("schema", help="print the JSON schema of the config")
    p.set_defaults(func=cmd_schema)
    return parser


def _block_plugins(names) -> None:
    """Add ``names`` to SPHKIT_BLOCK_PLUGINS, which the plugin manager reads; through the
    environment the workers of an ablation study block them too."""
    import os

    from sphkit.plugins import BLOCK_ENV

    if names:
        old = [n for n in os.environ.get(BLOCK_ENV, "").split(",") if n]
        os.environ[BLOCK_ENV] = ",".join(dict.fromkeys(old + list(names)))


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """sphkit's own warnings as one 'sphkit: warning: ...' line, others as Python shows them."""
    from sphkit.plugins import PluginLoadWarning

    if issubclass(category, PluginLoadWarning):
        print(f"sphkit: warning: {message}", file=file or sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv=None) -> int:
    from sphkit.config import ConfigError

    parser = build_parser()
    args = parser.parse_args(argv)
    blocked = []
    for opt in args.plugin_options:
        if not opt.startswith("no:") or not opt[3:]:
            parser.error(f"-p {opt}: give no:NAME to block the plugin NAME (e.g. -p no:lucy)")
        blocked.append(opt[3:])
    _block_plugins(blocked)
    warnings.showwarning = _show_warning
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"sphkit: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
