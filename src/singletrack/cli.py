"""Command line: ``singletrack run | scenarios | vehicle`` and the commands of
the optional parts (validate, sweep, serve, cockpit, replay, fmu), each of
which registers itself from its own module.

Bad input ends with exit status 2 and one clear line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from .argtypes import add_model_options, positive_float  # noqa: F401  (re-exported)
from .errors import SingletrackError

#: Modules that add sub-commands: each has ``register(subparsers)``; a module
#: that is not there (an optional part not installed) is skipped.
COMMAND_MODULES = (
    "singletrack.validation.commands",
    "singletrack.batch_commands",
    "singletrack.realtime.commands",
    "singletrack.fmu.commands",
)


class UsageError(SingletrackError):
    """A command-line argument that cannot be used."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit status 2
        sys.stderr.write(f"singletrack: error: {message}\n")
        raise SystemExit(2)


def cmd_run(args) -> int:
    from .simulation import simulate_with_progress

    result = simulate_with_progress(
        args.scenario, vehicle=args.vehicle, variant=args.variant, dt=args.dt, progress=not args.quiet
    )
    out = Path(args.out)
    csv = result.to_csv_in(out)
    print(f"wrote {csv} ({len(result)} rows)")
    if args.plot:
        from .plots import plot_result

        for path in plot_result(result, out):
            print(f"wrote {path}")
    return 0


def cmd_scenarios(args) -> int:
    from .scenario import builtin_scenario_descriptions

    for name, desc in builtin_scenario_descriptions().items():
        print(f"{name:14s} {desc}")
    return 0


def cmd_vehicle(args) -> int:
    from .derived import format_derived
    from .params import load_vehicle

    print(format_derived(load_vehicle(args.vehicle)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="singletrack", description="Single-track car model for driving simulators")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"singletrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("run", help="run a scenario and write DIR/<name>.csv (and figures with --plot)")
    p.add_argument("scenario", help="built-in scenario name (see 'singletrack scenarios') or path")
    add_model_options(p)
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--plot", action="store_true", help="also write PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("vehicle", help="print a vehicle's derived quantities")
    p.add_argument("vehicle", nargs="?", default="bmw_e90_320i", help="built-in name or path")
    p.set_defaults(func=cmd_vehicle)

    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and (exc.name == name or name.startswith(exc.name + ".")):
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (SingletrackError, ValueError, OSError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        sys.stderr.write(f"singletrack: error: {message}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("singletrack: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
