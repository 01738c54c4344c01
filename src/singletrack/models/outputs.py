"""The outputs row and the next state (both models): :func:`write_outputs` writes the
columns both models share, :func:`write_wheel_row` the wheel model's own on top;
:func:`commit` integrates the positions (semi-implicit Euler, heading at the midpoint) and
writes the next state, :func:`commit_wheels` the wheel, slip and driver-aid states.

docs/reference/inputs-outputs.md#outputs; docs/reference/equations.md#position. Outputs in
SI units (the edge converts), state as :class:`signals.S`.
"""

import math

from .._jit import jit_phase
from ..params import P
from ..physics import lateral, position, shifts, tyre
from ..records import (
    Accelerations,
    Aids,
    Axles,
    BodyStep,
    EngineState,
    Kinematics,
    Meters,
    PerAxle,
    RoadFilters,
    RoadPose,
    SlipAngles,
    StepFlags,
    TyreForces,
    WheelMeters,
    WheelSlip,
)
from ..signals import CLUTCH_OPEN, S, U, Y


@jit_phase
def write_outputs(p, src, y, t, kin: Kinematics, acc: Accelerations, pose: RoadPose, meters: Meters, forces, alphas):
    """The outputs row (docs/reference/inputs-outputs.md#outputs) from the state the step
    starts from (``kin``: its velocities and the road wheel angle) and this step's results;
    ``forces`` a :class:`records.TyreForces`, ``alphas`` the slip angles (front, rear)."""
    vx = kin.vx_mps
    y[Y.TIME_S] = t
    y[Y.STEER_DEG] = kin.delta_rad
    y[Y.VX_MPS] = vx
    y[Y.VY_MPS] = kin.vy_mps
    y[Y.VZ_MPS] = pose.vz_mps
    y[Y.AX_MPS2] = acc.ax_mps2
    y[Y.AY_MPS2] = acc.vy_dot_mps2 + vx * kin.yaw_rate_radps
    y[Y.AZ_MPS2] = pose.az_mps2
    y[Y.ROLL_RATE_DPS] = pose.roll_rate_radps
    y[Y.PITCH_RATE_DPS] = pose.pitch_rate_radps
    y[Y.YAW_RATE_DPS] = kin.yaw_rate_radps
    y[Y.ROLL_ACC_DPS2] = pose.roll_acc_radps2
    y[Y.PITCH_ACC_DPS2] = pose.pitch_acc_radps2
    y[Y.YAW_ACC_DPS2] = acc.r_dot_radps2
    y[Y.WHEEL_SPEED_RPM] = meters.wheel_speed_radps
    y[Y.ENGINE_SPEED_RPM] = meters.engine_speed_radps
    y[Y.ENGINE_TORQUE_NM] = meters.engine_torque_nm
    y[Y.BRAKE_FORCE_N] = meters.brake_force_n
    y[Y.DISTANCE_M] = src[S.DISTANCE]
    y[Y.X_M] = src[S.X]
    y[Y.Y_M] = src[S.Y]
    y[Y.HEADING_DEG] = src[S.HEADING]
    y[Y.GEAR] = meters.gear
    y[Y.CLUTCH_STATE] = meters.clutch_mode
    y[Y.BETA_DEG] = math.atan2(kin.vy_mps, abs(vx))
    y[Y.PITCH_DEG] = pose.pitch_rad
    y[Y.ROLL_DEG] = pose.roll_rad
    y[Y.Z_M] = pose.z_cg_m
    write_force_outputs(p, y, vx, meters, forces, alphas)


@jit_phase
def write_force_outputs(p, y, vx, meters: Meters, forces: TyreForces, alphas):
    """The force, slip and wheel-speed columns of the outputs row; the aligning torque is the
    trail's, constant (the wheel model writes PAC2002's over it)."""
    fy1 = forces.fy_front_n
    mz1 = tyre.self_aligning_torque(p[P.TRAIL], fy1)
    y[Y.YAW_MOMENT_NM] = lateral.yaw_moment(p[P.CG_A], p[P.CG_B], forces.fy_front_body_n, forces.fy_rear_n)
    y[Y.FRONT_ALIGNING_TORQUE_NM] = mz1
    y[Y.ALPHA_FRONT_DEG] = alphas.front
    y[Y.ALPHA_REAR_DEG] = alphas.rear
    y[Y.FX_FRONT_N] = forces.fx_front_n
    y[Y.FX_REAR_N] = forces.fx_rear_n
    y[Y.FY_FRONT_N] = fy1
    y[Y.FY_REAR_N] = forces.fy_rear_n
    y[Y.FZ_FRONT_N] = forces.fz_front_n
    y[Y.FZ_REAR_N] = forces.fz_rear_n
    y[Y.STEERING_TORQUE_NM] = tyre.steering_wheel_torque(mz1, p[P.MECH_TRAIL], fy1, p[P.STEER_RATIO])
    rolling = vx / p[P.WHEEL_RADIUS]
    wheel = meters.wheel_speed_radps
    y[Y.WHEEL_SPEED_FRONT_RPM] = rolling if p[P.DRIVEN_REAR] > 0.5 else wheel
    y[Y.WHEEL_SPEED_REAR_RPM] = wheel if p[P.DRIVEN_REAR] > 0.5 else rolling
    y[Y.SLIP_RATIO_FRONT] = 0.0
    y[Y.SLIP_RATIO_REAR] = 0.0
    y[Y.ABS_ACTIVE] = 0.0
    y[Y.TCS_ACTIVE] = 0.0


@jit_phase
def write_wheel_row(
    p, src, y, t, kin, acc, pose, meters: WheelMeters, forces, angles: SlipAngles, mz1, keffs, aids: Aids
):
    """The default variant's outputs row: the columns both variants share
    (:func:`write_outputs`), then the wheels' own (:func:`write_wheel_outputs`): the front
    M_z, the measured slips ``keffs`` (front, rear), the driver aids after the step."""
    driven = src[S.OMEGA_REAR] if p[P.DRIVEN_REAR] > 0.5 else src[S.OMEGA_FRONT]
    shown = CLUTCH_OPEN if meters.gear == 0 or meters.clutch_capacity_nm <= 0.0 else meters.clutch_mode
    powertrain = Meters(
        wheel_speed_radps=driven,
        engine_speed_radps=src[S.ENGINE_SPEED],
        engine_torque_nm=meters.engine_torque_nm,
        brake_force_n=meters.brake_force_n,
        gear=meters.gear,
        clutch_mode=shown,
    )
    alphas = PerAxle(front=math.atan(angles.tan_alpha_front), rear=math.atan(angles.tan_alpha_rear))
    # phi1 = 0: the aligning torque is PAC2002's, written over the trail model's below
    write_outputs(p, src, y, t, kin, acc, pose, powertrain, forces, alphas)
    abs_active = aids.abs_front < 1.0 or aids.abs_rear < 1.0
    tcs_active = aids.tcs < 1.0 or src[S.TCS_BRAKE] > 0.0
    write_wheel_outputs(p, src, y, mz1, forces.fy_front_n, keffs, abs_active, tcs_active)


@jit_phase
def write_wheel_outputs(p, src, y, mz1, fy1, keffs, abs_active, tcs_active):
    """The wheel variant's own columns: PAC2002 aligning torque, wheel speeds, slips, aids."""
    y[Y.FRONT_ALIGNING_TORQUE_NM] = mz1
    y[Y.STEERING_TORQUE_NM] = tyre.steering_wheel_torque(mz1, p[P.MECH_TRAIL], fy1, p[P.STEER_RATIO])
    y[Y.WHEEL_SPEED_FRONT_RPM] = src[S.OMEGA_FRONT]
    y[Y.WHEEL_SPEED_REAR_RPM] = src[S.OMEGA_REAR]
    y[Y.SLIP_RATIO_FRONT] = keffs.front
    y[Y.SLIP_RATIO_REAR] = keffs.rear
    y[Y.ABS_ACTIVE] = 1.0 if abs_active else 0.0
    y[Y.TCS_ACTIVE] = 1.0 if tcs_active else 0.0


@jit_phase
def commit(src, xn, steps, dt, velocities, engine_state: EngineState, flags: StepFlags, filters: RoadFilters):
    """Write the next state into ``xn`` (which may be the array ``src`` is): positions by
    semi-implicit Euler with the new velocities = (vx, vy, r), heading at the midpoint
    (docs/reference/equations.md#position)."""
    vx_new, vy_new, r_new = velocities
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
    xn[S.ENGINE_SPEED] = engine_state.engine_speed_radps
    xn[S.ENGINE_MODE] = engine_state.engine_mode
    xn[S.CRANK_TIME] = engine_state.crank_time_s
    xn[S.GEAR] = engine_state.gear
    xn[S.CLUTCH_MODE] = engine_state.clutch_mode
    xn[S.STUCK] = 1.0 if flags.stuck else 0.0
    xn[S.AX_PREV] = flags.ax_mps2
    xn[S.KEY_PREV] = 1.0 if flags.key else 0.0
    xn[S.RESET_PREV] = 1.0 if flags.reset else 0.0
    xn[S.SHIFT_TIMER] = max(engine_state.shift_timer_s - dt, 0.0)
    xn[S.ROAD_INIT] = road_init
    for i in range(S.OMEGA_FRONT, S.TCS_BRAKE + 1):
        xn[i] = src[i]
    xn[S.ZCG_F] = filters.z_m
    xn[S.DZCG_F] = filters.dz_mps
    xn[S.PITCH_F] = filters.pitch_rad
    xn[S.DPITCH_F] = filters.dpitch_radps
    xn[S.ROLL_F] = filters.roll_rad
    xn[S.DROLL_F] = filters.droll_radps


@jit_phase
def commit_wheels(xn, front: WheelSlip, rear: WheelSlip, aids: Aids):
    """Wheel, slip and driver-aid states into the next state."""
    xn[S.OMEGA_FRONT] = front.omega_radps
    xn[S.KAPPA_FRONT] = front.kappa
    xn[S.KEFF_FRONT] = front.kappa_eff
    xn[S.FX_FRONT] = front.fx_n
    xn[S.OMEGA_REAR] = rear.omega_radps
    xn[S.KAPPA_REAR] = rear.kappa
    xn[S.KEFF_REAR] = rear.kappa_eff
    xn[S.FX_REAR] = rear.fx_n
    xn[S.ABS_FRONT] = aids.abs_front
    xn[S.ABS_REAR] = aids.abs_rear
    xn[S.TCS] = aids.tcs
    xn[S.TCS_BRAKE] = aids.tcs_brake


@jit_phase
def commit_wheel_states(xn, src, u, body: BodyStep, axles: Axles, side_end, upshift, aids: Aids, dt):
    """The wheel model's own next state: wheels, slips, the force each tyre keeps, driver
    aids, the side forces (the load transfer's and the transient ones after the step), the
    secant relaxation lengths, the upshift under way and the pedal's motion."""
    spin = body.spin
    front = WheelSlip(spin.omega_front_radps, spin.kappa_front, spin.kappa_eff_front, body.fx_kept_front_n)
    rear = WheelSlip(spin.omega_rear_radps, spin.kappa_rear, spin.kappa_eff_rear, body.fx_kept_rear_n)
    commit_wheels(xn, front, rear, aids)
    xn[S.FY_PREV] = body.forces.fy_front_body_n + body.forces.fy_rear_n
    xn[S.FY_FRONT] = side_end.front
    xn[S.FY_REAR] = side_end.rear
    xn[S.SIGMA_KAPPA_FRONT] = axles.sigma_kappa_front_m
    xn[S.SIGMA_KAPPA_REAR] = axles.sigma_kappa_rear_m
    xn[S.UPSHIFT] = 1.0 if upshift else 0.0
    xn[S.PEDAL_PEAK], xn[S.PEDAL_STILL_TIME] = shifts.pedal_motion(
        u[U.THROTTLE_PEDAL], src[S.PEDAL_PEAK], src[S.PEDAL_STILL_TIME], dt
    )
