"""Reference cockpit client: play a scenario's inputs to a server, record the answers.

The inputs are sampled exactly as the compiled offline loop samples them
(``compile_channels`` + ``sample_channel`` at t = k * dt, k = 0 ... n_rows - 1),
the server's initial state is set with an init datagram built from the same
scenario (asking for the outputs, FLAG_WANT_OUTPUTS, so that a server started
with ``--send`` answers this client too), and every input is sent sequenced
(FLAG_SEQUENCED) and waited for.
Against an external-clock server the recorded table is therefore the offline
result bit for bit, and ``DIR/<name>.csv`` is byte-identical to
``singletrack run``'s.

Against an internal-clock server (the init-ack says which) the client
streams instead: row k is sent at t0 + k dt in real time and every output row
that comes back is recorded (one per server tick; not the offline result,
since the two clocks are not the same).

Scenarios with ``target_speed_mps`` are refused: their speed-holding driver
reads the car's state inside the loop before each step, which a client that
only sees the previous row cannot do without changing the inputs.
"""

from __future__ import annotations

import logging
import socket
import time
from pathlib import Path

import numpy as np

from ..errors import ScenarioError, SingletrackError
from ..names import output_path
from ..results import Result
from ..scenario import inputs_at_start, load_scenario
from ..signals import N_INPUTS
from ..simulation import PreparedRun, sample_grid
from . import protocol as pr

logger = logging.getLogger("singletrack.realtime")


class CockpitError(SingletrackError, RuntimeError):
    """The server did not answer, or answers for a different car."""


def scenario_inputs(run: PreparedRun) -> np.ndarray:
    """(n_rows, 16) inputs the offline run applies, for sending."""
    ch = run.channels
    out = np.empty((run.n_rows, N_INPUTS))
    sample_grid(ch.times, ch.values, ch.offsets, ch.hold, run.n_rows, run.dt, out)
    return out


class Link:
    """A UDP socket to one server with request/answer and resend on timeout."""

    def __init__(self, server: tuple[str, int], timeout_s: float = 0.5, retries: int = 10):
        self.server = server
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(("127.0.0.1" if server[0] in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
        self.sock.connect(server)
        self.sock.settimeout(timeout_s)
        self.timeout_s = timeout_s
        self.retries = retries
        self.rx = bytearray(pr.MAX_DATAGRAM)
        self.resends = 0

    def close(self) -> None:
        self.sock.close()

    def bye(self, seq: int) -> None:
        """End the session, so that the server is free for the next client at once."""
        try:
            self.sock.send(pr.encode_bye(seq))
        except OSError:
            pass

    def _refused(self) -> None:
        code, retry = pr.decode_refusal(self.rx)
        if code == pr.REFUSED_BUSY:
            raise CockpitError(
                f"server {self.server[0]}:{self.server[1]} is busy: another client owns its session "
                f"(free in {retry:.1f} s if that client stays quiet)"
            )
        raise CockpitError(
            f"server {self.server[0]}:{self.server[1]} refused: {pr.REFUSAL_NAMES.get(code, code)} "
            "(the session ended, e.g. after a long pause: start again)"
        )

    def request(self, data: bytes | bytearray, kind: int, seq: int, retries: int | None = None) -> int:
        """Send ``data`` until an answer of ``kind`` for ``seq`` arrives; returns its size.

        A "connection refused" (the host says nothing listens on that port) ends the
        request at once: the server binds its port only once it is ready to answer."""
        tries = (self.retries if retries is None else retries) + 1
        for _attempt in range(tries):
            try:
                self.sock.send(data)
                deadline = time.monotonic() + self.timeout_s
                while True:
                    try:
                        n = self.sock.recv_into(self.rx)
                    except TimeoutError:
                        break
                    k, s, _flags, reason = pr.check_header(self.rx, n)
                    if reason is None and k == kind and s == seq:
                        return n
                    if reason is None and k == pr.KIND_REFUSED and s == seq:
                        self._refused()
                    if time.monotonic() > deadline:
                        break
            except ConnectionRefusedError:
                raise CockpitError(
                    f"server {self.server[0]}:{self.server[1]}: connection refused, nothing listens there "
                    "(is 'singletrack serve' running, on that port?)"
                ) from None
            self.resends += 1
        raise CockpitError(
            f"server {self.server[0]}:{self.server[1]}: no {pr.KIND_NAMES[kind]} answer "
            f"for seq {seq} after {tries} tries"
        )


def run_cockpit(
    scenario,
    server: tuple[str, int],
    vehicle=None,
    variant=None,
    dt=None,
    timeout_s: float = 0.5,
    progress=None,
    patience_s: float = 30.0,
) -> Result:
    """Play ``scenario`` to ``server`` (an external-clock server steps once per
    datagram) and return the answered rows as a :class:`Result`.

    ``timeout_s``: resend a datagram after this long; ``patience_s``: how long
    to wait for the first answer from a host that drops datagrams silently. A host
    that refuses them (nothing listens on the port) ends the run at once."""
    run = PreparedRun(scenario, vehicle, variant, dt)
    if run.channels.driver or getattr(run.scenario, "uses_path", False):
        raise ScenarioError(
            f"scenario {run.scenario.name}: uses target_speed_mps (the speed-holding driver "
            "reads the car's state inside the loop); a remote cockpit cannot reproduce it. "
            "Give throttle_pedal/brake_pedal channels instead"
        )
    inputs = scenario_inputs(run)
    link = Link(server, timeout_s)

    def result(rows: np.ndarray, **meta: object) -> Result:
        """The run's table, with what ran it and where."""
        base = {
            "vehicle": run.vehicle.name,
            "variant": run.variant,
            "dt_s": run.dt,
            "scenario": run.scenario.source,
            "server": f"{server[0]}:{server[1]}",
        }
        return Result(rows, run.scenario.name, {**base, **meta})

    try:
        seq = 1
        n = link.request(
            pr.encode_init(seq, inputs_at_start(run.channels), run.scenario.initial, pr.FLAG_WANT_OUTPUTS),
            pr.KIND_INIT_ACK,
            seq,
            retries=max(1, int(patience_s / timeout_s)),
        )
        head = pr.decode_header(link.rx)
        server_dt, digest, code = pr.decode_init_ack(link.rx)
        if head.flags & pr.FLAG_REJECTED:
            raise CockpitError(f"server refused the initial state of scenario {run.scenario.name} (see its log)")
        if server_dt != run.dt:
            raise CockpitError(
                f"server steps dt = {server_dt:g} s, the scenario here dt = {run.dt:g} s: "
                "start the server with the same --dt (or pass --dt here)"
            )
        if digest != pr.parameter_digest(run.p, run.tab):
            raise CockpitError(
                "server runs a different vehicle or variant than this cockpit "
                f"(vehicle {run.vehicle.name}, variant {run.variant}): start both with the same "
                "--vehicle and --variant"
            )
        if code != pr.model_digest():
            logger.warning(
                "server %s:%s runs other model code than this cockpit (another singletrack version "
                "or local edits): its rows may differ from 'singletrack run' here",
                *server,
            )
        if head.flags & pr.FLAG_INTERNAL_CLOCK:
            rows = _stream(link, inputs, run.dt)
            link.bye(inputs.shape[0] + 2)
            return result(rows, clock="internal")
        rows = np.empty((run.n_rows, pr.N_OUT))
        buf = bytearray(pr.INPUT_SIZE)
        payload = np.frombuffer(buf, dtype=np.float64, count=pr.N_IN, offset=pr.HEADER_SIZE)
        values = pr.output_values(link.rx)
        for k in range(run.n_rows):
            seq = (k + 2) & 0xFFFFFFFF
            pr.pack_header(buf, pr.KIND_INPUT, seq, pr.FLAG_SEQUENCED)
            payload[:] = inputs[k]
            n = link.request(buf, pr.KIND_OUTPUT, seq)
            if n != pr.OUTPUT_SIZE:
                raise CockpitError(f"answer to seq {seq}: {n} bytes, expected {pr.OUTPUT_SIZE}")
            rows[k] = values
            if progress is not None and (k & 0x3FFF) == 0:
                progress(k, run.n_rows)
        link.bye((run.n_rows + 2) & 0xFFFFFFFF)
    finally:
        link.close()
    return result(rows, resends=link.resends)


def _stream(link: Link, inputs: np.ndarray, dt: float, spin_s: float = 200e-6) -> np.ndarray:
    """Internal-clock server: send row k at t0 + k dt (paced like the server), record
    every output that answers one of ours, until the answer to the last one."""
    from .clock import Pacer

    sock = link.sock
    sock.setblocking(False)
    rx = link.rx
    got: list[np.ndarray] = []
    values = pr.output_values(rx)
    buf = bytearray(pr.INPUT_SIZE)
    payload = np.frombuffer(buf, dtype=np.float64, count=pr.N_IN, offset=pr.HEADER_SIZE)
    last_seen = 0

    def drain() -> None:
        nonlocal last_seen
        while True:
            try:
                n = sock.recv_into(rx)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:
                raise CockpitError(f"server {link.server[0]}:{link.server[1]}: went away") from None
            kind, seq, _flags, reason = pr.check_header(rx, n)
            if reason is None and kind == pr.KIND_OUTPUT and seq >= 2:
                got.append(values.copy())
                last_seen = seq

    pacer = Pacer(dt, spin_s)
    last = inputs.shape[0] + 1
    for k in range(inputs.shape[0]):
        pacer.wait(k)
        pr.pack_header(buf, pr.KIND_INPUT, k + 2)
        payload[:] = inputs[k]
        sock.send(buf)
        drain()
    deadline = time.monotonic() + 1.0
    while last_seen != last and time.monotonic() < deadline:
        time.sleep(dt)
        drain()
    if not got:
        raise CockpitError(
            f"server {link.server[0]}:{link.server[1]}: no output datagram came back while streaming "
            f"{inputs.shape[0]} inputs (a firewall, or a server older than protocol version 3 started with --send?)"
        )
    if last_seen != last:
        raise CockpitError(f"server {link.server[0]}:{link.server[1]}: no answer to the last input (seq {last})")
    return np.array(got).reshape(-1, pr.N_OUT)


def cockpit_to_csv(scenario, server, out: str | Path, **kw) -> Path:
    output_path(out, load_scenario(scenario).name, ".csv")  # refuse a bad name before driving
    result = run_cockpit(scenario, server, **kw)
    return result.to_csv_in(out)
