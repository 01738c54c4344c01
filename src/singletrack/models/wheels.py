"""The default variant's step: wheel spin states, transient slip, PAC2002 tyres, driver
aids (docs/model.md, docs/tyres.md). A sequence of phases as the report's block diagram:
events -> road and loads -> engine and clutch -> brakes -> wheels and tyres -> engine mode
-> body motion and the rest hold -> driver aids -> outputs -> next state.
"""

import math

from .._jit import jit_phase
from ..params import P
from ..records import Accelerations, Drivetrain, EngineState, PerAxle, StepFlags, WheelMeters
from ..signals import CLUTCH_LOCKED, ENGINE_OFF, S, U
from .aids import driver_aids, sensed_slips
from .axles import axles_at_start, lateral_relaxation_phase, wheel_axles_phase, wheel_slip_angles
from .body import wheel_body_phase
from .brakes import friction_torques
from .events import boundary_phase
from .outputs import commit, commit_wheel_states, write_wheel_row
from .powertrain import engine_mode_phase, restart_phase, shift_after_step, upshift_running, wheel_engine_phase
from .road import road_friction_phase


@jit_phase
def evaluate_wheels(p, tab, c, x0, x, u, dt, y, advance):
    """The default variant's step: wheel spin, transient slip, PAC2002 tyres, driver aids
    (``c``: ``tab`` as one row, a view the kernel makes once, where the PAC2002 coefficients are
    read at offsets)."""
    b = boundary_phase(p, x0, x, u, dt, False)
    src = b.src
    kin = b.kin
    gear = b.gearbox.gear
    upshift = upshift_running(p, src, b.gearbox, b.shift_timer_s)
    pt = wheel_engine_phase(p, tab, src, u, b.gearbox, upshift, b.shift_timer_s, dt)
    frictions = friction_torques(p, u, src, b.loads.fz_front_n, b.loads.fz_rear_n, kin.vx_mps)
    angles = wheel_slip_angles(p, kin, dt)
    mus = road_friction_phase(p, u)
    axle1, axle2 = axles_at_start(p, src, b.loads, angles, frictions, mus)
    axles = wheel_axles_phase(p, c, src, pt.gear_joined, pt.clutch_mode, pt.link, axle1, axle2, dt)
    side, side_end = lateral_relaxation_phase(p, c, src, axles, angles, axle1, axle2, dt)
    mode = axles.clutch_mode
    upshift, shift_timer = shift_after_step(b.gearbox, upshift, pt, mode, b.shift_timer_s)
    cap = pt.link.clutch_capacity_nm
    w_e0 = src[S.ENGINE_SPEED]
    engine_mode, crank_time, w_e_new = engine_mode_phase(
        p,
        b.gearbox.engine_mode,
        b.crank_time_s,
        w_e0,
        axles.engine_speed_radps,
        pt.governor_at_limit,
        mode,
        dt,
        False,
        gear != 0 and cap > p[P.BREAKAWAY],
    )
    engine_mode = restart_phase(p, engine_mode, w_e_new, w_e0, u[U.CONTACT_KEY] > 0.5)

    drivetrain = Drivetrain(gear=gear, clutch_mode=mode, clutch_capacity_nm=cap, engine_off=engine_mode == ENGINE_OFF)
    body = wheel_body_phase(p, src, drivetrain, kin, b, mus, axles, side, w_e_new, frictions, dt)
    spin = body.spin
    measured, before = sensed_slips(
        p, src, spin.omega_front_radps, spin.omega_rear_radps, angles.v_cx_front_mps, angles.v_cx_rear_mps
    )
    speed = math.sqrt(kin.vx_mps * kin.vx_mps + kin.vy_mps * kin.vy_mps)
    aids = driver_aids(p, u, src, measured, before, gear != 0 and mode == CLUTCH_LOCKED, speed, dt)

    m = body.motion
    acc = Accelerations(ax_mps2=m.ax_mps2, vy_dot_mps2=m.vy_dot_mps2, r_dot_radps2=m.r_dot_radps2)
    meters = WheelMeters(frictions.brake_force_n, gear, mode, pt.torque_shown_nm, cap)
    keffs = PerAxle(front=spin.kappa_eff_front, rear=spin.kappa_eff_rear)
    t = x[S.STEP_COUNT] * dt
    write_wheel_row(p, src, y, t, kin, acc, b.road.pose, meters, body.forces, angles, axles.front.mz_nm, keffs, aids)
    if not advance:
        return
    engine_state = EngineState(spin.engine_speed_radps, engine_mode, crank_time, gear, mode, shift_timer)
    flags = StepFlags(stuck=False, ax_mps2=m.ax_mps2, key=u[U.CONTACT_KEY] > 0.5, reset=b.reset)
    commit(src, x, x[S.STEP_COUNT], dt, (m.vx_mps, m.vy_mps, m.yaw_rate_radps), engine_state, flags, b.road.filters)
    commit_wheel_states(x, src, u, body, axles, side_end, upshift, aids, dt)
