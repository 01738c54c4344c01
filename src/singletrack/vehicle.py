"""One vehicle step: the subsystems wired in the order power flows.

``vehicle_step(p, tab, x0, x, u, dt, y)`` advances the state ``x`` (index
``S``) by one fixed step ``dt`` under the cockpit inputs ``u`` (index ``U``)
and writes the outputs of the *current* row into ``y`` (index ``Y``, SI units).
Everything the car remembers is in ``x``; ``x0`` is the state a reset returns to.

Order, as the report's block diagram: events (reset, key, gear) -> road ->
steering -> axle loads -> engine -> clutch -> gearbox -> final drive and
traction -> brakes -> tyres -> longitudinal motion with stiction -> lateral and
yaw motion -> position.

Integration is semi-implicit (symplectic) Euler: velocities and engine speed
are advanced with the forces at t_k, then positions with the new velocities
(heading at the midpoint). One force evaluation per step; discrete modes
(clutch locked/slipping, tyre spinning, car held at rest) are decided at the
step boundary by trying them in a fixed order and keeping the first
consistent one.
"""

import math

from ._jit import jit
from .params import P, T
from .physics import brakes, clutch, engine, final_drive, gearbox, lateral, position, resistance, road, tyre
from .signals import (
    CLUTCH_LOCKED,
    CLUTCH_OPEN,
    CLUTCH_SLIPPING,
    CLUTCH_TYRE_SLIP,
    ENGINE_CRANKING,
    ENGINE_OFF,
    ENGINE_RUNNING,
    S,
    U,
    Y,
)

#: The starter brings the engine to idle within this time or the start fails [s].
CRANK_TIME_LIMIT = 0.5
#: A key start needs the clutch pedal at least this far down (or neutral).
CLUTCH_PRESSED = 0.9
#: Below this an engine that is off is at rest [rad/s].
ENGINE_REST_SPEED = 0.5
#: A car held at rest whose v [m/s] and r [rad/s] are below this is set exactly at rest.
REST_SNAP = 1e-4


@jit
def ratio_of(p, gear):
    """Signed gearbox ratio of a gear -1 ... 6 (0 for neutral)."""
    return p[P.RATIO_R + gear + 1]


@jit
def _sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@jit
def vehicle_step(p, tab, x0, x, u, dt, y):
    dynamic = p[P.F_ENGINE_DYNAMIC] > 0.5
    both_ways = p[P.F_EFFICIENCY_BOTH_WAYS] > 0.5

    # ---- events at the step boundary: reset, key, gear -------------------------
    reset = u[U.RESET_BUTTON] > 0.5
    if reset and x[S.RESET_PREV] < 0.5:
        steps = x[S.STEP_COUNT]
        for i in range(x.shape[0]):
            x[i] = x0[i]
        x[S.STEP_COUNT] = steps
        x[S.KEY_PREV] = x0[S.KEY_PREV]
    x[S.RESET_PREV] = 1.0 if reset else 0.0

    vx = x[S.VX]
    vy = x[S.VY]
    yaw_rate = x[S.YAW_RATE]
    radius = p[P.WHEEL_RADIUS]
    i_fd = p[P.FINAL_DRIVE]
    automatic = u[U.GEAR_TYPE_SWITCH] > 0.5
    throttle = u[U.THROTTLE_PEDAL]
    clutch_pedal = u[U.CLUTCH_PEDAL]
    gear = int(x[S.GEAR])
    clutch_mode = int(x[S.CLUTCH_MODE])
    shift_timer = x[S.SHIFT_TIMER]

    key = u[U.CONTACT_KEY] > 0.5
    engine_mode = int(x[S.ENGINE_MODE])
    crank_time = x[S.CRANK_TIME]
    if not dynamic:
        engine_mode = ENGINE_RUNNING if key else ENGINE_OFF
    elif not key:
        engine_mode = ENGINE_OFF
    elif x[S.KEY_PREV] < 0.5 and engine_mode == ENGINE_OFF:
        if automatic or gear == 0 or clutch_pedal >= CLUTCH_PRESSED:
            engine_mode = ENGINE_CRANKING
            crank_time = 0.0
    x[S.KEY_PREV] = 1.0 if key else 0.0

    wheel_to_engine = i_fd / radius  # engine-side speed per m/s and per unit gear ratio
    if automatic:
        selector = int(round(u[U.AUTOMATIC_GEAR]))
        if selector <= 0:
            requested = selector
        elif shift_timer > 0.0 and gear >= 1:
            requested = gear
        else:
            up, down = gearbox.shift_speeds(throttle, p[P.UP_LIGHT], p[P.UP_FULL], p[P.DOWN_LIGHT], p[P.DOWN_FULL])
            w_now = abs(vx * wheel_to_engine * ratio_of(p, gear)) if gear >= 1 else 0.0
            w_up = abs(vx * wheel_to_engine * ratio_of(p, gear + 1)) if 1 <= gear < 6 else 0.0
            w_down = abs(vx * wheel_to_engine * ratio_of(p, gear - 1)) if gear > 1 else 0.0
            requested = gearbox.automatic_gear_choice(gear, selector, w_now, w_up, w_down, up, down, p[P.MAX_SPEED])
    else:
        requested = int(round(u[U.MANUAL_GEAR_STICK]))
    if requested != gear:
        w_req = abs(vx * wheel_to_engine * ratio_of(p, requested))
        new_gear = requested if gearbox.gear_admissible(requested, vx, w_req, p[P.MAX_SPEED]) else 0
        if new_gear != gear:
            if automatic and gear >= 1 and new_gear >= 1:
                shift_timer = p[P.SHIFT_TIME]
            gear = new_gear
            clutch_mode = CLUTCH_SLIPPING if gear != 0 else CLUTCH_OPEN
    interrupted = automatic and shift_timer > 0.0
    throttle_eff = 0.0 if interrupted else throttle
    ratio = ratio_of(p, gear)
    i_total = ratio * i_fd

    # ---- road: grade, bank, vertical motion --------------------------------------
    z_fr = u[U.Z_FR]
    z_fl = u[U.Z_FL]
    z_rr = u[U.Z_RR]
    z_rl = u[U.Z_RL]
    a = p[P.CG_A]
    b = p[P.CG_B]
    L = p[P.WHEELBASE]
    grade = road.grade_angle(z_fr, z_fl, z_rr, z_rl, L)
    bank = road.bank_angle(z_fr, z_fl, z_rr, z_rl, p[P.TRACK_F], p[P.TRACK_R])
    z_cg = road.cg_height(z_fr, z_fl, z_rr, z_rl, a, b)
    if x[S.ROAD_INIT] < 0.5:
        x[S.ZCG_F] = z_cg
        x[S.DZCG_F] = 0.0
        x[S.PITCH_F] = -grade
        x[S.DPITCH_F] = 0.0
        x[S.ROLL_F] = bank
        x[S.DROLL_F] = 0.0
        x[S.ROAD_INIT] = 1.0
    tau_road = road.filter_time_constant(dt)
    vz, az, zf, dzf = road.filtered_derivatives(z_cg, x[S.ZCG_F], x[S.DZCG_F], tau_road, dt)
    pitch_rate, pitch_acc, pf, dpf = road.filtered_derivatives(-grade, x[S.PITCH_F], x[S.DPITCH_F], tau_road, dt)
    roll_rate, roll_acc, rf, drf = road.filtered_derivatives(bank, x[S.ROLL_F], x[S.DROLL_F], tau_road, dt)
    x[S.ZCG_F] = zf
    x[S.DZCG_F] = dzf
    x[S.PITCH_F] = pf
    x[S.DPITCH_F] = dpf
    x[S.ROLL_F] = rf
    x[S.DROLL_F] = drf

    # ---- steering ------------------------------------------------------------------
    delta = u[U.STEERING_WHEEL] * p[P.DELTA_MAX]

    # ---- axle loads (a_x of the previous step breaks the algebraic loop) ------------
    mass = p[P.MASS]
    g = p[P.GRAVITY]
    rho = p[P.AIR_DENSITY]
    area = p[P.FRONTAL_AREA]
    full_loads = p[P.F_FULL_LOADS] > 0.5
    lift = resistance.aero_lift(rho, area, p[P.CZ], vx)
    drag = resistance.aero_drag(rho, area, p[P.CX], vx)
    if full_loads:
        fz1, fz2 = brakes.axle_loads(
            mass,
            g,
            a,
            b,
            p[P.CG_H],
            x[S.AX_PREV],
            grade,
            bank,
            lift,
            resistance.aero_pitch_moment(rho, area, L, p[P.CMY], vx),
        )
    else:
        fz1, fz2 = brakes.axle_loads(mass, g, a, b, p[P.CG_H], x[S.AX_PREV], 0.0, 0.0, 0.0, 0.0)
    fz1 = max(fz1, 0.0)
    fz2 = max(fz2, 0.0)
    mu = p[P.MU]
    limit1 = mu * fz1
    limit2 = mu * fz2
    driven_rear = p[P.DRIVEN_REAR] > 0.5
    limit_driven = limit2 if driven_rear else limit1

    # ---- engine --------------------------------------------------------------------
    n_fl = int(p[P.N_FULL_LOAD])
    n_dr = int(p[P.N_DRAG])
    w_in = vx * wheel_to_engine * ratio  # gearbox input speed the wheels impose
    if dynamic:
        w_e = x[S.ENGINE_SPEED]
    else:
        w_e = abs(w_in)
    t_max = engine.full_load_torque(
        w_e, tab, T.FULL_LOAD_SPEED, T.FULL_LOAD_TORQUE, n_fl, p[P.ZERO_SPEED_TORQUE], p[P.MAX_SPEED], p[P.FADE_WIDTH]
    )
    gov_at_limit = False
    if dynamic:
        t_drag = engine.drag_torque(w_e, tab, T.DRAG_SPEED, T.DRAG_TORQUE, n_dr)
        t_gov, gov_at_limit = engine.governor_torque(w_e, p[P.IDLE_SPEED], p[P.GOV_GAIN], t_max)
        if engine_mode == ENGINE_CRANKING:
            t_e = t_gov
        else:
            t_e = engine.engine_torque(engine_mode == ENGINE_RUNNING, throttle_eff, t_max, t_drag, t_gov)
    else:
        t_e = engine.driver_torque(throttle_eff, t_max, 0.0) if engine_mode == ENGINE_RUNNING else 0.0

    # ---- brakes ---------------------------------------------------------------------
    brake_pedal = u[U.BRAKE_PEDAL]
    demand1 = brakes.service_brake_demand(p[P.BRAKE_F], fz1, brake_pedal)
    demand2 = brakes.service_brake_demand(p[P.BRAKE_R], fz2, brake_pedal) + brakes.handbrake_demand(
        p[P.HANDBRAKE], fz2, u[U.HANDBRAKE]
    )
    fb1, locked1 = brakes.saturate(demand1, limit1)
    fb2, locked2 = brakes.saturate(demand2, limit2)
    locked1 = locked1 and demand1 > 0.0
    locked2 = locked2 and demand2 > 0.0
    driven_locked = locked2 if driven_rear else locked1

    # ---- clutch capacity ------------------------------------------------------------
    if automatic:
        if interrupted:
            cap = 0.0
            pedal_eff = 1.0
        else:
            cap = clutch.automatic_capacity(
                w_e,
                clutch_mode == CLUTCH_LOCKED,
                p[P.IDLE_SPEED],
                p[P.LAUNCH_SPEED],
                p[P.LAUNCH_TORQUE],
                p[P.CLUTCH_MAX_TORQUE],
            )
            pedal_eff = 0.0
    else:
        cap = clutch.capacity(clutch_pedal, p[P.CLUTCH_MAX_TORQUE])
        pedal_eff = clutch_pedal
    if driven_locked:
        w_in = 0.0

    # ---- tyre kinematics --------------------------------------------------------------
    vfx, vfy = tyre.front_patch_velocity(vx, vy, yaw_rate, a, delta)
    vrx, vry = tyre.rear_patch_velocity(vx, vy, yaw_rate, b)
    if p[P.F_EXACT_SLIP] > 0.5:
        on_load = p[P.F_LOAD_TYRE] > 0.5
        d1 = mu * (fz1 if on_load else mass * g * b / L)
        d2 = mu * (fz2 if on_load else mass * g * a / L)
        floor1 = tyre.patch_speed_floor(p[P.TF_B] * p[P.TF_C] * d1, dt, mass, p[P.YAW_INERTIA], a)
        floor2 = tyre.patch_speed_floor(p[P.TR_B] * p[P.TR_C] * d2, dt, mass, p[P.YAW_INERTIA], b)
        alpha1 = tyre.slip_angle_floored(vfx, vfy, floor1)
        alpha2 = tyre.slip_angle_floored(vrx, vry, floor2)
    else:
        u_eff = tyre.velocity_floor(vx, p[P.FLOOR_MIN], p[P.FLOOR_END])
        alpha1, alpha2 = tyre.slip_angles_small(vx, vy, yaw_rate, a, b, delta, u_eff)

    # ---- longitudinal: clutch/tyre modes x stiction, first consistent mode wins -------
    sgn_u = _sign(vx)
    stuck = x[S.STUCK] > 0.5 or vx == 0.0
    cos_d = math.cos(delta)
    sin_d = math.sin(delta)
    j_e = p[P.ENGINE_INERTIA]
    eta = p[P.ETA]
    traction_limited = p[P.F_TRACTION_LIMIT] > 0.5
    rot_inertia = p[P.F_ROT_INERTIA] > 0.5
    coupled = p[P.F_COUPLED] > 0.5
    speed = math.sqrt(vx * vx + vy * vy)
    if p[P.F_KIN_BLEND] > 0.5:
        w_blend = lateral.blend_weight(speed, p[P.KIN_BELOW], p[P.DYN_ABOVE])
    else:
        w_blend = 1.0

    if gear == 0:
        clutch_mode = CLUTCH_OPEN
    elif not dynamic:
        clutch_mode = CLUTCH_OPEN if pedal_eff >= 1.0 else (CLUTCH_SLIPPING if pedal_eff > 0.0 else CLUTCH_LOCKED)
    else:
        if clutch_mode == CLUTCH_OPEN:
            clutch_mode = CLUTCH_SLIPPING
        if driven_locked and clutch_mode != CLUTCH_SLIPPING:
            clutch_mode = CLUTCH_SLIPPING

    # Static rolling resistance and the friction capacity of each element along x.
    fz_total = resistance.total_normal_load(mass, g, grade, lift)
    roll = resistance.rolling_coefficient(p[P.F0], p[P.K_ROLL], vx) * max(fz_total, 0.0)
    if (locked1 or locked2) and fz1 + fz2 > 0.0:
        # A locked axle slides: its whole friction force is mu F_z (below), with no rolling
        # resistance on top, which would take it past the friction limit.
        roll *= ((0.0 if locked1 else fz1) + (0.0 if locked2 else fz2)) / (fz1 + fz2)
    s1x = 0.0
    s1y = 0.0
    s2x = 0.0
    s2y = 0.0
    if locked1:
        s1x, s1y = tyre.sliding_force(limit1, vfx, vfy)
        bx, by = lateral.front_force_body(s1x, s1y, delta)
        cap1 = abs(bx) if speed > 1e-9 else limit1
    else:
        cap1 = fb1 * cos_d
    if locked2:
        s2x, s2y = tyre.sliding_force(limit2, vrx, vry)
        cap2 = abs(s2x) if speed > 1e-9 else limit2
    else:
        cap2 = fb2
    friction_cap = cap1 + cap2 + roll

    # Lateral tyre forces, with the friction ellipse from the longitudinal demand.
    fz1_static = mass * g * b / L
    fz2_static = mass * g * a / L
    load_tyre = p[P.F_LOAD_TYRE] > 0.5
    ellipse = p[P.F_ELLIPSE] > 0.5
    d1_max = mu * (fz1 if load_tyre else fz1_static)
    d2_max = mu * (fz2 if load_tyre else fz2_static)

    fb_driven = fb2 if driven_rear else fb1
    brake_dir = -sgn_u  # the way the service brake pulls while the car moves
    fbe1 = fb1  # brake force each rolling axle can pass, wheel frame
    fbe2 = fb2
    t_cl = 0.0
    t_load = 0.0
    f_trac = 0.0
    m_app = mass
    udot = 0.0
    vx_new = vx
    stuck_new = False
    fy1 = 0.0
    fy2 = 0.0
    phi1 = 0.0
    fric_actual = 0.0
    spin_hint = 0.0  # direction the driveline pushes when the tyres start to spin in this step
    for attempt in range(4):
        # traction force at the driven axle and the apparent mass for this mode
        locked_mass = False
        if gear == 0 or driven_locked:
            f_trac = 0.0
        elif not dynamic:
            f_trac = final_drive.traction_force(
                final_drive.wheel_torque(
                    gearbox.output_torque(clutch.thesis_torque(pedal_eff, t_e), ratio, eta, False), i_fd
                ),
                radius,
            )
        elif clutch_mode == CLUTCH_LOCKED:
            f_trac = final_drive.traction_force(
                final_drive.wheel_torque(gearbox.output_torque(t_e, ratio, eta, both_ways), i_fd), radius
            )
            locked_mass = True
        elif clutch_mode == CLUTCH_TYRE_SLIP:
            v_wheel = w_e / wheel_to_engine / ratio
            spin_dir = _sign(v_wheel - vx)
            if spin_dir == 0.0:
                spin_dir = spin_hint
            f_trac = final_drive.traction_capacity(limit_driven, fb_driven, brake_dir, spin_dir) * spin_dir
            t_load = gearbox.input_torque_for(f_trac * radius / i_fd, ratio, eta, both_ways)
            if abs(t_load) > cap and attempt < 3:
                clutch_mode = CLUTCH_SLIPPING
                continue
        else:
            t_cl = clutch.slipping_torque(cap, w_e, w_in)
            f_trac = final_drive.traction_force(
                final_drive.wheel_torque(gearbox.output_torque(t_cl, ratio, eta, both_ways), i_fd), radius
            )
            if (
                traction_limited
                and attempt < 3
                and abs(f_trac) > final_drive.traction_capacity(limit_driven, fb_driven, brake_dir, _sign(f_trac))
            ):
                clutch_mode = CLUTCH_TYRE_SLIP
                spin_hint = _sign(f_trac)
                continue
        # Only wheels that roll with the road add their inertia to the body (SPEC 4.4): an axle
        # locked by its brakes does not turn, and driven wheels spinning on the road belong to
        # the driveline, not to the body.
        j_front = 0.0
        j_rear = 0.0
        if rot_inertia:
            j_front = 0.0 if locked1 else 0.5 * p[P.WHEEL_INERTIA_TOTAL]
            j_rear = 0.0 if locked2 else 0.5 * p[P.WHEEL_INERTIA_TOTAL]
            if clutch_mode == CLUTCH_TYRE_SLIP and dynamic and gear != 0 and not driven_locked:
                if driven_rear:
                    j_rear = 0.0
                else:
                    j_front = 0.0
            m_app = final_drive.apparent_mass(mass, j_front + j_rear, j_e, i_total, radius, locked_mass)
        else:
            m_app = mass

        # lateral forces of axles that roll (locked axles slide)
        fx1_est = -sgn_u * fb1 + (0.0 if driven_rear else f_trac)
        fx2_est = -sgn_u * fb2 + (f_trac if driven_rear else 0.0)
        if locked1:
            fy1 = s1y
        else:
            dy1 = tyre.ellipse_lateral_capacity(d1_max, fx1_est) if ellipse else d1_max
            fy1, phi1 = tyre.magic_formula(alpha1, p[P.TF_B], p[P.TF_C], dy1, p[P.TF_E])
        if locked2:
            fy2 = s2y
        else:
            dy2 = tyre.ellipse_lateral_capacity(d2_max, fx2_est) if ellipse else d2_max
            fy2, _ = tyre.magic_formula(alpha2, p[P.TR_B], p[P.TR_C], dy2, p[P.TR_E])

        # non-friction forces along x (SPEC 4.7: m_app u' - m v r = F_x1 cos d - F_y1 sin d + F_x2 - R)
        f_nonfric = (f_trac if driven_rear else f_trac * cos_d) - resistance.grade_force(mass, g, grade) - sgn_u * drag
        if coupled:
            f_nonfric += w_blend * (mass * vy * yaw_rate - fy1 * sin_d)
        if stuck:
            if ellipse:
                # At rest along x the lateral forces were given the whole ellipse (no F_x
                # estimate); static friction along x gets what they leave (a car sliding
                # sideways after a spin cannot also hold its brakes' full force).
                fbe1 = fb1 if locked1 else min(fb1, tyre.ellipse_lateral_capacity(d1_max, fy1))
                fbe2 = fb2 if locked2 else min(fb2, tyre.ellipse_lateral_capacity(d2_max, fy2))
                friction_cap = (cap1 if locked1 else fbe1 * cos_d) + (cap2 if locked2 else fbe2) + roll
            if abs(f_nonfric) <= friction_cap:
                udot = 0.0
                vx_new = 0.0
                stuck_new = True
                fric_actual = -f_nonfric
            else:
                direction = _sign(f_nonfric)
                fric_actual = -direction * friction_cap
                udot = (f_nonfric + fric_actual) / m_app
                vx_new = udot * dt
                stuck_new = False
        else:
            fric_actual = -sgn_u * friction_cap
            udot = (f_nonfric + fric_actual) / m_app
            vx_new = vx + udot * dt
            stuck_new = False
            if vx_new * vx <= 0.0 and abs(f_nonfric) <= friction_cap:
                vx_new = 0.0
                udot = -vx / dt
                fric_actual = udot * m_app - f_nonfric
                stuck_new = True

        # consistency of a locked clutch: torque within its static capacity, tyre within grip
        if dynamic and gear != 0 and clutch_mode == CLUTCH_LOCKED:
            w_in_new = vx_new * wheel_to_engine * ratio
            t_needed = t_e - j_e * wheel_to_engine * ratio * udot
            if (not clutch.stays_locked(t_needed, cap) or w_in_new < 0.0) and attempt < 3:
                clutch_mode = CLUTCH_SLIPPING
                continue
            f_tyre = final_drive.traction_force(
                final_drive.wheel_torque(gearbox.output_torque(t_needed, ratio, eta, both_ways), i_fd), radius
            )
            if (
                traction_limited
                and attempt < 3
                and abs(f_tyre) > final_drive.traction_capacity(limit_driven, fb_driven, brake_dir, _sign(f_tyre))
            ):
                clutch_mode = CLUTCH_TYRE_SLIP
                spin_hint = _sign(f_tyre)
                continue
            t_cl = t_needed
        break

    # ---- engine speed ------------------------------------------------------------------
    w_in_new = 0.0 if driven_locked else vx_new * wheel_to_engine * ratio
    if not dynamic:
        w_e_new = abs(w_in_new)
    elif gear != 0 and clutch_mode == CLUTCH_LOCKED:
        w_e_new = max(w_in_new, 0.0)
    elif gear != 0 and clutch_mode == CLUTCH_TYRE_SLIP:
        # the spinning driven wheels turn with the engine: their inertia is on its side
        j_spin = j_e + (0.5 * p[P.WHEEL_INERTIA_TOTAL] / (i_total * i_total) if rot_inertia else 0.0)
        w_e_new = w_e + dt * engine.engine_speed_rate(t_e, t_load, j_spin)
        t_cl = t_load
        # grip returns when the wheel speed reaches the road speed against the spin direction
        spin_dir = _sign(w_e - w_in) * _sign(ratio)
        if spin_dir == 0.0:
            spin_dir = spin_hint
        if spin_dir * (w_e_new - w_in_new) * _sign(ratio) <= 0.0:
            clutch_mode = CLUTCH_LOCKED
            w_e_new = w_in_new
    else:
        t_cl = clutch.slipping_torque(cap, w_e, w_in) if gear != 0 else 0.0
        w_e_new = w_e + dt * engine.engine_speed_rate(t_e, t_cl, j_e)
        if gear != 0 and cap > 1e-9 and clutch.locks(w_e - w_in, w_e_new - w_in_new) and w_in_new >= 0.0:
            clutch_mode = CLUTCH_LOCKED
            w_e_new = w_in_new
    if w_e_new < 0.0:
        w_e_new = 0.0
    if dynamic:
        if engine_mode == ENGINE_RUNNING and engine.is_stalling(w_e, p[P.STALL_SPEED], gov_at_limit):
            engine_mode = ENGINE_OFF
        elif engine_mode == ENGINE_CRANKING:
            crank_time += dt
            if w_e_new >= 0.95 * p[P.IDLE_SPEED]:
                engine_mode = ENGINE_RUNNING
            elif crank_time >= CRANK_TIME_LIMIT:
                engine_mode = ENGINE_RUNNING if w_e_new > p[P.STALL_SPEED] else ENGINE_OFF
        if engine_mode == ENGINE_OFF and clutch_mode != CLUTCH_LOCKED and w_e_new < ENGINE_REST_SPEED:
            w_e_new = 0.0

    # ---- tyre forces actually applied ------------------------------------------------------
    share = fric_actual / friction_cap if friction_cap > 0.0 else 0.0
    if locked1:
        if stuck_new or speed <= 1e-9:
            fx1 = share * limit1
        else:
            fx1 = s1x
    else:
        fx1 = share * fbe1
    if locked2:
        if stuck_new or speed <= 1e-9:
            fx2 = share * limit2
        else:
            fx2 = s2x
    else:
        fx2 = share * fbe2
    if driven_rear:
        fx2 += f_trac
    else:
        fx1 += f_trac
    if rot_inertia:
        # What reaches the road: the applied forces less what accelerates the rotating parts
        # (wheels rolling with the road, and the engine through a locked clutch), so that the
        # body alone obeys m u' - m v r = F_x1 cos d - F_y1 sin d + F_x2 - R (outputs, SPEC 3).
        r2 = radius * radius
        j_engine = j_e * i_total * i_total if locked_mass else 0.0
        fx1 -= (j_front + (0.0 if driven_rear else j_engine)) / r2 * udot
        fx2 -= (j_rear + (j_engine if driven_rear else 0.0)) / r2 * udot

    # ---- lateral and yaw motion with the low-speed kinematic blend ---------------------------
    fxb1, fyb1 = lateral.front_force_body(fx1, fy1, delta)
    gravity_lat = mass * g * math.sin(bank) if p[P.F_BANK] > 0.5 else 0.0
    vy_dot, r_dot = lateral.lateral_rates(mass, p[P.YAW_INERTIA], a, b, vx, yaw_rate, fyb1, fy2, gravity_lat)
    if w_blend < 1.0:
        tau_kin = max(2.0 * dt, 0.02)
        vy_kin, r_kin = lateral.kinematic_targets(vx, delta, L, b)
        dyn_v = w_blend * vy_dot
        dyn_r = w_blend * r_dot
        kin_v = (1.0 - w_blend) * lateral.relax_rate(vy_kin, vy, tau_kin)
        kin_r = (1.0 - w_blend) * lateral.relax_rate(r_kin, yaw_rate, tau_kin)
        # the kinematic pull may ask no more of an axle than its friction mu F_z
        f1_0, f2_0 = lateral.axle_forces_from_rates(
            mass, p[P.YAW_INERTIA], a, b, vx, yaw_rate, dyn_v, dyn_r, gravity_lat
        )
        f1_1, f2_1 = lateral.axle_forces_from_rates(
            mass, p[P.YAW_INERTIA], a, b, vx, yaw_rate, dyn_v + kin_v, dyn_r + kin_r, gravity_lat
        )
        # front in its wheel frame: |F_y1| = |F_front,y - F_x1 sin d| / cos d within the ellipse
        off1 = fx1 * math.sin(delta)
        lim1 = tyre.ellipse_lateral_capacity(limit1, fx1) * math.cos(delta)
        share_kin = min(
            lateral.friction_limited_share(f1_0 - off1, f1_1 - off1, lim1),
            lateral.friction_limited_share(f2_0, f2_1, tyre.ellipse_lateral_capacity(limit2, fx2)),
        )
        vy_dot = dyn_v + share_kin * kin_v
        r_dot = dyn_r + share_kin * kin_r
        # Outputs: the lateral forces the blended motion implies (w = 1 gives the tyre forces
        # back), not the tyre model's forces at slip angles that the kinematic part ignores.
        fyb1, fy2 = lateral.axle_forces_from_rates(
            mass, p[P.YAW_INERTIA], a, b, vx, yaw_rate, vy_dot, r_dot, gravity_lat
        )
        fy1 = (fyb1 - fx1 * math.sin(delta)) / math.cos(delta)
        fxb1, fyb1 = lateral.front_force_body(fx1, fy1, delta)
    vy_new = vy + dt * vy_dot
    r_new = yaw_rate + dt * r_dot
    if stuck_new and w_blend == 0.0 and abs(vy_new) < REST_SNAP and abs(r_new) < REST_SNAP:
        # Held at rest in the kinematic range: the kinematic targets are exactly 0
        # (v_kin = b r_kin, r_kin = u tan(delta) / L with u = 0), so once the pull has
        # brought v and r close, the body is at rest, not relaxing towards it forever
        # (which left v ~ 1e-50 and beta = 90 deg).
        vy_new = 0.0
        r_new = 0.0

    # ---- aligning torques -------------------------------------------------------------------
    trail = tyre.pneumatic_trail(p[P.TRAIL], phi1, p[P.F_TRAIL_FALLOFF] > 0.5)
    mz1 = tyre.self_aligning_torque(trail, fy1)
    steer_torque = tyre.steering_wheel_torque(mz1, p[P.MECH_TRAIL], fy1, p[P.STEER_RATIO])

    # ---- outputs of this row (state at t_k, inputs at t_k) ----------------------------------
    ax = udot - vy * yaw_rate if coupled else udot
    if driven_locked:
        wheel = 0.0  # the brakes lock the driven wheels, in gear or not
    elif gear == 0:
        wheel = vx / radius
    elif dynamic and clutch_mode == CLUTCH_TYRE_SLIP:
        wheel = w_e / wheel_to_engine / ratio / radius
    else:
        wheel = vx / radius
    y[Y.TIME_S] = x[S.STEP_COUNT] * dt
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
    y[Y.BRAKE_FORCE_N] = fb1 + fb2
    y[Y.YAW_MOMENT_NM] = lateral.yaw_moment(a, b, fyb1, fy2)
    y[Y.DISTANCE_M] = x[S.DISTANCE]
    y[Y.FRONT_ALIGNING_TORQUE_NM] = mz1
    y[Y.X_M] = x[S.X]
    y[Y.Y_M] = x[S.Y]
    y[Y.HEADING_DEG] = x[S.HEADING]
    y[Y.GEAR] = gear
    y[Y.CLUTCH_STATE] = CLUTCH_LOCKED if clutch_mode == CLUTCH_TYRE_SLIP else clutch_mode
    y[Y.ALPHA_FRONT_DEG] = alpha1
    y[Y.ALPHA_REAR_DEG] = alpha2
    y[Y.BETA_DEG] = math.atan2(vy, abs(vx))
    y[Y.FX_FRONT_N] = fx1
    y[Y.FX_REAR_N] = fx2
    y[Y.FY_FRONT_N] = fy1
    y[Y.FY_REAR_N] = fy2
    y[Y.FZ_FRONT_N] = fz1
    y[Y.FZ_REAR_N] = fz2
    y[Y.STEERING_TORQUE_NM] = steer_torque

    # ---- advance the state ------------------------------------------------------------------
    heading_mid = x[S.HEADING] + 0.5 * dt * r_new
    xdot, ydot = position.global_rates(vx_new, vy_new, heading_mid)
    x[S.X] += dt * xdot
    x[S.Y] += dt * ydot
    x[S.HEADING] += dt * r_new
    x[S.DISTANCE] += dt * position.path_speed(vx_new, vy_new)
    x[S.VX] = vx_new
    x[S.VY] = vy_new
    x[S.YAW_RATE] = r_new
    x[S.ENGINE_SPEED] = w_e_new
    x[S.ENGINE_MODE] = engine_mode
    x[S.CRANK_TIME] = crank_time
    x[S.GEAR] = gear
    x[S.CLUTCH_MODE] = clutch_mode
    x[S.STUCK] = 1.0 if stuck_new else 0.0
    x[S.AX_PREV] = ax
    x[S.SHIFT_TIMER] = max(shift_timer - dt, 0.0)
    x[S.STEP_COUNT] += 1.0
