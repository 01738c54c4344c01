"""Engine, clutch and automatic-shift phases: engine torque (full load, drag, idle
governor), the downshift flare, clutch capacity (pedal or the automatic's launch), the
automatic clutch locking on matched speeds, stall / starter / restart, and the wheel model's
clutch-to-clutch upshift (torque and inertia phases, :mod:`physics.shifts`).

docs/reference/equations.md#engine, #clutch, #gearbox; docs/model.md "Automatic gearbox",
"Engine restarts". Torques in N m, speeds in rad/s, times in s.
"""

from .._jit import jit_phase
from ..params import P, T, full_load_torque_at, gear_ratio
from ..physics import clutch, engine, shifts
from ..records import EngineLink, Gearbox, Powertrain
from ..signals import CLUTCH_LOCKED, CLUTCH_SLIPPING, ENGINE_CRANKING, ENGINE_OFF, ENGINE_RUNNING, S, U

#: An automatic downshift ends when the flare has brought the engine within this share of
#: a step of its full-load torque of the new gear's speed (docs/model.md "Automatic gearbox").
FLARE_MATCH = 0.1

#: The starter brings the engine to idle within this time or the start fails [s].
CRANK_TIME_LIMIT = 0.5

#: At or below this pedal the throttle is closed, for the converter's lock-up rule.
CLOSED_PEDAL = 0.02

#: Below this an engine that is off is at rest [rad/s].
ENGINE_REST_SPEED = 0.5


@jit_phase
def engine_torque_phase(p, tab, w_e, engine_mode, throttle, report):
    """Engine torque at speed ``w_e`` (docs/reference/equations.md#engine): (t_e, governor at its limit).
    ``report``: the report's static engine (the pedal's share of the full-load torque, no drag)."""
    t_max = full_load_torque_at(p, tab, w_e)
    if report:
        return (engine.driver_torque(throttle, t_max, 0.0) if engine_mode == ENGINE_RUNNING else 0.0), False
    t_drag = engine.drag_torque(w_e, tab, T.DRAG_SPEED, T.DRAG_TORQUE, int(p[P.N_DRAG]))
    t_gov, gov_at_limit = engine.governor_torque(w_e, p[P.IDLE_SPEED], p[P.GOV_GAIN], t_max)
    if engine_mode == ENGINE_CRANKING:
        return t_gov, gov_at_limit
    return engine.engine_torque(engine_mode == ENGINE_RUNNING, throttle, t_max, t_drag, t_gov), gov_at_limit


@jit_phase
def shift_flare_phase(p, tab, t_e, w_e, w_target, dt):
    """During an automatic downshift the engine, free of the open clutch, is brought up to
    the new gear's input speed by the governor (the rev-matching flare), so the clutch
    closes on matched speeds: max(t_e, the dead-beat torque to ``w_target``)."""
    if w_target <= w_e:
        return t_e
    t_max = full_load_torque_at(p, tab, w_e)
    t_flare = engine.rev_match_torque(w_e, w_target, p[P.ENGINE_INERTIA], dt, t_max)
    return t_flare if t_flare > t_e else t_e


@jit_phase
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


@jit_phase
def matched_speeds(p, w_e, w_in, cap, dt):
    """The automatic clutch closes the slip within this step (its capacity against the
    engine's inertia): it is locked from the step's start, not after a step of full
    clutch torque (which jolts the car at the end of a shift)."""
    return cap > 0.0 and w_in >= 0.0 and abs(w_e - w_in) * p[P.ENGINE_INERTIA] <= dt * cap


@jit_phase
def engine_mode_phase(p, engine_mode, crank_time, w_e, w_e_new, gov_at_limit, mode, dt, report, turned=False):
    """Stall, starter and engine rest (docs/reference/equations.md#engine): (engine_mode, crank_time, w_e_new).

    ``report``: the report's model, whose engine neither stalls nor cranks. ``turned``: an
    engaged clutch is turning the engine (the wheel model), so an engine that is off and slow
    is not set at rest."""
    if w_e_new < 0.0:
        w_e_new = 0.0
    if report:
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


@jit_phase
def restart_phase(p, engine_mode, w_e, w_e_before, key_on):
    """An engine that is off, ignition on, fires once it is turned at its start speed: by
    the wheels through the clutch (a bump start) or still turning when the key comes back
    (docs/model.md "Engine restarts"). Not on the step it stalled in (``w_e_before`` is
    the engine speed the step started from, for the stall criterion)."""
    if engine_mode != ENGINE_OFF:
        return engine_mode
    w_start = engine.start_speed(p[P.STALL_SPEED], p[P.IDLE_SPEED])
    if engine.fires_when_turned(key_on, w_e, w_start) and w_e_before >= w_start:
        return ENGINE_RUNNING
    return engine_mode


@jit_phase
def engine_rate(t_e, t_cl, j_e):
    """omega_e' of the engine [rad/s^2] (docs/reference/equations.md#engine)."""
    return engine.engine_speed_rate(t_e, t_cl, j_e)


@jit_phase
def upshift_running(p, src, gearbox_in: Gearbox, shift_timer):
    """Whether an automatic upshift's phases run this step (wheel model, engine running):
    one that starts now (the gear one up, the shift timer set), or one under way in the
    same gear."""
    gear = gearbox_in.gear
    if not gearbox_in.automatic or gearbox_in.engine_mode != ENGINE_RUNNING or gear < 2:
        return False
    old = int(src[S.GEAR])
    if gear == old + 1 and shift_timer > 0.0 and src[S.SHIFT_TIMER] <= 0.0:
        return True
    return src[S.UPSHIFT] > 0.5 and gear == old


@jit_phase
def upshift_phase(p, tab, src, gear, t_request, w_e, w_in, shift_timer, dt) -> Powertrain:
    """An automatic upshift of the wheel model, clutch to clutch (:mod:`physics.shifts`), at
    the driver's torque ``t_request``: the engine link, the clutch mode, the gear whose ratio
    joins engine and wheels this step, whether the shift ends this step (the governor is set
    by the caller).

    Torque phase (``shift_timer`` above ``inertia_phase_s``): the engine still locked to the
    old gear, the old gear's driveline passing the torque share the on-coming clutch has not
    yet taken (the engine shows all it gives); inertia phase: the new gear's clutch slipping
    at the driver's torque, the engine's torque cut by what brings it to the new gear's speed
    when the timer runs out; it ends when the clutch locks on matched speeds."""
    t_torque = shift_timer - p[P.INERTIA_PHASE]
    cap_max = p[P.CLUTCH_MAX_TORQUE]
    if t_torque > 0.0 and gear >= 2:
        progress = 1.0 - t_torque / p[P.TORQUE_PHASE]
        t_e = shifts.torque_phase_torque(t_request, progress, gear_ratio(p, gear - 1), gear_ratio(p, gear))
        link = EngineLink(torque_nm=t_e, clutch_capacity_nm=cap_max, speed_radps=w_e, off=False, converter=False)
        return Powertrain(link, False, int(src[S.CLUTCH_MODE]), gear - 1, False, t_request)
    t_min, _ = engine_torque_phase(p, tab, w_e, ENGINE_RUNNING, 0.0, False)
    cap, t_e = shifts.inertia_phase(t_request, t_min, w_e - w_in, p[P.ENGINE_INERTIA], max(shift_timer, dt))
    if matched_speeds(p, w_e, w_in, cap, dt):
        link = EngineLink(torque_nm=t_request, clutch_capacity_nm=cap_max, speed_radps=w_in, off=False, converter=False)
        return Powertrain(link, False, CLUTCH_LOCKED, gear, True, t_request)
    link = EngineLink(torque_nm=t_e, clutch_capacity_nm=cap, speed_radps=w_e, off=False, converter=False)
    return Powertrain(link, False, CLUTCH_SLIPPING, gear, False, t_e)


@jit_phase
def lockup_closed(p, gear, omega_driven, pedal):
    """The converter's lock-up clutch is closed (docs/model.md "Torque converter"): in
    ``lockup_min_gear`` or above, at ``lockup_min_speed_mps`` or above, and not at a closed
    throttle below ``lockup_coast_release_mps``. Road speed from the driven wheels."""
    v = abs(omega_driven) * p[P.WHEEL_RADIUS]
    if gear < p[P.TC_LOCKUP_GEAR] or v < p[P.TC_LOCKUP_SPEED]:
        return False
    return not (pedal <= CLOSED_PEDAL and v < p[P.TC_LOCKUP_COAST])


@jit_phase
def converter_engine_phase(p, tab, gearbox_in: Gearbox, w_e, pedal) -> Powertrain:
    """The engine on the open converter: the pedal's torque, no flare and no shift phases (the
    converter's slip takes up a gear change, which ends at once); the driven axle then steps
    through the converter (:func:`models.axles.converter_step`)."""
    t_e, gov_at_limit = engine_torque_phase(p, tab, w_e, gearbox_in.engine_mode, pedal, False)
    off = gearbox_in.engine_mode == ENGINE_OFF
    link = EngineLink(
        torque_nm=t_e, clutch_capacity_nm=p[P.CLUTCH_MAX_TORQUE], speed_radps=w_e, off=off, converter=True
    )
    return Powertrain(link, gov_at_limit, CLUTCH_SLIPPING, gearbox_in.gear, True, t_e)


@jit_phase
def wheel_engine_phase(p, tab, src, u, gearbox_in: Gearbox, upshift, shift_timer, dt) -> Powertrain:
    """The engine and clutch at the step's start: what the driven axle is joined to.

    Engine torque (the TCS factor on the pedal, the downshift flare), clutch capacity, and the
    automatic's clutch locking on matched speeds (docs/reference/equations.md#engine, #clutch),
    which ends a downshift as soon as the flare has brought the engine to the new gear's speed;
    an automatic upshift in its phases (:func:`upshift_phase`)."""
    gear = gearbox_in.gear
    mode = gearbox_in.clutch_mode
    engine_mode = gearbox_in.engine_mode
    interrupted = gearbox_in.shift_interrupted
    w_e = src[S.ENGINE_SPEED]
    pedal = u[U.THROTTLE_PEDAL] * src[S.TCS]
    omega_driven = src[S.OMEGA_REAR] if p[P.DRIVEN_REAR] > 0.5 else src[S.OMEGA_FRONT]
    if p[P.HAS_CONVERTER] > 0.5 and gear != 0 and not lockup_closed(p, gear, omega_driven, pedal):
        return converter_engine_phase(p, tab, gearbox_in, w_e, pedal)
    w_in = omega_driven * gear_ratio(p, gear) * p[P.FINAL_DRIVE]
    if upshift:
        t_req, gov_at_limit = engine_torque_phase(p, tab, w_e, engine_mode, pedal, False)
        phase = upshift_phase(p, tab, src, gear, t_req, w_e, w_in, shift_timer, dt)
        return Powertrain(
            phase.link, gov_at_limit, phase.clutch_mode, phase.gear_joined, phase.shift_ends, phase.torque_shown_nm
        )
    ends = False
    if interrupted and gear >= 1 and engine_mode == ENGINE_RUNNING:
        # a downshift ends once the flare has matched the speeds (the clutch then closes
        # on a gap a tenth of what the flare's full-load torque closes in a step): drive is back
        ends = matched_speeds(p, w_e, w_in, FLARE_MATCH * full_load_torque_at(p, tab, w_e), dt)
        interrupted = not ends
    throttle = 0.0 if interrupted else pedal
    t_e, gov_at_limit = engine_torque_phase(p, tab, w_e, engine_mode, throttle, False)
    if interrupted and gear >= 1 and engine_mode == ENGINE_RUNNING:
        t_e = shift_flare_phase(p, tab, t_e, w_e, w_in, dt)
    cap, _ = clutch_capacity_phase(p, gearbox_in.automatic, interrupted, u[U.CLUTCH_PEDAL], w_e, mode)
    w_e_joined = w_e  # the engine speed the clutch sees: the input speed once locked
    if gearbox_in.automatic and gear >= 1 and mode != CLUTCH_LOCKED and matched_speeds(p, w_e, w_in, cap, dt):
        mode = CLUTCH_LOCKED
        w_e_joined = w_in
    link = EngineLink(
        torque_nm=t_e, clutch_capacity_nm=cap, speed_radps=w_e_joined, off=engine_mode == ENGINE_OFF, converter=False
    )
    return Powertrain(link, gov_at_limit, mode, gear, ends, t_e)


@jit_phase
def shift_after_step(gearbox_in: Gearbox, upshift, pt: Powertrain, clutch_mode, shift_timer):
    """(upshift still running, shift timer) after the wheels' step: an upshift ends when its
    clutch has locked in the new gear, any shift when its phase said so (the timer then 0)."""
    ends = pt.shift_ends or (upshift and pt.gear_joined == gearbox_in.gear and clutch_mode == CLUTCH_LOCKED)
    if ends:
        return False, 0.0
    return upshift, shift_timer
