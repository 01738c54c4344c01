"""One step of each model from a fixed, non-trivial state, against its equations restated by
hand from docs/reference/equations.md and docs/model.md ("Wheels that spin and slip").

The car: the built-in E90 at 20 m/s in 3rd, clutch released and locked, throttle 0.4, the
steering wheel at 0.05 (1.65 deg at the road wheel), started with a side speed and a yaw
rate and stepped 0.2 s at 1 ms so that the previous step's a_x (the axle loads) and side
force (the wheel model's lateral transfer) are not zero. Step k is then checked from the
outputs of rows k and k + 1 only (a row shows the state the step starts from and that
step's forces): the axle loads, the engine torque and the drive torque at the wheels, the
resistances, the wheels' and the body's derivatives. The numbers come from the vehicle
file; nothing is computed by the code under test except the rows themselves.
"""

import math

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.params import load_vehicle

DT = 0.001
K = 200  # the step checked
GEAR = 3
THROTTLE = 0.4
STEER = 0.05
RPM = math.pi / 30.0
E90 = load_vehicle("bmw_e90_320i").values
M, G = E90["body.mass_kg"], E90["environment.gravity_mps2"]
L, A = E90["body.wheelbase_m"], E90["body.cg_to_front_axle_m"]
B = L - A
H = E90["body.cg_height_m"]
JZ = E90["body.yaw_inertia_kgm2"]
R = E90["wheels.dynamic_radius_m"]
J_AXLE = 2.0 * E90["wheels.inertia_each_kgm2"]
J_E = E90["engine.inertia_kgm2"]
I_TOTAL = E90["gearbox.forward_ratios"][GEAR - 1] * E90["final_drive.ratio"]
ETA = E90["gearbox.efficiency"]
RHO, AREA = E90["environment.air_density_kgpm3"], E90["aero.frontal_area_m2"]
CX, CZ = E90["aero.drag_coefficient"], E90["aero.lift_coefficient"]
F0, K_ROLL = E90["rolling_resistance.f0"], E90["rolling_resistance.k_s2pm2"]
DELTA = STEER * math.radians(E90["steering.max_road_wheel_angle_deg"])


def _rows(variant):
    """Rows K and K + 1 of the drive (module docstring)."""
    sim = Simulator(variant=variant, dt=DT, initial={"vx_mps": 20.0, "vy_mps": 0.3, "yaw_rate_dps": 5.0, "gear": GEAR})
    inputs = {"manual_gear_stick": GEAR, "throttle_pedal": THROTTLE, "steering_wheel": STEER}
    rows = [sim.step(inputs) for _ in range(K + 2)]
    return rows[K - 1], rows[K], rows[K + 1]


def _full_load(w_e):
    """T_max(omega_e) [N m]: the file's full-load table, linear between its points."""
    return float(np.interp(w_e, np.array(E90["engine.full_load_speed_rpm"]) * RPM, E90["engine.full_load_torque_nm"]))


def _drag_torque(w_e):
    return float(np.interp(w_e, np.array(E90["engine.drag_speed_rpm"]) * RPM, E90["engine.drag_torque_nm"]))


def _q(u):
    """1/2 rho S u^2 [N] per unit coefficient (eq. 1-12, 1-13)."""
    return 0.5 * RHO * AREA * u * u


def test_the_state_is_the_one_meant():
    before, y, after = _rows("default")
    assert y["gear"] == GEAR and y["clutch_state"] == 2 and after["clutch_state"] == 2
    assert y["steer_deg"] == pytest.approx(math.degrees(DELTA), rel=1e-12)
    assert 19.0 < y["vx_mps"] < 21.0 and abs(y["vy_mps"]) > 0.01 and abs(y["yaw_rate_dps"]) > 0.5
    assert abs(before["ax_mps2"]) > 0.1 and abs(before["fy_front_n"] + before["fy_rear_n"]) > 500.0
    assert y["abs_active"] == 0.0 and y["tcs_active"] == 0.0 and y["brake_force_n"] == 0.0


def test_default_step_by_hand():
    """The wheel model (default): loads with lift and the previous a_x (eq. 1-24, 1-25); the
    engine's torque throttle T_max - (1 - throttle) T_drag; the locked driveline carries it
    through eta i_g i_fd to the rear wheels, whose inertia has the engine's J_e (i_g i_fd)^2
    added; rolling resistance a friction torque f(u) r F_z on each axle; the body's Newton and
    Euler equations with the tyres' forces of the row, and (u, v) turned by the yaw increment."""
    before, y, after = _rows("default")
    u, v, r = y["vx_mps"], y["vy_mps"], math.radians(y["yaw_rate_dps"])
    lift = _q(u) * CZ
    assert y["fz_front_n"] == pytest.approx(((M * G - lift) * B - M * before["ax_mps2"] * H) / L, rel=1e-12)
    assert y["fz_rear_n"] == pytest.approx(((M * G - lift) * A + M * before["ax_mps2"] * H) / L, rel=1e-12)
    w_e = y["engine_speed_rpm"] * RPM
    t_e = THROTTLE * _full_load(w_e) - (1.0 - THROTTLE) * _drag_torque(w_e)
    assert y["engine_torque_nm"] == pytest.approx(t_e, rel=1e-12)
    # the wheels over the step: J dw/dt = drive - r F_x - f(u) r F_z
    f_roll = F0 + K_ROLL * u * u
    w_rear = (after["wheel_speed_rear_rpm"] - y["wheel_speed_rear_rpm"]) * RPM / DT
    drive = ETA * I_TOTAL * t_e
    rear_rhs = drive - R * y["fx_rear_n"] - f_roll * R * y["fz_rear_n"]
    assert (J_AXLE + J_E * I_TOTAL**2) * w_rear == pytest.approx(rear_rhs, rel=1e-9, abs=1e-6)
    w_front = (after["wheel_speed_front_rpm"] - y["wheel_speed_front_rpm"]) * RPM / DT
    front_rhs = -R * y["fx_front_n"] - f_roll * R * y["fz_front_n"]
    assert J_AXLE * w_front == pytest.approx(front_rhs, rel=1e-9, abs=1e-6)
    assert after["engine_speed_rpm"] == pytest.approx(after["wheel_speed_rear_rpm"] * I_TOTAL, rel=1e-12)
    # the body: m a_x = F_x1 cos d - F_y1 sin d + F_x2 - drag; m a_y = F_x1 sin d + F_y1 cos d + F_y2
    fx1, fy1, fx2, fy2 = y["fx_front_n"], y["fy_front_n"], y["fx_rear_n"], y["fy_rear_n"]
    ax = (fx1 * math.cos(DELTA) - fy1 * math.sin(DELTA) + fx2 - _q(u) * CX) / M
    fyb1 = fx1 * math.sin(DELTA) + fy1 * math.cos(DELTA)
    ay = (fyb1 + fy2) / M
    assert y["ax_mps2"] == pytest.approx(ax, rel=1e-12)
    assert y["ay_mps2"] == pytest.approx(ay, rel=1e-12)
    assert y["yaw_moment_nm"] == pytest.approx(A * fyb1 - B * fy2, rel=1e-12)
    r_new = r + DT * (A * fyb1 - B * fy2) / JZ
    assert math.radians(after["yaw_rate_dps"]) == pytest.approx(r_new, rel=1e-12)
    theta = r_new * DT
    u_new = u * math.cos(theta) + v * math.sin(theta) + DT * ax
    v_new = -u * math.sin(theta) + v * math.cos(theta) + DT * ay
    assert after["vx_mps"] == pytest.approx(u_new, rel=1e-12)
    assert after["vy_mps"] == pytest.approx(v_new, rel=1e-9)


def test_thesis_step_by_hand():
    """The report's model (thesis): static Magic Formula axles (D = mu m g {b, a} / L), small
    slip angles (eq. 1-28, 1-29), the engine at the wheels' speed (omega_e = u / r i_g i_fd),
    T = throttle T_max, the rigid clutch and the traction eta i_g i_fd T / r on the rear axle,
    R = f(u)(m g - lift) + drag, m u' = F_trac - R (no rotating inertia), and the lateral
    equations m (v' + u r) = F_y1 cos d + F_y2, J_z r' = a F_y1 cos d - b F_y2 (eq. 1-32, 1-33),
    explicit Euler in the velocities."""
    before, y, after = _rows("thesis")
    u, v, r = y["vx_mps"], y["vy_mps"], math.radians(y["yaw_rate_dps"])
    assert y["gear"] == GEAR and y["clutch_state"] == 2
    assert y["fz_front_n"] == pytest.approx((M * G * B - M * before["ax_mps2"] * H) / L, rel=1e-12)
    assert y["fz_rear_n"] == pytest.approx((M * G * A + M * before["ax_mps2"] * H) / L, rel=1e-12)
    w_e = u / R * I_TOTAL
    assert y["engine_speed_rpm"] * RPM == pytest.approx(w_e, rel=1e-12)
    t_e = THROTTLE * _full_load(w_e)
    assert y["engine_torque_nm"] == pytest.approx(t_e, rel=1e-12)
    f_trac = ETA * I_TOTAL * t_e / R
    assert y["fx_rear_n"] == pytest.approx(f_trac, rel=1e-12) and y["fx_front_n"] == 0.0
    resist = (F0 + K_ROLL * u * u) * (M * G - _q(u) * CZ) + _q(u) * CX
    ax = (f_trac - resist) / M
    assert y["ax_mps2"] == pytest.approx(ax, rel=1e-12)
    alpha1 = DELTA - (v + A * r) / u
    alpha2 = -(v - B * r) / u
    assert math.radians(y["alpha_front_deg"]) == pytest.approx(alpha1, rel=1e-12)
    assert math.radians(y["alpha_rear_deg"]) == pytest.approx(alpha2, rel=1e-12)
    mu = E90["environment.road_friction"]

    def magic(alpha, axle, load):
        b, c, e = (E90[f"tyre_{axle}.{k}"] for k in ("b_per_rad", "c_shape", "e_curvature"))
        x = b * alpha
        return mu * load * math.sin(c * math.atan(x - e * (x - math.atan(x))))

    fy1 = magic(alpha1, "front", M * G * B / L)
    fy2 = magic(alpha2, "rear", M * G * A / L)
    assert y["fy_front_n"] == pytest.approx(fy1, rel=1e-12)
    assert y["fy_rear_n"] == pytest.approx(fy2, rel=1e-12)
    assert y["ay_mps2"] == pytest.approx((fy1 * math.cos(DELTA) + fy2) / M, rel=1e-12)
    assert y["front_aligning_torque_nm"] == pytest.approx(-E90["tyre_front.pneumatic_trail_m"] * fy1, rel=1e-12)
    r_new = r + DT * (A * fy1 * math.cos(DELTA) - B * fy2) / JZ
    v_new = v + DT * ((fy1 * math.cos(DELTA) + fy2) / M - u * r)
    assert math.radians(after["yaw_rate_dps"]) == pytest.approx(r_new, rel=1e-12)
    assert after["vy_mps"] == pytest.approx(v_new, rel=1e-9)
    assert after["vx_mps"] == pytest.approx(u + DT * ax, rel=1e-12)
    assert after["engine_speed_rpm"] * RPM == pytest.approx(after["vx_mps"] / R * I_TOTAL, rel=1e-12)
