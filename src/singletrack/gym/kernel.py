"""The compiled core of the Gymnasium environments: N cars in one call.

One kernel per model and loop (``FLEET[parallel][model]``) does both calls. STEP advances
every car by one control period: the action becomes cockpit inputs (directly, or through the
by-wire controller at every physics step), the model step runs ``n_sub`` times, and then the
observation, reward and termination of the control instant are computed, all inside compiled
code. RESET puts the cars whose mask is set at a new start. It loops over the cars with
``prange`` (the parallel kernel) or a plain loop (the serial one, the same source); each car is
on its own, so a car's numbers do not depend on how many cars share the call or on the loop.

The car itself always starts from the start state its parameter set was built with (at the
origin, heading 0), and the environment keeps a per-car rigid transform from that frame to
the track's frame: on a flat road the physics do not depend on where the car is, so a start
anywhere on the track is a start at the origin seen through the transform. The observation is
the outputs row of the control instant (the state after the substeps, with the inputs held),
taken with the model's output function of the state, as ``Simulator.outputs_array`` does.

Arrays per car (first index the car): ``X`` state, ``U`` cockpit inputs,
``YO`` outputs (SI), ``E`` episode memory (index ``E_*``), ``RNG`` one xorshift64 word.
Shared: the parameter pool ``P_POOL``, ``TAB_POOL``, ``X0_POOL``; the track ``TR`` (rows
``TR_*``); the configuration ``CFG`` (index ``C_*``).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import Kernels, jit, jit_inline, prange
from ..by_wire import ax_low_pass, by_wire_pedals, peak_engine_torque
from ..model import MODEL_STEPS, engine_running_output
from ..params import P
from ..signals import CLUTCH_LOCKED, N_OUTPUTS, U, Y
from ..tracks import (  # noqa: F401  (the track rows and projections, re-exported as kernel.*)
    TR_CURV,
    TR_DX,
    TR_DY,
    TR_HEADING,
    TR_INV_LEN2,
    TR_LEN,
    TR_N,
    TR_S,
    TR_UX,
    TR_UY,
    TR_X,
    TR_Y,
    WINDOW_AHEAD_M,
    WINDOW_BACK_M,
    WINDOW_SPEED_MPS,
    project_global,
    project_local,
)

# ---- configuration vector -------------------------------------------------------------------
C_DT = 0
C_N_SUB = 1
C_TASK = 2  # TASK_PATH_FOLLOW or TASK_RACING
C_MODE = 3  # MODE_COCKPIT or MODE_BY_WIRE
C_TARGET_SPEED = 4
C_MAX_STEPS = 5
C_LENGTH = 6
C_CLOSED = 7
C_HALF_WIDTH = 8
C_START_X = 9
C_START_Y = 10
C_START_HEADING = 11
C_RANDOM_START = 12  # 1: start at a uniformly drawn arc length (closed tracks)
C_INIT_LATERAL = 13  # start offset drawn uniformly in +- this [m]
C_INIT_HEADING = 14  # start heading error drawn uniformly in +- this [rad]
C_SIGMA_LATERAL = 15
C_SIGMA_SPEED = 16
C_OFF_TRACK_PENALTY = 17
C_TIME_COST = 18  # racing: reward per second spent
C_PROGRESS_SCALE = 19  # racing: metres of progress per unit reward
C_MAX_HEADING_ERROR = 20
C_N_PREVIEW = 21
C_WINDOW_AHEAD = 22  # how far ahead of its last segment a car is looked for [m]
C_PREVIEW = 23  # C_PREVIEW ... C_PREVIEW + MAX_PREVIEW - 1: preview distances [m]
MAX_PREVIEW = 8
C_N = C_PREVIEW + MAX_PREVIEW

TASK_PATH_FOLLOW = 0
TASK_RACING = 1
MODE_COCKPIT = 0
MODE_BY_WIRE = 1

# ---- episode memory per car ----------------------------------------------------------------
E_SEGMENT = 0  # projection cursor on the centre line
E_S = 1  # arc length of the last projection
E_PROGRESS = 2  # arc length driven since the start [m]
E_STEPS = 3  # control steps since the start
E_INTEGRAL = 4  # by-wire controller integral [m/s^2]
E_ORIGIN_X = 5  # car frame -> track frame
E_ORIGIN_Y = 6
E_ORIGIN_HEADING = 7
E_POOL = 8  # index of the parameter set this episode uses
E_LATERAL = 9
E_HEADING_ERROR = 10
E_NEEDS_RESET = 11
E_LAP_TIME = 12  # s when the lap (or the open track) was completed, NaN before
E_AX_FILTERED = 13  # by-wire controller: low-passed ax_mps2 [m/s^2]
E_ORIGIN_COS = 14  # cos and sin of E_ORIGIN_HEADING
E_ORIGIN_SIN = 15
E_N = 16

# ---- observation --------------------------------------------------------------------------
OBS_FIXED = (
    "vx_mps",
    "vy_mps",
    "yaw_rate_radps",
    "alpha_front_rad",
    "alpha_rear_rad",
    "beta_rad",
    "engine_speed_krpm",
    "gear",
    "lateral_error_m",
    "heading_error_rad",
    "target_speed_mps",
)
O_CURV = len(OBS_FIXED)  # curvature preview starts here [1/m]

# ---- random numbers ------------------------------------------------------------------------
_SHIFT_13 = np.uint64(13)
_SHIFT_7 = np.uint64(7)
_SHIFT_17 = np.uint64(17)
_SHIFT_11 = np.uint64(11)
_TWO_M53 = 1.0 / 9007199254740992.0


@jit_inline
def uniform(rng, i):
    """Next number in [0, 1) of car i's xorshift64 generator (Marsaglia 2003, 13/7/17)."""
    z = rng[i]
    z ^= z << _SHIFT_13
    z ^= z >> _SHIFT_7
    z ^= z << _SHIFT_17
    rng[i] = z
    return float(z >> _SHIFT_11) * _TWO_M53


# ---- track geometry -------------------------------------------------------------------------


@jit_inline
def curvature_ahead(tr, closed, length, cursor, s_now, distance):
    """Centre-line curvature [1/m] at arc length ``s_now + distance``, linear between the
    points (as ``Track.curvature_at``), searched forward from segment ``cursor``."""
    n = tr.shape[1]
    s = s_now + distance
    if closed:
        if s >= length:
            s = s - length if s < 2.0 * length else s % length
    elif s < 0.0:
        s = 0.0
    elif s > length:
        s = length
    j = cursor
    if not (tr[TR_S, j] <= s):
        j = 0
    for _ in range(n):
        end = tr[TR_S, j + 1] if j + 1 < n else length
        if s < end or j + 1 >= n:
            break
        j += 1
    if j + 1 < n:
        k1 = tr[TR_CURV, j + 1]
        s1 = tr[TR_S, j + 1]
    elif closed:
        k1 = tr[TR_CURV, 0]
        s1 = length
    else:
        return tr[TR_CURV, n - 1]
    s0 = tr[TR_S, j]
    k0 = tr[TR_CURV, j]
    return k0 + (k1 - k0) * (s - s0) / (s1 - s0)


@jit
def point_at(tr, closed, length, s):
    """(x, y, heading) of the centre line at arc length s."""
    n = tr.shape[1]
    if closed:
        s = s % length
    j = 0
    while j + 1 < n and tr[TR_S, j + 1] <= s:
        j += 1
    t = (s - tr[TR_S, j]) / tr[TR_LEN, j]
    return tr[TR_X, j] + t * tr[TR_DX, j], tr[TR_Y, j] + t * tr[TR_DY, j], tr[TR_HEADING, j]


@jit_inline
def wrap_angle(a):
    """a folded into [-pi, pi)."""
    if -math.pi <= a < math.pi:
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# ---- one car ----------------------------------------------------------------------------------


@jit_inline
def _observe(i, X, YO, E, TR, CFG, OBS, OUT, scale):
    """Projection, observation and the outputs in edge units with the pose in the track frame,
    from the outputs row of the control instant in ``YO[i]`` (the model's output function of
    the state, which the caller has just run). Returns the arc-length change."""
    y = YO[i]
    c = E[i, E_ORIGIN_COS]
    sn = E[i, E_ORIGIN_SIN]
    xc = y[Y.X_M]
    yc = y[Y.Y_M]
    px = E[i, E_ORIGIN_X] + c * xc - sn * yc
    py = E[i, E_ORIGIN_Y] + sn * xc + c * yc
    heading = E[i, E_ORIGIN_HEADING] + y[Y.HEADING_DEG]
    closed = CFG[C_CLOSED] > 0.5
    length = CFG[C_LENGTH]
    seg, s, lat, path_heading = project_local(TR, closed, int(E[i, E_SEGMENT]), px, py, CFG[C_WINDOW_AHEAD])
    ds = s - E[i, E_S]
    if closed:
        if ds > 0.5 * length:
            ds -= length
        elif ds < -0.5 * length:
            ds += length
    E[i, E_SEGMENT] = seg
    E[i, E_S] = s
    E[i, E_PROGRESS] += ds
    herr = wrap_angle(heading - path_heading)
    E[i, E_LATERAL] = lat
    E[i, E_HEADING_ERROR] = herr
    o = OBS[i]
    o[0] = y[Y.VX_MPS]
    o[1] = y[Y.VY_MPS]
    o[2] = y[Y.YAW_RATE_DPS]
    o[3] = y[Y.ALPHA_FRONT_DEG]
    o[4] = y[Y.ALPHA_REAR_DEG]
    o[5] = y[Y.BETA_DEG]
    o[6] = y[Y.ENGINE_SPEED_RPM] * scale[Y.ENGINE_SPEED_RPM] * 1e-3
    o[7] = y[Y.GEAR]
    o[8] = lat
    o[9] = herr
    o[10] = CFG[C_TARGET_SPEED]
    for k in range(int(CFG[C_N_PREVIEW])):
        o[O_CURV + k] = curvature_ahead(TR, closed, length, seg, s, CFG[C_PREVIEW + k])
    for j in range(N_OUTPUTS):
        OUT[i, j] = y[j] * scale[j]
    OUT[i, Y.X_M] = px
    OUT[i, Y.Y_M] = py
    OUT[i, Y.HEADING_DEG] = heading * scale[Y.HEADING_DEG]
    return ds


@jit
def start_car(i, P_POOL, X0_POOL, X, Uin, E, RNG, TR, CFG):
    """Car i to a new start: draw its parameter set and start pose, state = that set's start
    state, inputs at rest in D. Returns the parameter set; its observation is the caller's."""
    r_pool = uniform(RNG, i)
    r_s = uniform(RNG, i)
    r_lat = uniform(RNG, i)
    r_head = uniform(RNG, i)
    k = min(int(r_pool * P_POOL.shape[0]), P_POOL.shape[0] - 1)
    for j in range(X.shape[1]):
        X[i, j] = X0_POOL[k, j]
    for j in range(Uin.shape[1]):
        Uin[i, j] = 0.0
    Uin[i, U.CONTACT_KEY] = 1.0
    Uin[i, U.GEAR_TYPE_SWITCH] = 1.0
    Uin[i, U.AUTOMATIC_GEAR] = 6.0
    closed = CFG[C_CLOSED] > 0.5
    length = CFG[C_LENGTH]
    lateral = CFG[C_INIT_LATERAL] * (2.0 * r_lat - 1.0)
    dhead = CFG[C_INIT_HEADING] * (2.0 * r_head - 1.0)
    if CFG[C_RANDOM_START] > 0.5 and closed:
        cx, cy, ch = point_at(TR, closed, length, r_s * length)
    else:
        cx = CFG[C_START_X]
        cy = CFG[C_START_Y]
        ch = CFG[C_START_HEADING]
    E[i, E_ORIGIN_X] = cx - math.sin(ch) * lateral
    E[i, E_ORIGIN_Y] = cy + math.cos(ch) * lateral
    E[i, E_ORIGIN_HEADING] = ch + dhead
    E[i, E_ORIGIN_COS] = math.cos(ch + dhead)
    E[i, E_ORIGIN_SIN] = math.sin(ch + dhead)
    seg, s, _, _ = project_global(TR, E[i, E_ORIGIN_X], E[i, E_ORIGIN_Y])
    E[i, E_SEGMENT] = seg
    E[i, E_S] = s
    E[i, E_PROGRESS] = 0.0
    E[i, E_STEPS] = 0.0
    E[i, E_INTEGRAL] = 0.0
    E[i, E_AX_FILTERED] = 0.0
    E[i, E_POOL] = k
    E[i, E_NEEDS_RESET] = 0.0
    E[i, E_LAP_TIME] = math.nan
    return k


@jit_inline
def _reward_and_end(i, ds, vx, E, CFG, REW, TERM, TRUNC):
    """Reward, termination and truncation of car i after a control step (docs/gym.md)."""
    lat = E[i, E_LATERAL]
    herr = E[i, E_HEADING_ERROR]
    tc = CFG[C_DT] * CFG[C_N_SUB]
    off = abs(lat) > CFG[C_HALF_WIDTH]
    finished = False
    if CFG[C_CLOSED] > 0.5:
        finished = E[i, E_PROGRESS] >= CFG[C_LENGTH]
    else:
        finished = E[i, E_S] >= CFG[C_LENGTH] - 1e-6
    if CFG[C_TASK] == TASK_PATH_FOLLOW:
        ev = (vx - CFG[C_TARGET_SPEED]) / CFG[C_SIGMA_SPEED]
        ey = lat / CFG[C_SIGMA_LATERAL]
        r = max(math.cos(herr), 0.0) * math.exp(-0.5 * (ey * ey + ev * ev))
        ended = off or abs(herr) > CFG[C_MAX_HEADING_ERROR] or (finished and CFG[C_CLOSED] < 0.5)
    else:
        r = ds / CFG[C_PROGRESS_SCALE] - CFG[C_TIME_COST] * tc
        if off:
            r -= CFG[C_OFF_TRACK_PENALTY]
        ended = off or finished
    if finished and math.isnan(E[i, E_LAP_TIME]):
        E[i, E_LAP_TIME] = E[i, E_STEPS] * tc
    REW[i] = r
    TERM[i] = ended
    TRUNC[i] = (not ended) and E[i, E_STEPS] >= CFG[C_MAX_STEPS]
    if TERM[i] or TRUNC[i]:
        E[i, E_NEEDS_RESET] = 1.0


#: What a fleet call does with each car: STEP every car (a car whose episode has ended is
#: reset instead: Gymnasium's next-step autoreset, reward 0, not terminated, not truncated),
#: or RESET the cars whose mask is set (the others are left alone).
STEP, RESET = 0, 1


@jit_inline
def _apply_action(p, a, u, by_wire):
    """A car's action into its inputs ``u``; returns the acceleration request [m/s²]. In the
    cockpit mode the action is the steering wheel and the throttle and brake pedals (request
    0); by wire it is a road-wheel angle, held as the steering wheel, and a request in g that
    drives the pedals each step."""
    if by_wire:
        steer = a[0] / p[P.DELTA_MAX]
        u[U.STEERING_WHEEL] = min(max(steer, -1.0), 1.0)  # the steering rack's end stop
        return a[1] * p[P.GRAVITY]
    u[U.STEERING_WHEEL] = a[0]
    u[U.THROTTLE_PEDAL] = a[1]
    u[U.BRAKE_PEDAL] = a[2]
    return 0.0


def _fleet_body(evaluate_model):

    def fleet(mode, mask, A, P_POOL, TAB_POOL, X0_POOL, X, Uin, YO, E, RNG, TR, CFG, OBS, REW, TERM, TRUNC, OUT, scale):
        """One control period of every car (``mode`` STEP), or the reset of the cars of ``mask``
        (RESET): ``prange`` over the cars, a plain loop in the serial kernel. Each car is on
        its own, so its numbers do not depend on how many cars share the call or on the loop.
        The model's step stands once in the loop (a start is a period of no steps, then the
        outputs of the new state): the kernel holds one copy of the step, not three."""
        for i in prange(X.shape[0]):
            if mode == RESET and not mask[i]:
                continue
            dt = CFG[C_DT]
            starting = mode == RESET or E[i, E_NEEDS_RESET] > 0.5
            if starting:
                k = start_car(i, P_POOL, X0_POOL, X, Uin, E, RNG, TR, CFG)
            else:
                k = int(E[i, E_POOL])
            p = P_POOL[k]
            tab = TAB_POOL[k]
            x0 = X0_POOL[k]
            x = X[i]
            u = Uin[i]
            y = YO[i]
            flat = tab.reshape(tab.size)
            by_wire = CFG[C_MODE] == MODE_BY_WIRE and not starting
            a_request = 0.0 if starting else _apply_action(p, A[i], u, by_wire)
            t_peak = peak_engine_torque(p, tab) if by_wire else 0.0
            n_steps = 0 if starting else int(CFG[C_N_SUB])
            for j in range(n_steps + 1):
                advance = j < n_steps
                if by_wire and advance:
                    E[i, E_AX_FILTERED] = ax_low_pass(E[i, E_AX_FILTERED], y[Y.AX_MPS2], dt)
                    thr, brk, E[i, E_INTEGRAL] = by_wire_pedals(
                        p,
                        t_peak,
                        a_request,
                        E[i, E_AX_FILTERED],
                        y[Y.VX_MPS],
                        int(y[Y.GEAR]),
                        y[Y.CLUTCH_STATE] == CLUTCH_LOCKED,
                        E[i, E_INTEGRAL],
                        dt,
                    )
                    u[U.THROTTLE_PEDAL] = thr
                    u[U.BRAKE_PEDAL] = brk
                engine_running_output(x, y)  # of the row's state, before the step advances it
                evaluate_model(p, tab, flat, x0, x, u, dt, y, advance)
            if starting:
                _observe(i, X, YO, E, TR, CFG, OBS, OUT, scale)
                E[i, E_PROGRESS] = 0.0
                if mode == STEP:
                    REW[i] = 0.0
                    TERM[i] = False
                    TRUNC[i] = False
            else:
                E[i, E_STEPS] += 1.0
                ds = _observe(i, X, YO, E, TR, CFG, OBS, OUT, scale)
                _reward_and_end(i, ds, YO[i, Y.VX_MPS], E, CFG, REW, TERM, TRUNC)

    return fleet


#: The fleet kernels, ``FLEET[parallel][model_name(p)]``: the serial one for few cars (a
#: vector env of few cars, the single env), the parallel one on all cores.
FLEET = {
    True: Kernels(_fleet_body, "fleet_parallel", MODEL_STEPS, parallel=True),
    False: Kernels(_fleet_body, "fleet_serial", MODEL_STEPS),
}


@jit
def first_bad_action(A, lo, hi):
    """(car, component) of the first action that is NaN or outside [lo, hi]; (-1, -1) if none."""
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            v = A[i, j]
            if not (v >= lo[j] and v <= hi[j]):
                return i, j
    return -1, -1


def _raw_steps_body(evaluate_model):

    def raw_steps(P_POOL, TAB_POOL, X0_POOL, X, Uin, YO, dt, n_sub):
        """The bare physics the environments wrap, for the benchmark: ``n_sub`` vehicle steps
        per car with held inputs and nothing else."""
        p = P_POOL[0]
        tab = TAB_POOL[0]
        x0 = X0_POOL[0]
        flat = tab.reshape(tab.size)
        for i in prange(X.shape[0]):
            x = X[i]
            u = Uin[i]
            y = YO[i]
            for _ in range(n_sub):
                engine_running_output(x, y)  # of the row's state, before the step advances it
                evaluate_model(p, tab, flat, x0, x, u, dt, y, True)

    return raw_steps


#: The benchmark's bare physics, ``RAW_STEPS[parallel][model_name(p)]``.
RAW_STEPS = {
    True: Kernels(_raw_steps_body, "raw_steps_parallel", MODEL_STEPS, parallel=True),
    False: Kernels(_raw_steps_body, "raw_steps_serial", MODEL_STEPS),
}
