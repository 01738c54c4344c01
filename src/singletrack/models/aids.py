"""Driver aids of the wheel model: ABS per axle on the brake torque, traction control on
the driven axle (a brake intervention and an engine-torque cut, both guarded against a
stall), from what a wheel-speed sensor measures (the wheels' kinematic slips).

docs/model.md "ABS", "TCS". Factors and pressures 0..1, rates in 1/s, slips dimensionless.
"""

from .._jit import jit_phase
from ..params import P
from ..records import Aids, PerAxle
from ..signals import S, U
from .road import road_friction_phase

#: ABS: the brake-torque factor moves at ABS_GAIN (target - |kappa|) / target [1/s], at most
#: ABS_RELEASE_RATE down and ABS_APPLY_RATE up; target = ABS_TARGET * the peak slip.
ABS_GAIN = 40.0

ABS_RELEASE_RATE = 15.0

ABS_APPLY_RATE = 8.0

ABS_TARGET = 0.9

#: ABS switches off below this speed, so the car stops and holds on its brakes [m/s].
ABS_MIN_SPEED = 1.5

#: Traction control (docs/model.md, "TCS"), on the driven wheels' measured slip s:
#: brake intervention: the pressure, a share 0..1 of the driven axle's full service brake,
#: moves at TCS_BRAKE_GAIN e + TCS_BRAKE_DAMPING de/dt [1/s], e = (s - target) / target
#: (PI), at most TCS_BRAKE_APPLY_RATE up (the pump) and TCS_BRAKE_RELEASE_RATE down (the
#: valves); target = TCS_BRAKE_TARGET * the peak slip.
TCS_BRAKE_GAIN = 40.0

TCS_BRAKE_DAMPING = 0.02

TCS_BRAKE_APPLY_RATE = 15.0

TCS_BRAKE_RELEASE_RATE = 15.0

TCS_BRAKE_TARGET = 1.0

#: Engine intervention: the engine-torque factor moves at TCS_GAIN (target - s) / target
#: [1/s], at most TCS_CUT_RATE down and TCS_RESTORE_RATE up, target = TCS_TARGET * the peak
#: slip; it cuts only while the clutch is locked (only then does engine torque reach the
#: wheels) and the brake is at TCS_BRAKE_FULL pressure, else it restores.
TCS_GAIN = 10.0

TCS_CUT_RATE = 5.0

TCS_RESTORE_RATE = 5.0

TCS_TARGET = 1.0

TCS_BRAKE_FULL = 0.95

#: Stall guards, multiples of the idle speed: the engine-torque factor is kept at least at
#: (TCS_STALL_GUARD w_idle - w_e) / ((TCS_STALL_GUARD - 1) w_idle), the driver's full demand
#: at idle; with the clutch locked the brake is released below TCS_BRAKE_GUARD w_idle.
TCS_STALL_GUARD = 4.0

TCS_BRAKE_GUARD = 3.0


@jit_phase
def aid_factor(factor, slip, target, gain, down_rate, up_rate, engaged, dt):
    """Driver-aid factor 0..1 (ABS brake torque, TCS engine torque): it changes at
    gain (target - |slip|) / target [1/s], limited to -down_rate ... up_rate (the
    pressure or torque rates an actuator manages); 1 when the aid is not engaged."""
    if not engaged:
        return 1.0
    rate = gain * (target - abs(slip)) / target
    rate = min(max(rate, -down_rate), up_rate)
    return min(max(factor + rate * dt, 0.0), 1.0)


@jit_phase
def abs_factor(factor, slip, target, engaged, dt):
    """ABS brake-torque factor 0..1 (:func:`aid_factor` at the ABS's gain and rates)."""
    return aid_factor(factor, slip, target, ABS_GAIN, ABS_RELEASE_RATE, ABS_APPLY_RATE, engaged, dt)


@jit_phase
def tcs_brake_pressure(pressure, slip, slip_prev, target, engaged, guard, dt):
    """TCS brake pressure 0..1 (share of the driven axle's full service brake): a PI law on
    the measured slip's error e = (|slip| - target) / target, the pressure moving at
    TCS_BRAKE_GAIN e + TCS_BRAKE_DAMPING e' [1/s] within the pump's (TCS_BRAKE_APPLY_RATE)
    and the valves' (TCS_BRAKE_RELEASE_RATE) rates; released at the valve rate when the aid
    is not engaged or the engine nears a stall (``guard``)."""
    if not engaged or guard:
        rate = -TCS_BRAKE_RELEASE_RATE
    else:
        e = (abs(slip) - target) / target
        e_prev = (abs(slip_prev) - target) / target
        rate = TCS_BRAKE_GAIN * e + TCS_BRAKE_DAMPING * (e - e_prev) / dt
        rate = min(max(rate, -TCS_BRAKE_RELEASE_RATE), TCS_BRAKE_APPLY_RATE)
    return min(max(pressure + rate * dt, 0.0), 1.0)


@jit_phase
def stall_floor(p, w_e):
    """Least engine-torque factor the TCS leaves [0..1]: 0 above TCS_STALL_GUARD x idle,
    rising linearly to 1 (the driver's full demand) at idle, so a cut cannot take the engine
    below idle while the locked driveline and the tyres' transient slip still pull it down."""
    w_idle = p[P.IDLE_SPEED]
    w_guard = TCS_STALL_GUARD * w_idle
    return min(max((w_guard - w_e) / (w_guard - w_idle), 0.0), 1.0)


@jit_phase
def driver_aids(p, u, src, keffs, slips_prev, closed, speed, dt) -> Aids:
    """ABS per axle from the wheels' measured (kinematic) slips ``keffs``; traction control on
    the driven axle from its measured slip (docs/model.md, "TCS"): a brake
    intervention, and an engine-torque cut while the driveline is ``closed`` (the clutch does
    not slip: only then does engine torque reach the wheels), both guarded against stalling
    the engine. ``slips_prev``: the measured slips at the step's start."""
    braking = u[U.BRAKE_PEDAL] > 0.0 and p[P.ABS_ON] > 0.5 and speed > ABS_MIN_SPEED
    mus = road_friction_phase(p, u)  # the tyres' peak slip shrinks with the road's mu
    k1 = p[P.KAPPA_PEAK_F] * mus.mu_front
    k2 = p[P.KAPPA_PEAK_R] * mus.mu_rear
    abs1 = abs_factor(src[S.ABS_FRONT], min(keffs.front, 0.0), ABS_TARGET * k1, braking, dt)
    abs2 = abs_factor(src[S.ABS_REAR], min(keffs.rear, 0.0), ABS_TARGET * k2, braking, dt)
    driven_rear = p[P.DRIVEN_REAR] > 0.5
    kd = k2 if driven_rear else k1
    slip = max(keffs.rear if driven_rear else keffs.front, 0.0)
    slip_prev = max(slips_prev.rear if driven_rear else slips_prev.front, 0.0)
    engaged = p[P.TCS_ON] > 0.5 and u[U.THROTTLE_PEDAL] > 0.0
    w_e = src[S.ENGINE_SPEED]
    guard = closed and w_e < TCS_BRAKE_GUARD * p[P.IDLE_SPEED]
    pressure = src[S.TCS_BRAKE]
    if p[P.TCS_ON] > 0.5 or pressure > 0.0:
        on = engaged and u[U.BRAKE_PEDAL] == 0.0
        pressure = tcs_brake_pressure(pressure, slip, slip_prev, TCS_BRAKE_TARGET * kd, on, guard, dt)
    cut = slip if closed and src[S.TCS_BRAKE] >= TCS_BRAKE_FULL else 0.0
    tcs = aid_factor(src[S.TCS], cut, TCS_TARGET * kd, TCS_GAIN, TCS_CUT_RATE, TCS_RESTORE_RATE, engaged, dt)
    if engaged:
        tcs = max(tcs, stall_floor(p, w_e))
    return Aids(abs_front=abs1, abs_rear=abs2, tcs=tcs, tcs_brake=pressure)


@jit_phase
def sensed_slips(p, src, om1, om2, vfx, vrx):
    """What a wheel-speed sensor gives the driver aids: each wheel's kinematic slip after the
    step and at its start, ((front, rear), (front, rear))."""
    r_w = p[P.WHEEL_RADIUS]
    after = PerAxle(front=(om1 * r_w - vfx) / max(abs(vfx), 1.0), rear=(om2 * r_w - vrx) / max(abs(vrx), 1.0))
    before_f = (src[S.OMEGA_FRONT] * r_w - vfx) / max(abs(vfx), 1.0)
    return after, PerAxle(front=before_f, rear=(src[S.OMEGA_REAR] * r_w - vrx) / max(abs(vrx), 1.0))
