"""Running the car: the compiled scenario loop, ``simulate`` and ``Simulator``."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ._jit import JIT_ENABLED, Kernels, compile_notice, freeze, jit
from .driver import speed_hold
from .errors import InputError, ParameterError, ScenarioError
from .inputs import DEFAULT_DT, check_dt, check_initial, check_state
from .model import MODEL_STEPS, engine_running_output, model_name
from .params import P, Vehicle, gear_ratio, load_vehicle, pack, parameter_digest, set_driver_aids
from .path_driver import driver_params, pure_pursuit
from .physics.gearbox import gear_admissible
from .results import Result
from .scenario import INPUT_DEFAULTS, Scenario, compile_channels, inputs_at_start, load_scenario
from .signals import (
    CLUTCH_LOCKED,
    CLUTCH_OPEN,
    CLUTCH_SLIPPING,
    ENGINE_OFF,
    ENGINE_RUNNING,
    INPUT_NAMES,
    INPUTS,
    INTEGER_INPUTS,
    N_INPUTS,
    N_OUTPUTS,
    N_STATE,
    OUTPUT_EDGE_SCALE,
    OUTPUT_NAMES,
    S,
    U,
)

OUTPUT_SCALE = np.asarray(OUTPUT_EDGE_SCALE, dtype=np.float64)
INPUT_LO = np.asarray([s.lo for s in INPUTS], dtype=np.float64)
INPUT_HI = np.asarray([s.hi for s in INPUTS], dtype=np.float64)
#: What each input's range check adds: KIND_WHOLE (a whole number), KIND_ZERO_TOO (0 is allowed
#: too: the vehicle's value), else 0.
KIND_WHOLE, KIND_ZERO_TOO = 1, 2
INPUT_KIND = np.asarray(
    [KIND_WHOLE if s.name in INTEGER_INPUTS else KIND_ZERO_TOO if s.zero_is_vehicle_value else 0 for s in INPUTS],
    dtype=np.int64,
)
TARGET_CHANNEL = N_INPUTS


@jit
def sample_channel(times, values, start, end, hold, t, cursor):
    """Value of one piecewise-linear (or held) channel at time t; the cursor
    only moves forward, so a whole run samples in O(1) per step."""
    while cursor + 1 < end and t >= times[cursor + 1]:
        cursor += 1
    if cursor + 1 >= end or hold == 1 or t <= times[cursor]:
        return values[cursor], cursor
    t0 = times[cursor]
    t1 = times[cursor + 1]
    return values[cursor] + (values[cursor + 1] - values[cursor]) * (t - t0) / (t1 - t0), cursor


@jit
def sample_grid(times, values, offsets, hold, n_rows, dt, out):
    """``out[k, c]`` = channel c at t = k * dt, k = 0 ... n_rows - 1, sampled as the run loop
    samples it (the cockpit's and the FMU's input tables)."""
    cursors = offsets[:-1].copy()
    for k in range(n_rows):
        t = k * dt
        for c in range(out.shape[1]):
            out[k, c], cursors[c] = sample_channel(times, values, offsets[c], offsets[c + 1], hold[c], t, cursors[c])


def _run_loop_body(evaluate_model):

    def run_loop(model, state, channels, rows, dt, scale, out, carry, path):
        """Rows ``rows`` = (k_start, k_end) of a scenario, compiled: sample the inputs,
        (optionally) follow the path and hold the speed, step, record in edge units.

        model = (p, tab), state = (x0, x), channels = (times, values, offsets, hold,
        driver). ``carry`` = (cursors, driver_state): the channels' cursors (start at
        ``offsets[:-1]``) and the speed driver's integral carry over between calls, so a
        run split into chunks is bit-identical to one call. ``path`` = (path_x, path_y,
        path_params, path_state): with two or more points, ``steering_wheel`` comes from
        :func:`path_driver.pure_pursuit` (its place on the path in ``path_state``)."""
        p, tab = model
        x0, x = state
        times, values, offsets, hold, driver = channels
        k_start, k_end = rows
        cursors, driver_state = carry
        path_x, path_y, path_params, path_state = path
        u = np.zeros(N_INPUTS)
        y = np.zeros(N_OUTPUTS)
        flat = tab.reshape(tab.size)  # the wheel model's flat table, once per call, not per step
        follow = path_x.shape[0] >= 2
        for k in range(k_start, k_end):
            t = k * dt
            for c in range(N_INPUTS):
                u[c], cursors[c] = sample_channel(times, values, offsets[c], offsets[c + 1], hold[c], t, cursors[c])
            if follow:
                u[U.STEERING_WHEEL] = pure_pursuit(
                    path_x, path_y, path_params, x[S.X], x[S.Y], x[S.HEADING], x[S.VX], x[S.YAW_RATE], path_state
                )
            if driver:
                target, cursors[TARGET_CHANNEL] = sample_channel(
                    times,
                    values,
                    offsets[TARGET_CHANNEL],
                    offsets[TARGET_CHANNEL + 1],
                    hold[TARGET_CHANNEL],
                    t,
                    cursors[TARGET_CHANNEL],
                )
                thr, brk, driver_state[0] = speed_hold(target, x[S.VX], driver_state[0], dt)
                u[U.THROTTLE_PEDAL] = thr
                u[U.BRAKE_PEDAL] = brk
            engine_running_output(x, y)  # of the row's state, before the step advances it
            evaluate_model(p, tab, flat, x0, x, u, dt, y, True)
            for j in range(N_OUTPUTS):
                out[k, j] = y[j] * scale[j]

    return run_loop


#: The scenario loop of ``simulate``, one kernel per model (``RUN_LOOP[model_name(p)]``).
RUN_LOOP = Kernels(_run_loop_body, "run_loop", MODEL_STEPS)


@jit
def first_bad_input(u, lo, hi, kind):
    """Index of the first input that is NaN, infinite, out of range or not whole; -1 if none.
    ``kind`` as :data:`INPUT_KIND` (1: whole numbers only, 2: 0 allowed too)."""
    for i in range(u.shape[0]):
        v = u[i]
        if not (v >= lo[i] and v <= hi[i]) and not (kind[i] == 2 and v == 0.0):
            return i
        if kind[i] == 1 and v != math.floor(v):
            return i
    return -1


def _simulator_body(evaluate_model):

    def simulator_step(p, tab, c, x0, x, u, dt, y, out, advance):
        """Validate the inputs, write the edge-unit outputs of the current row and, with
        ``advance``, step once (else the state stays); returns the index of a bad input
        (state untouched), -1 when done, -2 for a ``u`` or -3 for an ``out`` of the wrong
        length. ``c`` is ``tab`` flat (a view). The input ranges and the output scale are
        constants of the kernel (numba's dispatch costs per argument, on every step)."""
        scale = OUTPUT_SCALE
        if u.shape[0] != INPUT_LO.shape[0]:
            return -2
        if out.shape[0] != y.shape[0]:
            return -3
        bad = first_bad_input(u, INPUT_LO, INPUT_HI, INPUT_KIND)
        if bad >= 0:
            return bad
        engine_running_output(x, y)  # of the row's state, before the step advances it
        evaluate_model(p, tab, c, x0, x, u, dt, y, advance)
        for j in range(y.shape[0]):
            out[j] = y[j] * scale[j]
        return -1

    return simulator_step


#: ``Simulator``'s step and outputs, one kernel per model.
SIMULATOR_STEP = Kernels(_simulator_body, "simulator_step", MODEL_STEPS)


def input_error(index: int, value: float) -> InputError:
    s = INPUTS[index]
    if s.zero_is_vehicle_value:
        return InputError(f"input {s.name} = {value!r}: must be {s.range_text}")
    kind = "a whole number in" if s.name in INTEGER_INPUTS else "a finite value in"
    return InputError(f"input {s.name} = {value!r}: must be {kind} [{s.lo:g}, {s.hi:g}]")


_F8 = np.dtype(np.float64)


def array_problem(u, out) -> str | None:
    """Why ``u`` or ``out`` cannot go to ``step_array`` (one line), or None.

    Both must be one-dimensional, C-contiguous, native float64 numpy arrays of
    16 (``u``) and 36 (``out``) values; ``out`` must be writable."""
    for name, a, n in (("u", u, N_INPUTS), ("out", out, N_OUTPUTS)):
        what = f"must be a one-dimensional, C-contiguous float64 numpy array of {n} values"
        if not isinstance(a, np.ndarray):
            return f"{name}: a {type(a).__name__} was given; {what}"
        if a.dtype != _F8:
            return f"{name}: dtype {a.dtype} was given; {what}"
        if a.ndim != 1 or a.shape[0] != n:
            return f"{name}: shape {a.shape} was given; {what}"
        if not a.flags.c_contiguous:
            return f"{name}: a strided (not contiguous) view was given; {what}"
        if name == "out" and not a.flags.writeable:
            return f"{name}: a read-only array was given; {what} that can be written"
    return None


def initial_state(
    p: np.ndarray, initial: Mapping[str, float] | None, u0: np.ndarray, tab: np.ndarray | None = None
) -> np.ndarray:
    """State at t = 0 from a scenario's [initial] table and the inputs at t = 0.

    With a gear engaged, the clutch pedal at 0 and the wheels fast enough to
    turn the engine at idle or above, the run starts locked with
    omega_e = |u| / r * |i_g i_fd|; otherwise the engine idles (0 with the key
    off) and a gear engaged starts with the clutch slipping.
    """
    initial = check_initial(initial)
    x = np.zeros(N_STATE)
    vx = float(initial.get("vx_mps", 0.0))
    x[S.VX] = vx
    x[S.VY] = float(initial.get("vy_mps", 0.0))
    x[S.YAW_RATE] = math.radians(float(initial.get("yaw_rate_dps", 0.0)))
    x[S.X] = float(initial.get("x_m", 0.0))
    x[S.Y] = float(initial.get("y_m", 0.0))
    x[S.HEADING] = math.radians(float(initial.get("heading_deg", 0.0)))
    gear = int(initial.get("gear", 0))
    ratio = gear_ratio(p, gear)
    w_in = abs(vx / p[P.WHEEL_RADIUS] * ratio * p[P.FINAL_DRIVE])
    if not gear_admissible(gear, vx, w_in, p[P.MAX_SPEED]):
        raise ScenarioError(
            f"initial.gear = {gear}: cannot be engaged at initial.vx_mps = {vx:g} "
            "(wrong direction or above the engine's maximum speed)"
        )
    key = u0[U.CONTACT_KEY] > 0.5
    x[S.GEAR] = gear
    x[S.KEY_PREV] = 1.0 if key else 0.0
    x[S.ENGINE_MODE] = ENGINE_RUNNING if key else ENGINE_OFF
    x[S.ENGINE_SPEED] = p[P.IDLE_SPEED] if key else 0.0
    x[S.CLUTCH_MODE] = CLUTCH_OPEN
    if gear != 0:
        x[S.CLUTCH_MODE] = CLUTCH_SLIPPING
        released = u0[U.CLUTCH_PEDAL] == 0.0 or u0[U.GEAR_TYPE_SWITCH] > 0.5
        if released and w_in >= p[P.IDLE_SPEED]:
            x[S.CLUTCH_MODE] = CLUTCH_LOCKED
            x[S.ENGINE_SPEED] = w_in
    if p[P.F_ENGINE_DYNAMIC] < 0.5:
        x[S.ENGINE_SPEED] = w_in
    x[S.STUCK] = 1.0 if vx == 0.0 else 0.0
    x[S.OMEGA_FRONT] = vx / p[P.WHEEL_RADIUS]
    x[S.OMEGA_REAR] = vx / p[P.WHEEL_RADIUS]
    if p[P.F_WHEELS] > 0.5:
        if tab is None:
            raise ValueError("initial_state: the wheel model needs the vehicle's tables (tab) for its tyres")
        free_rolling_wheels(p, tab, x, u0)
    x[S.ABS_FRONT] = 1.0
    x[S.ABS_REAR] = 1.0
    x[S.TCS] = 1.0
    x[S.RESET_PREV] = 1.0 if u0[U.RESET_BUTTON] > 0.5 else 0.0
    return x


#: The start state's side slip (tan of the slip angle) of a patch that slides sideways: the
#: magic formula is flat there (90 deg), and the ratio of a sideways speed to a speed near zero
#: would overflow.
SIDEWAYS_TAN_SLIP = 1e6


def free_rolling_wheels(p: np.ndarray, tab: np.ndarray, x: np.ndarray, u0: np.ndarray) -> None:
    """Wheel speeds and transient slips of the wheel model at t = 0 (docs/model.md): each
    axle in its free-rolling balance, the PAC2002 tyre's F_x(kappa_eff) against the rolling
    resistance f F_z at the axle's load, and kappa' the relaxation equation's steady state, so
    omega r - v_cx = |v_cx| kappa'; the transient side force the PAC2002 force at the kinematic
    slip angle. No drive or brake torque: those act from the first step."""
    from ._jit import plain
    from .models.axles import slip_damping
    from .models.road import loads_phase, road_friction_phase, road_phase
    from .params import T, tyre_offset
    from .physics import pac2002, resistance, tyre, wheels

    c = tab.reshape(tab.size)

    r = p[P.WHEEL_RADIUS]
    vx, vy, yaw_rate = x[S.VX], x[S.VY], x[S.YAW_RATE]
    # the step's own road and load phases (the step size only shapes the road filters, unused here)
    road = plain(road_phase)(p, x, u0, 1.0)
    loads = plain(loads_phase)(p, vx, x[S.AX_PREV], road.grade_rad, road.bank_rad, False)
    fzs = (loads.fz_front_n, loads.fz_rear_n)
    friction = plain(road_friction_phase)(p, u0)
    mus = (friction.mu_front, friction.mu_rear)
    delta = u0[U.STEERING_WHEEL] * p[P.DELTA_MAX]
    front = tyre.front_patch_velocity(vx, vy, yaw_rate, p[P.CG_A], delta)
    v_cx = (front[0], vx)
    v_cy = (front[1], tyre.rear_patch_velocity(vx, vy, yaw_rate, p[P.CG_B])[1])
    f_roll = resistance.rolling_coefficient(p[P.F0], p[P.K_ROLL], vx)
    for i in (0, 1):
        v = v_cx[i]
        fz = fzs[i]
        o = tyre_offset(T.TYRE_FRONT if i == 0 else T.TYRE_REAR)
        mu = mus[i]
        # a patch sliding sideways a million times faster than it rolls (or straight sideways):
        # the force at 90 deg, where the curve is flat (and -v_cy / |v| would overflow)
        sideways = abs(v_cy[i]) >= SIDEWAYS_TAN_SLIP * abs(v)
        tan_slip = -math.copysign(SIDEWAYS_TAN_SLIP, v_cy[i]) if sideways else -v_cy[i] / abs(v)
        if v == 0.0:
            if v_cy[i] != 0.0:
                x[S.FY_FRONT + i] = pac2002.axle_forces_tan(0.0, tan_slip, fz, mu, c, o)[1]
            continue
        fx = -math.copysign(f_roll * fz, v)
        keff = fx / p[P.C_KAPPA_F + i]
        for _ in range(4):  # Newton on F_x(kappa) = fx, from the linear guess
            f0 = pac2002.axle_forces_tan(keff, 0.0, fz, mu, c, o)[0]
            f1 = pac2002.axle_forces_tan(keff + 1e-7, 0.0, fz, mu, c, o)[0]
            if f1 == f0:
                break
            keff -= (f0 - fx) * 1e-7 / (f1 - f0)
        fx = pac2002.axle_forces_tan(keff, 0.0, fz, mu, c, o)[0]
        d, d_c = plain(slip_damping)(p, i, v, p[P.J_FRONT + i])
        kappa = keff * (1.0 + d_c * abs(v)) / (1.0 + d * abs(v))
        x[S.OMEGA_FRONT + i] = (v + abs(v) * kappa) / r
        x[S.KAPPA_FRONT + i] = kappa
        x[S.KEFF_FRONT + i] = keff
        x[S.FX_FRONT + i] = fx
        k = wheels.secant_stiffness(fx, keff, p[P.C_KAPPA_F + i])
        x[S.SIGMA_KAPPA_FRONT + i] = wheels.secant_relaxation_length(p[P.SIGMA_F + i], k, p[P.C_KAPPA_F + i])
        # the side force's steady state at the kinematic slip angle (no transient at t = 0)
        x[S.FY_FRONT + i] = pac2002.axle_forces_tan(keff, tan_slip, fz, mu, c, o)[1]


def resolve_run(scenario, vehicle, variant, dt):
    """(scenario, vehicle, variant, dt) of a run, loaded and the step checked."""
    return _resolve(scenario, vehicle, variant, dt)


def _resolve(scenario, vehicle, variant, dt):
    sc = load_scenario(scenario)
    veh = load_vehicle(vehicle if vehicle is not None else sc.vehicle)
    var = variant if variant is not None else (sc.variant or "default")
    step = check_dt(dt if dt is not None else (sc.dt_s or DEFAULT_DT))
    return sc, veh, var, step


#: The most memory the result table of one run may take. Longer runs: split the
#: scenario into shorter pieces (``Simulator.restart_from`` carries the state on), or
#: step a ``Simulator`` and keep only what is needed.
MAX_RESULT_BYTES = 4 << 30


def check_run_size(n_rows: int, label: str, tables: int = 1, width: int = N_OUTPUTS) -> None:
    """Refuse, before allocating, a run whose tables would exceed MAX_RESULT_BYTES."""
    need = n_rows * width * 8 * tables
    if need > MAX_RESULT_BYTES:
        what = f"{tables} runs of " if tables > 1 else ""
        raise ScenarioError(
            f"{label}: {what}duration_s / dt = {n_rows - 1} steps would need {need / 2**30:.1f} GiB of result "
            f"table (limit {MAX_RESULT_BYTES / 2**30:g} GiB): run it in shorter pieces, or step a "
            "singletrack.Simulator and keep only what you need"
        )


def n_rows_for(duration_s: float, dt: float) -> int:
    """T / dt + 1 rows; T must be a whole number of steps (to 1e-9)."""
    n = round(duration_s / dt)
    if abs(n * dt - duration_s) > 1e-9 * max(1.0, duration_s):
        raise ScenarioError(f"duration_s = {duration_s:g} is not a whole number of steps of dt = {dt:g} s")
    return n + 1


class PreparedRun:
    """Everything a compiled run needs, built once from scenario + vehicle."""

    def __init__(self, scenario, vehicle=None, variant=None, dt=None, driver_aids=None):
        self.scenario, self.vehicle, self.variant, self.dt = _resolve(scenario, vehicle, variant, dt)
        self.p, self.tab = pack(self.vehicle, self.variant)
        try:
            set_driver_aids(self.p, self.variant, self.scenario.driver_aids, f"{self.scenario.source}: driver_aids")
            set_driver_aids(self.p, self.variant, driver_aids)
        except ParameterError as exc:
            raise ScenarioError(str(exc)) from None
        self.channels = compile_channels(self.scenario, self.vehicle)
        self.x0 = initial_state(self.p, self.scenario.initial, inputs_at_start(self.channels), self.tab)
        self.n_rows = n_rows_for(self.scenario.duration_s, self.dt)
        check_run_size(self.n_rows, self.scenario.source)

    def run(self, progress=None) -> Result:
        ch = self.channels
        out = np.empty((self.n_rows, N_OUTPUTS))
        x = self.x0.copy()
        cursors = ch.offsets[:-1].copy()
        driver_state = np.zeros(1)
        path_x = np.ascontiguousarray(ch.path[:, 0])
        path_y = np.ascontiguousarray(ch.path[:, 1])
        path_params = driver_params(self.p)
        path_state = np.zeros(1)
        kernel = RUN_LOOP[model_name(self.p)]
        model = (self.p, self.tab)
        state = (self.x0, x)
        channels = (ch.times, ch.values, ch.offsets, ch.hold, ch.driver)
        carry = (cursors, driver_state)
        path = (path_x, path_y, path_params, path_state)
        # With a progress bar: the first row alone (it compiles or loads the loop), then 1 % at a time.
        chunk = self.n_rows if progress is None else max(1000, self.n_rows // 100)
        k = 0
        while k < self.n_rows:
            k_end = min(self.n_rows, k + (1 if k == 0 and progress is not None else chunk))
            kernel(model, state, channels, (k, k_end), self.dt, OUTPUT_SCALE, out, carry, path)
            k = k_end
            if progress is not None:
                progress(k, self.n_rows)
        return Result(
            out,
            self.scenario.name,
            {"vehicle": self.vehicle.name, "variant": self.variant, "dt_s": self.dt, "scenario": self.scenario.source},
        )


def simulate(
    scenario: str | Scenario,
    vehicle: str | Vehicle | None = None,
    variant: str | None = None,
    dt: float | None = None,
    driver_aids: Mapping[str, bool] | None = None,
) -> Result:
    """Run a scenario (built-in name, path or :class:`Scenario`) and return the result table.

    ``vehicle``, ``variant`` and ``dt`` override the scenario's own; ``driver_aids``
    (``{"abs": bool, "tcs": bool}``) overrides the vehicle file's and the scenario's.
    """
    run = PreparedRun(scenario, vehicle, variant, dt, driver_aids)
    compile_notice([RUN_LOOP.kernel_name(model_name(run.p))])
    return run.run()


def simulate_with_progress(scenario, vehicle=None, variant=None, dt=None, progress=True) -> Result:
    """``simulate`` with a progress bar on stderr for runs that take more than about a second,
    and a note when the compiled loop must first be compiled (the first run after an install or an edit)."""
    import sys

    from .progress import ProgressBar

    run = PreparedRun(scenario, vehicle, variant, dt)
    if not progress:
        return run.run()
    compile_notice([RUN_LOOP.kernel_name(model_name(run.p))], sys.stderr)
    return run.run(progress=ProgressBar(run.scenario.name, unit=None, show_after_s=1.0, restart_at_first=True))


def simulator_kernels(p) -> tuple[str, ...]:
    """What ``Simulator()`` with packed parameters ``p`` compiles before its first step
    (named in the compile notice)."""
    return (SIMULATOR_STEP.kernel_name(model_name(p)),)


class Simulator:
    """Step the car one ``dt`` at a time, for real-time loops.

    ``step(inputs)`` takes a mapping of cockpit input names (docs/reference/inputs-outputs.md#inputs) and
    returns a dict of the output columns (docs/reference/inputs-outputs.md#outputs). Inputs left out of the
    mapping keep their previous value (at first: 0, except ``contact_key`` = 1).
    ``step_array(u, out)`` is the allocation-free form: ``u`` a float64 array
    of the 16 inputs in table order, ``out`` a float64 array of the 36 outputs.
    Bad inputs raise :class:`InputError` and leave the state untouched.
    """

    def __init__(
        self,
        vehicle: str | Vehicle = "bmw_e90_320i",
        dt: float = DEFAULT_DT,
        variant: str = "default",
        initial: Mapping[str, float] | None = None,
        driver_aids: Mapping[str, bool] | None = None,
    ):
        check_dt(dt)
        self.vehicle = load_vehicle(vehicle)
        self.variant = variant
        self.dt = float(dt)
        self._driver_aids = dict(driver_aids) if driver_aids else None
        self.p, self.tab = pack(self.vehicle, variant)
        set_driver_aids(self.p, variant, self._driver_aids)
        compile_notice(simulator_kernels(self.p))
        self._u = np.zeros(N_INPUTS)
        for name, v in INPUT_DEFAULTS.items():
            self._u[INPUT_NAMES.index(name)] = v
        self.x0 = initial_state(self.p, initial, self._u, self.tab)
        self.x = self.x0.copy()
        self._y = np.zeros(N_OUTPUTS)
        self._out = np.zeros(N_OUTPUTS)
        self._index = {n: i for i, n in enumerate(INPUT_NAMES)}
        if not JIT_ENABLED:  # plain Python indexes anything: check the arrays on every call
            self.step_array = self._plain(Simulator.step_array)  # type: ignore[method-assign]
            self.outputs_array = self._plain(Simulator.outputs_array)  # type: ignore[method-assign]
        self._use_model()
        self.reset()

    def _use_model(self) -> None:
        """Pick the compiled step of the model ``self.p`` runs, compiled (or loaded) now,
        before real time, and frozen: other array types are refused, never compiled in the loop."""
        self._flat = self.tab.reshape(self.tab.size)
        self._kernel = SIMULATOR_STEP[model_name(self.p)]
        self.outputs_array(self._u.copy(), np.zeros(N_OUTPUTS))
        x = self.x.copy()
        self.step_array(self._u.copy(), np.zeros(N_OUTPUTS))
        self.x[:] = x
        freeze(self._kernel)

    def _plain(self, method):
        def checked(u, out):
            _raise_array_problem(u, out)
            return method(self, u, out)

        return checked

    def reset(self) -> None:
        """Back to the initial state (position, velocities, gear, engine)."""
        self.x[:] = self.x0

    def set_initial(self, initial: Mapping[str, float] | None = None, inputs: np.ndarray | None = None) -> np.ndarray:
        """New start state from a scenario's ``[initial]`` table and the inputs at t = 0
        (the rules of :func:`initial_state`), which ``reset()`` returns to; the car is
        put there now. Returns the state. ``inputs``: None (the current inputs) or the
        14 inputs in table order, each within its range (else a one-line InputError)."""
        return self.restart_from(self.state_for(initial, inputs))

    def state_for(self, initial: Mapping[str, float] | None = None, inputs: np.ndarray | None = None) -> np.ndarray:
        """The start state ``set_initial`` would go to (the rules of :func:`initial_state`,
        a one-line ScenarioError when ``initial`` cannot be), without going there."""
        u0 = self._u if inputs is None else _inputs_at_start(inputs)
        return initial_state(self.p, initial, u0, self.tab)

    def set_vehicle(self, vehicle: str | Vehicle) -> None:
        """Go on with ``vehicle``'s parameters (e.g. ``self.vehicle.with_values(...)``), the
        same variant and driver aids; the state stays. A bad vehicle raises and changes nothing."""
        veh = load_vehicle(vehicle)
        p, tab = pack(veh, self.variant)
        set_driver_aids(p, self.variant, self._driver_aids)
        same_model = model_name(p) == model_name(self.p)
        self.vehicle, self.p, self.tab = veh, p, tab
        self._flat = tab.reshape(tab.size)
        if not same_model:
            self._use_model()

    @property
    def inputs(self) -> np.ndarray:
        """The inputs of the last ``step`` (the defaults before the first), a copy in table order."""
        return self._u.copy()

    @property
    def start_state(self) -> np.ndarray:
        """The state ``reset()`` returns to (a copy): what a log needs to replay from."""
        return self.x0.copy()

    def parameter_digest(self) -> bytes:
        """8 bytes that identify the packed vehicle + variant (the real-time handshake and logs)."""
        return parameter_digest(self.p, self.tab)

    def restart_from(self, state: np.ndarray) -> np.ndarray:
        """Make ``state`` (a full state array, e.g. from a log) the start state and go there."""
        state = check_state(np.asarray(state, dtype=np.float64), N_STATE)
        self.x0[:] = state
        self.x[:] = state
        return self.x0

    @property
    def time_s(self) -> float:
        return float(self.x[S.STEP_COUNT] * self.dt)

    def step_array(self, u: np.ndarray, out: np.ndarray) -> np.ndarray:
        """One step with the 16 inputs ``u`` (table order), the 36 outputs written to ``out``.

        Both are one-dimensional, C-contiguous float64 numpy arrays (``out`` writable; a
        read-only ``u`` costs a copy). Anything else, and a bad input value, raises
        :class:`InputError` with the state untouched. The compiled step refuses other
        dtypes and layouts itself (it is never recompiled for them) and checks the
        lengths, so the check costs the hot path nothing."""
        try:
            bad = self._kernel(
                self.p,
                self.tab,
                self._flat,
                self.x0,
                self.x,
                u,
                self.dt,
                self._y,
                out,
                True,
            )
        except TypeError:
            u = _usable_u(u, out)
            return self.step_array(u, out)
        if bad != -1:
            _raise_step_problem(bad, u, out)
        return out

    def outputs_array(self, u: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The outputs row of the current state with inputs ``u``, without advancing
        (the model's output function; the state is not touched); checks and raises like
        ``step_array``."""
        try:
            bad = self._kernel(
                self.p,
                self.tab,
                self._flat,
                self.x0,
                self.x,
                u,
                self.dt,
                self._y,
                out,
                False,
            )
        except TypeError:
            return self.outputs_array(_usable_u(u, out), out)
        if bad != -1:
            _raise_step_problem(bad, u, out)
        return out

    def step(self, inputs: Mapping[str, float]) -> Outputs:
        """One step with ``inputs``, a mapping of input names to numbers (``{}`` keeps the
        previous ones; anything else is a one-line InputError); returns an :class:`Outputs`
        snapshot (a read-only mapping of the docs/reference/inputs-outputs.md#outputs columns)."""
        if not isinstance(inputs, Mapping):
            raise InputError(
                f"inputs: a {type(inputs).__name__} was given; must be a mapping of input names to numbers, "
                "e.g. {'throttle_pedal': 0.3} ({} keeps the previous inputs)"
            )
        u = self._u.copy()
        for name, value in inputs.items():
            i = self._index.get(name)
            if i is None:
                raise InputError(f"unknown input {name!r}; inputs are {', '.join(INPUT_NAMES)}")
            try:
                u[i] = float(value)
            except (TypeError, ValueError):
                raise InputError(f"input {name} = {value!r}: must be a number") from None
        out = np.empty(N_OUTPUTS)
        self.step_array(u, out)
        self._u = u
        return Outputs(out)


def _inputs_at_start(inputs) -> np.ndarray:
    """``set_initial``'s ``inputs``: the 16 inputs in table order, each within its range."""
    what = f"must be the {N_INPUTS} inputs in table order (docs/reference/inputs-outputs.md#inputs), or None"
    try:
        u = np.array(inputs, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"inputs: a {type(inputs).__name__} that is not numbers was given; {what}") from None
    if u.shape != (N_INPUTS,):
        raise InputError(f"inputs: shape {u.shape} was given; {what}")
    bad = first_bad_input(u, INPUT_LO, INPUT_HI, INPUT_KIND)
    if bad >= 0:
        raise input_error(bad, float(u[bad]))
    return u


def _raise_array_problem(u, out) -> None:
    problem = array_problem(u, out)
    if problem is not None:
        raise InputError(problem)


def _usable_u(u, out) -> np.ndarray:
    """After the compiled step refused the argument types: the one-line error, or
    a writable copy of a read-only ``u`` that is otherwise right."""
    _raise_array_problem(u, out)
    if u.flags.writeable:  # pragma: no cover - types the compiled step should have taken
        raise InputError("u, out: argument types the compiled step does not take")
    return u.copy()


def _raise_step_problem(bad: int, u, out) -> None:
    if bad >= 0:
        raise input_error(bad, float(u[bad]))
    _raise_array_problem(u, out)
    raise InputError(f"{'u' if bad == -2 else 'out'}: wrong length")  # pragma: no cover


_OUTPUT_INDEX = {n: i for i, n in enumerate(OUTPUT_NAMES)}


class Outputs(Mapping):
    """The outputs of one step: a read-only mapping of the docs/reference/inputs-outputs.md#outputs column names
    to floats, over its own copy of the values (so it never changes after the
    step). Cheaper than building a dict each step; ``dict(outputs)`` makes one."""

    __slots__ = ("_values",)

    def __init__(self, values: np.ndarray):
        self._values = values

    def __getitem__(self, name: str) -> float:
        try:
            return float(self._values[_OUTPUT_INDEX[name]])
        except KeyError:
            raise KeyError(f"no output {name!r}; outputs are {', '.join(OUTPUT_NAMES)}") from None

    def __iter__(self):
        return iter(OUTPUT_NAMES)

    def __len__(self) -> int:
        return N_OUTPUTS

    def __contains__(self, name) -> bool:
        return name in _OUTPUT_INDEX

    def __repr__(self) -> str:
        return f"Outputs({dict(self)!r})"

    def to_dict(self) -> dict[str, float]:
        """A plain ``dict`` of the column names to Python floats (for JSON, logging, pandas rows)."""
        return {name: float(v) for name, v in zip(OUTPUT_NAMES, self._values.tolist(), strict=True)}

    @property
    def array(self) -> np.ndarray:
        """The 36 values in column order (a read-only view)."""
        v = self._values.view()
        v.flags.writeable = False
        return v
