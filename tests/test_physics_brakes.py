"""Dynamic axle loads, service brake, handbrake and saturation (docs/reference/equations.md#brakes, eq. 1-23 ...
1-27)."""

import math

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.params import load_vehicle
from singletrack.physics import brakes
from singletrack.validation import pac2002_reference as ref

M, G, A, B, H = 1400.0, 9.81, 1.38, 1.38, 0.52
L = A + B


def test_dynamic_axle_loads_at_minus_5_mps2():
    fz1, fz2 = brakes.axle_loads(M, G, A, B, H, -5.0, 0.0, 0.0, 0.0, 0.0)
    # m g b / L = 6867 N each statically; m a_x h / L = 1400 * 5 * 0.52 / 2.76 = 1318.84 N transfers forward
    assert fz1 == pytest.approx(6867.0 + 1318.8406, rel=1e-6)
    assert fz2 == pytest.approx(6867.0 - 1318.8406, rel=1e-6)
    assert fz1 + fz2 == pytest.approx(M * G)


def test_axle_loads_with_grade_bank_and_lift():
    al, phi, lift = math.atan(0.2), math.radians(5.0), 400.0
    fz1, fz2 = brakes.axle_loads(M, G, A, B, H, 0.0, al, phi, lift, 0.0)
    assert fz1 + fz2 == pytest.approx(M * G * math.cos(al) * math.cos(phi) - lift)
    # uphill moves load to the rear: m g h sin(alpha) / L
    assert fz2 - fz1 == pytest.approx(2.0 * M * G * H * math.sin(al) * math.cos(phi) / L)
    # the aerodynamic pitch moment shifts load without changing the total
    p1, p2 = brakes.axle_loads(M, G, A, B, H, 0.0, 0.0, 0.0, 0.0, 276.0)
    assert p1 == pytest.approx(M * G / 2 - 100.0) and p2 == pytest.approx(M * G / 2 + 100.0)


def test_brake_demands_and_saturation():
    assert brakes.service_brake_demand(0.9, 8000.0, 0.5) == pytest.approx(3600.0)
    assert brakes.handbrake_demand(1.2, 5000.0, 1.0) == pytest.approx(6000.0)
    assert brakes.saturate(3600.0, 8000.0) == (3600.0, False)
    assert brakes.saturate(9000.0, 8000.0) == (8000.0, True)


def _brake_run(variant, mu, pedal, v0=20.0, seconds=0.5, values=None, driver_aids=None):
    veh = load_vehicle().with_values({"environment.road_friction": mu, **(values or {})})
    sim = Simulator(vehicle=veh, variant=variant, initial={"vx_mps": v0}, driver_aids=driver_aids)
    rows = [sim.step({"brake_pedal": pedal}) for _ in range(int(seconds / sim.dt))]
    return rows


@pytest.mark.parametrize("variant", ["default", "thesis"])
def test_unsaturated_braking_force_is_coefficient_times_weight(variant):
    # thesis, both coefficients 0.9: F_b1 + F_b2 = 0.9 pedal (F_z1 + F_z2) = 0.9 * 0.6 * m g,
    # whatever the transfer; default (wheel model): the E90's brake torques at 0.6 of full
    # pedal, 0.6 * (4830 + 2280) N m / 0.308 m (tests/test_brakes_torque.py), below the grip
    rows = _brake_run(variant, 1.0, 0.6)
    y = rows[-1]
    if variant == "default":
        assert y["brake_force_n"] == pytest.approx(0.6 * (4830.0 + 2280.0) / 0.308, rel=1e-9)
        assert y["abs_active"] == 0.0
    else:
        assert y["brake_force_n"] == pytest.approx(0.9 * 0.6 * (y["fz_front_n"] + y["fz_rear_n"]), rel=1e-9)
    assert y["fz_front_n"] + y["fz_rear_n"] == pytest.approx(
        M * G - 0.5 * 1.2 * 2.18 * 0.1 * y["vx_mps"] ** 2 if variant == "default" else M * G, rel=1e-9
    )
    if variant == "default":
        # the load transfer follows the deceleration: F_z1 - m g b/L = -m a_x h/L (a_x of the step before)
        ax_prev = rows[-2]["ax_mps2"]
        lift = 0.5 * 1.2 * 2.18 * 0.1 * y["vx_mps"] ** 2
        assert y["fz_front_n"] == pytest.approx((M * G * B - M * ax_prev * H - lift * B) / L, rel=1e-9)
    m_app = M + 4 * 1.2 / 0.308**2 if variant == "default" else M
    assert y["ax_mps2"] < -y["brake_force_n"] / m_app  # brakes plus resistance


def test_saturated_brakes_give_the_friction_limit():
    # the report's model: mu = 0.5 < 0.9: each axle saturates at mu F_z; total = mu m g (no
    # lift in the thesis). The wheel model's brakes are torques: the tests above and below.
    rows = _brake_run("thesis", 0.5, 1.0)
    y = rows[-1]
    total = y["fz_front_n"] + y["fz_rear_n"]
    assert y["brake_force_n"] == pytest.approx(0.5 * total, rel=1e-9)
    assert -y["fx_front_n"] - y["fx_rear_n"] == pytest.approx(0.5 * total, rel=1e-6)


def test_no_oscillation_of_the_load_transfer():
    """After the brake step the wheel-tyre mode (the wheel's inertia on the tyre's
    relaxation-length spring, docs/model.md) rings and dies out with the time constant
    2 sigma_kappa / v = 2 * 0.572 / 25 = 46 ms; from 150 ms (3 of them) on, the load transfer
    settles smoothly. Half pedal (0.5 * 23.1 kN, within the tyres' grip): a full pedal locks
    the E90's wheels, and then ABS modulates the brakes and with them the load transfer."""
    rows = _brake_run("default", 1.0, 0.5, v0=25.0, seconds=1.0)
    fz = np.array([r["fz_front_n"] for r in rows[150:]])
    # a smooth, monotone settle: never a reversal larger than the slow lift change
    d = np.diff(fz)
    assert np.all(np.abs(d) < 5.0)


def test_locked_wheels_decelerate_at_mu_g():
    """The report's model: both axles locked (mu = 0.5 < 0.9 pedal coefficient): the tyres
    slide, so the whole friction force is mu F_z (no rolling resistance on top: it would
    exceed the friction limit) and the wheels do not turn (their inertia takes no part):
    m a_x = -mu (F_z1 + F_z2) - F_aero exactly. (The wheel model's locked wheels are the
    next test.)"""
    rows = _brake_run("thesis", 0.5, 1.0, v0=20.0, seconds=0.5)
    for y in rows[10::50]:
        v = y["vx_mps"]
        drag = 0.5 * 1.2 * 2.18 * 0.29 * v * v
        assert M * y["ax_mps2"] == pytest.approx(-0.5 * (y["fz_front_n"] + y["fz_rear_n"]) - drag, rel=1e-9)


def test_locked_wheels_of_the_wheel_model_slide_at_the_tyres_sliding_force():
    """Wheel model, ABS off, mu = 0.5: the brakes (0.9 F_z > the tyre's peak) lock the wheels,
    the transient slip relaxes to kappa' = (omega r - u) / u = -1, and each axle slides at the
    PAC2002 F_x(kappa = -1) at its load, evaluated independently (validation/pac2002_reference):
    m a_x = F_x1 + F_x2 - F_aero, with no rolling resistance (the locked wheel does not roll)."""
    tm = load_vehicle().tyre_model
    # docs/model.md "Tyre shifts dropped": the model's tyres have no longitudinal shifts
    no_shift = {"PHX1": 0.0, "PHX2": 0.0, "PVX1": 0.0, "PVX2": 0.0}
    front, rear = {**tm.front, **no_shift}, {**tm.rear, **no_shift}
    rows = _brake_run("default", 0.5, 1.0, v0=20.0, seconds=1.0, driver_aids={"abs": False})
    for y in rows[700::100]:
        assert y["wheel_speed_front_rpm"] == 0.0 and y["wheel_speed_rear_rpm"] == 0.0
        v = y["vx_mps"]
        drag = 0.5 * 1.2 * 2.18 * 0.29 * v * v
        f1 = ref.axle(front, np.array([-1.0]), np.array([0.0]), y["fz_front_n"], 0.5)[0][0]
        f2 = ref.axle(rear, np.array([-1.0]), np.array([0.0]), y["fz_rear_n"], 0.5)[0][0]
        # kappa' relaxes to -1 at the rate u / (sigma (1 + d_c u)), the carcass damper's d_c
        # = 0.017 s/m (docs/model.md "Carcass damping"): about 23 1/s at 17 m/s, so within
        # exp(-23 * 0.65) = 3e-7 from 0.7 s on (without the damper 33 1/s: 0.6 s)
        assert y["fx_front_n"] == pytest.approx(f1, rel=1e-6)
        assert y["fx_rear_n"] == pytest.approx(f2, rel=1e-6)
        assert M * y["ax_mps2"] == pytest.approx(y["fx_front_n"] + y["fx_rear_n"] - drag, rel=1e-9)


@pytest.mark.parametrize("variant", ["default", "thesis"])
def test_a_slope_steeper_than_the_grip_slides_down_with_locked_wheels(variant):
    """mu = 0.3 on a 40 % slope, brakes fully on: mu cos(a) < sin(a), the car slides down with
    a = -g (sin a - mu cos a) (less the tiny aero drag), docs/reference/equations.md#longitudinal-motion "on a slope
    steeper than the
    holding force, the car rolls". Thesis: mu F_z per locked axle, exactly. Default (the wheel
    model): the tyres can hold no more than their peak, mu_peak F_z with mu_peak of the
    independent PAC2002 evaluation, and mu_peak cos(a) < sin(a) too, so it slides down."""
    veh = load_vehicle().with_values({"environment.road_friction": 0.3})
    sim = Simulator(vehicle=veh, variant=variant)
    zf = 0.4 * L
    rows = [sim.step({"z_fr": zf, "z_fl": zf, "brake_pedal": 1.0}) for _ in range(1000)]
    al = math.atan(0.4)
    tm = veh.tyre_model
    kappas = np.linspace(-1.0, 1.0, 2001)
    for y in rows[1::100]:
        drag = 0.5 * 1.2 * 2.18 * 0.29 * y["vx_mps"] ** 2
        fz = y["fz_front_n"] + y["fz_rear_n"]
        # default: F_z1 + F_z2 = m g cos(a) - lift; thesis: the report's static loads, m g
        assert fz == pytest.approx(M * G * (math.cos(al) if variant == "default" else 1.0), rel=1e-3)
        if variant == "thesis":
            assert M * y["ax_mps2"] == pytest.approx(-M * G * math.sin(al) + 0.3 * fz + drag, rel=1e-9)
        else:
            peak = sum(
                float(np.max(np.abs(ref.axle(c, kappas, np.zeros_like(kappas), y[f"fz_{axle}_n"], 0.3)[0])))
                for c, axle in ((tm.front, "front"), (tm.rear, "rear"))
            )
            assert peak < M * G * math.sin(al)
            assert abs(M * y["ax_mps2"] + M * G * math.sin(al) - drag) <= peak * (1.0 + 1e-9)
    assert rows[-1]["vx_mps"] < -0.5
