"""Gearbox (docs/reference/equations.md#gearbox, eq. 1-2 ... 1-8): ratios, reverse, torque through it, guards, shift
map."""

import pytest

from singletrack.params import RPM, P, geometric_ratios, load_vehicle, pack
from singletrack.physics import gearbox

REPORT_GEARS_1_TO_5 = [4.571504, 3.26536, 2.3324, 1.666, 1.19]  # report's worked example, gears 1...5


def test_geometric_calculator_reproduces_the_report_example():
    r = geometric_ratios(0.85, 1.4)
    assert len(r) == 6
    assert r[5] == pytest.approx(0.85)
    assert r[:5] == pytest.approx(REPORT_GEARS_1_TO_5, rel=1e-12)
    # eq. 1-4: k = (i_1 / i_n)^(1/(n-1))
    assert (r[0] / r[5]) ** (1.0 / 5.0) == pytest.approx(1.4)


def test_geometric_method_in_a_vehicle_file_and_reverse_from_first_gear():
    v = load_vehicle()
    data = {"gearbox.ratio_method": "geometric"}
    g = v.with_values(data)
    p, _ = pack(g)
    ratios = [p[P.RATIO_1 + j] for j in range(6)]
    assert ratios == pytest.approx(REPORT_GEARS_1_TO_5 + [0.85], rel=1e-12)
    # the file gives reverse_ratio = 3.93: used with either method, negative
    assert p[P.RATIO_R] == pytest.approx(-3.93)
    assert p[P.RATIO_N] == 0.0


def test_reverse_defaults_to_minus_first_gear():
    from singletrack.params import _nest, vehicle_from_dict

    v = load_vehicle()
    values = dict(v.values)
    del values["gearbox.reverse_ratio"]
    p, _ = pack(vehicle_from_dict(_nest(values)))
    assert p[P.RATIO_R] == pytest.approx(-4.35)  # eq. 1-5: i_R = -i_1


def test_manual_ratios_are_the_file_values():
    p, _ = pack(load_vehicle())
    assert [p[P.RATIO_1 + j] for j in range(6)] == pytest.approx([4.35, 2.50, 1.66, 1.23, 1.00, 0.85])


def test_torque_through_the_gearbox_loses_eta_in_the_power_flow_direction():
    # engine drives: T_act = eta i_g T_in
    assert gearbox.output_torque(100.0, 2.5, 0.9, True) == pytest.approx(225.0)
    # wheels drive the engine (T_in < 0): |T_out| = |T_in| / eta
    assert gearbox.output_torque(-100.0, 2.5, 0.9, True) == pytest.approx(-250.0 / 0.9)
    # thesis: eta both ways as the report
    assert gearbox.output_torque(-100.0, 2.5, 0.9, False) == pytest.approx(-225.0)
    # reverse: the sign of the ratio reverses the torque
    assert gearbox.output_torque(100.0, -3.93, 0.9, True) == pytest.approx(-0.9 * 393.0)


def test_input_torque_for_inverts_output_torque():
    for t_in in (150.0, -40.0):
        for ratio in (4.35, 0.85, -3.93):
            out = gearbox.output_torque(t_in, ratio, 0.9, True)
            assert gearbox.input_torque_for(out, ratio, 0.9, True) == pytest.approx(t_in)


def test_speed_through_the_gearbox():
    assert gearbox.input_speed(10.0, 2.5) == pytest.approx(25.0)
    assert gearbox.input_speed(-10.0, -3.93) == pytest.approx(39.3)


def test_gear_guards():
    wmax = 6500.0 * RPM
    assert gearbox.gear_admissible(-1, 0.9, 10.0, wmax)
    assert not gearbox.gear_admissible(-1, 1.1, 10.0, wmax)
    assert gearbox.gear_admissible(1, -0.9, 10.0, wmax)
    assert not gearbox.gear_admissible(1, -1.1, 10.0, wmax)
    assert not gearbox.gear_admissible(2, 30.0, wmax * 1.01, wmax)
    assert gearbox.gear_admissible(0, 60.0, 1e9, wmax)


def test_shift_map_is_linear_in_throttle():
    up, down = gearbox.shift_speeds(0.5, 200.0, 600.0, 90.0, 300.0)
    assert up == pytest.approx(400.0) and down == pytest.approx(195.0)


def test_automatic_choice_up_down_hysteresis_and_no_over_rev():
    wmax = 680.0
    # above the upshift speed: up one
    assert gearbox.automatic_gear_choice(2, 6, 450.0, 300.0, 700.0, 400.0, 150.0, wmax) == 3
    # not in the top gear the selector allows
    assert gearbox.automatic_gear_choice(3, 3, 450.0, 300.0, 600.0, 400.0, 150.0, wmax) == 3
    # below the downshift speed: down, but only if the lower gear stays below the upshift speed
    assert gearbox.automatic_gear_choice(3, 6, 140.0, 100.0, 200.0, 400.0, 150.0, wmax) == 2
    assert gearbox.automatic_gear_choice(3, 6, 140.0, 100.0, 450.0, 400.0, 150.0, wmax) == 3
    # selector lowered below the current gear: down only if that does not over-rev
    assert gearbox.automatic_gear_choice(4, 3, 400.0, 0.0, 600.0, 620.0, 150.0, wmax) == 3
    assert gearbox.automatic_gear_choice(4, 3, 400.0, 0.0, 700.0, 620.0, 150.0, wmax) == 4
    assert gearbox.automatic_gear_choice(0, 6, 0.0, 0.0, 0.0, 400.0, 150.0, wmax) == 1
