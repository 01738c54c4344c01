"""Scenario files (docs/reference/scenarios.md#format): format, validation with the key named, channel semantics."""

import math

import numpy as np
import pytest

import singletrack
from singletrack.errors import ScenarioError
from singletrack.params import load_vehicle
from singletrack.scenario import builtin_scenario_names, compile_channels, load_scenario, scenario_from_dict
from singletrack.signals import CLUTCH_LOCKED, INPUT_NAMES, S
from singletrack.simulation import PreparedRun, sample_channel

GOOD = """
name = "demo"
duration_s = 2.0
dt_s = 0.01
vehicle = "bmw_e90_320i"
variant = "thesis"
[initial]
vx_mps = 5.0
gear = 2
[inputs]
contact_key = 1
throttle_pedal = [[0, 0], [1, 0.5], [1.5, 0.5]]
manual_gear_stick = [[0, 2], [1.0, 3]]
steer_deg = [[0, 0], [1, 3.3]]
"""


def _err(data):
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(data, "x.toml")
    return str(exc.value)


def _base(**inputs):
    return {"name": "t", "duration_s": 1.0, "inputs": inputs}


def _value(ch, c, t):
    v, _ = sample_channel(ch.times, ch.values, ch.offsets[c], ch.offsets[c + 1], ch.hold[c], t, ch.offsets[c])
    return v


def test_builtins_are_there_and_load():
    names = builtin_scenario_names()
    for n in ("test1", "test2", "test3", "stop_and_go", "reverse", "parking"):
        assert n in names
        sc = load_scenario(n)
        assert sc.duration_s > 0 and sc.name == n


def test_a_good_file_loads_with_every_field(tmp_path):
    f = tmp_path / "demo.toml"
    f.write_text(GOOD)
    sc = load_scenario(str(f))
    assert (sc.name, sc.duration_s, sc.dt_s, sc.vehicle, sc.variant) == ("demo", 2.0, 0.01, "bmw_e90_320i", "thesis")
    assert sc.initial == {"vx_mps": 5.0, "gear": 2.0}
    r = singletrack.simulate(str(f))
    assert len(r) == 201 and r.meta["variant"] == "thesis"
    assert r["gear"][0] == 2 and r["gear"][-1] == 3


def test_linear_for_continuous_hold_for_discrete_last_value_holds():
    sc = scenario_from_dict(_base(throttle_pedal=[[0, 0], [1, 0.5]], manual_gear_stick=[[0, 0], [0.5, 1], [1, 2]]))
    ch = compile_channels(sc, load_vehicle())
    thr, stick = INPUT_NAMES.index("throttle_pedal"), INPUT_NAMES.index("manual_gear_stick")
    assert _value(ch, thr, 0.5) == pytest.approx(0.25)
    assert _value(ch, thr, 0.9) == pytest.approx(0.45)
    assert _value(ch, thr, 7.0) == pytest.approx(0.5)
    assert _value(ch, stick, 0.49) == 0.0 and _value(ch, stick, 0.5) == 1.0 and _value(ch, stick, 0.99) == 1.0
    assert _value(ch, stick, 5.0) == 2.0


def test_defaults_are_zero_except_the_key():
    ch = compile_channels(scenario_from_dict(_base()), load_vehicle())
    for c, name in enumerate(INPUT_NAMES):
        assert _value(ch, c, 0.3) == (1.0 if name == "contact_key" else 0.0), name


def test_steer_deg_is_the_road_wheel_angle():
    sc = scenario_from_dict(_base(steer_deg=[[0, 0], [1, 16.5]]))
    ch = compile_channels(sc, load_vehicle())
    assert _value(ch, INPUT_NAMES.index("steering_wheel"), 1.0) == pytest.approx(0.5)  # 16.5 / 33
    r = singletrack.simulate(scenario_from_dict(_base(steer_deg=2.0)))
    assert r["steer_deg"][-1] == pytest.approx(2.0)
    with pytest.raises(ScenarioError, match=r"inputs.steer_deg\[0\].*40.*33"):
        compile_channels(scenario_from_dict(_base(steer_deg=40.0)), load_vehicle())


def test_unknown_keys_are_named():
    assert "unknown key 'durtion_s'" in _err({"name": "t", "duration_s": 1.0, "durtion_s": 2})
    assert "initial.speed" in _err({"name": "t", "duration_s": 1.0, "initial": {"speed": 2}})
    msg = _err(_base(throttle=[[0, 1]]))
    assert "inputs.throttle" in msg and "throttle_pedal" in msg


def test_time_going_backwards_is_named():
    msg = _err(_base(brake_pedal=[[0, 0], [2, 1], [1, 0]]))
    assert "inputs.brake_pedal[2]" in msg and "backwards" in msg


@pytest.mark.parametrize(
    "key, value, allowed",
    [
        ("throttle_pedal", 1.5, "[0, 1]"),
        ("steering_wheel", [[0, 0], [1, -1.2]], "[-1, 1]"),
        ("manual_gear_stick", 7, "[-1, 6]"),
        ("target_speed_mps", -1.0, "[0, 100]"),
    ],
)
def test_values_out_of_range_are_named(key, value, allowed):
    msg = _err(_base(**{key: value}))
    assert f"inputs.{key}" in msg and allowed in msg


def test_gear_must_be_whole_and_numbers_finite():
    assert "whole number" in _err(_base(manual_gear_stick=1.5))
    assert "inputs.brake_pedal" in _err(_base(brake_pedal=float("nan")))
    assert "duration_s" in _err({"name": "t", "duration_s": -1.0})
    assert "duration_s" in _err({"name": "t"})
    assert "dt_s" in _err({"name": "t", "duration_s": 1.0, "dt_s": 0.5})
    assert "variant" in _err({"name": "t", "duration_s": 1.0, "variant": "fast"})
    assert "initial.gear" in _err({"name": "t", "duration_s": 1.0, "initial": {"gear": 9}})


def test_conflicting_channels_are_errors():
    assert "steer_deg" in _err(_base(steer_deg=1.0, steering_wheel=0.1))
    msg = _err(_base(target_speed_mps=10.0, throttle_pedal=0.3))
    assert "target_speed_mps" in msg and "throttle_pedal" in msg
    assert "brake_pedal" in _err(_base(target_speed_mps=10.0, brake_pedal=0.3))


def test_invalid_toml_names_file_and_line(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text('name = "x"\nduration_s = 1.0\n[inputs\nthrottle_pedal = 1\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(str(f))
    assert str(f) in str(exc.value) and "line 3" in str(exc.value)


def test_no_such_scenario():
    with pytest.raises(ScenarioError, match="test1"):
        load_scenario("test_nine")


def test_initial_gear_with_clutch_released_starts_locked():
    run = PreparedRun(scenario_from_dict({"name": "t", "duration_s": 1.0, "initial": {"vx_mps": 20.0, "gear": 3}}))
    # omega_e = max(idle, |u| / r * i_g * i_fd) = 20 / 0.308 * 1.66 * 3.38 = 364.3 rad/s
    assert run.x0[S.CLUTCH_MODE] == CLUTCH_LOCKED
    assert run.x0[S.ENGINE_SPEED] == pytest.approx(20.0 / 0.308 * 1.66 * 3.38)
    slow = PreparedRun(scenario_from_dict({"name": "t", "duration_s": 1.0, "initial": {"vx_mps": 1.0, "gear": 1}}))
    assert slow.x0[S.ENGINE_SPEED] == pytest.approx(750.0 * math.pi / 30.0)
    off = PreparedRun(scenario_from_dict({"name": "t", "duration_s": 1.0, "inputs": {"contact_key": 0}}))
    assert off.x0[S.ENGINE_SPEED] == 0.0
    with pytest.raises(ScenarioError, match="initial.gear"):
        PreparedRun(scenario_from_dict({"name": "t", "duration_s": 1.0, "initial": {"vx_mps": 40.0, "gear": 1}}))


def test_rows_are_duration_over_dt_plus_one():
    r = singletrack.simulate(scenario_from_dict({"name": "t", "duration_s": 0.5, "dt_s": 0.01}))
    assert len(r) == 51
    assert r["time_s"][-1] == pytest.approx(0.5)


def test_automatic_mode_ignores_clutch_pedal_and_manual_stick():
    base = {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": 0.5}
    a = singletrack.simulate(scenario_from_dict({"name": "a", "duration_s": 3.0, "inputs": dict(base)}))
    b = singletrack.simulate(
        scenario_from_dict(
            {"name": "b", "duration_s": 3.0, "inputs": dict(base, clutch_pedal=1.0, manual_gear_stick=-1)}
        )
    )
    assert np.array_equal(a.data, b.data)
    assert a["vx_mps"][-1] > 1.0
