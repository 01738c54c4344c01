"""One vehicle step: the subsystems wired in the order power flows.

``vehicle_step(p, tab, x0, x, u, dt, y)`` advances the state ``x`` (index
``S``) by one fixed step ``dt`` under the cockpit inputs ``u`` (index ``U``)
and writes the outputs of the *current* row into ``y`` (index ``Y``, SI units).
Everything the car remembers is in ``x``; ``x0`` is the state a reset returns to.
``vehicle_outputs`` gives the same row without touching ``x``.

Two models, one per variant: :func:`evaluate_wheels` (default, every vehicle file: wheel
spin states, transient slip, PAC2002 tyres, driver aids) and :func:`evaluate` (thesis, the
report's model: rigid driveline, Magic Formula axles at the static loads, stiction). Both
are a sequence of phases, as the report's block diagram: events (reset, key, gear) -> road
-> steering -> axle loads -> engine -> brakes -> clutch -> tyres and wheels (or the
report's driveline and body with stiction) -> engine speed -> lateral and yaw motion ->
outputs -> integration; what they share is written once. Each phase reads the state the
step starts from (``src``: ``x``, or ``x0`` on a reset) and returns its results; only the
last phase writes the next state.

Integration is semi-implicit (symplectic) Euler: velocities and engine speed
are advanced with the forces at t_k, then positions with the new velocities
(heading at the midpoint). One force evaluation per step; discrete modes
(clutch locked/slipping, wheel or car held at rest) are decided at the step boundary.
"""

import math

from ._jit import jit_inline
from .params import P, T, full_load_torque_at, gear_ratio
from .physics import (
    brakes,
    clutch,
    driveline,
    engine,
    gearbox,
    lateral,
    load_transfer,
    pac2002,
    position,
    resistance,
    road,
    shifts,
    tyre,
    wheels,
)
from .signals import (
    CLUTCH_LOCKED,
    CLUTCH_OPEN,
    CLUTCH_SLIPPING,
    ENGINE_CRANKING,
    ENGINE_OFF,
    ENGINE_RUNNING,
    S,
    U,
    Y,
)

#: An automatic downshift ends when the flare has brought the engine within this share of
#: a step of its full-load torque of the new gear's speed (docs/model.md "Automatic gearbox").
FLARE_MATCH = 0.1
#: The starter brings the engine to idle within this time or the start fails [s].
CRANK_TIME_LIMIT = 0.5
#: A key start needs the clutch pedal at least this far down (or neutral).
CLUTCH_PRESSED = 0.9
#: Below this an engine that is off is at rest [rad/s].
ENGINE_REST_SPEED = 0.5
#: A car held at rest whose v [m/s] and r [rad/s] are below this is set exactly at rest.
REST_SNAP = 1e-4
#: Wheels turning slower than this at the rim [m/s] count as standing for the rest hold.
REST_ROLL = 1e-3
#: Low-speed slip damping fades out at this contact-patch speed [m/s] (MF-Tyre's VXLOW).
V_LOW = 1.0
#: Damping ratio of each wheel's own mode on its tyre's carcass spring (C_kappa / sigma against
#: J / r^2), which sizes the carcass damper k_cx (physics/wheels.py).
CARCASS_ZETA = 0.5
#: Transient slip kappa' is kept within +-this. The secant relaxation length keeps the carcass
#: deflection within F_x / c_x, so this binds only where the patch barely moves and kappa is
#: near infinite (a spin at rest), where the tyre curve is flat: F_x(1000) is within 0.4 % of
#: F_x(100) on the default tyres.
KAPPA_MAX = 1000.0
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


#: Signed gearbox ratio of a gear -1 ... 6 (0 for neutral): ``params.gear_ratio``.
ratio_of = gear_ratio


@jit_inline
def _sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


# ---- events at the step boundary ---------------------------------------------------------


@jit_inline
def reset_source(x0, x, u):
    """The state this step starts from: ``x0`` on the reset button's rising edge, else ``x``."""
    reset = u[U.RESET_BUTTON] > 0.5
    if reset and x[S.RESET_PREV] < 0.5:
        return x0, reset
    return x, reset


@jit_inline
def engine_start(p, src, u, automatic):
    """Key and starter (docs/reference/equations.md#engine): (engine_mode, crank_time) for this step."""
    key = u[U.CONTACT_KEY] > 0.5
    engine_mode = int(src[S.ENGINE_MODE])
    crank_time = src[S.CRANK_TIME]
    if p[P.F_ENGINE_DYNAMIC] <= 0.5:
        engine_mode = ENGINE_RUNNING if key else ENGINE_OFF
    elif not key:
        engine_mode = ENGINE_OFF
    elif src[S.KEY_PREV] < 0.5 and engine_mode == ENGINE_OFF:
        if automatic or int(src[S.GEAR]) == 0 or u[U.CLUTCH_PEDAL] >= CLUTCH_PRESSED:
            engine_mode = ENGINE_CRANKING
            crank_time = 0.0
    return engine_mode, crank_time


@jit_inline
def automatic_request(p, gear, shift_timer, selector, throttle, vx, to_engine, waits=False):
    """Gear the automatic gearbox asks for from its shift map (docs/reference/equations.md#gearbox).
    With ``waits`` (the pedal still rising, :func:`physics.shifts.kickdown_waits`) a downshift
    the map asks for is not taken yet: the kickdown chooses its gear once the pedal stops."""
    if selector <= 0:
        return selector
    if shift_timer > 0.0 and gear >= 1:
        return gear
    up, down = gearbox.shift_speeds(throttle, p[P.UP_LIGHT], p[P.UP_FULL], p[P.DOWN_LIGHT], p[P.DOWN_FULL])
    w_now = abs(driveline.input_speed(vx, to_engine, ratio_of(p, gear))) if gear >= 1 else 0.0
    w_up = abs(driveline.input_speed(vx, to_engine, ratio_of(p, gear + 1))) if 1 <= gear < 6 else 0.0
    w_down = abs(driveline.input_speed(vx, to_engine, ratio_of(p, gear - 1))) if gear > 1 else 0.0
    choice = gearbox.automatic_gear_choice(gear, selector, w_now, w_up, w_down, up, down, p[P.MAX_SPEED])
    if choice != gear - 1 or gear > selector:
        return choice
    if waits:
        return gear
    # kickdown: the lowest gear the map allows, in one shift (docs/model.md)
    w_now = w_down
    while choice > 1:
        w_down = abs(driveline.input_speed(vx, to_engine, ratio_of(p, choice - 1)))
        if not gearbox.downshift_allowed(w_now, w_down, up, down, p[P.MAX_SPEED]):
            break
        choice -= 1
        w_now = w_down
    return choice


@jit_inline
def select_gear(p, src, u, automatic, waits=False):
    """Requested gear through the guards (docs/reference/equations.md#gearbox): (gear, clutch_mode, shift_timer).
    An automatic upshift of the wheel model lasts its torque and inertia phases
    (:mod:`physics.shifts`); every other automatic shift ``shift_time_s``. ``waits``: as
    :func:`automatic_request` takes it."""
    vx = src[S.VX]
    gear = int(src[S.GEAR])
    clutch_mode = int(src[S.CLUTCH_MODE])
    shift_timer = src[S.SHIFT_TIMER]
    to_engine = driveline.wheel_to_engine(p[P.FINAL_DRIVE], p[P.WHEEL_RADIUS])
    if automatic:
        selector = int(round(u[U.AUTOMATIC_GEAR]))
        requested = automatic_request(p, gear, shift_timer, selector, u[U.THROTTLE_PEDAL], vx, to_engine, waits)
    else:
        requested = int(round(u[U.MANUAL_GEAR_STICK]))
    if requested != gear:
        w_req = abs(driveline.input_speed(vx, to_engine, ratio_of(p, requested)))
        new_gear = requested if gearbox.gear_admissible(requested, vx, w_req, p[P.MAX_SPEED]) else 0
        if new_gear != gear:
            if automatic and gear >= 1 and new_gear >= 1:
                shift_timer = p[P.SHIFT_TIME]
                if p[P.F_WHEELS] > 0.5 and new_gear > gear:
                    shift_timer = p[P.TORQUE_PHASE] + p[P.INERTIA_PHASE]
            gear = new_gear
            clutch_mode = CLUTCH_SLIPPING if gear != 0 else CLUTCH_OPEN
    return gear, clutch_mode, shift_timer


# ---- road and loads -------------------------------------------------------------------------


@jit_inline
def road_phase(p, src, u, dt):
    """Grade, bank, the body's pose and the filtered road motion (docs/reference/inputs-outputs.md#inputs,
    #outputs): (grade, bank, road outputs, filters).

    The body has no suspension: its pitch, roll and height are the road's under the four
    tyres, in ISO axes like the rates. Road outputs = (pitch = -grade (nose down +), roll =
    bank (right side down +), the CoG's road height, vz, az, pitch_rate, pitch_acc, roll_rate,
    roll_acc); filters = the six filter states after this step."""
    z_fr = u[U.Z_FR]
    z_fl = u[U.Z_FL]
    z_rr = u[U.Z_RR]
    z_rl = u[U.Z_RL]
    grade = road.grade_angle(z_fr, z_fl, z_rr, z_rl, p[P.WHEELBASE])
    bank = road.bank_angle(z_fr, z_fl, z_rr, z_rl, p[P.TRACK_F], p[P.TRACK_R])
    z_cg = road.cg_height(z_fr, z_fl, z_rr, z_rl, p[P.CG_A], p[P.CG_B])
    if src[S.ROAD_INIT] < 0.5:
        zf0, dzf0, pf0, dpf0, rf0, drf0 = z_cg, 0.0, -grade, 0.0, bank, 0.0
    else:
        zf0, dzf0 = src[S.ZCG_F], src[S.DZCG_F]
        pf0, dpf0 = src[S.PITCH_F], src[S.DPITCH_F]
        rf0, drf0 = src[S.ROLL_F], src[S.DROLL_F]
    tau = road.filter_time_constant(dt)
    vz, az, zf, dzf = road.filtered_derivatives(z_cg, zf0, dzf0, tau, dt)
    pitch_rate, pitch_acc, pf, dpf = road.filtered_derivatives(-grade, pf0, dpf0, tau, dt)
    roll_rate, roll_acc, rf, drf = road.filtered_derivatives(bank, rf0, drf0, tau, dt)
    road_out = (-grade, bank, z_cg, vz, az, pitch_rate, pitch_acc, roll_rate, roll_acc)
    return grade, bank, road_out, (zf, dzf, pf, dpf, rf, drf)


@jit_inline
def road_friction_phase(p, u):
    """The road friction under each axle this step, (mu1, mu2): the cockpit inputs
    road_friction_front / road_friction_rear, or the vehicle's where they are 0
    (docs/model.md "Road friction per axle")."""
    mu = p[P.MU]
    return road.axle_friction(u[U.ROAD_FRICTION_FRONT], mu), road.axle_friction(u[U.ROAD_FRICTION_REAR], mu)


@jit_inline
def loads_phase(p, vx, ax_prev, grade, bank):
    """Axle loads from the previous step's a_x (docs/reference/equations.md#brakes): (fz1, fz2, aero drag)."""
    rho = p[P.AIR_DENSITY]
    area = p[P.FRONTAL_AREA]
    lift = resistance.aero_lift(rho, area, p[P.CZ], vx)
    drag = resistance.aero_drag(rho, area, p[P.CX], vx)
    mass = p[P.MASS]
    g = p[P.GRAVITY]
    a = p[P.CG_A]
    b = p[P.CG_B]
    if p[P.F_FULL_LOADS] > 0.5:
        pitch_moment = resistance.aero_pitch_moment(rho, area, p[P.WHEELBASE], p[P.CMY], vx)
        fz1, fz2 = brakes.axle_loads(mass, g, a, b, p[P.CG_H], ax_prev, grade, bank, lift, pitch_moment)
    else:
        fz1, fz2 = brakes.axle_loads(mass, g, a, b, p[P.CG_H], ax_prev, 0.0, 0.0, 0.0, 0.0)
    return max(fz1, 0.0), max(fz2, 0.0), drag


@jit_inline
def boundary_phase(p, x0, x, u, dt):
    """What every step does first, in the block diagram's order: reset, key and starter, gear
    selection, road, axle loads. Returns (src, reset, gearbox_in, timers, road_in, kin0, loads):
    gearbox_in = (gear, clutch mode, engine mode, automatic, shift interrupted), timers =
    (crank time, shift timer), road_in = :func:`road_phase`'s, kin0 = (u, v, yaw rate, road
    wheel angle), loads = :func:`loads_phase`'s."""
    src, reset = reset_source(x0, x, u)
    automatic = u[U.GEAR_TYPE_SWITCH] > 0.5
    engine_mode, crank_time = engine_start(p, src, u, automatic)
    waits = False
    if p[P.F_WHEELS] > 0.5:
        _, still = shifts.pedal_motion(u[U.THROTTLE_PEDAL], src[S.PEDAL_PEAK], src[S.PEDAL_STILL_TIME], dt)
        waits = shifts.kickdown_waits(u[U.THROTTLE_PEDAL], still, p[P.KICKDOWN_SETTLE])
    gear, mode, shift_timer = select_gear(p, src, u, automatic, waits)
    road_in = road_phase(p, src, u, dt)
    loads = loads_phase(p, src[S.VX], src[S.AX_PREV], road_in[0], road_in[1])
    gearbox_in = (gear, mode, engine_mode, automatic, automatic and shift_timer > 0.0)
    kin0 = (src[S.VX], src[S.VY], src[S.YAW_RATE], u[U.STEERING_WHEEL] * p[P.DELTA_MAX])
    return src, reset, gearbox_in, (crank_time, shift_timer), road_in, kin0, loads


# ---- engine, brakes, clutch -----------------------------------------------------------------


@jit_inline
def engine_torque_phase(p, tab, w_e, engine_mode, throttle):
    """Engine torque at speed ``w_e`` (docs/reference/equations.md#engine): (t_e, governor at its limit)."""
    t_max = full_load_torque_at(p, tab, w_e)
    if p[P.F_ENGINE_DYNAMIC] <= 0.5:
        return (engine.driver_torque(throttle, t_max, 0.0) if engine_mode == ENGINE_RUNNING else 0.0), False
    t_drag = engine.drag_torque(w_e, tab, T.DRAG_SPEED, T.DRAG_TORQUE, int(p[P.N_DRAG]))
    t_gov, gov_at_limit = engine.governor_torque(w_e, p[P.IDLE_SPEED], p[P.GOV_GAIN], t_max)
    if engine_mode == ENGINE_CRANKING:
        return t_gov, gov_at_limit
    return engine.engine_torque(engine_mode == ENGINE_RUNNING, throttle, t_max, t_drag, t_gov), gov_at_limit


@jit_inline
def shift_flare_phase(p, tab, t_e, w_e, w_target, dt):
    """During an automatic downshift the engine, free of the open clutch, is brought up to
    the new gear's input speed by the governor (the rev-matching flare), so the clutch
    closes on matched speeds: max(t_e, the dead-beat torque to ``w_target``)."""
    if w_target <= w_e:
        return t_e
    t_max = full_load_torque_at(p, tab, w_e)
    t_flare = engine.rev_match_torque(w_e, w_target, p[P.ENGINE_INERTIA], dt, t_max)
    return t_flare if t_flare > t_e else t_e


@jit_inline
def brakes_phase(p, u, fz1, fz2, limits):
    """Service brake and handbrake, saturated per axle at ``limits`` = (mu1 F_z1, mu2 F_z2)
    (docs/reference/equations.md#brakes): (fb1, fb2, locked1, locked2)."""
    brake_pedal = u[U.BRAKE_PEDAL]
    demand1 = brakes.service_brake_demand(p[P.BRAKE_F], fz1, brake_pedal)
    demand2 = brakes.service_brake_demand(p[P.BRAKE_R], fz2, brake_pedal) + brakes.handbrake_demand(
        p[P.HANDBRAKE], fz2, u[U.HANDBRAKE]
    )
    fb1, locked1 = brakes.saturate(demand1, limits[0])
    fb2, locked2 = brakes.saturate(demand2, limits[1])
    return fb1, fb2, locked1 and demand1 > 0.0, locked2 and demand2 > 0.0


@jit_inline
def clutch_capacity_phase(p, automatic, interrupted, clutch_pedal, w_e, clutch_mode):
    """Clutch torque capacity and the effective pedal (docs/reference/equations.md#clutch, #gearbox): (cap, pedal)."""
    if automatic:
        if interrupted:
            return 0.0, 1.0
        cap = clutch.automatic_capacity(
            w_e,
            clutch_mode == CLUTCH_LOCKED,
            p[P.IDLE_SPEED],
            p[P.LAUNCH_SPEED],
            p[P.LAUNCH_TORQUE],
            p[P.CLUTCH_MAX_TORQUE],
        )
        return cap, 0.0
    return clutch.capacity(clutch_pedal, p[P.CLUTCH_MAX_TORQUE]), clutch_pedal


@jit_inline
def matched_speeds(p, w_e, w_in, cap, dt):
    """The automatic clutch closes the slip within this step (its capacity against the
    engine's inertia): it is locked from the step's start, not after a step of full
    clutch torque (which jolts the car at the end of a shift)."""
    return cap > 0.0 and w_in >= 0.0 and abs(w_e - w_in) * p[P.ENGINE_INERTIA] <= dt * cap


# ---- the thesis variant's longitudinal model ---------------------------------------------------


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
        t_in, ratio_of(p, gear), p[P.ETA], False, p[P.FINAL_DRIVE], p[P.WHEEL_RADIUS]
    )


@jit_inline
def longitudinal_motion(p, stuck, vx, cos_d, f_trac, grade, drag, friction_cap, dt):
    """u' with stiction (docs/reference/equations.md#longitudinal-motion): m u' = F_x1 cos d + F_x2 - R,
    the friction elements (brakes, rolling resistance) holding a car at rest up to ``friction_cap``.
    Returns (udot, vx_new, stuck_new, friction force)."""
    mass = p[P.MASS]
    sgn_u = _sign(vx)
    f_nonfric = (
        (f_trac if p[P.DRIVEN_REAR] > 0.5 else f_trac * cos_d)
        - resistance.grade_force(mass, p[P.GRAVITY], grade)
        - sgn_u * drag
    )
    if stuck:
        if abs(f_nonfric) <= friction_cap:
            return 0.0, 0.0, True, -f_nonfric
        fric = -_sign(f_nonfric) * friction_cap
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


# ---- engine mode, lateral motion (both models) -----------------------------------------------


@jit_inline
def engine_mode_phase(p, engine_mode, crank_time, w_e, w_e_new, gov_at_limit, mode, dt, turned=False):
    """Stall, starter and engine rest (docs/reference/equations.md#engine): (engine_mode, crank_time, w_e_new).

    ``turned``: an engaged clutch is turning the engine (the wheel model), so an engine
    that is off and slow is not set at rest."""
    if w_e_new < 0.0:
        w_e_new = 0.0
    if p[P.F_ENGINE_DYNAMIC] <= 0.5:
        return engine_mode, crank_time, w_e_new
    if engine_mode == ENGINE_RUNNING and engine.is_stalling(w_e, p[P.STALL_SPEED], gov_at_limit):
        engine_mode = ENGINE_OFF
    elif engine_mode == ENGINE_CRANKING:
        crank_time += dt
        if w_e_new >= 0.95 * p[P.IDLE_SPEED]:
            engine_mode = ENGINE_RUNNING
        elif crank_time >= CRANK_TIME_LIMIT:
            engine_mode = ENGINE_RUNNING if w_e_new > p[P.STALL_SPEED] else ENGINE_OFF
    if engine_mode == ENGINE_OFF and mode != CLUTCH_LOCKED and w_e_new < ENGINE_REST_SPEED and not turned:
        w_e_new = 0.0
    return engine_mode, crank_time, w_e_new


@jit_inline
def restart_phase(p, engine_mode, w_e, w_e_before, key_on):
    """An engine that is off, ignition on, fires once it is turned at its start speed: by
    the wheels through the clutch (a bump start) or still turning when the key comes back
    (docs/model.md "Engine restarts"). Not on the step it stalled in (``w_e_before`` is
    the engine speed the step started from, for the stall criterion)."""
    if engine_mode != ENGINE_OFF or p[P.F_ENGINE_DYNAMIC] <= 0.5:
        return engine_mode
    w_start = engine.start_speed(p[P.STALL_SPEED], p[P.IDLE_SPEED])
    if engine.fires_when_turned(key_on, w_e, w_start) and w_e_before >= w_start:
        return ENGINE_RUNNING
    return engine_mode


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


# ---- outputs and integration ---------------------------------------------------------------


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


# ---- the thesis variant's step ----------------------------------------------------------------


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
    ratio = ratio_of(p, gear)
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


# ---- the default variant: wheels that spin and slip ---------------------------------------


@jit_inline
def service_torques(p, fz1, fz2, pressure):
    """Each axle's service-brake torque [N m] at ``pressure`` (0..1 of full line pressure:
    the pedal, or the TCS's share): T_max * pressure from the vehicle file's brake torques,
    or, for a file without them, the report's rule mu_b F_z * pressure * r (docs/model.md,
    "Brakes as torques")."""
    if p[P.BRAKE_TORQUE_F] > 0.0:
        return (
            brakes.service_brake_torque(p[P.BRAKE_TORQUE_F], pressure),
            brakes.service_brake_torque(p[P.BRAKE_TORQUE_R], pressure),
        )
    r = p[P.WHEEL_RADIUS]
    return (
        brakes.service_brake_demand(p[P.BRAKE_F], fz1, pressure) * r,
        brakes.service_brake_demand(p[P.BRAKE_R], fz2, pressure) * r,
    )


@jit_inline
def friction_torques(p, u, src, fz1, fz2, vx):
    """Friction torque capacity of each axle's wheels [N m]: service brake (times the ABS
    factor), handbrake (rear), the traction control's brake on the driven axle (the same
    axle capacity at the TCS's pressure) and rolling resistance; and the brake force shown
    [N]. All pass through the wheels' friction torque, which opposes their spin and never
    does positive work."""
    r = p[P.WHEEL_RADIUS]
    sb1, sb2 = service_torques(p, fz1, fz2, u[U.BRAKE_PEDAL])
    tb1 = sb1 * src[S.ABS_FRONT]
    tb2 = sb2 * src[S.ABS_REAR]
    thb = brakes.handbrake_demand(p[P.HANDBRAKE], fz2, u[U.HANDBRAKE]) * r
    f_roll = resistance.rolling_coefficient(p[P.F0], p[P.K_ROLL], vx) * r
    t1 = tb1 + f_roll * fz1
    t2 = tb2 + thb + f_roll * fz2
    t_tcs = 0.0
    if src[S.TCS_BRAKE] > 0.0:
        tcs1, tcs2 = service_torques(p, fz1, fz2, src[S.TCS_BRAKE])
        if p[P.DRIVEN_REAR] > 0.5:
            t_tcs = tcs2
            t2 += t_tcs
        else:
            t_tcs = tcs1
            t1 += t_tcs
    return t1, t2, (tb1 + tb2 + thb + t_tcs) / r


@jit_inline
def slip_damping(p, i, v_cx, inertia):
    """(d, d_c) [s/m] of axle ``i`` at the patch speed ``v_cx``: the low-speed damping plus the
    carcass damper, and the carcass damper alone (physics/wheels.py, docs/model.md "Carcass
    damping"). The tyre formula sees kappa_eff = (kappa' + d (omega r - v_cx)) / (1 + d_c |v_cx|).
    ``inertia`` [kg m^2] is what turns with the wheels in this step (the wheels alone, or with
    the engine through a locked clutch): the damper is sized for the mode that is on the
    carcass spring, so a locked driveline does not shunt on it."""
    r = p[P.WHEEL_RADIUS]
    d_c = wheels.carcass_damping(inertia, r, p[P.SIGMA_F + i], p[P.C_KAPPA_F + i], CARCASS_ZETA)
    return wheels.low_speed_damping(v_cx, V_LOW, p[P.D_LOW_F + i]) + d_c, d_c


@jit_inline
def axle_slip_step(p, c, axle, slip, t_drive, inertia, dt):
    """One axle's wheel and tyre over the step (physics/wheels.py, PAC2002 forces).

    axle = (0 front / 1 rear, (F_z, lateral load transfer Delta F_z), patch speed v_cx, tan of
    the slip angle, friction capacity, road friction mu); one tyre of the axle carries
    F_z / 2 + Delta F_z, the other F_z / 2 - Delta F_z (docs/model.md "Limit balance");
    slip = (omega, kappa', kappa_eff, F_x) of the previous step.
    Returns (omega, kappa', kappa_eff, fx, fy, mz); mz is 0 on the rear."""
    i, (fz, dfz), v_cx, alpha, t_fric, mu = axle
    omega0, kappa0, keff0, fx_prev = slip
    o = (T.TYRE_FRONT if i == 0 else T.TYRE_REAR) * tab_width(c)
    r = p[P.WHEEL_RADIUS]
    c_kappa = p[P.C_KAPPA_F + i]
    sigma = p[P.SIGMA_F + i]
    k = wheels.secant_stiffness(fx_prev, keff0, c_kappa)
    d, d_c = slip_damping(p, i, v_cx, inertia)
    e = 1.0 + d_c * abs(v_cx)
    sigma_k = wheels.secant_relaxation_length(sigma, k, c_kappa)
    omega1, kappa1, locked, t_fr = wheels.wheel_step(
        omega0, kappa0, v_cx, r, inertia, t_drive, t_fric, k / e, d, sigma_k * e, dt
    )
    kappa1 = min(max(kappa1, -KAPPA_MAX), KAPPA_MAX)
    keff = (kappa1 + d * (omega1 * r - v_cx)) / e
    # the rear's aligning torque is in no output and no equation of the model
    fx, fy, mz = pac2002.axle_forces_split(keff, alpha, fz, dfz, mu, c, o, i == 0)
    omega = wheels.corrected_speed(omega0, omega1, locked, r, inertia, t_drive, t_fr, fx, dt)
    return omega, kappa1, keff, fx, fy, mz


@jit_inline
def tab_width(c):
    """Entries per row of the table array (the flattened ``tab``)."""
    return c.shape[0] // T.N


@jit_inline
def driven_axle_step(p, c, gear, mode, engine, axle, slip, dt):
    """Driven axle joined to the engine through clutch, gearbox and final drive (docs/reference/equations.md#clutch,
    docs/tyres.md): clutch locked, the engine's inertia is reflected onto the wheels; slipping, the
    clutch passes its capacity towards the slower side. engine = (t_e, cap, w_e).
    Returns (omega, kappa', kappa_eff, fx, fy, mz, w_e_new, mode)."""
    t_e, cap, w_e, engine_off = engine
    ratio = ratio_of(p, gear)
    i_fd = p[P.FINAL_DRIVE]
    i_total = ratio * i_fd
    j_e = p[P.ENGINE_INERTIA]
    j_axle = p[P.J_REAR] if axle[0] == 1 else p[P.J_FRONT]
    both_ways = p[P.F_EFFICIENCY_BOTH_WAYS] > 0.5
    if gear == 0 or cap <= 0.0:
        om, ka, ke, fx, fy, mz = axle_slip_step(p, c, axle, slip, 0.0, j_axle, dt)
        return om, ka, ke, fx, fy, mz, w_e + dt * engine_rate(t_e, 0.0, j_e), CLUTCH_OPEN
    w_in = slip[0] * i_total
    if engine_off and w_e == 0.0 and mode != CLUTCH_LOCKED:
        standing = standing_engine_step(p, c, cap, i_total, axle, slip, j_axle, dt)
        if standing[0] * i_total <= 0.0 or cap <= p[P.BREAKAWAY]:
            return standing
        # the engine's breakaway cannot hold the turning wheels and the clutch passes more
        # than it: the engine breaks away and the slipping clutch turns it (a bump start)
        mode = CLUTCH_SLIPPING
    relock = True
    if mode == CLUTCH_LOCKED:
        t_drive = i_fd * gearbox.output_torque(t_e, ratio, p[P.ETA], both_ways)
        j_locked = j_axle + driveline.reflected_engine_inertia(j_e, i_total)
        om, ka, ke, fx, fy, mz = axle_slip_step(p, c, axle, slip, t_drive, j_locked, dt)
        if engine_off and (w_e == 0.0 or om * slip[0] <= 0.0):
            # an engine that is off and stands, or stops with the wheels within the step, holds
            # them with its breakaway torque (static friction: while it turns, only its drag)
            i, fz, v_cx, tan_a, t_fric, mu = axle
            locked_axle = (i, fz, v_cx, tan_a, t_fric + min(cap, p[P.BREAKAWAY]) * abs(i_total), mu)
            om, ka, ke, fx, fy, mz = axle_slip_step(p, c, locked_axle, slip, t_drive, j_locked, dt)
        w_new = om * i_total
        t_needed = t_e - j_e * (w_new - w_e) / dt
        if clutch.stays_locked(t_needed, cap) and w_new >= 0.0:
            return om, ka, ke, fx, fy, mz, w_new, CLUTCH_LOCKED
        if engine_off and w_new < 0.0:
            # the engine, off, stops within the step rather than turn backwards: from then on
            # it stands, and the clutch passes its breakaway (a friction on the wheels), not
            # the clutch's whole capacity against an engine that cannot give it
            return standing_engine_step(p, c, cap, i_total, axle, slip, j_axle, dt)
        t_cl = cap if t_needed > 0.0 else -cap
        relock = False
    else:
        t_cl = clutch.slipping_torque(cap, w_e, w_in)
    t_drive = i_fd * gearbox.output_torque(t_cl, ratio, p[P.ETA], both_ways)
    om, ka, ke, fx, fy, mz = axle_slip_step(p, c, axle, slip, t_drive, j_axle, dt)
    w_e_new = max(w_e + dt * engine_rate(t_e, t_cl, j_e), 0.0)
    w_in_new = om * i_total
    if relock and clutch.locks(w_e - w_in, w_e_new - w_in_new) and w_in_new >= 0.0:
        # The slip closes within the step. The clutch is internal to engine and wheels, so
        # they lock at one speed with their angular momentum kept: the step is taken locked
        # from the momentum-weighted speed, when the torque the clutch passes for it is
        # within its capacity (the engine then moves by no more than its torques allow);
        # else at the wheels' speed, as the slipping step found it.
        j_r = driveline.reflected_engine_inertia(j_e, i_total)
        om_joined = (j_axle * slip[0] + j_r * w_e / i_total) / (j_axle + j_r)
        t_drive = i_fd * gearbox.output_torque(t_e, ratio, p[P.ETA], both_ways)
        joined = (om_joined, slip[1], slip[2], slip[3])
        om_l, ka_l, ke_l, fx_l, fy_l, mz_l = axle_slip_step(p, c, axle, joined, t_drive, j_axle + j_r, dt)
        w_lock = om_l * i_total
        if abs(t_e - j_e * (w_lock - w_e) / dt) <= cap and w_lock >= 0.0:
            return om_l, ka_l, ke_l, fx_l, fy_l, mz_l, w_lock, CLUTCH_LOCKED
        return om, ka, ke, fx, fy, mz, w_in_new, CLUTCH_LOCKED
    return om, ka, ke, fx, fy, mz, w_e_new, CLUTCH_SLIPPING


@jit_inline
def standing_engine_step(p, c, cap, i_total, axle, slip, j_axle, dt):
    """Driven axle on a standing engine that is off, in gear, the clutch engaged: the engine is
    a friction element on the wheels, what the clutch or its breakaway passes, whichever is
    less, through the gears; it does not turn backwards. Locked while the wheels stand, else
    slipping. Returns driven_axle_step's tuple with the engine at 0."""
    i, fz, v_cx, tan_a, t_fric, mu = axle
    held = (i, fz, v_cx, tan_a, t_fric + min(cap, p[P.BREAKAWAY]) * abs(i_total), mu)
    om, ka, ke, fx, fy, mz = axle_slip_step(p, c, held, slip, 0.0, j_axle, dt)
    return om, ka, ke, fx, fy, mz, 0.0, CLUTCH_LOCKED if om == 0.0 else CLUTCH_SLIPPING


@jit_inline
def engine_rate(t_e, t_cl, j_e):
    """omega_e' of the engine [rad/s^2] (docs/reference/equations.md#engine)."""
    return engine.engine_speed_rate(t_e, t_cl, j_e)


@jit_inline
def aid_factor(factor, slip, target, gain, down_rate, up_rate, engaged, dt):
    """Driver-aid factor 0..1 (ABS brake torque, TCS engine torque): it changes at
    gain (target - |slip|) / target [1/s], limited to -down_rate ... up_rate (the
    pressure or torque rates an actuator manages); 1 when the aid is not engaged."""
    if not engaged:
        return 1.0
    rate = gain * (target - abs(slip)) / target
    rate = min(max(rate, -down_rate), up_rate)
    return min(max(factor + rate * dt, 0.0), 1.0)


@jit_inline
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


@jit_inline
def stall_floor(p, w_e):
    """Least engine-torque factor the TCS leaves [0..1]: 0 above TCS_STALL_GUARD x idle,
    rising linearly to 1 (the driver's full demand) at idle, so a cut cannot take the engine
    below idle while the locked driveline and the tyres' transient slip still pull it down."""
    w_idle = p[P.IDLE_SPEED]
    w_guard = TCS_STALL_GUARD * w_idle
    return min(max((w_guard - w_e) / (w_guard - w_idle), 0.0), 1.0)


@jit_inline
def driver_aids(p, u, src, keffs, slips_prev, closed, speed, dt):
    """ABS per axle from the wheels' measured (kinematic) slips ``keffs``; traction control on
    the driven axle from its measured slip (docs/model.md, "TCS"): a brake
    intervention, and an engine-torque cut while the driveline is ``closed`` (the clutch does
    not slip: only then does engine torque reach the wheels), both guarded against stalling
    the engine. ``slips_prev``: the measured slips at the step's start. New (abs_front,
    abs_rear, tcs, tcs_brake)."""
    braking = u[U.BRAKE_PEDAL] > 0.0 and p[P.ABS_ON] > 0.5 and speed > ABS_MIN_SPEED
    mu1, mu2 = road_friction_phase(p, u)  # the tyres' peak slip shrinks with the road's mu
    k1 = p[P.KAPPA_PEAK_F] * mu1
    k2 = p[P.KAPPA_PEAK_R] * mu2
    rates = (ABS_GAIN, ABS_RELEASE_RATE, ABS_APPLY_RATE)
    abs1 = aid_factor(src[S.ABS_FRONT], min(keffs[0], 0.0), ABS_TARGET * k1, *rates, braking, dt)
    abs2 = aid_factor(src[S.ABS_REAR], min(keffs[1], 0.0), ABS_TARGET * k2, *rates, braking, dt)
    driven_rear = p[P.DRIVEN_REAR] > 0.5
    kd = k2 if driven_rear else k1
    slip = max(keffs[1] if driven_rear else keffs[0], 0.0)
    slip_prev = max(slips_prev[1] if driven_rear else slips_prev[0], 0.0)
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
    return abs1, abs2, tcs, pressure


@jit_inline
def wheel_slip_angles(p, vx, vy, yaw_rate, delta, dt):
    """Patch velocities and slip angles of the default variant (docs/reference/equations.md#slip-angles), the floor from
    the PAC2002 cornering stiffness: (tan alpha1, tan alpha2, v_cx front, v_cx rear)."""
    a = p[P.CG_A]
    b = p[P.CG_B]
    vfx, vfy = tyre.front_patch_velocity(vx, vy, yaw_rate, a, delta)
    vrx, vry = tyre.rear_patch_velocity(vx, vy, yaw_rate, b)
    floor1 = tyre.patch_speed_floor(p[P.C_ALPHA_F], dt, p[P.MASS], p[P.YAW_INERTIA], a)
    floor2 = tyre.patch_speed_floor(p[P.C_ALPHA_R], dt, p[P.MASS], p[P.YAW_INERTIA], b)
    v1 = max(abs(vfx), floor1)
    v2 = max(abs(vrx), floor2)
    return (-vfy / v1, -vry / v2), (vfx, vrx), (v1, v2)


#: Least lateral relaxation length [m] (an axle whose tyres have lifted carries nothing).
SIGMA_ALPHA_MIN = 0.02


@jit_inline
def lateral_relaxation_phase(p, c, src, fys, fxs, tans, v_effs, loads, mus, dt):
    """The axles' transient side forces after the step (docs/tyres.md "Transient forces"):
    each lags the PAC2002 force at the kinematic slip ``fys`` on the relaxation length
    sigma_alpha of the axle's load, scaled by the secant stiffness F_y / (C_alpha tan alpha)
    as the longitudinal one is (physics/wheels.py), and above that force stays within what the
    road holds beside F_x. loads = ((F_z, Delta F_z) front, rear). Returns ((front, rear) of
    the step, (front, rear) after it: the next state)."""
    w = tab_width(c)
    front = (src[S.FY_FRONT], fys[0], fxs[0], tans[0], v_effs[0])
    rear = (src[S.FY_REAR], fys[1], fxs[1], tans[1], v_effs[1])
    f1 = lateral_lag_axle(p, c, T.TYRE_FRONT * w, 0, front, loads[0], mus[0], dt)
    f2 = lateral_lag_axle(p, c, T.TYRE_REAR * w, 1, rear, loads[1], mus[1], dt)
    return (f1[0], f2[0]), (f1[1], f2[1])


@jit_inline
def lateral_lag_axle(p, c, o, i, forces, load, mu, dt):
    """(force of the step, force after it) of one axle's transient side force
    (lateral_relaxation_phase); forces = (F_y at the step's start, F_y at the kinematic slip,
    F_x, tan alpha, v_eff)."""
    fy0, fy_ss, fx, tan_a, v_eff = forces
    fz, dfz = load
    sigma = max(pac2002.lateral_relaxation_length(fz, c, o), SIGMA_ALPHA_MIN)
    c_alpha = p[P.C_ALPHA_F + i]
    ratio = 1.0
    if abs(tan_a) > 1e-9:
        ratio = min(max(fy_ss / (c_alpha * tan_a), wheels.SECANT_RATIO_MIN), 1.0)
    end, fy = wheels.relaxation_lag(fy0, fy_ss, v_eff, sigma * ratio, dt)
    if abs(end) <= abs(fy_ss) and abs(fy) <= abs(fy_ss):
        return fy, end  # no more than the tyre gives at its slip: within the road's grip
    peak = pac2002.axle_lateral_peak(fz, dfz, mu, c, o)
    cap = math.sqrt(max(peak * peak - fx * fx, 0.0))
    return min(max(fy, -cap), cap), min(max(end, -cap), cap)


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
        - _sign(vx) * drag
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
        extra = min(cap, p[P.BREAKAWAY]) * abs(ratio_of(p, gear) * p[P.FINAL_DRIVE])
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
        j_e = driveline.reflected_engine_inertia(p[P.ENGINE_INERTIA], ratio_of(p, gear) * p[P.FINAL_DRIVE])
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
def wheel_axles_phase(p, c, src, gear, mode, engine_in, axle1, axle2, dt):
    """Both axles' wheels and tyres over the step, the driven one joined to the engine
    (:func:`driven_axle_step`): ((omega, kappa', kappa_eff, F_x, F_y) front, the same rear,
    front M_z, new engine speed, clutch mode)."""
    slip1, sk1 = slip_at_start(p, src, 0, axle1[2])
    slip2, sk2 = slip_at_start(p, src, 1, axle2[2])
    if p[P.DRIVEN_REAR] > 0.5:
        om1, ka1, ke1, fx1, fy1, mz1 = axle_slip_step(p, c, axle1, slip1, 0.0, p[P.J_FRONT], dt)
        om2, ka2, ke2, fx2, fy2, _, w_e_new, mode = driven_axle_step(p, c, gear, mode, engine_in, axle2, slip2, dt)
    else:
        om1, ka1, ke1, fx1, fy1, mz1, w_e_new, mode = driven_axle_step(p, c, gear, mode, engine_in, axle1, slip1, dt)
        om2, ka2, ke2, fx2, fy2, _ = axle_slip_step(p, c, axle2, slip2, 0.0, p[P.J_REAR], dt)
    return (om1, ka1, ke1, fx1, fy1), (om2, ka2, ke2, fx2, fy2), mz1, w_e_new, mode, (sk1, sk2)


@jit_inline
def slip_at_start(p, src, i, v_cx):
    """Axle ``i``'s (omega, kappa', kappa_eff, F_x) the step starts from, kappa' unwound at its
    carcass deflection (physics/wheels.py ``unwound_slip``), and the secant relaxation length
    sigma k / C_kappa of the step (axle_slip_step integrates with it)."""
    omega = src[S.OMEGA_FRONT + i]
    c_kappa = p[P.C_KAPPA_F + i]
    k = wheels.secant_stiffness(src[S.FX_FRONT + i], src[S.KEFF_FRONT + i], c_kappa)
    sigma_k = wheels.secant_relaxation_length(p[P.SIGMA_F + i], k, c_kappa)
    v_slip = omega * p[P.WHEEL_RADIUS] - v_cx
    kappa = wheels.unwound_slip(src[S.KAPPA_FRONT + i], src[S.SIGMA_KAPPA_FRONT + i], sigma_k, v_slip)
    return (omega, kappa, src[S.KEFF_FRONT + i], src[S.FX_FRONT + i]), sigma_k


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
def sensed_slips(p, src, om1, om2, vfx, vrx):
    """What a wheel-speed sensor gives the driver aids: each wheel's kinematic slip after the
    step and at its start, ((front, rear), (front, rear))."""
    r_w = p[P.WHEEL_RADIUS]
    after = ((om1 * r_w - vfx) / max(abs(vfx), 1.0), (om2 * r_w - vrx) / max(abs(vrx), 1.0))
    before_f = (src[S.OMEGA_FRONT] * r_w - vfx) / max(abs(vfx), 1.0)
    return after, (before_f, (src[S.OMEGA_REAR] * r_w - vrx) / max(abs(vrx), 1.0))


@jit_inline
def upshift_phase(p, tab, src, gear, t_request, w_e, w_in, shift_timer, dt):
    """An automatic upshift of the wheel model, clutch to clutch (:mod:`physics.shifts`):
    (t_e, cap, the engine speed the clutch sees, the clutch mode, the gear whose ratio joins
    engine and wheels this step, whether the shift ends this step).

    Torque phase (``shift_timer`` above ``inertia_phase_s``): the engine still locked to the
    old gear, the old gear's driveline passing the torque share the on-coming clutch has not
    yet taken; inertia phase: the new gear's clutch slipping at the driver's torque, the
    engine's torque cut by what brings it to the new gear's speed when the timer runs out;
    it ends when the clutch locks on matched speeds."""
    t_torque = shift_timer - p[P.INERTIA_PHASE]
    if t_torque > 0.0 and gear >= 2:
        progress = 1.0 - t_torque / p[P.TORQUE_PHASE]
        t_e = shifts.torque_phase_torque(t_request, progress, ratio_of(p, gear - 1), ratio_of(p, gear))
        mode_old = int(src[S.CLUTCH_MODE])
        return t_e, p[P.CLUTCH_MAX_TORQUE], w_e, mode_old, gear - 1, False
    t_min, _ = engine_torque_phase(p, tab, w_e, ENGINE_RUNNING, 0.0)
    cap, t_e = shifts.inertia_phase(t_request, t_min, w_e - w_in, p[P.ENGINE_INERTIA], max(shift_timer, dt))
    if matched_speeds(p, w_e, w_in, cap, dt):
        return t_request, p[P.CLUTCH_MAX_TORQUE], w_in, CLUTCH_LOCKED, gear, True
    return t_e, cap, w_e, CLUTCH_SLIPPING, gear, False


@jit_inline
def wheel_engine_phase(p, tab, src, u, gearbox_in, upshift, shift_timer, dt):
    """The engine and clutch at the step's start: what the driven axle is joined to.

    Engine torque (the TCS factor on the pedal, the downshift flare), clutch capacity, and the
    automatic's clutch locking on matched speeds (docs/reference/equations.md#engine, #clutch),
    which ends a downshift as soon as the flare has brought the engine to the new gear's speed;
    an automatic upshift in its phases (:func:`upshift_phase`). gearbox_in = (gear, clutch
    mode, engine mode, automatic, shift interrupted). Returns ((t_e, cap, the engine speed
    the clutch sees, engine off), governor at its limit, mode, the gear whose ratio joins
    engine and wheels, whether the shift ends this step, the engine's own torque)."""
    gear, mode, engine_mode, automatic, interrupted = gearbox_in
    w_e = src[S.ENGINE_SPEED]
    pedal = u[U.THROTTLE_PEDAL] * src[S.TCS]
    omega_driven = src[S.OMEGA_REAR] if p[P.DRIVEN_REAR] > 0.5 else src[S.OMEGA_FRONT]
    w_in = omega_driven * ratio_of(p, gear) * p[P.FINAL_DRIVE]
    if upshift:
        t_req, gov_at_limit = engine_torque_phase(p, tab, w_e, engine_mode, pedal)
        phase = upshift_phase(p, tab, src, gear, t_req, w_e, w_in, shift_timer, dt)
        t_e, cap, w_e_joined, mode, gear_step, ends = phase
        shown = t_req if gear_step != gear else t_e  # in the torque phase the engine gives it all
        return (t_e, cap, w_e_joined, False), gov_at_limit, mode, gear_step, ends, shown
    ends = False
    if interrupted and gear >= 1 and engine_mode == ENGINE_RUNNING:
        # a downshift ends once the flare has matched the speeds (the clutch then closes
        # on a gap a tenth of what the flare's full-load torque closes in a step): drive is back
        ends = matched_speeds(p, w_e, w_in, FLARE_MATCH * full_load_torque_at(p, tab, w_e), dt)
        interrupted = not ends
    throttle = 0.0 if interrupted else pedal
    t_e, gov_at_limit = engine_torque_phase(p, tab, w_e, engine_mode, throttle)
    if interrupted and gear >= 1 and engine_mode == ENGINE_RUNNING:
        t_e = shift_flare_phase(p, tab, t_e, w_e, w_in, dt)
    cap, _ = clutch_capacity_phase(p, automatic, interrupted, u[U.CLUTCH_PEDAL], w_e, mode)
    w_e_joined = w_e  # the engine speed the clutch sees: the input speed once locked
    if automatic and gear >= 1 and mode != CLUTCH_LOCKED and matched_speeds(p, w_e, w_in, cap, dt):
        mode = CLUTCH_LOCKED
        w_e_joined = w_in
    return (t_e, cap, w_e_joined, engine_mode == ENGINE_OFF), gov_at_limit, mode, gear, ends, t_e


@jit_inline
def upshift_running(p, src, gearbox_in, shift_timer):
    """Whether an automatic upshift's phases run this step (wheel model, engine running):
    one that starts now (the gear one up, the shift timer set), or one under way in the
    same gear."""
    gear, _, engine_mode, automatic, _ = gearbox_in
    if p[P.F_WHEELS] <= 0.5 or not automatic or engine_mode != ENGINE_RUNNING or gear < 2:
        return False
    old = int(src[S.GEAR])
    if gear == old + 1 and shift_timer > 0.0 and src[S.SHIFT_TIMER] <= 0.0:
        return True
    return src[S.UPSHIFT] > 0.5 and gear == old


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


@jit_inline
def lateral_transfers(p, fy_prev):
    """(Delta F_z front, rear) [N] from the tyres' side force of the previous step, as the
    longitudinal transfer uses the previous a_x (physics/load_transfer.py, docs/model.md
    "Limit balance")."""
    h = p[P.CG_H]
    share = p[P.ROLL_SHARE_F]
    d1 = load_transfer.axle_transfer(fy_prev, h, share, p[P.TRACK_F])
    d2 = load_transfer.axle_transfer(fy_prev, h, 1.0 - share, p[P.TRACK_R])
    return d1, d2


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


@jit_inline
def vehicle_step(p, tab, x0, x, u, dt, y):
    """Advance ``x`` by one step ``dt``; ``y`` gets the outputs of the current row. For a
    caller that steps once per call; a loop flattens the table once, for :func:`vehicle_step_flat`."""
    if p[P.F_WHEELS] > 0.5:
        evaluate_wheels(p, tab, tab.reshape(tab.size), x0, x, u, dt, y, True)
    else:
        evaluate(p, tab, x0, x, u, dt, y, True)


@jit_inline
def vehicle_step_flat(p, tab, c, x0, x, u, dt, y):
    """:func:`vehicle_step` with ``c`` = ``tab.reshape(tab.size)`` (a view) from the caller: the
    table as one row, where the PAC2002 coefficients are read at offsets. A reshape is a call
    into numba's runtime, so a loop makes it once rather than every step."""
    if p[P.F_WHEELS] > 0.5:
        evaluate_wheels(p, tab, c, x0, x, u, dt, y, True)
    else:
        evaluate(p, tab, x0, x, u, dt, y, True)


@jit_inline
def vehicle_outputs(p, tab, x0, x, u, dt, y):
    """The outputs row of state ``x`` under inputs ``u``, leaving ``x`` as it is."""
    if p[P.F_WHEELS] > 0.5:
        evaluate_wheels(p, tab, tab.reshape(tab.size), x0, x, u, dt, y, False)
    else:
        evaluate(p, tab, x0, x, u, dt, y, False)
