"""Initial values are checked on every door against one table of ranges
(singletrack.inputs.INITIAL_RANGES): Simulator(initial=...), set_initial, restart_from,
the UDP init datagram; misspelt keys are named with the list of valid ones."""

import math
import socket
import struct

import numpy as np
import pytest

import singletrack as st
from realtime_helpers import server_thread as _server
from singletrack.errors import ScenarioError
from singletrack.inputs import INITIAL_RANGES
from singletrack.realtime import protocol as pr
from singletrack.signals import INPUT_NAMES, N_OUTPUTS, S, U

BAD = [
    ({"gear": 7}, "initial.gear"),
    ({"gear": -2}, "initial.gear"),
    ({"gear": 2.5}, "initial.gear"),
    ({"gear": True}, "initial.gear"),
    ({"vx_mps": math.nan}, "initial.vx_mps"),
    ({"vx_mps": 1e6}, "initial.vx_mps"),
    ({"vy_mps": -math.inf}, "initial.vy_mps"),
    ({"yaw_rate_dps": 1e300}, "initial.yaw_rate_dps"),
    ({"x_m": 1e308}, "initial.x_m"),
    ({"heading_deg": 1e308}, "initial.heading_deg"),
    ({"y_m": "3"}, "initial.y_m"),
    ({"vxmps": 3.0}, "initial.vxmps"),
]


@pytest.mark.parametrize("initial,key", BAD)
def test_simulator_initial_is_checked(initial, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")) as err:
        st.Simulator(initial=initial)
    assert "\n" not in str(err.value)


def test_misspelt_key_lists_the_valid_ones():
    with pytest.raises(ScenarioError) as err:
        st.Simulator(initial={"vxmps": 3.0})
    for k in INITIAL_RANGES:
        assert k in str(err.value)


@pytest.mark.parametrize("initial,key", BAD)
def test_set_initial_is_checked_and_leaves_the_state(initial, key):
    sim = st.Simulator(initial={"vx_mps": 5.0, "gear": 2})
    before = sim.x.copy()
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        sim.set_initial(initial)
    assert np.array_equal(sim.x, before)


def test_whole_float_gear_is_accepted_from_the_api():
    sim = st.Simulator(initial={"gear": 2.0, "vx_mps": 10.0})
    assert sim.x[S.GEAR] == 2.0


@pytest.mark.parametrize(
    "index,value",
    [
        (S.VX, math.nan),
        (S.VX, 1e6),
        (S.YAW_RATE, 1e300),
        (S.X, 1e308),
        (S.HEADING, math.inf),
        (S.GEAR, 7.0),
        (S.GEAR, 1.5),
        (S.ENGINE_SPEED, math.nan),
    ],
)
def test_restart_from_checks_the_state(index, value):
    sim = st.Simulator()
    state = sim.x.copy()
    state[index] = value
    with pytest.raises(ScenarioError, match="state"):
        sim.restart_from(state)
    assert np.all(np.isfinite(sim.x0)) and sim.x0[S.GEAR] == 0


@pytest.mark.parametrize(
    "field,value",
    [
        ("yaw_rate_dps", 1e300),
        ("x_m", 1e308),
        ("heading_deg", 1e308),
        ("y_m", -1e300),
        ("gear", 7.0),
        ("vx_mps", math.nan),
    ],
)
def test_udp_init_poison_is_refused_and_outputs_stay_finite(field, value):
    u0 = [0.0] * len(INPUT_NAMES)
    u0[U.CONTACT_KEY] = 1.0
    initial = dict.fromkeys(pr.INIT_FIELDS, 0.0)
    initial[field] = value
    with _server() as srv:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(5)
        s.sendto(pr.encode_init(1, u0, initial), srv.address)
        ack = s.recv(4096)
        head = pr.decode_header(ack)
        assert head.kind == pr.KIND_INIT_ACK and head.flags & pr.FLAG_REJECTED
        assert srv.stats.bad_by_reason["init"] == 1
        s.sendto(pr.encode_init(2, u0, {}), srv.address)  # a good init: the session starts
        assert pr.decode_header(s.recv(4096)).kind == pr.KIND_INIT_ACK
        s.sendto(pr.encode_input(3, u0), srv.address)
        y = pr.output_values(bytearray(s.recv(4096)))
        s.close()
    assert np.all(np.isfinite(y)) and y.shape == (N_OUTPUTS,)


def test_check_initial_in_the_protocol_uses_the_same_table():
    reason = pr.check_initial(dict.fromkeys(pr.INIT_FIELDS, 0.0) | {"yaw_rate_dps": 1e300})
    assert reason is not None and "yaw_rate_dps" in reason
    assert struct.calcsize("<d") == 8
