"""``singletrack fmu build`` and ``singletrack fmu inputs``: the FMU and a scenario's inputs for it."""

from __future__ import annotations

FMI3_CAVEAT = (
    "note: FMI 3.0 (pythonfmu3 0.3.4) is experimental: time_s reads 0 until the first step, "
    "and it is tested less than FMI 2.0. See docs/fmu.md."
)


def cmd_build(args) -> int:
    import sys

    from .build import build_fmu

    path = build_fmu(
        args.output,
        vehicle=args.vehicle,
        variant=args.variant or "default",
        dt=args.dt if args.dt is not None else 0.001,
        fmi=args.fmi,
    )
    dt = args.dt if args.dt is not None else 0.001
    print(
        f"wrote {path} (FMI {args.fmi}.0 co-simulation, model step {dt:g} s; "
        "the host needs a Python with singletrack installed)"
    )
    if args.fmi == 3:
        sys.stderr.write(FMI3_CAVEAT + "\n")
    return 0


def cmd_inputs(args) -> int:
    from .inputs import fmpy_inputs, fmu_start_values, write_inputs_csv

    signals = fmpy_inputs(args.scenario, vehicle=args.vehicle, dt=args.dt)
    path = write_inputs_csv(signals, args.output)
    stop = float(signals["time"][-1])
    print(f"wrote {path} ({len(signals)} rows, 0 ... {stop:g} s)")
    start = fmu_start_values(args.scenario)
    if start:
        print(
            "the scenario starts from [initial]: pass --start-values " + " ".join(f"{k} {v}" for k, v in start.items())
        )
    return 0


def register(subparsers) -> None:
    from singletrack.argtypes import add_model_options

    fmu = subparsers.add_parser("fmu", help="export the car as an FMI co-simulation FMU")
    sub = fmu.add_subparsers(dest="fmu_command", required=True, parser_class=type(fmu))

    p = sub.add_parser("build", help="write an FMI 2.0 (or 3.0) co-simulation FMU")
    add_model_options(p)
    p.add_argument(
        "--fmi",
        type=int,
        choices=(2, 3),
        default=2,
        help="FMI version: 2 = FMI 2.0 with pythonfmu (default), 3 = FMI 3.0 with pythonfmu3 (experimental)",
    )
    p.add_argument("-o", "--output", required=True, help="FMU file to write, e.g. singletrack.fmu")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("inputs", help="write a scenario's inputs as a CSV for 'fmpy simulate --input-file'")
    p.add_argument("scenario", help="built-in scenario name or path")
    p.add_argument("--vehicle", help="vehicle for steer_deg channels (default: the scenario's)")
    p.add_argument("--dt", type=float, help="the FMU's model step in seconds (default: the scenario's, else 0.001)")
    p.add_argument("-o", "--output", required=True, help="CSV file to write")
    p.set_defaults(func=cmd_inputs)
