"""The web side of ``singletrack drive``: a page, its controls in, the server's outputs back.

Three processes-worth of work in two processes:

- a **realtime server** child process (``singletrack serve``, internal 1 kHz clock), so the
  loop never shares the GIL with the web server;
- this process: a standard-library HTTP server for the page (``static/``), one **UDP
  client** of that server written through ``realtime.protocol`` exactly like the reference
  cockpit (init datagram first, then input datagrams), and a forwarder thread that maps the
  page's newest raw snapshot to the 16 cockpit inputs (``devices.ControlMapper``) and sends
  them at ``FORWARD_HZ``.

Browser <-> Python: the page POSTs raw device snapshots to ``/api/controls`` at display
rate (and at once on every key change); the outputs come back as Server-Sent Events on
``/api/stream`` at up to ``PUSH_HZ``. Standard library only, no build step.

Doors (docs/drive.md, "The web server's doors"): every request must name this server in
``Host`` (loopback names or the ``--host`` given, with the port: a DNS-rebinding defence)
and, when the browser sends ``Origin``, come from the page's own origin; every POST and the
event stream carry the per-run token the served page embeds; POSTs are JSON of at most
``MAX_BODY`` bytes; no response may be framed. Connections: each must finish a request within
``REQUEST_TIMEOUT_S`` of its previous one (idle keep-alive and slowloris alike are closed), at
most ``MAX_CONNECTIONS`` are served at once (one thread each; beyond, a quick 503), at most
``MAX_STREAMS`` event streams, and a stream whose reader stalls is dropped after
``REQUEST_TIMEOUT_S``; frames are encoded once for all streams.

Safety: the forwarder sends nothing when the owner's newest snapshot is older than
``STALE_S`` or says the page is hidden or unfocused, or when the owner's stream closes;
the server's watchdog then releases the throttle, presses the clutch and brakes the car to
rest. One tab owns the car; any other gets an "already driven" view.

Lifetime: the server session belongs to this process, not to a page. With no page driving,
the forwarder sends keepalives, so the session and its outputs go on; should the server end
it anyway (it stalled past its session timeout, the machine slept), the silence of its
outputs for ``SESSION_LOST_S`` or a refusal makes the forwarder send a new init where the car
stood. A page may open, reload or come back at any time.
"""

from __future__ import annotations

import hmac
import io
import ipaddress
import json
import logging
import math
import os
import secrets
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SingletrackError
from ..motion.cue import head_position
from ..params import load_vehicle
from ..realtime import protocol as pr
from ..realtime.cockpit import Link
from ..signals import INPUT_NAMES, OUTPUT_NAMES, U, Y
from ..tracks import ConeCounter, Footprint, LapTimer, Track, load_track
from . import devices as dev
from .laps import LapBook, LapTrace

logger = logging.getLogger("singletrack.drive")

#: Controls older than this are no controls [s].
STALE_S = 0.2
#: Input datagrams per second while the page is in control (each one is applied at the next tick).
FORWARD_HZ = 250.0
#: Output frames pushed to each page per second at most.
PUSH_HZ = 100.0
#: No output from the server for this long, while this process keeps its session alive, means
#: the server ended the session (it stalled past its session timeout, the machine slept): a
#: new init starts one where the car stood [s]. Above the server's stream grace, below the
#: page's "no connection" notice.
SESSION_LOST_S = 2.0
#: Lap and cone bookkeeping rate in sim time [s].
TRACK_EVERY_S = 0.01
#: A POST body at most [bytes] (a snapshot of 8 full controllers is about 6 KiB).
MAX_BODY = 64 * 1024
#: A connection must complete each request within this of its previous one [s].
REQUEST_TIMEOUT_S = 5.0
#: Connections served at once (a thread each); more are answered 503 and closed.
MAX_CONNECTIONS = 32
#: Event streams open at once (each tab holds one).
MAX_STREAMS = 8
#: Tab ids at most this long [characters].
MAX_TAB_CHARS = 100
#: The header each POST carries the page's token in (the stream: ``token`` in its query).
TOKEN_HEADER = "X-Singletrack-Token"
TOKEN_PLACEHOLDER = b"__SINGLETRACK_TOKEN__"
#: On every response: no framing (clickjacking the car), nothing from elsewhere, no sniffing.
SECURITY_HEADERS = {
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": (
        "default-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'; object-src 'none'"
    ),
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cross-Origin-Resource-Policy": "same-origin",
    "Cross-Origin-Opener-Policy": "same-origin",
}
GET_PATHS = frozenset({"/", "/index.html", "/favicon.ico", "/api/config", "/api/stream", "/api/devices"})
POST_PATHS = frozenset({"/api/controls", "/api/release", "/api/calibrate", "/api/settings", "/api/pause"})
#: The key (``KeyboardEvent.code``) that pauses and resumes, sent with the page's controls.
PAUSE_KEY = "KeyP"
#: Body outline around the CoG beyond the axles [m] for cone hits (the E90's overhangs).
FRONT_OVERHANG_M = 0.85
REAR_OVERHANG_M = 0.95
BODY_WIDTH_MARGIN_M = 0.3

STATIC_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8", ".css": "text/css"}


class DriveError(SingletrackError, RuntimeError):
    """The drive cannot start (server child, port, track, vehicle)."""


@dataclass
class DriveConfig:
    vehicle: str | None = None
    variant: str = "default"
    track: str = "handling_circuit"
    host: str = "127.0.0.1"
    port: int = 8765
    log: str | None = None
    log_force: bool = False  # overwrite an existing --log
    send: tuple[str, int] | None = None
    server_args: list[str] = field(default_factory=list)  # more options passed through to serve
    server: tuple[str, int] | None = None  # use a running server instead of starting one (tests)
    device_file: str | None = None
    ghost: str | None = None  # a drive --log whose best lap is the ghost to beat
    server_start_s: float = 120.0
    request_timeout_s: float = REQUEST_TIMEOUT_S
    max_connections: int = MAX_CONNECTIONS
    max_streams: int = MAX_STREAMS


# ---------------------------------------------------------------------------- the server child


class ServerProcess:
    """``singletrack serve`` as a child process on a free loopback port."""

    def __init__(self, cfg: DriveConfig, out=None):
        self.out = out if out is not None else sys.stdout
        cmd = [sys.executable, "-m", "singletrack.cli", "serve", "--listen", "127.0.0.1:0", "--quiet"]
        if cfg.vehicle:
            cmd += ["--vehicle", cfg.vehicle]
        if cfg.variant and cfg.variant != "default":
            cmd += ["--variant", cfg.variant]
        if cfg.log:
            cmd += ["--log", cfg.log]
            if cfg.log_force:
                cmd += ["--force"]
        if cfg.send:
            cmd += ["--send", f"{cfg.send[0]}:{cfg.send[1]}", "--send-to-sender-too"]
        cmd += cfg.server_args
        self.cmd = cmd
        env = dict(os.environ)
        env["PYTHONUNBUFFERED"] = "1"
        self.proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=None,
            text=True,
            env=env,
            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
        )
        self.address = self._wait_listening(cfg.server_start_s)
        self._drain = threading.Thread(target=self._pump, name="singletrack-drive-server-out", daemon=True)
        self._drain.start()

    def _wait_listening(self, timeout_s: float) -> tuple[str, int]:
        deadline = time.monotonic() + timeout_s
        assert self.proc.stdout is not None
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                rc = self.proc.wait()
                self.proc.stdout.close()
                raise DriveError(f"the realtime server ended (exit status {rc}) before listening; its error is above")
            if "listening on " in line:
                where = line.split("listening on ", 1)[1].split(" ", 1)[0]
                return pr.parse_address(where)
        self.stop()
        raise DriveError(f"the realtime server did not start listening within {timeout_s:g} s")

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.out.write(line)
            self.out.flush()

    def stop(self, timeout_s: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        drain = getattr(self, "_drain", None)
        if drain is not None:
            drain.join(2.0)
        if self.proc.stdout is not None and (drain is None or not drain.is_alive()):
            self.proc.stdout.close()  # a reader still blocked in it (a grandchild holding the pipe) keeps it
        return int(self.proc.returncode)


def _die_with_parent() -> None:  # pragma: no cover (runs in the child)
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


# ---------------------------------------------------------------------------- the track


class TrackKeeper:
    """The car on the track, from its output rows: the surface under each axle (front axle at
    CoG + a along the heading, rear at CoG - b), the road height under each tyre (for the
    z_fr, z_fl, z_rr, z_rl inputs; each axle's tyres half its track either side), off the
    track (either axle's centre beyond the road's edge), laps with their validity, the best
    lap, the delta to it and its ghost, and the cones. Run at ``TRACK_EVERY_S`` of sim time,
    so a paused car (whose time holds) is not counted twice and a log gives the same laps as
    the drive did."""

    def __init__(
        self,
        track: Track,
        a_m: float,
        b_m: float,
        cones: ConeCounter | None = None,
        best=None,
        half_tracks_m: tuple[float, float] = (0.75, 0.75),
    ):
        self.track = track
        self.a_m = a_m
        self.b_m = b_m
        self.car = Footprint(a_m, b_m, half_tracks_m)
        self.heights_m = track.start_tyre_heights(self.car)  # under the fr, fl, rr, rl tyres
        self.cones = cones
        self.laps = LapBook(LapTimer(track), best=best)
        self.surface_front = self.surface_rear = "road"
        self.mu_front = self.mu_rear = 0.0  # 0: the vehicle file's friction
        self.off_track = False
        self._next_t = 0.0
        self._distance_prev = 0.0

    def update(self, y: np.ndarray) -> None:
        t = float(y[Y.TIME_S])
        dist = float(y[Y.DISTANCE_M])
        if dist < self._distance_prev - 1e-9:  # the reset button put the car back
            self.laps.reset()
            if self.cones is not None:
                self.cones.reset()
            self._next_t = t
        self._distance_prev = dist
        if t < self._next_t:
            return
        self._next_t = t + TRACK_EVERY_S
        x, yy = float(y[Y.X_M]), float(y[Y.Y_M])
        heading = math.radians(float(y[Y.HEADING_DEG]))
        (kind_f, mu_f, on_f), (kind_r, mu_r, on_r) = self.track.axle_ground(self.car, x, yy, heading)
        self.surface_front, self.mu_front = kind_f, mu_f
        self.surface_rear, self.mu_rear = kind_r, mu_r
        self.off_track = not (on_f and on_r)
        if self.track.elevation_m is not None:
            self.heights_m = self.track.tyre_heights(self.car, x, yy, heading)
        self.laps.update(t, x, yy, heading, float(y[Y.VX_MPS]), self.off_track)
        if self.cones is not None:
            self.cones.update(x, yy, heading)

    def restart(self) -> None:
        """A new server session: the laps begin again (the best one stays)."""
        self.heights_m = self.track.start_tyre_heights(self.car)
        self.laps.reset()
        if self.cones is not None:
            self.cones.reset()
        self._next_t = 0.0
        self._distance_prev = 0.0


def axle_distances(vehicle) -> tuple[float, float]:
    """(a, b): CoG to the front and to the rear axle [m]."""
    a = float(vehicle.get("body.cg_to_front_axle_m"))
    return a, float(vehicle.get("body.wheelbase_m")) - a


def load_ghost(path: str, track: Track, vehicle) -> LapTrace:
    """The best valid lap of a ``drive --log`` file on ``track`` (one-line DriveError else)."""
    from ..realtime.log import read_log

    try:
        log = read_log(path)
    except SingletrackError as exc:
        raise DriveError(f"--ghost {path}: {exc}") from None
    a, b = axle_distances(vehicle)
    best: LapTrace | None = None
    for segment in log.segments:  # each init starts the car, and its clock, again
        keeper = TrackKeeper(track, a, b, best=best)
        for row in segment.outputs:
            keeper.update(row)
        best = keeper.laps.best
    if best is None:
        what = "lap" if track.closed else "run"
        raise DriveError(
            f"--ghost {path}: no complete valid {what} of track {track.name!r} in its {log.n_rows} rows "
            "(a lap counts once the car crosses the start line again without leaving the road)"
        )
    return best


# ---------------------------------------------------------------------------- the session


class Session:
    """The car as this process sees it: the UDP link, the owner tab, the newest frame."""

    def __init__(self, cfg: DriveConfig, server: tuple[str, int], pad_source=None, ffb=None, ghost=None):
        self.cfg = cfg
        self.pad_source = pad_source  # () -> list[devices.Pad]: the SDL route's controllers
        self.ffb = ffb  # ffb.ForceFeedback or None
        self.vehicle = load_vehicle(cfg.vehicle)
        self.track = load_track(cfg.track)
        if ghost is None and cfg.ghost:
            ghost = load_ghost(cfg.ghost, self.track, self.vehicle)
        self.store = dev.DeviceStore(cfg.device_file)
        self.mapper = dev.ControlMapper(dev.VehicleLimits.from_vehicle(self.vehicle), self.store)
        a, b = axle_distances(self.vehicle)
        half_w = 0.5 * max(float(self.vehicle.get("body.track_front_m")), float(self.vehicle.get("body.track_rear_m")))
        self.cones = ConeCounter(
            self.track, a + FRONT_OVERHANG_M, b + REAR_OVERHANG_M, half_w + 0.5 * BODY_WIDTH_MARGIN_M
        )
        tf, tr = (float(self.vehicle.get(f"body.track_{axle}_m")) for axle in ("front", "rear"))
        self.keeper = TrackKeeper(self.track, a, b, self.cones, best=ghost, half_tracks_m=(0.5 * tf, 0.5 * tr))
        self.laps = self.keeper.laps.timer
        self.paused = False  # asked for by the P key or /api/pause; the forwarder holds the server
        self._pause_key = False  # the P key was down in the newest snapshot
        self.lock = threading.Lock()
        self.frame_ready = threading.Condition(self.lock)
        self.owner: str | None = None
        self.owner_streams = 0
        self.snapshot: dev.Snapshot | None = None
        self.snapshot_wall = -math.inf
        self.snapshot_seq = -1
        self.frame: np.ndarray | None = None
        self.frame_flags = 0
        self.frame_count = 0
        self.lost_frames = 0  # frames the server marked INPUT_LOST (its watchdog drove them)
        self.bad_count = 0
        self.applied = self.mapper.u.copy()
        self.forwarding = False
        self.datagrams_out = 0
        self._encoded: dict[bool, tuple[int, bytes]] = {}  # spectator? -> (frame n, SSE event)
        self._stop = threading.Event()
        self._wake = threading.Event()
        self.sessions = 1  # server sessions this process began (1 + the ones re-established)
        self.frame_wall = -math.inf  # monotonic time of the newest output datagram
        self._session_refused = False  # the server answered "no session" or "busy"
        self._init_wall = -math.inf  # when the last re-init was sent (unanswered: resent every SESSION_LOST_S)
        self._lost_logged = False  # this loss was logged (once, not once per init sent)
        self._reject_logged = False
        self.link = Link(server, timeout_s=0.5, retries=20)
        self._handshake()
        self._threads = [
            threading.Thread(target=self._receive_loop, name="singletrack-drive-rx", daemon=True),
            threading.Thread(target=self._forward_loop, name="singletrack-drive-tx", daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _handshake(self) -> None:
        start = {
            "x_m": self.track.start_x_m,
            "y_m": self.track.start_y_m,
            "heading_deg": math.degrees(self.track.start_heading_rad),
        }
        n = self.link.request(pr.encode_init(0, self.mapper.u, start), pr.KIND_INIT_ACK, 0)
        hdr = pr.decode_header(self.link.rx[:n])
        if hdr.flags & pr.FLAG_REJECTED:
            raise DriveError("the realtime server rejected the init datagram (see its log)")
        self.dt, digest, _code = pr.decode_init_ack(self.link.rx[:n])
        self.seq = 0
        self.frame_wall = time.monotonic()
        self.link.sock.settimeout(0.2)

    def _reinit(self, now: float) -> bool:
        """Start a new server session when the old one is gone (True: an init was sent).

        The car starts again where the last frame left it, at rest in neutral, with its pedals
        released and the brake held: whatever was driving it has been silent for seconds."""
        with self.lock:
            refused, self._session_refused = self._session_refused, False
            silent = now - self.frame_wall > SESSION_LOST_S
            frame = self.frame
        if not (refused or silent) or now - self._init_wall < SESSION_LOST_S:
            return False
        if not self._lost_logged:
            self._lost_logged = True
            why = "refused this process's datagrams" if refused else f"sent nothing for {SESSION_LOST_S:g} s"
            logger.warning("the realtime server %s: its session ended; starting a new one where the car stood", why)
        if frame is not None:
            pose = {
                "x_m": float(frame[Y.X_M]),
                "y_m": float(frame[Y.Y_M]),
                "heading_deg": math.remainder(float(frame[Y.HEADING_DEG]), 360.0),
            }
        else:
            pose = {
                "x_m": self.track.start_x_m,
                "y_m": self.track.start_y_m,
                "heading_deg": math.degrees(self.track.start_heading_rad),
            }
        u0 = self.mapper.u.copy()
        u0[U.THROTTLE_PEDAL] = 0.0
        u0[U.CLUTCH_PEDAL] = 1.0
        u0[U.BRAKE_PEDAL] = 1.0
        u0[U.HANDBRAKE] = 0.0
        u0[U.RESET_BUTTON] = 0.0
        u0[U.ROAD_FRICTION_FRONT] = self.keeper.mu_front
        u0[U.ROAD_FRICTION_REAR] = self.keeper.mu_rear
        self._init_wall = now
        try:
            self.link.sock.send(pr.encode_init(self.seq, u0, pose))
        except OSError:
            pass
        return True

    def _init_answered(self, flags: int) -> None:
        if flags & pr.FLAG_REJECTED:
            if not self._reject_logged:  # once per loss; the init is sent again every SESSION_LOST_S
                self._reject_logged = True
                logger.error("the realtime server rejected the new session's init datagram (see its log)")
            return
        with self.lock:
            self.sessions += 1
            self.keeper.restart()  # the new session's clock starts at 0 again
            self._init_wall = -math.inf
            self._session_refused = False  # refusals of the datagrams sent before the init
            self.frame_wall = time.monotonic()  # the outputs follow the next datagram
            self._lost_logged = self._reject_logged = False
        logger.info("a new session with the realtime server began (the car stands where it was)")

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        for t in self._threads:
            t.join(2.0)
        self.link.close()

    # ----------------------------------------------------------------- UDP
    def _receive_loop(self) -> None:
        rx = bytearray(pr.MAX_DATAGRAM)
        sock = self.link.sock
        while not self._stop.is_set():
            try:
                n = sock.recv_into(rx)
            except (TimeoutError, ConnectionRefusedError):
                continue
            except OSError:
                if self._stop.is_set():
                    return
                time.sleep(0.05)
                continue
            kind, _seq, flags, reason = pr.check_header(rx, n)
            if reason is not None:
                continue
            if kind == pr.KIND_REFUSED:
                with self.lock:
                    self._session_refused = True
                self._wake.set()
                continue
            if kind == pr.KIND_INIT_ACK:
                self._init_answered(flags)
                continue
            if kind != pr.KIND_OUTPUT:
                continue
            y = pr.output_values(rx).copy()
            count = pr.decode_header(rx).count
            self._track_bookkeeping(y)
            with self.frame_ready:
                self.frame_wall = time.monotonic()
                self.frame = y
                self.frame_flags = flags
                self.bad_count = count
                self.frame_count += 1
                if flags & pr.FLAG_INPUT_LOST:
                    self.lost_frames += 1
                self.frame_ready.notify_all()
            self.mapper.speed_mps = math.hypot(float(y[Y.VX_MPS]), float(y[Y.VY_MPS]))
            self.mapper.engaged_gear = int(y[Y.GEAR])

    def _track_bookkeeping(self, y: np.ndarray) -> None:
        with self.lock:
            self.keeper.update(y)

    def _forward_loop(self) -> None:
        period = 1.0 / FORWARD_HZ
        sock = self.link.sock
        last_keepalive = -math.inf
        while not self._stop.is_set():
            self._wake.wait(period)
            self._wake.clear()
            now = time.monotonic()
            extra = self._poll_pads()
            with self.lock:
                snap = self.snapshot
                paused = self.paused
                fresh = (
                    snap is not None
                    and snap.active
                    and self.owner is not None
                    and self.owner_streams > 0
                    and now - self.snapshot_wall <= STALE_S
                )
                held_u = None
                if paused:
                    held_u = self.applied.copy()
                    if not fresh:  # resumed without a page, the car's pedals are let go and braked
                        held_u[U.THROTTLE_PEDAL] = 0.0
                        held_u[U.CLUTCH_PEDAL] = 1.0
                        held_u[U.BRAKE_PEDAL] = 1.0
                        held_u[U.HANDBRAKE] = 0.0
                    fresh = False
                elif fresh and snap is not None:
                    if extra:
                        snap = dev.Snapshot(snap.seq, snap.active, snap.keys, snap.pads + extra, snap.os_name)
                    u = self.mapper.map(snap, now)
                    self.applied[:] = u
                    self.applied[U.ROAD_FRICTION_FRONT] = self.keeper.mu_front
                    self.applied[U.ROAD_FRICTION_REAR] = self.keeper.mu_rear
                    zs = self.keeper.heights_m
                    self.applied[U.Z_FR], self.applied[U.Z_FL], self.applied[U.Z_RR], self.applied[U.Z_RL] = zs
                elif self.forwarding:
                    self.mapper.released()
                self.forwarding = fresh
            self._feedback(fresh, now)
            if self._reinit(now):
                last_keepalive = -math.inf  # the new session's outputs begin with the next datagram
                continue
            if held_u is not None:  # the server holds the car and its time while these keep coming
                try:
                    sock.send(pr.encode_input(self.seq, held_u, pr.FLAG_HOLD))
                except OSError:
                    pass
                continue
            if not fresh:  # the server's watchdog brings the car to rest; keep its outputs coming
                if now - last_keepalive >= pr.KEEPALIVE_EVERY_S:
                    last_keepalive = now
                    try:
                        sock.send(pr.encode_keepalive(self.seq))
                    except OSError:
                        pass
                continue
            self.seq = (self.seq + 1) & 0xFFFFFFFF
            try:
                sock.send(pr.encode_input(self.seq, self.applied))
                self.datagrams_out += 1
            except OSError:
                pass

    def _poll_pads(self) -> list:
        if self.pad_source is None:
            return []
        try:
            return self.pad_source()
        except Exception as exc:  # a device unplugged mid-poll must not end the drive
            logger.warning("SDL controllers: %s", exc)
            return []

    def _feedback(self, fresh: bool, now: float) -> None:
        if self.ffb is None:
            return
        if not fresh or self.frame is None:
            if self.ffb.level != 0:
                self.ffb.release()
            return
        lock = self.mapper.limits.max_road_wheel_angle_deg * self.mapper.limits.steering_ratio
        angle = math.radians(float(self.applied[U.STEERING_WHEEL]) * lock)
        self.ffb.update(float(self.frame[Y.STEERING_TORQUE_NM]), angle, now)

    # ----------------------------------------------------------------- tabs
    def claim(self, tab: str) -> bool:
        """Open a stream for tab; True if it owns the car."""
        with self.lock:
            if self.owner is None:
                self.owner = tab
                self.owner_streams = 0
                self.snapshot = None
                self.snapshot_seq = -1
            if self.owner == tab:
                self.owner_streams += 1
                return True
            return False

    def unclaim(self, tab: str) -> None:
        with self.lock:
            if self.owner == tab:
                self.owner_streams -= 1
                if self.owner_streams <= 0:
                    self.owner = None
                    self.snapshot = None
                    logger.info("the driving tab closed its stream: the car is brought to rest")
        self._wake.set()

    def controls(self, tab: str, data: Any) -> bool:
        snap = dev.parse_snapshot(data)
        with self.lock:
            if self.owner != tab:
                return False
            if snap.seq <= self.snapshot_seq and self.snapshot is not None:
                return True  # an older snapshot overtaken by a newer one
            self.snapshot_seq = snap.seq
            self.snapshot = snap
            self.snapshot_wall = time.monotonic()
            down = PAUSE_KEY in snap.keys
            if down and not self._pause_key:
                self._set_paused(not self.paused)
            self._pause_key = down
        self._wake.set()
        return True

    def _set_paused(self, paused: bool) -> None:
        """Pause or resume (under the lock): the forwarder sends FLAG_HOLD inputs while paused."""
        if paused != self.paused:
            self.paused = paused
            logger.info("paused: the car and its time hold" if paused else "resumed")

    def pause(self, tab: str, paused: bool) -> bool:
        """The owner tab pauses or resumes (False: another tab drives)."""
        with self.lock:
            if self.owner != tab:
                return False
            self._set_paused(paused)
        self._wake.set()
        return True

    def release(self, tab: str) -> None:
        with self.lock:
            if self.owner == tab and self.snapshot is not None:
                self.snapshot = dev.Snapshot(self.snapshot.seq, False, frozenset(), [])
        self._wake.set()

    # ----------------------------------------------------------------- for the page
    def config(self) -> dict[str, Any]:
        v = self.vehicle
        return {
            "outputs": list(OUTPUT_NAMES),
            "inputs": list(INPUT_NAMES),
            "track": self.track.to_dict(),
            "vehicle": {
                "name": v.name,
                "wheelbase_m": float(v.get("body.wheelbase_m")),
                "cg_to_front_axle_m": float(v.get("body.cg_to_front_axle_m")),
                "track_front_m": float(v.get("body.track_front_m")),
                "track_rear_m": float(v.get("body.track_rear_m")),
                "front_overhang_m": FRONT_OVERHANG_M,
                "rear_overhang_m": REAR_OVERHANG_M,
                "idle_speed_rpm": float(v.get("engine.idle_speed_rpm")),
                "max_speed_rpm": float(v.get("engine.max_speed_rpm")),
                "max_road_wheel_angle_deg": float(v.get("steering.max_road_wheel_angle_deg")),
                "wheel_radius_m": float(v.get("wheels.dynamic_radius_m")),
                "head_position_m": list(head_position(v)),
                "cg_height_m": float(v.get("body.cg_height_m")),
                "steering_ratio": float(v.get("steering.steering_ratio")),
            },
            "variant": self.cfg.variant,
            "dt_s": self.dt,
            "stale_s": STALE_S,
            "keys": dev.KEYBOARD_KEYS,
            "pause_key": PAUSE_KEY,
            "profiles": {k: p.description for k, p in dev.PROFILES.items()},
        }

    def frame_event(self, spectator: bool) -> tuple[int, bytes | None]:
        """The newest frame as one SSE event, encoded once for every stream that sends it."""
        with self.lock:
            n = self.frame_count
            hit = self._encoded.get(spectator)
        if hit is not None and hit[0] == n:
            return hit
        msg = self.frame_message()
        if msg is None:
            return n, None
        if spectator:
            msg["spectator"] = True
        event = b"data: " + json.dumps(msg, separators=(",", ":")).encode() + b"\n\n"
        with self.lock:
            self._encoded[spectator] = (n, event)
        return n, event

    def frame_message(self) -> dict[str, Any] | None:
        with self.lock:
            if self.frame is None:
                return None
            y = self.frame.tolist()
            msg = {
                "y": y,
                "u": self.applied.tolist(),
                "flags": self.frame_flags,
                "input_lost": bool(self.frame_flags & pr.FLAG_INPUT_LOST),
                "controlled": self.forwarding,
                "bad": self.bad_count,
                "n": self.frame_count,
                "devices": self.mapper.devices,
            }
            k = self.keeper
            book = k.laps
            t = y[Y.TIME_S]
            ghost = book.ghost(t)
            msg["laps"] = list(book.timer.laps)
            msg["laps_valid"] = list(book.laps_valid)
            msg["lap_s"] = book.timer.current_s(t)
            msg["lap_done"] = book.timer.finished
            msg["lap_valid"] = book.valid
            msg["best_lap_s"] = None if book.best is None else book.best.lap_s
            msg["delta_s"] = book.delta_s()
            msg["ghost"] = None if ghost is None else list(ghost)
            msg["off_track"] = k.off_track
            msg["surface_front"] = k.surface_front
            msg["surface_rear"] = k.surface_rear
            msg["paused"] = self.paused
            msg["held"] = bool(self.frame_flags & pr.FLAG_HELD)
            msg["cones_hit"] = sorted(self.cones.hit)
        return msg


# ---------------------------------------------------------------------------- HTTP


#: The one folder under static/ whose files are served too (three.js, vendored).
STATIC_FOLDERS = frozenset({"vendor"})


def _static(name: str) -> bytes | None:
    """A file of static/ or of one of ``STATIC_FOLDERS``; no other path, no dot-file."""
    folder, sep, leaf = name.rpartition("/")
    if sep and folder not in STATIC_FOLDERS:
        return None
    if not leaf or "\\" in leaf or leaf.startswith("."):
        return None
    ref = resources.files("singletrack.drive") / "static"
    if folder:
        ref = ref / folder
    ref = ref / leaf
    try:
        return ref.read_bytes()
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
        return None


class _DeadlineReader(io.RawIOBase):
    """A connection's reads, cut off at its handler's deadline: a request trickled in a byte
    at a time (slowloris) ends like an idle one, not only a request that stops."""

    def __init__(self, sock: socket.socket, handler: Handler):
        self._sock = sock
        self._handler = handler

    def readable(self) -> bool:
        return True

    def readinto(self, b) -> int:
        left = self._handler.deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError("the request was not complete in time")
        self._sock.settimeout(left)
        try:
            return self._sock.recv_into(b)
        finally:
            self._sock.settimeout(self._handler.timeout)


class Handler(BaseHTTPRequestHandler):
    server_version = "singletrack-drive"
    protocol_version = "HTTP/1.1"
    session: Session  # set on the subclass made by make_http_server
    server: DriveHTTPServer
    deadline = math.inf

    def setup(self) -> None:
        super().setup()  # the socket's timeout: the class's, set by make_http_server
        self.rfile.close()
        self.rfile = io.BufferedReader(_DeadlineReader(self.connection, self))

    def handle_one_request(self) -> None:
        self.deadline = time.monotonic() + self.server.request_timeout_s
        super().handle_one_request()

    def log_message(self, format, *args):  # noqa: A002  (the base class's name)
        logger.debug("%s " + format, self.address_string(), *args)

    def end_headers(self) -> None:
        for k, v in SECURITY_HEADERS.items():
            self.send_header(k, v)
        super().end_headers()

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """http.server's own refusals (bad request line, unknown method) as short JSON too."""
        self.log_error("code %d, message %s", code, message)
        if not str(getattr(self, "request_version", "")).startswith("HTTP/1."):
            self.request_version = self.protocol_version  # a status line even to a garbled request
        self._error(code, message or self.responses.get(code, ("error",))[0])

    def _send(self, code: int, body: bytes, ctype: str = "application/json", extra: dict | None = None) -> None:
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        if code >= 400:  # a refused request's body may be unread: the connection cannot go on
            self.close_connection = True
            self.send_header("Connection", "close")
        self.end_headers()
        if self.command != "HEAD" and code not in (204, 304):
            self.wfile.write(body)

    def _json(self, code: int, obj: Any) -> None:
        self._send(code, json.dumps(obj).encode("utf-8"))

    def _error(self, code: int, text: str, extra: dict | None = None) -> None:
        self._send(code, json.dumps({"error": text}).encode("utf-8"), extra=extra)

    # ----------------------------------------------------------------- the doors
    def _door(self, path: str) -> bool:
        """Host and Origin name this server (else 403): a page elsewhere, or a DNS name
        rebound to 127.0.0.1, gets nothing."""
        hosts = self.headers.get_all("Host") or []
        host = hosts[0] if len(hosts) == 1 else None
        if host is None or not self.server.host_allowed(host):
            self._error(403, f"Host {host!r}: this server answers only to {self.server.host_names()}")
            return False
        origin = self.headers.get("Origin")
        if origin is not None and origin.lower() != f"http://{host.lower()}":
            self._error(403, f"Origin {origin[:80]!r}: only the page's own origin http://{host} may ask")
            return False
        site = self.headers.get("Sec-Fetch-Site")
        if path.startswith("/api/") and site not in (None, "same-origin", "none"):
            self._error(403, f"Sec-Fetch-Site {site[:20]!r}: the API answers only the page itself")
            return False
        return True

    def _token_ok(self, token: str | None) -> bool:
        if not token:
            return False
        return hmac.compare_digest(token.encode("utf-8", "replace"), self.server.token.encode())

    def _body(self) -> Any:
        """The POST's JSON object; refused (answered, returns None) unless it is one of at most MAX_BODY bytes."""
        ctype = (self.headers.get("Content-Type") or "").split(";", 1)[0].strip().lower()
        if ctype != "application/json":
            return self._error(415, f"Content-Type {ctype or 'missing'!r}: must be application/json")
        if self.headers.get("Transfer-Encoding"):
            return self._error(411, "Transfer-Encoding is not supported: send a Content-Length")
        length = self.headers.get("Content-Length")
        if length is None:
            return self._error(411, "Content-Length missing")
        try:
            n = int(length)
        except ValueError:
            n = -1
        if n < 0:
            return self._error(400, f"Content-Length {length[:20]!r}: must be a whole number of bytes")
        if n > MAX_BODY:
            return self._error(413, f"request body of {n} bytes: at most {MAX_BODY}")
        raw = self.rfile.read(n)
        try:
            data = json.loads(raw or b"{}")
        except ValueError as exc:
            return self._error(400, f"request body is not JSON ({exc})")
        if not isinstance(data, dict):
            return self._error(400, "request body must be a JSON object")
        return data

    # ----------------------------------------------------------------- GET
    def do_GET(self):  # noqa: N802 (http.server's name)
        path, _, query = self.path.partition("?")
        if not self._door(path):
            return None
        if path in ("/", "/index.html"):
            path = "/static/index.html"
        if path.startswith("/static/"):
            data = _static(path[len("/static/") :])
            if data is None:
                return self._error(404, f"no such file: {path[:80]}")
            if path == "/static/index.html":
                data = data.replace(TOKEN_PLACEHOLDER, self.server.token.encode())
            ctype = STATIC_TYPES.get(os.path.splitext(path)[1], "application/octet-stream")
            return self._send(200, data, ctype)
        if path not in GET_PATHS:
            return self._error(404, f"no such page: {path[:80]}")
        if path == "/favicon.ico":
            return self._send(204, b"")
        if path == "/api/config":
            return self._json(200, self.session.config())
        if path == "/api/stream":
            return self._stream(_query(query))
        st = self.session.store  # /api/devices: what is stored, never where
        return self._json(
            200,
            {
                "calibrations": {k: c.to_dict() for k, c in st.calibrations.items()},
                "settings": {k: s.__dict__ for k, s in st.settings.items()},
            },
        )

    # ----------------------------------------------------------------- POST
    def do_POST(self):  # noqa: N802
        path = self.path.partition("?")[0]
        if not self._door(path):
            return None
        if path not in POST_PATHS:
            return self._error(404, f"no such endpoint: {path[:80]}")
        if not self._token_ok(self.headers.get(TOKEN_HEADER)):
            return self._error(403, f"the {TOKEN_HEADER} header is missing or wrong: reload the page")
        data = self._body()
        if data is None:
            return None
        s = self.session
        try:
            tab = _tab(data.get("tab", ""))
            if path == "/api/controls":
                if not s.controls(tab, data):
                    return self._error(409, "already driven from another tab")
                return self._send(204, b"")
            if path == "/api/release":
                s.release(tab)
                return self._send(204, b"")
            if path == "/api/pause":
                paused = data.get("paused")
                if not isinstance(paused, bool):
                    raise dev.DeviceError(f"pause: 'paused' = {paused!r}: must be true or false")
                if not s.pause(tab, paused):
                    return self._error(409, "already driven from another tab")
                return self._json(200, {"paused": paused})
            if path == "/api/calibrate":
                device_id = dev.check_device_id(data.get("id"))
                samples = data.get("samples") or {}
                if not isinstance(samples, dict):
                    raise dev.DeviceError("calibrate: 'samples' must be an object of axis vectors")
                cal = dev.calibrate(samples)
                s.store.set_calibration(device_id, cal)
                return self._json(200, {"id": device_id, "calibration": cal.to_dict()})
            device_id = dev.check_device_id(data.get("id"))  # /api/settings
            if data.get("forget"):
                s.store.forget(device_id)
                return self._json(200, {"id": device_id, "forgotten": True})
            raw = data.get("settings") or {}
            if not isinstance(raw, dict):
                raise dev.DeviceError("settings: 'settings' must be an object")
            try:
                settings = dev.Settings(**raw)
            except TypeError as exc:
                raise dev.DeviceError(f"settings: {exc}") from None
            s.store.set_settings(device_id, settings)
            return self._json(200, {"id": device_id, "settings": settings.__dict__})
        except dev.DeviceError as exc:
            return self._error(400, str(exc))

    def _refuse_method(self) -> None:
        path = self.path.partition("?")[0]
        if self._door(path):
            self._error(405, f"method {self.command} not allowed: GET or POST", {"Allow": "GET, POST"})

    do_PUT = do_DELETE = do_PATCH = do_OPTIONS = do_HEAD = _refuse_method  # noqa: N815

    # ----------------------------------------------------------------- the event stream
    def _stream(self, query: dict[str, str]) -> None:
        s = self.session
        if not self._token_ok(query.get("token")):
            return self._error(403, "stream: the 'token' query parameter is missing or wrong: reload the page")
        try:
            tab = _tab(query.get("tab", ""))
        except dev.DeviceError as exc:
            return self._error(400, f"stream: {exc}")
        if not tab:
            return self._error(400, "stream: the 'tab' query parameter is missing")
        if not self.server.open_stream():
            return self._error(
                503, f"stream: {self.server.max_streams} event streams are open already", {"Retry-After": "2"}
            )
        owner = False
        try:
            owner = s.claim(tab)
            self.send_response(200)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-store")
            self.send_header("Connection", "close")
            self.end_headers()
            self.close_connection = True
            # a small send buffer: a reader that stalls is noticed within the timeout, not megabytes later
            self.connection.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 64 * 1024)
            self.connection.settimeout(self.server.request_timeout_s)
            hello = {"owner": owner, "role": "driver" if owner else "spectator"}
            self.wfile.write(f"event: hello\ndata: {json.dumps(hello)}\n\n".encode())
            self.wfile.flush()
            self._push_frames(owner)
        except (OSError, ValueError):
            pass
        finally:
            if owner:
                s.unclaim(tab)
            self.server.close_stream()

    def _push_frames(self, owner: bool) -> None:
        s = self.session
        min_gap = 1.0 / PUSH_HZ
        last_n = -1
        last_push = 0.0
        stop = self.server.stopping
        while not stop.is_set():
            prev = last_n

            def news(prev: int = prev) -> bool:
                return s.frame_count != prev or stop.is_set()

            with s.frame_ready:
                s.frame_ready.wait_for(news, timeout=1.0)
                n = s.frame_count
            if n == last_n:
                self.wfile.write(b": idle\n\n")
                self.wfile.flush()
                continue
            wait = last_push + min_gap - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            last_n, event = s.frame_event(spectator=not owner)
            if event is None:
                continue
            self.wfile.write(event)
            self.wfile.flush()
            last_push = time.monotonic()


def _tab(value: Any) -> str:
    if not isinstance(value, str) or len(value) > MAX_TAB_CHARS:
        raise dev.DeviceError(f"tab must be a string of at most {MAX_TAB_CHARS} characters")
    return value


def _query(q: str) -> dict[str, str]:
    from urllib.parse import parse_qs

    return {k: v[0] for k, v in parse_qs(q).items()}


class DriveHTTPServer(ThreadingHTTPServer):
    """One thread per connection, at most ``max_connections`` of them; the rest a quick 503."""

    daemon_threads = True
    allow_reuse_address = True
    request_queue_size = 128

    def __init__(
        self,
        address,
        handler,
        request_timeout_s: float = REQUEST_TIMEOUT_S,
        max_connections: int = MAX_CONNECTIONS,
        max_streams: int = MAX_STREAMS,
        names: tuple[str, ...] = (),
    ):
        self.stopping = threading.Event()
        self.token = secrets.token_urlsafe(32)
        self.request_timeout_s = float(request_timeout_s)
        self.max_connections = int(max_connections)
        self.max_streams = int(max_streams)
        self.connections = 0  # served now
        self.peak_connections = 0
        self.streams = 0  # event streams open now
        self.refused = 0  # connections answered 503 for want of a thread
        self._count_lock = threading.Lock()
        super().__init__(address, handler)
        self.port = int(self.server_address[1])
        self._names = _host_names(str(self.server_address[0]), *names)

    def host_names(self) -> str:
        return ", ".join(f"{n}:{self.port}" for n in sorted(self._names))

    def host_allowed(self, host: str) -> bool:
        """``host[:port]`` names this server: a loopback name, the address it was given, or,
        bound to every interface, any IP literal; never another DNS name (rebinding)."""
        name, port = _split_host(host.strip().lower())
        if port != self.port and not (port is None and self.port == 80):
            return False
        if name in self._names:
            return True
        if "0.0.0.0" in self._names:
            try:
                ipaddress.ip_address(name.strip("[]"))
                return True
            except ValueError:
                return False
        return False

    def open_stream(self) -> bool:
        with self._count_lock:
            if self.streams >= self.max_streams:
                return False
            self.streams += 1
            return True

    def close_stream(self) -> None:
        with self._count_lock:
            self.streams -= 1

    def process_request(self, request, client_address) -> None:
        with self._count_lock:
            busy = self.connections >= self.max_connections
            if not busy:
                self.connections += 1
                self.peak_connections = max(self.peak_connections, self.connections)
        if busy:
            self.refused += 1
            _refuse_busy(request, self.max_connections)
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except RuntimeError:  # no thread to be had
            self._done()
            self.shutdown_request(request)

    def process_request_thread(self, request, client_address) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._done()

    def _done(self) -> None:
        with self._count_lock:
            self.connections -= 1

    def handle_error(self, request, client_address) -> None:
        """A tab that goes away mid-request is normal; anything else is one log line."""
        exc = sys.exc_info()[1]
        if isinstance(exc, (ConnectionError, TimeoutError)):
            logger.debug("client %s:%s went away: %s", client_address[0], client_address[1], exc)
        else:
            logger.warning("request from %s:%s failed: %r", client_address[0], client_address[1], exc)


def _refuse_busy(request: socket.socket, limit: int) -> None:
    """503 without a thread and without waiting: whatever the socket takes at once is sent."""
    body = json.dumps({"error": f"busy: {limit} connections are served already"}).encode()
    head = "".join(f"{k}: {v}\r\n" for k, v in SECURITY_HEADERS.items())
    msg = (
        "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(body)}\r\nRetry-After: 1\r\nConnection: close\r\n{head}\r\n"
    ).encode() + body
    try:
        request.setblocking(False)
        request.send(msg)
    except OSError:
        pass


def _split_host(host: str) -> tuple[str, int | None]:
    if host.startswith("["):
        name, _, rest = host.partition("]")
        name += "]"
        port_s = rest[1:] if rest.startswith(":") else ""
    elif host.count(":") == 1:
        name, port_s = host.split(":")
    else:
        name, port_s = host, ""
    if not port_s:
        return name, None
    return name, int(port_s) if port_s.isdigit() and len(port_s) <= 5 else -1


def _host_names(*given: str) -> frozenset[str]:
    names = {"127.0.0.1", "localhost", "[::1]"}
    for g in given:
        g = g.strip().lower()
        if g in ("", "::"):
            g = "0.0.0.0"
        names.add(f"[{g}]" if ":" in g else g)
    return frozenset(names)


def make_http_server(
    host: str,
    port: int,
    request_timeout_s: float = REQUEST_TIMEOUT_S,
    max_connections: int = MAX_CONNECTIONS,
    max_streams: int = MAX_STREAMS,
) -> DriveHTTPServer:
    """Bound at once (a taken port fails before the server child starts); the handler's
    session is set when there is one."""
    if not (isinstance(request_timeout_s, (int, float)) and 0 < request_timeout_s < math.inf):
        raise DriveError(f"request_timeout_s = {request_timeout_s!r}: must be a positive number of seconds")
    for name, n in (("max_connections", max_connections), ("max_streams", max_streams)):
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise DriveError(f"{name} = {n!r}: must be a whole number >= 1")
    handler = type("BoundHandler", (Handler,), {"timeout": float(request_timeout_s)})
    try:
        return DriveHTTPServer((host, port), handler, request_timeout_s, max_connections, max_streams, names=(host,))
    except OSError as exc:
        raise DriveError(f"http {host}:{port}: cannot bind ({exc.strerror}); try --port 0 for any free port") from None


# ---------------------------------------------------------------------------- the whole


class Drive:
    """Server child + session + HTTP server; ``url`` is the page."""

    def __init__(self, cfg: DriveConfig, out=None, pad_source=None, ffb=None):
        self.cfg = cfg
        self.out = out if out is not None else sys.stdout
        track = load_track(cfg.track)  # a bad track, vehicle, log or ghost fails before anything starts
        vehicle = load_vehicle(cfg.vehicle)
        ghost = load_ghost(cfg.ghost, track, vehicle) if cfg.ghost else None
        check_log(cfg.log, cfg.log_force)
        self.http = make_http_server(cfg.host, cfg.port, cfg.request_timeout_s, cfg.max_connections, cfg.max_streams)
        self.child: ServerProcess | None = None
        try:
            if cfg.server is None:
                self.child = ServerProcess(cfg, self.out)
                server = self.child.address
            else:
                server = cfg.server
            self.session = Session(cfg, server, pad_source, ffb, ghost)
        except BaseException:
            self.http.server_close()
            self.shutdown_child()
            raise
        setattr(self.http.RequestHandlerClass, "session", self.session)  # noqa: B010 (a class made for it)
        host, port = str(self.http.server_address[0]), int(self.http.server_address[1])
        self.url = f"http://{'127.0.0.1' if host == '0.0.0.0' else host}:{port}/"
        self.token = self.http.token
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Serve in a background thread."""
        self._thread = threading.Thread(target=self.http.serve_forever, name="singletrack-drive-http", daemon=True)
        self._thread.start()

    def serve_forever(self) -> None:
        self.http.serve_forever()

    def shutdown_child(self) -> int | None:
        if self.child is not None:
            rc = self.child.stop()
            self.child = None
            return rc
        return None

    def close(self) -> None:
        if self.http.stopping.is_set():
            return
        self.http.stopping.set()
        with self.session.frame_ready:
            self.session.frame_ready.notify_all()
        if self._thread is not None:
            self.http.shutdown()
            self._thread.join(5.0)
        self.http.server_close()
        self.session.close()
        if self.session.ffb is not None:
            self.session.ffb.close()
        self.shutdown_child()


def check_log(log: str | None, force: bool) -> None:
    """Refuse to start over an earlier log unless told to (the server would refuse it
    later, with advice in its own options' words)."""
    if not log or force:
        return
    path = Path(log)
    if path.is_file():
        raise DriveError(
            f"--log {log}: the file exists; delete it, choose another name, or add --force to overwrite it"
        )
    if path.is_dir() and any(path.glob("part-*.parquet")):
        raise DriveError(
            f"--log {log}: the folder holds an earlier Parquet log; choose another name, or add --force to replace it"
        )


def port_free(host: str, port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind((host, port))
            return True
        except OSError:
            return False
