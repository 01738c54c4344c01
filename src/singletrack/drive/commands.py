"""``singletrack drive``: the browser cockpit (docs/drive.md)."""

from __future__ import annotations

import logging
import signal
import subprocess
import sys
import threading

from ..argtypes import add_address_option, non_negative_float, port_number


def server_passthrough(args) -> list[str]:
    """The options of ``drive`` that the serve child takes as they are (OutSim, OutGauge, the cue)."""
    passthrough: list[str] = []
    for opt in ("outsim", "outgauge"):
        addr = getattr(args, opt)
        if addr is not None:
            passthrough += [f"--{opt}", f"{addr[0]}:{addr[1]}"]
    if args.motion is not None:
        passthrough += ["--motion", args.motion] if args.motion else ["--motion"]
    if args.platform is not None:
        passthrough += ["--platform", args.platform]
    if args.cueing is not None:
        passthrough += ["--cueing", args.cueing]
    if args.cue_send is not None:
        passthrough += ["--cue-send", f"{args.cue_send[0]}:{args.cue_send[1]}"]
    return passthrough


#: Opens the page in the user's browser in a child process whose output goes nowhere: a
#: browser launcher's own complaints (no display, no browser) are replaced by one line.
_OPEN_PAGE = "import sys, webbrowser; sys.exit(0 if webbrowser.open(sys.argv[1]) else 1)"


def open_browser(url: str, err=None) -> threading.Thread:
    """Open ``url`` in a browser without waiting for it; if that fails, say so in one line."""
    err = err if err is not None else sys.stderr

    def run() -> None:
        try:
            rc = subprocess.run(
                [sys.executable, "-c", _OPEN_PAGE, url],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                check=False,
            ).returncode
        except OSError:
            rc = -1
        if rc != 0:
            err.write(f"singletrack drive: could not open a browser; open {url} in one yourself\n")
            err.flush()

    t = threading.Thread(target=run, name="singletrack-drive-browser", daemon=True)
    t.start()
    return t


def cmd_drive(args) -> int:
    from ..motion.commands import check_cueing, motion_platform
    from .app import Drive, DriveConfig, check_log

    check_log(args.log, args.force)  # before anything starts
    check_cueing(args.cueing)
    motion_platform(args.motion, args.platform)

    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        stream=sys.stderr,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    passthrough = server_passthrough(args)
    cfg = DriveConfig(
        vehicle=args.vehicle,
        variant=args.variant or "default",
        track=args.track,
        host=args.host,
        port=args.port,
        log=args.log,
        log_force=args.force,
        send=args.send,
        server_args=passthrough,
        device_file=args.device_file,
        ghost=args.ghost,
    )
    pad_source = ffb = None
    if args.sdl:
        from .devices import SdlPads
        from .ffb import FfbSettings, ForceFeedback, open_backend

        pads = SdlPads()
        pad_source = pads.poll
        names = ", ".join(js.get_name() for js in pads.joysticks) or "none yet"
        print(f"singletrack drive: SDL controllers: {names}", flush=True)
        settings = FfbSettings(gain=args.ffb_gain, damping_nms_per_rad=args.ffb_damping, torque_limit_nm=args.ffb_limit)
        backend = open_backend(pads.sdl)
        print(f"singletrack drive: force feedback: {backend.name}", flush=True)
        ffb = ForceFeedback(backend, settings)
    print("singletrack drive: starting the realtime server (the first start compiles the model) ...", flush=True)
    drive = Drive(cfg, pad_source=pad_source, ffb=ffb)
    stop = threading.Event()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    drive.start()
    print(f"singletrack drive: open {drive.url}  (Ctrl-C to stop)", flush=True)
    if not args.no_browser:
        open_browser(drive.url)
    try:
        while not stop.wait(0.5):
            if drive.child is not None and drive.child.proc.poll() is not None:
                print("singletrack drive: the realtime server stopped", file=sys.stderr)
                break
    except KeyboardInterrupt:
        pass
    finally:
        drive.close()
    return 0


def register(subparsers) -> None:
    from ..argtypes import add_model_options
    from ..motion.commands import add_live_motion_options

    p = subparsers.add_parser("drive", help="drive the car in a browser: keyboard, gamepad or wheel (docs/drive.md)")
    add_model_options(p, dt=False)
    p.add_argument(
        "--track", default="handling_circuit", help="built-in track name or path to a track TOML (docs/tracks.md)"
    )
    p.add_argument(
        "--port", type=port_number, default=8765, help="HTTP port of the page (default 8765; 0 = any free port)"
    )
    p.add_argument(
        "--host", default="127.0.0.1", help="address to serve the page on (default 127.0.0.1: this machine only)"
    )
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--log", metavar="FILE", help="log the drive as 'singletrack serve --log' does (replayable)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --log file (or its Parquet parts)")
    p.add_argument(
        "--ghost",
        metavar="LOG",
        help="race the best lap of an earlier 'drive --log' file on the same track, drawn as a translucent car",
    )
    add_address_option(p, "--send", "also stream the output datagrams to HOST:PORT while driving")
    add_address_option(p, "--outsim", "stream OutSim motion datagrams to HOST:PORT")
    add_address_option(p, "--outgauge", "stream OutGauge datagrams to HOST:PORT")
    add_live_motion_options(
        p,
        "compute the motion cue live, as 'singletrack serve --motion' (docs/motion.md); "
        "without a file (or --platform): the built-in generic hexapod",
        "with --motion: the platform TOML file, geometry and the cue's tuning (passed to serve)",
    )
    add_address_option(p, "--cue-send", "HOST:PORT for the cue datagrams (default: --send)")
    p.add_argument(
        "--device-file",
        metavar="FILE",
        help="device calibrations and settings (default: devices.json in the user's config folder)",
    )
    p.add_argument(
        "--sdl",
        action="store_true",
        help="also read game controllers through SDL (PySDL2, the 'sdl' extra) and drive a wheel's force feedback",
    )
    p.add_argument(
        "--ffb-gain",
        type=non_negative_float,
        default=1.0,
        metavar="G",
        help="force feedback: gain on the model's steering torque (default 1)",
    )
    p.add_argument(
        "--ffb-damping",
        type=non_negative_float,
        default=0.05,
        metavar="NMS",
        help="force feedback: damping [N m s/rad] (default 0.05)",
    )
    p.add_argument(
        "--ffb-limit",
        type=non_negative_float,
        default=2.0,
        metavar="NM",
        help="force feedback: rim torque limit [N m] (default 2)",
    )
    p.add_argument("--verbose", action="store_true", help="debug logging")
    p.set_defaults(func=cmd_drive)
