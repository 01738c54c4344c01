"""singletrack fit (docs/fit.md): logs made by the model itself from a car with known changed
values, with sensor noise, offsets and 83 Hz sampling, must give those values back within
their intervals and a few per cent; straight driving must refuse the lateral fit; on the real
RAV4 minute the fit must refuse what does not generalise to the held-out part, and the
fitted car must replay that part no worse than the file's.
``singletrack validate --log`` must pass a log of the car itself."""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from log_helpers import LOG_HZ, coast_in_d_log
from singletrack.cli import main  # noqa: E402
from singletrack.fit.commands import run_fit  # noqa: E402
from singletrack.fit.report import _set  # noqa: E402
from singletrack.logs import LogTable, write_log  # noqa: E402
from singletrack.params import load_vehicle  # noqa: E402
from singletrack.scenario import scenario_from_dict  # noqa: E402
from singletrack.simulation import simulate  # noqa: E402
from singletrack.validation.theory import Car  # noqa: E402

BASE = "toyota_rav4_2017"
#: the changed car: what the fit must find starting from the file's values
CHANGE = {"mass": 1.08, "drag": 1.15, "ratio": 15.0, "engine": 0.92, "lky_front": 0.85, "lky_rear": 1.10}
STEER_OFFSET_DEG, YAW_BIAS_DPS, AY_BIAS = 1.0, 0.3, -0.15


#: the converter's lock-up held closed in every gear at every speed: the locked-gear fits are
#: checked on a car whose engine turns with its wheels (the converter's own fit:
#: tests/test_torque_converter.py)
LOCKED_CONVERTER = {
    ("torque_converter", "lockup_min_gear"): 1,
    ("torque_converter", "lockup_min_speed_mps"): 0.0,
    ("torque_converter", "lockup_coast_release_mps"): 0.0,
}


def _changed_vehicle(tmp: Path):
    text = (resources.files("singletrack") / "data" / "vehicles" / f"{BASE}.toml").read_text("utf-8")
    v = load_vehicle(BASE)
    lines = text.splitlines()
    table = v.tyre_table or {}
    edits = {
        ("body", "mass_kg"): v.get("body.mass_kg") * CHANGE["mass"],
        ("aero", "drag_coefficient"): v.get("aero.drag_coefficient") * CHANGE["drag"],
        ("steering", "steering_ratio"): CHANGE["ratio"],
        ("engine", "full_load_torque_nm"): [t * CHANGE["engine"] for t in v.get("engine.full_load_torque_nm")],
        ("tyre_model.front", "lky"): table["front"]["lky"] * CHANGE["lky_front"],
        ("tyre_model.rear", "lky"): table["rear"]["lky"] * CHANGE["lky_rear"],
        ("tyre_front", "b_per_rad"): v.get("tyre_front.b_per_rad") * CHANGE["lky_front"],
        ("tyre_rear", "b_per_rad"): v.get("tyre_rear.b_per_rad") * CHANGE["lky_rear"],
    }
    for (sec, key), value in {**edits, **LOCKED_CONVERTER}.items():
        assert _set(lines, sec, key, value, "changed for the test")
    path = tmp / "changed.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return load_vehicle(path)


def _steer_profile(t0: float, amp_deg: float) -> list[list[float]]:
    """A sine at 0.5 Hz for 5 s, then steps of +-amp every 2 s (0.15 s ramps): the sine
    gives the gains, the steps the transient. Small road-wheel angles (a_y below about
    1 m/s^2) keep the tyres linear: a linear fit finds the secant stiffness at the slip
    angles driven, about 1.5 % below the tyre's at zero slip for twice these angles."""
    pts = [[t0, 0.0]]
    for k in range(51):
        t = k * 0.1
        pts.append([t0 + 0.5 + t, amp_deg * math.sin(math.pi * t)])
    t = t0 + 6.0
    for k in range(5):
        s = amp_deg * (1 if k % 2 == 0 else -1) * (0.6 + 0.1 * k)
        pts += [[t, pts[-1][1]], [t + 0.15, s]]
        t += 2.0
    pts += [[t, pts[-1][1]], [t + 0.3, 0.0]]
    return pts


#: the drive's pedal, lever and brake breakpoints (time, value): shared by the scenario and the log
THROTTLE = ([0, 12, 12.3, 26, 26.3, 66, 66.3, 88], [1, 1, 0.2, 0.2, 0, 0, 0.12, 0.12])
BRAKE = ([0, 62.5, 63, 65.5, 65.8, 88], [0, 0, 0.2, 0.2, 0, 0])
NEUTRAL = (26.0, 62.0)
DURATION = 88.0


def _drive(vehicle, steer: bool) -> dict[str, np.ndarray]:
    """Full throttle from 10 m/s for 12 s, a steering run at speed, a neutral coast, a gentle
    brake, a steering run at about 11 m/s."""
    steer_pts = [[0.0, 0.0]]
    if steer:
        steer_pts += _steer_profile(13.0, 0.3) + _steer_profile(70.0, 0.8)
    steer_pts.append([DURATION, 0.0])
    a, b = NEUTRAL
    data = {
        "name": "fit_test",
        "duration_s": DURATION,
        "inputs": {
            "gear_type_switch": 1,
            "automatic_gear": [[0, 6], [a, 6], [a + 0.01, 0], [b, 0], [b + 0.01, 6]],
            "throttle_pedal": [list(x) for x in zip(*THROTTLE, strict=True)],
            "brake_pedal": [list(x) for x in zip(*BRAKE, strict=True)],
            "steer_deg": steer_pts,
        },
        "initial": {"vx_mps": 10.0, "gear": 2},
    }
    res = simulate(scenario_from_dict(data, "<fit test>"), vehicle=vehicle)
    out = {k: res[k] for k in ("time_s", "vx_mps", "ay_mps2", "yaw_rate_dps", "engine_speed_rpm", "engine_torque_nm")}
    r = vehicle.get("wheels.dynamic_radius_m")
    out["steer_deg"] = res["steer_deg"]
    out["wheel_speed_front_mps"] = res["wheel_speed_front_rpm"] * math.pi / 30.0 * r
    return out


def _log(tmp: Path, name: str, vehicle, steer: bool, steer_delay_s: float = 0.0) -> Path:
    """The drive as a logger records it; ``steer_delay_s``: the hand wheel reaches the log that late."""
    run = _drive(vehicle, steer)
    rng = np.random.default_rng(20)
    t = np.arange(0.0, run["time_s"][-1], 1.0 / LOG_HZ)
    at = {k: np.interp(t, run["time_s"], v) for k, v in run.items()}
    late = np.interp(t - steer_delay_s, run["time_s"], run["steer_deg"])
    sw = np.round(late * CHANGE["ratio"] + STEER_OFFSET_DEG + rng.normal(0, 0.05, t.size), 1)

    cols = {
        "time_s": t,
        "throttle_pedal": np.interp(t, *THROTTLE),
        "brake_pedal": np.interp(t, *BRAKE),
        "gear_type_switch": np.ones(t.size),
        "automatic_gear": np.where((t > NEUTRAL[0] + 0.01) & (t < NEUTRAL[1] + 0.01), 0.0, 6.0),
        "vx_mps": np.round(at["vx_mps"] + rng.normal(0, 0.01, t.size), 3),
        "ay_mps2": at["ay_mps2"] + AY_BIAS + rng.normal(0, 0.08, t.size),
        "yaw_rate_dps": at["yaw_rate_dps"] + YAW_BIAS_DPS + rng.normal(0, 0.08, t.size),
        "engine_speed_rpm": at["engine_speed_rpm"] + rng.normal(0, 3.0, t.size),
        "engine_torque_nm": at["engine_torque_nm"] + rng.normal(0, 1.5, t.size),
        "steering_wheel_angle_deg": sw,
        "wheel_speed_front_mps": np.round(at["wheel_speed_front_mps"] + rng.normal(0, 0.01, t.size), 3),
    }
    path = tmp / name
    write_log(path, LogTable(list(cols), np.column_stack(list(cols.values()))))
    return path


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fit")
    changed = _changed_vehicle(tmp)
    return tmp, changed, _log(tmp, "synthetic.csv", changed, steer=True)


def test_fit_recovers_changed_values_within_interval(synthetic):
    tmp, changed, path = synthetic
    run = run_fit([path], BASE, hold_out=0.0, out=tmp)
    base_car, car = Car.from_vehicle(load_vehicle(BASE)), Car.from_vehicle(changed)
    truth = {
        "mass": car.m,
        "drag coefficient": car.cx,
        "steering ratio": CHANGE["ratio"],
        "engine torque scale": CHANGE["engine"],
        "front cornering stiffness": car.cornering_stiffness()[0],
        "rear cornering stiffness": car.cornering_stiffness()[1],
        "steering offset": STEER_OFFSET_DEG,
        "yaw-rate sensor bias": YAW_BIAS_DPS,
    }
    assert truth["mass"] != base_car.m and truth["front cornering stiffness"] != base_car.cornering_stiffness()[0]
    for name, want in truth.items():
        est = run.result.get(name)
        assert est is not None, f"{name} not identified: {[r.text() for r in run.result.refusals]}"
        assert abs(est.value - want) <= est.half, f"{name}: {est.text()} misses {want:.5g}"
        if name not in ("steering offset", "yaw-rate sensor bias"):
            assert abs(est.value / want - 1.0) < 0.05, f"{name}: {est.text()} vs {want:.5g}"
    fitted = load_vehicle(tmp / "fitted_vehicle.toml")
    assert abs(fitted.get("body.mass_kg") / car.m - 1.0) < 0.05
    assert "fitted: synthetic.csv" in (tmp / "fitted_vehicle.toml").read_text("utf-8")


def test_fit_recovers_a_late_steering_signal(synthetic, tmp_path):
    """A logger that records the hand wheel 60 ms late: the fit finds the delay (and the ratio
    still), so the replay reads the hand wheel that much later."""
    _, changed, _ = synthetic
    path = _log(tmp_path, "late.csv", changed, steer=True, steer_delay_s=0.06)
    run = run_fit([path], BASE, hold_out=0.0)
    delay = run.result.get("steering signal delay")
    assert delay is not None and delay.sensor, [r.text() for r in run.result.refusals]
    assert abs(delay.value - 0.06) <= max(delay.half, 0.005) and abs(delay.value - 0.06) < 0.01, delay.text()
    ratio = run.result.get("steering ratio")
    assert ratio is not None and abs(ratio.value / CHANGE["ratio"] - 1.0) < 0.05, ratio


def test_closed_throttle_drag_of_a_car_coasting_in_d_is_recovered(tmp_path):
    """A car whose closed-throttle drag is 1.8 times the file's coasts in D from 30 m/s (the
    box shifting down as it slows): the force balance finds the scale within its interval."""
    from singletrack.fit.estimators import FitResult, fit_coast_drag

    text = (resources.files("singletrack") / "data" / "vehicles" / f"{BASE}.toml").read_text("utf-8")
    base = load_vehicle(BASE)
    lines = text.splitlines()
    assert _set(lines, "engine", "drag_torque_nm", [1.8 * t for t in base.get("engine.drag_torque_nm")], "test")
    for (sec, key), value in LOCKED_CONVERTER.items():
        assert _set(lines, sec, key, value, "test")
    (tmp_path / "draggy.toml").write_text("\n".join(lines) + "\n", encoding="utf-8")
    draggy = load_vehicle(tmp_path / "draggy.toml")
    data = {
        "name": "coast_in_d",
        "duration_s": 30.0,
        "inputs": {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": 0.0, "steer_deg": 0.0},
        "initial": {"vx_mps": 30.0, "gear": 6},
    }
    res = simulate(scenario_from_dict(data, "<coast>"), vehicle=draggy)
    coast = coast_in_d_log(tmp_path / "coast.csv", res, seed=7)
    result = FitResult()
    fit_coast_drag([coast], Car.from_vehicle(base), result)
    est = result.get("closed-throttle drag scale")
    assert est is not None, [r.text() for r in result.refusals]
    assert abs(est.value - 1.8) <= est.half and abs(est.value / 1.8 - 1.0) < 0.05, est.text()


def test_straight_driving_refuses_the_lateral_fit(synthetic, tmp_path, capsys):
    _, changed, _ = synthetic
    path = _log(tmp_path, "straight.csv", changed, steer=False)
    out = tmp_path / "fit"
    assert main(["fit", str(path), "--vehicle", BASE, "--out", str(out), "--hold-out", "0"]) == 0
    printed = capsys.readouterr().out
    lateral = [line for line in printed.splitlines() if line.startswith("lateral")]
    assert len(lateral) == 1 and "straight driving says nothing of cornering stiffness" in lateral[0]
    assert "fitted steering ratio" not in printed and "fitted front cornering stiffness" not in printed
    assert "fitted mass" in printed  # the longitudinal fits do not need steering
    report = (out / "fit_report.md").read_text("utf-8")
    assert "straight driving says nothing" in report and (out / "fit_report.html").is_file()
    assert (out / "replay_1.png").is_file()
    toml = (out / "fitted_vehicle.toml").read_text("utf-8")
    assert "steering_ratio = 16.88" in toml
    mass_line = next(line for line in toml.splitlines() if line.startswith("mass_kg"))
    assert mass_line.count("fitted: straight.csv") == 1
    # fit.json (the fixed layout of docs/fit.md): the mass written with its interval and the
    # stretches of the log that gave it; the lateral fit refused with the reason printed above
    params = json.loads((out / "fit.json").read_text("utf-8"))["parameters"]
    mass = next(q for q in params if q["key"] == "body.mass_kg")
    lo, hi = mass["ci95"]
    assert mass["identified"] and lo < mass["value"] < hi
    assert float(mass_line.split("=")[1].split("#")[0]) == pytest.approx(mass["value"], rel=1e-4)
    assert mass["segments"] and all(0.0 <= a < b for a, b in mass["segments"])
    lateral_entry = next(q for q in params if q["key"].startswith("lateral"))
    assert not lateral_entry["identified"] and lateral_entry["value"] is None
    assert "straight driving says nothing" in lateral_entry["reason"]


def test_fit_refuses_bad_input_in_one_line(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.csv: no such log file" in err[0]


RAV4_LOG = "data/logs/comma2k19_rav4_2017.csv"


def test_rav4_held_out_part_the_fit_refuses_what_does_not_generalise():
    """The issue's hold-out check on the real minute: the last 30 % unseen by the fit. Its
    gentle highway steering informs the sensor terms (offsets, biases, the steering signal's
    delay) but not the car's values: freeing them does not lower the errors on windows the fit
    did not see (cross-validation), so none is written, and the fitted car replays the held-out
    part no worse than the file's (docs/fit.md#the-shipped-rav4-minute)."""
    with resources.as_file(resources.files("singletrack") / RAV4_LOG) as path:
        run = run_fit([path], BASE, hold_out=0.3)
    (_, before, after, split) = run.replays[0]
    held = after.t >= split
    assert np.isfinite(after.model["yaw_rate_dps"][held]).sum() > 0.8 * held.sum()
    for col in ("yaw_rate_dps", "vx_mps"):
        assert after.rms(col, held) <= before.rms(col, held)
    refused = {r.what: r.why for r in run.result.refusals}
    assert "cross-validation" in refused.get("steering ratio", ""), refused
    assert not [k for k in run.values if k.startswith(("steering.", "tyre", "body."))], run.values
    delay = run.result.get("steering signal delay")
    assert delay is not None and abs(delay.value) < 0.1  # a bus's lag, not the car's response
    assert "peak friction" in refused and "engine torque scale" in refused
    assert any("closed throttle in an automatic" in why for why in refused.values())


def test_values_the_compiled_replay_does_worse_with_are_not_written():
    """Over the whole RAV4 minute the force balance finds a mass, f0 and two gear ratios with
    which the compiled model replays the minute's speed worse than with the file's: they are
    refused, not written."""
    with resources.as_file(resources.files("singletrack") / RAV4_LOG) as path:
        run = run_fit([path], BASE, hold_out=0.0)
    refused = {r.what: r.why for r in run.result.refusals}
    assert "replays the fitted part's speed no better" in refused.get("mass", ""), refused.get("mass")
    assert not [k for k in run.values if k.startswith(("body.mass", "rolling", "gearbox", "aero", "engine"))]
    (_, before, after, _) = run.replays[0]
    assert after.rms("vx_mps") <= before.rms("vx_mps")


def test_replay_with_the_logged_grade_follows_the_speed_better():
    """The RAV4 minute climbs and falls by about 5 % (the camera pose's grade): the replay that
    knows it must follow the logged speed more closely than one on a level road."""
    from singletrack.fit.replay import Corrections, replay
    from singletrack.fit.segments import to_grid
    from singletrack.logs import read_log

    with resources.as_file(resources.files("singletrack") / RAV4_LOG) as path:
        grid = to_grid(read_log(path), "rav4")
    grade = grid.get("road_grade_pct")
    assert np.nanmax(grade) > 3.0 and np.nanmin(grade) < -3.0
    vehicle = load_vehicle(BASE)
    level = to_grid(read_log(path), "rav4")
    del level.cols["road_grade_pct"]
    ratio = vehicle.get("steering.steering_ratio")
    with_grade = replay(grid, vehicle, ratio, Corrections())
    without = replay(level, vehicle, ratio, Corrections())
    assert with_grade.rms("vx_mps") < 0.7 * without.rms("vx_mps")


def test_replay_with_the_logged_bank_follows_the_yaw_rate_better():
    """The camera pose's roll about its mean (0.23 deg RMS over the RAV4 minute) is the road's
    bank: the driver steers against its pull, so a replay on a road without it turns where the
    car did not."""
    from singletrack.fit.replay import Corrections, replay
    from singletrack.fit.segments import to_grid
    from singletrack.logs import read_log

    with resources.as_file(resources.files("singletrack") / RAV4_LOG) as path:
        grid = to_grid(read_log(path), "rav4")
        flat = to_grid(read_log(path), "rav4")
    del flat.cols["road_bank_deg"]
    vehicle = load_vehicle(BASE)
    ratio = vehicle.get("steering.steering_ratio")
    banked, level = replay(grid, vehicle, ratio, Corrections()), replay(flat, vehicle, ratio, Corrections())
    assert banked.rms("yaw_rate_dps") < 0.97 * level.rms("yaw_rate_dps")


def test_validate_log_passes_the_shipped_rav4_minute(tmp_path, capsys):
    """The built-in car against its own measured minute (docs/fit.md#validating-a-vehicle-against-a-log)."""
    with resources.as_file(resources.files("singletrack") / RAV4_LOG) as path:
        code = main(["validate", "--log", str(path), "--vehicle", BASE, "--out", str(tmp_path), "--no-figures"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    report = (tmp_path / "report.md").read_text("utf-8")
    assert "no model can match an a_y that its own log's kinematics do not" in report


def test_replay_pedal_is_closed_where_the_logged_torque_is_near_zero():
    """An engine controller's torque estimate reads about 0 at fuel cut, not the drag the engine
    makes: there the replay's pedal is 0 (the model's drag curve acts), elsewhere the pedal that
    gives the logged torque at the logged engine speed."""
    from singletrack.fit.estimators import CLOSED_TORQUE
    from singletrack.fit.replay import _pedal
    from singletrack.fit.segments import Grid

    t = np.arange(4) * 0.02
    torque = np.array([0.0, CLOSED_TORQUE, 50.0, 150.0])
    grid = Grid(t, {"engine_torque_nm": torque, "engine_speed_rpm": np.full(4, 2000.0)}, "unit")
    car = Car.from_vehicle(load_vehicle(BASE))
    pedal = _pedal(grid, car, invert=True)
    assert pedal[0] == 0.0 and pedal[1] == 0.0
    w = 2000.0 * math.pi / 30.0
    tmax, tdrag = car.full_load(w), car.drag(w)
    for k in (2, 3):  # the model's torque at that pedal is the logged one
        assert pedal[k] * tmax - (1.0 - pedal[k]) * tdrag == pytest.approx(torque[k], rel=1e-9)


def test_validate_log_passes_a_log_of_the_car_itself(tmp_path, capsys):
    path = _log(tmp_path, "own.csv", load_vehicle(BASE), steer=True)
    out = tmp_path / "val"
    code = main(["validate", "--log", str(path), "--vehicle", BASE, "--out", str(out), "--no-figures"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    report = (out / "report.md").read_text("utf-8")
    for what in ("yaw rate RMS error", "a_y RMS error", "speed RMS error", "engine speed RMS error"):
        assert what in report
    assert "1 of 1 checks pass" in printed


def test_validate_log_refuses_a_missing_log_in_one_line(tmp_path, capsys):
    code = main(["validate", "--log", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "v")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "nope.csv: no such log file" in err[0]


def test_toml_writer_replaces_a_value_in_its_section_and_adds_a_missing_one():
    lines = ["[body]", "mass_kg = 1500.0  # old", "[aero]", "drag_coefficient = 0.3"]
    assert _set(lines, "body", "mass_kg", 1600.0, "fitted: x")
    assert lines[1] == "mass_kg = 1600  # fitted: x" and lines[3] == "drag_coefficient = 0.3"
    assert _set(lines, "aero", "lift_coefficient", 0.1, "fitted: y")
    assert lines[3:5] == ["lift_coefficient = 0.1  # fitted: y", "drag_coefficient = 0.3"]
    assert not _set(lines, "steering", "steering_ratio", 15.0, "z")
