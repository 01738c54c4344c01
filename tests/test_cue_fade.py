"""The live cue fades out when the server stops (issue #23: "a fade-in and fade-out on
start, reset and stop"): after the last step the server keeps sending cue datagrams,
flagged FLAG_FADE_OUT, until the legs are back at neutral, with no jump and a
continuous velocity; the steps' own datagrams are unchanged."""

from __future__ import annotations

import math
import socket
import threading
import time

import numpy as np
import pytest

from realtime_helpers import Receiver
from singletrack.motion.platform import load_platform
from singletrack.realtime import protocol as pr
from singletrack.realtime.motion_hook import CUE_FIELDS, decode_cue
from singletrack.realtime.server import Server, ServerConfig
from singletrack.signals import INPUT_NAMES

DT = 0.001
HOLD_S = 1.5  # docs/motion.md#limits: the hold a reset or a fade-out takes
LEGS = slice(CUE_FIELDS.index("leg1_m"), CUE_FIELDS.index("leg6_m") + 1)


def drive_then_stop(cueing: str, steps: int, expected: int) -> tuple[list, Server]:
    """Lockstep drive of a braking, steering car with the cue sent to a receiver, then a
    stop: the cue datagrams (header, values) in arrival order."""
    rx = Receiver()
    srv = Server(
        ServerConfig(
            listen=("127.0.0.1", 0),
            clock="external",
            status=False,
            motion="",
            cueing=cueing,
            cue_send=rx.address,
        )
    )
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(5.0)
    u = np.zeros(len(INPUT_NAMES))
    u[INPUT_NAMES.index("contact_key")] = 1.0
    u[INPUT_NAMES.index("manual_gear_stick")] = 3.0
    try:
        sock.sendto(pr.encode_init(1, u, {"vx_mps": 15.0, "gear": 3}), srv.address)
        assert pr.decode_header(sock.recv(2048)).kind == pr.KIND_INIT_ACK
        for k in range(steps):
            u[INPUT_NAMES.index("steering_wheel")] = 0.6 * math.sin(k * 0.004)
            u[INPUT_NAMES.index("brake_pedal")] = 0.6 if k > 600 else 0.0
            sock.sendto(pr.encode_input(k + 2, u, pr.FLAG_SEQUENCED), srv.address)
            assert pr.decode_header(sock.recv(2048)).kind == pr.KIND_OUTPUT
    finally:
        sock.close()
        srv.stop()
        th.join(30)
        srv.close()
        deadline = time.monotonic() + 20.0  # a hang guard: the receiver's thread drains its socket
        while len(rx.datagrams) < expected and time.monotonic() < deadline:
            time.sleep(0.05)
        rx.stop()
    assert not th.is_alive()
    return [decode_cue(d) for d in rx.datagrams], srv


@pytest.mark.parametrize("cueing", ["classical", "mpc"])
def test_stop_fades_the_legs_to_neutral_with_no_jump(cueing):
    steps = 1500
    n_fade = int(math.ceil(HOLD_S / DT - 1e-9)) + 1
    packets, srv = drive_then_stop(cueing, steps, steps + n_fade)
    flags = np.array([h.flags for h, _ in packets])
    fade = (flags & pr.FLAG_FADE_OUT) != 0
    assert len(packets) == steps + n_fade and fade.sum() == n_fade
    assert not fade[:steps].any() and fade[steps:].all()  # the fade comes after the last step only
    assert srv.stats.cue_fade_datagrams == n_fade
    assert [h.count for h, _ in packets] == list(range(1, steps + n_fade + 1))
    assert {h.seq for h, _ in packets[steps:]} == {steps + 1}  # the last step's seq
    values = np.array([v for _, v in packets])
    t = values[:, CUE_FIELDS.index("time_s")]
    assert np.allclose(np.diff(t), DT, atol=1e-9)
    legs = values[:, LEGS]
    neutral = load_platform().neutral_legs()
    # the platform was well away from neutral when the server stopped
    assert np.abs(legs[steps - 1] - neutral).max() > 5e-3
    # ... and ends at neutral, at rest
    assert np.allclose(legs[-1], neutral, atol=1e-9) and np.allclose(legs[-2], neutral, atol=1e-9)
    # no jump at the stop: the velocity carries on (first difference) and the leg acceleration
    # (second difference) stays under the 10 m/s^2 of motion_limits across the whole stream
    step = np.abs(np.diff(legs, axis=0))
    acc = np.abs(np.diff(legs, 2, axis=0)) / DT**2
    assert acc[steps - 3 :].max() < 10.0, acc[steps - 3 :].max()
    assert step[steps - 1 :].max() < 1e-3  # no leg jumps (1 mm in 1 ms is 1 m/s)


def test_a_server_that_never_stepped_sends_no_fade():
    rx = Receiver()
    srv = Server(ServerConfig(listen=("127.0.0.1", 0), clock="external", status=False, motion="", cue_send=rx.address))
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    srv.stop()
    th.join(30)
    srv.close()
    rx.stop()
    assert rx.datagrams == [] and srv.stats.cue_fade_datagrams == 0
