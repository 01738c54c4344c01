"""The tyres' transient forces on the wheel model (docs/tyres.md "Transient forces").

References independent of the model's code: the analytic first-order lag on the relaxation
length, sigma_alpha written again from the tyre file's PTY1, PTY2, FNOMIN (numpy, with
sin/atan where the model has a rational form), the PAC2002 curve restated in numpy
(validation/pac2002_reference.py) at the wheel's kinematic slip, and the sign of a_x.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import singletrack as st
from singletrack.params import T, load_vehicle, pack, tyre_offset
from singletrack.physics import pac2002, wheels
from singletrack.scenario import scenario_from_dict
from singletrack.signals import INPUT_NAMES, N_OUTPUTS, OUTPUT_NAMES, S
from singletrack.validation import pac2002_reference as ref

DTS = (0.001, 0.01)
COL = {n: i for i, n in enumerate(OUTPUT_NAMES)}
RPM = math.pi / 30.0
CAR = "bmw_e90_320i"


def run(inputs, duration, dt, initial=None, driver_aids=None):
    data = {"name": "relax", "duration_s": duration, "inputs": inputs}
    if initial:
        data["initial"] = initial
    return st.simulate(scenario_from_dict(data), vehicle=CAR, dt=dt, driver_aids=driver_aids)


@pytest.fixture(scope="module")
def car():
    veh = load_vehicle(CAR)
    p, tab = pack(veh)
    return veh, tab.reshape(tab.size)


# ---- the lateral lag ------------------------------------------------------------------------


@pytest.mark.parametrize("fz_axle", [500.0, 4000.0, 7400.0, 12000.0, 40000.0])
def test_sigma_alpha_is_the_tyre_files_formula_at_every_load(car, fz_axle):
    veh, flat = car
    for row, coeffs in ((T.TYRE_FRONT, veh.tyre_model.front), (T.TYRE_REAR, veh.tyre_model.rear)):
        fz = min(0.5 * fz_axle, coeffs["FZMAX"])
        fz0 = coeffs["FNOMIN"] * coeffs["LFZO"]
        by_hand = coeffs["PTY1"] * math.sin(2 * math.atan(fz / (coeffs["PTY2"] * fz0))) * coeffs["UNLOADED_RADIUS"]
        by_hand *= coeffs["LFZO"] * coeffs["LSGAL"]
        model = pac2002.lateral_relaxation_length(fz_axle, flat, tyre_offset(row))
        assert model == pytest.approx(by_hand, rel=1e-12)
        assert model == pytest.approx(float(ref.lateral_relaxation_length(coeffs, 0.5 * fz_axle)), rel=1e-12)
    assert pac2002.lateral_relaxation_length(0.0, flat, 0) == 0.0


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("speed", [0.5, 5.0, 40.0])
def test_the_lag_is_the_analytic_first_order_lag(dt, speed):
    """A unit step in the steady force: after each step 1 - exp(-v t / sigma), and the step's
    force the exact mean of that curve over the step."""
    sigma = 0.45
    f, ends, means = 0.0, [], []
    for _ in range(int(round(0.5 / dt))):
        f, mean = wheels.relaxation_lag(f, 1.0, speed, sigma, dt)
        ends.append(f)
        means.append(mean)
    t1 = dt * np.arange(1, len(ends) + 1)
    rate = speed / sigma
    assert np.max(np.abs(np.array(ends) - (1.0 - np.exp(-rate * t1)))) < 1e-12
    exact_mean = 1.0 - (np.exp(-rate * (t1 - dt)) - np.exp(-rate * t1)) / (rate * dt)
    assert np.max(np.abs(np.array(means) - exact_mean)) < 1e-12


def test_the_lag_holds_at_rest_is_stable_at_any_step_and_unwinds_at_its_end_value():
    assert wheels.relaxation_lag(123.0, -50.0, 0.0, 0.45, 0.01) == (123.0, 123.0)  # no drift, no 0 / 0
    end, mean = wheels.relaxation_lag(1.0, 2.0, 1e6, 1e-3, 0.01)  # a time constant far below the step
    assert end == 2.0 and abs(mean - 2.0) < 1e-6
    for x in (1e-12, 1e-6, 0.3, 3.0, 30.0):
        end, mean = wheels.relaxation_lag(1.0, 0.1, x, 1.0, 1.0)
        assert 0.1 < end < 1.0 and end <= mean <= 1.0  # decays monotonically, never past the target
        end, step = wheels.relaxation_lag(1.0, -0.5, x, 1.0, 1.0)  # the slip turns the force round
        assert step == end == -0.5 + 1.5 * math.exp(-x)


def ice_patch(dt):
    patch = [[0.0, 0.0], [2.0, 0.0], [2.0, 0.1], [3.0, 0.1], [3.0, 0.0]]
    inputs = {
        "steer_deg": 3.2,
        "target_speed_mps": 15.0,
        "gear_type_switch": 1,
        "automatic_gear": 6,
        "road_friction_front": patch,
        "road_friction_rear": patch,
    }
    return run(inputs, 3.5, dt, {"vx_mps": 15.0, "gear": 3})


@pytest.mark.parametrize("dt", DTS)
def test_side_force_builds_over_its_relaxation_length_after_an_ice_patch(dt, car):
    """Off the ice the side force needs some tens of ms (its relaxation length at 15 m/s) to
    come back: less than half of a_y's recovery (to its value 0.3 s later) in the first row, and
    90 % within 3 sigma_alpha / u (sigma_alpha at the static load; 1 ms: not within 5 ms)."""
    veh, _ = car
    res = ice_patch(dt)
    t, ay = res["time_s"], res["ay_mps2"]
    k = int(np.searchsorted(t, 3.0 - 0.5 * dt))
    lo, hi = ay[k - 1], ay[int(np.searchsorted(t, 3.3))]
    share = (ay[k:] - lo) / (hi - lo)
    assert share[0] < 0.5
    tau = float(ref.lateral_relaxation_length(veh.tyre_model.front, 0.25 * 9.81 * veh.get("body.mass_kg"))) / 15.0
    t90 = t[k + int(np.argmax(share >= 0.9))] - t[k] + dt
    assert t90 <= 3.0 * tau
    if dt == 0.001:
        assert t90 >= 0.005  # not a snap


def launch(dt, tcs):
    inputs = {"manual_gear_stick": 1, "throttle_pedal": 1.0, "clutch_pedal": [[0, 1], [0.5, 1], [0.51, 0]]}
    return run(inputs, 2.5, dt, driver_aids={"tcs": tcs})


@pytest.mark.parametrize("dt", DTS)
def test_a_sliding_tyre_gives_the_curves_force_at_the_wheels_slip(dt, car):
    """Clutch dump without TCS: on every row whose kinematic slip (omega r - u) / u is 2 or more
    (u >= 2 m/s, above the low-speed damping) the rear F_x is PAC2002's at that slip within
    1 % of F_z (the capped kappa' gave 0.74 F_z where the curve gives 0.66)."""
    veh, _ = car
    res = launch(dt, False)
    u = res["vx_mps"]
    slip = (res["wheel_speed_rear_rpm"] * RPM * veh.get("wheels.dynamic_radius_m") - u) / np.maximum(u, 1e-9)
    sel = (u >= 2.0) & (slip >= 2.0)
    assert sel.sum() * dt >= 0.1  # the flare lasts
    rear = {**veh.tyre_model.rear, **{k: 0.0 for k in ("PHX1", "PHX2", "PVX1", "PVX2")}}  # as params packs it
    fz = res["fz_rear_n"][sel]
    pac = ref.axle(rear, slip[sel], np.zeros(int(sel.sum())), fz, 1.0)[0]
    assert np.max(np.abs(res["fx_rear_n"][sel] - pac) / fz) < 0.01


@pytest.mark.parametrize("dt", DTS)
def test_no_shunt_once_a_tcs_launchs_clutch_locks(dt):
    """Full throttle, TCS on: once the clutch has locked a_x stays >= 0, and the TCS brake
    never stops the driven wheels while the car rolls."""
    res = launch(dt, True)
    t = res["time_s"]
    locked = (res["clutch_state"] == 2) & (t > 0.5)
    assert locked.any()
    assert res["ax_mps2"][t >= t[int(np.argmax(locked))]].min() >= 0.0
    assert not np.any((res["wheel_speed_rear_rpm"] == 0.0) & (res["vx_mps"] > 0.5))


@pytest.mark.parametrize("dt", DTS)
def test_a_car_at_rest_stays_at_rest_with_the_wheel_turned(dt):
    sim = st.Simulator(vehicle=CAR, dt=dt)
    u = np.zeros(len(INPUT_NAMES))
    u[INPUT_NAMES.index("contact_key")] = 1.0
    u[INPUT_NAMES.index("steering_wheel")] = 0.7
    y = np.empty(N_OUTPUTS)
    for _ in range(int(round(2.0 / dt))):
        sim.step_array(u, y)
    for name in ("vx_mps", "vy_mps", "yaw_rate_dps", "x_m", "y_m", "ay_mps2"):
        assert y[COL[name]] == 0.0, name
    assert sim.x[S.FY_FRONT] == 0.0 and sim.x[S.FY_REAR] == 0.0
