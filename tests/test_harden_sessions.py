"""One session per server: the init datagram makes a client the owner; others are
refused with a refusal datagram (counted, logged, rate-limited); outputs go only to
the owner (or --send) and stop when it goes quiet."""

import time

import numpy as np
import pytest

from realtime_helpers import client_socket as _client
from realtime_helpers import server_thread as _server
from singletrack.realtime import protocol as pr
from singletrack.signals import INPUT_NAMES, U, Y


def _u(**kw):
    u = [0.0] * len(INPUT_NAMES)
    u[U.CONTACT_KEY] = 1.0
    for k, v in kw.items():
        u[INPUT_NAMES.index(k)] = v
    return u


def _init(s, srv, seq=1, **initial):
    s.sendto(pr.encode_init(seq, _u(), initial), srv.address)
    data = s.recv(4096)
    head = pr.decode_header(data)
    return head, data


def _drain(s, seconds):
    """Every datagram that arrives within ``seconds``: [(kind, flags, data)]."""
    got = []
    t_end = time.monotonic() + seconds
    s.settimeout(0.02)
    while time.monotonic() < t_end:
        try:
            data = s.recv(4096)
        except TimeoutError:
            continue
        got.append((pr.decode_header(data).kind, pr.decode_header(data).flags, data))
    return got


def test_version_is_bumped_and_refusal_is_documented():
    assert pr.PROTOCOL_VERSION == 4
    rows = [r for r in pr.layout_table() if r[0] == "refusal"]
    names = [r[4] for r in rows]
    assert "reason" in names and names[-1] == "retry_after_s"
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "protocol.md").read_text(encoding="utf-8")
    assert "version 2" in doc and "refusal datagram" in doc and "REFUSED_BUSY" in doc


def test_external_clock_second_client_is_refused_and_never_answered_with_the_first_ones_outputs():
    with _server() as srv:
        a, b = _client(), _client()
        head, _ = _init(a, srv, x_m=5.0)
        assert head.kind == pr.KIND_INIT_ACK and not head.flags & pr.FLAG_REJECTED
        b.sendto(pr.encode_input(7, _u(throttle_pedal=1.0)), srv.address)
        data = b.recv(4096)
        assert pr.decode_header(data).kind == pr.KIND_REFUSED and pr.decode_header(data).seq == 7
        reason, retry = pr.decode_refusal(data)
        assert reason == pr.REFUSED_BUSY and retry > 0
        # B's init does not take the session over either
        head, data = _init(b, srv)
        assert head.kind == pr.KIND_REFUSED and pr.decode_refusal(data)[0] == pr.REFUSED_BUSY
        a.sendto(pr.encode_input(2, _u()), srv.address)
        y = pr.output_values(bytearray(a.recv(4096)))
        assert y[Y.X_M] == pytest.approx(5.0, abs=1e-3)  # A's car, stepped once, not B's throttle
        assert srv.stats.steps == 1 and srv.stats.refused == 2
        assert srv.stats.refused_by_reason == {"busy": 2}
        a.close()
        b.close()


def test_input_without_a_session_is_refused_no_session():
    with _server() as srv:
        s = _client()
        s.sendto(pr.encode_input(3, _u()), srv.address)
        data = s.recv(4096)
        assert pr.decode_header(data).kind == pr.KIND_REFUSED
        assert pr.decode_refusal(data)[0] == pr.REFUSED_NO_SESSION
        assert srv.stats.steps == 0
        s.close()


def test_internal_clock_control_never_flips_and_outputs_go_only_to_the_owner():
    with _server(clock="internal", timeout_ms=200.0) as srv:
        a, b = _client(), _client()
        _init(a, srv)
        a.setblocking(False)
        b.setblocking(False)
        got_a, got_b = [], []
        # for a second and until A has had 150 datagrams and B 100 refusals counted (on a
        # loaded machine that can take longer; 30 s is only a hang guard): the rate limit
        # below is judged over the time this really took
        t_start = time.monotonic()
        t_guard = t_start + 30.0
        seq = 2
        while (
            time.monotonic() < t_start + 1.0 or len(got_a) < 150 or srv.stats.refused <= 100
        ) and time.monotonic() < t_guard:
            a.sendto(pr.encode_input(seq, _u(steering_wheel=0.1)), srv.address)
            b.sendto(pr.encode_input(seq, _u(steering_wheel=-0.5)), srv.address)
            seq += 1
            for sock, got in ((a, got_a), (b, got_b)):
                for _ in range(50):
                    try:
                        got.append(sock.recv(4096))
                    except BlockingIOError:
                        break
            time.sleep(0.002)
        elapsed_s = time.monotonic() - t_start
        a.close()
        b.close()
    kinds_b = {pr.decode_header(d).kind for d in got_b}
    assert kinds_b <= {pr.KIND_REFUSED}
    assert len(got_b) <= pr.REFUSALS_PER_S * elapsed_s + pr.REFUSAL_BURST + 2  # rate-limited
    outs = [pr.output_values(bytearray(d)) for d in got_a if pr.decode_header(d).kind == pr.KIND_OUTPUT]
    assert len(outs) > 100
    steer = np.array([y[Y.STEER_DEG] for y in outs[20:]])
    assert np.all(steer >= 0.0)  # B's -0.5 never applied
    assert srv.stats.refused > 100


def test_one_spoofed_datagram_buys_no_output_stream():
    with _server(clock="internal") as srv:
        victim = _client()
        victim.sendto(pr.encode_input(1, _u()), srv.address)  # no handshake
        got = _drain(victim, 0.5)
        victim.close()
    assert [k for k, _, _ in got] == [pr.KIND_REFUSED]
    assert srv.stats.packets_out == 0


def test_outputs_stop_when_the_owner_goes_quiet_and_then_another_can_take_over():
    with _server(clock="internal", session_timeout_s=0.3) as srv:
        a = _client()
        _init(a, srv)
        a.sendto(pr.encode_input(2, _u()), srv.address)
        t_input = time.monotonic()
        first = _drain(a, 0.2)
        while sum(1 for k, _, _ in first if k == pr.KIND_OUTPUT) <= 50 and time.monotonic() < t_input + 10.0:
            first += _drain(a, 0.05)  # a loaded machine: the steps come later (10 s is a hang guard)
        assert sum(1 for k, _, _ in first if k == pr.KIND_OUTPUT) > 50
        _drain(a, max(0.3, t_input + 0.5 - time.monotonic()))  # quiet: the session times out
        late = _drain(a, 0.3)
        assert not [k for k, _, _ in late if k == pr.KIND_OUTPUT]
        b = _client()
        head, _ = _init(b, srv)
        assert head.kind == pr.KIND_INIT_ACK and not head.flags & pr.FLAG_REJECTED
        assert srv.stats.session_timeouts == 1 and srv.stats.sessions == 2
        a.close()
        b.close()


def test_bye_ends_the_session():
    with _server() as srv:
        a, b = _client(), _client()
        _init(a, srv)
        a.sendto(pr.encode_bye(9), srv.address)
        # B's init is answered once the server has read the bye (a loaded machine reads it later)
        deadline = time.monotonic() + 10.0  # a hang guard
        head, _ = _init(b, srv)
        while head.kind == pr.KIND_REFUSED and time.monotonic() < deadline:
            time.sleep(0.05)
            head, _ = _init(b, srv)
        assert head.kind == pr.KIND_INIT_ACK
        assert srv.stats.session_timeouts == 0  # the bye ended A's session, not its timeout
        a.close()
        b.close()


def test_refusals_are_rate_limited_under_a_flood():
    with _server() as srv:
        s = _client()
        datagram = pr.encode_input(1, _u())
        for _ in range(2000):
            s.sendto(datagram, srv.address)
        got = _drain(s, 0.5)
        s.close()
        assert srv.stats.refused >= 1000
    assert 1 <= len(got) <= pr.REFUSAL_BURST + pr.REFUSALS_PER_S * 2
