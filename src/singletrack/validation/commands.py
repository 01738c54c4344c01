"""``singletrack validate [--vehicle V] [--variant thesis] [--out DIR] [--quick] [--log LOG...]``."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import SingletrackError


class ValidationInputError(SingletrackError):
    """A validate option that cannot be used."""


def cmd_validate(args) -> int:
    from ..model import model_name
    from ..params import load_vehicle, pack
    from ..simulation import RUN_LOOP, compile_notice
    from . import run_battery
    from .checks import ALL_CHECKS
    from .report import write_report

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValidationInputError(f"--out {args.out}: is a file, not a folder (the report is DIR/report.html)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValidationInputError(f"--out {args.out}: cannot create the folder ({exc.strerror})") from None
    vehicle = load_vehicle(args.vehicle)
    variant = args.variant or "default"
    only = tuple(x.strip() for x in args.only.split(",") if x.strip()) if args.only else None
    names = [fn.__name__.removeprefix("check_") for fn in ALL_CHECKS]
    for term in only or ():
        if not any(n.startswith(term) or term in n for n in names):
            raise ValidationInputError(f"--only {term!r}: no such check; the checks are {', '.join(names)}")
    try:  # the battery and a log replay both run simulate(), with the model of this variant
        model = model_name(pack(vehicle, variant)[0])
    except SingletrackError:  # the battery says what is wrong with it
        model = "wheels"
    compile_notice([RUN_LOOP.kernel_name(model)], sys.stderr)
    t0 = time.perf_counter()
    if args.log:
        return _validate_logs(args, vehicle, variant, out, t0)

    def progress(c, seconds):
        n_bad = sum(not m.passed for m in c.metrics if not m.advisory)
        status = "pass" if c.passed else f"FAIL ({n_bad} of {len(c.metrics)})"
        print(f"{c.title:70.70s} {status:14s} {seconds:5.1f} s", flush=True)

    checks = run_battery(vehicle, variant, quick=args.quick, only=only, progress=progress)
    if not checks:
        raise ValidationInputError(f"--only {args.only!r}: matches no check; the checks are {', '.join(names)}")
    header = {
        "vehicle": f"{vehicle.name} ({vehicle.path})",
        "variant": variant,
        "battery": "quick subset" if args.quick else "full",
        "step": "1 ms",
        "run time": f"{time.perf_counter() - t0:.1f} s",
    }
    md, ht = write_report(checks, out, header, figures=not args.no_figures)
    n_fail = sum(not c.passed for c in checks)
    print(f"wrote {md} and {ht}")
    print(f"{len(checks) - n_fail} of {len(checks)} checks pass" + ("" if n_fail == 0 else f", {n_fail} FAIL"))
    sys.stdout.flush()
    return 0 if n_fail == 0 else 1


def _validate_logs(args, vehicle, variant, out: Path, t0: float) -> int:
    """``validate --log LOG...``: each log's replay as a check (docs/fit.md#validate-log)."""
    from ..fit.replay import check_log_replay
    from .report import write_report

    if variant != "default":
        raise ValidationInputError(f"--variant {variant}: a log replays on the default variant only")
    checks = []
    for log in args.log:
        c = check_log_replay(Path(log), vehicle)
        status = "pass" if c.passed else "FAIL"
        print(f"{c.title:70.70s} {status}", flush=True)
        checks.append(c)
    header = {
        "vehicle": f"{vehicle.name} ({vehicle.path})",
        "logs": ", ".join(args.log),
        "run time": f"{time.perf_counter() - t0:.1f} s",
    }
    md, ht = write_report(checks, out, header, figures=not args.no_figures)
    n_fail = sum(not c.passed for c in checks)
    print(f"wrote {md} and {ht}")
    print(f"{len(checks) - n_fail} of {len(checks)} checks pass" + ("" if n_fail == 0 else f", {n_fail} FAIL"))
    return 0 if n_fail == 0 else 1


def register(subparsers) -> None:
    from ..argtypes import add_model_options

    p = subparsers.add_parser("validate", help="run the validation battery and write DIR/report.html and report.md")
    add_model_options(p, dt=False)
    p.add_argument("--out", default="validation", help="output folder (default: validation)")
    p.add_argument("--quick", action="store_true", help="the quick subset (fewer speeds, gears and steps)")
    p.add_argument(
        "--only",
        help="comma-separated names (or parts of names) of checks to run: steady_state, understeer_ramp, "
        "step_steer, coast_down, acceleration, braking, low_speed, lane_change, report_drives, step_size, "
        "tyre_forces, wheels, shifts, engine_restarts, relaxation, limit_balance, motion_filters, motion_tilt, "
        "motion_drives, motion_bare_filters, motion_limits, motion_mpc",
    )
    p.add_argument("--no-figures", action="store_true", help="write the tables without figures")
    p.add_argument(
        "--log",
        nargs="+",
        metavar="LOG",
        help="replay these measured logs (docs/reference/logs.md) on the vehicle instead of the battery",
    )
    p.set_defaults(func=cmd_validate)
