"""Road heights to grade, bank and vertical motion (docs/reference/inputs-outputs.md#inputs, #outputs)."""

import math

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.physics import road

L, TF, TR, A, B = 2.76, 1.5, 1.513, 1.38, 1.38


def test_grade_from_front_and_rear_heights():
    z = 0.2 * L
    assert road.grade_angle(z, z, 0.0, 0.0, L) == pytest.approx(math.atan(0.2))
    assert road.grade_angle(0.0, 0.0, z, z, L) == pytest.approx(-math.atan(0.2))
    assert road.grade_angle(1.0, 1.0, 1.0, 1.0, L) == 0.0


def test_bank_from_left_right_differences():
    phi = road.bank_angle(0.0, 0.15, 0.0, 0.1513, TF, TR)
    assert phi == pytest.approx(math.atan(0.1))
    assert road.bank_angle(0.15, 0.0, 0.1513, 0.0, TF, TR) == pytest.approx(-math.atan(0.1))


def test_cg_height_is_the_lever_rule():
    assert road.cg_height(1.0, 1.0, 0.0, 0.0, 1.0, 3.0) == pytest.approx(0.75)
    assert road.cg_height(1.0, 1.0, 0.0, 0.0, A, B) == pytest.approx(0.5)


def test_filter_time_constant_is_at_least_ten_steps():
    assert road.filter_time_constant(0.001) >= 0.01
    assert road.filter_time_constant(0.05) >= 0.5


def test_ramp_derivative_converges_without_a_spike():
    dt, tau, c = 0.001, 0.1, 0.3
    f = df = 0.0
    d1s = []
    for k in range(3000):
        d1, d2, f, df = road.filtered_derivatives(c * k * dt, f, df, tau, dt)
        d1s.append(d1)
    d1s = np.array(d1s)
    assert d1s[-1] == pytest.approx(c, rel=1e-6)
    assert d1s.max() <= c * (1 + 1e-9)  # first order: approaches the slope from below


@pytest.mark.parametrize("variant", ["default", "thesis"])
def test_road_ramp_gives_vertical_speed_and_pitch(variant):
    """All four wheels rise at 0.1 m/s: v_z -> 0.1 m/s; a front-only rise pitches nose up (pitch < 0)."""
    sim = Simulator(variant=variant)
    for k in range(3000):
        z = 0.1 * k * sim.dt
        y = sim.step({"z_fr": z, "z_fl": z, "z_rr": z, "z_rl": z})
    assert y["vz_mps"] == pytest.approx(0.1, rel=1e-3)
    assert y["pitch_rate_dps"] == pytest.approx(0.0, abs=1e-12)
    assert y["vx_mps"] == 0.0
    sim = Simulator(variant=variant)
    for k in range(3000):
        z = 0.05 * k * sim.dt
        y = sim.step({"z_fr": z, "z_fl": z})
    # pitch = -alpha_g; d alpha_g / dt ~ (0.05 / L) / (1 + (z/L)^2) at z = 0.15 m
    expected = -math.degrees(0.05 / L / (1 + (0.15 / L) ** 2))
    assert y["pitch_rate_dps"] == pytest.approx(expected, rel=0.01)
    assert y["vz_mps"] == pytest.approx(0.05 * B / L, rel=1e-3)


def test_flat_road_has_no_roll_or_pitch():
    sim = Simulator(initial={"vx_mps": 15.0})
    for _ in range(100):
        y = sim.step({"steering_wheel": 0.1})
    assert y["roll_rate_dps"] == 0.0 and y["pitch_rate_dps"] == 0.0 and y["vz_mps"] == 0.0


@pytest.mark.parametrize("variant, bank_term", [("default", True), ("thesis", False)])
def test_bank_gravity_in_the_lateral_balance(variant, bank_term):
    """Left side 0.1 T up (phi = atan 0.1): m a_y = F_y,tyres - m g sin(phi) in the default
    variant (docs/reference/equations.md#equations-of-motion [beyond]); the thesis has no bank term. Axle loads carry
    cos(phi)."""
    sim = Simulator(variant=variant, initial={"vx_mps": 20.0})
    zl = {"z_fl": 0.1 * TF, "z_rl": 0.1 * TR}
    rows = [sim.step(zl) for _ in range(1000)]
    phi = math.atan(0.1)
    m, g = 1400.0, 9.81
    for y in rows[::100]:
        d = math.radians(y["steer_deg"])
        lat = y["fy_front_n"] * math.cos(d) + y["fx_front_n"] * math.sin(d) + y["fy_rear_n"]
        grav = m * g * math.sin(phi) if bank_term else 0.0
        assert m * y["ay_mps2"] == pytest.approx(lat - grav, rel=1e-9, abs=1e-6)
    if bank_term:
        assert rows[-1]["vy_mps"] < 0.0  # it drifts down the bank (to the right)
        lift = 0.5 * 1.2 * 2.18 * 0.1 * rows[1]["vx_mps"] ** 2
        assert rows[1]["fz_front_n"] + rows[1]["fz_rear_n"] == pytest.approx(m * g * math.cos(phi) - lift, rel=1e-6)
