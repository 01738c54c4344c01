"""Real-time server, cockpit client, log and replay: real UDP sockets on 127.0.0.1 only.

The references are independent of the code under test: the offline run
(``simulate``), layouts written out here with ``struct`` from docs/docs/reference/, and
physical facts (a braked car ends at exactly 0 m/s and stays there).
"""

from __future__ import annotations

import math
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import singletrack
from realtime_helpers import server_thread, wait_until
from singletrack.errors import ScenarioError
from singletrack.realtime import protocol as pr
from singletrack.realtime.clock import LatenessStats, Pacer
from singletrack.realtime.cockpit import CockpitError, run_cockpit
from singletrack.realtime.log import read_log
from singletrack.realtime.replay import replay
from singletrack.realtime.server import Server, ServerConfig
from singletrack.scenario import scenario_from_dict
from singletrack.signals import INPUT_NAMES, OUTPUT_NAMES, U, Y

ROOT = Path(__file__).resolve().parents[1]
FLOOD_S = 10.0
#: The flood's datagrams per millisecond: fifty inputs for each step of the 1 kHz loop. (Sent
#: without a pause, one client kept two cores busy for the 10 s, the server's and its own.)
FLOOD_PER_MS = 50
# Independent header layout from docs/protocol.md: magic, version, kind, seq, flags, layout, count.
HEAD = struct.Struct("<4sHHIIII")
IN_FMT = struct.Struct("<4sHHIIII16d")  # 16 inputs: docs/protocol.md, 152 bytes
OUT_FMT = struct.Struct("<4sHHIIII46d")  # 46 outputs: docs/protocol.md, 392 bytes


# ----------------------------------------------------------------------------- helpers


@contextmanager
def server_process(*args):
    """``singletrack serve`` in its own process (the internal clock must not share our GIL)."""
    cmd = [sys.executable, "-m", "singletrack.cli", "serve", "--listen", "127.0.0.1:0", *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        m = re.search(r"listening on ([\d.]+):(\d+)", line)
        assert m, f"no listening line: {line!r} {proc.stderr.read() if proc.poll() is not None else ''}"
        proc.address = (m.group(1), int(m.group(2)))
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)


def stop_process(proc) -> str:
    proc.send_signal(signal.SIGTERM)
    out, _err = proc.communicate(timeout=20)
    assert proc.returncode == 0, _err
    return out


def client(timeout=2.0):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(timeout)
    return s


N_OUT = pr.N_OUT
VERSION = 4  # docs/protocol.md: sessions since 2 (init first); 3: outputs only while the owner talks; 4: road friction


def make_input(seq, u, flags=0):
    return IN_FMT.pack(b"STRK", VERSION, 1, seq, flags, pr.LAYOUT_CRC, 0, *u)


def default_inputs(**values):
    u = [0.0] * len(INPUT_NAMES)
    u[U.CONTACT_KEY] = 1.0
    for k, v in values.items():
        u[INPUT_NAMES.index(k)] = v
    return u


def read_output(sock):
    data = sock.recv(4096)
    assert len(data) == OUT_FMT.size
    f = OUT_FMT.unpack(data)
    return {
        "magic": f[0],
        "version": f[1],
        "kind": f[2],
        "seq": f[3],
        "flags": f[4],
        "layout": f[5],
        "count": f[6],
        "y": np.array(f[7:]),
    }


def init_datagram(seq, u0, **initial):
    vals = [
        float(initial.get(k, 0.0)) for k in ("vx_mps", "vy_mps", "yaw_rate_dps", "x_m", "y_m", "heading_deg", "gear")
    ]
    return struct.pack("<4sHHIIII23d", b"STRK", VERSION, 3, seq, 0, pr.LAYOUT_CRC, 0, *u0, *vals)


def handshake(sock, address, seq=1, **initial):
    """Init datagram (the session's handshake) and its ack; returns the ack."""
    sock.sendto(init_datagram(seq, default_inputs(), **initial), address)
    ack = sock.recv(4096)
    assert HEAD.unpack_from(ack)[2] == 4 and not HEAD.unpack_from(ack)[4] & 1, ack
    return ack


ROLLING = {
    # starts moving in 3rd, exercises the init datagram, throttle, steering, a reset
    # (rising edge at 1.5 s), key off and on again, and a road grade
    "name": "rolling",
    "duration_s": 3.0,
    "initial": {"vx_mps": 15.0, "gear": 3, "heading_deg": 30.0, "x_m": 5.0},
    "inputs": {
        "manual_gear_stick": 3,
        "throttle_pedal": [[0, 0.2], [1, 0.6]],
        "steering_wheel": [[0, 0], [0.5, 0.1], [2.5, -0.05]],
        "reset_button": [[0, 0], [1.5, 1], [1.6, 0]],
        "contact_key": [[0, 1], [2.0, 0], [2.3, 1]],
        "z_fr": [[0, 0], [3, 0.3]],
        "z_fl": [[0, 0], [3, 0.3]],
    },
}


# ----------------------------------------------------------------------------- protocol
def test_packet_layout_comes_from_the_signal_list():
    assert pr.INPUT_SIZE == 24 + 8 * len(INPUT_NAMES) == IN_FMT.size
    assert pr.OUTPUT_SIZE == 24 + 8 * len(OUTPUT_NAMES) == OUT_FMT.size
    u = np.arange(len(INPUT_NAMES), dtype=float) / 7.0
    assert pr.encode_input(9, u, pr.FLAG_SEQUENCED) == make_input(9, u, 1)
    rows = {(k, name): off for k, off, _s, _t, name in pr.layout_table()}
    for i, name in enumerate(OUTPUT_NAMES):
        assert rows[("output", name)] == 24 + 8 * i
    for i, name in enumerate(INPUT_NAMES):
        assert rows[("input", name)] == 24 + 8 * i


def test_docs_list_every_field_at_its_offset():
    text = (ROOT / "docs" / "protocol.md").read_text()
    for kind, offset, size, typ, name in pr.layout_table():
        if kind in ("input", "output"):
            assert re.search(rf"\|\s*{offset}\s*\|\s*{size}\s*\|\s*{re.escape(typ)}\s*\|\s*`{name}`", text), (
                kind,
                offset,
                name,
            )
    assert f"{pr.LAYOUT_CRC:#010x}" in text


def test_address_parsing_names_the_bad_value():
    assert pr.parse_address("127.0.0.1:5005") == ("127.0.0.1", 5005)
    assert pr.parse_address(":7") == ("127.0.0.1", 7)
    with pytest.raises(pr.AddressError, match="'host:x'"):
        pr.parse_address("host:x")
    with pytest.raises(pr.AddressError, match="70000"):
        pr.parse_address("h:70000")


def test_pacer_deadlines_never_drift():
    """Deadlines are t0 + k dt whatever the wake-ups did: a late tick is made up, not carried."""
    now = [100.0]
    rng = np.random.default_rng(1)

    def clock():
        return now[0]

    def sleep(s):
        now[0] += s + float(rng.uniform(0, 2e-3))  # oversleeps up to 2 ms

    pacer = Pacer(1e-3, spin_s=0.0, clock=clock, sleep=sleep)
    stats = LatenessStats(1e-3)
    for k in range(2000):
        stats.add(pacer.wait(k))
        now[0] += float(rng.uniform(0, 5e-4))  # the step's work
    # the last wake-up is within one oversleep of its absolute deadline: no accumulated drift
    assert 0.0 <= now[0] - (100.0 + 1999e-3) < 3e-3
    s = stats.summary()
    assert s["ticks"] == 2000 and s["max_us"] <= 2000.0 + 1e-6 and s["overruns"] > 0


# ----------------------------------------------------------------------------- lockstep
def test_lockstep_cockpit_equals_offline_run(tmp_path):
    sc = scenario_from_dict(ROLLING)
    ref = singletrack.simulate(sc)
    with server_thread() as srv:
        got = run_cockpit(sc, srv.address)
        assert srv.stats.steps == len(ref) and srv.stats.bad == 0
    assert np.array_equal(got.data, ref.data)  # bit for bit, NaN-free
    a, b = got.to_csv(tmp_path / "a" / "x.csv"), ref.to_csv(tmp_path / "b" / "x.csv")
    assert a.read_bytes() == b.read_bytes()


def test_cli_serve_and_cockpit_reproduce_run_byte_for_byte(tmp_path):
    with server_process("--clock", "external") as proc:
        host, port = proc.address
        env = dict(os.environ)
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "singletrack.cli",
                "cockpit",
                "reverse",
                "--server",
                f"{host}:{port}",
                "--out",
                str(tmp_path / "ck"),
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
        assert r.returncode == 0, r.stderr
        out = stop_process(proc)
    assert "0 bad" in out
    r = subprocess.run(
        [sys.executable, "-m", "singletrack.cli", "run", "reverse", "--quiet", "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "ck" / "reverse.csv").read_bytes() == (tmp_path / "run" / "reverse.csv").read_bytes()


def test_cockpit_names_a_server_that_is_not_there():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens on this port now
    with pytest.raises(CockpitError, match=rf"127.0.0.1:{port}: connection refused, nothing listens there"):
        run_cockpit("stop_and_go", ("127.0.0.1", port), timeout_s=0.05, patience_s=30.0)


def test_cockpit_refuses_the_speed_holding_driver():
    with pytest.raises(ScenarioError, match="target_speed_mps"):
        run_cockpit("parking", ("127.0.0.1", 9))  # refused before anything is sent


def test_cockpit_refuses_a_server_with_another_variant_or_step():
    with server_thread(variant="thesis") as srv:
        with pytest.raises(CockpitError, match="variant"):
            run_cockpit("stop_and_go", srv.address)
    with server_thread(dt=0.002) as srv:
        with pytest.raises(CockpitError, match="dt = 0.002"):
            run_cockpit("stop_and_go", srv.address)


def test_cockpit_warns_about_other_model_code_and_replay_notes_it(tmp_path, caplog):
    log = tmp_path / "c.csv"
    sc = scenario_from_dict(dict(ROLLING, duration_s=0.1))
    with server_thread(log=str(log)) as srv:
        srv.code = b"\x01" * 8  # as a server of another version would answer
        with caplog.at_level("WARNING", logger="singletrack.realtime"):
            run_cockpit(sc, srv.address)
    assert "other model code" in caplog.text
    text = log.read_text().replace(pr.model_digest().hex(), "0101010101010101")
    log.write_text(text)
    rep = replay(log)
    assert rep.code_changed and rep.identical  # same code really ran: still bit for bit


FLAG_HOLD = 1 << 1  # docs/protocol.md: input bit 1 (pause)
FLAG_HELD = 1 << 6  # output bit 6: no step was taken, the last row again


def test_a_held_input_takes_no_step_and_answers_the_last_row():
    assert (pr.FLAG_HOLD, pr.FLAG_HELD) == (FLAG_HOLD, FLAG_HELD)
    with server_thread() as srv:
        s = client()
        handshake(s, srv.address)
        u = default_inputs(throttle_pedal=0.3)
        s.sendto(make_input(1, u), srv.address)
        first = read_output(s)
        s.sendto(make_input(2, u, FLAG_HOLD), srv.address)
        held = read_output(s)
        assert held["seq"] == 2 and held["flags"] & FLAG_HELD and np.array_equal(held["y"], first["y"])
        s.sendto(make_input(3, u), srv.address)
        nxt = read_output(s)
        assert not nxt["flags"] & FLAG_HELD
        assert nxt["y"][Y.TIME_S] - first["y"][Y.TIME_S] == pytest.approx(1e-3)  # one step, not two
        assert srv.stats.steps == 2 and srv.stats.held_ticks == 1
        s.close()


def test_internal_clock_holds_the_car_while_held_inputs_come_and_not_after():
    with server_thread(clock="internal", timeout_ms=100) as srv:
        s = client()
        handshake(s, srv.address, vx_mps=10.0, gear=3)
        u = default_inputs(manual_gear_stick=3, throttle_pedal=0.2)
        s.sendto(make_input(1, u), srv.address)
        wait_until(lambda: srv.stats.steps > 20, 10.0, "steps")
        s.sendto(make_input(2, u, FLAG_HOLD), srv.address)
        wait_until(lambda: srv.stats.held_ticks > 0, 10.0, "a held tick")
        steps, lost = srv.stats.steps, srv.stats.lost_steps  # a tick before input 1 may be a safe-stop step
        for seq in range(3, 30):  # held inputs every 10 ms: no step, no watchdog
            s.sendto(make_input(seq, u, FLAG_HOLD), srv.address)
            time.sleep(0.01)
        assert srv.stats.steps == steps and srv.stats.lost_steps == lost
        outs = []
        while True:
            try:
                outs.append(read_output(s))
            except TimeoutError:
                break
            if outs[-1]["flags"] & FLAG_HELD and len(outs) > 100:
                break
        held = [o for o in outs if o["flags"] & FLAG_HELD]
        assert len(held) > 50 and len({o["y"][Y.TIME_S] for o in held}) == 1
        # the held inputs stop: after the watchdog's timeout the pause ends and the safe stop runs
        wait_until(lambda: srv.stats.lost_steps > 0, 10.0, "the watchdog after the held inputs stop")
        # the server counts the lost step just before it takes it: wait for the step, not a race
        wait_until(lambda: srv.stats.steps > steps, 10.0, "the safe stop's steps")
        s.close()


def test_sequenced_repeat_is_answered_without_a_second_step():
    with server_thread() as srv:
        s = client()
        handshake(s, srv.address)
        u = default_inputs(throttle_pedal=0.3)
        for seq in (5, 6):
            s.sendto(make_input(seq, u, pr.FLAG_SEQUENCED), srv.address)
            first = read_output(s)
        s.sendto(make_input(6, u, pr.FLAG_SEQUENCED), srv.address)  # "lost answer": ask again
        again = read_output(s)
        assert again["seq"] == 6 and again["flags"] & pr.FLAG_REPEAT
        assert np.array_equal(again["y"], first["y"])
        s.sendto(make_input(9, u, pr.FLAG_SEQUENCED), srv.address)  # gap: dropped, counted
        s.sendto(make_input(7, u, pr.FLAG_SEQUENCED), srv.address)
        nxt = read_output(s)
        assert nxt["seq"] == 7 and nxt["count"] == 1 and nxt["y"][Y.TIME_S] == pytest.approx(2e-3)
        assert srv.stats.steps == 3 and srv.stats.bad_by_reason["sequence"] == 1
        s.close()


# ----------------------------------------------------------------------------- bad datagrams
def _bad_datagrams():
    """(reason key, datagram) for every way a datagram can be wrong."""
    good = list(default_inputs(throttle_pedal=0.5))

    def with_value(i, v):
        u = list(good)
        u[i] = v
        return make_input(1, u)

    return [
        ("size", b"\x00" * 7),  # shorter than a header
        ("size", make_input(1, good)[:-8]),  # one value missing
        ("magic", b"XXXX" + make_input(1, good)[4:]),
        ("version", struct.pack("<4sHHIIII16d", b"STRK", 1, 1, 1, 0, pr.LAYOUT_CRC, 0, *good)),  # a v1 client
        ("version", struct.pack("<4sHHIIII14d", b"STRK", 3, 1, 1, 0, pr.LAYOUT_CRC, 0, *good[:14])),  # a v3 client
        ("layout", struct.pack("<4sHHIIII16d", b"STRK", VERSION, 1, 1, 0, pr.LAYOUT_CRC ^ 1, 0, *good)),
        ("kind", struct.pack("<4sHHIIII16d", b"STRK", VERSION, 9, 1, 0, pr.LAYOUT_CRC, 0, *good)),
        (
            "kind",
            struct.pack(f"<4sHHIIII{pr.N_OUT}d", b"STRK", VERSION, 2, 1, 0, pr.LAYOUT_CRC, 0, *([0.0] * pr.N_OUT)),
        ),
        ("value", with_value(U.THROTTLE_PEDAL, math.nan)),
        ("value", with_value(U.STEERING_WHEEL, math.inf)),
        ("value", with_value(U.BRAKE_PEDAL, 1.5)),
        ("value", with_value(U.MANUAL_GEAR_STICK, 2.5)),  # not a whole gear
        ("value", with_value(U.Z_FL, -math.inf)),
        ("value", with_value(U.ROAD_FRICTION_REAR, 0.005)),  # between 0 (the vehicle's) and 0.01
        ("value", with_value(U.ROAD_FRICTION_FRONT, -1.0)),
    ]


def test_1e5_malformed_datagrams_are_dropped_and_counted_exactly():
    bad = _bad_datagrams()
    expected = {}
    n_rounds, per_round = 1000, 100
    with server_thread() as srv:
        s = client()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        handshake(s, srv.address)
        good = default_inputs(throttle_pedal=0.2)
        total = 0
        for r in range(n_rounds):
            for i in range(per_round):
                key, data = bad[(r * per_round + i) % len(bad)]
                s.sendto(data, srv.address)
                expected[key] = expected.get(key, 0) + 1
            total += per_round
            s.sendto(make_input(r + 1, good), srv.address)  # in order on loopback: answered after the bad ones
            out = read_output(s)
            assert out["seq"] == r + 1 and out["count"] == total and out["flags"] & pr.FLAG_BAD_INPUT
        assert total == 100_000
        assert srv.stats.bad == total and dict(srv.stats.bad_by_reason) == expected
        assert srv.stats.steps == n_rounds  # every valid datagram stepped once, no bad one did
        assert out["y"][Y.TIME_S] == pytest.approx((n_rounds - 1) * 1e-3)
        assert np.all(np.isfinite(out["y"]))
        s.close()


# ----------------------------------------------------------------------------- internal clock
def _drain(sock, outputs):
    while True:
        try:
            data = sock.recv(4096)
        except (TimeoutError, BlockingIOError):
            return
        if len(data) != OUT_FMT.size:  # the init-ack
            continue
        f = OUT_FMT.unpack(data)
        outputs.append((f[3], f[4], f[6], np.array(f[7:])))


def test_input_loss_safe_stop_and_recovery_then_replay(tmp_path):
    log = tmp_path / "wd.csv"
    with server_process("--clock", "internal", "--timeout-ms", "100", "--log", str(log)) as proc:
        s = client()
        s.setblocking(False)
        outs = []
        u = default_inputs(manual_gear_stick=3, throttle_pedal=0.3)
        s.sendto(init_datagram(1, u, vx_mps=12.0, gear=3), proc.address)
        seq = 1
        t_end = time.monotonic() + 0.4
        while time.monotonic() < t_end:  # the cockpit drives for a while
            seq += 1
            s.sendto(make_input(seq, u), proc.address)
            time.sleep(0.005)
            _drain(s, outs)
        last_driven = seq
        # no inputs: the watchdog must stop the car; wait until it is at rest for a while (the
        # keepalives are no inputs: they only keep the outputs coming)
        rest_since = None
        t_limit = time.monotonic() + 20.0
        while time.monotonic() < t_limit:
            s.sendto(pr.encode_keepalive(seq), proc.address)
            time.sleep(0.02)
            _drain(s, outs)
            if outs and outs[-1][3][Y.VX_MPS] == 0.0:
                rest_since = rest_since or time.monotonic()
                if time.monotonic() - rest_since > 0.3:
                    break
        assert rest_since is not None, "the car did not stop under the watchdog"
        n_lost = len(outs)
        # control returns with the next valid datagram
        u2 = default_inputs(manual_gear_stick=0, clutch_pedal=1.0)
        for _ in range(20):
            seq += 1
            s.sendto(make_input(seq, u2), proc.address)
            time.sleep(0.005)
            _drain(s, outs)
        out = stop_process(proc)
        s.close()
    # (a loaded machine may also pause this client for > 100 ms while it drives: only the
    # episode after the last driven input is the one under test)
    lost = [o for o in outs[:n_lost] if o[1] & pr.FLAG_INPUT_LOST and o[0] == last_driven]
    assert lost, "input-lost flag never set"
    vx = np.array([o[3][Y.VX_MPS] for o in lost])
    assert vx[0] > 5.0 and vx[-1] == 0.0 and np.all(vx >= 0.0)  # stopped at exactly 0, never backwards
    # braking only slows the car, once the rear tyres' drive deflection has relaxed (wheel spin
    # states: the drive force F fades over sigma / u, at most F sigma / (m u) < 0.05 m/s more)
    k = int(np.argmax(vx))
    assert vx[k] <= vx[0] + 0.05
    assert np.all(np.diff(vx[k:]) <= 1e-9)
    back = [o for o in outs[n_lost:] if o[0] > last_driven]
    assert back and not back[-1][1] & pr.FLAG_INPUT_LOST
    assert back[-1][3][Y.BRAKE_FORCE_N] == 0.0  # the cockpit's brake (0) applies again
    assert int(re.search(r"(\d+) input-loss events", out).group(1)) >= 1
    # the log holds the watchdog's inputs: throttle 0, clutch pressed, brake ramped in up to the hold value
    rl = read_log(log)
    data = rl.segments[-1].data
    flags = data[:, 2].astype(int)
    w = data[((flags & pr.FLAG_INPUT_LOST) != 0) & (data[:, 1] == last_driven)]
    inputs = w[:, 3 : 3 + len(INPUT_NAMES)]
    assert np.all(inputs[:, U.THROTTLE_PEDAL] == 0.0) and np.all(inputs[:, U.CLUTCH_PEDAL] == 1.0)
    brake = inputs[:, U.BRAKE_PEDAL]
    assert brake.max() == pytest.approx(0.8) and np.all(np.diff(brake[: int(np.argmax(brake)) + 1]) >= 0)
    # and replaying it gives the logged outputs bit for bit
    rep = replay(log)
    assert rep.rows == rl.n_rows > 0 and rep.identical, rep.first_mismatch


def test_flood_of_valid_datagrams_for_10_s():
    with server_process("--clock", "internal", "--quiet") as proc:
        s = client()
        s.setblocking(False)
        outs = []
        s.settimeout(30)
        handshake(s, proc.address)
        s.setblocking(False)
        u = default_inputs(throttle_pedal=0.1)
        sent = 0
        t_end = time.monotonic() + FLOOD_S
        while time.monotonic() < t_end:
            for _ in range(FLOOD_PER_MS):
                sent += 1
                try:
                    s.sendto(make_input(sent, u), proc.address)
                except BlockingIOError:
                    pass
            _drain(s, outs)
            time.sleep(0.001)
        final = sent + 1
        got_final = None
        for _ in range(200):  # the loop is alive and answers the newest input
            s.sendto(make_input(final, default_inputs(brake_pedal=0.5)), proc.address)
            time.sleep(0.01)
            _drain(s, outs)
            got_final = next((o for o in outs if o[0] == final), None)
            if got_final:
                break
        assert proc.poll() is None
        out = stop_process(proc)
        s.close()
    assert got_final is not None and not got_final[1] & pr.FLAG_INPUT_LOST
    m = re.search(r"(\d+) steps, (\d+) datagrams in, (\d+) out, (\d+) bad", out)
    steps, n_in, n_out, n_bad = map(int, m.groups())
    assert n_bad == 0 and 0 < n_in <= sent + 201 and 0 < n_out <= steps  # outputs from the handshake on
    seqs = np.array([o[0] for o in outs])
    assert np.all(np.diff(seqs) >= 0)  # the newest input wins, never an older one
    times = np.array([o[3][Y.TIME_S] for o in outs])
    assert np.all(np.diff(times) > 0)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_log_survives_kill_9_and_replays(tmp_path, suffix):
    log = tmp_path / f"k9{suffix}"
    with server_process("--clock", "external", "--log", str(log), "--quiet") as proc:
        s = client()
        u = default_inputs(manual_gear_stick=1, throttle_pedal=0.4)
        s.sendto(init_datagram(1, u, vx_mps=3.0, gear=1), proc.address)
        s.recv(4096)
        for seq in range(2, 2002):
            s.sendto(make_input(seq, u, pr.FLAG_SEQUENCED), proc.address)
            read_output(s)
        time.sleep(1.2)  # older than a second: must be on disk by now
        for seq in range(2002, 2502):
            s.sendto(make_input(seq, u, pr.FLAG_SEQUENCED), proc.address)
            read_output(s)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        s.close()
    rl = read_log(log)
    assert 2000 <= rl.n_rows <= 2500
    seqs = rl.segments[-1].data[:, 1]
    assert np.array_equal(seqs, np.arange(2, 2 + rl.n_rows))
    rep = replay(log)
    assert rep.identical and rep.rows == rl.n_rows
    if suffix == ".parquet":
        return
    r = subprocess.run(
        [sys.executable, "-m", "singletrack.cli", "replay", str(log), "--out", str(tmp_path / "rp")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0 and "identical" in r.stdout, r.stdout + r.stderr
    assert singletrack.Result.from_csv(tmp_path / "rp" / "k9.csv").data.shape == (rl.n_rows, len(OUTPUT_NAMES))


def test_parquet_log_round_trip(tmp_path):
    log = tmp_path / "run.parquet"
    sc = scenario_from_dict(dict(ROLLING, duration_s=0.5))
    with server_thread(log=str(log)) as srv:
        got = run_cockpit(sc, srv.address)
    rep = replay(log)
    assert rep.identical and rep.rows == len(got)
    assert np.array_equal(rep.result.data, got.data)


# ----------------------------------------------------------------------------- OutSim / OutGauge
# Written here from Live for Speed's InSim.txt, independently of singletrack.realtime.outsim.
def parse_outsim(data):
    assert len(data) in (64, 68)
    d = {
        "time": struct.unpack_from("<I", data, 0)[0],
        "angvel": struct.unpack_from("<3f", data, 4),
        "heading": struct.unpack_from("<f", data, 16)[0],
        "pitch": struct.unpack_from("<f", data, 20)[0],
        "roll": struct.unpack_from("<f", data, 24)[0],
        "accel": struct.unpack_from("<3f", data, 28),
        "vel": struct.unpack_from("<3f", data, 40),
        "pos": struct.unpack_from("<3i", data, 52),
    }
    d["id"] = struct.unpack_from("<i", data, 64)[0] if len(data) == 68 else None
    return d


def parse_outgauge(data):
    assert len(data) in (92, 96)
    d = {
        "time": struct.unpack_from("<I", data, 0)[0],
        "car": data[4:8],
        "flags": struct.unpack_from("<H", data, 8)[0],
        "gear": data[10],
        "plid": data[11],
    }
    (d["speed"], d["rpm"], d["turbo"], d["engtemp"], d["fuel"], d["oilpressure"], d["oiltemp"]) = struct.unpack_from(
        "<7f", data, 12
    )
    d["dashlights"], d["showlights"] = struct.unpack_from("<2I", data, 40)
    d["throttle"], d["brake"], d["clutch"] = struct.unpack_from("<3f", data, 48)
    d["display1"], d["display2"] = data[60:76], data[76:92]
    d["id"] = struct.unpack_from("<i", data, 92)[0] if len(data) == 96 else None
    return d


def test_outsim_and_outgauge_decoded_by_an_independent_parser():
    os_sock, og_sock = client(), client()
    with server_thread(
        outsim=os_sock.getsockname(), outgauge=og_sock.getsockname(), outsim_hz=1000.0, outgauge_hz=500.0, outsim_id=7
    ) as srv:
        s = client()
        u = default_inputs(
            manual_gear_stick=2,
            throttle_pedal=0.5,
            brake_pedal=0.1,
            handbrake=0.2,
            steering_wheel=0.2,
            z_fr=0.1,
            z_fl=0.1,
        )
        s.sendto(init_datagram(1, u, vx_mps=8.0, gear=2, heading_deg=40.0, x_m=10.0, y_m=-20.0), srv.address)
        s.recv(4096)
        rows = []
        for seq in range(2, 12):
            s.sendto(make_input(seq, u, pr.FLAG_SEQUENCED), srv.address)
            rows.append(read_output(s)["y"])
        sims = [parse_outsim(os_sock.recv(4096)) for _ in range(10)]
        gauges = [parse_outgauge(og_sock.recv(4096)) for _ in range(5)]
        s.close()
    os_sock.close()
    og_sock.close()
    for k in (0, 9):
        y, m = rows[k], sims[k]
        psi = math.radians(y[Y.HEADING_DEG])
        assert m["time"] == round(y[Y.TIME_S] * 1000) and m["id"] == 7
        # LFS heading: 0 faces +Y (north), anticlockwise: our heading measured from +x
        assert m["heading"] == pytest.approx(psi - math.pi / 2, abs=1e-6)
        fwd = (-math.sin(m["heading"]), math.cos(m["heading"]))  # the car's nose in LFS X, Y
        assert fwd == pytest.approx((math.cos(psi), math.sin(psi)), abs=1e-6)
        vx, vy = y[Y.VX_MPS], y[Y.VY_MPS]
        assert m["vel"][0] * fwd[0] + m["vel"][1] * fwd[1] == pytest.approx(vx, rel=1e-5)
        assert math.hypot(m["vel"][0], m["vel"][1]) == pytest.approx(math.hypot(vx, vy), rel=1e-5)
        assert m["accel"][0] * fwd[0] + m["accel"][1] * fwd[1] == pytest.approx(y[Y.AX_MPS2], rel=1e-4, abs=1e-4)
        assert m["angvel"][2] == pytest.approx(math.radians(y[Y.YAW_RATE_DPS]), rel=1e-5, abs=1e-7)
        assert m["pos"][0] == round(y[Y.X_M] * 65536) and m["pos"][1] == round(y[Y.Y_M] * 65536)
        # front 0.1 m up over the wheelbase: nose-up pitch (LFS: anticlockwise about the right axis)
        wheelbase = srv.sim.vehicle.get("body.wheelbase_m")
        assert m["pitch"] == pytest.approx(math.atan2(0.1, wheelbase), rel=1e-5)
        assert m["roll"] == pytest.approx(0.0, abs=1e-7)
    for j, g in enumerate(gauges):
        y = rows[2 * j]  # every second step at 500 Hz
        assert g["time"] == round(y[Y.TIME_S] * 1000) and g["id"] is None
        assert g["gear"] == 3  # LFS: R 0, N 1, 1st 2, 2nd 3
        assert g["rpm"] == pytest.approx(y[Y.ENGINE_SPEED_RPM], rel=1e-6)
        assert g["speed"] == pytest.approx(abs(y[Y.VX_MPS]), rel=1e-6)
        assert (g["throttle"], g["brake"], g["clutch"]) == pytest.approx((0.5, 0.1, 0.0))
        assert g["showlights"] & (1 << 2) and g["dashlights"] & (1 << 2)  # handbrake light
        assert g["car"][3:] == b"\0"


# ----------------------------------------------------------------------------- command line
@pytest.mark.parametrize(
    "args, words",
    [
        (["serve", "--clock", "sundial"], "invalid choice"),
        (["serve", "--listen", "localhost:notaport"], "notaport"),
        (["serve", "--timeout-ms", "-5"], "-5"),
        (["replay", "/nonexistent/log.csv"], "no such file"),
    ],
)
def test_cli_bad_arguments_exit_2_with_one_line(args, words):
    r = subprocess.run([sys.executable, "-m", "singletrack.cli", *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_server_settings_are_checked_with_the_value_named():
    with pytest.raises(singletrack.SingletrackError, match="rt_priority = 120"):
        Server(ServerConfig(listen=("127.0.0.1", 0), rt_priority=120))
    with pytest.raises(singletrack.SingletrackError, match="never spin long"):
        Server(ServerConfig(listen=("127.0.0.1", 0), rt_priority=10, spin_us=900))
    with pytest.raises(singletrack.SingletrackError, match="outsim_hz = 5000"):
        Server(ServerConfig(listen=("127.0.0.1", 0), outsim_hz=5000.0))
    with pytest.raises(singletrack.SingletrackError, match="cannot bind"):
        Server(ServerConfig(listen=("192.0.2.1", 0)))  # TEST-NET address: not ours


def test_cockpit_streams_to_an_internal_clock_server():
    sc = scenario_from_dict(dict(ROLLING, duration_s=1.0))
    with server_process("--clock", "internal", "--quiet") as proc:
        got = run_cockpit(sc, proc.address)
        stop_process(proc)
    t = got["time_s"]
    assert len(got) > 0 and t[0] >= 0.0 and np.all(np.diff(t) > 0)  # one row per server tick, in order
    assert np.all(np.isfinite(got.data))
    assert got["gear"][-1] == 3 and got["vx_mps"][-1] > 10.0  # the init's rolling start in 3rd took effect


def test_replay_reports_a_tampered_log_row(tmp_path):
    log = tmp_path / "t.csv"
    sc = scenario_from_dict(dict(ROLLING, duration_s=0.2))
    with server_thread(log=str(log)) as srv:
        run_cockpit(sc, srv.address)
    assert replay(log).identical
    lines = log.read_text().split("\n")
    header = next(i for i, line in enumerate(lines) if line.startswith("wall_s,"))
    col = ("wall_s", "seq", "flags", *INPUT_NAMES, *OUTPUT_NAMES).index("engine_speed_rpm")
    fields = lines[header + 50].split(",")
    fields[col] = repr(float(fields[col]) * (1 + 1e-15) + 1e-12)  # a last-bit change
    lines[header + 50] = ",".join(fields)
    log.write_text("\n".join(lines))
    rep = replay(log)
    assert not rep.identical and rep.mismatches == 1 and "engine_speed_rpm" in rep.first_mismatch


def test_internal_clock_loop_keeps_running_through_malformed_datagrams():
    bad = _bad_datagrams()
    with server_process("--clock", "internal", "--quiet") as proc:
        s = client()
        handshake(s, proc.address)
        n = 0
        for _burst in range(100):
            for _ in range(50):
                s.sendto(bad[n % len(bad)][1], proc.address)
                n += 1
            time.sleep(0.002)
        good = None
        for seq in range(2, 200):  # the loop is alive and answers valid input with the exact count
            s.sendto(make_input(seq, default_inputs(throttle_pedal=0.1)), proc.address)
            out = read_output(s)
            while out["seq"] != seq:
                out = read_output(s)
            if not out["flags"] & pr.FLAG_INPUT_LOST:
                good = out
                break
        out_text = stop_process(proc)
        s.close()
    assert good is not None and good["count"] == n == 5000
    expected = {}
    for i in range(n):
        expected[bad[i % len(bad)][0]] = expected.get(bad[i % len(bad)][0], 0) + 1
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(expected.items()))
    assert f"5000 bad ({reasons})" in out_text
