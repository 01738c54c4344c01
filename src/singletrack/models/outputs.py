"""The outputs row and the next state (both models): :func:`write_outputs` writes the
columns both models share, :func:`write_wheel_row` the wheel model's own on top;
:func:`commit` integrates the positions (semi-implicit Euler, heading at the midpoint) and
writes the next state, :func:`commit_wheels` the wheel, slip and driver-aid states.

docs/reference/inputs-outputs.md#outputs; docs/reference/equations.md#position. Outputs in
SI units (the edge converts), state as :class:`signals.S`.
"""

import math

from .._jit import jit_inline
from ..params import P
from ..physics import lateral, position, tyre
from ..signals import CLUTCH_OPEN, S, Y


@jit_inline
def write_outputs(p, src, y, t, motion, road_out, powertrain, forces, slips):
    """The outputs row (docs/reference/inputs-outputs.md#outputs) from the state the step starts from and this step's
    results.

    motion = (delta, vx, vy, yaw_rate, ax, vy_dot, r_dot); road_out as :func:`road_phase`
    returns it; powertrain = (wheel speed, w_e, t_e, brake force, gear, clutch mode); forces =
    (fx1, fx2, fy1, fyb1, fy2, fz1, fz2, unused); the aligning torque is the
    trail's, constant (the wheel model writes PAC2002's over it); slips = (alpha1, alpha2)."""
    delta, vx, vy, yaw_rate, ax, vy_dot, r_dot = motion
    pitch, roll, z_cg, vz, az, pitch_rate, pitch_acc, roll_rate, roll_acc = road_out
    wheel, w_e, t_e, brake_force, gear, mode = powertrain
    fx1, fx2, fy1, fyb1, fy2, fz1, fz2, _ = forces
    mz1 = tyre.self_aligning_torque(p[P.TRAIL], fy1)
    y[Y.TIME_S] = t
    y[Y.STEER_DEG] = delta
    y[Y.VX_MPS] = vx
    y[Y.VY_MPS] = vy
    y[Y.VZ_MPS] = vz
    y[Y.AX_MPS2] = ax
    y[Y.AY_MPS2] = vy_dot + vx * yaw_rate
    y[Y.AZ_MPS2] = az
    y[Y.ROLL_RATE_DPS] = roll_rate
    y[Y.PITCH_RATE_DPS] = pitch_rate
    y[Y.YAW_RATE_DPS] = yaw_rate
    y[Y.ROLL_ACC_DPS2] = roll_acc
    y[Y.PITCH_ACC_DPS2] = pitch_acc
    y[Y.YAW_ACC_DPS2] = r_dot
    y[Y.WHEEL_SPEED_RPM] = wheel
    y[Y.ENGINE_SPEED_RPM] = w_e
    y[Y.ENGINE_TORQUE_NM] = t_e
    y[Y.BRAKE_FORCE_N] = brake_force
    y[Y.YAW_MOMENT_NM] = lateral.yaw_moment(p[P.CG_A], p[P.CG_B], fyb1, fy2)
    y[Y.DISTANCE_M] = src[S.DISTANCE]
    y[Y.FRONT_ALIGNING_TORQUE_NM] = mz1
    y[Y.X_M] = src[S.X]
    y[Y.Y_M] = src[S.Y]
    y[Y.HEADING_DEG] = src[S.HEADING]
    y[Y.GEAR] = gear
    y[Y.CLUTCH_STATE] = mode
    y[Y.ALPHA_FRONT_DEG] = slips[0]
    y[Y.ALPHA_REAR_DEG] = slips[1]
    y[Y.BETA_DEG] = math.atan2(vy, abs(vx))
    y[Y.FX_FRONT_N] = fx1
    y[Y.FX_REAR_N] = fx2
    y[Y.FY_FRONT_N] = fy1
    y[Y.FY_REAR_N] = fy2
    y[Y.FZ_FRONT_N] = fz1
    y[Y.FZ_REAR_N] = fz2
    y[Y.STEERING_TORQUE_NM] = tyre.steering_wheel_torque(mz1, p[P.MECH_TRAIL], fy1, p[P.STEER_RATIO])
    rolling = vx / p[P.WHEEL_RADIUS]
    y[Y.WHEEL_SPEED_FRONT_RPM] = rolling if p[P.DRIVEN_REAR] > 0.5 else wheel
    y[Y.WHEEL_SPEED_REAR_RPM] = wheel if p[P.DRIVEN_REAR] > 0.5 else rolling
    y[Y.SLIP_RATIO_FRONT] = 0.0
    y[Y.SLIP_RATIO_REAR] = 0.0
    y[Y.ABS_ACTIVE] = 0.0
    y[Y.TCS_ACTIVE] = 0.0
    y[Y.PITCH_DEG] = pitch
    y[Y.ROLL_DEG] = roll
    y[Y.Z_M] = z_cg


@jit_inline
def write_wheel_row(p, src, y, t, kinematics, road_out, meters, forces, tans, mz1, keffs, aids):
    """The default variant's outputs row: the columns both variants share, then the wheels' own.

    :func:`write_outputs`, then :func:`write_wheel_outputs`. meters = (brake force, gear,
    clutch mode, t_e, cap); forces = (fx1, fx2, fy1, fyb1, fy2, fz1, fz2); tans = the slip
    angles' tangents; aids = (abs_front, abs_rear, tcs, tcs_brake) after the step."""
    brake_force, gear, mode, t_e, cap = meters
    driven = src[S.OMEGA_REAR] if p[P.DRIVEN_REAR] > 0.5 else src[S.OMEGA_FRONT]
    shown = CLUTCH_OPEN if gear == 0 or cap <= 0.0 else mode
    powertrain = (driven, src[S.ENGINE_SPEED], t_e, brake_force, gear, shown)
    alphas = (math.atan(tans[0]), math.atan(tans[1]))
    # phi1 = 0: the aligning torque is PAC2002's, written over the trail model's below
    write_outputs(p, src, y, t, kinematics, road_out, powertrain, forces + (0.0,), alphas)
    abs1, abs2, tcs, _ = aids
    active = (abs1 < 1.0 or abs2 < 1.0, tcs < 1.0 or src[S.TCS_BRAKE] > 0.0)
    write_wheel_outputs(p, src, y, mz1, forces[2], keffs, active)


@jit_inline
def write_wheel_outputs(p, src, y, mz1, fy1, keffs, aids):
    """The wheel variant's own columns: PAC2002 aligning torque, wheel speeds, slips, aids."""
    y[Y.FRONT_ALIGNING_TORQUE_NM] = mz1
    y[Y.STEERING_TORQUE_NM] = tyre.steering_wheel_torque(mz1, p[P.MECH_TRAIL], fy1, p[P.STEER_RATIO])
    y[Y.WHEEL_SPEED_FRONT_RPM] = src[S.OMEGA_FRONT]
    y[Y.WHEEL_SPEED_REAR_RPM] = src[S.OMEGA_REAR]
    y[Y.SLIP_RATIO_FRONT] = keffs[0]
    y[Y.SLIP_RATIO_REAR] = keffs[1]
    y[Y.ABS_ACTIVE] = 1.0 if aids[0] else 0.0
    y[Y.TCS_ACTIVE] = 1.0 if aids[1] else 0.0


@jit_inline
def commit(src, xn, steps, dt, velocities, powertrain, flags, filters):
    """Write the next state into ``xn`` (which may be the array ``src`` is): positions by
    semi-implicit Euler with the new velocities, heading at the midpoint (docs/reference/equations.md#position).

    velocities = (vx, vy, r); powertrain = (w_e, engine_mode, crank_time, gear, clutch mode,
    shift timer); flags = (stuck, a_x, key, reset)."""
    vx_new, vy_new, r_new = velocities
    w_e_new, engine_mode, crank_time, gear, mode, shift_timer = powertrain
    stuck_new, ax, key, reset = flags
    heading = src[S.HEADING]
    heading_mid = heading + 0.5 * dt * r_new
    xdot, ydot = position.global_rates(vx_new, vy_new, heading_mid)
    x_new = src[S.X] + dt * xdot
    y_new = src[S.Y] + dt * ydot
    distance = src[S.DISTANCE] + dt * position.path_speed(vx_new, vy_new)
    road_init = src[S.ROAD_INIT] if src[S.ROAD_INIT] >= 0.5 else 1.0
    xn[S.STEP_COUNT] = steps + 1.0
    xn[S.X] = x_new
    xn[S.Y] = y_new
    xn[S.HEADING] = heading + dt * r_new
    xn[S.DISTANCE] = distance
    xn[S.VX] = vx_new
    xn[S.VY] = vy_new
    xn[S.YAW_RATE] = r_new
    xn[S.ENGINE_SPEED] = w_e_new
    xn[S.ENGINE_MODE] = engine_mode
    xn[S.CRANK_TIME] = crank_time
    xn[S.GEAR] = gear
    xn[S.CLUTCH_MODE] = mode
    xn[S.STUCK] = 1.0 if stuck_new else 0.0
    xn[S.AX_PREV] = ax
    xn[S.KEY_PREV] = 1.0 if key else 0.0
    xn[S.RESET_PREV] = 1.0 if reset else 0.0
    xn[S.SHIFT_TIMER] = max(shift_timer - dt, 0.0)
    xn[S.ROAD_INIT] = road_init
    for i in range(S.OMEGA_FRONT, S.TCS_BRAKE + 1):
        xn[i] = src[i]
    zf, dzf, pf, dpf, rf, drf = filters
    xn[S.ZCG_F] = zf
    xn[S.DZCG_F] = dzf
    xn[S.PITCH_F] = pf
    xn[S.DPITCH_F] = dpf
    xn[S.ROLL_F] = rf
    xn[S.DROLL_F] = drf


@jit_inline
def commit_wheels(xn, front, rear, aids):
    """Wheel, slip and driver-aid states into the next state."""
    om1, ka1, ke1, fx1 = front
    om2, ka2, ke2, fx2 = rear
    xn[S.OMEGA_FRONT] = om1
    xn[S.KAPPA_FRONT] = ka1
    xn[S.KEFF_FRONT] = ke1
    xn[S.FX_FRONT] = fx1
    xn[S.OMEGA_REAR] = om2
    xn[S.KAPPA_REAR] = ka2
    xn[S.KEFF_REAR] = ke2
    xn[S.FX_REAR] = fx2
    xn[S.ABS_FRONT] = aids[0]
    xn[S.ABS_REAR] = aids[1]
    xn[S.TCS] = aids[2]
    xn[S.TCS_BRAKE] = aids[3]
