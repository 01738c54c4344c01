"""The default variant's step: wheel spin states, transient slip, PAC2002 tyres, driver
aids (docs/model.md, docs/tyres.md). A sequence of phases as the report's block diagram:
events -> road and loads -> engine and clutch -> brakes -> wheels and tyres -> engine mode
-> body motion and the rest hold -> driver aids -> outputs -> next state.
"""

import math

from .._jit import jit_inline
from ..params import P
from ..physics import lateral, shifts
from ..signals import CLUTCH_LOCKED, ENGINE_OFF, S, U
from .aids import driver_aids, sensed_slips
from .axles import lateral_relaxation_phase, wheel_axles_phase, wheel_slip_angles
from .body import wheel_body_phase
from .brakes import friction_torques
from .events import boundary_phase
from .outputs import commit, commit_wheels, write_wheel_row
from .powertrain import engine_mode_phase, restart_phase, upshift_running, wheel_engine_phase
from .road import lateral_transfers, road_friction_phase


@jit_inline
def evaluate_wheels(p, tab, c, x0, x, u, dt, y, advance):
    """The default variant's step: wheel spin, transient slip, PAC2002 tyres, driver aids
    (``c``: ``tab`` flat, see :func:`vehicle_step_flat`)."""
    src, reset, gearbox_in, timers, road_in, kin0, loads = boundary_phase(p, x0, x, u, dt)
    gear, mode, engine_mode, _, _ = gearbox_in
    crank_time, shift_timer = timers
    grade, bank, road_out, filters = road_in
    (vx, vy, yaw_rate, delta), (fz1, fz2, drag) = kin0, loads
    upshift = upshift_running(p, src, gearbox_in, shift_timer)
    engine_in, gov_at_limit, mode, gear_step, shift_ends, t_shown = wheel_engine_phase(
        p, tab, src, u, gearbox_in, upshift, shift_timer, dt
    )
    t_fric1, t_fric2, brake_force = friction_torques(p, u, src, fz1, fz2, vx)
    (tan1, tan2), (vfx, vrx), v_effs = wheel_slip_angles(p, vx, vy, yaw_rate, delta, dt)
    mus = road_friction_phase(p, u)
    dfz1, dfz2 = lateral_transfers(p, src[S.FY_PREV])
    axle1 = (0, (fz1, dfz1), vfx, tan1, t_fric1, mus[0])
    axle2 = (1, (fz2, dfz2), vrx, tan2, t_fric2, mus[1])
    front, rear, mz1, w_e_new, mode, sigma_k = wheel_axles_phase(
        p, c, src, gear_step, mode, engine_in, axle1, axle2, dt
    )
    (fy1, fy2), fy_end = lateral_relaxation_phase(
        p, c, src, (front[4], rear[4]), (front[3], rear[3]), (tan1, tan2), v_effs, (axle1[1], axle2[1]), mus, dt
    )
    front = (front[0], front[1], front[2], front[3], fy1)
    rear = (rear[0], rear[1], rear[2], rear[3], fy2)
    if upshift and gear_step == gear and mode == CLUTCH_LOCKED:
        shift_ends = True
    if shift_ends:
        upshift = False
        shift_timer = 0.0
    turned = gear != 0 and engine_in[1] > p[P.BREAKAWAY]
    engine_mode, crank_time, w_e_new = engine_mode_phase(
        p, engine_mode, crank_time, src[S.ENGINE_SPEED], w_e_new, gov_at_limit, mode, dt, turned
    )
    engine_mode = restart_phase(p, engine_mode, w_e_new, src[S.ENGINE_SPEED], u[U.CONTACT_KEY] > 0.5)

    speed = math.sqrt(vx * vx + vy * vy)
    kin = (vx, vy, yaw_rate, delta, lateral.blend_weight(speed, p[P.KIN_BELOW], p[P.DYN_ABOVE]))
    drivetrain = (gear, mode, engine_in[1], engine_mode == ENGINE_OFF)
    motion, forces, spin, fx_state = wheel_body_phase(
        p, src, drivetrain, kin, (fz1, fz2, grade, drag, bank, mus), front, rear, w_e_new, (t_fric1, t_fric2), dt
    )
    vx_new, vy_new, r_new, ax, vy_dot, r_dot = motion
    om1, ka1, ke1, om2, ka2, ke2, w_e_new = spin
    measured, before = sensed_slips(p, src, om1, om2, vfx, vrx)
    closed = gear != 0 and mode == CLUTCH_LOCKED
    aids = driver_aids(p, u, src, measured, before, closed, speed, dt)

    kinematics = (delta, vx, vy, yaw_rate, ax, vy_dot, r_dot)
    meters = (brake_force, gear, mode, t_shown, engine_in[1])
    write_wheel_row(
        p, src, y, x[S.STEP_COUNT] * dt, kinematics, road_out, meters, forces, (tan1, tan2), mz1, (ke1, ke2), aids
    )
    if not advance:
        return
    powertrain = (w_e_new, engine_mode, crank_time, gear, mode, shift_timer)
    flags = (False, ax, u[U.CONTACT_KEY] > 0.5, reset)
    commit(src, x, x[S.STEP_COUNT], dt, (vx_new, vy_new, r_new), powertrain, flags, filters)
    commit_wheels(x, (om1, ka1, ke1, fx_state[0]), (om2, ka2, ke2, fx_state[1]), aids)
    x[S.FY_PREV] = forces[3] + forces[4]
    x[S.FY_FRONT], x[S.FY_REAR] = fy_end
    x[S.SIGMA_KAPPA_FRONT], x[S.SIGMA_KAPPA_REAR] = sigma_k
    x[S.UPSHIFT] = 1.0 if upshift else 0.0
    x[S.PEDAL_PEAK], x[S.PEDAL_STILL_TIME] = shifts.pedal_motion(
        u[U.THROTTLE_PEDAL], src[S.PEDAL_PEAK], src[S.PEDAL_STILL_TIME], dt
    )
