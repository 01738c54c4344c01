"""The cockpit server: UDP in, one ``Simulator`` step, UDP out.

Two clocks:

- ``internal``: the server steps at 1/dt in real time (``clock.Pacer``),
  applies the newest valid input datagram of each tick and sends one output
  datagram per step. A watchdog takes over when no valid input has arrived
  for ``timeout_ms``: throttle 0, clutch pressed, brake ramped in (from the
  last brake value, ``brake_ramp_per_s``) up to ``brake_hold`` until the car
  stops and held there, and the input-lost flag set. The next valid datagram
  returns control at once. Outputs go to the owner only while it keeps
  talking: for ``stream_grace_s`` of server time after its last input or
  keepalive datagram (an init alone opens no stream), so a silent or forged
  client costs a bounded number of datagrams. While the owner's newest input
  carries FLAG_HOLD (and is younger than ``timeout_ms``) the car is paused: no
  step, nothing logged, the last row sent again each tick (FLAG_HELD).
- ``external``: one step per input datagram, answered at once (lockstep, for
  a simulator that owns the clock and for co-simulation). A client that sets
  FLAG_SEQUENCED gets exactly-once steps: seq = last + 1 steps, a repeat of
  the last seq is answered again without a step (a lost answer can be asked
  for again), anything else is dropped as out of sequence.

Bad datagrams (size, magic, version, layout, kind, NaN/inf/out-of-range
inputs) are dropped, counted by reason and logged; the loop never stops for
them. An answer to anyone but the owner is never larger than what it sent.
No output or cue datagram with a non-finite value is ever sent: a step that
gives one resets the car to rest (logged once per event). Wall-clock time
exists only in this package.
"""

from __future__ import annotations

import gc
import logging
import math
import os
import signal
import socket
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ..errors import ScenarioError, SingletrackError
from ..signals import N_INPUTS, OUTPUT_NAMES, S, U, Y
from ..simulation import (
    INPUT_HI,
    INPUT_KIND,
    INPUT_LO,
    Simulator,
    first_bad_input,
    input_error,
    n_rows_for,
)
from . import protocol as pr
from .clock import LatenessStats, Pacer, reduce_timer_slack
from .log import open_log
from .motion_hook import CUE_FIELDS, make_cue_hook
from .outsim import SHIFT_LIGHT_SHARE, Every, car_code, encode_outgauge, encode_outsim

logger = logging.getLogger("singletrack.realtime")

#: Bad datagrams of one reason logged in full before the rest are only counted.
LOG_FIRST_PER_REASON = 20

_BIG = np.finfo(np.float64).max
_NO_WHOLE_OUT = np.zeros(pr.N_OUT, dtype=np.int64)
_NO_WHOLE_CUE = np.zeros(len(CUE_FIELDS), dtype=np.int64)


def first_nonfinite(values: np.ndarray, lo: np.ndarray, hi: np.ndarray, whole: np.ndarray) -> int:
    """Index of the first NaN or infinite value, -1 if none (the compiled input check with
    the bounds of float64 itself, so the guard costs a fraction of a step)."""
    return int(first_bad_input(values, lo, hi, whole))


class ServerError(SingletrackError, ValueError):
    """A server setting that cannot be used."""


@dataclass
class ServerConfig:
    vehicle: str | None = None
    variant: str = "default"
    dt: float = 0.001
    listen: tuple[str, int] = ("127.0.0.1", 5005)
    send: tuple[str, int] | None = None
    send_to_sender_too: bool = False  # with send: outputs also go back to the client (singletrack drive)
    clock: str = "internal"
    timeout_ms: float = 100.0
    log: str | None = None
    outsim: tuple[str, int] | None = None
    outgauge: tuple[str, int] | None = None
    outsim_hz: float = 100.0
    outgauge_hz: float = 20.0
    outsim_id: int | None = None
    outgauge_id: int | None = None
    duration: float | None = None
    spin_us: float | None = None  # None: 300 us, or 0 (sleep only) under --rt-priority
    rt_priority: int | None = None  # SCHED_FIFO priority 1..99 for the loop thread (Linux, needs privileges)
    status: bool = True
    max_per_tick: int = 256
    brake_ramp_per_s: float = 1.0
    brake_hold: float = 0.8
    log_flush_s: float = 0.5
    motion: str | None = None  # None: no cue; "" the built-in platform; else a platform file
    cueing: str = "classical"  # the cueing algorithm: classical or mpc (docs/motion.md#optimal-cueing)
    cue_send: tuple[str, int] | None = None  # where cue datagrams go (default: the outputs' destination)
    log_force: bool = False  # overwrite an existing log (else refused)
    session_timeout_s: float = 5.0  # the owner quiet this long ends its session
    stream_grace_s: float = pr.STREAM_GRACE_S  # internal clock: outputs to the owner stop this long after it went quiet

    def check(self) -> None:
        if self.clock not in ("internal", "external"):
            raise ServerError(f"clock = {self.clock!r}: allowed values are internal, external")
        if not (self.timeout_ms > 0 and math.isfinite(self.timeout_ms)):
            raise ServerError(f"timeout_ms = {self.timeout_ms!r}: must be a positive number of milliseconds")
        for name in ("outsim_hz", "outgauge_hz"):
            hz = getattr(self, name)
            if not (0 < hz <= 1.0 / self.dt):
                raise ServerError(f"{name} = {hz!r}: allowed (0, {1.0 / self.dt:g}] (at most one per step)")
        if not (self.session_timeout_s > 0 and math.isfinite(self.session_timeout_s)):
            raise ServerError(f"session_timeout_s = {self.session_timeout_s!r}: must be a positive number of seconds")
        if not (self.stream_grace_s > 0 and math.isfinite(self.stream_grace_s)):
            raise ServerError(f"stream_grace_s = {self.stream_grace_s!r}: must be a positive number of seconds")
        if self.duration is not None and not self.duration >= 0:
            raise ServerError(f"duration = {self.duration!r}: must be >= 0 s")
        if not 0.0 <= self.brake_hold <= 1.0 or not self.brake_ramp_per_s > 0:
            raise ServerError("brake_hold must be in [0, 1] and brake_ramp_per_s > 0")
        if self.rt_priority is not None and not 1 <= self.rt_priority <= 99:
            raise ServerError(f"rt_priority = {self.rt_priority!r}: allowed 1 ... 99 (SCHED_FIFO)")
        if self.spin_us is None:
            self.spin_us = 0.0 if self.rt_priority else 300.0
        if not 0 <= self.spin_us <= 1e5:
            raise ServerError(f"spin_us = {self.spin_us!r}: allowed [0, 100000]")
        if self.rt_priority and self.spin_us > 200.0:
            # a real-time thread that spins most of each period starves the machine and
            # runs into the kernel's RT throttling (a ~50 ms stall every second)
            raise ServerError(
                f"spin_us = {self.spin_us!r} with rt_priority: allowed [0, 200] (never spin long "
                "under a real-time policy)"
            )


@dataclass
class Stats:
    packets_in: int = 0  # every datagram received, good or bad
    packets_out: int = 0  # output datagrams sent
    steps: int = 0
    bad: int = 0
    bad_by_reason: Counter = field(default_factory=Counter)
    repeats: int = 0  # sequenced inputs answered again without a step
    inits: int = 0
    lost_events: int = 0  # times the watchdog took over
    lost_steps: int = 0  # steps run on the safe-stop inputs
    send_errors: int = 0
    sessions: int = 0  # clients that became the owner (an accepted init from a new address)
    session_timeouts: int = 0  # sessions ended because the owner went quiet
    refused: int = 0  # datagrams refused by the session rules (busy, no session)
    refused_by_reason: Counter = field(default_factory=Counter)
    refusals_sent: int = 0  # refusal datagrams sent (rate-limited)
    keepalives: int = 0  # keepalive datagrams of the owner
    unsent_quiet: int = 0  # internal clock: steps whose output the quiet owner did not get
    unsafe_events: int = 0  # runs of steps that gave a non-finite output (each reset the car)
    unsafe_steps: int = 0  # steps that gave a non-finite output (none of them sent)
    cue_fade_datagrams: int = 0  # cue datagrams sent after the stop, taking the platform to neutral
    unsafe_cues: int = 0  # cue rows with a non-finite value (not sent; the cue was reset)
    held_ticks: int = 0  # ticks or inputs that FLAG_HOLD paused (no step taken)

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["bad_by_reason"] = dict(self.bad_by_reason)
        d["refused_by_reason"] = dict(self.refused_by_reason)
        return d


def _reason_key(reason: str) -> str:
    return reason.split(" ", 1)[0] if not reason.startswith("input ") else "value"


class Server:
    """Bind at construction (port 0 picks a free port: see ``address``); ``run()`` loops
    until ``stop()``, the duration, or Ctrl-C, and returns the summary dict."""

    def __init__(self, config: ServerConfig, out=None):
        config.check()
        self.cfg = config
        self.out = out if out is not None else sys.stdout
        self.sim = Simulator(vehicle=config.vehicle or "bmw_e90_320i", dt=config.dt, variant=config.variant)
        self.dt = self.sim.dt
        self.digest = self.sim.parameter_digest()
        self.code = pr.model_digest()
        self.cue = make_cue_hook(config.motion, self.sim.vehicle, self.dt, config.cueing)  # a bad platform fails here
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        except OSError:  # pragma: no cover
            pass
        try:
            self.sock.bind(config.listen)
        except OSError as exc:
            self.sock.close()
            raise ServerError(f"listen {config.listen[0]}:{config.listen[1]}: cannot bind ({exc.strerror})") from None
        self.address = self.sock.getsockname()
        self.aux = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if (config.outsim or config.outgauge) else None
        self._rx = bytearray(pr.MAX_DATAGRAM)
        # two output buffers used in turn: ``_y`` the newest row, ``_y_good`` the good one before it
        self._tx = bytearray(pr.OUTPUT_SIZE)
        self._y = np.frombuffer(self._tx, dtype=np.float64, count=pr.N_OUT, offset=pr.HEADER_SIZE)
        self._tx_good = bytearray(pr.OUTPUT_SIZE)
        self._y_good = np.frombuffer(self._tx_good, dtype=np.float64, count=pr.N_OUT, offset=pr.HEADER_SIZE)
        self.sim.outputs_array(self.sim.inputs, self._y)
        self._y_ok = True  # ``_y`` holds a finite row (only then may it be sent, or kept as the good one)
        self._lo_out, self._hi_out = np.full(pr.N_OUT, -_BIG), np.full(pr.N_OUT, _BIG)
        self._lo_cue, self._hi_cue = np.full(len(CUE_FIELDS), -_BIG), np.full(len(CUE_FIELDS), _BIG)
        first_nonfinite(self._y, self._lo_out, self._hi_out, _NO_WHOLE_OUT)  # loaded before real time
        self._unsafe = False  # inside a run of non-finite steps (logged once at its start)
        self._cue_unsafe = False
        self._grace_steps = max(1, round(config.stream_grace_s / self.dt))
        self._stream_until = -1  # internal clock: the last step whose output the owner gets
        self._owner_wants = False  # the owner's init asked for the outputs with --send (FLAG_WANT_OUTPUTS)
        self._u = self.sim.inputs  # last good cockpit inputs (the inputs' defaults at first)
        self._cand = np.empty(N_INPUTS)
        first_bad_input(self._u, INPUT_LO, INPUT_HI, INPUT_KIND)  # load it before real time, not at datagram 1
        self._applied = np.empty(N_INPUTS)
        self._stop = threading.Event()
        self.stats = Stats()
        self.lateness = LatenessStats(self.dt)
        self.service = LatenessStats(self.dt)  # external clock: receive -> answer sent
        self._peer: tuple[str, int] | None = None  # where outputs go without --send: the owner, else nowhere
        self._owner: tuple[str, int] | None = None  # the address that completed the handshake (an accepted init)
        self._owner_seen = -math.inf
        self._tokens = float(pr.REFUSAL_BURST)
        self._tokens_t = time.perf_counter()
        self._seq = 0
        self._have_seq = False
        self._bad_since_out = False
        self._last_valid = -math.inf
        self._lost = False
        self._lost_k = 0
        self._brake0 = 0.0
        self._logged_reasons: Counter = Counter()
        self._refused_logged: set[tuple[tuple[str, int], int]] = set()  # (sender, reason) logged once
        self._driven = False  # internal clock: a valid input was applied since the session began
        self._held = False  # the owner's newest input asked for a pause (FLAG_HOLD)
        self._lost_warned = False  # the watchdog's take-over was logged (so its end is too)
        self.log_error: str | None = None  # why the log stopped (a full disk ...), if it did
        self._log_failed_at: float | None = None  # sim time of that
        self._car = car_code(self.sim.vehicle.name)
        self._shift_rpm = SHIFT_LIGHT_SHARE * self.sim.vehicle.get("engine.max_speed_rpm")
        self._max_rows = n_rows_for(config.duration, self.dt) if config.duration is not None else None
        self.log = None
        if config.log:
            meta = {
                "vehicle": config.vehicle or "bmw_e90_320i",
                "vehicle_name": self.sim.vehicle.name,
                "variant": config.variant,
                "dt_s": self.dt,
                "digest": self.digest.hex(),
                "code": self.code.hex(),
                "clock": config.clock,
                "protocol_version": pr.PROTOCOL_VERSION,
                "layout": f"{pr.LAYOUT_CRC:#010x}",
                "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            }
            if self.cue is not None:
                meta["motion_platform"] = self.cue.platform.name
                meta["motion_platform_file"] = self.cue.platform.path  # what `cue --platform` needs for the same cue
                meta["motion_cueing"] = config.cueing  # and `cue --cueing`
            cue_columns = self.cue.columns if self.cue is not None else ()
            try:
                self.log = open_log(
                    config.log, meta, self.sim.start_state, config.log_flush_s, cue_columns, force=config.log_force
                )
            except SingletrackError:
                self.sock.close()
                raise

    # ------------------------------------------------------------------ control
    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        if self.log is not None:
            try:
                self.log.close()
            except (OSError, SingletrackError) as exc:
                self._log_failed(exc)
            self.log = None
        self.sock.close()
        if self.aux is not None:
            self.aux.close()

    def _print(self, text: str, always: bool = False) -> None:
        if self.cfg.status or always:
            self.out.write(text + "\n")
            self.out.flush()

    # ------------------------------------------------------------------ the log
    def _flush_log(self, now: float | None = None, force: bool = False) -> None:
        log = self.log
        if log is None:
            return
        try:
            if force:
                log.flush()
            else:
                log.maybe_flush(now)
        except (OSError, SingletrackError) as exc:
            self._log_failed(exc)

    def _log_failed(self, exc: BaseException) -> None:
        """A write failed (full disk, I/O error): report once, stop logging, stop taking
        inputs; the internal clock brings the car to a safe stop and then ends the
        session, the external clock ends it at once (its car moves only when asked)."""
        log, self.log = self.log, None
        if self.log_error is None:
            self.log_error = f"log {self.cfg.log}: {exc}"
            self._log_failed_at = self.sim.time_s
            logger.error(
                "%s; rows from sim time %.3f s on are not logged: inputs are no longer taken, "
                "safe stop, then the server ends",
                self.log_error,
                self._log_failed_at,
            )
        if log is not None:
            try:
                log.abandon()
            except Exception:  # pragma: no cover - already failing
                pass
        self._last_valid = -math.inf
        if self.cfg.clock != "internal":
            self._stop.set()

    # ------------------------------------------------------------------ datagrams
    def _bad(self, reason: str, addr) -> None:
        key = _reason_key(reason)
        self.stats.bad += 1
        self.stats.bad_by_reason[key] += 1
        self._bad_since_out = True
        n = self._logged_reasons[key]
        if n < LOG_FIRST_PER_REASON:
            logger.warning("bad datagram from %s:%s dropped: %s", addr[0], addr[1], reason)
        elif n == LOG_FIRST_PER_REASON:
            logger.warning("more bad datagrams (%s) dropped; counted, no longer logged one by one", key)
        self._logged_reasons[key] = n + 1

    def _receive(self, n: int, addr) -> int:
        """Classify one datagram: returns 1 for a valid input of the session's owner (now
        in ``_cand``), 0 for anything else (bad, refused, or an init/bye handled here)."""
        self.stats.packets_in += 1
        kind, seq, flags, reason = pr.check_header(self._rx, n)
        if reason is not None:
            self._bad(reason, addr)
            return 0
        now = time.perf_counter()
        self._expire_session(now)
        owner = addr == self._owner
        if kind == pr.KIND_INIT:
            if self._owner is not None and not owner:
                self._refuse(seq, addr, pr.REFUSED_BUSY, now, n)
                return 0
            self._init(seq, flags, addr)
            return 0
        if kind not in (pr.KIND_INPUT, pr.KIND_BYE, pr.KIND_KEEPALIVE):
            self._bad(
                f"kind {kind} ({pr.KIND_NAMES[kind]}): a server only takes input, init, bye and keepalive datagrams",
                addr,
            )
            return 0
        if not owner:
            self._refuse(seq, addr, pr.REFUSED_BUSY if self._owner is not None else pr.REFUSED_NO_SESSION, now, n)
            return 0
        self._owner_seen = now
        if kind == pr.KIND_BYE:
            self._end_session("ended by the client")
            return 0
        self._stream_until = self.stats.steps + self._grace_steps  # the owner talks: outputs keep coming
        if kind == pr.KIND_KEEPALIVE:
            self.stats.keepalives += 1
            return 0
        self._cand[:] = pr.input_values(self._rx)
        bad = first_bad_input(self._cand, INPUT_LO, INPUT_HI, INPUT_KIND)
        if bad >= 0:
            self._bad(str(input_error(bad, float(self._cand[bad]))), addr)
            return 0
        self._in_seq = seq
        self._in_flags = flags
        return 1

    # ------------------------------------------------------------------ the session
    def _expire_session(self, now: float) -> None:
        if self._owner is not None and now - self._owner_seen > self.cfg.session_timeout_s:
            self.stats.session_timeouts += 1
            self._end_session(f"no datagram for {self.cfg.session_timeout_s:g} s")

    def _end_session(self, why: str) -> None:
        if self._owner is not None:
            logger.info("session of %s:%s ended (%s)", self._owner[0], self._owner[1], why)
        self._owner = None
        self._peer = None
        self._stream_until = -1
        self._last_valid = -math.inf  # internal clock: the watchdog holds the car until the next owner
        self._driven = False
        self._held = False

    def _refuse(self, seq: int, addr, reason: int, now: float, size: int) -> None:
        """Count and log a datagram the session rules do not take; answer with a refusal
        datagram while the rate limit allows, and only to a datagram at least as large as
        the refusal (a bye or keepalive of a stranger gets no answer)."""
        name = pr.REFUSAL_NAMES[reason]
        self.stats.refused += 1
        self.stats.refused_by_reason[name] += 1
        key = f"refused-{name}"
        if (addr, reason) not in self._refused_logged:  # one line per sender and reason, not one per datagram
            n = self._logged_reasons[key]
            if n < LOG_FIRST_PER_REASON:
                self._refused_logged.add((addr, reason))
                who = "no session (init first)"
                if self._owner:
                    who = f"{self._owner[0]}:{self._owner[1]} owns the session"
                logger.warning(
                    "datagram from %s:%s refused: %s (more from it are counted, not logged)", addr[0], addr[1], who
                )
            elif n == LOG_FIRST_PER_REASON:
                logger.warning("more senders refused (%s); counted, no longer logged one by one", name)
            self._logged_reasons[key] = n + 1
        if size >= pr.REFUSAL_SIZE and self._take_token(now):
            retry = max(0.0, self.cfg.session_timeout_s - (now - self._owner_seen)) if self._owner else 0.0
            if self._sendto(pr.encode_refusal(seq, reason, retry), addr):
                self.stats.refusals_sent += 1

    def _take_token(self, now: float) -> bool:
        """Token bucket of the refusals: REFUSAL_BURST at once, REFUSALS_PER_S after that."""
        self._tokens = min(float(pr.REFUSAL_BURST), self._tokens + (now - self._tokens_t) * pr.REFUSALS_PER_S)
        self._tokens_t = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False

    def _init(self, seq: int, flags: int, addr) -> None:
        u0, initial = pr.decode_init(self._rx)
        reason = pr.check_initial(initial)
        if reason is None:
            bad = first_bad_input(u0, INPUT_LO, INPUT_HI, INPUT_KIND)
            if bad >= 0:
                reason = str(input_error(bad, float(u0[bad])))
        x0 = None
        if reason is None:
            given = {k: v for k, v in initial.items()}
            given["gear"] = int(given["gear"])
            try:
                x0 = self.sim.state_for(given, u0)
            except ScenarioError as exc:
                reason = str(exc)
        if x0 is None:
            self._bad(f"init {reason}", addr)
            if self._take_token(time.perf_counter()):
                self._sendto(
                    pr.encode_init_ack(
                        seq, self.dt, self.digest, self.code, rejected=True, internal=self.cfg.clock == "internal"
                    ),
                    addr,
                )
            return
        self.sim.restart_from(x0)
        if self.cue is not None:
            self.cue.reset()
        self._u[:] = u0
        self.sim.outputs_array(u0, self._y)  # the pose a non-finite step falls back to
        self._y_ok = first_nonfinite(self._y, self._lo_out, self._hi_out, _NO_WHOLE_OUT) < 0
        self._owner_wants = bool(flags & pr.FLAG_WANT_OUTPUTS)
        self._stream_until = -1  # an init alone opens no output stream: the first input or keepalive does
        self._unsafe = self._cue_unsafe = False
        self._seq = seq  # outputs name the init until the first input after it arrives
        self._have_seq = False
        self._last_valid = time.perf_counter()
        self._driven = False
        self._held = False
        if addr != self._owner:
            self.stats.sessions += 1
            logger.info("session of %s:%s started", addr[0], addr[1])
        self._owner = addr
        self._owner_seen = self._last_valid
        self._peer = addr
        self.stats.inits += 1
        if self.log is not None:
            self.log.x0(x0)
        logger.info("init from %s:%s: state reset to the given initial conditions", addr[0], addr[1])
        self._sendto(
            pr.encode_init_ack(seq, self.dt, self.digest, self.code, internal=self.cfg.clock == "internal"), addr
        )

    def _sendto(self, data, addr) -> bool:
        try:
            self.sock.sendto(data, addr)
            return True
        except OSError:
            self.stats.send_errors += 1
            return False

    # ------------------------------------------------------------------ one step
    def _step(self, u: np.ndarray, seq: int, flags: int, wall: float, to_owner: bool) -> None:
        """One step; its output goes to --send and, when ``to_owner``, to the owner."""
        if self._y_ok:  # keep the newest good row; write this step's into the other buffer
            self._tx, self._tx_good = self._tx_good, self._tx
            self._y, self._y_good = self._y_good, self._y
        self.sim.step_array(u, self._y)  # validation included; u is already valid
        self.stats.steps += 1
        if self._bad_since_out:
            flags |= pr.FLAG_BAD_INPUT
            self._bad_since_out = False
        bad = first_bad_input(self._y, self._lo_out, self._hi_out, _NO_WHOLE_OUT)  # NaN or inf: >= 0
        self._y_ok = bad < 0
        if bad >= 0:
            self._unsafe_step(bad, u, seq, flags, to_owner)
            return
        self._unsafe = False
        pr.pack_header(self._tx, pr.KIND_OUTPUT, seq, flags, self.stats.bad)
        self._send_output(to_owner)
        k = self.stats.steps - 1
        if self.aux is not None:
            self._aux_out(u, k)
        cue_row = None
        if self.cue is not None:
            cue_row = self._cue_out(seq, flags, to_owner)
        if self.log is not None:
            self.log.row(wall, seq, flags, u, self._y, cue_row)

    def _owner_dest(self, to_owner: bool):
        """The owner's address when this output is for it too, else None."""
        if not to_owner or self._peer is None:
            return None
        if self.cfg.send is not None and not (self.cfg.send_to_sender_too or self._owner_wants):
            return None
        return None if self._peer == self.cfg.send else self._peer

    def _send_output(self, to_owner: bool) -> None:
        """Send the packed output datagram in ``_tx`` (a finite one: the callers check)."""
        sent = False
        if self.cfg.send is not None:
            sent = self._sendto(self._tx, self.cfg.send)
        owner = self._owner_dest(to_owner)
        if owner is not None:
            sent = self._sendto(self._tx, owner) or sent
        elif not to_owner and self._peer is not None and self.cfg.clock == "internal":
            self.stats.unsent_quiet += 1
        if sent:
            self.stats.packets_out += 1

    def _cue_out(self, seq: int, flags: int, to_owner: bool) -> np.ndarray:
        """This step's cue row; its datagram is sent only when every value is finite."""
        assert self.cue is not None
        cue_row = self.cue.step(self._y, seq, flags)
        bad = first_nonfinite(self.cue.values, self._lo_cue, self._hi_cue, _NO_WHOLE_CUE)
        if bad >= 0:
            self.stats.unsafe_cues += 1
            if not self._cue_unsafe:
                self._cue_unsafe = True
                logger.error(
                    "motion cue at sim time %.3f s: %s = %r is not finite; cue datagram not sent, the cue "
                    "is reset to neutral (logged once until the cue is finite again)",
                    self.sim.time_s,
                    CUE_FIELDS[bad],
                    float(self.cue.values[bad]),
                )
            self.cue.reset()
            return cue_row
        self._cue_unsafe = False
        cue_dest = self.cfg.cue_send or self.cfg.send or (self._peer if to_owner else None)
        if cue_dest is not None:
            self._sendto(self.cue.packet, cue_dest)
        return cue_row

    def _fade_out_cue(self) -> None:
        """The server stops: the cue goes on for its hold, in real time, taking the platform
        back to neutral (docs/protocol.md#motion-cue-datagram-serve-motion); not logged."""
        dest = self.cfg.cue_send or self.cfg.send or self._peer
        if self.cue is None or dest is None:
            return
        row = self._y if self._y_ok else self._y_good
        pacer = Pacer(self.dt, (self.cfg.spin_us or 0.0) * 1e-6)
        for k, packet in enumerate(self.cue.fade_out(row, self._seq, pr.FLAG_FADE_OUT)):
            pacer.wait(k)
            self._sendto(packet, dest)
            self.stats.cue_fade_datagrams += 1

    def _unsafe_step(self, bad: int, u: np.ndarray, seq: int, flags: int, to_owner: bool) -> None:
        """The step gave a non-finite output: send nothing of it, put the car at rest where
        it last was (the safe-stop inputs hold it until the next valid input), and answer
        with that rest state's row (FLAG_SAFE_RESET) if it is finite."""
        self.stats.unsafe_steps += 1
        if not self._unsafe:
            self._unsafe = True
            self.stats.unsafe_events += 1
            logger.error(
                "step at sim time %.3f s gave %s = %r (not finite): not sent; the car is reset to rest at its "
                "last good position and the safe stop holds it until the next input (logged once per event)",
                float(self._y_good[Y.TIME_S]) + self.dt,
                OUTPUT_NAMES[bad],
                float(self._y[bad]),
            )
        safe = np.array(u, dtype=np.float64)
        safe[U.THROTTLE_PEDAL] = 0.0
        safe[U.CLUTCH_PEDAL] = 1.0
        safe[U.BRAKE_PEDAL] = max(self.cfg.brake_hold, float(safe[U.BRAKE_PEDAL]))
        x = self._rest_state(safe)
        if x is None:
            return
        self.sim.restart_from(x)
        if self.log is not None:
            self.log.x0(x)
        if self.cue is not None:
            self.cue.reset()
        self._last_valid = -math.inf  # internal clock: the watchdog holds the car until the next input
        self.sim.outputs_array(safe, self._y)
        self._y_ok = first_nonfinite(self._y, self._lo_out, self._hi_out, _NO_WHOLE_OUT) < 0
        if self._y_ok:
            pr.pack_header(self._tx, pr.KIND_OUTPUT, seq, flags | pr.FLAG_SAFE_RESET, self.stats.bad)
            self._send_output(to_owner)

    def _rest_state(self, safe: np.ndarray) -> np.ndarray | None:
        """The car standing at the last good row's position and heading (else at the origin),
        gear in neutral, at the same step count; None if no such state can be built."""
        g = self._y_good
        step_count = round(self.sim.time_s / self.dt) if math.isfinite(self.sim.time_s) else 0.0
        poses: list[dict[str, float]] = []
        if first_nonfinite(g, self._lo_out, self._hi_out, _NO_WHOLE_OUT) < 0:
            step_count = round(float(g[Y.TIME_S]) / self.dt) + 1.0  # the step after the last good one
            heading = math.remainder(float(g[Y.HEADING_DEG]), 360.0)
            poses.append({"x_m": float(g[Y.X_M]), "y_m": float(g[Y.Y_M]), "heading_deg": heading})
        poses.append({})
        for pose in poses:
            try:
                x = self.sim.state_for(pose, safe)
                if math.isfinite(step_count) and step_count >= 0:
                    x[S.STEP_COUNT] = step_count
                return x
            except (ScenarioError, SingletrackError):
                continue
        return None

    def _aux_out(self, u, k) -> None:
        aux = self.aux
        if aux is None:
            return
        try:
            if self.cfg.outsim and self._outsim_every.due(k):
                aux.sendto(encode_outsim(self._y, self.cfg.outsim_id), self.cfg.outsim)
            if self.cfg.outgauge and self._outgauge_every.due(k):
                aux.sendto(
                    encode_outgauge(u, self._y, self._shift_rpm, self._car, self.cfg.outgauge_id),
                    self.cfg.outgauge,
                )
        except OSError:
            self.stats.send_errors += 1

    def _safe_inputs(self, k: int) -> np.ndarray:
        """Watchdog inputs: last good ones with throttle 0, clutch pressed, brake ramped in."""
        a = self._applied
        a[:] = self._u
        a[U.THROTTLE_PEDAL] = 0.0
        a[U.CLUTCH_PEDAL] = 1.0
        hold = max(self.cfg.brake_hold, self._brake0)
        a[U.BRAKE_PEDAL] = min(hold, self._brake0 + self.cfg.brake_ramp_per_s * (k - self._lost_k) * self.dt)
        return a

    # ------------------------------------------------------------------ loops
    def run(self) -> dict:
        self._outsim_every = Every(self.cfg.outsim_hz, self.dt)
        self._outgauge_every = Every(self.cfg.outgauge_hz, self.dt)
        host, port = self.address
        self._print(
            f"singletrack serve: listening on {host}:{port} (clock {self.cfg.clock}, dt {self.dt:g} s, "
            f"vehicle {self.sim.vehicle.name}, variant {self.cfg.variant}, protocol {pr.PROTOCOL_VERSION}, "
            f"layout {pr.LAYOUT_CRC:#010x})",
            always=True,
        )
        self._t_start = time.perf_counter()
        try:
            if self.cfg.clock == "internal":
                self._run_internal()
            else:
                self._run_external()
        except KeyboardInterrupt:
            pass
        finally:
            if self.log is not None:
                self._flush_log(force=True)
        try:
            self._fade_out_cue()
        except KeyboardInterrupt:  # a second Ctrl-C ends the fade too
            pass
        if self.cfg.rt_priority:
            try:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except (OSError, AttributeError):  # pragma: no cover
                pass
        summary = self.summary()
        self._print(self.format_summary(summary), always=True)
        return summary

    def _status(self, now: float, last: dict) -> None:
        sim_t = self.sim.time_s
        wall = now - last["wall"]
        rtf = (sim_t - last["sim"]) / wall if wall > 0 else 0.0
        if self.cfg.clock == "internal":
            s = self.lateness.summary_since_mark()
            late = f"late p50 {s['p50_us']:.0f} p99 {s['p99_us']:.0f} max {s['max_us']:.0f} us"
            self.lateness.mark()
        else:
            s = self.service.summary_since_mark()
            late = f"answer p50 {s['p50_us']:.0f} p99 {s['p99_us']:.0f} us"
            self.service.mark()
        st = self.stats
        lost = "  INPUT LOST" if self._lost else ""
        self._print(
            f"t {sim_t:9.3f} s  rtf {rtf:5.3f}  {late}  in {st.packets_in} out {st.packets_out} bad {st.bad}{lost}"
        )
        last["wall"] = now
        last["sim"] = sim_t

    def _done(self) -> bool:
        return self._stop.is_set() or (self._max_rows is not None and self.stats.steps >= self._max_rows)

    def _realtime_priority(self) -> None:
        prio = self.cfg.rt_priority
        if not prio:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        except (OSError, AttributeError) as exc:
            raise ServerError(
                f"rt_priority = {prio}: cannot switch the loop to SCHED_FIFO ({exc}); "
                "it needs Linux and root or CAP_SYS_NICE"
            ) from None

    def _run_internal(self) -> None:
        self._realtime_priority()
        reduce_timer_slack()
        gc.collect()
        gc.freeze()  # the objects made so far never need scanning again: shorter GC pauses in the loop
        self.sock.setblocking(False)
        recv = self.sock.recvfrom_into
        rx = self._rx
        dt = self.dt
        timeout = self.cfg.timeout_ms * 1e-3
        pacer = Pacer(dt, (self.cfg.spin_us or 0.0) * 1e-6)  # ServerConfig has set None to its default
        self._t_start = pacer.t0
        last = {"wall": pacer.t0, "sim": self.sim.time_s, "tick": 0}
        next_status = pacer.t0 + 1.0
        k = 0
        while not self._done():
            late = pacer.wait(k)
            self.lateness.add(late)
            now = pacer.t0 + k * dt + late
            if self._owner is not None:
                self._expire_session(now)
            fresh = False
            for _ in range(self.cfg.max_per_tick):
                try:
                    n, addr = recv(rx)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    continue
                if self._receive(n, addr) and self.log_error is None:
                    self._accept(addr, now, inputs=True)
                    self._held = bool(self._in_flags & pr.FLAG_HOLD)
                    self._driven = True
                    fresh = True
            if self._held and now - self._last_valid <= timeout:  # paused: the car and its time hold
                self._send_held(self._seq, self.stats.steps <= self._stream_until)
                k += 1
                next_status = self._tick_end(now, last, next_status)
                continue
            flags = 0
            if now - self._last_valid > timeout:
                if not self._lost:
                    self._lost = True
                    self._lost_k = k
                    self._brake0 = float(self._u[U.BRAKE_PEDAL])
                    if self.stats.steps > 0 or self._last_valid > -math.inf:
                        self.stats.lost_events += 1
                        self._lost_warned = self._driven  # an owner that has not driven yet is no news
                        if self._lost_warned:
                            logger.warning(
                                "no valid input for %.0f ms: safe stop (throttle 0, clutch pressed, brake ramped in)",
                                self.cfg.timeout_ms,
                            )
                        else:
                            logger.debug("no input yet: the safe stop holds the car")
                u = self._safe_inputs(k)
                flags |= pr.FLAG_INPUT_LOST
                self.stats.lost_steps += 1
            else:
                if self._lost:
                    self._lost = False
                    if self._lost_warned:
                        logger.warning("valid input again: cockpit has control")
                    elif self._driven:
                        logger.info("first input: cockpit has control")
                    self._lost_warned = False
                u = self._u
            if not fresh:
                flags |= pr.FLAG_NO_NEW_INPUT
            if late > dt:
                flags |= pr.FLAG_LATE
            self._step(u, self._seq, flags, now - pacer.t0, self.stats.steps <= self._stream_until)
            k += 1
            if self.log_error is not None and self._at_rest_after_failure():
                self._stop.set()
            next_status = self._tick_end(now, last, next_status)

    def _accept(self, addr, now: float, inputs: bool) -> None:
        """A valid datagram from the owner (either clock): its sequence number, where the answers
        go, when input came last, and (``inputs``) its inputs for the next step."""
        if inputs:
            self._u[:] = self._cand
        self._seq = self._in_seq
        self._have_seq = True
        self._peer = addr
        self._last_valid = now

    def _tick_end(self, now: float, last, next_status: float) -> float:
        """The end of a tick or a datagram (either clock), stepped or held: the once-a-second
        status line and the log's flush; returns when the next status is due."""
        if now >= next_status:
            self._status(now, last)
            next_status += 1.0
            if now > next_status:
                next_status = now + 1.0
        if self.log is not None:
            self._flush_log(now)
        return next_status

    def _run_external(self) -> None:
        self.sock.settimeout(0.1)
        recv = self.sock.recvfrom_into
        rx = self._rx
        clock = time.perf_counter
        t0 = self._t_start
        last = {"wall": t0, "sim": self.sim.time_s, "tick": 0}
        next_status = t0 + 1.0
        while not self._done():
            try:
                n, addr = recv(rx)
            except TimeoutError:
                n = -1
            except OSError:
                n = -1
            now = clock()
            if n < 0 and self._owner is not None:
                self._expire_session(now)
            if n >= 0 and self._receive(n, addr):
                seq, flags = self._in_seq, self._in_flags
                sequenced = flags & pr.FLAG_SEQUENCED
                if sequenced and self._have_seq and seq != (self._seq + 1) & 0xFFFFFFFF:
                    if seq == self._seq:  # the answer was lost: send it again, do not step
                        self._repeat(seq)
                        self.stats.repeats += 1
                    else:
                        self._bad(
                            f"sequence {seq}: expected {(self._seq + 1) & 0xFFFFFFFF} (or {self._seq} again)", addr
                        )
                elif flags & pr.FLAG_HOLD:  # lockstep: the same row again, no step
                    self._accept(addr, now, inputs=False)
                    self._send_held(seq, True)
                else:
                    self._accept(addr, now, inputs=True)
                    self._step(self._u, seq, 0, now - t0, True)
                    self.service.add(clock() - now)
            next_status = self._tick_end(now, last, next_status)

    def _send_held(self, seq: int, to_owner: bool) -> None:
        """Paused (FLAG_HOLD): no step, nothing logged; the last row goes out again flagged
        FLAG_HELD, so the client keeps seeing the car where it stands."""
        self.stats.held_ticks += 1
        if not self._y_ok or first_nonfinite(self._y, self._lo_out, self._hi_out, _NO_WHOLE_OUT) >= 0:
            return
        flags = pr.FLAG_HELD
        if self._bad_since_out:
            flags |= pr.FLAG_BAD_INPUT
            self._bad_since_out = False
        pr.pack_header(self._tx, pr.KIND_OUTPUT, seq, flags, self.stats.bad)
        self._send_output(to_owner)

    def _repeat(self, seq: int) -> None:
        """Send the last answer again, unless it was not finite (then it was never sent)."""
        if not self._y_ok or first_nonfinite(self._y, self._lo_out, self._hi_out, _NO_WHOLE_OUT) >= 0:
            return
        pr.pack_header(self._tx, pr.KIND_OUTPUT, seq, pr.FLAG_REPEAT, self.stats.bad)
        self._send_output(True)

    def _at_rest_after_failure(self) -> bool:
        """The safe stop after a log failure is done: the car stands (or 60 s have passed)."""
        failed_at = self.sim.time_s if self._log_failed_at is None else self._log_failed_at
        return abs(float(self._y[Y.VX_MPS])) < 1e-3 or self.sim.time_s - failed_at > 60.0

    # ------------------------------------------------------------------ reporting
    def summary(self) -> dict:
        d = self.stats.as_dict()
        if self.log_error is not None:
            d["log_error"] = self.log_error
            d["log_failed_at_s"] = self._log_failed_at
        d["sim_time_s"] = self.sim.time_s
        d["wall_s"] = time.perf_counter() - self._t_start
        d["clock"] = self.cfg.clock
        if self.cfg.clock == "internal":
            d["lateness"] = self.lateness.summary()
        else:
            d["answer"] = self.service.summary()
        return d

    def format_summary(self, d: dict) -> str:
        reasons = ""
        if d["bad_by_reason"]:
            reasons = " (" + ", ".join(f"{k} {v}" for k, v in sorted(d["bad_by_reason"].items())) + ")"
        lines = [
            f"singletrack serve: stopped at sim time {d['sim_time_s']:.3f} s after {d['wall_s']:.3f} s wall; "
            f"{d['steps']} steps, {d['packets_in']} datagrams in, {d['packets_out']} out, {d['bad']} bad{reasons}, "
            f"{d['lost_events']} input-loss events; {d['sessions']} sessions, {d['refused']} datagrams refused"
        ]
        if d["unsafe_events"] or d["unsafe_cues"]:
            lines.append(
                f"non-finite values: {d['unsafe_steps']} steps in {d['unsafe_events']} events (never sent; the car "
                f"was reset to rest each time), {d['unsafe_cues']} cue rows (never sent; the cue was reset)"
            )
        if d.get("log_error"):
            lines.append(format_log_failure(d))
        if d["clock"] == "internal":
            lines.append("internal clock: " + self.lateness.format())
        else:
            s = d["answer"]
            lines.append(
                f"external clock: answer time p50 {s['p50_us']:.1f} us, p99 {s['p99_us']:.1f} us, "
                f"max {s['max_us']:.1f} us; {d['repeats']} repeated answers"
            )
        return "\n".join(lines)


def format_log_failure(d: dict) -> str:
    """One line for a session whose log failed."""
    at = d.get("log_failed_at_s", d.get("sim_time_s", 0.0))
    return f"{d['log_error']} (at sim time {at:.3f} s; the car was brought to a safe stop and the session ended)"


def serve(config: ServerConfig) -> dict:
    """Run a server in this thread until its duration, SIGTERM or Ctrl-C."""
    server = Server(config)
    if threading.current_thread() is threading.main_thread():
        for name in ("SIGTERM", "SIGHUP"):  # a closed terminal stops (and flushes) like a kill
            if hasattr(signal, name):
                signal.signal(getattr(signal, name), lambda *_: server.stop())
    try:
        return server.run()
    finally:
        server.close()
