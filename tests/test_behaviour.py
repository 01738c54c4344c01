"""System behaviour of docs/reference/equations.md#longitudinal-motion, #zero-speed (and the powertrain of 4.1 ... 4.4),
both variants
unless docs/reference/ says the thesis variant differs. Short custom runs through ``Simulator``."""

import math

import numpy as np
import pytest

import singletrack
from singletrack import Simulator
from singletrack.scenario import scenario_from_dict
from singletrack.signals import INPUT_NAMES, OUTPUT_NAMES

VARIANTS = ["default", "thesis"]
STEPS = [0.001, 0.01]
M, G, L, A, B, F0 = 1400.0, 9.81, 2.76, 1.38, 1.38, 0.013
R_DYN, I_FD = 0.308, 3.38
DMAX = math.radians(33.0)
IDLE_RPM, MAX_RPM = 750.0, 6500.0
M_APP_FREE = M + 4 * 1.2 / R_DYN**2  # default: wheels spin with the car (docs/reference/equations.md#final-drive)


class Drive:
    """A simulator plus the cockpit state: ``hold(seconds, **changes)`` keeps the inputs
    (changed ones updated) for a while and returns the rows as a dict of columns."""

    def __init__(self, variant="default", dt=0.001, vehicle=None, **initial):
        self.sim = Simulator(vehicle=vehicle or "bmw_e90_320i", variant=variant, dt=dt, initial=initial or None)
        self.u = np.zeros(len(INPUT_NAMES))
        self.u[INPUT_NAMES.index("contact_key")] = 1.0

    def hold(self, seconds, **changes):
        for k, v in changes.items():
            self.u[INPUT_NAMES.index(k)] = v
        n = max(1, int(round(seconds / self.sim.dt)))
        out = np.empty((n, len(OUTPUT_NAMES)))
        for i in range(n):
            self.sim.step_array(self.u, out[i])
        return {name: out[:, j] for j, name in enumerate(OUTPUT_NAMES)}


both = pytest.mark.parametrize("variant", VARIANTS)
steps = pytest.mark.parametrize("dt", STEPS)


# ---- stopping and starting (docs/reference/equations.md#longitudinal-motion, report 3.2.2) ---------------------------


@both
@steps
def test_braking_to_a_stop_ends_at_zero_and_stays(variant, dt):
    # thesis: 0.8 pedal, 0.9 * 0.8 m g; default: the E90's brake torques, 0.4 (4830 + 2280)
    # N m / 0.308 m = 9.23 kN (within the tyres' grip: a firmer pedal brings ABS in)
    pedal = 0.4 if variant == "default" else 0.8
    d = Drive(variant, dt, vx_mps=15.0)
    y = d.hold(4.0, brake_pedal=pedal)
    vx = y["vx_mps"]
    assert vx.min() == 0.0  # never below zero
    assert vx[-1] == 0.0  # exactly zero, not a small chatter
    k = int(np.argmax(vx == 0.0))
    assert np.all(vx[k:] == 0.0)  # once stopped, stopped
    # the stopping time is v0 m_app / F_b and a bit less for the resistance
    f_b = pedal * (4830.0 + 2280.0) / R_DYN if variant == "default" else 0.9 * pedal * M * G
    assert k * dt == pytest.approx(15.0 * (M_APP_FREE if variant == "default" else M) / f_b, rel=0.05)
    x_stop = y["x_m"][-1]
    y2 = d.hold(3.0)
    assert np.all(y2["vx_mps"] == 0.0) and np.all(y2["x_m"] == x_stop)
    assert np.all(np.isfinite(y2["ax_mps2"])) and np.all(y2["ax_mps2"] == 0.0)


@pytest.mark.parametrize("dt", STEPS)
def test_stopped_with_the_wheel_turned_is_at_rest_in_every_output(dt):
    """Default: brake to a stop while steering; at rest no side slip, no side force, no feedback torque."""
    d = Drive("default", dt, vx_mps=10.0)
    d.hold(4.0, brake_pedal=0.6, steering_wheel=0.3)
    y = d.hold(1.0)
    for name in (
        "vx_mps",
        "vy_mps",
        "yaw_rate_dps",
        "beta_deg",
        "alpha_front_deg",
        "alpha_rear_deg",
        "fy_front_n",
        "fy_rear_n",
        "steering_torque_nm",
        "yaw_moment_nm",
    ):
        assert np.all(np.abs(y[name][-10:]) < 1e-9), name
    assert np.ptp(y["x_m"]) == 0.0 and np.ptp(y["y_m"]) == 0.0


@both
@steps
def test_throttle_after_a_stop_moves_the_car_at_once(variant, dt):
    d = Drive(variant, dt, vx_mps=8.0, gear=1)
    d.hold(0.3, manual_gear_stick=1, clutch_pedal=1.0, brake_pedal=0.3)
    y = d.hold(4.0, brake_pedal=0.8)
    assert y["vx_mps"][-1] == 0.0
    y = d.hold(2.0, brake_pedal=0.0, throttle_pedal=0.5, clutch_pedal=0.75)
    vx = y["vx_mps"]
    assert vx[0] == 0.0 and vx[1] > 0.0  # row 0 is the stopped state; the next row moves
    assert np.all(np.diff(vx) > 0.0)
    assert vx[-1] > 0.3


@both
@steps
def test_reverse_gear_drives_backwards_and_braking_stops_it(variant, dt):
    d = Drive(variant, dt)
    d.hold(0.5, manual_gear_stick=-1, clutch_pedal=1.0)
    y = d.hold(3.0, throttle_pedal=0.5, clutch_pedal=0.75)
    assert y["gear"][-1] == -1
    assert y["vx_mps"][-1] < -0.3 and np.all(y["vx_mps"] <= 0.0)
    assert y["x_m"][-1] < 0.0
    assert y["wheel_speed_rpm"][-1] < 0.0
    y = d.hold(3.0, throttle_pedal=0.0, clutch_pedal=1.0, brake_pedal=0.6)
    assert y["vx_mps"].max() == 0.0 and y["vx_mps"][-1] == 0.0


@both
def test_reverse_scenario_turns_the_way_a_reversing_car_turns(variant):
    """Report 3.2.3: reversing with a left steer: the car goes backwards, heading turns clockwise."""
    r = singletrack.simulate("reverse", variant=variant)
    assert r["vx_mps"].min() < -1.0 and r["vx_mps"].max() <= 0.0 and r["vx_mps"][-1] == 0.0
    k = np.searchsorted(r["time_s"], 9.5)
    assert r["heading_deg"][k] < -1.0  # backwards + left steer: yaw rate < 0
    assert r["yaw_rate_dps"][k] < 0.0


# ---- slopes (docs/reference/equations.md#brakes, #longitudinal-motion) -----------------------------------------------

SLOPE = math.atan(0.2)


@both
@steps
def test_brakes_hold_on_a_20_percent_slope_and_a_released_car_rolls_back(variant, dt):
    d = Drive(variant, dt)
    zf = 0.2 * L
    y = d.hold(2.0, z_fr=zf, z_fl=zf, brake_pedal=1.0)
    assert np.all(y["vx_mps"] == 0.0) and np.all(y["x_m"] == 0.0)
    y = d.hold(2.0, brake_pedal=0.0)
    # released in neutral: a = -g (sin a - f cos a) m / m_app; aero drag and lift at < 2 m/s are < 0.1 %
    m_app = M_APP_FREE if variant == "default" else M
    expected = -G * (math.sin(SLOPE) - F0 * math.cos(SLOPE)) * M / m_app
    # default (wheel spin states): the tyres' held deflection springs back as the brakes let go
    # and the wheel-tyre mode dies out with the low-speed damping; from 0.3 s the car rolls
    k0 = int(round(0.3 / dt)) if variant == "default" else 1
    assert y["ax_mps2"][k0:] == pytest.approx(np.full(len(y["ax_mps2"]) - k0, expected), rel=2e-3)
    assert y["vx_mps"][-1] == pytest.approx(expected * 2.0, rel=0.01)
    assert np.all(np.diff(y["x_m"]) <= 0.0)


@both
def test_a_gentle_slope_is_held_by_rolling_resistance(variant):
    """1 % < f0 = 1.3 %: static rolling resistance alone holds the car (it never pushes uphill)."""
    d = Drive(variant)
    zf = 0.01 * L
    y = d.hold(2.0, z_fr=zf, z_fl=zf)
    assert np.all(y["vx_mps"] == 0.0)


# ---- low speed (docs/reference/equations.md#zero-speed) --------------------------------------------------------------


@steps
def test_a_parked_car_at_full_lock_does_not_move(dt):
    """Default only: docs/reference/equations.md#zero-speed says the thesis velocity floor makes a standing car
    creep."""
    d = Drive("default", dt)
    y = d.hold(3.0, steering_wheel=1.0)
    for name in ("vx_mps", "vy_mps", "yaw_rate_dps", "x_m", "y_m", "heading_deg", "fy_front_n", "fy_rear_n"):
        assert np.all(y[name] == 0.0), name
    y = d.hold(2.0, steering_wheel=-1.0)
    assert np.all(y["x_m"] == 0.0) and np.all(y["heading_deg"] == 0.0)


@steps
def test_thesis_floor_makes_a_standing_car_creep(dt):
    """The contrast docs/reference/equations.md#zero-speed names: the report's floor gives side force at standstill."""
    d = Drive("thesis", dt)
    y = d.hold(1.0, steering_wheel=1.0)
    assert np.abs(y["fy_front_n"]).max() > 100.0
    assert y["vx_mps"].max() == 0.0  # it still holds the longitudinal stop


@steps
def test_one_metre_per_second_at_full_lock_follows_the_kinematic_circle(dt):
    sc = scenario_from_dict(
        {
            "name": "circle",
            "duration_s": 12.0,
            "inputs": {"gear_type_switch": 1, "automatic_gear": 1, "target_speed_mps": 1.0, "steering_wheel": 1.0},
        }
    )
    r = singletrack.simulate(sc, dt=dt)
    sel = r["time_s"] > 4.0
    x, y = r["x_m"][sel], r["y_m"][sel]
    assert np.abs(r["vx_mps"][sel] - 1.0).max() < 0.1
    # least-squares circle through the path
    coef = np.linalg.lstsq(np.c_[2 * x, 2 * y, np.ones_like(x)], x**2 + y**2, rcond=None)[0]
    radius = math.sqrt(coef[2] + coef[0] ** 2 + coef[1] ** 2)
    expected = math.sqrt(B**2 + (L / math.tan(DMAX)) ** 2)  # 4.468 m for the CoG
    assert radius == pytest.approx(expected, rel=0.005)
    # kinematic body slip angle atan(b tan(delta) / L) and yaw rate u tan(delta) / L
    assert r["beta_deg"][-1] == pytest.approx(math.degrees(math.atan(B * math.tan(DMAX) / L)), abs=0.2)
    u = r["vx_mps"][-1]
    assert math.radians(r["yaw_rate_dps"][-1]) == pytest.approx(u * math.tan(DMAX) / L, rel=0.02)


# ---- integration (docs/reference/equations.md#the-step) --------------------------------------------------------------

SPEEDS = [0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 35.0, 50.0]


@both
@pytest.mark.parametrize("v0", SPEEDS)
def test_1_ms_and_10_ms_are_both_stable(variant, v0):
    """Straight and steady cornering (a_y below 3 m/s^2): finite, no growing oscillation,
    and the 10 ms run stays on the 1 ms run."""
    sw = min(0.3, 2.5 * (L + 1.63e-3 * v0**2) / max(v0, 1.0) ** 2 / DMAX)
    runs = {}
    for dt in STEPS:
        d = Drive(variant, dt, vx_mps=v0)
        straight = d.hold(1.0)
        assert np.all(straight["vy_mps"] == 0.0) and np.all(straight["yaw_rate_dps"] == 0.0)
        runs[dt] = d.hold(3.0, steering_wheel=sw)
        for name, col in runs[dt].items():
            assert np.all(np.isfinite(col)), name
    fine, coarse = runs[0.001], runs[0.01]
    for name in ("yaw_rate_dps", "ay_mps2", "vx_mps", "vy_mps"):
        a = fine[name][::10]  # the 1 ms rows at the 10 ms instants
        b = coarse[name]
        scale = max(0.1, np.abs(a).max())
        assert np.abs(a - b).max() < 0.2 * scale, name  # the step response, one sample coarser
        assert np.abs(a - b)[-100:].max() < 0.01 * scale, name  # and the same settled state
    for run in (fine, coarse):
        r = run["yaw_rate_dps"][-100:]
        # settled: what changes is the slow coast-down, no step-to-step oscillation
        assert np.abs(np.diff(r, 2)).max() < 1e-3 * max(1.0, np.abs(r).max())


@both
def test_the_same_run_twice_is_bit_identical(variant):
    a = singletrack.simulate("test3", variant=variant)
    b = singletrack.simulate("test3", variant=variant)
    assert a.data.tobytes() == b.data.tobytes()
    d1, d2 = Drive(variant), Drive(variant)
    for seconds, inputs in (
        (1.0, {"manual_gear_stick": 1, "clutch_pedal": 1.0}),
        (2.0, {"throttle_pedal": 0.6, "clutch_pedal": 0.7, "steering_wheel": 0.2}),
    ):
        y1, y2 = d1.hold(seconds, **inputs), d2.hold(seconds, **inputs)
        for name in OUTPUT_NAMES:
            assert y1[name].tobytes() == y2[name].tobytes()


# ---- engine, clutch, gearbox (docs/reference/equations.md#engine, #clutch, #gearbox) ---------------------------------


@steps
def test_engine_idles_at_standstill_and_revs_in_neutral(dt):
    d = Drive("default", dt)
    y = d.hold(1.0)
    assert y["engine_speed_rpm"][-1] == pytest.approx(IDLE_RPM, rel=1e-6)
    y = d.hold(2.0, throttle_pedal=0.5)
    e = y["engine_speed_rpm"]
    assert e[-1] > 4000.0 and e.max() <= MAX_RPM and y["vx_mps"].max() == 0.0
    y = d.hold(4.0, throttle_pedal=0.0)
    assert y["engine_speed_rpm"][-1] == pytest.approx(IDLE_RPM, rel=1e-3)  # drag, then the governor


@steps
def test_idle_creep_in_first_gear(dt):
    """Clutch released in 1st without throttle: the governor holds idle and the car creeps at
    omega_idle r / (i_1 i_fd) = 78.54 * 0.308 / 14.703 = 1.645 m/s."""
    d = Drive("default", dt)
    d.hold(0.5, manual_gear_stick=1, clutch_pedal=1.0)
    d.hold(3.0, clutch_pedal=0.85)
    y = d.hold(8.0, clutch_pedal=0.0)
    creep = IDLE_RPM * math.pi / 30 * R_DYN / (4.35 * I_FD)
    assert y["vx_mps"][-1] == pytest.approx(creep, rel=0.02)
    assert y["clutch_state"][-1] == 2


@steps
def test_stall_when_the_clutch_is_dumped_with_brakes_held_and_restart_rules(dt):
    """Foot brake and handbrake: the slipping clutch passes at most 320 N m, 320 * 4.35 * 3.38
    * 0.9 = 4234 N m on the rear wheels, which their brakes hold, (0.9 + 1.2) * 6867 * 0.308 =
    4441 N m (the foot brake alone, 1903 N m at the rear, lets the wheel model's rears turn)."""
    d = Drive("default", dt)
    d.hold(0.5, manual_gear_stick=1, clutch_pedal=1.0, brake_pedal=1.0, handbrake=1.0)
    y = d.hold(2.0, clutch_pedal=0.0)
    assert y["engine_speed_rpm"][-1] == 0.0 and y["vx_mps"].max() == 0.0
    # pressing the clutch does not restart a stalled engine
    y = d.hold(1.0, clutch_pedal=1.0)
    assert y["engine_speed_rpm"][-1] == 0.0
    # key 0 -> 1 with the clutch released in gear: the starter is locked out
    d.hold(0.2, contact_key=0)
    y = d.hold(1.0, contact_key=1, clutch_pedal=0.0)
    assert y["engine_speed_rpm"][-1] == 0.0
    # key 0 -> 1 with the clutch pressed: idle within 0.5 s
    d.hold(0.2, contact_key=0)
    y = d.hold(0.5, contact_key=1, clutch_pedal=1.0)
    assert y["engine_speed_rpm"][-1] == pytest.approx(IDLE_RPM, rel=0.05)
    y = d.hold(1.0)
    assert y["engine_speed_rpm"][-1] == pytest.approx(IDLE_RPM, rel=1e-3)


@both
def test_key_off_gives_no_drive_and_the_engine_winds_down(variant):
    d = Drive(variant, vx_mps=10.0, gear=2)
    y = d.hold(3.0, manual_gear_stick=2, throttle_pedal=1.0, contact_key=0)
    assert np.all(y["engine_torque_nm"] <= 0.0)
    assert np.all(np.diff(y["vx_mps"]) < 0.0)  # no drive: it only slows down
    assert y["engine_speed_rpm"].min() >= 0.0


@both
def test_reverse_is_refused_above_1_mps_forward_and_engages_below(variant):
    d = Drive(variant, vx_mps=5.0)
    y = d.hold(0.5, clutch_pedal=1.0, manual_gear_stick=-1)
    assert np.all(y["gear"] == 0)
    y = d.hold(4.0, brake_pedal=0.3)
    k = int(np.argmax(y["gear"] == -1))
    assert y["gear"][-1] == -1 and 0.0 <= y["vx_mps"][k] <= 1.0 and y["vx_mps"][k - 1] > 0.9


@both
def test_over_rev_downshift_is_refused_to_neutral(variant):
    """1st at 30 m/s would turn the engine at 30 / 0.308 * 14.703 = 1432 rad/s = 13676 rpm > 6500."""
    d = Drive(variant, vx_mps=30.0, gear=4)
    y = d.hold(0.5, clutch_pedal=1.0, manual_gear_stick=1)
    assert np.all(y["gear"] == 0)
    y = d.hold(6.0, brake_pedal=0.3)
    k = int(np.argmax(y["gear"] == 1))
    assert y["gear"][-1] == 1
    rpm_at_engagement = y["vx_mps"][k] / R_DYN * 4.35 * I_FD * 30 / math.pi
    assert rpm_at_engagement <= MAX_RPM and rpm_at_engagement > 0.97 * MAX_RPM


@both
@steps
def test_automatic_launches_upshifts_and_never_over_revs(variant, dt):
    d = Drive(variant, dt)
    y = d.hold(25.0, gear_type_switch=1, automatic_gear=6, throttle_pedal=1.0)
    g, e, v = y["gear"], y["engine_speed_rpm"], y["vx_mps"]
    assert v[int(1.0 / dt)] > 2.0  # launched
    assert list(np.unique(g)) == [1, 2, 3, 4]  # shifted up one by one
    assert np.all(np.diff(g) >= 0)
    assert e.max() <= MAX_RPM
    assert v[-1] > 40.0


@both
def test_automatic_selector_limits_the_highest_gear(variant):
    d = Drive(variant)
    y = d.hold(15.0, gear_type_switch=1, automatic_gear=2, throttle_pedal=1.0)
    assert y["gear"].max() == 2 and y["engine_speed_rpm"].max() <= MAX_RPM


# ---- handbrake (docs/reference/equations.md#brakes) ------------------------------------------------------------------


@steps
def test_handbrake_locks_the_rear_axle(dt):
    """The report's model: a locked axle slides at once with mu F_z against its patch velocity.
    (The wheel model's locked wheels: tests/test_physics_brakes.py, validation "braking".)"""
    d = Drive("thesis", dt, vx_mps=15.0)
    y = d.hold(1.5, handbrake=1.0, steering_wheel=0.1)
    fx2, fy2, fz2 = y["fx_rear_n"], y["fy_rear_n"], y["fz_rear_n"]
    moving = np.hypot(y["vx_mps"], y["vy_mps"]) > 0.5
    # the whole friction force mu F_z2 (mu = 1), opposing the rear patch's sliding velocity
    assert np.hypot(fx2, fy2)[moving] == pytest.approx(fz2[moving], rel=1e-9)
    vsx = y["vx_mps"]
    vsy = y["vy_mps"] - B * np.radians(y["yaw_rate_dps"])
    ang_f = np.arctan2(fy2, fx2)[moving]
    ang_v = np.arctan2(-vsy, -vsx)[moving]
    assert np.abs(np.angle(np.exp(1j * (ang_f - ang_v)))).max() < 0.05
    assert np.all(y["wheel_speed_rpm"][moving] == 0.0)  # the driven (rear) wheels are locked
    assert y["brake_force_n"][0] == pytest.approx(fz2[0], rel=1e-9)


@both
def test_handbrake_holds_a_parked_car_on_a_slope(variant):
    d = Drive(variant)
    zf = 0.15 * L
    y = d.hold(2.0, z_fr=zf, z_fl=zf, handbrake=1.0)
    assert np.all(y["vx_mps"] == 0.0)


def _engine_drag(rpm):
    """The E90's closed-throttle drag torque [N m] between its table points 3000 and 4000 rpm."""
    return 22.0 + (28.0 - 22.0) * (rpm - 3000.0) / 1000.0


def _resistance(v):
    q = 0.5 * 1.2 * 2.18 * v * v
    return (F0 + 5.2e-7 * v * v) * (M * G - 0.1 * q) + 0.29 * q


def test_engine_braking_in_gear_by_hand():
    """20 m/s in 3rd, clutch locked, throttle 0: omega_e = 20 / 0.308 * 1.66 * 3.38 = 364.3 rad/s
    (3479 rpm), drag 24.87 N m from the table; the wheels drive the engine, so the force is
    T_drag i_g i_fd / (eta r) = 503.5 N (docs/reference/equations.md#gearbox both ways). The
    wheel model: once the tyres have taken the drag up (their relaxation, some 0.1 s), the car,
    the wheels and the engine turning with them decelerate together,
    a_x = -(F_engine + R(V)) / m_app with m_app = m + J_w/r^2 + J_e (i_g i_fd)^2 / r^2, at the
    row's engine speed and road speed (the tyres' slip of a few tenths of a percent makes the
    wheels turn a little slower than u / r: within 1e-3)."""
    d = Drive("default", vx_mps=20.0, gear=3)
    y = d.hold(0.6, manual_gear_stick=3)
    rpm0 = 20.0 / R_DYN * 1.66 * I_FD * 30 / math.pi
    assert y["engine_speed_rpm"][0] == pytest.approx(rpm0)
    assert y["engine_torque_nm"][0] == pytest.approx(-_engine_drag(rpm0))
    assert _engine_drag(rpm0) * 1.66 * I_FD / (0.9 * R_DYN) == pytest.approx(503.5, abs=0.5)
    m_app = M + 4.8 / R_DYN**2 + 0.15 * (1.66 * I_FD) ** 2 / R_DYN**2
    for k in range(300, 600, 50):
        rpm = y["engine_speed_rpm"][k]
        assert y["clutch_state"][k] == 2
        assert rpm == pytest.approx(y["wheel_speed_rear_rpm"][k] * 1.66 * I_FD, rel=1e-12)
        assert y["engine_torque_nm"][k] == pytest.approx(-_engine_drag(rpm), rel=1e-12)
        f_engine = _engine_drag(rpm) * 1.66 * I_FD / (0.9 * R_DYN)
        assert y["ax_mps2"][k] == pytest.approx(-(f_engine + _resistance(y["vx_mps"][k])) / m_app, rel=1e-3)


@both
@steps
def test_reset_puts_the_car_back_exactly(variant, dt):
    """A rising reset edge returns position, velocities, gear, engine and filters to the initial
    state: what follows is bit-identical to a fresh car given the same inputs."""
    d = Drive(variant, dt)
    d.hold(0.5, manual_gear_stick=1, clutch_pedal=1.0)
    d.hold(3.0, throttle_pedal=0.5, clutch_pedal=0.7, steering_wheel=0.2, z_fr=0.1, z_fl=0.1)
    after = d.hold(1.0, reset_button=1, manual_gear_stick=0, throttle_pedal=0.3, clutch_pedal=0.0)
    fresh = Drive(variant, dt).hold(1.0, reset_button=1, steering_wheel=0.2, z_fr=0.1, z_fl=0.1, throttle_pedal=0.3)
    for name in OUTPUT_NAMES:
        if name != "time_s":
            assert after[name].tobytes() == fresh[name].tobytes(), name
    assert after["x_m"][0] == 0.0 and after["vx_mps"][0] == 0.0 and after["gear"][0] == 0


@steps
def test_restart_in_neutral_with_the_clutch_released(dt):
    d = Drive("default", dt)
    d.hold(0.5, manual_gear_stick=1, clutch_pedal=1.0, brake_pedal=1.0)
    y = d.hold(2.0, clutch_pedal=0.0)
    assert y["engine_speed_rpm"][-1] == 0.0
    d.hold(0.2, contact_key=0, manual_gear_stick=0)
    y = d.hold(0.5, contact_key=1)
    assert y["engine_speed_rpm"][-1] == pytest.approx(IDLE_RPM, rel=0.05)


# ---- sliding at low speed: the kinematic blend stays within the tyres' friction --------------


@both
@steps
def test_a_car_sliding_sideways_stops_within_the_friction_limit(variant, dt):
    """Sliding sideways at 5 m/s (after a spin): the tyres can decelerate it at mu g at most,
    so |a_y| <= mu g (no spike when the low-speed blend takes over) and it stops after about
    v^2 / (2 mu g) = 1.27 m, at rest for good."""
    d = Drive(variant, dt, vy_mps=5.0)
    y = d.hold(2.0, brake_pedal=1.0)
    assert np.abs(y["ay_mps2"]).max() <= 1.02 * G
    assert y["y_m"][-1] == pytest.approx(25.0 / (2 * G), rel=0.15)
    assert abs(y["vy_mps"][-1]) < 1e-9 and y["vx_mps"][-1] == 0.0
    if variant == "default":
        assert y["vy_mps"][-1] == 0.0  # exactly at rest


@both
@steps
def test_a_car_spinning_in_place_stops_within_the_friction_limit(variant, dt):
    """Yawing at 90 deg/s on the spot: the largest yaw moment the axles can give is
    mu (a F_z1 + b F_z2) = 1.38 * 13734 = 18953 N m, so |r'| <= 7.29 rad/s^2 = 418 deg/s^2."""
    d = Drive(variant, dt, yaw_rate_dps=90.0)
    y = d.hold(2.0, brake_pedal=1.0)
    limit = math.degrees(1.0 * (A * M * G * B / L + B * M * G * A / L) / 2600.0)
    assert limit == pytest.approx(417.7, abs=0.5)
    assert np.abs(y["yaw_acc_dps2"]).max() <= 1.02 * limit
    assert abs(y["yaw_rate_dps"][-1]) < 1e-9


def _peak_mu_curve(axle):
    """(F_z grid, mu_peak) of an axle of the default car's PAC2002 tyre (mu = 1), from the
    independent evaluation (validation/pac2002_reference): the largest |F| / F_z of pure
    longitudinal and pure lateral slip; a real tyre's peak friction falls with load."""
    from singletrack.params import load_vehicle
    from singletrack.validation import pac2002_reference as ref

    coeffs = getattr(load_vehicle().tyre_model, axle)
    kappa = np.linspace(-1.0, 1.0, 801)
    alpha = np.radians(np.linspace(-30.0, 30.0, 601))
    loads = np.linspace(500.0, 15000.0, 59)
    mus = []
    for fz in loads:
        fx = np.abs(ref.axle(coeffs, kappa, np.zeros_like(kappa), fz, 1.0)[0]).max()
        fy = np.abs(ref.axle(coeffs, np.zeros_like(alpha), alpha, fz, 1.0)[1]).max()
        mus.append(max(fx, fy) / fz)
    return loads, np.array(mus)


def _within_friction(y, rel=1e-6):
    """Default variant: each axle's road force stays inside its friction circle mu_peak F_z,
    mu_peak the PAC2002 tyre's at the row's load (mu = 1; about 1.2 at the static load): the
    independent evaluation's analytic peak D + |S_V| (validation/pac2002_reference), checked
    against its slip-grid maximum (_peak_mu_curve), which lies a little below it. (The grid
    alone sufficed while no brake reached the peak; the E90's brakes with ABS hold it.)"""
    from singletrack.params import load_vehicle
    from singletrack.validation import pac2002_reference as ref

    for ax in ("front", "rear"):
        coeffs = getattr(load_vehicle().tyre_model, ax)
        loads, mus = _peak_mu_curve(ax)
        analytic = ref.axle(coeffs, np.zeros_like(loads), np.zeros_like(loads), loads, 1.0)[5]
        assert np.all(analytic >= mus) and np.all(analytic <= mus * 1.001)
        fz = y[f"fz_{ax}_n"]
        bound = ref.axle(coeffs, np.zeros_like(fz), np.zeros_like(fz), fz, 1.0)[5] * fz
        f = np.hypot(y[f"fx_{ax}_n"], y[f"fy_{ax}_n"])
        assert np.all(f <= bound * (1 + rel) + 1e-6), (ax, float((f / bound).max()))


@steps
def test_rolling_back_against_the_gear_with_brakes_on_stays_within_grip(dt):
    """Rolling backwards at 0.9 m/s, automatic D at full throttle and the brakes fully on: drive
    and brake both push the rear tyres forwards; together they may pass at most mu F_z2."""
    d = Drive("default", dt, vx_mps=-0.9)
    y = d.hold(1.0, gear_type_switch=1, automatic_gear=6, throttle_pedal=1.0, brake_pedal=1.0)
    _within_friction(y)
    assert y["vx_mps"].min() >= -0.9 and y["vx_mps"][-1] >= 0.0


@steps
def test_engine_braking_and_full_brakes_stay_within_grip(dt):
    """2nd gear, clutch locked, full brakes from 15 m/s: brake and engine drag both act on the
    rear tyres; the sum stays within mu F_z2 (the rear is unloaded by the deceleration)."""
    d = Drive("default", dt, vx_mps=15.0, gear=2)
    y = d.hold(2.0, manual_gear_stick=2, brake_pedal=1.0)
    _within_friction(y)


@steps
def test_sliding_sideways_at_rest_along_x_stays_within_grip(dt):
    """u = 0 while sliding sideways with the brakes on: the brakes' static hold along x gets only
    what the lateral sliding force leaves of the friction circle."""
    d = Drive("default", dt, vy_mps=5.0, yaw_rate_dps=20.0)
    y = d.hold(1.5, brake_pedal=1.0, steering_wheel=0.3)
    _within_friction(y)
    assert np.abs(y["ay_mps2"]).max() <= 1.02 * G


@both
@steps
def test_stop_and_go_scenario(variant, dt):
    """Report 3.2.2 as shipped: stop at exactly zero, hold, drive off with no waiting. The thesis
    car (rigid clutch, T = throttle T_max(0) = 90 N m throttle) starts when
    (1 - pedal) throttle 90 i_1 i_fd eta / r > f0 m g, with both pedals ramping over 16 ... 18 s:
    ((t - 16) / 2) (0.35 (t - 16) / 2) 1353.4 N = 178.5 N  ->  t = 16.726 s."""
    r = singletrack.simulate("stop_and_go", variant=variant, dt=dt)
    t, v = r["time_s"], r["vx_mps"]
    assert v.min() == 0.0
    hold = (t > 11.0) & (t < 16.0)
    assert np.all(v[hold] == 0.0) and np.ptp(r["x_m"][hold]) == 0.0
    start = t[np.flatnonzero((t >= 16.0) & (v > 0.0))[0]]
    if variant == "thesis":
        f_unit = 0.35 * 90.0 * 4.35 * I_FD * 0.9 / R_DYN
        t_hand = 16.0 + math.sqrt(4.0 * F0 * M * G / f_unit)
        assert t_hand == pytest.approx(16.726, abs=1e-3)
        assert t_hand <= start <= t_hand + 2 * dt
    else:
        assert start <= 16.05  # the idling engine creeps it off as soon as the brake lets go
    assert v[-1] > 5.0
