"""Driving resistance (docs/reference/equations.md#resistance, eq. 1-12 ... 1-21) for the default car, by hand."""

import math

import pytest

from singletrack.physics import resistance

M, G, RHO, S, CX, CZ, F0, K = 1400.0, 9.81, 1.2, 2.18, 0.29, 0.10, 0.013, 5.2e-7


def test_A_B_C_of_the_default_car_on_the_flat():
    a, b, c = resistance.resistance_coefficients(M, G, F0, K, RHO, S, CX, CZ, 0.0)
    # A = m g f0 = 1400 * 9.81 * 0.013
    assert a == pytest.approx(178.542, rel=1e-12)
    # B = m g K + 1/2 rho S (C_x - f0 C_z) = 0.00714168 + 1.308 * 0.2887
    assert b == pytest.approx(0.00714168 + 0.3776196, rel=1e-9)
    # C = -1/2 rho S K C_z = -1.308 * 5.2e-7 * 0.1
    assert c == pytest.approx(-6.8016e-8, rel=1e-9)


def test_A_on_a_grade():
    al = math.atan(0.05)
    a, b, _ = resistance.resistance_coefficients(M, G, F0, K, RHO, S, CX, CZ, al)
    assert a == pytest.approx(M * G * (F0 * math.cos(al) + math.sin(al)))
    assert a == pytest.approx(M * G * (F0 + 0.05) / math.sqrt(1.0025))


@pytest.mark.parametrize("v", [0.0, 10.0, 30.0, 60.0])
@pytest.mark.parametrize("grade", [0.0, math.atan(0.08), -math.atan(0.12)])
def test_polynomial_equals_the_combined_form_eq_1_17(v, grade):
    a, b, c = resistance.resistance_coefficients(M, G, F0, K, RHO, S, CX, CZ, grade)
    lift = resistance.aero_lift(RHO, S, CZ, v)
    fz = resistance.total_normal_load(M, G, grade, lift)
    r = resistance.motion_resistance(F0, K, v, fz, resistance.aero_drag(RHO, S, CX, v)) + resistance.grade_force(
        M, G, grade
    )
    assert r == pytest.approx(a + b * v**2 + c * v**4, rel=1e-12, abs=1e-9)


def test_aero_terms_by_hand():
    assert resistance.aero_drag(RHO, S, CX, 30.0) == pytest.approx(0.5 * 1.2 * 2.18 * 0.29 * 900.0)
    assert resistance.aero_lift(RHO, S, CZ, 30.0) == pytest.approx(0.5 * 1.2 * 2.18 * 0.10 * 900.0)
    assert resistance.aero_pitch_moment(RHO, S, 2.76, 0.05, 30.0) == pytest.approx(1.308 * 900 * 2.76 * 0.05)
    assert resistance.rolling_coefficient(F0, K, 30.0) == pytest.approx(0.013 + 5.2e-7 * 900.0)
    assert resistance.grade_force(M, G, math.atan(0.2)) == pytest.approx(M * G * 0.2 / math.sqrt(1.04))


@pytest.mark.parametrize("variant", ["default", "thesis"])
def test_coasting_deceleration_of_the_car_is_R_over_m(variant):
    """In neutral on the flat the first row's a_x is -(A + B V^2 + C V^4) / m_app.

    Default (wheel spin states): the run starts with the wheels in their free-rolling balance
    (docs/model.md), the tyres' F_x carrying the rolling resistance and the wheels not yet
    slowing, so the first row has the body alone, m_app = m; the wheels' inertia joins as they
    slow with the car (a_x tends to -R / (m + J_w / r^2)). rel 1e-4: the first step's change."""
    from singletrack import Simulator

    v0 = 30.0
    sim = Simulator(variant=variant, initial={"vx_mps": v0})
    y = sim.step({})
    a, b, c = resistance.resistance_coefficients(M, G, F0, K, RHO, S, CX, CZ, 0.0)
    rel = 1e-4 if variant == "default" else 1e-9
    assert y["ax_mps2"] == pytest.approx(-(a + b * v0**2 + c * v0**4) / M, rel=rel)
    if variant == "default":
        for _ in range(2999):
            y = sim.step({})
        v = y["vx_mps"]
        assert y["ax_mps2"] == pytest.approx(-(a + b * v**2 + c * v**4) / (M + 4 * 1.2 / 0.308**2), rel=1e-3)
