"""The thesis variant's step, the report's model, frozen (bit for bit): the engine turns
with the wheels, the clutch is rigid (eq. 1-1), the tyres are the vehicle file's Magic
Formula at the static axle loads (eq. 3-1 slip angles), and the car is held at rest by
its friction elements (stiction).

docs/model.md "The thesis variant"; docs/reference/equations.md#longitudinal-motion,
#slip-angles, #tyre-force, #final-drive. SI units.
"""

import math

from .._jit import jit_phase
from ..params import P, gear_ratio
from ..physics import clutch, driveline, lateral, resistance, tyre
from ..records import (
    Accelerations,
    AxleLoads,
    BrakeForces,
    EngineState,
    FrictionCapacity,
    Kinematics,
    Longitudinal,
    Meters,
    PatchSlip,
    PerAxle,
    StepFlags,
    TyreForces,
)
from ..signals import CLUTCH_LOCKED, CLUTCH_OPEN, CLUTCH_SLIPPING, S, U
from .axles import patch_velocities
from .body import lateral_motion, sign
from .brakes import brakes_phase
from .events import boundary_phase
from .outputs import commit, write_outputs
from .powertrain import clutch_capacity_phase, engine_mode_phase, engine_torque_phase
from .road import road_friction_phase


@jit_phase
def thesis_clutch_mode(gear, pedal_eff):
    """The report's rigid clutch (eq. 1-1) as a shown state: open in neutral or with the pedal
    down, slipping part way, locked released."""
    if gear == 0:
        return CLUTCH_OPEN
    return CLUTCH_OPEN if pedal_eff >= 1.0 else (CLUTCH_SLIPPING if pedal_eff > 0.0 else CLUTCH_LOCKED)


@jit_phase
def slip_angles_phase(p, kin: Kinematics) -> PatchSlip:
    """Patch velocities and the report's small-angle slip angles on the velocity floor (eq. 3-1,
    docs/reference/equations.md#slip-angles)."""
    v = patch_velocities(p, kin)
    u_eff = tyre.velocity_floor(kin.vx_mps, p[P.FLOOR_MIN], p[P.FLOOR_END])
    alpha1, alpha2 = tyre.slip_angles_small(
        kin.vx_mps, kin.vy_mps, kin.yaw_rate_radps, p[P.CG_A], p[P.CG_B], kin.delta_rad, u_eff
    )
    return PatchSlip(
        alpha_front_rad=alpha1,
        alpha_rear_rad=alpha2,
        v_front_x_mps=v.front_x_mps,
        v_front_y_mps=v.front_y_mps,
        v_rear_x_mps=v.rear_x_mps,
        v_rear_y_mps=v.rear_y_mps,
    )


@jit_phase
def peak_lateral_forces(p, mus):
    """Magic Formula peak D = mu F_z,static of each axle (docs/reference/equations.md#tyre-force) [N]."""
    mass = p[P.MASS]
    g = p[P.GRAVITY]
    L = p[P.WHEELBASE]
    return PerAxle(front=mus.mu_front * (mass * g * p[P.CG_B] / L), rear=mus.mu_rear * (mass * g * p[P.CG_A] / L))


@jit_phase
def friction_capacities(p, kin: Kinematics, grade, loads: AxleLoads, fb: BrakeForces, slip: PatchSlip, limits):
    """Static friction along x of each element (docs/reference/equations.md#brakes, #longitudinal-motion) and the
    sliding forces of locked axles, limits = (mu1 F_z1, mu2 F_z2)."""
    vx = kin.vx_mps
    delta = kin.delta_rad
    speed = math.sqrt(vx * vx + kin.vy_mps * kin.vy_mps)
    fz1 = loads.fz_front_n
    fz2 = loads.fz_rear_n
    locked1 = fb.locked_front
    locked2 = fb.locked_rear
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
        s1x, s1y = tyre.sliding_force(limits.front, slip.v_front_x_mps, slip.v_front_y_mps)
        bx, by = lateral.front_force_body(s1x, s1y, delta)
        cap1 = abs(bx) if speed > 1e-9 else limits.front
    else:
        cap1 = fb.front_n * math.cos(delta)
    if locked2:
        s2x, s2y = tyre.sliding_force(limits.rear, slip.v_rear_x_mps, slip.v_rear_y_mps)
        cap2 = abs(s2x) if speed > 1e-9 else limits.rear
    else:
        cap2 = fb.rear_n
    return FrictionCapacity(roll, cap1, cap2, s1x, s1y, s2x, s2y)


@jit_phase
def axle_lateral_forces(p, slip: PatchSlip, peaks, fb: BrakeForces, fc: FrictionCapacity):
    """Lateral axle forces: Magic Formula at the peaks (front, rear), or sliding when locked
    (docs/reference/equations.md#tyre-force): (fy1, fy2)."""
    if fb.locked_front:
        fy1 = fc.slide_front_y_n
    else:
        fy1, _ = tyre.magic_formula(slip.alpha_front_rad, p[P.TF_B], p[P.TF_C], peaks.front, p[P.TF_E])
    if fb.locked_rear:
        fy2 = fc.slide_rear_y_n
    else:
        fy2, _ = tyre.magic_formula(slip.alpha_rear_rad, p[P.TR_B], p[P.TR_C], peaks.rear, p[P.TR_E])
    return fy1, fy2


@jit_phase
def thesis_traction(p, gear, driven_locked, pedal_eff, t_e):
    """Traction force at the driven axle through the rigid clutch, T_cl = (1 - pedal) T_e
    (eq. 1-1), gearbox and final drive (docs/reference/equations.md#final-drive) [N]."""
    if gear == 0 or driven_locked:
        return 0.0
    t_in = clutch.thesis_torque(pedal_eff, t_e)
    return driveline.traction_of_input_torque(
        t_in, gear_ratio(p, gear), p[P.ETA], False, p[P.FINAL_DRIVE], p[P.WHEEL_RADIUS]
    )


@jit_phase
def longitudinal_motion(p, stuck, vx, cos_d, f_trac, grade, drag, friction_cap, dt) -> Longitudinal:
    """u' with stiction (docs/reference/equations.md#longitudinal-motion): m u' = F_x1 cos d + F_x2 - R,
    the friction elements (brakes, rolling resistance) holding a car at rest up to ``friction_cap``."""
    mass = p[P.MASS]
    sgn_u = sign(vx)
    f_nonfric = (
        (f_trac if p[P.DRIVEN_REAR] > 0.5 else f_trac * cos_d)
        - resistance.grade_force(mass, p[P.GRAVITY], grade)
        - sgn_u * drag
    )
    if stuck:
        if abs(f_nonfric) <= friction_cap:
            return Longitudinal(udot_mps2=0.0, vx_mps=0.0, stuck=True, friction_n=-f_nonfric)
        fric = -sign(f_nonfric) * friction_cap
        udot = (f_nonfric + fric) / mass
        return Longitudinal(udot_mps2=udot, vx_mps=udot * dt, stuck=False, friction_n=fric)
    fric = -sgn_u * friction_cap
    udot = (f_nonfric + fric) / mass
    vx_new = vx + udot * dt
    if vx_new * vx <= 0.0 and abs(f_nonfric) <= friction_cap:
        udot = -vx / dt
        return Longitudinal(udot_mps2=udot, vx_mps=0.0, stuck=True, friction_n=udot * mass - f_nonfric)
    return Longitudinal(udot_mps2=udot, vx_mps=vx_new, stuck=False, friction_n=fric)


@jit_phase
def applied_longitudinal_forces(p, share, limits, fb: BrakeForces, fc: FrictionCapacity, at_rest, f_trac):
    """Longitudinal axle forces that reach the road (docs/reference/equations.md#brakes, #longitudinal-motion):
    (fx1, fx2). share = friction force / its capacity."""
    if fb.locked_front:
        fx1 = share * limits.front if at_rest else fc.slide_front_x_n
    else:
        fx1 = share * fb.front_n
    if fb.locked_rear:
        fx2 = share * limits.rear if at_rest else fc.slide_rear_x_n
    else:
        fx2 = share * fb.rear_n
    if p[P.DRIVEN_REAR] > 0.5:
        fx2 += f_trac
    else:
        fx1 += f_trac
    return fx1, fx2


@jit_phase
def evaluate(p, tab, c, x0, x, u, dt, y, advance):
    """The thesis variant's step (the report's model): outputs of the current row into ``y``
    and, with ``advance``, the next state into ``x``. The engine turns with the wheels, the
    clutch is rigid (eq. 1-1), the tyres are the vehicle file's Magic Formula at the static
    axle loads, and the car is held at rest by its friction elements (stiction). ``c``, the
    table as one row, is taken for the wheel model's signature (the loops call either step
    the same way) and not read."""
    b = boundary_phase(p, x0, x, u, dt, True)
    kin = b.kin
    gear = b.gearbox.gear
    mus = road_friction_phase(p, u)
    limits = PerAxle(front=mus.mu_front * b.loads.fz_front_n, rear=mus.mu_rear * b.loads.fz_rear_n)
    ratio = gear_ratio(p, gear)
    to_engine = driveline.wheel_to_engine(p[P.FINAL_DRIVE], p[P.WHEEL_RADIUS])
    w_e = abs(driveline.input_speed(kin.vx_mps, to_engine, ratio))
    interrupted = b.gearbox.shift_interrupted
    t_e, _ = engine_torque_phase(p, tab, w_e, b.gearbox.engine_mode, 0.0 if interrupted else u[U.THROTTLE_PEDAL], True)
    fb = brakes_phase(p, u, b.loads.fz_front_n, b.loads.fz_rear_n, limits)
    driven_locked = fb.locked_rear if p[P.DRIVEN_REAR] > 0.5 else fb.locked_front
    pedal = u[U.CLUTCH_PEDAL]
    _, pedal_eff = clutch_capacity_phase(p, b.gearbox.automatic, interrupted, pedal, w_e, b.gearbox.clutch_mode)
    mode = thesis_clutch_mode(gear, pedal_eff)

    slip = slip_angles_phase(p, kin)
    fc = friction_capacities(p, kin, b.road.grade_rad, b.loads, fb, slip, limits)
    f_trac = thesis_traction(p, gear, driven_locked, pedal_eff, t_e)
    fy1, fy2 = axle_lateral_forces(p, slip, peak_lateral_forces(p, mus), fb, fc)
    friction_cap = fc.front_n + fc.rear_n + fc.roll_n
    stuck = b.src[S.STUCK] > 0.5 or kin.vx_mps == 0.0
    cos_d = math.cos(kin.delta_rad)
    lon = longitudinal_motion(p, stuck, kin.vx_mps, cos_d, f_trac, b.road.grade_rad, b.loads.drag_n, friction_cap, dt)

    w_in_new = 0.0 if driven_locked else driveline.input_speed(lon.vx_mps, to_engine, ratio)
    engine_mode, crank_time, w_e_new = engine_mode_phase(
        p, b.gearbox.engine_mode, b.crank_time_s, w_e, abs(w_in_new), False, mode, dt, True
    )
    share = lon.friction_n / friction_cap if friction_cap > 0.0 else 0.0
    at_rest = lon.stuck or math.sqrt(kin.vx_mps * kin.vx_mps + kin.vy_mps * kin.vy_mps) <= 1e-9
    fx1, fx2 = applied_longitudinal_forces(p, share, limits, fb, fc, at_rest, f_trac)
    lat = lateral_motion(p, kin, fx1, fx2, fy1, fy2, limits, b.road.bank_rad, 1.0, lon.stuck, dt, True)

    wheel = 0.0 if driven_locked else kin.vx_mps / p[P.WHEEL_RADIUS]
    meters = Meters(wheel, w_e, t_e, fb.front_n + fb.rear_n, gear, mode)
    forces = TyreForces(
        fx1, fx2, lat.fy_front_n, lat.fy_front_body_n, lat.fy_rear_n, b.loads.fz_front_n, b.loads.fz_rear_n
    )
    acc = Accelerations(ax_mps2=lon.udot_mps2, vy_dot_mps2=lat.vy_dot_mps2, r_dot_radps2=lat.r_dot_radps2)
    alphas = PerAxle(front=slip.alpha_front_rad, rear=slip.alpha_rear_rad)
    write_outputs(p, b.src, y, x[S.STEP_COUNT] * dt, kin, acc, b.road.pose, meters, forces, alphas)
    if not advance:
        return
    engine_state = EngineState(w_e_new, engine_mode, crank_time, gear, mode, b.shift_timer_s)
    flags = StepFlags(stuck=lon.stuck, ax_mps2=lon.udot_mps2, key=u[U.CONTACT_KEY] > 0.5, reset=b.reset)
    velocities = (lon.vx_mps, lat.vy_mps, lat.yaw_rate_radps)
    commit(b.src, x, x[S.STEP_COUNT], dt, velocities, engine_state, flags, b.road.filters)
