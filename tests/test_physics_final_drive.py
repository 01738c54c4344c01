"""Final drive, traction and rotating inertia (docs/reference/equations.md#final-drive, eq. 1-9 ... 1-11)."""

import numpy as np
import pytest

from singletrack.physics import final_drive

M, JW, JE, R = 1400.0, 4 * 1.2, 0.15, 0.308


def test_wheel_torque_traction_force_and_wheel_speed():
    assert final_drive.wheel_torque(200.0, 3.38) == pytest.approx(676.0)
    assert final_drive.traction_force(676.0, R) == pytest.approx(676.0 / 0.308)
    assert final_drive.wheel_speed(10.0, R) == pytest.approx(10.0 / 0.308)


def test_apparent_mass_by_hand():
    # m + J_w / r^2 = 1400 + 4.8 / 0.308^2 = 1450.598...
    free = final_drive.apparent_mass(M, JW, JE, 4.35 * 3.38, R, False)
    assert free == pytest.approx(1400.0 + 4.8 / 0.094864)
    # + J_e (i_g i_fd)^2 / r^2 with the clutch locked in 1st: 0.15 * 14.703^2 / 0.094864 = 341.8 kg
    locked = final_drive.apparent_mass(M, JW, JE, 4.35 * 3.38, R, True)
    assert locked - free == pytest.approx(0.15 * (4.35 * 3.38) ** 2 / 0.308**2)
    assert locked - free == pytest.approx(341.8, abs=0.1)


def test_traction_limit_and_first_gear_reaches_it():
    # docs/reference/equations.md#final-drive: the default car reaches mu F_z,driven in 1st at full throttle
    fz2 = 1400.0 * 9.81 * 1.38 / 2.76
    limit = final_drive.traction_limit(1.0, fz2)
    assert limit == pytest.approx(6867.0)
    peak = final_drive.traction_force(final_drive.wheel_torque(0.9 * 4.35 * 200.0, 3.38), R)
    assert peak > limit


def _launch(variant, gear=1, seconds=3.0):
    from singletrack import Simulator

    sim = Simulator(variant=variant)
    for _ in range(500):
        sim.step({"manual_gear_stick": gear, "clutch_pedal": 1.0})
    for _ in range(300):
        sim.step({"throttle_pedal": 1.0})
    return [sim.step({"clutch_pedal": 0.0}) for _ in range(int(seconds / sim.dt))]


def _resistance(v):
    q = 0.5 * 1.2 * 2.18 * v * v
    return (0.013 + 5.2e-7 * v * v) * (M * 9.81 - 0.10 * q) + 0.29 * q


def _drag(v):
    return 0.5 * 1.2 * 2.18 * 0.29 * v * v


@pytest.mark.parametrize("variant", ["default", "thesis"])
def test_axle_forces_obey_newton_on_the_body(variant):
    """Straight line: m a_x = F_x1 + F_x2 - R for the body alone (the rotating parts take their
    share of the drive torque before it reaches the road), whatever the clutch and tyre modes.
    With the default car's wheel spin states the rolling resistance is a friction torque on the
    wheels (docs/model.md), so it is inside the tyres' F_x and R is the drag alone."""
    for y in _launch(variant)[::50]:
        lhs = M * y["ax_mps2"]
        resist = _drag(y["vx_mps"]) if variant == "default" else _resistance(y["vx_mps"])
        rhs = y["fx_front_n"] + y["fx_rear_n"] - resist
        assert lhs == pytest.approx(rhs, rel=1e-6, abs=1e-6)


def test_traction_never_exceeds_the_tyres_peak_in_a_full_throttle_launch():
    """The wheel model, clutch dropped at full throttle in 1st: the rear tyres' force stays
    within the peak F_x of the independent PAC2002 evaluation at the row's rear load (two tyres
    at half of it each, no side force), gets within 2 % of it, and the driven wheels spin:
    faster than the road speed gives, with the engine turning with them once the clutch locks."""
    from singletrack.params import load_vehicle
    from singletrack.validation import pac2002_reference as ref

    rear = {**load_vehicle().tyre_model.rear, "PHX1": 0.0, "PHX2": 0.0, "PVX1": 0.0, "PVX2": 0.0}
    kappas = np.linspace(0.0, 1.0, 20001)
    rows = _launch("default")
    use = []
    for y in rows[::10]:
        peak = float(np.max(ref.axle(rear, kappas, np.zeros_like(kappas), y["fz_rear_n"], 1.0)[0]))
        use.append(y["fx_rear_n"] / peak)
    assert max(use) <= 1.0 + 1e-6
    assert max(use) > 0.98
    # a row shows the state the step starts from, and the clutch mode that step ends in
    spin = [
        y
        for y_prev, y in zip(rows[:-1], rows[1:], strict=True)
        if y["wheel_speed_rear_rpm"] > 1.05 * y["vx_mps"] / R * 30 / np.pi and y["vx_mps"] > 1.0
        if y_prev["clutch_state"] == 2
    ]
    assert len(spin) > 100
    assert all(
        abs(y["wheel_speed_rear_rpm"] * 4.35 * 3.38 - y["engine_speed_rpm"]) < 1e-9 * y["engine_speed_rpm"]
        for y in spin
    )


def _row0(variant, **inputs):
    from singletrack import Simulator

    sim = Simulator(variant=variant, initial={"vx_mps": 10.0, "gear": 2})
    return sim.step(dict({"manual_gear_stick": 2, "throttle_pedal": 1.0}, **inputs))


# 2nd gear at 10 m/s: omega_e = 10 / 0.308 * 2.5 * 3.38 = 274.35 rad/s = 2619.8 rpm,
# T_max = 180 + 8 * 119.8 / 500 = 181.92 N m, F = T i_g eta i_fd / r = 4491.8 N, R(10) = 217.0 N
W_E = 10.0 / R * 2.5 * 3.38
T_MAX = 180.0 + 8.0 * (W_E * 30 / 3.141592653589793 - 2500.0) / 500.0
F_DRIVE = T_MAX * 2.5 * 0.9 * 3.38 / R
R10 = (0.013 + 5.2e-7 * 100.0) * (M * 9.81 - 0.5 * 1.2 * 2.18 * 0.1 * 100.0) + 0.5 * 1.2 * 2.18 * 0.29 * 100.0


def test_hand_numbers_of_the_powertrain_chain():
    assert W_E == pytest.approx(274.35, abs=0.01)
    assert T_MAX == pytest.approx(181.92, abs=0.01)
    assert F_DRIVE == pytest.approx(4491.8, abs=0.5)
    assert R10 == pytest.approx(217.0, abs=0.1)


def test_thesis_rigid_driveline_by_hand():
    """Report model: kinematic engine speed, T = throttle T_max, no rotating inertia: a = (F - R) / m."""
    y = _row0("thesis")
    assert y["engine_speed_rpm"] == pytest.approx(W_E * 30 / 3.141592653589793)
    assert y["engine_torque_nm"] == pytest.approx(T_MAX)
    assert y["ax_mps2"] == pytest.approx((F_DRIVE - R10) / M, rel=1e-9)
    # eq. 1-1 with the pedal half down: half the torque reaches the gearbox
    y = _row0("thesis", clutch_pedal=0.5)
    assert y["ax_mps2"] == pytest.approx((0.5 * F_DRIVE - R10) / M, rel=1e-9)


def test_default_slipping_clutch_passes_its_capacity():
    """Clutch pedal at 0.8 in 1st with the engine revving above the gearbox: the clutch passes
    T_cap = 0.2 * 320 = 64 N m, T = 64 * 4.35 * 0.9 * 3.38 N m at the rear wheels (the wheel
    model). Row by row the rear wheels obey J_rear (omega_k+1 - omega_k) / dt = T - r F_x2 -
    f(u) r F_z2 (the rolling resistance a friction torque on the wheels, docs/model.md), the
    engine outside their inertia, and it turns faster than they do."""
    from singletrack import Simulator

    sim = Simulator()
    for _ in range(500):
        sim.step({"manual_gear_stick": 1, "clutch_pedal": 1.0})
    for _ in range(300):
        sim.step({"throttle_pedal": 1.0})
    rows = [sim.step({"clutch_pedal": 0.8}) for _ in range(1500)]
    rpm = np.pi / 30.0
    torque = 64.0 * 4.35 * 0.9 * 3.38
    assert torque / R == pytest.approx(2749.6, abs=0.5)
    checked = 0
    for y, y1 in zip(rows[:-1:50], rows[1::50], strict=True):
        if not (y["clutch_state"] == 1 and y1["clutch_state"] == 1 and y["vx_mps"] > 0.5):
            continue
        v = y["vx_mps"]
        roll = (0.013 + 5.2e-7 * v * v) * R * y["fz_rear_n"]
        w_dot = (y1["wheel_speed_rear_rpm"] - y["wheel_speed_rear_rpm"]) * rpm / sim.dt
        assert 0.5 * JW * w_dot == pytest.approx(torque - R * y["fx_rear_n"] - roll, rel=1e-9, abs=1e-6)
        assert y["engine_speed_rpm"] > y["wheel_speed_rear_rpm"] * 4.35 * 3.38
        checked += 1
    assert checked > 10
