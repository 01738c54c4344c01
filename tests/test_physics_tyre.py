"""Tyres (docs/reference/equations.md#slip-angles, #tyre-force, #aligning-torques): slip kinematics, Magic Formula,
friction ellipse, aligning torques."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from singletrack.physics import tyre

B, C, E = 11.2, 1.30, -0.5
D = 1.0 * 1400.0 * 9.81 / 2.0  # mu * static front axle load


def test_magic_formula_at_zero_slip_is_zero():
    assert tyre.magic_formula(0.0, B, C, D, E)[0] == 0.0


def test_magic_formula_at_small_slip_is_the_cornering_stiffness():
    a = 1e-4
    fy, _ = tyre.magic_formula(a, B, C, D, E)
    assert fy == pytest.approx(B * C * D * a, rel=1e-6)
    # the default front axle's C_alpha = 100 kN/rad at the static load
    assert B * C * D == pytest.approx(100e3, rel=2e-3)


def test_magic_formula_peak_is_D_where_the_inner_angle_is_pi_over_2():
    # C atan(x - E (x - atan x)) = pi/2  <=>  x - E (x - atan x) = tan(pi / (2C))
    target = math.tan(math.pi / (2.0 * C))
    x_peak = brentq(lambda x: x - E * (x - math.atan(x)) - target, 0.0, 100.0)
    a_peak = x_peak / B
    fy, phi = tyre.magic_formula(a_peak, B, C, D, E)
    assert phi == pytest.approx(math.pi / 2)
    assert fy == pytest.approx(D, rel=1e-12)
    grid = np.linspace(0.0, 0.5, 5001)
    assert max(tyre.magic_formula(a, B, C, D, E)[0] for a in grid) <= D * (1 + 1e-12)
    # by hand: tan(pi/2.6) = 2.633 = 1.5 x - 0.5 atan(x) -> x = 2.1355, alpha = x / B = 0.1907 rad (10.9 deg)
    assert a_peak == pytest.approx(0.1907, abs=5e-4)


def test_magic_formula_is_odd():
    for a in (0.01, 0.05, 0.2):
        assert tyre.magic_formula(-a, B, C, D, E)[0] == pytest.approx(-tyre.magic_formula(a, B, C, D, E)[0])


def test_exact_slip_opposes_the_sliding_forwards_and_backwards():
    # patch sliding to the left (v_y > 0) -> alpha < 0 -> force to the right, going forwards or backwards
    assert tyre.slip_angle_exact(10.0, 1.0) == pytest.approx(-math.atan(0.1))
    assert tyre.slip_angle_exact(-10.0, 1.0) == pytest.approx(-math.atan(0.1))
    assert tyre.slip_angle_exact(0.0, 0.0) == 0.0
    assert tyre.slip_angle_exact(0.0, 1.0) == pytest.approx(-math.pi / 2)


def test_exact_slip_reduces_to_the_report_small_angle_form():
    # eq. 1-28, 1-29: alpha1 = delta - (v + a r)/u, alpha2 = -(v - b r)/u for small angles
    u, v, r, a, b, d = 20.0, 0.1, 0.05, 1.38, 1.38, 0.01
    fx, fy = tyre.front_patch_velocity(u, v, r, a, d)
    rx, ry = tyre.rear_patch_velocity(u, v, r, b)
    a1 = tyre.slip_angle_exact(fx, fy)
    a2 = tyre.slip_angle_exact(rx, ry)
    s1, s2 = tyre.slip_angles_small(u, v, r, a, b, d, u)
    assert a1 == pytest.approx(d - (v + a * r) / u, abs=2e-5)
    assert a2 == pytest.approx(-(v - b * r) / u, abs=2e-6)
    assert s1 == pytest.approx(d - (v + a * r) / u) and s2 == pytest.approx(-(v - b * r) / u)


def test_small_angle_slip_uses_sign_u_delta_in_reverse():
    s1, _ = tyre.slip_angles_small(-2.0, 0.0, 0.0, 1.38, 1.38, 0.1, 2.2)
    assert s1 == pytest.approx(-0.1)


def test_velocity_floor_eq_3_1():
    assert tyre.velocity_floor(0.0, 2.2, 4.0) == pytest.approx(2.2)
    assert tyre.velocity_floor(2.0, 2.2, 4.0) == pytest.approx(2.2 * math.sqrt(4.0 / 2.2))
    assert tyre.velocity_floor(-4.0, 2.2, 4.0) == pytest.approx(4.0)
    assert tyre.velocity_floor(7.0, 2.2, 4.0) == pytest.approx(7.0)
    # continuous and increasing
    s = np.linspace(0, 6, 601)
    f = np.array([tyre.velocity_floor(x, 2.2, 4.0) for x in s])
    assert np.all(np.diff(f) > 0)


def test_friction_ellipse():
    assert tyre.ellipse_lateral_capacity(5000.0, 3000.0) == pytest.approx(4000.0)
    assert tyre.ellipse_lateral_capacity(5000.0, -3000.0) == pytest.approx(4000.0)
    assert tyre.ellipse_lateral_capacity(5000.0, 6000.0) == 0.0


def test_sliding_force_opposes_the_sliding_velocity_with_mu_fz():
    fx, fy = tyre.sliding_force(5000.0, 3.0, -4.0)
    assert (fx, fy) == (pytest.approx(-3000.0), pytest.approx(4000.0))
    assert math.hypot(*tyre.sliding_force(5000.0, -7.0, 0.1)) == pytest.approx(5000.0)
    assert tyre.sliding_force(5000.0, 0.0, 0.0) == (0.0, 0.0)


def test_aligning_torques():
    # trail falls as cos(phi): full at phi = 0, zero at and beyond the peak
    assert tyre.pneumatic_trail(0.025, 0.0, True) == pytest.approx(0.025)
    assert tyre.pneumatic_trail(0.025, math.pi / 3, True) == pytest.approx(0.0125)
    assert tyre.pneumatic_trail(0.025, 2.0, True) == 0.0
    assert tyre.pneumatic_trail(0.025, 2.0, False) == 0.025
    # left turn: F_y1 > 0 -> M_z1 = -t_p F_y1 < 0 (ISO z up)
    assert tyre.self_aligning_torque(0.025, 4000.0) == pytest.approx(-100.0)
    # steering wheel: (M_z1 - t_m F_y1) / i_s, pulls back to centre (negative for a left turn)
    assert tyre.steering_wheel_torque(-100.0, 0.02, 4000.0, 15.5) == pytest.approx(-180.0 / 15.5)


def test_floored_slip_is_exact_above_the_floor_and_finite_below():
    assert tyre.slip_angle_floored(10.0, 1.0, 0.07) == tyre.slip_angle_exact(10.0, 1.0)
    assert tyre.slip_angle_floored(-3.0, -0.5, 0.7) == tyre.slip_angle_exact(-3.0, -0.5)
    assert tyre.slip_angle_floored(0.0, 0.0, 0.07) == 0.0
    assert tyre.slip_angle_floored(0.0, 1e-6, 0.07) == pytest.approx(-1e-6 / 0.07)
    # C_alpha dt (1/m + a^2/J_z) for the default front axle at 1 ms: 100 kN/rad * 1.46e-3 / s
    v = tyre.patch_speed_floor(1.0e5, 0.001, 1400.0, 2600.0, 1.38)
    assert v == pytest.approx(1.0e5 * 0.001 * (1 / 1400 + 1.38**2 / 2600))
    assert 0.1 < v < 0.2


@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_no_side_force_chatter_when_spinning_about_the_front_axle(dt):
    """vx = 0, r = 3 rad/s, v = -a r: the front contact patch is at rest while the car spins
    about it (CoG at 4.1 m/s, dynamic range). The exact slip angle would flip between +-90
    deg with the sign of a tiny v_y and the side force by 2 D every step."""
    from singletrack import Simulator

    sim = Simulator(dt=dt, initial={"vx_mps": 0.0, "vy_mps": -1.38 * 3.0, "yaw_rate_dps": math.degrees(3.0)})
    fy = np.array([sim.step({})["fy_front_n"] for _ in range(int(0.3 / dt))])
    assert int((np.diff(np.sign(fy[1:])) != 0).sum()) <= 1
    assert np.abs(np.diff(fy)).max() < 0.25 * D
