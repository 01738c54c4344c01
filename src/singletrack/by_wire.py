"""The by-wire controller: a longitudinal acceleration request turned into pedals.

One controller for every by-wire command of the package: the Gymnasium environments'
``by_wire`` action mode (compiled into their kernel, docs/gym.md#actions) and the ROS 2
bridge's ``/singletrack/by_wire`` topic (docs/ros2.md#commands) call these same
functions at every physics step, so a request gives the same pedals in both."""

from __future__ import annotations

from ._jit import jit
from .params import P, T, gear_ratio

#: Proportional and integral gains on the acceleration error [1] and [1/s].
BW_KP = 0.5
BW_KI = 4.0
#: The integral stays within +- this [m/s^2].
BW_INTEGRAL_LIMIT = 5.0
#: Time constant of the low-pass on the measured acceleration [s] (clutch-lock and shift jerks).
BW_FILTER_S = 0.05
#: A speed command's acceleration request per m/s of speed error [1/s] (a 2 s time constant).
BW_SPEED_GAIN = 0.5


@jit
def peak_engine_torque(p, tab):
    """Largest full-load torque of the engine table [N m] (the controller's plant model)."""
    t_max = 0.0
    for k in range(int(p[P.N_FULL_LOAD])):
        t_max = max(t_max, tab[T.FULL_LOAD_TORQUE, k])
    return t_max


@jit
def by_wire_pedals(p, t_peak, a_request, ax_measured, vx, gear, clutch_locked, integral, dt):
    """(throttle, brake, integral_next) for a longitudinal acceleration request [m/s^2].

    A PI on the error to the measured ``ax_mps2`` (low-passed over BW_FILTER_S by the caller),
    with the request as feed-forward, gives the acceleration command; the controller's model
    of the car turns it into a force m (a + (F_aero + F_roll) / m) and then into a pedal:
    throttle as a share of the peak engine torque through the engaged gear (1st in neutral)
    and the final drive, brake by the brake law F_b = mu_b F_z p (eq. 1-23) summed over the
    axles at their static loads, or with the wheel model's brake torques (T_1 + T_2) p / r.
    The integral only runs while the clutch is locked (not
    through a shift) and the pedal it pushes is not saturated (anti-windup)."""
    error = a_request - ax_measured
    command = a_request + BW_KP * error + integral
    mass = p[P.MASS]
    g = p[P.GRAVITY]
    resist = (0.5 * p[P.AIR_DENSITY] * p[P.FRONTAL_AREA] * p[P.CX] * vx * vx + p[P.F0] * mass * g) / mass
    force_per_mass = command + resist
    g_eff = gear if gear >= 1 else 1
    full = t_peak * gear_ratio(p, g_eff) * p[P.FINAL_DRIVE] * p[P.ETA] / p[P.WHEEL_RADIUS] / mass
    if p[P.BRAKE_TORQUE_F] > 0.0:  # the wheel model's brake torques (docs/model.md, "Brakes as torques")
        decel_per_pedal = (p[P.BRAKE_TORQUE_F] + p[P.BRAKE_TORQUE_R]) / (p[P.WHEEL_RADIUS] * mass)
    else:
        decel_per_pedal = g * (p[P.BRAKE_F] * p[P.CG_B] + p[P.BRAKE_R] * p[P.CG_A]) / p[P.WHEELBASE]
    throttle = 0.0
    brake = 0.0
    if force_per_mass >= 0.0:
        throttle = force_per_mass / full
    else:
        brake = -force_per_mass / decel_per_pedal
    saturated = (throttle >= 1.0 and error > 0.0) or (brake >= 1.0 and error < 0.0)
    if clutch_locked and not saturated:
        integral += BW_KI * error * dt
        if integral > BW_INTEGRAL_LIMIT:
            integral = BW_INTEGRAL_LIMIT
        elif integral < -BW_INTEGRAL_LIMIT:
            integral = -BW_INTEGRAL_LIMIT
    return min(throttle, 1.0), min(brake, 1.0), integral


@jit
def ax_low_pass(ax_filtered, ax_measured, dt):
    """One step of the first-order low-pass (time constant BW_FILTER_S) on the measured
    ``ax_mps2`` that the controller compares the request with."""
    return ax_filtered + (ax_measured - ax_filtered) * dt / (BW_FILTER_S + dt)


def speed_request(v_target: float, vx: float, gravity: float) -> float:
    """The acceleration request [m/s^2] of a speed command: proportional to the speed error,
    within +-1 g (the acceleration requests' range); the pedal controller's integral then
    holds the speed against the resistances."""
    return min(max(BW_SPEED_GAIN * (v_target - vx), -gravity), gravity)
