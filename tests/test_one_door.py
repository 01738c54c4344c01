"""One door to the model: the outputs the interfaces need (pitch, roll, height, engine
running) come from the step, and the interfaces reach the model only through Simulator's
public methods."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.errors import ParameterError
from singletrack.signals import OUTPUT_NAMES

SRC = Path(__file__).resolve().parents[1] / "src" / "singletrack"


def test_pose_outputs_are_the_road_under_the_tyres():
    sim = Simulator()
    v = sim.vehicle.values
    wheelbase, a = v["body.wheelbase_m"], v["body.cg_to_front_axle_m"]
    t_f, t_r = v["body.track_front_m"], v["body.track_rear_m"]
    out = sim.step({"z_fl": 0.12, "z_fr": 0.04, "z_rl": 0.02, "z_rr": 0.0})
    front, rear = 0.5 * (0.12 + 0.04), 0.5 * (0.02 + 0.0)
    # nose up on a rising road is a negative ISO pitch; left side up is a positive ISO roll
    assert out["pitch_deg"] == pytest.approx(-math.degrees(math.atan((front - rear) / wheelbase)), rel=1e-12)
    bank = math.atan(0.5 * ((0.12 - 0.04) / t_f + (0.02 - 0.0) / t_r))
    assert out["roll_deg"] == pytest.approx(math.degrees(bank), rel=1e-12)
    assert out["z_m"] == pytest.approx(front + (rear - front) * a / wheelbase, rel=1e-12)


def test_engine_running_follows_the_key():
    sim = Simulator()  # starts with the key on: the engine idles
    assert sim.step({"contact_key": 1})["engine_running"] == 1.0
    # row k is the state at t_k: the key turned off in this step stops the engine for the next row
    assert sim.step({"contact_key": 0})["engine_running"] == 1.0
    assert sim.step({"contact_key": 0})["engine_running"] == 0.0
    assert OUTPUT_NAMES[-4:] == ("pitch_deg", "roll_deg", "z_m", "engine_running")


def test_set_vehicle_repacks_and_keeps_the_state():
    sim = Simulator()
    for _ in range(200):
        sim.step({"contact_key": 1, "throttle_pedal": 0.0, "steering_wheel": 0.0})
    digest, t = sim.parameter_digest(), sim.time_s
    heavy = sim.vehicle.with_values({"body.mass_kg": 2800.0})
    sim.set_vehicle(heavy)
    assert sim.time_s == t and sim.vehicle is heavy and sim.parameter_digest() != digest
    with pytest.raises(ParameterError):
        sim.set_vehicle(sim.vehicle.with_values({"body.mass_kg": -1.0}))
    assert sim.vehicle is heavy
    assert sim.parameter_digest() == Simulator(heavy).parameter_digest()


def test_state_for_checks_without_moving_the_car():
    sim = Simulator()
    start = sim.start_state
    x = sim.state_for({"vx_mps": 10.0, "gear": 3})
    assert np.array_equal(sim.start_state, start) and not np.array_equal(x, start)
    with pytest.raises(Exception, match="initial.gear = -1"):
        sim.state_for({"vx_mps": 10.0, "gear": -1})
    assert np.array_equal(sim.inputs, Simulator().inputs)


# Private fields and the state and parameter arrays of a Simulator, as an interface would reach them.
PRIVATE = re.compile(r"\bsim\.(_\w+|p|tab|x|x0)\b")


@pytest.mark.parametrize("wing", ["realtime", "fmu", "drive", "motion", "validation"])
def test_interfaces_use_only_the_public_door(wing):
    for path in sorted((SRC / wing).glob("*.py")):
        text = path.read_text(encoding="utf-8")
        hits = PRIVATE.findall(text)
        assert not hits, f"{path.name}: sim.{hits[0]}"
        if wing in ("realtime", "fmu"):
            assert not re.search(r"^from (\.\.|singletrack\.)physics", text, re.M), f"{path.name} imports physics"
