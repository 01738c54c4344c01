"""UDP hardening of the server (issue #24, items 3, 6 and 11): no amplification (outputs only to an
owner that keeps talking, nothing larger than the request to anyone else), never a non-finite
value on the wire, and ``serve --send`` paired with ``cockpit``."""

from __future__ import annotations

import logging
import socket
import struct
import time
import zlib

import numpy as np
import pytest

from realtime_helpers import client_socket, server_thread, wait_until
from singletrack.realtime import protocol as pr
from singletrack.realtime.cockpit import cockpit_to_csv
from singletrack.realtime.motion_hook import CUE_SIZE, KIND_CUE, decode_cue
from singletrack.signals import INPUT_NAMES, INPUTS, OUTPUT_NAMES, OUTPUTS, U, Y


def _u(**kw) -> np.ndarray:
    u = np.zeros(len(INPUT_NAMES))
    u[U.CONTACT_KEY] = 1.0
    for k, v in kw.items():
        u[INPUT_NAMES.index(k)] = v
    return u


def _collect(sock: socket.socket, quiet_s: float, limit_s: float = 20.0) -> list[bytes]:
    """Every datagram until none has come for ``quiet_s`` (``limit_s`` is only a hang guard)."""
    got: list[bytes] = []
    sock.settimeout(0.02)
    t_end = time.monotonic() + limit_s
    last = time.monotonic()
    while time.monotonic() < t_end and time.monotonic() - last < quiet_s:
        try:
            got.append(sock.recv(4096))
            last = time.monotonic()
        except TimeoutError:
            pass
    return got


def _handshake(sock, srv, seq=1, flags=0, **initial) -> pr.Header:
    sock.sendto(pr.encode_init(seq, _u(), initial, flags), srv.address)
    sock.settimeout(10.0)
    head = pr.decode_header(sock.recv(4096))
    assert head.kind == pr.KIND_INIT_ACK and not head.flags & pr.FLAG_REJECTED
    return head


def _all_finite(datagrams) -> bool:
    for d in datagrams:
        head = pr.decode_header(d)
        if head.kind == pr.KIND_OUTPUT and not np.all(np.isfinite(pr.output_values(bytearray(d)))):
            return False
        if head.kind == KIND_CUE and not np.all(np.isfinite(decode_cue(bytearray(d))[1])):
            return False
    return True


# ------------------------------------------------------------------------- amplification
def test_an_init_followed_by_silence_brings_back_only_its_ack():
    """The reported case: one 208-byte init (from any address, forged or not), then nothing."""
    with server_thread(clock="internal") as srv:
        victim = client_socket()
        victim.sendto(pr.encode_init(1, _u()), srv.address)
        got = _collect(victim, quiet_s=1.0)
        # the server steps on meanwhile: wait for 100 steps (later on a loaded machine), then
        # for anything those steps might still have sent
        wait_until(lambda: srv.stats.steps > 100, 30.0, "100 steps of the internal clock")
        got += _collect(victim, quiet_s=0.2)
        steps = srv.stats.steps
        victim.close()
    assert [pr.decode_header(d).kind for d in got] == [pr.KIND_INIT_ACK]
    assert sum(len(d) for d in got) <= pr.INIT_SIZE
    assert steps > 100  # the server was stepping all along; it just sent nothing


def test_outputs_to_a_silent_owner_stop_after_the_grace_and_resume_when_it_talks():
    grace_s = 0.2
    grace_steps = round(grace_s / 0.001)
    with server_thread(clock="internal", stream_grace_s=grace_s, timeout_ms=50.0) as srv:
        s = client_socket()
        _handshake(s, srv)
        seq = 2
        for _ in range(50):
            s.sendto(pr.encode_input(seq, _u(throttle_pedal=0.3)), srv.address)
            seq += 1
            time.sleep(0.002)
        last = seq - 1
        got = _collect(s, quiet_s=0.5)  # the client is silent from here on
        unsent = srv.stats.unsent_quiet
        s.sendto(pr.encode_input(seq, _u()), srv.address)  # it talks again: the stream resumes
        again = _collect(s, quiet_s=0.5)
        s.close()
    heads = [pr.decode_header(d) for d in got]
    assert {h.kind for h in heads} == {pr.KIND_OUTPUT}
    after_last = [h for h in heads if h.seq == last]
    # the step that applied the last input and the grace after it, never more
    assert 1 <= len(after_last) <= grace_steps + 1
    assert any(h.flags & pr.FLAG_INPUT_LOST for h in after_last)  # the client still saw the safe stop
    assert unsent > 0  # the server kept stepping (the watchdog) without sending
    assert 1 <= sum(1 for d in again if pr.decode_header(d).seq == seq) <= grace_steps + 1


def test_a_keepalive_keeps_the_outputs_coming_without_taking_control():
    with server_thread(clock="internal", stream_grace_s=0.3, timeout_ms=50.0) as srv:
        s = client_socket()
        _handshake(s, srv)
        s.sendto(pr.encode_input(2, _u(throttle_pedal=1.0)), srv.address)
        end_step = srv.stats.steps + 1000
        got: list[bytes] = []
        s.settimeout(0.01)
        next_keepalive = 0.0
        t_guard = time.monotonic() + 30.0
        while srv.stats.steps < end_step and time.monotonic() < t_guard:
            if time.monotonic() >= next_keepalive:
                s.sendto(pr.encode_keepalive(3), srv.address)
                next_keepalive = time.monotonic() + pr.KEEPALIVE_EVERY_S * 0.5
            try:
                got.append(s.recv(4096))
            except TimeoutError:
                pass
        keepalives = srv.stats.keepalives
        s.close()
    heads = [pr.decode_header(d) for d in got if pr.decode_header(d).kind == pr.KIND_OUTPUT]
    assert keepalives >= 3
    assert len(heads) > 500  # well beyond the 300-step grace of the one input
    assert heads[-1].flags & pr.FLAG_INPUT_LOST  # a keepalive is no input: the watchdog holds the car


def test_strangers_never_get_more_bytes_than_they_sent():
    with server_thread() as srv:
        stranger = client_socket()
        requests = [pr.encode_bye(5), pr.encode_keepalive(6), pr.encode_input(7, _u()), pr.encode_init(8, _u())]
        for data in requests[:3]:  # no session yet (an init would open one)
            stranger.sendto(data, srv.address)
            for answer in _collect(stranger, quiet_s=0.2):
                assert len(answer) <= len(data)
        owner = client_socket()
        _handshake(owner, srv)
        answers = {}
        for data in requests:  # another client owns the session
            stranger.sendto(data, srv.address)
            answers[pr.decode_header(data).kind] = _collect(stranger, quiet_s=0.2)
        refused = srv.stats.refused
        stranger.close()
        owner.close()
    assert answers[pr.KIND_BYE] == [] and answers[pr.KIND_KEEPALIVE] == []  # 24 bytes in: nothing back
    for kind in (pr.KIND_INPUT, pr.KIND_INIT):
        assert [pr.decode_header(d).kind for d in answers[kind]] == [pr.KIND_REFUSED]
        assert len(answers[kind][0]) == pr.REFUSAL_SIZE < pr.SIZE_OF_KIND[kind]
    assert refused == 7  # every one counted, answered or not


# ------------------------------------------------------------------------- no NaN on the wire
def _nan_at(srv, steps: set[int], name="vx_mps"):
    """Make the server's own Simulator give a non-finite output at the given step numbers
    (1-based), as a model fault would; other steps are the real ones."""
    real = srv.sim.step_array
    col = OUTPUT_NAMES.index(name)
    count = [0]

    def step_array(u, out):
        real(u, out)
        count[0] += 1
        if count[0] in steps:
            out[col] = np.nan
            srv.sim.x[:] = np.nan  # the state is gone too
        return out

    srv.sim.step_array = step_array


def test_external_clock_a_non_finite_step_is_answered_with_the_car_reset_to_rest(caplog):
    caplog.set_level(logging.ERROR, logger="singletrack.realtime")
    with server_thread() as srv:
        _nan_at(srv, {20})
        s = client_socket()
        _handshake(s, srv, vx_mps=10.0, gear=2, x_m=3.0)
        answers = []
        for seq in range(2, 40):
            s.sendto(pr.encode_input(seq, _u(throttle_pedal=0.5, manual_gear_stick=2), pr.FLAG_SEQUENCED), srv.address)
            answers.append(s.recv(4096))
            if seq == 21:  # the answer to the bad step was lost: asked again
                s.sendto(pr.encode_input(seq, _u(), pr.FLAG_SEQUENCED), srv.address)
                answers.append(s.recv(4096))
        stats = srv.stats
        s.close()
    assert _all_finite(answers)
    heads = [pr.decode_header(d) for d in answers]
    reset = [i for i, h in enumerate(heads) if h.flags & pr.FLAG_SAFE_RESET]
    assert [heads[i].seq for i in reset] == [21]  # the 20th step after the init
    y = pr.output_values(bytearray(answers[reset[0]]))
    before = pr.output_values(bytearray(answers[reset[0] - 1]))
    assert y[Y.VX_MPS] == 0.0 and y[Y.VY_MPS] == 0.0 and y[Y.YAW_RATE_DPS] == 0.0  # at rest
    assert y[Y.X_M] == pytest.approx(before[Y.X_M], abs=1e-9)  # where it last was
    assert heads[reset[0] + 1].flags & pr.FLAG_REPEAT and heads[reset[0] + 1].seq == 21
    assert y[Y.TIME_S] == pytest.approx(before[Y.TIME_S] + 0.001, abs=1e-12)  # in the bad row's time slot
    assert stats.unsafe_events == 1 and stats.unsafe_steps == 1 and stats.steps == 38
    assert "non-finite values: 1 steps in 1 events" in srv.format_summary(srv.summary())
    lines = [r for r in caplog.records if "not finite" in r.getMessage()]
    assert len(lines) == 1 and "vx_mps = nan" in lines[0].getMessage() and "time 0.019 s" in lines[0].getMessage()


def test_internal_clock_a_run_of_non_finite_steps_sends_none_logs_once_and_the_server_goes_on(caplog):
    caplog.set_level(logging.ERROR, logger="singletrack.realtime")
    with server_thread(clock="internal", motion="") as srv:
        _nan_at(srv, set(range(100, 400)), name="engine_speed_rpm")
        s = client_socket()
        _handshake(s, srv)
        got: list[bytes] = []
        s.settimeout(0.01)
        seq = 2
        while srv.stats.steps < 800:
            s.sendto(pr.encode_input(seq, _u(throttle_pedal=0.2)), srv.address)
            seq += 1
            try:
                while True:
                    got.append(s.recv(4096))
            except TimeoutError:
                pass
        stats = srv.stats
        s.close()
    assert _all_finite(got)
    kinds = [pr.decode_header(d).kind for d in got]
    # outputs and cues before and after the fault (a loaded machine may drop or merge some)
    times = [pr.output_values(bytearray(d))[0] for d in got if pr.decode_header(d).kind == pr.KIND_OUTPUT]
    assert min(times) < 0.099 and max(times) > 0.4, (min(times), max(times))
    assert kinds.count(KIND_CUE) > 0
    assert all(len(d) in (pr.OUTPUT_SIZE, CUE_SIZE) for d in got)
    assert stats.unsafe_events == 1 and stats.unsafe_steps == 300
    assert len([r for r in caplog.records if "not finite" in r.getMessage()]) == 1


def test_a_non_finite_cue_is_not_sent_and_the_cue_starts_again(caplog):
    caplog.set_level(logging.ERROR, logger="singletrack.realtime")
    with server_thread(motion="") as srv:
        real = srv.cue.cue.step
        calls = [0]

        def step(y):
            row = real(y)
            calls[0] += 1
            if calls[0] in (5, 6, 7):
                row = row.copy()
                row[3] = np.inf
            return row

        srv.cue.cue.step = step
        s = client_socket()
        _handshake(s, srv)
        got = []
        for seq in range(2, 12):
            s.sendto(pr.encode_input(seq, _u()), srv.address)
            got += _collect(s, quiet_s=0.1)
        stats = srv.stats
        s.close()
    assert _all_finite(got)
    cues = [d for d in got if pr.decode_header(d).kind == KIND_CUE]
    assert len(cues) == 10 - 3 and sum(1 for d in got if pr.decode_header(d).kind == pr.KIND_OUTPUT) == 10
    assert stats.unsafe_cues == 3 and stats.unsafe_events == 0
    assert len([r for r in caplog.records if "motion cue" in r.getMessage()]) == 1


# ------------------------------------------------------------------------- serve --send + cockpit
SHORT = """
name = "short"
duration_s = 0.3
dt_s = 0.001

[inputs]
throttle_pedal = 0.2
"""


def test_cockpit_against_an_internal_clock_server_with_send_writes_its_csv(tmp_path):
    """README's pairing: ``serve --clock internal --send X`` and ``cockpit``: the cockpit's init asks
    for the outputs (FLAG_WANT_OUTPUTS), so it gets them as well as the --send listener."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT)
    listener = client_socket()
    with server_thread(clock="internal", send=listener.getsockname()) as srv:
        path = cockpit_to_csv(str(scenario), srv.address, tmp_path / "out")
        to_listener = _collect(listener, quiet_s=0.2, limit_s=5.0)
    listener.close()
    rows = path.read_text().strip().splitlines()
    assert path.name == "short.csv" and len(rows) > 100
    assert len(to_listener) > 100 and _all_finite(to_listener)


def test_without_the_flag_a_send_server_still_answers_only_its_send_address():
    listener = client_socket()
    with server_thread(send=listener.getsockname()) as srv:
        s = client_socket()
        _handshake(s, srv)
        s.sendto(pr.encode_input(2, _u()), srv.address)
        assert pr.decode_header(listener.recv(4096)).seq == 2
        assert _collect(s, quiet_s=0.3) == []
        s.close()
    listener.close()


def test_a_version_3_client_is_told_apart_not_misread(caplog):
    """Version 4 added road_friction_front/rear at the end of the input and init datagrams
    (docs/protocol.md): a version 3 client's 192-byte init and 136-byte input (14 inputs, the
    old layout CRC) are dropped under 'version', never read with two values missing, and a
    version 4 client with the two values at 0 drives as before."""
    old_crc = zlib.crc32(
        (
            ";".join(f"{s.name}:{s.unit}" for s in INPUTS[:14])
            + "|"
            + ";".join(f"{s.name}:{s.si_unit}:{s.edge_scale!r}" for s in OUTPUTS)
        ).encode()
    )
    u = list(_u())[:14]
    head = struct.Struct("<4sHHIIII")
    with server_thread() as srv:
        s = client_socket()
        s.settimeout(0.3)  # the silence check: nothing comes back
        s.sendto(
            head.pack(b"STRK", 3, pr.KIND_INIT, 1, 0, old_crc, 0) + struct.pack("<21d", *u, *[0.0] * 7), srv.address
        )
        s.sendto(head.pack(b"STRK", 3, pr.KIND_INPUT, 2, 0, old_crc, 0) + struct.pack("<14d", *u), srv.address)
        with pytest.raises(TimeoutError):
            s.recv(4096)
        assert srv.stats.bad_by_reason["version"] == 2 and srv.stats.steps == 0
        s.settimeout(2.0)
        s.sendto(pr.encode_init(3, _u()), srv.address)  # the same client, brought up to version 4
        assert pr.decode_header(s.recv(4096)).kind == pr.KIND_INIT_ACK
        s.sendto(pr.encode_input(4, _u()), srv.address)
        reply = s.recv(4096)
        s.close()
    assert pr.decode_header(reply).version == pr.PROTOCOL_VERSION == 4 and pr.decode_header(reply).seq == 4
    assert any("version 3: this server takes version 4" in r.getMessage() for r in caplog.records)
