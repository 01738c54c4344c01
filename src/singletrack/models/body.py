"""Body motion (both models): lateral and yaw motion with the low-speed blend into the
kinematic single track, the wheel model's new (u, v) under the tyres' forces, and the
exact rest hold that stops a car and keeps it standing on its friction.

docs/reference/equations.md#equations-of-motion, #zero-speed, #longitudinal-motion;
docs/model.md "Rest"; docs/tyres.md. SI units: m/s, rad/s, N.
"""

import math

from .._jit import jit_phase
from ..params import P, gear_ratio
from ..physics import driveline, lateral, resistance, tyre
from ..records import (
    BodyMotion,
    BodyStep,
    Boundary,
    Drivetrain,
    Kinematics,
    LateralMotion,
    PerAxle,
    RestHold,
    TyreForces,
    WheelSpin,
)
from ..signals import CLUTCH_LOCKED, S

#: A car held at rest whose v [m/s] and r [rad/s] are below this is set exactly at rest.
REST_SNAP = 1e-4

#: Wheels turning slower than this at the rim [m/s] count as standing for the rest hold.
REST_ROLL = 1e-3


@jit_phase
def sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@jit_phase
def kinematic_blend(p, vx, yaw_rate, delta, rates, fx1, fx2, limits, gravity_lat, w_blend, dt):
    """Low-speed blend into the kinematic single track (docs/reference/equations.md#zero-speed), friction-limited:
    (vy_dot, r_dot)."""
    vy_dot, r_dot, vy = rates
    mass = p[P.MASS]
    j_z = p[P.YAW_INERTIA]
    a = p[P.CG_A]
    b = p[P.CG_B]
    tau_kin = max(2.0 * dt, 0.02)
    vy_kin, r_kin = lateral.kinematic_targets(vx, delta, p[P.WHEELBASE], b)
    dyn_v = w_blend * vy_dot
    dyn_r = w_blend * r_dot
    kin_v = (1.0 - w_blend) * lateral.relax_rate(vy_kin, vy, tau_kin)
    kin_r = (1.0 - w_blend) * lateral.relax_rate(r_kin, yaw_rate, tau_kin)
    # the kinematic pull may ask no more of an axle than its friction mu F_z
    f1_0, f2_0 = lateral.axle_forces_from_rates(mass, j_z, a, b, vx, yaw_rate, dyn_v, dyn_r, gravity_lat)
    f1_1, f2_1 = lateral.axle_forces_from_rates(
        mass, j_z, a, b, vx, yaw_rate, dyn_v + kin_v, dyn_r + kin_r, gravity_lat
    )
    # front in its wheel frame: |F_y1| = |F_front,y - F_x1 sin d| / cos d within the ellipse
    off1 = fx1 * math.sin(delta)
    lim1 = tyre.ellipse_lateral_capacity(limits.front, fx1) * math.cos(delta)
    share_kin = min(
        lateral.friction_limited_share(f1_0 - off1, f1_1 - off1, lim1),
        lateral.friction_limited_share(f2_0, f2_1, tyre.ellipse_lateral_capacity(limits.rear, fx2)),
    )
    return dyn_v + share_kin * kin_v, dyn_r + share_kin * kin_r


@jit_phase
def lateral_motion(
    p, kin: Kinematics, fx1, fx2, fy1, fy2, limits, bank, w_blend, stuck_new, dt, report
) -> LateralMotion:
    """Lateral and yaw motion from the step's start ``kin`` under the axle forces
    (docs/reference/equations.md#equations-of-motion, #zero-speed), blended into the kinematic
    single track below its speed range (``w_blend`` < 1), and the lateral forces it implies;
    limits = (mu1 F_z1, mu2 F_z2); ``report``: the report's model, without the bank's gravity term."""
    vx = kin.vx_mps
    vy = kin.vy_mps
    yaw_rate = kin.yaw_rate_radps
    delta = kin.delta_rad
    mass = p[P.MASS]
    j_z = p[P.YAW_INERTIA]
    a = p[P.CG_A]
    b = p[P.CG_B]
    fxb1, fyb1 = lateral.front_force_body(fx1, fy1, delta)
    gravity_lat = mass * p[P.GRAVITY] * math.sin(bank) if not report else 0.0
    vy_dot, r_dot = lateral.lateral_rates(mass, j_z, a, b, vx, yaw_rate, fyb1, fy2, gravity_lat)
    if w_blend < 1.0:
        vy_dot, r_dot = kinematic_blend(
            p, vx, yaw_rate, delta, (vy_dot, r_dot, vy), fx1, fx2, limits, gravity_lat, w_blend, dt
        )
        # Outputs: the lateral forces the blended motion implies (w = 1 gives the tyre forces
        # back), not the tyre model's forces at slip angles that the kinematic part ignores.
        fyb1, fy2 = lateral.axle_forces_from_rates(mass, j_z, a, b, vx, yaw_rate, vy_dot, r_dot, gravity_lat)
        fy1 = (fyb1 - fx1 * math.sin(delta)) / math.cos(delta)
        fxb1, fyb1 = lateral.front_force_body(fx1, fy1, delta)
    vy_new = vy + dt * vy_dot
    r_new = yaw_rate + dt * r_dot
    if stuck_new and w_blend == 0.0 and abs(vy_new) < REST_SNAP and abs(r_new) < REST_SNAP:
        # Held at rest in the kinematic range the targets are exactly 0, so once the pull
        # has brought v and r close, the body is at rest, not relaxing towards it forever.
        vy_new = 0.0
        r_new = 0.0
    return LateralMotion(
        vy_dot_mps2=vy_dot,
        r_dot_radps2=r_dot,
        vy_mps=vy_new,
        yaw_rate_radps=r_new,
        fy_front_n=fy1,
        fy_front_body_n=fyb1,
        fy_rear_n=fy2,
    )


@jit_phase
def body_velocities(p, vx, vy, yaw_rate, delta, fx1, fy1, fx2, rates, resist, w_blend, dt):
    """New (u, v) and a_x: the forces' increments plus the exact rotation of (u, v) by the
    yaw increment, so the Coriolis terms neither add nor remove energy (docs/tyres.md).
    rates = (v' with its Coriolis part, r_new); resist = (grade, drag)."""
    vy_dot, r_new = rates
    grade, drag = resist
    mass = p[P.MASS]
    f_x = (
        fx1 * math.cos(delta)
        - fy1 * math.sin(delta)
        + fx2
        - resistance.grade_force(mass, p[P.GRAVITY], grade)
        - sign(vx) * drag
    )
    ax = f_x / mass
    theta = w_blend * r_new * dt
    ct = math.cos(theta)
    st = math.sin(theta)
    u_rot = vx * ct + vy * st
    v_rot = -vx * st + vy * ct
    return u_rot + dt * ax, v_rot + dt * (vy_dot + w_blend * vx * yaw_rate), ax


@jit_phase
def holding_forces(p, gear, cap, engine_off, t_fric1, t_fric2):
    """Force [N] each axle's friction torques can hold at the patch: brakes and rolling
    resistance, and on the driven axle a standing engine's breakaway through the clutch."""
    r = p[P.WHEEL_RADIUS]
    extra = 0.0
    if engine_off and gear != 0 and cap > 0.0:
        extra = min(cap, p[P.BREAKAWAY]) * abs(gear_ratio(p, gear) * p[P.FINAL_DRIVE])
    if p[P.DRIVEN_REAR] > 0.5:
        return PerAxle(front=t_fric1 / r, rear=(t_fric2 + extra) / r)
    return PerAxle(front=(t_fric1 + extra) / r, rear=t_fric2 / r)


@jit_phase
def wheel_spins(p, src, gear, cap, om1, om2, stalled):
    """(omega at the step's start, omega after it, inertia the friction must stop) of each
    axle, for the rest hold. A driven axle joined to a running engine (in gear, the clutch
    passing torque) counts only when its friction has held it (inertia -1: never stopped
    by the hold itself), since the drive torque is on it too; joined to an engine that is
    off through a locked clutch (``stalled``), the engine's inertia turns with it."""
    j1 = p[P.J_FRONT]
    j2 = p[P.J_REAR]
    if gear != 0 and cap > 0.0:
        j_e = driveline.reflected_engine_inertia(p[P.ENGINE_INERTIA], gear_ratio(p, gear) * p[P.FINAL_DRIVE])
        if p[P.DRIVEN_REAR] > 0.5:
            j2 = j2 + j_e if stalled else -1.0
        else:
            j1 = j1 + j_e if stalled else -1.0
    return (src[S.OMEGA_FRONT], om1, j1), (src[S.OMEGA_REAR], om2, j2)


@jit_phase
def stopped_hold(hold, omega0, omega1, inertia, r, dt, direction):
    """(least, most) force [N] the held tyre of an axle may push the body with, in
    ``direction`` (+-1, the way the hold must push), once its wheel stands. A wheel held by
    its friction: 0 ... all the hold. One the hold must stop in this step: from the wheel's
    J (0 - omega0) / dt = T_fr - F_x r with |T_fr| <= hold r, F_x lies within
    J omega0 / (dt r) +- hold, so a wheel turning the way the tyre pushes is partly stopped
    by that push (it may hold more, and must push at least its momentum less the friction),
    one turning against it takes friction off the hold. (-1, -1) when the hold may not stop
    it (negative inertia: a driven wheel under a running engine's torque)."""
    if omega1 == 0.0:
        return 0.0, hold
    if inertia < 0.0:
        return -1.0, -1.0
    push = direction * inertia * omega0 / (dt * r)
    return max(push - hold, 0.0), push + hold


@jit_phase
def rest_hold(p, vx, vx_new, delta, fxs, fys, limits, spins, ax, holds, dt) -> RestHold:
    """Exact rest (docs/reference/equations.md#longitudinal-motion, docs/model.md "Rest"):
    when u reaches or crosses 0 and every wheel is held by its friction torque, or that
    torque and the tyre's push can stop it within the step, the body stops there and the
    held tyres carry, as static friction, what holds it: each axle the least its wheel's
    stopping asks, the rest in proportion to what more each axle can hold (``holds`` [N] at
    the patch, with what stopping the wheel gives or takes, within mu F_z); refused when
    that is not enough. The tyres' stored deflection does not spring the car backwards.

    fys = (front lateral force, its body-frame lateral part) the lateral motion used; the
    hold is along the body's x, so the front's wheel-frame forces are that body force turned
    back by delta. spins = (omega0, omega1, J) per axle; limits = (mu1 F_z1, mu2 F_z2)."""
    fx1, fx2 = fxs
    fy1, fyb1 = fys
    (om01, om1, j1), (om02, om2, j2) = spins
    r = p[P.WHEEL_RADIUS]
    cos_d = math.cos(delta)
    sin_d = math.sin(delta)
    fxb1 = fx1 * cos_d - fy1 * sin_d
    unheld = RestHold(False, fx1, fy1, fx2, fx1, fx2, 1.0)
    # a damped approach reaches 0 only asymptotically: a car creeping slower than REST_SNAP
    # counts as reaching it (the wheel checks below still decide whether it is held)
    creeping = abs(vx) < REST_SNAP and abs(vx_new) < REST_SNAP
    if vx * vx_new > 0.0 and not creeping:
        return unheld
    f_other = p[P.MASS] * ax - fxb1 - fx2
    direction = -1.0 if f_other > 0.0 else 1.0
    # what each axle's tyre may push with once its wheel is stopped in this step
    lo1, hi1 = stopped_hold(holds.front, om01, om1, j1, r, dt, direction)
    lo2, hi2 = stopped_hold(holds.rear, om02, om2, j2, r, dt, direction)
    if hi1 < 0.0 and abs(om1 * r) > REST_ROLL or hi2 < 0.0 and abs(om2 * r) > REST_ROLL:
        return unheld
    hi1 = min(max(hi1, 0.0), limits.front) * cos_d
    hi2 = min(max(hi2, 0.0), limits.rear)
    lo1 = min(lo1 * cos_d, hi1)
    lo2 = min(lo2, hi2)
    need = abs(f_other)
    spare = hi1 - lo1 + hi2 - lo2
    if hi1 + hi2 <= 0.0 or need > hi1 + hi2 or need < lo1 + lo2:
        return unheld
    share = (need - lo1 - lo2) / spare if spare > 0.0 else 0.0
    fxb1 = direction * (lo1 + share * (hi1 - lo1))
    fxh2 = direction * (lo2 + share * (hi2 - lo2))
    # The body stops within the step, u' = -u / dt: a share of the step (lam = u' / the
    # a_x the tyres gave) under the step's own tyre forces, the rest held, so the forces of
    # the step are that mix and stay within what each tyre can give.
    # vx = 0 with an a_x too small for dt * a_x to be a float would be 0 / 0
    dv_step = dt * ax
    lam = min(max(-vx / dv_step, 0.0), 1.0) if dv_step != 0.0 and vx != 0.0 else 0.0
    fxs1 = lam * (fx1 * cos_d - fy1 * sin_d) + (1.0 - lam) * fxb1
    fxs2 = lam * fx2 + (1.0 - lam) * fxh2
    return RestHold(
        held=True,
        fx_front_n=fxs1 * cos_d + fyb1 * sin_d,
        fy_front_n=-fxs1 * sin_d + fyb1 * cos_d,
        fx_rear_n=fxs2,
        fx_front_rest_n=fxb1 * cos_d + fyb1 * sin_d,
        fx_rear_rest_n=fxh2,
        moving=lam,
    )


@jit_phase
def rest_phase(p, src, drivetrain: Drivetrain, kin, w_blend, at_rest, motion, forces, limits, spin, frictions, dt):
    """The exact rest hold applied, so a stopped car stands instead of creeping or springing back.

    A car :func:`rest_hold` stops stands with its wheels, the tyres keeping the static part of
    their force; held at rest in the kinematic range, v and r snap to 0 once close
    (docs/model.md "Rest"). ``motion`` (:class:`records.BodyMotion`) and ``forces``
    (:class:`records.TyreForces`) before the hold, limits = (mu1 F_z1, mu2 F_z2), ``spin`` the
    :class:`records.WheelSpin` of the wheels' step, ``frictions`` their
    :class:`records.FrictionTorques`. Returns the :class:`records.BodyStep` after the hold."""
    gear = drivetrain.gear
    mode = drivetrain.clutch_mode
    cap = drivetrain.clutch_capacity_nm
    engine_off = drivetrain.engine_off
    fxs = (forces.fx_front_n, forces.fx_rear_n)
    holds = holding_forces(p, gear, cap, engine_off, frictions.front_nm, frictions.rear_nm)
    spins = wheel_spins(
        p, src, gear, cap, spin.omega_front_radps, spin.omega_rear_radps, engine_off and mode == CLUTCH_LOCKED
    )
    fys = (forces.fy_front_n, forces.fy_front_body_n)
    ax = motion.ax_mps2
    hold = rest_hold(p, kin.vx_mps, motion.vx_mps, kin.delta_rad, fxs, fys, limits, spins, ax, holds, dt)
    vx_new = motion.vx_mps
    fx1, fy1, fx2 = hold.fx_front_n, hold.fy_front_n, hold.fx_rear_n
    kept_front, kept_rear = fxs
    if hold.held:
        vx_new = 0.0
        ax *= hold.moving
        spin = held_wheels(p, gear, mode, spin.engine_speed_radps, hold.fx_front_rest_n, hold.fx_rear_rest_n)
        # the static part: the stop does not spring back
        kept_front, kept_rear = hold.fx_front_rest_n, hold.fx_rear_rest_n
    vy_new = motion.vy_mps
    r_new = motion.yaw_rate_radps
    if (hold.held or at_rest) and w_blend == 0.0 and abs(vy_new) < REST_SNAP and abs(r_new) < REST_SNAP:
        vy_new = 0.0
        r_new = 0.0
    # a_x is the body's acceleration along x, u' - v r: below the blend's top speed the (u, v)
    # rotation is only the dynamic share of the yaw increment, so u' - v r = F_x / m - (1 - w) v r
    ax -= (1.0 - w_blend) * kin.vy_mps * kin.yaw_rate_radps
    after = BodyMotion(vx_new, vy_new, r_new, ax, motion.vy_dot_mps2, motion.r_dot_radps2)
    shown = TyreForces(fx1, fx2, fy1, forces.fy_front_body_n, forces.fy_rear_n, forces.fz_front_n, forces.fz_rear_n)
    return BodyStep(motion=after, forces=shown, spin=spin, fx_kept_front_n=kept_front, fx_kept_rear_n=kept_rear)


@jit_phase
def held_wheels(p, gear, mode, w_e_new, rest_front, rest_rear) -> WheelSpin:
    """Wheel states of a car the rest hold stops: wheels standing, an engine locked to them
    standing too, each tyre's slip the static force it keeps [N] over its slip stiffness."""
    w_e = 0.0 if gear != 0 and mode == CLUTCH_LOCKED else w_e_new
    k1 = rest_front / p[P.C_KAPPA_F]
    k2 = rest_rear / p[P.C_KAPPA_R]
    return WheelSpin(0.0, k1, k1, 0.0, k2, k2, w_e)


@jit_phase
def wheel_body_phase(
    p, src, drivetrain: Drivetrain, kin: Kinematics, b: Boundary, mus, axles, side, w_e, frictions, dt
):
    """The body's motion under the tyres' forces, once the wheels have stepped.

    Lateral and yaw motion, the new (u, v) (docs/tyres.md), then the exact rest hold
    (:func:`rest_phase`). ``b`` the step's :class:`records.Boundary` (loads, grade, bank,
    drag), ``mus`` its :class:`records.AxleFriction`, ``axles`` the wheels' step
    (:class:`records.Axles`), side = the axles' transient side forces (front, rear) of the
    step, ``w_e`` the engine speed after the engine-mode phase, ``frictions`` the wheels'
    :class:`records.FrictionTorques`."""
    vx = kin.vx_mps
    fz1 = b.loads.fz_front_n
    fz2 = b.loads.fz_rear_n
    fx1 = axles.front.fx_n
    fx2 = axles.rear.fx_n
    w_blend = lateral.blend_weight(math.sqrt(vx * vx + kin.vy_mps * kin.vy_mps), p[P.KIN_BELOW], p[P.DYN_ABOVE])
    limits = PerAxle(front=mus.mu_front * fz1, rear=mus.mu_rear * fz2)
    at_rest = abs(vx) < REST_SNAP
    lat = lateral_motion(p, kin, fx1, fx2, side.front, side.rear, limits, b.road.bank_rad, w_blend, at_rest, dt, False)
    rates = (lat.vy_dot_mps2, lat.yaw_rate_radps)
    resist = (b.road.grade_rad, b.loads.drag_n)
    vx_new, vy_new, ax = body_velocities(
        p, vx, kin.vy_mps, kin.yaw_rate_radps, kin.delta_rad, fx1, lat.fy_front_n, fx2, rates, resist, w_blend, dt
    )
    motion = BodyMotion(vx_new, vy_new, lat.yaw_rate_radps, ax, lat.vy_dot_mps2, lat.r_dot_radps2)
    forces = TyreForces(fx1, fx2, lat.fy_front_n, lat.fy_front_body_n, lat.fy_rear_n, fz1, fz2)
    f, r = axles.front, axles.rear
    spin = WheelSpin(f.omega_radps, f.kappa, f.kappa_eff, r.omega_radps, r.kappa, r.kappa_eff, w_e)
    return rest_phase(p, src, drivetrain, kin, w_blend, at_rest, motion, forces, limits, spin, frictions, dt)
