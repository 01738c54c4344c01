"""The one per-step cue function, used offline (``singletrack cue``) and live
(``serve --motion``): one output row of the car in, one cue row out.

Per step (SI inside; the row is in edge units, as the CSV, the log and the
server's output datagram have it):

1. specific force at the driver's head, car frame: ``f = a + w' x r + w x (w x r) - g_b``
   with r the head relative to the CoG and g_b gravity in the car frame (the
   car's roll and pitch integrated from its rates; a flat road gives zero);
2. the washout (``washout.py``): translational channels on ``f - (0, 0, g)``, tilt
   coordination ``theta = -asin(k_x f_x,lp / g)``, ``phi = +asin(k_y f_y,lp / g)``
   limited in angle, rate and rate of change, rotational channels on p, q, r;
3. the pose of the head (displacement; roll = high-passed roll + tilt, pitch
   likewise, yaw) through the stroke limiter and the inverse kinematics
   (``platform.py``) to six absolute leg lengths;
4. the platform's motion at the head from the limited pose (second difference
   of the head position, first difference of the angles), its specific force
   ``R^T (a + (0, 0, g))``, and the perceived signals (``perception.py``) of car
   and platform.

Everything a step remembers is in the state vector ``s`` (layout ``S_*``); the
first step starts every filter in the steady state of its first input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._jit import jit
from ..errors import ParameterError
from ..signals import OUTPUT_NAMES
from .perception import PerceptionParams
from .platform import (
    G_HEAD,
    STROKE_ASYMPTOTE,
    TRANSLATIONAL_FRAMES,
    Platform,
    leg_lengths,
    limit_pose,
    limit_pose_from,
    load_platform,
    rotation,
    stroke_used,
    stroke_used_smooth,
)
from .washout import N_STATES, WashoutParams, discretise, step_peak

DEG = math.pi / 180.0
RAD_TO_DEG = 180.0 / math.pi

#: Driver's head relative to the CoG of the default car, the BMW E90 [m] (x forward,
#: y left, z up); docs/motion.md gives the estimate. A vehicle file may set
#: ``[driver] head_position_m``.
E90_HEAD_POSITION_M = (-0.25, 0.37, 0.62)

# filters, in the order of the discrete matrices
F_SURGE, F_SWAY, F_HEAVE, F_TILT_X, F_TILT_Y, F_ROLL, F_PITCH, F_YAW = range(8)
F_OTO_CAR = 8  # x, y, z
F_SCC_CAR = 11  # roll, pitch, yaw
F_OTO_PLAT = 14
F_SCC_PLAT = 17
N_FILTERS = 20

# parameter vector
C_DT, C_G, C_HEAD, C_TILT_GAIN_X, C_TILT_GAIN_Y, C_TILT_RATE, C_TILT_MAX, C_THR = 0, 1, 2, 5, 6, 7, 8, 9
C_TILT_ACC = 15
C_LIMITS = 16  # 1: the limits (input scaling, tilt limits, stroke limiter, hold) act; 0: the bare filters
C_SAT = 17  # 6 values: 1 / saturation level of the surge, sway, heave force and roll, pitch, yaw rate inputs (0: none)
C_HOLD_S = 23  # how long a reset or a fade-out takes the last pose back to neutral [s]
C_FRAME = 24  # translational channels on the force in 0: the car's frame, 1: the inertial frame (Reid & Nahon)
C_N = 25

# state vector: filter states, then the rest
S_TILT_ROLL = 3 * N_FILTERS  # tilt roll angle, then its rate
S_TILT_PITCH = S_TILT_ROLL + 2  # tilt pitch angle, then its rate
S_CAR_ROLL = S_TILT_ROLL + 4
S_CAR_PITCH = S_TILT_ROLL + 5
S_POS1 = S_TILT_ROLL + 6  # limited head displacement one step back (3), then two steps back (3)
S_POS2 = S_POS1 + 3
S_ANG1 = S_POS2 + 3  # limited angles one step back (3)
S_STARTED = S_ANG1 + 3
S_ANG2 = S_STARTED + 1  # limited angles two steps back (3)
S_CEN1 = S_ANG2 + 3  # upper-joint centroid displacement one step back (3)
S_HAS_POSE = S_CEN1 + 3  # 1 once a pose was output: a reset then starts from it
S_HOLD = S_HAS_POSE + 1  # the pose at the last reset or fade-out (6), then its velocity (6)
S_HOLDV = S_HOLD + 6
S_HOLD_T = S_HOLDV + 6  # time since that reset or fade-out [s]
S_STOPPED = S_HOLD_T + 1  # 1 after fade_out(): the washout's pose is no longer followed
S_RATE1 = S_STOPPED + 1  # the car's roll and pitch rate one step back [rad/s] (2)
S_HOLD_KNEE = S_RATE1 + 2  # after fade_out(): where the soft stroke limit starts (the last pose's share or the knee)
S_N = S_HOLD_KNEE + 1

CUE_COLUMNS: tuple[str, ...] = (
    ("time_s", "surge_m", "sway_m", "heave_m", "roll_deg", "pitch_deg", "yaw_deg")
    + tuple(f"leg{i}_m" for i in range(1, 7))
    + ("car_fx_mps2", "car_fy_mps2", "car_fz_mps2", "platform_fx_mps2", "platform_fy_mps2", "platform_fz_mps2")
    + ("platform_roll_rate_dps", "platform_pitch_rate_dps", "platform_yaw_rate_dps")
    + ("perceived_car_fx_mps2", "perceived_car_fy_mps2", "perceived_car_fz_mps2")
    + ("perceived_platform_fx_mps2", "perceived_platform_fy_mps2", "perceived_platform_fz_mps2")
    + ("perceived_car_roll_rate_dps", "perceived_car_pitch_rate_dps", "perceived_car_yaw_rate_dps")
    + ("perceived_platform_roll_rate_dps", "perceived_platform_pitch_rate_dps", "perceived_platform_yaw_rate_dps")
    + ("limiter_scale",)
    + ("tilt_roll_deg", "tilt_pitch_deg", "stroke_used")
    + ("head_vx_mps", "head_vy_mps", "head_vz_mps")
    + ("centroid_x_m", "centroid_y_m", "centroid_z_m", "centroid_vx_mps", "centroid_vy_mps", "centroid_vz_mps")
)
N_CUE = len(CUE_COLUMNS)
#: The leading columns the cue datagram carries: time, pose, legs.
N_POSE_LEGS = 13
O_CAR_F, O_PLAT_F, O_PLAT_W, O_PERC_CAR_F, O_PERC_PLAT_F, O_PERC_CAR_W, O_PERC_PLAT_W, O_SCALE = (
    13,
    16,
    19,
    22,
    25,
    28,
    31,
    34,
)
O_TILT, O_STROKE, O_HEAD_V, O_CEN, O_CEN_V = 35, 37, 38, 41, 44

#: The cue's step [s]: from the model's smallest step to 10 Hz (docs/motion.md).
CUE_DT_MIN_S = 1e-5
CUE_DT_MAX_S = 0.1

#: The output columns the cue reads and the largest magnitude it takes of each, in the
#: column's unit: far beyond a car (100 g, 10 turns a second, 10^5 deg/s^2), so only a
#: broken value (NaN, inf, 1e308) is refused (docs/motion.md#input-checks).
CUE_INPUT_LIMITS: dict[str, float] = {
    "time_s": 1e7,
    "ax_mps2": 1000.0,
    "ay_mps2": 1000.0,
    "az_mps2": 1000.0,
    "roll_rate_dps": 3600.0,
    "pitch_rate_dps": 3600.0,
    "yaw_rate_dps": 3600.0,
    "roll_acc_dps2": 1e5,
    "pitch_acc_dps2": 1e5,
    "yaw_acc_dps2": 1e5,
}

#: ``--precision signal`` decimals of the cue columns whose unit alone would keep too few:
#: platform displacements and legs to a micrometre, the limiter's factor to 1e-6.
CUE_DECIMALS_BY_NAME: dict[str, int] = {
    **{n: 6 for n in ("surge_m", "sway_m", "heave_m")},
    **{f"leg{i}_m": 6 for i in range(1, 7)},
    "limiter_scale": 6,
    "stroke_used": 6,
    **{f"head_v{a}_mps": 6 for a in "xyz"},
    **{f"centroid_{a}_m": 6 for a in "xyz"},
    **{f"centroid_v{a}_mps": 6 for a in "xyz"},
}


class CueError(ParameterError):
    """A cue step size or an input row the cue cannot use."""

    def __init__(self, message: str | list[str]):
        super().__init__([message] if isinstance(message, str) else list(message))


def check_dt(dt: object, label: str = "cue") -> float:
    """``dt`` as a float if it is a finite number within [CUE_DT_MIN_S, CUE_DT_MAX_S], else a one-line CueError."""
    number = not isinstance(dt, bool) and isinstance(dt, (int, float, np.floating))
    value = float(dt) if number else math.nan  # type: ignore[arg-type]
    if not (number and CUE_DT_MIN_S <= value <= CUE_DT_MAX_S):
        shown = repr(value) if number else repr(dt)
        raise CueError(
            f"{label}: dt_s = {shown}: the cue's step must be a number within [{CUE_DT_MIN_S:g}, {CUE_DT_MAX_S:g}] s"
        )
    return value


def check_rows(rows: np.ndarray, label: str = "rows", first_row: int = 1) -> None:
    """A one-line CueError at the first non-finite or out-of-limit value in a column the cue
    reads (CUE_INPUT_LIMITS), naming ``label``, the column, the row (``first_row`` is the
    number of rows[0]), its time and the value."""
    cols = [OUTPUT_NAMES.index(n) for n in CUE_INPUT_LIMITS]
    limits = np.array(list(CUE_INPUT_LIMITS.values()))
    sub = rows[:, cols]
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(sub) <= limits)  # NaN compares false
    if not bad.any():
        return
    k, j = (int(v) for v in np.argwhere(bad)[0])
    name = list(CUE_INPUT_LIMITS)[j]
    t = float(rows[k, _T])
    unit = name.rsplit("_", 1)[1]
    when = "" if name == "time_s" else f" (time_s = {t!r})"
    raise CueError(
        f"{label}: {name} = {float(sub[k, j])!r} at row {first_row + k}{when}: "
        f"must be finite, within +-{limits[j]:g} {unit} (docs/motion.md)"
    )


_AX, _AY, _AZ = (OUTPUT_NAMES.index(n) for n in ("ax_mps2", "ay_mps2", "az_mps2"))
_P, _Q, _R = (OUTPUT_NAMES.index(n) for n in ("roll_rate_dps", "pitch_rate_dps", "yaw_rate_dps"))
_PD, _QD, _RD = (OUTPUT_NAMES.index(n) for n in ("roll_acc_dps2", "pitch_acc_dps2", "yaw_acc_dps2"))
_T = OUTPUT_NAMES.index("time_s")
assert _Q == _P + 1 and _R == _P + 2, "the rates are consecutive outputs"


@jit
def filter_step(i: int, u: float, Ad, Bd, Cd, Dd, G, s, started: bool, o) -> None:
    """Outputs o[0:3] of discrete filter i for input u, then its state update."""
    b = 3 * i
    if not started:
        for j in range(3):
            s[b + j] = G[i, j] * u
    x0, x1, x2 = s[b], s[b + 1], s[b + 2]
    for j in range(3):
        o[j] = Cd[i, j, 0] * x0 + Cd[i, j, 1] * x1 + Cd[i, j, 2] * x2 + Dd[i, j] * u
    for j in range(3):
        s[b + j] = Ad[i, j, 0] * x0 + Ad[i, j, 1] * x1 + Ad[i, j, 2] * x2 + Bd[i, j] * u


@jit
def dead_zone(x: float, threshold: float) -> float:
    if x > threshold:
        return x - threshold
    if x < -threshold:
        return x + threshold
    return 0.0


@jit
def soft_limit(x: float, inverse_level: float) -> float:
    """``L tanh(x / L)`` with 1 / L given (0: x unchanged): slope 1 at zero, never beyond
    +-L, and the sign of x kept, so a sustained force is scaled, never reversed."""
    if inverse_level == 0.0:
        return x
    return math.tanh(x * inverse_level) / inverse_level


@jit
def head_specific_force(c, s, y, started: bool, f) -> None:
    """Specific force at the driver's head in the car frame [m/s^2] (step 1). The roll and
    pitch accelerations are the backward difference of the car's rates (the model's
    roll_acc_dps2 and pitch_acc_dps2 are low-passed over road bumps), lag dt / 2."""
    p, q, r = y[_P] * DEG, y[_Q] * DEG, y[_R] * DEG
    if started:
        pd, qd = (p - s[S_RATE1]) / c[C_DT], (q - s[S_RATE1 + 1]) / c[C_DT]
    else:
        pd, qd = y[_PD] * DEG, y[_QD] * DEG
    rd = y[_RD] * DEG
    s[S_RATE1], s[S_RATE1 + 1] = p, q
    hx, hy, hz = c[C_HEAD], c[C_HEAD + 1], c[C_HEAD + 2]
    wrx, wry, wrz = q * hz - r * hy, r * hx - p * hz, p * hy - q * hx
    g = c[C_G]
    phi, theta = s[S_CAR_ROLL], s[S_CAR_PITCH]
    f[0] = y[_AX] + (qd * hz - rd * hy) + (q * wrz - r * wry) - g * math.sin(theta)
    f[1] = y[_AY] + (rd * hx - pd * hz) + (r * wrx - p * wrz) + g * math.sin(phi) * math.cos(theta)
    f[2] = y[_AZ] + (pd * hy - qd * hx) + (p * wry - q * wrx) + g * math.cos(phi) * math.cos(theta)


@jit
def tilt_axis(c, s, k: int, target: float) -> None:
    """One tilt angle s[k] (its rate in s[k + 1]) towards ``target``: the fastest
    approach whose rate stays within the rate limit and changes by at most the
    acceleration limit per step, so the tilt rate never jumps. The approach rate
    is the discrete braking curve: from rate r, steps that each take a dt off it
    cover r^2 / (2 a) + r dt / 2, so r = a (sqrt(dt^2 / 4 + 2 |e| / a) - dt / 2).
    The angle never leaves the angle limit."""
    dt, rmax, amax, lim = c[C_DT], c[C_TILT_RATE], c[C_TILT_ACC], c[C_TILT_MAX]
    e = target - s[k]
    rc = min(rmax, amax * (math.sqrt(0.25 * dt * dt + 2.0 * abs(e) / amax) - 0.5 * dt))
    if e < 0.0:
        rc = -rc
    r = s[k + 1]
    r += min(max(rc - r, -amax * dt), amax * dt)
    new = min(max(s[k] + r * dt, -lim), lim)
    s[k + 1] = (new - s[k]) / dt
    s[k] = new


@jit
def tilt_step(c, s, target_roll: float, target_pitch: float, started: bool) -> None:
    """Rate- and acceleration-limited tilt towards the (angle-limited) targets, from
    neutral at rest on the first step (the fade-in: the tilt ramps up under its own
    limits). Without limits the tilt is the target itself."""
    if c[C_LIMITS] == 0.0:
        s[S_TILT_ROLL] = target_roll
        s[S_TILT_PITCH] = target_pitch
        return
    if not started:
        for j in range(4):
            s[S_TILT_ROLL + j] = 0.0
        return
    tilt_axis(c, s, S_TILT_ROLL, target_roll)
    tilt_axis(c, s, S_TILT_PITCH, target_pitch)


@jit
def tilt_target(c, f_lp: float) -> float:
    """asin(f_lp / g), the argument held inside +-sin(angle limit)."""
    lim = math.sin(c[C_TILT_MAX])
    x = f_lp / c[C_G]
    if x > lim:
        x = lim
    elif x < -lim:
        x = -lim
    return math.asin(x)


@jit
def platform_motion(c, geo, s, pose, R, started: bool, out) -> None:
    """Head acceleration, specific force and body rates of the limited pose, and the head's
    and the upper-joint centroid's velocity (step 4). The first pose of a cue (not of a
    reset: the pose carries on from the last one) starts at rest."""
    dt = c[C_DT]
    hx, hy, hz = geo[G_HEAD], geo[G_HEAD + 1], geo[G_HEAD + 2]
    cen = np.empty(3)
    for j in range(3):  # centroid displacement d + h - R h, base frame
        cen[j] = pose[j] + geo[G_HEAD + j] - (R[j, 0] * hx + R[j, 1] * hy + R[j, 2] * hz)
    if s[S_HAS_POSE] == 0.0:
        for j in range(3):
            s[S_POS1 + j] = pose[j]
            s[S_POS2 + j] = pose[j]
            s[S_ANG1 + j] = pose[3 + j]
            s[S_ANG2 + j] = pose[3 + j]
            s[S_CEN1 + j] = cen[j]
        s[S_HAS_POSE] = 1.0
    a = np.empty(3)
    for j in range(3):
        a[j] = (pose[j] - 2.0 * s[S_POS1 + j] + s[S_POS2 + j]) / (dt * dt)
        out[O_HEAD_V + j] = (pose[j] - s[S_POS1 + j]) / dt
        out[O_CEN + j] = cen[j]
        out[O_CEN_V + j] = (cen[j] - s[S_CEN1 + j]) / dt
    a[2] += c[C_G]
    for j in range(3):  # R^T (a + g)
        out[O_PLAT_F + j] = R[0, j] * a[0] + R[1, j] * a[1] + R[2, j] * a[2]
    phi, theta = pose[3], pose[4]
    dphi = (pose[3] - s[S_ANG1]) / dt
    dtheta = (pose[4] - s[S_ANG1 + 1]) / dt
    dpsi = (pose[5] - s[S_ANG1 + 2]) / dt
    out[O_PLAT_W] = dphi - dpsi * math.sin(theta)
    out[O_PLAT_W + 1] = dtheta * math.cos(phi) + dpsi * math.sin(phi) * math.cos(theta)
    out[O_PLAT_W + 2] = -dtheta * math.sin(phi) + dpsi * math.cos(phi) * math.cos(theta)
    for j in range(3):
        s[S_POS2 + j] = s[S_POS1 + j]
        s[S_POS1 + j] = pose[j]
        s[S_ANG2 + j] = s[S_ANG1 + j]
        s[S_ANG1 + j] = pose[3 + j]
        s[S_CEN1 + j] = cen[j]


@jit
def perceive(c, Ad, Bd, Cd, Dd, G, s, started: bool, out) -> None:
    """Otolith and canal outputs with thresholds, car and platform (step 4)."""
    o = np.empty(3)
    g = c[C_G]
    for j in range(3):
        dev = -g if j == 2 else 0.0
        filter_step(F_OTO_CAR + j, out[O_CAR_F + j] + dev, Ad, Bd, Cd, Dd, G, s, started, o)
        out[O_PERC_CAR_F + j] = dead_zone(o[0], c[C_THR + j])
        filter_step(F_OTO_PLAT + j, out[O_PLAT_F + j] + dev, Ad, Bd, Cd, Dd, G, s, started, o)
        out[O_PERC_PLAT_F + j] = dead_zone(o[0], c[C_THR + j])
        filter_step(F_SCC_CAR + j, out[O_PERC_CAR_W + j], Ad, Bd, Cd, Dd, G, s, started, o)
        out[O_PERC_CAR_W + j] = dead_zone(o[0], c[C_THR + 3 + j]) * RAD_TO_DEG
        filter_step(F_SCC_PLAT + j, out[O_PLAT_W + j], Ad, Bd, Cd, Dd, G, s, started, o)
        out[O_PERC_PLAT_W + j] = dead_zone(o[0], c[C_THR + 3 + j]) * RAD_TO_DEG
        out[O_PLAT_W + j] *= RAD_TO_DEG


@jit
def hold_pose(c, s, rest) -> None:
    """Adds to ``rest`` the pose of the last reset or fade-out, taken back to neutral by a
    cubic Hermite curve from its position and velocity to rest at neutral over C_HOLD_S:
    position and velocity stay continuous through a reset."""
    T = c[C_HOLD_S]
    t = s[S_HOLD_T] + c[C_DT]
    if t > T:
        return
    tau = t / T
    h00 = (2.0 * tau - 3.0) * tau * tau + 1.0
    h10 = ((tau - 2.0) * tau + 1.0) * tau
    for j in range(6):
        rest[j] += s[S_HOLD + j] * h00 + s[S_HOLDV + j] * T * h10
    s[S_HOLD_T] = t


@jit
def inertial_force(c, s, f, R, fi) -> None:
    """The translational channels' force: ``f`` itself, or with C_FRAME = 1 (Reid & Nahon's
    inertial frame) ``R f`` with R the platform's last attitude, so the head is moved only
    by the part of the force the tilt does not already give."""
    if c[C_FRAME] == 0.0 or s[S_HAS_POSE] == 0.0:
        for j in range(3):
            fi[j] = f[j]
        return
    rotation(s[S_ANG1], s[S_ANG1 + 1], s[S_ANG1 + 2], R)
    for j in range(3):
        fi[j] = R[j, 0] * f[0] + R[j, 1] * f[1] + R[j, 2] * f[2]


@jit
def cue_step(c, geo, Ad, Bd, Cd, Dd, G, s, y, out) -> None:
    """One cue row ``out`` (CUE_COLUMNS) from one output row ``y`` (edge units); ``s`` is the state."""
    started = s[S_STARTED] != 0.0
    limits = c[C_LIMITS] != 0.0
    f = np.empty(3)
    o = np.empty(3)
    pose = np.empty(6)
    R = np.empty((3, 3))
    legs = np.empty(6)
    head_specific_force(c, s, y, started, f)
    g = c[C_G]
    fi = np.empty(3)
    inertial_force(c, s, f, R, fi)
    for j in range(3):
        u = soft_limit(fi[j] - (g if j == 2 else 0.0), c[C_SAT + j])
        filter_step(F_SURGE + j, u, Ad, Bd, Cd, Dd, G, s, started, o)
        pose[j] = o[0]
    filter_step(F_TILT_X, c[C_TILT_GAIN_X] * f[0], Ad, Bd, Cd, Dd, G, s, started, o)
    tp = -tilt_target(c, o[0])
    filter_step(F_TILT_Y, c[C_TILT_GAIN_Y] * f[1], Ad, Bd, Cd, Dd, G, s, started, o)
    tr = tilt_target(c, o[0])
    tilt_step(c, s, tr, tp, started)
    for j in range(3):
        filter_step(F_ROLL + j, soft_limit(y[_P + j] * DEG, c[C_SAT + 3 + j]), Ad, Bd, Cd, Dd, G, s, started, o)
        pose[3 + j] = o[0]
    tilt = np.zeros(6)
    tilt[3] = s[S_TILT_ROLL]
    tilt[4] = s[S_TILT_PITCH]
    if s[S_STOPPED] != 0.0:
        tilt[3] = tilt[4] = 0.0
        for j in range(6):
            pose[j] = 0.0
    scale = 1.0
    if limits and s[S_STOPPED] != 0.0:
        hold_pose(c, s, pose)  # the last pose itself: the soft limit starts where it was
        scale = limit_pose_from(geo, s[S_HOLD_KNEE], tilt, pose, R, legs)
    elif limits:
        hold_pose(c, s, pose)
        scale = limit_pose(geo, tilt, pose, R, legs)
    else:
        leg_lengths(geo, tilt, pose, 1.0, R, legs)
    for j in range(6):
        pose[j] = tilt[j] + scale * pose[j]
    out[0] = y[_T]
    for j in range(3):
        out[1 + j] = pose[j]
        out[4 + j] = pose[3 + j] * RAD_TO_DEG
        out[O_CAR_F + j] = f[j]
        out[O_PERC_CAR_W + j] = y[_P + j] * DEG  # the canals' input, replaced by their output in perceive()
    for i in range(6):
        out[7 + i] = legs[i]
    out[O_TILT] = tilt[3] * RAD_TO_DEG
    out[O_TILT + 1] = tilt[4] * RAD_TO_DEG
    out[O_STROKE] = stroke_used(geo, legs)
    platform_motion(c, geo, s, pose, R, started, out)
    perceive(c, Ad, Bd, Cd, Dd, G, s, started, out)
    out[O_SCALE] = scale
    dt = c[C_DT]
    s[S_CAR_ROLL] += y[_P] * DEG * dt
    s[S_CAR_PITCH] += y[_Q] * DEG * dt
    s[S_STARTED] = 1.0


def head_position(vehicle) -> tuple[float, float, float]:
    """The driver's head relative to the CoG from ``[driver] head_position_m`` of the
    vehicle file, else the E90 default."""
    values = getattr(vehicle, "values", {}) or {}
    v = values.get("driver.head_position_m")
    if v is None:
        return E90_HEAD_POSITION_M
    if not (isinstance(v, list) and len(v) == 3):
        raise ParameterError([f"{vehicle.path}: driver.head_position_m = {v!r}: must be [x, y, z] in metres"])
    return float(v[0]), float(v[1]), float(v[2])


#: Stroke budgets of the limits, as shares of the way from a leg's neutral length to its end
#: (docs/motion.md#limits): the tilt alone (any roll and pitch within the tilt-angle limit)
#: stays inside TILT_SHARE, a sustained force's displacement alone inside TRANSLATION_SHARE,
#: a sustained rate's angle alone inside ROTATION_SHARE; what a drive adds up beyond is
#: the stroke limiter's.
TILT_SHARE = 0.7
TRANSLATION_SHARE = (0.5, 3.0, 0.5)
ROTATION_SHARE = 0.3
#: How long a reset or a fade-out takes the platform from its last pose to neutral [s].
HOLD_S = 1.5
#: The highest share where the soft stroke limit may start after a fade-out: just below its
#: asymptote, so a fade-out from a pose the limiter holds deep in the soft zone (a share up to
#: the asymptote) starts at that pose and does not squash it again (a 0.99 cap gave a leg
#: acceleration of 237 m/s^2 at a server's stop after a hard braked turn).
FADE_KNEE_MAX = STROKE_ASYMPTOTE - 1e-6


@dataclass
class CueSettings:
    """Washout and perception settings; ``washout=None`` takes the platform file's.
    ``limits=False`` runs the bare documented filters: no input scaling, no tilt-rate or
    angle limit (the tilt is asin of the low-passed force), no stroke limiter, no fade."""

    washout: WashoutParams | None = None
    perception: PerceptionParams = field(default_factory=PerceptionParams)
    limits: bool = True
    #: the translational channels' input: "car" (the car-frame specific force) or "inertial"
    #: (Reid & Nahon: rotated by the platform's attitude, so the tilt's share is not cued twice);
    #: None takes the platform file's ``[washout] translational_frame`` (default car)
    translational_frame: str | None = None


@dataclass(frozen=True)
class CueLimits:
    """What the limits of one cue come to on its platform (docs/motion.md#limits)."""

    tilt_angle_limit_deg: float  # the tilt-angle limit used: the washout's, or less where the rig needs it
    rig_tilt_limit_deg: float  # the largest tilt (roll and pitch together) inside TILT_SHARE
    saturation: tuple[float, ...]  # input levels: surge, sway, heave [m/s^2]; roll, pitch, yaw [deg/s]


def cue_limits(platform: Platform, w: WashoutParams) -> CueLimits:
    """The tilt-angle limit and the input saturation levels of ``w`` on ``platform``: a
    channel's level is its stroke budget over its step peak (washout.step_peak), so a
    sustained input at the level moves that axis alone by its budget."""
    rig_tilt = platform.tilt_limit_deg(TILT_SHARE)
    filters = w.filters()
    levels = []
    for axis, index in ((0, F_SURGE), (1, F_SWAY), (2, F_HEAVE), (3, F_ROLL), (4, F_PITCH), (5, F_YAW)):
        share, top = (TRANSLATION_SHARE[axis], 2.0) if axis < 3 else (ROTATION_SHARE, math.radians(45.0))
        budget = platform.budget(axis, share, top)
        peak = step_peak(filters[index])
        level = budget / peak if peak > 0.0 else math.inf
        levels.append(level if axis < 3 else math.degrees(level))
    return CueLimits(min(w.tilt_angle_limit_deg, rig_tilt), rig_tilt, tuple(levels))


@jit
def cue_rows(c, geo, Ad, Bd, Cd, Dd, G, s, rows, table) -> None:
    """``cue_step`` over consecutive output rows into ``table`` (one cue row each), in one
    compiled loop: the same step as ``Cue.step``, without a call from Python per row."""
    for k in range(rows.shape[0]):
        cue_step(c, geo, Ad, Bd, Cd, Dd, G, s, rows[k], table[k])


def run_rows(cue, rows: np.ndarray, after_reset: bool = False) -> np.ndarray:
    """The cue table of consecutive output rows for any cue with ``reset(smooth=)`` and
    ``fill_rows`` (the classical :class:`Cue` and the optimal ``MpcCue``): the rows checked
    first, then one step each from a fresh state, or with ``after_reset`` from a smooth
    ``reset()``."""
    check_rows(rows)
    cue.reset(smooth=after_reset)
    table = np.empty((rows.shape[0], N_CUE))
    cue.fill_rows(np.ascontiguousarray(rows, dtype=np.float64), table)
    return table


class Cue:
    """The cue of one drive: parameters, platform, discrete filters and the state.

    ``step(row)`` turns one output row into one cue row (the same compiled
    ``cue_step`` offline and live); ``reset()`` starts again from the next row."""

    def __init__(
        self,
        dt: float,
        platform: str | Platform | None = None,
        head_position_m=E90_HEAD_POSITION_M,
        gravity_mps2: float = 9.81,
        settings: CueSettings | None = None,
    ):
        self.platform = load_platform(platform)
        given = settings or CueSettings()
        w = given.washout if given.washout is not None else self.platform.washout
        w.check()
        self.washout: WashoutParams = w
        frame = (
            given.translational_frame if given.translational_frame is not None else self.platform.translational_frame
        )
        if frame not in TRANSLATIONAL_FRAMES:
            raise CueError(f"translational_frame = {frame!r}: allowed values are " + ", ".join(TRANSLATIONAL_FRAMES))
        self.settings = CueSettings(
            washout=w, perception=given.perception, limits=given.limits, translational_frame=frame
        )
        self.dt = check_dt(dt)
        per = self.settings.perception
        self.c = np.zeros(C_N)
        self.c[C_DT] = self.dt
        self.c[C_G] = gravity_mps2
        self.c[C_HEAD : C_HEAD + 3] = head_position_m
        self.c[C_TILT_GAIN_X] = w.tilt_gain_x
        self.c[C_TILT_GAIN_Y] = w.tilt_gain_y
        self.c[C_TILT_RATE] = w.tilt_rate_limit_dps * DEG
        self.c[C_TILT_ACC] = w.tilt_acc_limit_dps2 * DEG
        self.c[C_FRAME] = TRANSLATIONAL_FRAMES.index(frame)
        self.limits: CueLimits | None = cue_limits(self.platform, w) if given.limits else None
        if self.limits is not None:
            self.c[C_LIMITS] = 1.0
            self.c[C_TILT_MAX] = self.limits.tilt_angle_limit_deg * DEG
            for j, level in enumerate(self.limits.saturation):
                si = level if j < 3 else level * DEG
                # no level (a channel with zero gain): nothing to saturate; a zero level: no input at all
                self.c[C_SAT + j] = 0.0 if not math.isfinite(si) else 1.0 / max(si, 1e-12)
            self.c[C_HOLD_S] = HOLD_S
        else:
            self.c[C_TILT_MAX] = 0.5 * math.pi
        self.c[C_THR : C_THR + 6] = per.thresholds_si()
        self.geo = self.platform.geometry()
        filters = w.filters() + per.filters() + per.filters()
        assert len(filters) == N_FILTERS
        self.discrete = [discretise(ss, self.dt) for ss in filters]
        self.Ad = np.stack([d.Ad for d in self.discrete])
        self.Bd = np.stack([d.Bd for d in self.discrete])
        self.Cd = np.stack([d.Cd for d in self.discrete])
        self.Dd = np.stack([d.Dd for d in self.discrete])
        self.G = np.stack([d.ss_gain for d in self.discrete])
        assert self.Ad.shape == (N_FILTERS, N_STATES, N_STATES)
        self.s = np.zeros(S_N)
        self.out = np.zeros(N_CUE)

    def reset(self, smooth: bool = True) -> None:
        """Start again from the next row (the drive restarted). ``smooth``: the platform goes
        from its last pose back to neutral over HOLD_S, position and velocity continuous,
        while the new drive's cue fades in from neutral; else the cue starts as new."""
        self.restart_state(self.s, smooth)

    def restart_state(self, s: np.ndarray, smooth: bool = True) -> None:
        """``reset`` of a state vector ``s`` (S_* layout) on this cue's rig: the optimal
        cueing keeps its own and fades it the same way."""
        hold = self._last_pose(s) if smooth and s[S_HAS_POSE] != 0.0 else None
        if hold is None or not np.isfinite(hold).all():  # nothing to carry on from (or a broken step)
            s[:] = 0.0
            return
        kept = s[S_POS1 : S_HAS_POSE + 1].copy()
        s[:] = 0.0
        s[S_POS1 : S_HAS_POSE + 1] = kept
        s[S_STARTED] = 0.0
        s[S_HOLD:S_HOLD_T] = hold

    def fade_out(self) -> None:
        """Take the platform smoothly back to neutral over HOLD_S and hold it there: the rows
        after this follow the car no more (the drive stopped); ``reset()`` starts a new drive."""
        self.fade_state(self.s)

    def fade_state(self, s: np.ndarray) -> None:
        """``fade_out`` of a state vector ``s`` (S_* layout) on this cue's rig."""
        hold = self._last_pose(s) if s[S_HAS_POSE] != 0.0 else None
        if hold is None or not np.isfinite(hold).all():
            self.restart_state(s, smooth=False)
            s[S_STOPPED] = 1.0
            s[S_HOLD_T] = HOLD_S
            return
        s[S_HOLD:S_HOLD_T] = self._last_pose(s, stretch=False)
        R, legs = np.empty((3, 3)), np.empty(6)
        leg_lengths(self.geo, np.zeros(6), s[S_HOLD : S_HOLD + 6].copy(), 1.0, R, legs)
        # the last pose passes the soft limit unchanged, so the velocity carries on; what the
        # way back to neutral overshoots is soft-limited from there
        s[S_HOLD_KNEE] = min(max(self.platform.knee, float(stroke_used_smooth(self.geo, legs))), FADE_KNEE_MAX)
        s[S_HOLD_T] = 0.0
        s[S_STOPPED] = 1.0

    def _last_pose(self, s: np.ndarray, stretch: bool = True) -> np.ndarray:
        """The last output pose (6) and its velocity (6), from the state; with ``stretch`` as
        the command the soft stroke limit turns back into that pose (a pose the soft limit
        already shrank is stretched along its ray by its inverse), so a reset carries on from
        where the platform was. A fade-out takes the pose itself (no soft limit after it)."""
        pos, ang = s[S_POS1 : S_POS1 + 3], s[S_ANG1 : S_ANG1 + 3]
        vel = (pos - s[S_POS2 : S_POS2 + 3]) / self.dt
        rate = (ang - s[S_ANG2 : S_ANG2 + 3]) / self.dt
        pose = np.concatenate([pos, ang])
        k = self._stretch(pose) if stretch and self.limits is not None else 1.0
        return np.concatenate([k * pose, k * vel, k * rate])

    def _stretch(self, pose: np.ndarray) -> float:
        """k >= 1 with soft_limit(share(k pose)) = share(pose) (bisection), 1 inside the knee."""
        g = self.geo
        R, legs = np.empty((3, 3)), np.empty(6)
        zero = np.zeros(6)

        def share(k: float) -> float:
            leg_lengths(g, zero, pose, k, R, legs)
            return float(stroke_used_smooth(g, legs))

        knee, top = self.platform.knee, STROKE_ASYMPTOTE
        u0 = share(1.0)
        if u0 <= knee:
            return 1.0
        want = knee + (top - knee) * math.atanh(min((u0 - knee) / (top - knee), 1.0 - 1e-12))
        lo, hi = 1.0, 2.0
        while share(hi) < want and hi < 1e3:
            lo, hi = hi, 2.0 * hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if share(mid) < want:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def step(self, row: np.ndarray) -> np.ndarray:
        """The cue row for one output row (edge units); the returned array is reused."""
        cue_step(self.c, self.geo, self.Ad, self.Bd, self.Cd, self.Dd, self.G, self.s, row, self.out)
        return self.out

    def run(self, rows: np.ndarray, after_reset: bool = False) -> np.ndarray:
        """Cue rows for consecutive output rows, one ``step`` each (the rows checked first: a
        NaN would make every later row NaN), from a fresh state, or with ``after_reset`` from
        ``reset()`` of the cue so far (the next segment of a log, as the live server does)."""
        return run_rows(self, rows, after_reset)

    def fill_rows(self, rows: np.ndarray, table: np.ndarray) -> None:
        """``table[k]`` = the cue row of ``rows[k]`` (C-contiguous), from the state as it is, in
        one compiled loop; the last row is left in ``out``, as ``step`` leaves it."""
        cue_rows(self.c, self.geo, self.Ad, self.Bd, self.Cd, self.Dd, self.G, self.s, rows, table)
        if rows.shape[0]:
            self.out[:] = table[-1]
