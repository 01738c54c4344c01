"""Wheels and tyres of the wheel model, one lumped wheel per axle: slip angles on the
patch-speed floor, each axle's wheel spin and transient longitudinal slip over the step
(backward Euler, :mod:`physics.wheels`) with PAC2002 forces (:mod:`physics.pac2002`), the
driven axle joined to the engine through clutch, gearbox and final drive, and the axles'
transient side forces on their lateral relaxation lengths.

Pacejka, *Tire and Vehicle Dynamics* (2006), sec. 7.2, 8.6; docs/tyres.md "Transient
forces"; docs/model.md "Wheels", "Carcass damping"; docs/reference/equations.md#clutch,
#slip-angles. Speeds in m/s and rad/s, forces in N, torques in N m.
"""

import math

from .._jit import jit_phase
from ..params import P, T, gear_ratio
from ..physics import clutch, driveline, gearbox, pac2002, torque_converter, tyre, wheels
from ..records import (
    Axle,
    AxleFriction,
    AxleLoads,
    Axles,
    AxleStep,
    DrivenAxle,
    EngineLink,
    FrictionTorques,
    Kinematics,
    LockedStep,
    PatchVelocities,
    PerAxle,
    SlipAngles,
    TransientForce,
    WheelSlip,
)
from ..signals import CLUTCH_LOCKED, CLUTCH_OPEN, CLUTCH_SLIPPING, S
from .powertrain import engine_rate
from .road import lateral_transfers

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

#: Least lateral relaxation length [m] (an axle whose tyres have lifted carries nothing).
SIGMA_ALPHA_MIN = 0.02


@jit_phase
def tab_width(c):
    """Entries per row of the table array (the flattened ``tab``)."""
    return c.shape[0] // T.N


@jit_phase
def patch_velocities(p, kin: Kinematics) -> PatchVelocities:
    """Both axles' patch velocities at the step's start (docs/reference/equations.md#slip-angles),
    for either model's slip angles."""
    vfx, vfy = tyre.front_patch_velocity(kin.vx_mps, kin.vy_mps, kin.yaw_rate_radps, p[P.CG_A], kin.delta_rad)
    vrx, vry = tyre.rear_patch_velocity(kin.vx_mps, kin.vy_mps, kin.yaw_rate_radps, p[P.CG_B])
    return PatchVelocities(front_x_mps=vfx, front_y_mps=vfy, rear_x_mps=vrx, rear_y_mps=vry)


@jit_phase
def wheel_slip_angles(p, kin: Kinematics, dt) -> SlipAngles:
    """Patch velocities and slip angles of the default variant (docs/reference/equations.md#slip-angles),
    on the patch-speed floor from the PAC2002 cornering stiffness."""
    v = patch_velocities(p, kin)
    floor1 = tyre.patch_speed_floor(p[P.C_ALPHA_F], dt, p[P.MASS], p[P.YAW_INERTIA], p[P.CG_A])
    floor2 = tyre.patch_speed_floor(p[P.C_ALPHA_R], dt, p[P.MASS], p[P.YAW_INERTIA], p[P.CG_B])
    v1 = max(abs(v.front_x_mps), floor1)
    v2 = max(abs(v.rear_x_mps), floor2)
    return SlipAngles(
        tan_alpha_front=-v.front_y_mps / v1,
        tan_alpha_rear=-v.rear_y_mps / v2,
        v_cx_front_mps=v.front_x_mps,
        v_cx_rear_mps=v.rear_x_mps,
        v_eff_front_mps=v1,
        v_eff_rear_mps=v2,
    )


@jit_phase
def axles_at_start(p, src, loads: AxleLoads, angles: SlipAngles, frictions: FrictionTorques, mus: AxleFriction):
    """(front, rear) :class:`records.Axle` of the step: loads with the lateral transfer of the
    previous step's side force (:func:`models.road.lateral_transfers`), patch speeds and slip
    angles, the wheels' friction torques, the road friction."""
    dfz1, dfz2 = lateral_transfers(p, src[S.FY_PREV])
    front = Axle(
        i_axle=0,
        fz_n=loads.fz_front_n,
        dfz_n=dfz1,
        v_cx_mps=angles.v_cx_front_mps,
        tan_alpha=angles.tan_alpha_front,
        t_friction_nm=frictions.front_nm,
        mu=mus.mu_front,
    )
    rear = Axle(
        i_axle=1,
        fz_n=loads.fz_rear_n,
        dfz_n=dfz2,
        v_cx_mps=angles.v_cx_rear_mps,
        tan_alpha=angles.tan_alpha_rear,
        t_friction_nm=frictions.rear_nm,
        mu=mus.mu_rear,
    )
    return front, rear


@jit_phase
def slip_at_start(p, src, i, v_cx):
    """Axle ``i``'s wheel and slip state the step starts from, kappa' unwound at its
    carcass deflection (physics/wheels.py ``unwound_slip``), and the secant relaxation length
    sigma k / C_kappa of the step (axle_slip_step integrates with it)."""
    omega = src[S.OMEGA_FRONT + i]
    c_kappa = p[P.C_KAPPA_F + i]
    k = wheels.secant_stiffness(src[S.FX_FRONT + i], src[S.KEFF_FRONT + i], c_kappa)
    sigma_k = wheels.secant_relaxation_length(p[P.SIGMA_F + i], k, c_kappa)
    v_slip = omega * p[P.WHEEL_RADIUS] - v_cx
    kappa = wheels.unwound_slip(src[S.KAPPA_FRONT + i], src[S.SIGMA_KAPPA_FRONT + i], sigma_k, v_slip)
    return WheelSlip(omega, kappa, src[S.KEFF_FRONT + i], src[S.FX_FRONT + i]), sigma_k


@jit_phase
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


@jit_phase
def axle_slip_step(p, c, axle: Axle, slip: WheelSlip, t_drive, inertia, dt) -> AxleStep:
    """One axle's wheel and tyre over the step (physics/wheels.py, PAC2002 forces), from its
    wheel and slip state ``slip`` of the previous step, under the drive torque ``t_drive``
    [N m] with ``inertia`` [kg m^2] turning with the wheels; one tyre of the axle carries
    F_z / 2 + Delta F_z, the other F_z / 2 - Delta F_z (docs/model.md "Limit balance")."""
    i = axle.i_axle
    v_cx = axle.v_cx_mps
    omega0 = slip.omega_radps
    o = (T.TYRE_FRONT if i == 0 else T.TYRE_REAR) * tab_width(c)
    r = p[P.WHEEL_RADIUS]
    c_kappa = p[P.C_KAPPA_F + i]
    sigma = p[P.SIGMA_F + i]
    k = wheels.secant_stiffness(slip.fx_n, slip.kappa_eff, c_kappa)
    d, d_c = slip_damping(p, i, v_cx, inertia)
    e = 1.0 + d_c * abs(v_cx)
    sigma_k = wheels.secant_relaxation_length(sigma, k, c_kappa)
    wheel = wheels.wheel_step(
        omega0, slip.kappa, v_cx, r, inertia, t_drive, axle.t_friction_nm, k / e, d, sigma_k * e, dt
    )
    omega1 = wheel.omega_radps
    kappa1 = min(max(wheel.kappa, -KAPPA_MAX), KAPPA_MAX)
    keff = (kappa1 + d * (omega1 * r - v_cx)) / e
    # the rear's aligning torque is in no output and no equation of the model
    fx, fy, mz = pac2002.axle_forces_split(keff, axle.tan_alpha, axle.fz_n, axle.dfz_n, axle.mu, c, o, i == 0)
    omega = wheels.corrected_speed(omega0, omega1, wheel.locked, r, inertia, t_drive, wheel.friction_nm, fx, dt)
    return AxleStep(omega_radps=omega, kappa=kappa1, kappa_eff=keff, fx_n=fx, fy_n=fy, mz_nm=mz)


@jit_phase
def wheel_axles_phase(p, c, src, gear, mode, link: EngineLink, axle1: Axle, axle2: Axle, dt) -> Axles:
    """Both axles' wheels and tyres over the step, the driven one joined to the engine
    (:func:`driven_axle_step`), the other rolling free, with the engine speed and clutch mode
    they leave. Each step is written once, for whichever axle is driven: the step's code holds
    one driven and one free axle, not one of each per layout."""
    slip1, sk1 = slip_at_start(p, src, 0, axle1.v_cx_mps)
    slip2, sk2 = slip_at_start(p, src, 1, axle2.v_cx_mps)
    rear_driven = p[P.DRIVEN_REAR] > 0.5
    driven_axle, driven_slip = (axle2, slip2) if rear_driven else (axle1, slip1)
    free_axle, free_slip = (axle1, slip1) if rear_driven else (axle2, slip2)
    driven = driven_axle_step(p, c, gear, mode, link, driven_axle, driven_slip, dt)
    j_free = p[P.J_REAR] if free_axle.i_axle == 1 else p[P.J_FRONT]
    free = axle_slip_step(p, c, free_axle, free_slip, 0.0, j_free, dt)
    front, rear = (free, driven.axle) if rear_driven else (driven.axle, free)
    return Axles(front, rear, driven.engine_speed_radps, driven.clutch_mode, sk1, sk2)


@jit_phase
def with_engine_held(p, axle: Axle, cap, i_total) -> Axle:
    """``axle`` with a standing engine's hold on its wheels added to their friction: what the
    clutch or the engine's breakaway passes, whichever is less, through the gears [N m]."""
    extra = min(cap, p[P.BREAKAWAY]) * abs(i_total)
    return Axle(axle.i_axle, axle.fz_n, axle.dfz_n, axle.v_cx_mps, axle.tan_alpha, axle.t_friction_nm + extra, axle.mu)


@jit_phase
def driven_axle_step(p, c, gear, mode, link: EngineLink, axle: Axle, slip: WheelSlip, dt) -> DrivenAxle:
    """Driven axle joined to the engine through clutch, gearbox and final drive (docs/reference/equations.md#clutch,
    docs/tyres.md): clutch locked, the engine's inertia is reflected onto the wheels
    (:func:`locked_clutch_step`); slipping, the clutch passes its capacity towards the slower
    side (:func:`slipping_clutch_step`)."""
    cap = link.clutch_capacity_nm
    w_e = link.speed_radps
    i_total = gear_ratio(p, gear) * p[P.FINAL_DRIVE]
    j_axle = p[P.J_REAR] if axle.i_axle == 1 else p[P.J_FRONT]
    if link.converter and gear != 0:
        return converter_step(p, c, gear, link, axle, slip, j_axle, dt)
    if gear == 0 or cap <= 0.0:
        free = axle_slip_step(p, c, axle, slip, 0.0, j_axle, dt)
        return DrivenAxle(free, w_e + dt * engine_rate(link.torque_nm, 0.0, p[P.ENGINE_INERTIA]), CLUTCH_OPEN)
    if mode == CLUTCH_LOCKED:
        locked = locked_clutch_step(p, c, gear, link, axle, slip, j_axle, dt)
        if locked.holds:
            return locked.driven
        stands, t_cl, relock = locked.engine_stops, locked.t_cl_nm, False
    else:
        stands = link.off and w_e == 0.0
        t_cl, relock = clutch.slipping_torque(cap, w_e, slip.omega_radps * i_total), True
    if stands:
        standing = standing_engine_step(p, c, cap, i_total, axle, slip, j_axle, dt)
        if mode == CLUTCH_LOCKED or standing.axle.omega_radps * i_total <= 0.0 or cap <= p[P.BREAKAWAY]:
            return standing
        # the engine's breakaway cannot hold the turning wheels and the clutch passes more
        # than it: the engine breaks away and the slipping clutch turns it (a bump start)
    return slipping_clutch_step(p, c, gear, link, axle, slip, j_axle, t_cl, relock, dt)


@jit_phase
def converter_step(p, c, gear, link: EngineLink, axle: Axle, slip: WheelSlip, j_axle, dt) -> DrivenAxle:
    """The driven axle's step through the open torque converter (physics/torque_converter.py,
    docs/model.md "Torque converter"): the engine (impeller) its own speed, stepped
    semi-implicitly in the converter's load, the turbine at the gearbox input; the turbine
    torque drives the wheels, its fall with their speed (-dT/domega D through the gears) taken
    implicitly: J (w' - w) / dt = T - D (w' - w) + ... is the wheels' step with J + D dt.
    Reported as a slipping clutch."""
    ratio = gear_ratio(p, gear)
    i_fd = p[P.FINAL_DRIVE]
    w_e = link.speed_radps
    w_t = slip.omega_radps * ratio * i_fd
    k_s = p[P.TC_K_STALL]
    tr_s = p[P.TC_TR_STALL]
    sr_c = p[P.TC_SR_COUPLING]
    k_o = p[P.TC_K_OVERRUN]
    t_p, _, g = torque_converter.torques(w_e, w_t, k_s, tr_s, sr_c, k_o)
    w_e_new = torque_converter.impeller_speed_step(w_e, link.torque_nm, t_p, g, p[P.ENGINE_INERTIA], dt)
    _, t_t, _ = torque_converter.torques(w_e_new, w_t, k_s, tr_s, sr_c, k_o)
    t_drive = i_fd * gearbox.output_torque(t_t, ratio, p[P.ETA], True)
    d_t = torque_converter.turbine_damping(w_e_new, w_t, k_s, tr_s, sr_c, k_o)
    eta = p[P.ETA] if t_t >= 0.0 else 1.0 / p[P.ETA]
    d_wheel = d_t * (ratio * i_fd) ** 2 * eta
    step = axle_slip_step(p, c, axle, slip, t_drive, j_axle + d_wheel * dt, dt)
    # the engine's step again against the converter at the turbine speed the wheels reach: the
    # impeller's load then follows the turbine within the step rather than a step late
    t_p, _, g = torque_converter.torques(w_e, step.omega_radps * ratio * i_fd, k_s, tr_s, sr_c, k_o)
    w_e_new = torque_converter.impeller_speed_step(w_e, link.torque_nm, t_p, g, p[P.ENGINE_INERTIA], dt)
    return DrivenAxle(step, w_e_new, CLUTCH_SLIPPING)


@jit_phase
def locked_clutch_step(p, c, gear, link: EngineLink, axle: Axle, slip: WheelSlip, j_axle, dt) -> LockedStep:
    """The driven axle's step with the clutch locked: engine and wheels turn as one, the
    engine's inertia reflected onto the wheels; the clutch stays locked while the torque that
    needs is within its capacity, else it slips at its capacity this step, or the engine, off,
    stops (:func:`driven_axle_step` then takes the slipping or standing step)."""
    t_e = link.torque_nm
    cap = link.clutch_capacity_nm
    w_e = link.speed_radps
    ratio = gear_ratio(p, gear)
    i_fd = p[P.FINAL_DRIVE]
    i_total = ratio * i_fd
    j_e = p[P.ENGINE_INERTIA]
    t_drive = i_fd * gearbox.output_torque(t_e, ratio, p[P.ETA], True)
    j_locked = j_axle + driveline.reflected_engine_inertia(j_e, i_total)
    step = axle_slip_step(p, c, axle, slip, t_drive, j_locked, dt)
    if link.off and (w_e == 0.0 or step.omega_radps * slip.omega_radps <= 0.0):
        # an engine that is off and stands, or stops with the wheels within the step, holds
        # them with its breakaway torque (static friction: while it turns, only its drag)
        step = axle_slip_step(p, c, with_engine_held(p, axle, cap, i_total), slip, t_drive, j_locked, dt)
    w_new = step.omega_radps * i_total
    t_needed = t_e - j_e * (w_new - w_e) / dt
    held = clutch.stays_locked(t_needed, cap) and w_new >= 0.0
    # the engine, off, stops within the step rather than turn backwards: from then on it
    # stands, and the clutch passes its breakaway (a friction on the wheels), not the
    # clutch's whole capacity against an engine that cannot give it
    stops = not held and link.off and w_new < 0.0
    return LockedStep(DrivenAxle(step, w_new, CLUTCH_LOCKED), held, stops, cap if t_needed > 0.0 else -cap)


@jit_phase
def slipping_clutch_step(p, c, gear, link: EngineLink, axle: Axle, slip: WheelSlip, j_axle, t_cl, relock, dt):
    """The driven axle's step with the clutch slipping at ``t_cl`` [N m]. With ``relock``, a
    slip that closes within the step locks the clutch: the clutch is internal to engine and
    wheels, so they lock at one speed with their angular momentum kept, the step taken locked
    from the momentum-weighted speed when the torque the clutch passes for it is within its
    capacity (the engine then moves by no more than its torques allow); else at the wheels'
    speed, as the slipping step found it."""
    t_e = link.torque_nm
    cap = link.clutch_capacity_nm
    w_e = link.speed_radps
    ratio = gear_ratio(p, gear)
    i_fd = p[P.FINAL_DRIVE]
    i_total = ratio * i_fd
    j_e = p[P.ENGINE_INERTIA]
    w_in = slip.omega_radps * i_total
    t_drive = i_fd * gearbox.output_torque(t_cl, ratio, p[P.ETA], True)
    step = axle_slip_step(p, c, axle, slip, t_drive, j_axle, dt)
    w_e_new = max(w_e + dt * engine_rate(t_e, t_cl, j_e), 0.0)
    w_in_new = step.omega_radps * i_total
    if relock and clutch.locks(w_e - w_in, w_e_new - w_in_new) and w_in_new >= 0.0:
        j_r = driveline.reflected_engine_inertia(j_e, i_total)
        om_joined = (j_axle * slip.omega_radps + j_r * w_e / i_total) / (j_axle + j_r)
        t_drive = i_fd * gearbox.output_torque(t_e, ratio, p[P.ETA], True)
        joined = WheelSlip(om_joined, slip.kappa, slip.kappa_eff, slip.fx_n)
        locked = axle_slip_step(p, c, axle, joined, t_drive, j_axle + j_r, dt)
        w_lock = locked.omega_radps * i_total
        if abs(t_e - j_e * (w_lock - w_e) / dt) <= cap and w_lock >= 0.0:
            return DrivenAxle(locked, w_lock, CLUTCH_LOCKED)
        return DrivenAxle(step, w_in_new, CLUTCH_LOCKED)
    return DrivenAxle(step, w_e_new, CLUTCH_SLIPPING)


@jit_phase
def standing_engine_step(p, c, cap, i_total, axle: Axle, slip: WheelSlip, j_axle, dt) -> DrivenAxle:
    """Driven axle on a standing engine that is off, in gear, the clutch engaged: the engine is
    a friction element on the wheels, what the clutch or its breakaway passes, whichever is
    less, through the gears; it does not turn backwards. Locked while the wheels stand, else
    slipping; the engine at 0."""
    step = axle_slip_step(p, c, with_engine_held(p, axle, cap, i_total), slip, 0.0, j_axle, dt)
    return DrivenAxle(step, 0.0, CLUTCH_LOCKED if step.omega_radps == 0.0 else CLUTCH_SLIPPING)


@jit_phase
def lateral_relaxation_phase(p, c, src, axles: Axles, angles: SlipAngles, axle1: Axle, axle2: Axle, dt):
    """The axles' transient side forces (docs/tyres.md "Transient forces"): each lags the
    PAC2002 force at the kinematic slip on the relaxation length sigma_alpha of the axle's
    load, scaled by the secant stiffness F_y / (C_alpha tan alpha) as the longitudinal one is
    (physics/wheels.py), and above that force stays within what the road holds beside F_x.
    Returns ((front, rear) of the step, (front, rear) after it: the next state) [N]."""
    w = tab_width(c)
    f1 = lateral_lag_axle(p, c, T.TYRE_FRONT * w, src[S.FY_FRONT], axles.front, axle1, angles.v_eff_front_mps, dt)
    f2 = lateral_lag_axle(p, c, T.TYRE_REAR * w, src[S.FY_REAR], axles.rear, axle2, angles.v_eff_rear_mps, dt)
    return PerAxle(front=f1.fy_n, rear=f2.fy_n), PerAxle(front=f1.fy_end_n, rear=f2.fy_end_n)


@jit_phase
def lateral_lag_axle(p, c, o, fy0, step: AxleStep, axle: Axle, v_eff, dt):
    """One axle's transient side force
    (lateral_relaxation_phase), from ``fy0`` at the step's start towards the PAC2002 force at
    the kinematic slip that ``step`` gives."""
    fy_ss = step.fy_n
    tan_a = axle.tan_alpha
    fz = axle.fz_n
    sigma = max(pac2002.lateral_relaxation_length(fz, c, o), SIGMA_ALPHA_MIN)
    c_alpha = p[P.C_ALPHA_F + axle.i_axle]
    ratio = 1.0
    if abs(tan_a) > 1e-9:
        ratio = min(max(fy_ss / (c_alpha * tan_a), wheels.SECANT_RATIO_MIN), 1.0)
    end, fy = wheels.relaxation_lag(fy0, fy_ss, v_eff, sigma * ratio, dt)
    if abs(end) <= abs(fy_ss) and abs(fy) <= abs(fy_ss):
        return TransientForce(fy_n=fy, fy_end_n=end)  # no more than the tyre gives at its slip: within the grip
    peak = pac2002.axle_lateral_peak(fz, axle.dfz_n, axle.mu, c, o)
    fx = step.fx_n
    cap = math.sqrt(max(peak * peak - fx * fx, 0.0))
    return TransientForce(fy_n=min(max(fy, -cap), cap), fy_end_n=min(max(end, -cap), cap))
