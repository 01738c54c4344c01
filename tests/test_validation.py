"""The validation battery (``singletrack validate``), its references, and the path driver.

The full battery runs once for the file (the default car at 1 ms, as the docs' tables show it):
its checks must pass, and the docs' generated figures must be what it and the code give
(``tools/doc_figures.py --check`` on this run, instead of a second run of the battery in a
process of its own). ``--quick`` runs through the command's tests below."""

import math

import numpy as np
import pytest

import singletrack
from script_helpers import load_script
from singletrack.cli import main
from singletrack.errors import ScenarioError
from singletrack.params import Vehicle, load_vehicle, vehicle_from_dict
from singletrack.scenario import load_scenario, scenario_from_dict
from singletrack.validation import run_battery, theory
from singletrack.validation.core import Metric
from singletrack.validation.dlc import DoubleLaneChange
from singletrack.validation.report import write_report


@pytest.fixture(scope="module")
def battery():
    return run_battery()


# ---- the battery -------------------------------------------------------------------------------


def test_the_battery_passes_on_the_default_car(battery):
    failed = [
        f"{c.key}: {m.name} ref {m.reference_text()} measured {m.measured_text()} tol {m.tolerance_text()}"
        for c in battery
        for m in c.metrics
        if not m.advisory and not m.passed
    ]
    assert not failed, "\n".join(failed)
    keys = {c.key for c in battery}
    assert keys == {
        "steady_state",
        "understeer",
        "step_steer",
        "coast_down",
        "acceleration",
        "braking",
        "low_speed",
        "lane_change",
        "report_drives",
        "step_size",
        "tyre_forces",
        "motion_filters",
        "motion_tilt",
        "motion_drives",
        "motion_bare_filters",
        "motion_limits",
        "motion_mpc",
        "wheels",
        "limit_balance",
        "shifts",
        "engine_restarts",
        "relaxation",
    }


def test_the_docs_figures_are_what_this_battery_and_the_code_give(battery, capsys):
    """What ``.ci/checks`` runs as ``python tools/doc_figures.py --check``, on this file's battery."""
    tool = load_script("tools/doc_figures.py")
    assert tool.main(["--check"], battery=battery) == 0, capsys.readouterr().err


def test_every_check_has_a_reference_a_justified_tolerance_and_numbers(battery):
    for c in battery:
        assert c.reference and c.justification and c.metrics, c.key
        for m in c.metrics:
            assert math.isfinite(m.measured), (c.key, m.name)
            assert m.tolerance >= 0.0


def test_report_has_the_table_and_one_readable_figure_per_check(battery, tmp_path):
    md, ht = write_report(battery, tmp_path, {"vehicle": "test"})
    text = md.read_text(encoding="utf-8")
    assert "| check | quantity | reference | measured | tolerance | result |" in text
    page = ht.read_text(encoding="utf-8")
    for c in battery:
        png = tmp_path / f"{c.key}.png"
        assert png.is_file() and png.stat().st_size > 10_000, c.key
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"({c.key}.png)" in text and f"src='{c.key}.png'" in page


def test_a_wrong_reference_makes_the_battery_fail_and_the_command_exit_non_zero(monkeypatch, tmp_path, capsys):
    # 3 % more resistance in the reference: the coast-down check must catch it
    original = theory.Car.resistance
    monkeypatch.setattr(theory.Car, "resistance", lambda self, v, grade=0.0: 1.03 * original(self, v, grade))
    code = main(["validate", "--quick", "--only", "coast_down", "--out", str(tmp_path), "--no-figures"])
    assert code == 1
    assert "FAIL" in capsys.readouterr().out
    assert "FAIL" in (tmp_path / "report.md").read_text(encoding="utf-8")


def test_command_writes_the_report_and_exits_zero(tmp_path, capsys):
    code = main(["validate", "--quick", "--only", "braking,low_speed", "--out", str(tmp_path)])
    assert code == 0
    assert (tmp_path / "report.html").is_file() and (tmp_path / "braking.png").is_file()
    assert "2 of 2 checks pass" in capsys.readouterr().out


def test_command_rejects_bad_input_with_exit_2(tmp_path, capsys):
    assert main(["validate", "--vehicle", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == 2
    assert "nope.toml" in capsys.readouterr().err
    assert main(["validate", "--only", "no_such_check", "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize(
    "kind,ref,measured,tol,ok",
    [
        ("rel", 2.0, 2.01, 0.006, True),
        ("rel", 2.0, 2.02, 0.006, False),
        ("abs", 1.0, 1.3, 0.2, False),
        ("max", 0.0, 0.0, 0.0, True),
        ("max", 0.0, 1e-12, 0.0, False),
        ("min", 0.0, -0.1, 0.0, False),
        ("band", (1.0, 2.0), 1.5, 0.0, True),
        ("band", (1.0, 2.0), 2.5, 0.0, False),
        ("abs", 1.0, float("nan"), 1.0, False),
    ],
)
def test_metric_verdicts(kind, ref, measured, tol, ok):
    assert Metric("x", ref, measured, tol, "", kind).passed is ok


# ---- the references themselves, against closed forms ---------------------------------------------


def test_coast_down_reference_is_linear_without_speed_terms():
    car = theory.Car.from_vehicle(
        load_vehicle().with_values(
            {"aero.drag_coefficient": 0.0, "aero.lift_coefficient": 0.0, "rolling_resistance.k_s2pm2": 0.0}
        )
    )
    t = np.linspace(0.0, 10.0, 11)
    v = theory.coast_down(car, 20.0, 10.0, t)
    a = car.f0 * car.g * car.m / (car.m + car.j_w / car.r**2)
    assert np.allclose(v, 20.0 - a * t, rtol=0, atol=1e-8)


def _coefficient_brakes(overrides: dict) -> Vehicle:
    """The E90 with ``overrides`` and without its brake torques: the report's coefficient
    brakes (eq. 1-23), as a file without [brakes] front/rear_torque_max_nm brakes."""
    values = load_vehicle().with_values(overrides).values
    data: dict = {}
    for path, value in values.items():
        if path not in ("brakes.front_torque_max_nm", "brakes.rear_torque_max_nm"):
            section, _, key = path.rpartition(".")
            (data.setdefault(section, {}) if section else data)[key] = value
    return vehicle_from_dict(data)


def test_stopping_distance_reference_is_v2_over_2a_without_resistance():
    car = theory.Car.from_vehicle(
        _coefficient_brakes(
            {
                "aero.drag_coefficient": 0.0,
                "aero.lift_coefficient": 0.0,
                "rolling_resistance.k_s2pm2": 0.0,
                "rolling_resistance.f0": 0.0,
            }
        )
    )
    s, simple = theory.stopping_distance(car, 25.0)
    assert s == pytest.approx(simple, rel=1e-9)
    assert simple == pytest.approx(25.0**2 / (2 * 0.9 * 9.81 * 1400 / (1400 + 4.8 / 0.308**2)), rel=1e-12)


def test_linear_single_track_reference_matches_the_textbook_forms():
    car = theory.Car.from_vehicle(load_vehicle())
    c1, c2 = car.cornering_stiffness()
    # the E90's PAC2002 tyre (wheel spin states), its LKY (4 digits) scaled to B C F_z of [tyre_front]
    assert c1 == pytest.approx(11.2 * 1.3 * 1400 * 9.81 * 1.38 / 2.76, rel=1e-4)
    report = theory.Car.from_vehicle(load_vehicle(), variant="thesis")  # B C mu F_z,static itself
    assert report.cornering_stiffness()[0] == pytest.approx(11.2 * 1.3 * 1400 * 9.81 * 1.38 / 2.76)
    k = car.understeer_gradient()
    assert math.degrees(k) * 9.81 == pytest.approx(0.916, abs=0.001)  # deg/g, docs/reference/vehicle-data.md says ~0.9
    u = 25.0
    so = car.second_order(u)
    t = np.linspace(0.0, 5.0, 5001)
    r = car.yaw_response(u, t, np.full_like(t, 0.01))
    assert r[-1] == pytest.approx(0.01 * car.steady_gains(u)[0], rel=1e-6)
    assert so["gain"] == pytest.approx(car.steady_gains(u)[0], rel=1e-12)


def test_top_speed_reference_is_a_power_balance():
    car = theory.Car.from_vehicle(load_vehicle())
    v = theory.top_speed(car, 6)
    assert car.drive_force(v, 6) * v == pytest.approx(car.resistance(v) * v, rel=1e-9)


# ---- the path-following driver -------------------------------------------------------------------


def circle_path(radius, n=800):
    a = np.linspace(0.0, 2.0 * np.pi, n)
    return [[float(radius * np.sin(x)), float(radius * (1.0 - np.cos(x)))] for x in a]


def test_driver_follows_a_circle_at_its_geometric_radius():
    radius = 30.0
    sc = scenario_from_dict(
        {
            "name": "circle",
            "duration_s": 16.0,
            "path": circle_path(radius),
            "initial": {"vx_mps": 10.0, "gear": 2},
            "inputs": {"target_speed_mps": 10.0, "gear_type_switch": 1, "automatic_gear": 6},
        }
    )
    res = singletrack.simulate(sc)
    t = res["time_s"]
    sel = (t > 4.0) & (t < 16.0)
    dist = np.hypot(res["x_m"][sel], res["y_m"][sel] - radius)
    # the CoG runs on sqrt(R^2 + b^2) when the rear axle is on the path: within 15 cm of that
    assert np.max(np.abs(dist - math.hypot(radius, 1.38))) < 0.15
    v2 = res["vx_mps"][sel] ** 2 + res["vy_mps"][sel] ** 2
    assert np.mean(res["ay_mps2"][sel]) == pytest.approx(np.mean(v2 / dist), rel=0.005)  # a_y = V^2 / R


def test_double_lane_change_geometry_and_cone_hits():
    dlc = DoubleLaneChange(1.8)
    assert dlc.width_a == pytest.approx(1.1 * 1.8 + 0.25)
    (_, _, ra, _), (_, _, rb, _), (_, _, rc, _) = dlc.lanes
    assert rb - ra == pytest.approx(3.5) and rc == ra
    cx, cy = dlc.cones()
    # a car standing on a cone hits it; one beside the track hits none
    x = np.array([cx[0]])
    assert 0 in dlc.cones_hit(x, np.array([cy[0]]), np.zeros(1), 1.4, 1.4)
    assert dlc.cones_hit(np.array([30.0]), np.array([-10.0]), np.zeros(1), 1.4, 1.4) == []
    assert dlc.clearance(np.array([30.0]), np.array([-10.0]), np.zeros(1), 1.4, 1.4) > 5.0


def test_path_in_a_scenario_file(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(
        'name = "p"\nduration_s = 3.0\npath = [[0, 0], [50, 0], [100, 5]]\n'
        "[initial]\nvx_mps = 10.0\ngear = 2\n"
        "[inputs]\ntarget_speed_mps = 10.0\ngear_type_switch = 1\nautomatic_gear = 6\n",
        encoding="utf-8",
    )
    sc = load_scenario(f)
    assert sc.uses_path and sc.path[-1] == (100.0, 5.0)
    res = singletrack.simulate(sc)
    assert np.max(np.abs(res["y_m"])) < 0.05  # straight section: stays on the line
    g = tmp_path / "q.toml"
    g.write_text(
        'name = "q"\nduration_s = 1.0\n[inputs]\npath = [[0, 0], [10, 0]]\ntarget_speed_mps = 5.0\n', encoding="utf-8"
    )
    assert load_scenario(g).uses_path


@pytest.mark.parametrize(
    "data,message",
    [
        ({"path": [[0, 0], [1, 0]]}, "target_speed_mps"),
        ({"path": [[0, 0], [1, 0]], "inputs": {"target_speed_mps": 3, "steer_deg": 1}}, "inputs.steer_deg"),
        ({"path": [[0, 0], [1, 0]], "inputs": {"target_speed_mps": 3, "steering_wheel": 0.1}}, "inputs.steering_wheel"),
        ({"path": [[0, 0], [0, 0]], "inputs": {"target_speed_mps": 3}}, "path[1]"),
        ({"path": [[0, 0]], "inputs": {"target_speed_mps": 3}}, "at least two"),
        ({"path": [[0, 0], [1, "a"]], "inputs": {"target_speed_mps": 3}}, "path[1] y_m"),
        ({"path": [[0, 0], [1, 0]], "inputs": {"target_speed_mps": 3, "path": [[0, 0], [2, 0]]}}, "once"),
    ],
)
def test_bad_paths_are_rejected_naming_the_key(data, message):
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        scenario_from_dict({"name": "bad", "duration_s": 1.0, **data})


def test_locked_wheel_stopping_reference_is_v2_over_2_mu_g():
    car = theory.Car.from_vehicle(
        _coefficient_brakes(
            {"aero.drag_coefficient": 0.0, "aero.lift_coefficient": 0.0, "environment.road_friction": 0.5}
        )
    )
    s, _ = theory.stopping_distance(car, 20.0)
    assert s == pytest.approx(20.0**2 / (2 * 0.5 * 9.81), rel=1e-9)  # both axles slide: no inertia, no rolling


@pytest.mark.parametrize(
    "overrides",
    [
        {"environment.road_friction": 0.6},  # both axles lock under full braking
        {"final_drive.driven_axle": "front", "body.cg_to_front_axle_m": 1.1},  # drive force on the steered axle
    ],
)
def test_other_cars_pass_the_steady_state_and_braking_checks(overrides):
    checks = run_battery(load_vehicle().with_values(overrides), quick=True, only=("steady_state", "braking"))
    assert len(checks) == 2
    bad = [(c.key, m.name, m.measured_text(), m.reference_text()) for c in checks for m in c.metrics if not m.passed]
    assert not bad, bad
