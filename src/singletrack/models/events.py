"""Events at the step boundary, what every step does first (both models): the reset
button, key and starter, the gear the driver or the automatic's shift map asks for through
the gearbox's guards, then the road and the axle loads (:mod:`models.road`).

docs/reference/equations.md#engine (key, starter), #gearbox (shift map, kickdown, guards);
docs/model.md "Automatic gearbox". Speeds in rad/s, times in s.
"""

from .._jit import jit_phase
from ..params import P, gear_ratio
from ..physics import driveline, gearbox, shifts
from ..records import Boundary, Gearbox, Kinematics
from ..signals import CLUTCH_OPEN, CLUTCH_SLIPPING, ENGINE_CRANKING, ENGINE_OFF, ENGINE_RUNNING, S, U
from .road import loads_phase, road_phase

#: A key start needs the clutch pedal at least this far down (or neutral).
CLUTCH_PRESSED = 0.9


@jit_phase
def reset_source(x0, x, u):
    """The state this step starts from: ``x0`` on the reset button's rising edge, else ``x``."""
    reset = u[U.RESET_BUTTON] > 0.5
    if reset and x[S.RESET_PREV] < 0.5:
        return x0, reset
    return x, reset


@jit_phase
def engine_start(p, src, u, automatic, report):
    """Key and starter (docs/reference/equations.md#engine): (engine_mode, crank_time) for this step.
    ``report``: the report's model, whose engine runs exactly while the key is on."""
    key = u[U.CONTACT_KEY] > 0.5
    engine_mode = int(src[S.ENGINE_MODE])
    crank_time = src[S.CRANK_TIME]
    if report:
        engine_mode = ENGINE_RUNNING if key else ENGINE_OFF
    elif not key:
        engine_mode = ENGINE_OFF
    elif src[S.KEY_PREV] < 0.5 and engine_mode == ENGINE_OFF:
        if automatic or int(src[S.GEAR]) == 0 or u[U.CLUTCH_PEDAL] >= CLUTCH_PRESSED:
            engine_mode = ENGINE_CRANKING
            crank_time = 0.0
    return engine_mode, crank_time


@jit_phase
def automatic_request(p, gear, shift_timer, selector, throttle, vx, to_engine, waits=False):
    """Gear the automatic gearbox asks for from its shift map (docs/reference/equations.md#gearbox).
    With ``waits`` (the pedal still rising, :func:`physics.shifts.kickdown_waits`) a downshift
    the map asks for is not taken yet: the kickdown chooses its gear once the pedal stops."""
    if selector <= 0:
        return selector
    if shift_timer > 0.0 and gear >= 1:
        return gear
    up, down = gearbox.shift_speeds(throttle, p[P.UP_LIGHT], p[P.UP_FULL], p[P.DOWN_LIGHT], p[P.DOWN_FULL])
    w_now = abs(driveline.input_speed(vx, to_engine, gear_ratio(p, gear))) if gear >= 1 else 0.0
    w_up = abs(driveline.input_speed(vx, to_engine, gear_ratio(p, gear + 1))) if 1 <= gear < 6 else 0.0
    w_down = abs(driveline.input_speed(vx, to_engine, gear_ratio(p, gear - 1))) if gear > 1 else 0.0
    choice = gearbox.automatic_gear_choice(gear, selector, w_now, w_up, w_down, up, down, p[P.MAX_SPEED])
    if choice != gear - 1 or gear > selector:
        return choice
    if waits:
        return gear
    # kickdown: the lowest gear the map allows, in one shift (docs/model.md)
    w_now = w_down
    while choice > 1:
        w_down = abs(driveline.input_speed(vx, to_engine, gear_ratio(p, choice - 1)))
        if not gearbox.downshift_allowed(w_now, w_down, up, down, p[P.MAX_SPEED]):
            break
        choice -= 1
        w_now = w_down
    return choice


@jit_phase
def select_gear(p, src, u, automatic, report, waits=False):
    """Requested gear through the guards (docs/reference/equations.md#gearbox): (gear, clutch_mode, shift_timer).
    An automatic upshift of the wheel model lasts its torque and inertia phases
    (:mod:`physics.shifts`); every other automatic shift ``shift_time_s``. ``waits``: as
    :func:`automatic_request` takes it; ``report``: the report's model, every shift ``shift_time_s``."""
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
        w_req = abs(driveline.input_speed(vx, to_engine, gear_ratio(p, requested)))
        new_gear = requested if gearbox.gear_admissible(requested, vx, w_req, p[P.MAX_SPEED]) else 0
        if new_gear != gear:
            if automatic and gear >= 1 and new_gear >= 1:
                shift_timer = p[P.SHIFT_TIME]
                if not report and new_gear > gear:
                    shift_timer = p[P.TORQUE_PHASE] + p[P.INERTIA_PHASE]
            gear = new_gear
            clutch_mode = CLUTCH_SLIPPING if gear != 0 else CLUTCH_OPEN
    return gear, clutch_mode, shift_timer


@jit_phase
def boundary_phase(p, x0, x, u, dt, report) -> Boundary:
    """What every step does first, in the block diagram's order: reset, key and starter, gear
    selection, road, axle loads; the state the step starts from and its velocities. ``report``:
    True in the report's model (a constant of each step, so the compiled step keeps one branch)."""
    src, reset = reset_source(x0, x, u)
    automatic = u[U.GEAR_TYPE_SWITCH] > 0.5
    engine_mode, crank_time = engine_start(p, src, u, automatic, report)
    waits = False
    if not report:
        _, still = shifts.pedal_motion(u[U.THROTTLE_PEDAL], src[S.PEDAL_PEAK], src[S.PEDAL_STILL_TIME], dt)
        waits = shifts.kickdown_waits(u[U.THROTTLE_PEDAL], still, p[P.KICKDOWN_SETTLE])
    gear, mode, shift_timer = select_gear(p, src, u, automatic, report, waits)
    road_in = road_phase(p, src, u, dt)
    gearbox_in = Gearbox(
        gear=gear,
        clutch_mode=mode,
        engine_mode=engine_mode,
        automatic=automatic,
        shift_interrupted=automatic and shift_timer > 0.0,
    )
    kin = Kinematics(
        vx_mps=src[S.VX],
        vy_mps=src[S.VY],
        yaw_rate_radps=src[S.YAW_RATE],
        delta_rad=u[U.STEERING_WHEEL] * p[P.DELTA_MAX],
    )
    return Boundary(
        src=src,
        reset=reset,
        gearbox=gearbox_in,
        crank_time_s=crank_time,
        shift_timer_s=shift_timer,
        road=road_in,
        kin=kin,
        loads=loads_phase(p, src[S.VX], src[S.AX_PREV], road_in.grade_rad, road_in.bank_rad, report),
    )
