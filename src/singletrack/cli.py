"""Command line: ``singletrack run | scenarios | scenario show | plot | vehicle`` and the commands of
the optional parts (validate, sweep, serve, cockpit, replay, fmu), each of
which registers itself from its own module.

Bad input ends with exit status 2 and one clear line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys
from pathlib import Path

from .argtypes import add_model_options, non_negative_float, positive_float, run_duration  # noqa: F401  (re-exported)
from .errors import SingletrackError
from .results import add_output_options

#: Modules that add sub-commands: each has ``register(subparsers)``; a module
#: that is not there (an optional part not installed) is skipped.
COMMAND_MODULES = (
    "singletrack.validation.commands",
    "singletrack.batch.commands",
    "singletrack.realtime.commands",
    "singletrack.fmu.commands",
    "singletrack.drive.commands",
    "singletrack.motion.commands",
    "singletrack.logs.commands",
    "singletrack.fit.commands",
    "singletrack.ros2.commands",
)


class UsageError(SingletrackError):
    """A command-line argument that cannot be used."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit status 2
        sys.stderr.write(f"singletrack: error: {message}\n")
        raise SystemExit(2)


def cmd_run(args) -> int:
    from .simulation import simulate_with_progress

    if args.fmt == "parquet":
        from .results import require_pyarrow

        require_pyarrow(Path(args.out))
    scenario = args.scenario
    if args.duration is not None:
        import dataclasses

        from .scenario import load_scenario

        scenario = dataclasses.replace(load_scenario(scenario), duration_s=args.duration)
    result = simulate_with_progress(
        scenario, vehicle=args.vehicle, variant=args.variant, dt=args.dt, progress=not args.quiet
    )
    out = Path(args.out)
    written = result.every(args.every) if args.every > 1 else result
    path = written.write_in(out, args.fmt, args.precision)
    step = f", one every {args.every} steps" if args.every > 1 else ""
    print(f"wrote {path} ({len(written)} rows{step})")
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


def cmd_scenario_show(args) -> int:
    from importlib import resources

    from .errors import ScenarioError
    from .scenario import builtin_scenario_names

    names = builtin_scenario_names()
    if args.name not in names:
        raise ScenarioError(f"scenario show {args.name!r}: not a built-in scenario (built in: {', '.join(names)})")
    text = (resources.files("singletrack") / "data" / "scenarios" / f"{args.name}.toml").read_text(encoding="utf-8")
    if args.rename:
        import json
        import re

        if not re.fullmatch(r"[A-Za-z0-9_.-]+", args.rename):
            raise ScenarioError(f"--name {args.rename!r}: use letters, digits, '_', '-' and '.' (it names the CSV)")
        text = re.sub(r"(?m)^name = .*$", lambda m: f"name = {json.dumps(args.rename)}", text, count=1)
    sys.stdout.write(text if text.endswith("\n") else text + "\n")
    return 0


def cmd_plot(args) -> int:
    from .plots import load_run, plot_result

    result = load_run(args.csv)
    other = load_run(args.compare) if args.compare else None
    if other is not None and other.name == result.name:  # two runs of one scenario: tell them apart
        other.name = f"{Path(args.compare).parent.name or '.'}/{other.name}"
    out = Path(args.out) if args.out else Path(args.csv).parent
    for path in plot_result(result, out, compare=other):
        print(f"wrote {path}")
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
    p.add_argument(
        "--duration",
        type=run_duration,
        metavar="S",
        help="run for S seconds instead of the scenario's duration_s",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_output_options(p, "the run table DIR/<name>.csv or .parquet")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scenario", help="built-in scenarios: 'scenario show NAME' prints one as a template")
    scen = p.add_subparsers(dest="scenario_command", required=True, parser_class=_Parser)
    q = scen.add_parser("show", help="print a built-in scenario's TOML file (redirect it to a file to edit it)")
    q.add_argument("name", help="built-in scenario name (see 'singletrack scenarios')")
    q.add_argument("--name", dest="rename", metavar="NEW", help="write NEW as the scenario's name (it names the CSV)")
    q.set_defaults(func=cmd_scenario_show)

    p = sub.add_parser("plot", help="draw the report's figures from a run CSV (or a server log)")
    p.add_argument("csv", help="CSV written by 'singletrack run' or 'cockpit', or a 'serve --log' CSV")
    p.add_argument("--compare", metavar="OTHER.csv", help="draw this run too, dashed, in the same figures")
    p.add_argument("--out", help="output folder (default: the CSV's folder)")
    p.set_defaults(func=cmd_plot)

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


def run() -> None:
    """The ``singletrack`` command: ``main``, then exit without the interpreter's last garbage collection.

    That collection walks every object numba and the model made (0.3 to 0.6 s of a short
    command's 1 to 1.5 s) to find cycles no one needs at exit; the command has closed its files
    by then. Frozen objects are still freed as the modules go; only their cycles are not searched.
    """
    status = main()
    gc.freeze()
    sys.exit(status)


if __name__ == "__main__":  # pragma: no cover
    run()
