"""Body motion (both models): lateral and yaw motion with the low-speed blend into the
kinematic single track, the wheel model's new (u, v) under the tyres' forces, and the
exact rest hold that stops a car and keeps it standing on its friction.

docs/reference/equations.md#equations-of-motion, #zero-speed, #longitudinal-motion;
docs/model.md "Rest"; docs/tyres.md. SI units: m/s, rad/s, N.
"""

import math

from .._jit import jit_inline
from ..params import P, gear_ratio
from ..physics import driveline, lateral, resistance, tyre
from ..signals import CLUTCH_LOCKED, S

#: A car held at rest whose v [m/s] and r [rad/s] are below this is set exactly at rest.
REST_SNAP = 1e-4

#: Wheels turning slower than this at the rim [m/s] count as standing for the rest hold.
REST_ROLL = 1e-3


@jit_inline
def sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@jit_inline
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
    lim1 = tyre.ellipse_lateral_capacity(limits[0], fx1) * math.cos(delta)
    share_kin = min(
        lateral.friction_limited_share(f1_0 - off1, f1_1 - off1, lim1),
        lateral.friction_limited_share(f2_0, f2_1, tyre.ellipse_lateral_capacity(limits[1], fx2)),
    )
    return dyn_v + share_kin * kin_v, dyn_r + share_kin * kin_r


@jit_inline
def lateral_motion(p, vx, vy, yaw_rate, delta, fx1, fx2, fy1, fy2, limits, bank, w_blend, stuck_new, dt):
    """Lateral and yaw motion (docs/reference/equations.md#equations-of-motion, #zero-speed): (vy_dot, r_dot, vy_new,
    r_new, fy1, fyb1, fy2)."""
    mass = p[P.MASS]
    j_z = p[P.YAW_INERTIA]
    a = p[P.CG_A]
    b = p[P.CG_B]
    fxb1, fyb1 = lateral.front_force_body(fx1, fy1, delta)
    gravity_lat = mass * p[P.GRAVITY] * math.sin(bank) if p[P.F_BANK] > 0.5 else 0.0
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
    return vy_dot, r_dot, vy_new, r_new, fy1, fyb1, fy2


@jit_inline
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


@jit_inline
def holding_forces(p, gear, cap, engine_off, t_fric1, t_fric2):
    """Force [N] each axle's friction torques can hold at the patch: brakes and rolling
    resistance, and on the driven axle a standing engine's breakaway through the clutch."""
    r = p[P.WHEEL_RADIUS]
    extra = 0.0
    if engine_off and gear != 0 and cap > 0.0:
        extra = min(cap, p[P.BREAKAWAY]) * abs(gear_ratio(p, gear) * p[P.FINAL_DRIVE])
    if p[P.DRIVEN_REAR] > 0.5:
        return t_fric1 / r, (t_fric2 + extra) / r
    return (t_fric1 + extra) / r, t_fric2 / r


@jit_inline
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


@jit_inline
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


@jit_inline
def rest_hold(p, vx, vx_new, delta, fxs, fys, limits, spins, ax, holds, dt):
    """Exact rest (docs/reference/equations.md#longitudinal-motion, docs/model.md "Rest"):
    when u reaches or crosses 0 and every wheel is held by its friction torque, or that
    torque and the tyre's push can stop it within the step, the body stops there and the
    held tyres carry, as static friction, what holds it: each axle the least its wheel's
    stopping asks, the rest in proportion to what more each axle can hold (``holds`` [N] at
    the patch, with what stopping the wheel gives or takes, within mu F_z); refused when
    that is not enough. The tyres' stored deflection does not spring the car backwards.

    fys = (front lateral force, its body-frame lateral part) the lateral motion used; the
    hold is along the body's x, so the front's wheel-frame forces are that body force turned
    back by delta. spins = (omega0, omega1, J) per axle. Returns (held, (fx1, fy1, fx2) of the
    step, (fx1, fx2) left at rest: the static part, and the share of the step still moving).
    limits = (mu1 F_z1, mu2 F_z2)."""
    fx1, fx2 = fxs
    fy1, fyb1 = fys
    (om01, om1, j1), (om02, om2, j2) = spins
    r = p[P.WHEEL_RADIUS]
    cos_d = math.cos(delta)
    sin_d = math.sin(delta)
    fxb1 = fx1 * cos_d - fy1 * sin_d
    unheld = (fx1, fy1, fx2), (fx1, fx2), 1.0
    # a damped approach reaches 0 only asymptotically: a car creeping slower than REST_SNAP
    # counts as reaching it (the wheel checks below still decide whether it is held)
    creeping = abs(vx) < REST_SNAP and abs(vx_new) < REST_SNAP
    if vx * vx_new > 0.0 and not creeping:
        return False, *unheld
    f_other = p[P.MASS] * ax - fxb1 - fx2
    direction = -1.0 if f_other > 0.0 else 1.0
    # what each axle's tyre may push with once its wheel is stopped in this step
    lo1, hi1 = stopped_hold(holds[0], om01, om1, j1, r, dt, direction)
    lo2, hi2 = stopped_hold(holds[1], om02, om2, j2, r, dt, direction)
    if hi1 < 0.0 and abs(om1 * r) > REST_ROLL or hi2 < 0.0 and abs(om2 * r) > REST_ROLL:
        return False, *unheld
    hi1 = min(max(hi1, 0.0), limits[0]) * cos_d
    hi2 = min(max(hi2, 0.0), limits[1])
    lo1 = min(lo1 * cos_d, hi1)
    lo2 = min(lo2, hi2)
    need = abs(f_other)
    spare = hi1 - lo1 + hi2 - lo2
    if hi1 + hi2 <= 0.0 or need > hi1 + hi2 or need < lo1 + lo2:
        return False, *unheld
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
    forces = (fxs1 * cos_d + fyb1 * sin_d, -fxs1 * sin_d + fyb1 * cos_d, fxs2)
    return True, forces, (fxb1 * cos_d + fyb1 * sin_d, fxh2), lam


@jit_inline
def rest_phase(p, src, drivetrain, kin, motion, tyre_forces, spin, t_frics, dt):
    """The exact rest hold applied, so a stopped car stands instead of creeping or springing back.

    A car :func:`rest_hold` stops stands with its wheels, the tyres keeping the static part of
    their force; held at rest in the kinematic range, v and r snap to 0 once close
    (docs/model.md "Rest"). drivetrain = (gear, clutch mode, cap, engine off); kin = (vx,
    delta, w_blend, at_rest); motion = (vx_new, vy_new, r_new, a_x); tyre_forces = ((fx1, fx2),
    (fy1, fyb1), (mu1 F_z1, mu2 F_z2)); spin = (omega1, kappa'1, kappa_eff1, omega2, kappa'2, kappa_eff2,
    w_e_new). Returns motion, (fx1, fy1, fx2), spin after the hold and the (fx1, fx2) the tyres
    keep."""
    gear, mode, cap, engine_off = drivetrain
    vx, delta, w_blend, at_rest = kin
    vx_new, vy_new, r_new, ax = motion
    (fx1, fx2), (fy1, _), _ = tyre_forces
    om1, ka1, ke1, om2, ka2, ke2, w_e_new = spin
    holds = holding_forces(p, gear, cap, engine_off, t_frics[0], t_frics[1])
    spins = wheel_spins(p, src, gear, cap, om1, om2, engine_off and mode == CLUTCH_LOCKED)
    held, forces_held, rest, moving = rest_hold(p, vx, vx_new, delta, *tyre_forces, spins, ax, holds, dt)
    fx_state = (fx1, fx2)
    if held:
        vx_new = 0.0
        fx1, fy1, fx2 = forces_held
        ax *= moving
        om1, om2, w_e_new, ka1, ke1, ka2, ke2 = held_wheels(p, gear, mode, w_e_new, rest)
        fx_state = rest  # the tyres keep the static part: the stop does not spring back
    if (held or at_rest) and w_blend == 0.0 and abs(vy_new) < REST_SNAP and abs(r_new) < REST_SNAP:
        vy_new = 0.0
        r_new = 0.0
    return (vx_new, vy_new, r_new, ax), (fx1, fy1, fx2), (om1, ka1, ke1, om2, ka2, ke2, w_e_new), fx_state


@jit_inline
def held_wheels(p, gear, mode, w_e_new, rest):
    """Wheel states of a car the rest hold stops: wheels standing, an engine locked to them
    standing too, each tyre's slip the static force ``rest`` over its slip stiffness:
    (omega1, omega2, engine speed, kappa'1, kappa_eff1, kappa'2, kappa_eff2)."""
    w_e = 0.0 if gear != 0 and mode == CLUTCH_LOCKED else w_e_new
    k1 = rest[0] / p[P.C_KAPPA_F]
    k2 = rest[1] / p[P.C_KAPPA_R]
    return 0.0, 0.0, w_e, k1, k1, k2, k2


@jit_inline
def wheel_body_phase(p, src, drivetrain, kin, loads, front, rear, w_e_new, t_frics, dt):
    """The body's motion under the tyres' forces, once the wheels have stepped.

    Lateral and yaw motion, the new (u, v) (docs/tyres.md), then the exact rest hold
    (:func:`rest_phase`). drivetrain as rest_phase takes it; kin = (vx, vy, yaw_rate, delta,
    w_blend); loads = (fz1, fz2, grade, drag, bank, (mu1, mu2)); front, rear = (omega, kappa', kappa_eff,
    F_x, F_y) after the wheels' step. Returns ((vx_new, vy_new, r_new, a_x, vy_dot, r_dot),
    (fx1, fx2, fy1, fyb1, fy2, fz1, fz2), the wheels' and engine's spin as rest_phase returns
    it, and the (fx1, fx2) the tyres keep)."""
    vx, vy, yaw_rate, delta, w_blend = kin
    fz1, fz2, grade, drag, bank, mus = loads
    om1, ka1, ke1, fx1, fy1 = front
    om2, ka2, ke2, fx2, fy2 = rear
    limits = (mus[0] * fz1, mus[1] * fz2)
    at_rest = abs(vx) < REST_SNAP
    vy_dot, r_dot, _, r_new, fy1, fyb1, fy2 = lateral_motion(
        p, vx, vy, yaw_rate, delta, fx1, fx2, fy1, fy2, limits, bank, w_blend, at_rest, dt
    )
    vx_new, vy_new, ax = body_velocities(
        p, vx, vy, yaw_rate, delta, fx1, fy1, fx2, (vy_dot, r_new), (grade, drag), w_blend, dt
    )
    tyre_forces = ((fx1, fx2), (fy1, fyb1), limits)
    spin = (om1, ka1, ke1, om2, ka2, ke2, w_e_new)
    motion = (vx_new, vy_new, r_new, ax)
    kin_rest = (vx, delta, w_blend, at_rest)
    motion, (fx1, fy1, fx2), spin, fx_state = rest_phase(
        p, src, drivetrain, kin_rest, motion, tyre_forces, spin, t_frics, dt
    )
    vx_new, vy_new, r_new, ax = motion
    # a_x is the body's acceleration along x, u' - v r: below the blend's top speed the (u, v)
    # rotation is only the dynamic share of the yaw increment, so u' - v r = F_x / m - (1 - w) v r
    ax -= (1.0 - w_blend) * vy * yaw_rate
    forces = (fx1, fx2, fy1, fyb1, fy2, fz1, fz2)
    return (vx_new, vy_new, r_new, ax, vy_dot, r_dot), forces, spin, fx_state
