"""Simulator's array API: peeking at outputs does not advance the car; restarting from a state."""

import numpy as np
import pytest

import singletrack as st
from singletrack.signals import INPUT_NAMES, N_OUTPUTS, OUTPUT_NAMES


def _u(**values):
    u = np.zeros(len(INPUT_NAMES))
    u[INPUT_NAMES.index("contact_key")] = 1.0
    for k, v in values.items():
        u[INPUT_NAMES.index(k)] = v
    return u


def test_outputs_array_leaves_the_state_alone_and_equals_the_next_step():
    sim = st.Simulator(initial={"vx_mps": 15.0, "gear": 3})
    u = _u(manual_gear_stick=3, throttle_pedal=0.4, steering_wheel=0.05)
    for _ in range(200):
        sim.step_array(u, np.empty(N_OUTPUTS))
    before = sim.x.copy()
    peek = sim.outputs_array(u, np.empty(N_OUTPUTS))
    assert np.array_equal(sim.x, before)
    row = sim.step_array(u, np.empty(N_OUTPUTS))
    assert np.array_equal(peek, row)
    assert not np.array_equal(sim.x, before)
    assert peek[OUTPUT_NAMES.index("time_s")] == pytest.approx(0.2)


def test_outputs_array_rejects_bad_inputs_by_name():
    sim = st.Simulator()
    with pytest.raises(st.InputError, match="throttle_pedal"):
        sim.outputs_array(_u(throttle_pedal=1.5), np.empty(N_OUTPUTS))


def test_restart_from_makes_a_state_the_reset_point():
    sim = st.Simulator(initial={"vx_mps": 10.0})
    u = _u()
    for _ in range(100):
        sim.step_array(u, np.empty(N_OUTPUTS))
    mid = sim.x.copy()
    sim.restart_from(mid)
    for _ in range(50):
        sim.step_array(u, np.empty(N_OUTPUTS))
    sim.reset()
    assert np.array_equal(sim.x, mid)
    with pytest.raises(st.ScenarioError, match="values"):
        sim.restart_from(np.zeros(3))
