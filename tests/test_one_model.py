"""One longitudinal model per variant: every vehicle file runs the wheel model in the default
variant (docs/model.md "Wheels that spin and slip"), schema-1 files and files without
[tyre_model] included, on the reference tyre matched to the file's own Magic Formula; the
thesis variant runs the report's model for every file.

References are independent of the model code: the file's B C F_z against the independent
PAC2002 evaluation (validation/pac2002_reference), and the kinetic energy of a spinning car.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.errors import ParameterError
from singletrack.params import P, load_vehicle, pack, vehicle_from_dict
from singletrack.signals import INPUT_NAMES, N_OUTPUTS, OUTPUT_NAMES
from singletrack.validation import pac2002_reference as ref

MY_CAR = Path(__file__).resolve().parents[1] / "examples" / "my_car.toml"
COL = {n: i for i, n in enumerate(OUTPUT_NAMES)}
RPM = math.pi / 30.0


def _nest(values: dict) -> dict:
    data: dict = {}
    for path, value in values.items():
        section, _, key = path.rpartition(".")
        (data.setdefault(section, {}) if section else data)[key] = value
    return data


def schema_1_rav4():
    """The RAV4 written as a schema-1 file: no [tyre_model], no [wheels] spin_states."""
    values = {k: v for k, v in load_vehicle("toyota_rav4_2017").values.items() if k != "wheels.spin_states"}
    values["schema_version"] = 1
    return vehicle_from_dict(_nest(values), "rav4-schema-1")


VEHICLES = {"my_car": lambda: load_vehicle(MY_CAR), "rav4_schema_1": schema_1_rav4}


@pytest.mark.parametrize("name", VEHICLES)
def test_every_file_runs_the_wheel_model_in_default_and_the_report_in_thesis(name):
    veh = VEHICLES[name]()
    assert veh.tyre_table is None and "wheels.spin_states" not in veh.values
    assert pack(veh, "default")[0][P.F_WHEELS] == 1.0
    assert pack(veh, "thesis")[0][P.F_WHEELS] == 0.0
    # the driven wheels of the wheel model slip ahead of the road under full throttle in 1st
    sim = Simulator(vehicle=veh, initial={"vx_mps": 5.0, "gear": 1})
    rows = [sim.step({"manual_gear_stick": 1, "throttle_pedal": 1.0}) for _ in range(300)]
    driven = "rear" if veh.values["final_drive.driven_axle"] == "rear" else "front"
    assert rows[-1][f"slip_ratio_{driven}"] > 0.01
    r = veh.values["wheels.dynamic_radius_m"]
    assert rows[-1][f"wheel_speed_{driven}_rpm"] * RPM * r > rows[-1]["vx_mps"] * 1.01
    # the report's model has no wheel states: slip 0, wheels at u / r
    sim = Simulator(vehicle=veh, variant="thesis", initial={"vx_mps": 5.0, "gear": 1})
    rows = [sim.step({"manual_gear_stick": 1, "throttle_pedal": 1.0}) for _ in range(300)]
    assert rows[-1][f"slip_ratio_{driven}"] == 0.0
    assert rows[-1][f"wheel_speed_{driven}_rpm"] * RPM * r == pytest.approx(rows[-1]["vx_mps"], rel=1e-12)


@pytest.mark.parametrize("name", VEHICLES)
def test_a_file_without_tyre_model_gets_its_own_cornering_stiffness(name):
    """docs/model.md "Tyres of a file without [tyre_model]": the reference tyre with each axle's
    cornering stiffness at its static load (two tyres at half of it) equal to the file's
    B C F_z,static, evaluated independently; the longitudinal peak is the reference tyre's."""
    veh = VEHICLES[name]()
    v = veh.values
    m, g = v["body.mass_kg"], v["environment.gravity_mps2"]
    wb, a = v["body.wheelbase_m"], v["body.cg_to_front_axle_m"]
    for axle, coeffs, fz in (
        ("front", veh.tyre_model.front, m * g * (wb - a) / wb),
        ("rear", veh.tyre_model.rear, m * g * a / wb),
    ):
        h = 1e-6
        fy = ref.axle(coeffs, np.zeros(2), np.array([h, -h]), fz, 1.0)[1]
        c_alpha = (fy[0] - fy[1]) / (2 * h)
        bc = v[f"tyre_{axle}.b_per_rad"] * v[f"tyre_{axle}.c_shape"]
        assert abs(c_alpha) == pytest.approx(bc * fz, rel=1e-4)


def test_spin_states_false_is_refused_in_one_line_naming_the_key():
    with pytest.raises(ParameterError) as err:
        load_vehicle().with_values({"wheels.spin_states": False})
    message = str(err.value)
    assert "\n" not in message
    assert "wheels.spin_states = false" in message and "axle-mode model" in message
    with pytest.warns(FutureWarning, match=r"wheels.spin_states = true: the key is deprecated and does nothing"):
        kept = load_vehicle().with_values({"wheels.spin_states": True})
    assert kept.values["wheels.spin_states"] is True


def test_the_built_in_cars_no_longer_carry_spin_states():
    for name in ("bmw_e90_320i", "toyota_rav4_2017"):
        assert "wheels.spin_states" not in load_vehicle(name).values


def _kinetic_energy(rows, veh):
    v = veh.values
    jw = 2.0 * v["wheels.inertia_each_kgm2"]
    r = np.radians(rows[:, COL["yaw_rate_dps"]])
    wf = rows[:, COL["wheel_speed_front_rpm"]] * RPM
    wr = rows[:, COL["wheel_speed_rear_rpm"]] * RPM
    u, vy = rows[:, COL["vx_mps"]], rows[:, COL["vy_mps"]]
    return (
        0.5 * v["body.mass_kg"] * (u * u + vy * vy)
        + 0.5 * v["body.yaw_inertia_kgm2"] * r * r
        + 0.5 * jw * (wf * wf + wr * wr)
    )


@pytest.mark.parametrize("name", VEHICLES)
@pytest.mark.parametrize("dt", [0.01, 0.05])
@pytest.mark.parametrize("brake", [0.0, 0.6])
def test_energy_never_rises_in_a_violent_spin_at_large_steps(name, dt, brake):
    """A car thrown into a spin (25 m/s, 6 m/s sideways, 120 deg/s), clutch pressed, no
    throttle, braked or free, at 10 and 50 ms: its kinetic energy (body, yaw, wheels) never
    rises, row to row, beyond what the tyres' elastic deflection may give back (< 300 J, as
    tests/test_wheels.py bounds it). (The axle-mode model these files ran before gained
    8.8 kJ at 50 ms with my_car.toml.)"""
    veh = VEHICLES[name]()
    sim = Simulator(vehicle=veh, dt=dt, initial={"vx_mps": 25.0, "vy_mps": 6.0, "yaw_rate_dps": 120.0})
    u = np.zeros(len(INPUT_NAMES))
    for key, value in (("contact_key", 1.0), ("clutch_pedal", 1.0), ("brake_pedal", brake), ("steering_wheel", 0.5)):
        u[INPUT_NAMES.index(key)] = value
    rows = np.empty((int(round(4.0 / dt)), N_OUTPUTS))
    for k in range(rows.shape[0]):
        sim.step_array(u, rows[k])
    e = _kinetic_energy(rows, veh)
    rise = e - np.minimum.accumulate(e)
    assert rise.max() <= 300.0, f"energy rose by {rise.max():.3g} J"
    assert e[-1] < 0.5 * e[0]
