"""Single-track lateral and yaw dynamics (docs/reference/equations.md#equations-of-motion, #zero-speed): equations of
motion and steady cornering."""

import math

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.params import load_vehicle
from singletrack.physics import lateral
from singletrack.signals import INPUT_NAMES, OUTPUT_NAMES

M, JZ, A, B, G = 1400.0, 2600.0, 1.38, 1.38, 9.81
L = A + B
DMAX = math.radians(33.0)
# linear axle cornering stiffnesses at the static loads (B C mu F_z, docs/reference/equations.md#tyre-force) and the
# understeer gradient
CF = 11.2 * 1.3 * M * G * B / L
CR = 14.6 * 1.3 * M * G * A / L
K_US = M / L * (B / CF - A / CR)  # rad per m/s^2


def test_front_force_in_the_body_frame():
    fx, fy = lateral.front_force_body(100.0, 1000.0, math.radians(10.0))
    c, s = math.cos(math.radians(10.0)), math.sin(math.radians(10.0))
    assert fx == pytest.approx(100.0 * c - 1000.0 * s)
    assert fy == pytest.approx(100.0 * s + 1000.0 * c)


def test_lateral_rates_by_hand():
    vyd, rd = lateral.lateral_rates(M, JZ, A, B, 20.0, 0.1, 3000.0, 2000.0, 140.0)
    assert vyd == pytest.approx((3000.0 + 2000.0 - 140.0) / M - 20.0 * 0.1)
    assert rd == pytest.approx((A * 3000.0 - B * 2000.0) / JZ)
    assert lateral.yaw_moment(A, B, 3000.0, 2000.0) == pytest.approx(1380.0)


def test_kinematic_targets_and_blend_weight():
    v, r = lateral.kinematic_targets(1.0, DMAX, L, B)
    assert r == pytest.approx(math.tan(DMAX) / L)
    assert v == pytest.approx(B * math.tan(DMAX) / L)
    assert lateral.blend_weight(0.4, 0.5, 2.0) == 0.0
    assert lateral.blend_weight(1.25, 0.5, 2.0) == pytest.approx(0.5)
    assert lateral.blend_weight(2.5, 0.5, 2.0) == 1.0
    assert lateral.relax_rate(1.0, 0.5, 0.02) == pytest.approx(25.0)


def _frictionless(variant, v0, dt):
    """The default car with no driving resistance: it coasts at constant speed in neutral."""
    veh = load_vehicle().with_values(
        {
            "aero.drag_coefficient": 0.0,
            "aero.lift_coefficient": 0.0,
            "rolling_resistance.f0": 0.0,
            "rolling_resistance.k_s2pm2": 0.0,
        }
    )
    return Simulator(vehicle=veh, variant=variant, dt=dt, initial={"vx_mps": v0})


def _hold(sim, seconds, **inputs):
    u = np.zeros(len(INPUT_NAMES))
    u[INPUT_NAMES.index("contact_key")] = 1.0
    for k, v in inputs.items():
        u[INPUT_NAMES.index(k)] = v
    n = int(round(seconds / sim.dt))
    out = np.empty((n, len(OUTPUT_NAMES)))
    for i in range(n):
        sim.step_array(u, out[i])
    return {name: out[:, j] for j, name in enumerate(OUTPUT_NAMES)}


def _steady_yaw_rate(u, delta):
    """Linear steady-state bicycle: r = u delta / (L + K_us u^2)."""
    return u * delta / (L + K_US * u * u)


def test_understeer_gradient_of_the_default_car():
    # 1.63e-3 rad/(m/s^2) = 0.916 deg/g; characteristic speed sqrt(L / K) = 41 m/s
    assert K_US == pytest.approx(1.630e-3, rel=2e-3)
    assert math.degrees(K_US * G) == pytest.approx(0.916, abs=0.005)
    assert math.sqrt(L / K_US) == pytest.approx(41.1, abs=0.2)


@pytest.mark.parametrize("variant", ["default", "thesis"])
@pytest.mark.parametrize("dt", [0.001, 0.01])
@pytest.mark.parametrize("v0", [5.0, 10.0, 20.0, 35.0, 50.0])
def test_steady_cornering_matches_the_linear_bicycle(variant, dt, v0):
    """Small lateral acceleration (1 m/s^2): the yaw rate settles to the linear steady state."""
    delta = (L + K_US * v0**2) * 1.0 / v0**2  # steer for a_y = 1 m/s^2
    y = _hold(_frictionless(variant, v0, dt), 3.0, steering_wheel=delta / DMAX)
    r_end = math.radians(y["yaw_rate_dps"][-1])
    u_end = y["vx_mps"][-1]
    assert r_end == pytest.approx(_steady_yaw_rate(u_end, delta), rel=0.03)
    assert y["ay_mps2"][-1] == pytest.approx(u_end * r_end, rel=0.01)
    # settled: no oscillation left in the last second
    tail = np.radians(y["yaw_rate_dps"][-int(1.0 / dt) :])
    assert np.ptp(tail) < 0.01 * abs(r_end)


@pytest.mark.parametrize("variant", ["default", "thesis"])
@pytest.mark.parametrize("v0, sw, brake", [(15.0, 0.05, 0.0), (25.0, 0.06, 0.3), (10.0, 0.2, 0.0)])
def test_outputs_obey_newton_and_euler_in_the_dynamic_range(variant, v0, sw, brake):
    """m a_y = F_y1 cos d + F_x1 sin d + F_y2 and J_z r' = M_z (eq. 1-31 ... 1-33), row by row,
    while steering and braking (flat road, no bank)."""
    y = _hold(Simulator(variant=variant, initial={"vx_mps": v0}), 1.5, steering_wheel=sw, brake_pedal=brake)
    d = np.radians(y["steer_deg"])
    lat = y["fy_front_n"] * np.cos(d) + y["fx_front_n"] * np.sin(d) + y["fy_rear_n"]
    assert M * y["ay_mps2"] == pytest.approx(lat, rel=1e-9, abs=1e-6)
    assert JZ * np.radians(y["yaw_acc_dps2"]) == pytest.approx(y["yaw_moment_nm"], rel=1e-9, abs=1e-6)
    assert np.all(np.hypot(y["vx_mps"], y["vy_mps"]) > 2.0)


def test_axle_forces_from_rates_inverts_the_equations_of_motion():
    f1, f2 = 3000.0, 2000.0
    vyd, rd = lateral.lateral_rates(M, JZ, A, 1.2, 20.0, 0.1, f1, f2, 140.0)
    assert lateral.axle_forces_from_rates(M, JZ, A, 1.2, 20.0, 0.1, vyd, rd, 140.0) == (
        pytest.approx(f1),
        pytest.approx(f2),
    )


@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_outputs_obey_newton_and_euler_at_walking_pace_too(dt):
    """Default: in the kinematic blend the force outputs are the forces the motion implies, so
    m a_y = F_lat and J_z r' = M_z hold there as well (the parking manoeuvre, whole run), and
    the steady 1 m/s full-lock circle needs just the centripetal force m u^2 / R."""
    import singletrack

    r = singletrack.simulate("parking", dt=dt)
    d = np.radians(r["steer_deg"])
    lat = r["fy_front_n"] * np.cos(d) + r["fx_front_n"] * np.sin(d) + r["fy_rear_n"]
    assert M * r["ay_mps2"] == pytest.approx(lat, rel=1e-9, abs=1e-6)
    assert JZ * np.radians(r["yaw_acc_dps2"]) == pytest.approx(r["yaw_moment_nm"], rel=1e-9, abs=1e-6)
    k = np.searchsorted(r["time_s"], 12.0)
    u = r["vx_mps"][k]
    radius = math.sqrt(B**2 + (L / math.tan(DMAX)) ** 2)
    speed = math.hypot(u, r["vy_mps"][k])
    beta = math.radians(r["beta_deg"][k])
    normal = r["ay_mps2"][k] * math.cos(beta) - r["ax_mps2"][k] * math.sin(beta)
    assert normal == pytest.approx(speed**2 / radius, rel=0.03)
    # steady walking-pace circle: the small centripetal force, so the force-feedback wheel stays calm
    steady = (r["time_s"] > 5.0) & (r["time_s"] < 14.0)
    assert np.abs(r["steering_torque_nm"][steady]).max() < 1.0


@pytest.mark.parametrize("variant", ["default", "thesis"])
def test_signs_of_a_left_turn(variant):
    """docs/reference/inputs-outputs.md#conventions, docs/reference/equations.md#slip-angles, #aligning-torques: a left
    turn has positive steer, yaw rate, lateral acceleration, slip
    angles and side forces; the self-aligning torque is negative (ISO z up) and the rim torque
    pulls the wheel back to centre (clockwise, negative)."""
    y = _hold(Simulator(variant=variant, initial={"vx_mps": 15.0}), 2.0, steering_wheel=0.1)
    last = {k: v[-1] for k, v in y.items()}
    for name in (
        "steer_deg",
        "yaw_rate_dps",
        "ay_mps2",
        "alpha_front_deg",
        "alpha_rear_deg",
        "fy_front_n",
        "fy_rear_n",
        "heading_deg",
        "y_m",
    ):
        assert last[name] > 0.0, name
    assert last["front_aligning_torque_nm"] < 0.0
    assert last["steering_torque_nm"] < 0.0
    if variant == "default":
        # the PAC2002 tyre's F_y and M_z at the row's slips and loads, evaluated independently
        prev = {k: v[-2] for k, v in y.items()}
        fy, mz = _reference_front(last, _front_transfer(prev))
        fy_prev, _ = _reference_front(prev, _front_transfer({k: v[-3] for k, v in y.items()}))
        # the side force lags the steady PAC2002 force on tau = sigma_alpha / v (docs/model.md
        # "Transient side force"): behind it by tau dF/dt as the coasting car's force falls
        # (sigma_alpha at the tyre's load from the file's PTY1, PTY2; the secant shortening
        # makes the lag at most that)
        from singletrack.params import load_vehicle
        from singletrack.validation import pac2002_reference as ref

        sigma = float(ref.lateral_relaxation_length(load_vehicle().tyre_model.front, last["fz_front_n"] / 2))
        lag = sigma / last["vx_mps"] * (fy - fy_prev) / (last["time_s"] - prev["time_s"])
        behind = last["fy_front_n"] - fy
        assert behind * lag < 0.0
        assert 0.5 * abs(lag) <= abs(behind) <= abs(lag) + 1e-9 * abs(fy)
        assert last["front_aligning_torque_nm"] == pytest.approx(mz, rel=1e-9)
    else:
        # M_z1 = -t_p F_y1 with the report's constant t_p
        assert -last["front_aligning_torque_nm"] / last["fy_front_n"] == pytest.approx(0.025, rel=1e-9)
    assert last["steering_torque_nm"] == pytest.approx(
        (last["front_aligning_torque_nm"] - 0.02 * last["fy_front_n"]) / 15.5, rel=1e-9
    )


def _front_transfer(prev) -> float:
    """The front axle's lateral load transfer [N] a step takes from the row before it:
    phi_1 F_y h / t_1 with F_y the body-frame side force of both axles (docs/model.md
    "Limit balance"), written out from the vehicle file."""
    from singletrack.params import load_vehicle

    v = load_vehicle().values
    delta = math.radians(prev["steer_deg"])
    fy_body = prev["fx_front_n"] * math.sin(delta) + prev["fy_front_n"] * math.cos(delta) + prev["fy_rear_n"]
    share = v.get("body.roll_stiffness_front_share", 0.6)
    return share * fy_body * v["body.cg_height_m"] / v["body.track_front_m"]


def _reference_front(row, dfz=0.0):
    """(F_y, M_z) of the default car's front axle at the row's slip, load and road from the
    independent PAC2002 evaluation (validation/pac2002_reference), with the longitudinal
    shifts the model drops (docs/model.md "Tyre shifts dropped"); with a lateral load
    transfer ``dfz`` its two tyres at F_z/2 -+ dfz, each the mirrored pair's mean at its load."""
    from singletrack.params import load_vehicle
    from singletrack.validation import pac2002_reference as ref

    front = {**load_vehicle().tyre_model.front, "PHX1": 0.0, "PHX2": 0.0, "PVX1": 0.0, "PVX2": 0.0}
    kappa = np.array([row["slip_ratio_front"]])
    alpha = np.radians(np.array([row["alpha_front_deg"]]))
    fz = row["fz_front_n"]
    d = min(abs(dfz), 0.5 * fz)
    if d == 0.0:
        out = ref.axle(front, kappa, alpha, fz, 1.0)
        return float(out[1][0]), float(out[2][0])
    inner = ref.axle(front, kappa, alpha, fz - 2.0 * d, 1.0)
    outer = ref.axle(front, kappa, alpha, fz + 2.0 * d, 1.0)
    return 0.5 * float(inner[1][0] + outer[1][0]), 0.5 * float(inner[2][0] + outer[2][0])


def test_pneumatic_trail_vanishes_at_the_friction_limit():
    """Default (PAC2002): beyond the peak of F_y the front self-aligning torque has fallen
    away: the trail -M_z / F_y is below a fifth of the tyre's small-slip trail (here it has
    even turned over, as a real tyre's does), so the steering goes light at the limit
    (docs/tyres.md). The torque is the tyre's at the row's slips."""
    y = _hold(Simulator(initial={"vx_mps": 20.0}), 1.0, steering_wheel=0.5)
    last = {k: v[-1] for k, v in y.items()}
    assert abs(last["alpha_front_deg"]) > 12.92  # past the peak slip angle (singletrack vehicle)
    fy, mz = _reference_front(last, _front_transfer({k: v[-2] for k, v in y.items()}))
    assert last["front_aligning_torque_nm"] == pytest.approx(mz, rel=1e-9)
    small = _reference_front({**last, "slip_ratio_front": 0.0, "alpha_front_deg": 0.5})
    trail0 = -small[1] / small[0]
    assert trail0 > 0.02
    assert abs(last["front_aligning_torque_nm"] / last["fy_front_n"]) < 0.2 * trail0
