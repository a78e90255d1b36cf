"""The ``sphkit`` command line: run, validate, plan, plugins, schema."""

from __future__ import annotations

import argparse
import json
import sys


def _load(args):
    from sphkit.config import load_config

    return load_config(args.config, args.set or [])


def _add_config_args(p):
    p.add_argument("config", help="YAML config file")
    p.add_argument("--set", action="append", metavar="dotted.key=value",
                   help="override a config value (parsed as YAML), e.g. --set case.dx=0.01")


def cmd_run(args) -> int:
    from sphkit.engine import RunAborted, Simulation

    cfg = _load(args)
    sim = Simulation(cfg, output_path=args.output)
    print(f"sphkit run: {cfg.name or args.config}: {sim.n_fluid} fluid + {sim.n_total - sim.n_fluid} "
          f"wall particles, t_end = {cfg.integrator.t_end:g} s, start-up {sim.startup_seconds:.2f} s",
          file=sys.stderr)
    try:
        summary = sim.run(progress=False if args.no_progress else None)
    except RunAborted as exc:
        print(f"sphkit run: STOPPED: {exc}", file=sys.stderr)
        return 3
    print(
        f"done: {summary['steps']} steps to t = {summary['t_end']:.6g} s in {summary['wall_seconds']:.2f} s; "
        f"{summary['force_evaluations_per_second'] / 1e6:.2f} M particle force-evaluations/s; "
        f"{summary['frames']} frames, {summary['n_lost']} lost; output {summary['output']}"
        + (f"; ended by run.until: {summary['until']}" if summary.get("until") else ""),
        file=sys.stderr,
    )
    if args.json:
        print(json.dumps(summary))
    return 0


def cmd_validate(args) -> int:
    cfg = _load(args)
    print(f"{args.config}: valid ({', '.join(f'{s}={getattr(cfg, s).kind}' for s in _slots())})")
    return 0


def cmd_plan(args) -> int:
    from sphkit.scheduler import build_plan

    print(build_plan(_load(args)).describe())
    return 0


def cmd_plugins(args) -> int:
    from sphkit.registry import default_registry

    table = default_registry().as_table()
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    for slot, kinds in table.items():
        print(f"{slot}:")
        for kind, provider in kinds.items():
            print(f"  {kind:<24} {provider}")
    return 0


def cmd_schema(args) -> int:
    from sphkit.config import run_config_model

    print(json.dumps(run_config_model().model_json_schema(), indent=2))
    return 0


def _slots():
    from sphkit.config.model import SLOTS

    return list(SLOTS)


def build_parser() -> argparse.ArgumentParser:
    from sphkit import __version__

    parser = argparse.ArgumentParser(prog="sphkit", description=__doc__)
    parser.add_argument("--version", action="version", version=f"sphkit {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run a config, writing a netCDF4 file")
    _add_config_args(p)
    p.add_argument("--output", "-o", help="output path (overrides output.path)")
    p.add_argument("--no-progress", action="store_true", help="log lines instead of a progress bar")
    p.add_argument("--json", action="store_true", help="print the run summary as JSON on stdout")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("validate", help="check a config without running it")
    _add_config_args(p)
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("plan", help="print the resolved components, scales and step plan")
    _add_config_args(p)
    p.set_defaults(func=cmd_plan)
    p = sub.add_parser("plugins", help="list every slot, its kinds and their providers")
    p.add_argument("--json", action="store_true", help="print {slot: {kind: provider}}")
    p.set_defaults(func=cmd_plugins)
    p = sub.add_parser("schema", help="print the JSON schema of the config")
    p.set_defaults(func=cmd_schema)
    return parser


def main(argv=None) -> int:
    from sphkit.config import ConfigError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"sphkit: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
