"""``singletrack serve | cockpit | replay``."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from ..argtypes import add_address_option, non_negative_float


def _setup_logging(verbose: bool) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        stream=sys.stderr,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )


def cmd_serve(args) -> int:
    from ..motion.commands import check_cueing, motion_platform
    from .server import ServerConfig, serve

    check_cueing(args.cueing)
    motion = motion_platform(args.motion, args.platform)
    _setup_logging(args.verbose)
    cfg = ServerConfig(
        vehicle=args.vehicle,
        variant=args.variant or "default",
        dt=args.dt or 0.001,
        listen=args.listen,
        send=args.send,
        send_to_sender_too=args.send_to_sender_too,
        clock=args.clock,
        timeout_ms=args.timeout_ms,
        log=args.log,
        log_force=args.force,
        outsim=args.outsim,
        outgauge=args.outgauge,
        outsim_hz=args.outsim_hz,
        outgauge_hz=args.outgauge_hz,
        outsim_id=args.outsim_id,
        outgauge_id=args.outgauge_id,
        duration=args.duration,
        spin_us=args.spin_us,
        rt_priority=args.rt_priority,
        status=not args.quiet,
        motion=motion,
        cueing=args.cueing or "classical",
        cue_send=args.cue_send,
        stream_grace_s=args.stream_grace_ms * 1e-3,
    )
    summary = serve(cfg)
    if summary.get("log_error"):
        from .server import format_log_failure

        sys.stderr.write(f"singletrack: error: {format_log_failure(summary)}\n")
        return 1
    return 0


def cmd_cockpit(args) -> int:
    from .cockpit import cockpit_to_csv

    path = cockpit_to_csv(
        args.scenario,
        args.server,
        args.out,
        vehicle=args.vehicle,
        variant=args.variant,
        dt=args.dt,
        timeout_s=args.timeout_ms * 1e-3,
    )
    print(f"wrote {path}")
    return 0


def cmd_replay(args) -> int:
    from .replay import replay

    report = replay(args.file, vehicle=args.vehicle)
    out = Path(args.out)
    path = report.result.to_csv_in(out)
    torn = " (a torn last line was ignored)" if report.torn_tail else ""
    print(f"wrote {path} ({report.rows} rows){torn}")
    if report.code_changed:
        print(
            "note: this singletrack's model code differs from the code that wrote the log "
            "(another version or local edits)"
        )
    if report.identical:
        print(f"replay identical to the log: {report.rows} rows, every output bit for bit")
        return 0
    print(f"replay differs from the log in {report.mismatches} rows; first: {report.first_mismatch}")
    return 1


def register(subparsers) -> None:
    from ..argtypes import add_model_options, positive_float
    from ..motion.commands import add_live_motion_options

    p = subparsers.add_parser("serve", help="real-time cockpit server over UDP (see docs/protocol.md)")
    add_model_options(p)
    add_address_option(
        p,
        "--listen",
        "HOST:PORT to receive inputs on (default 127.0.0.1:5005; port 0 = any free port)",
        default=("127.0.0.1", 5005),
    )
    add_address_option(
        p,
        "--send",
        "HOST:PORT for the outputs (default: the session's owner; with --send the owner gets them only "
        "with --send-to-sender-too or when its init asks, as 'singletrack cockpit' does)",
    )
    p.add_argument(
        "--send-to-sender-too",
        action="store_true",
        help="with --send: the outputs also go back to the sender of the inputs (as 'singletrack drive' needs)",
    )
    p.add_argument(
        "--clock",
        choices=("internal", "external"),
        default="internal",
        help="internal: step at 1/dt in real time; external: one step per input datagram (lockstep)",
    )
    p.add_argument(
        "--timeout-ms",
        type=positive_float,
        default=100.0,
        metavar="N",
        help="internal clock: no valid input for this long starts the safe stop (default 100)",
    )
    p.add_argument(
        "--stream-grace-ms",
        type=positive_float,
        default=500.0,
        metavar="N",
        help="internal clock: outputs to the client stop this long after its last input or keepalive (default 500)",
    )
    p.add_argument(
        "--log", metavar="FILE", help="log every applied input and output row to FILE (.csv, or .parquet folder)"
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing --log file (or its Parquet parts)")
    add_address_option(p, "--outsim", "HOST:PORT to send Live for Speed OutSim motion datagrams to")
    add_address_option(p, "--outgauge", "HOST:PORT to send Live for Speed OutGauge dashboard datagrams to")
    p.add_argument(
        "--outsim-hz", type=positive_float, metavar="HZ", default=100.0, help="OutSim rate in sim time (default 100)"
    )
    p.add_argument(
        "--outgauge-hz", type=positive_float, metavar="HZ", default=20.0, help="OutGauge rate in sim time (default 20)"
    )
    p.add_argument("--outsim-id", type=int, metavar="N", help="append this OutSim ID (as LFS's 'OutSim ID' setting)")
    p.add_argument("--outgauge-id", type=int, metavar="N", help="append this OutGauge ID")
    p.add_argument(
        "--duration",
        type=non_negative_float,
        metavar="S",
        help="stop after S seconds of simulated time (steps x dt), not wall-clock time",
    )
    p.add_argument(
        "--spin-us",
        type=non_negative_float,
        metavar="US",
        help="internal clock: spin this long before each deadline instead of sleeping "
        "(default 300, or 0 with --rt-priority)",
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        metavar="N",
        help="internal clock: run the loop as SCHED_FIFO with this priority (1-99; Linux, root or "
        "CAP_SYS_NICE): far smaller lateness on a busy machine",
    )
    add_live_motion_options(
        p,
        "compute the motion cue each step and send it (docs/motion.md); "
        "without a file (or --platform): the built-in generic hexapod",
        "with --motion: the platform TOML file, geometry and the cue's tuning (docs/motion.md)",
    )
    add_address_option(p, "--cue-send", "HOST:PORT for the cue datagrams (default: where the outputs go)")
    p.add_argument("--quiet", action="store_true", help="no status lines")
    p.add_argument("--verbose", action="store_true", help="debug logging")
    p.set_defaults(func=cmd_serve)

    p = subparsers.add_parser("cockpit", help="play a scenario to a server and record DIR/<name>.csv")
    p.add_argument("scenario", help="built-in scenario name or path")
    add_address_option(p, "--server", "HOST:PORT (default 127.0.0.1:5005)", default=("127.0.0.1", 5005))
    add_model_options(p)
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument(
        "--timeout-ms", type=positive_float, default=500.0, help="resend a datagram after this long (default 500)"
    )
    p.set_defaults(func=cmd_cockpit)

    p = subparsers.add_parser("replay", help="re-run a server log offline and compare with the logged outputs")
    p.add_argument("file", help="log written by 'singletrack serve --log'")
    p.add_argument("--vehicle", help="vehicle file to use instead of the logged name/path")
    p.add_argument("--out", default="results", help="output folder for <name>.csv (default: results)")
    p.set_defaults(func=cmd_replay)
