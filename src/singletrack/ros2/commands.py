"""``singletrack ros2``: the car as a ROS 2 participant over Cyclone DDS (docs/ros2.md)."""

from __future__ import annotations

import argparse
import json
import logging
import sys

from ..argtypes import non_negative_float, positive_float


def _domain(text: str) -> int:
    from .config import Ros2Error, check_domain

    try:
        return check_domain(int(text), "--domain")
    except ValueError as exc:
        if isinstance(exc, Ros2Error):
            raise argparse.ArgumentTypeError(str(exc)) from None
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number (allowed 0 ... 232)") from None


def cmd_ros2(args) -> int:
    from .config import cyclone_config, domain_from_env

    cyclone_config(args.network_interface)  # a bad name is refused before the car is built
    if args.force and args.bag is None:
        sys.stderr.write("singletrack: error: --force: only with --bag DIR (it replaces a bag there)\n")
        return 2
    if args.bag is not None:
        from .bag import check_bag_dir

        check_bag_dir(args.bag, args.force)

    try:
        import cyclonedds  # noqa: F401
    except ImportError:
        sys.stderr.write('singletrack: error: singletrack ros2 needs Cyclone DDS: pip install "singletrack[ros2]"\n')
        return 2
    from .bridge import TOPICS, BridgeConfig, run_bridge

    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(levelname)s %(name)s: %(message)s")
    cfg = BridgeConfig(
        vehicle=args.vehicle or "bmw_e90_320i",
        variant=args.variant or "default",
        dt=args.dt or 0.001,
        rate_hz=args.rate,
        lockstep=args.lockstep,
        domain=domain_from_env() if args.domain is None else args.domain,
        interface=args.network_interface,
        duration=args.duration,
        bag=args.bag,
        bag_force=args.force,
    )
    mode = "lockstep (one step per command, /clock)" if cfg.lockstep else f"real time, outputs at {cfg.rate_hz:g} Hz"
    sys.stderr.write(
        f"singletrack ros2: domain {cfg.domain}, interface {cfg.interface}, {mode}; "
        f"publishing {', '.join(TOPICS[k] for k in ('odom', 'tf', 'imu', 'joint_states', 'outputs'))}"
        f"{', /clock' if cfg.lockstep else ''}; commands on {TOPICS['cockpit']}, {TOPICS['by_wire']}\n"
    )
    summary = run_bridge(cfg)
    if args.bag is not None:
        sys.stderr.write(f"singletrack ros2: recorded {args.bag}\n")
    if args.json:
        sys.stdout.write(json.dumps(summary) + "\n")
    else:
        sys.stderr.write(
            f"singletrack ros2: {summary['steps']} steps, {summary['commands']} commands, "
            f"{summary['bad']} dropped, {summary['stale_events']} safe stops"
            + (
                f"; lateness {late['p99_us']:.0f} us p99, {late['max_us']:.0f} us max"
                if (late := summary["lateness"])
                else ""
            )
            + "\n"
        )
    return 0


def register(subparsers) -> None:
    from ..argtypes import add_model_options

    p = subparsers.add_parser("ros2", help="ROS 2 topics over DDS (Cyclone DDS; see docs/ros2.md)")
    add_model_options(p)
    p.add_argument(
        "--rate", type=positive_float, default=100.0, metavar="HZ", help="real time: publish rate (default 100)"
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="one step per command message, outputs and /clock after each (bit-reproducible)",
    )
    p.add_argument("--domain", type=_domain, metavar="N", help="DDS domain 0 ... 232 (default: ROS_DOMAIN_ID, else 0)")
    p.add_argument(
        "--network-interface",
        default="lo",
        metavar="NAME",
        help="the only interface DDS uses (default lo: loopback only); a real one (eth0) or 'auto' "
        "opens the car to the network",
    )
    p.add_argument("--duration", type=non_negative_float, metavar="S", help="stop after S seconds of simulated time")
    p.add_argument("--json", action="store_true", help="print the end-of-run summary as one JSON line on stdout")
    p.add_argument(
        "--bag",
        metavar="DIR",
        help="record every topic published and every command taken as a rosbag2 (MCAP) in the new folder DIR",
    )
    p.add_argument("--force", action="store_true", help="with --bag: replace a bag already in DIR")
    p.set_defaults(func=cmd_ros2)
    sub = p.add_subparsers(dest="ros2_command", metavar="{bag-to-log}")
    b = sub.add_parser("bag-to-log", help="a bag's /singletrack/outputs as a run CSV (for singletrack cue)")
    b.add_argument("bag", metavar="BAG", help="the bag folder (singletrack ros2 --bag)")
    b.add_argument("--out", required=True, metavar="LOG.csv", help="the run CSV to write")
    b.set_defaults(func=cmd_bag_to_log)


def cmd_bag_to_log(args) -> int:
    from .bag import bag_to_log

    n = bag_to_log(args.bag, args.out)
    print(f"wrote {args.out} ({n} rows)")
    return 0
