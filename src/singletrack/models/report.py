"""The thesis variant's step, the report's model, frozen (bit for bit): the engine turns
with the wheels, the clutch is rigid (eq. 1-1), the tyres are the vehicle file's Magic
Formula at the static axle loads (eq. 3-1 slip angles), and the car is held at rest by
its friction elements (stiction).

docs/model.md "The thesis variant"; docs/reference/equations.md#longitudinal-motion,
#slip-angles, #tyre-force, #final-drive. SI units.
"""

import math

from .._jit import jit_inline
from ..params import P, gear_ratio
from ..physics import clutch, driveline, lateral, resistance, tyre
from ..signals import CLUTCH_LOCKED, CLUTCH_OPEN, CLUTCH_SLIPPING, S, U
from .body import lateral_motion, sign
from .brakes import brakes_phase
from .events import boundary_phase
from .outputs import commit, write_outputs
from .powertrain import clutch_capacity_phase, engine_mode_phase, engine_torque_phase
from .road import road_friction_phase


@jit_inline
def thesis_clutch_mode(gear, pedal_eff):
    """The report's rigid clutch (eq. 1-1) as a shown state: open in neutral or with the pedal
    down, slipping part way, locked released."""
    if gear == 0:
        return CLUTCH_OPEN
    return CLUTCH_OPEN if pedal_eff >= 1.0 else (CLUTCH_SLIPPING if pedal_eff > 0.0 else CLUTCH_LOCKED)


@jit_inline
def slip_angles_phase(p, vx, vy, yaw_rate, delta):
    """Patch velocities and the report's small-angle slip angles on the velocity floor (eq. 3-1,
    docs/reference/equations.md#slip-angles): (alpha1, alpha2, vfx, vfy, vrx, vry)."""
    a = p[P.CG_A]
    b = p[P.CG_B]
    vfx, vfy = tyre.front_patch_velocity(vx, vy, yaw_rate, a, delta)
    vrx, vry = tyre.rear_patch_velocity(vx, vy, yaw_rate, b)
    u_eff = tyre.velocity_floor(vx, p[P.FLOOR_MIN], p[P.FLOOR_END])
    alpha1, alpha2 = tyre.slip_angles_small(vx, vy, yaw_rate, a, b, delta, u_eff)
    return alpha1, alpha2, vfx, vfy, vrx, vry


@jit_inline
def peak_lateral_forces(p, mus):
    """Magic Formula peak D = mu F_z,static of each axle (docs/reference/equations.md#tyre-force) [N]."""
    mass = p[P.MASS]
    g = p[P.GRAVITY]
    L = p[P.WHEELBASE]
    return mus[0] * (mass * g * p[P.CG_B] / L), mus[1] * (mass * g * p[P.CG_A] / L)


@jit_inline
def friction_capacities(p, vx, grade, fz1, fz2, fb1, fb2, locked1, locked2, vfx, vfy, vrx, vry, delta, speed, limits):
    """Static friction along x of each element (docs/reference/equations.md#brakes, #longitudinal-motion) and the
    sliding forces of locked axles, limits = (mu1 F_z1, mu2 F_z2): (roll, cap1, cap2, s1x, s1y, s2x, s2y)."""
    mass = p[P.MASS]
    lift = resistance.aero_lift(p[P.AIR_DENSITY], p[P.FRONTAL_AREA], p[P.CZ], vx)
    fz_total = resistance.total_normal_load(mass, p[P.GRAVITY], grade, lift)
    roll = resistance.rolling_coefficient(p[P.F0], p[P.K_ROLL], vx) * max(fz_total, 0.0)
    if (locked1 or locked2) and fz1 + fz2 > 0.0:
        # A locked axle slides: its whole friction force is mu F_z, with no rolling
        # resistance on top, which would take it past the friction limit.
        roll *= ((0.0 if locked1 else fz1) + (0.0 if locked2 else fz2)) / (fz1 + fz2)
    s1x = 0.0
    s1y = 0.0
    s2x = 0.0
    s2y = 0.0
    if locked1:
        s1x, s1y = tyre.sliding_force(limits[0], vfx, vfy)
        bx, by = lateral.front_force_body(s1x, s1y, delta)
        cap1 = abs(bx) if speed > 1e-9 else limits[0]
    else:
        cap1 = fb1 * math.cos(delta)
    if locked2:
        s2x, s2y = tyre.sliding_force(limits[1], vrx, vry)
        cap2 = abs(s2x) if speed > 1e-9 else limits[1]
    else:
        cap2 = fb2
    return roll, cap1, cap2, s1x, s1y, s2x, s2y


@jit_inline
def axle_lateral_forces(p, alpha1, alpha2, d1_max, d2_max, locked1, locked2, s1y, s2y):
    """Lateral axle forces: Magic Formula at the peaks ``d*_max``, or sliding when locked
    (docs/reference/equations.md#tyre-force): (fy1, fy2)."""
    if locked1:
        fy1 = s1y
    else:
        fy1, _ = tyre.magic_formula(alpha1, p[P.TF_B], p[P.TF_C], d1_max, p[P.TF_E])
    if locked2:
        fy2 = s2y
    else:
        fy2, _ = tyre.magic_formula(alpha2, p[P.TR_B], p[P.TR_C], d2_max, p[P.TR_E])
    return fy1, fy2


@jit_inline
def thesis_traction(p, gear, driven_locked, pedal_eff, t_e):
    """Traction force at the driven axle through the rigid clutch, T_cl = (1 - pedal) T_e
    (eq. 1-1), gearbox and final drive (docs/reference/equations.md#final-drive) [N]."""
    if gear == 0 or driven_locked:
        return 0.0
    t_in = clutch.thesis_torque(pedal_eff, t_e)
    return driveline.traction_of_input_torque(
        t_in, gear_ratio(p, gear), p[P.ETA], False, p[P.FINAL_DRIVE], p[P.WHEEL_RADIUS]
    )


@jit_inline
def longitudinal_motion(p, stuck, vx, cos_d, f_trac, grade, drag, friction_cap, dt):
    """u' with stiction (docs/reference/equations.md#longitudinal-motion): m u' = F_x1 cos d + F_x2 - R,
    the friction elements (brakes, rolling resistance) holding a car at rest up to ``friction_cap``.
    Returns (udot, vx_new, stuck_new, friction force)."""
    mass = p[P.MASS]
    sgn_u = sign(vx)
    f_nonfric = (
        (f_trac if p[P.DRIVEN_REAR] > 0.5 else f_trac * cos_d)
        - resistance.grade_force(mass, p[P.GRAVITY], grade)
        - sgn_u * drag
    )
    if stuck:
        if abs(f_nonfric) <= friction_cap:
            return 0.0, 0.0, True, -f_nonfric
        fric = -sign(f_nonfric) * friction_cap
        udot = (f_nonfric + fric) / mass
        return udot, udot * dt, False, fric
    fric = -sgn_u * friction_cap
    udot = (f_nonfric + fric) / mass
    vx_new = vx + udot * dt
    if vx_new * vx <= 0.0 and abs(f_nonfric) <= friction_cap:
        udot = -vx / dt
        return udot, 0.0, True, udot * mass - f_nonfric
    return udot, vx_new, False, fric


@jit_inline
def applied_longitudinal_forces(p, share, limits, fbs, locked1, locked2, slides, at_rest, f_trac):
    """Longitudinal axle forces that reach the road (docs/reference/equations.md#brakes, #longitudinal-motion):
    (fx1, fx2). share = friction force / its capacity; slides = (s1x, s2x)."""
    if locked1:
        fx1 = share * limits[0] if at_rest else slides[0]
    else:
        fx1 = share * fbs[0]
    if locked2:
        fx2 = share * limits[1] if at_rest else slides[1]
    else:
        fx2 = share * fbs[1]
    if p[P.DRIVEN_REAR] > 0.5:
        fx2 += f_trac
    else:
        fx1 += f_trac
    return fx1, fx2


@jit_inline
def evaluate(p, tab, x0, x, u, dt, y, advance):
    """The thesis variant's step (the report's model): outputs of the current row into ``y``
    and, with ``advance``, the next state into ``x``. The engine turns with the wheels, the
    clutch is rigid (eq. 1-1), the tyres are the vehicle file's Magic Formula at the static
    axle loads, and the car is held at rest by its friction elements (stiction)."""
    src, reset, gearbox_in, timers, road_in, kin0, loads = boundary_phase(p, x0, x, u, dt)
    gear, mode, engine_mode, automatic, interrupted = gearbox_in
    crank_time, shift_timer = timers
    grade, bank, road_out, filters = road_in
    (vx, vy, yaw_rate, delta), (fz1, fz2, drag) = kin0, loads
    mus = road_friction_phase(p, u)
    limits = (mus[0] * fz1, mus[1] * fz2)
    ratio = gear_ratio(p, gear)
    to_engine = driveline.wheel_to_engine(p[P.FINAL_DRIVE], p[P.WHEEL_RADIUS])
    w_e = abs(driveline.input_speed(vx, to_engine, ratio))
    t_e, _ = engine_torque_phase(p, tab, w_e, engine_mode, 0.0 if interrupted else u[U.THROTTLE_PEDAL])
    fb1, fb2, locked1, locked2 = brakes_phase(p, u, fz1, fz2, limits)
    driven_locked = locked2 if p[P.DRIVEN_REAR] > 0.5 else locked1
    _, pedal_eff = clutch_capacity_phase(p, automatic, interrupted, u[U.CLUTCH_PEDAL], w_e, mode)
    mode = thesis_clutch_mode(gear, pedal_eff)

    speed = math.sqrt(vx * vx + vy * vy)
    alpha1, alpha2, vfx, vfy, vrx, vry = slip_angles_phase(p, vx, vy, yaw_rate, delta)
    stuck = src[S.STUCK] > 0.5 or vx == 0.0
    roll, cap1, cap2, s1x, s1y, s2x, s2y = friction_capacities(
        p, vx, grade, fz1, fz2, fb1, fb2, locked1, locked2, vfx, vfy, vrx, vry, delta, speed, limits
    )
    d1_max, d2_max = peak_lateral_forces(p, mus)
    f_trac = thesis_traction(p, gear, driven_locked, pedal_eff, t_e)
    fy1, fy2 = axle_lateral_forces(p, alpha1, alpha2, d1_max, d2_max, locked1, locked2, s1y, s2y)
    friction_cap = cap1 + cap2 + roll
    udot, vx_new, stuck_new, fric = longitudinal_motion(
        p, stuck, vx, math.cos(delta), f_trac, grade, drag, friction_cap, dt
    )

    w_in_new = 0.0 if driven_locked else driveline.input_speed(vx_new, to_engine, ratio)
    engine_mode, crank_time, w_e_new = engine_mode_phase(
        p, engine_mode, crank_time, w_e, abs(w_in_new), False, mode, dt
    )
    share = fric / friction_cap if friction_cap > 0.0 else 0.0
    at_rest = stuck_new or speed <= 1e-9
    fx1, fx2 = applied_longitudinal_forces(p, share, limits, (fb1, fb2), locked1, locked2, (s1x, s2x), at_rest, f_trac)
    vy_dot, r_dot, vy_new, r_new, fy1, fyb1, fy2 = lateral_motion(
        p, vx, vy, yaw_rate, delta, fx1, fx2, fy1, fy2, limits, bank, 1.0, stuck_new, dt
    )

    wheel = 0.0 if driven_locked else vx / p[P.WHEEL_RADIUS]
    kinematics = (delta, vx, vy, yaw_rate, udot, vy_dot, r_dot)
    meters = (wheel, w_e, t_e, fb1 + fb2, gear, mode)
    forces = (fx1, fx2, fy1, fyb1, fy2, fz1, fz2, 0.0)
    write_outputs(p, src, y, x[S.STEP_COUNT] * dt, kinematics, road_out, meters, forces, (alpha1, alpha2))
    if not advance:
        return
    powertrain = (w_e_new, engine_mode, crank_time, gear, mode, shift_timer)
    flags = (stuck_new, udot, u[U.CONTACT_KEY] > 0.5, reset)
    commit(src, x, x[S.STEP_COUNT], dt, (vx_new, vy_new, r_new), powertrain, flags, filters)
