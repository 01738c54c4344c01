"""6-DOF hexapod (Stewart platform): platform files, inverse kinematics and the
stroke limiter.

Frames (z up, x forward, y left, as the car): the base frame has its origin at
the centre of the base joints; the platform frame has its origin at the centre
of the upper joints and, in the neutral pose, lies ``neutral_height_m`` above
the base origin. Leg i joins base joint b_i to platform joint p_i; its length
for a platform origin O and attitude R is ``|O + R p_i - b_i|`` (the closed-form
inverse kinematics of a Stewart platform). The cue commands the driver's head:
the platform rotates about the head and the head moves by the washout's
displacement, so ``O = (0, 0, h0) + h + d - R h`` with h the head in the platform
frame.

Limiter (the backstop behind the cue's stroke-aware input scaling, cue.py): the
commanded pose ``tilt + rest`` is scaled, ``tilt + lambda rest``, by the largest
lambda in [0, 1] whose legs use at most a soft-limited share of the stroke: below
``knee`` the pose passes unchanged; above, the share used follows
``knee + (m - knee) tanh((u - knee) / (m - knee))`` with m = 0.995. The share u is a
smooth maximum over the legs (log-sum-exp, at most ln 6 / 30 = 0.06 above the true
maximum, never below it), so lambda is a smooth function of the pose: the legs'
velocity stays continuous when the binding leg changes, and no leg goes beyond
99.5 % of the way to its end, however far outside the command is. The tilt alone
is kept inside the knee by the cue's tilt-angle limit (``tilt_limit_deg``), so
lambda = 0 is always feasible; a tilt that would not be (only a tilt limit set
past the rig's) is scaled along the same continuous path.

The file also carries the cue's tuning: the tables ``[washout]``, ``[tilt]`` and
``[limits]`` (keys in ``washout.CUEING_TABLES``), each key optional with today's
default, so a rig's washout travels with its geometry (docs/motion.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._jit import jit
from ..errors import ParameterError
from ..files import builtin_names, builtin_or_path_toml
from .washout import CUEING_TABLES, WashoutParams, washout_from_tables

N_LEGS = 6
BUILTIN_PLATFORM = "generic_hexapod"

# geometry vector layout (G_*): base joints 18, platform joints 18, then scalars
G_BASE = 0
G_PLAT = 18
G_NEUTRAL_HEIGHT = 36
G_LEG_MIN = 37
G_LEG_MAX = 38
G_HEAD = 39  # 3 values: head in the platform frame
G_KNEE = 42
G_LEG_NEUTRAL = 43  # 6 values
G_N = 49

#: (section, key, kind, lo, hi, required): kind "joints" = 6 points [x, y, z] in metres.
PLATFORM_SCHEMA: tuple[tuple[str, str, str, float, float, bool], ...] = (
    ("", "schema_version", "int", 1, 1, True),
    ("", "name", "str", 0, 0, True),
    ("", "source", "str", 0, 0, False),
    ("base", "joints_m", "joints", -20.0, 20.0, True),
    ("platform", "joints_m", "joints", -20.0, 20.0, True),
    ("platform", "neutral_height_m", "float", 0.05, 20.0, True),
    ("platform", "head_position_m", "point", -10.0, 10.0, True),
    ("actuators", "min_length_m", "float", 0.01, 50.0, True),
    ("actuators", "max_length_m", "float", 0.01, 50.0, True),
    ("limiter", "knee", "float", 0.1, 0.99, False),  # below STROKE_ASYMPTOTE
    # the cueing tables [washout], [tilt], [limits] (washout.CUEING_TABLES), each key optional
    *((section, key, "float", lo, hi, False) for section, key, lo, hi, _unit, _target in CUEING_TABLES),
    ("washout", "translational_frame", "str", 0, 0, False),  # one of TRANSLATIONAL_FRAMES
)
DEFAULT_KNEE = 0.8
#: ``[washout] translational_frame``: the translational channels' input is the car-frame
#: specific force, or (Reid & Nahon) that force in the inertial frame of the tilted platform.
TRANSLATIONAL_FRAMES = ("car", "inertial")
#: The soft limit's asymptote: no leg goes more than this share of the way from neutral to its end.
STROKE_ASYMPTOTE = 0.995
#: Sharpness of the smooth maximum over the legs' shares (log-sum-exp): the binding leg
#: hands over to the next within about 1 / 30 of the stroke, smoothly.
SMOOTH_MAX_SHARPNESS = 30.0
#: Bisection steps of the limiter's factor (2^-40: far below a micrometre of leg).
LIMIT_BISECTIONS = 40
#: Steps the limiter marches along its path before it bisects (finds the first crossing).
LIMIT_MARCH = 32


@dataclass(frozen=True)
class Platform:
    name: str
    source: str
    path: str
    base_joints_m: np.ndarray  # (6, 3)
    platform_joints_m: np.ndarray  # (6, 3)
    neutral_height_m: float
    head_position_m: np.ndarray  # (3,) head in the platform frame
    leg_min_m: float
    leg_max_m: float
    knee: float
    #: the cue's washout, tilt and tilt limits from the file's [washout], [tilt], [limits]
    washout: WashoutParams = field(default_factory=WashoutParams)
    #: ``[washout] translational_frame`` (TRANSLATIONAL_FRAMES)
    translational_frame: str = "car"

    def geometry(self) -> np.ndarray:
        """The flat vector the compiled inverse kinematics reads (layout G_*)."""
        g = np.zeros(G_N)
        g[G_BASE : G_BASE + 18] = self.base_joints_m.ravel()
        g[G_PLAT : G_PLAT + 18] = self.platform_joints_m.ravel()
        g[G_NEUTRAL_HEIGHT] = self.neutral_height_m
        g[G_LEG_MIN] = self.leg_min_m
        g[G_LEG_MAX] = self.leg_max_m
        g[G_HEAD : G_HEAD + 3] = self.head_position_m
        g[G_KNEE] = self.knee
        g[G_LEG_NEUTRAL : G_LEG_NEUTRAL + 6] = self.neutral_legs()
        return g

    def neutral_legs(self) -> np.ndarray:
        origin = np.array([0.0, 0.0, self.neutral_height_m])
        return np.linalg.norm(origin + self.platform_joints_m - self.base_joints_m, axis=1)

    def share_of_pose(self, pose, g: np.ndarray | None = None) -> float:
        """Largest share of the stroke (0 neutral, 1 an end) the legs of ``pose`` use: head
        displacement [m] and roll, pitch, yaw [rad]; ``g`` is ``geometry()`` if at hand."""
        g = self.geometry() if g is None else g
        R, legs = np.empty((3, 3)), np.empty(6)
        leg_lengths(g, np.zeros(6), np.asarray(pose, dtype=np.float64), 1.0, R, legs)
        return float(stroke_used(g, legs))

    def tilt_limit_deg(self, share: float) -> float:
        """The largest tilt angle a [deg] such that every roll and pitch within +-a together
        (a 9 x 9 grid of the square, corners included) uses at most ``share`` of the stroke."""
        grid = np.linspace(-1.0, 1.0, 9)
        g = self.geometry()

        def worst(a: float) -> float:
            return max(self.share_of_pose([0, 0, 0, r * a, p * a, 0], g) for r in grid for p in grid)

        return math.degrees(_largest_within(worst, share, math.radians(45.0)))

    def budget(self, axis: int, share: float, top: float) -> float:
        """The largest displacement [m] (axis 0-2) or angle [rad] (3-5) along one axis, either
        sign, whose legs use at most ``share`` of the stroke (at most ``top``)."""
        g = self.geometry()

        def worst(x: float) -> float:
            e = np.zeros(6)
            e[axis] = x
            return max(self.share_of_pose(e, g), self.share_of_pose(-e, g))

        return _largest_within(worst, share, top)


def _largest_within(worst, share: float, top: float, rel: float = 1e-9) -> float:
    """Largest x in [0, top] (bisection, to ``rel`` of top) with worst(x) <= share; worst rises with x."""
    if worst(top) <= share:
        return top
    lo, hi = 0.0, top
    while hi - lo > rel * top:
        mid = 0.5 * (lo + hi)
        if worst(mid) <= share:
            lo = mid
        else:
            hi = mid
    return lo


def builtin_platform_names() -> list[str]:
    return builtin_names("platforms")


def load_platform(platform: str | Path | Platform | None = None) -> Platform:
    """A platform by built-in name or path; ``None`` is the built-in generic hexapod."""
    if isinstance(platform, Platform):
        return platform
    name = BUILTIN_PLATFORM if platform is None else str(platform)
    data, label, _ = builtin_or_path_toml("platform", "platforms", name, _parameter_error)
    return platform_from_dict(data, label)


def _parameter_error(message: str) -> ParameterError:
    return ParameterError([message])


def _check_value(label: str, path: str, kind: str, lo: float, hi: float, v: Any, problems: list[str]) -> None:
    def number_ok(x):
        return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) and lo <= x <= hi

    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            problems.append(f"{label}: {path} = {v!r}: must be the integer {lo:g}")
    elif kind == "str":
        if not isinstance(v, str):
            problems.append(f"{label}: {path} = {v!r}: must be a string")
    elif kind == "float":
        if not number_ok(v):
            problems.append(f"{label}: {path} = {v!r}: out of range, allowed [{lo:g}, {hi:g}]")
    elif kind == "point":
        if not (isinstance(v, list) and len(v) == 3 and all(number_ok(x) for x in v)):
            problems.append(f"{label}: {path} = {v!r}: must be [x, y, z] with each in [{lo:g}, {hi:g}] m")
    elif kind == "joints":
        if not (isinstance(v, list) and len(v) == N_LEGS):
            problems.append(f"{label}: {path}: must be a list of {N_LEGS} points [x, y, z] in metres")
            return
        for i, pt in enumerate(v):
            if not (isinstance(pt, list) and len(pt) == 3 and all(number_ok(x) for x in pt)):
                problems.append(f"{label}: {path}[{i}] = {pt!r}: must be [x, y, z] with each in [{lo:g}, {hi:g}] m")


def _read_values(data: dict[str, Any], label: str, problems: list[str]) -> dict[str, Any]:
    known = {f"{s}.{k}" if s else k: (s, k, kind, lo, hi, req) for s, k, kind, lo, hi, req in PLATFORM_SCHEMA}
    sections = sorted({s for s, *_ in PLATFORM_SCHEMA if s})
    values: dict[str, Any] = {}
    for top, val in data.items():
        if isinstance(val, dict):
            if top not in sections:
                problems.append(f"{label}: unknown section [{top}] (allowed: {', '.join(sections)})")
                continue
            for key, v in val.items():
                if f"{top}.{key}" in known:
                    values[f"{top}.{key}"] = v
                else:
                    allowed = ", ".join(k for s, k, *_ in PLATFORM_SCHEMA if s == top)
                    problems.append(f"{label}: unknown key {top}.{key} (allowed in [{top}]: {allowed})")
        elif top in known:
            values[top] = val
        else:
            problems.append(f"{label}: unknown key '{top}'")
    for path, (_s, _k, kind, lo, hi, req) in known.items():
        if path not in values:
            if req:
                problems.append(f"{label}: missing key {path}")
            continue
        _check_value(label, path, kind, lo, hi, values[path], problems)
    return values


def platform_from_dict(data: dict[str, Any], label: str = "<dict>") -> Platform:
    """Validate a parsed platform file; one ParameterError lists every problem."""
    problems: list[str] = []
    v = _read_values(data, label, problems)
    if problems:
        raise ParameterError(problems)
    lo, hi = float(v["actuators.min_length_m"]), float(v["actuators.max_length_m"])
    if not lo < hi:
        raise ParameterError(
            [f"{label}: actuators.min_length_m = {lo!r}: must be less than actuators.max_length_m = {hi!r}"]
        )
    plat = Platform(
        name=str(v["name"]),
        source=str(v.get("source", "")),
        path=label,
        base_joints_m=np.asarray(v["base.joints_m"], dtype=np.float64),
        platform_joints_m=np.asarray(v["platform.joints_m"], dtype=np.float64),
        neutral_height_m=float(v["platform.neutral_height_m"]),
        head_position_m=np.asarray(v["platform.head_position_m"], dtype=np.float64),
        leg_min_m=lo,
        leg_max_m=hi,
        knee=float(v.get("limiter.knee", DEFAULT_KNEE)),
        washout=washout_from_tables(v),
        translational_frame=str(v.get("washout.translational_frame", "car")),
    )
    if plat.translational_frame not in TRANSLATIONAL_FRAMES:
        problems.append(
            f"{label}: washout.translational_frame = {plat.translational_frame!r}: allowed values are "
            + ", ".join(TRANSLATIONAL_FRAMES)
        )
    _check_geometry(plat, label, problems)
    for i, length in enumerate(plat.neutral_legs()):
        if not lo < length < hi:
            problems.append(
                f"{label}: leg {i + 1} is {length:.4g} m long in the neutral pose (platform.neutral_height_m = "
                f"{plat.neutral_height_m!r}): must lie inside actuators [{lo:g}, {hi:g}] m"
            )
    if problems:
        raise ParameterError(problems)
    return plat


#: Joints within this distance of one point, or of one line, are degenerate [m].
DEGENERATE_SPREAD_M = 1e-3
#: Smallest allowed ratio of the smallest to the largest singular value of the legs'
#: heave/roll/pitch Jacobian in the neutral pose (rotations per platform radius).
MIN_JACOBIAN_RATIO = 1e-3


def _line_spread(points: np.ndarray) -> tuple[float, float]:
    """(largest distance from the centroid, largest distance from the best-fit line) [m]."""
    d = points - points.mean(axis=0)
    spread = float(np.linalg.norm(d, axis=1).max())
    _, _, vt = np.linalg.svd(d)
    off_line = d - np.outer(d @ vt[0], vt[0])
    return spread, float(np.linalg.norm(off_line, axis=1).max())


def heave_roll_pitch_jacobian(plat: Platform) -> np.ndarray:
    """d(leg lengths)/d(heave, roll, pitch) in the neutral pose, rotations about the
    platform origin scaled by the platform radius (6 x 3, dimensionless)."""
    origin = np.array([0.0, 0.0, plat.neutral_height_m])
    p = plat.platform_joints_m
    legs = origin + p - plat.base_joints_m
    u = legs / np.linalg.norm(legs, axis=1)[:, None]
    radius = max(float(np.linalg.norm(p, axis=1).max()), DEGENERATE_SPREAD_M)
    m = np.cross(p, u) / radius
    return np.column_stack([u[:, 2], m[:, 0], m[:, 1]])


def _check_geometry(plat: Platform, label: str, problems: list[str]) -> None:
    """Joints all at one point or on one line, and legs that cannot produce heave, roll
    and pitch independently (a singular Jacobian), are problems naming the keys."""
    for key, pts in (("base.joints_m", plat.base_joints_m), ("platform.joints_m", plat.platform_joints_m)):
        spread, off_line = _line_spread(pts)
        if spread < DEGENERATE_SPREAD_M:
            problems.append(
                f"{label}: {key}: the six joints lie within {spread:.3g} m of one point: a degenerate platform"
            )
            return
        if off_line < DEGENERATE_SPREAD_M:
            problems.append(
                f"{label}: {key}: the six joints lie on one line (within {off_line:.3g} m): a degenerate platform"
            )
            return
    sv = np.linalg.svd(heave_roll_pitch_jacobian(plat), compute_uv=False)
    if not sv[-1] >= MIN_JACOBIAN_RATIO * sv[0]:
        problems.append(
            f"{label}: base.joints_m, platform.joints_m, platform.neutral_height_m: the legs cannot move the platform "
            f"in heave, roll and pitch independently in the neutral pose (Jacobian singular values {sv[-1]:.3g} / "
            f"{sv[0]:.3g}, need a ratio >= {MIN_JACOBIAN_RATIO:g}): a degenerate platform"
        )


@jit
def rotation(roll: float, pitch: float, yaw: float, R: np.ndarray) -> None:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (platform to base frame; ISO pitch, nose down +)."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    R[0, 0] = cp * ct
    R[0, 1] = cp * st * sf - sp * cf
    R[0, 2] = cp * st * cf + sp * sf
    R[1, 0] = sp * ct
    R[1, 1] = sp * st * sf + cp * cf
    R[1, 2] = sp * st * cf - cp * sf
    R[2, 0] = -st
    R[2, 1] = ct * sf
    R[2, 2] = ct * cf


@jit
def leg_lengths(
    g: np.ndarray, fixed: np.ndarray, var: np.ndarray, scale: float, R: np.ndarray, legs: np.ndarray
) -> None:
    """Six leg lengths [m] for the pose ``fixed + scale * var``: head displacement [0:3]
    [m] and roll, pitch, yaw [3:6] [rad]; R is left holding the pose's rotation."""
    rotation(fixed[3] + scale * var[3], fixed[4] + scale * var[4], fixed[5] + scale * var[5], R)
    hx, hy, hz = g[G_HEAD], g[G_HEAD + 1], g[G_HEAD + 2]
    ox = hx + fixed[0] + scale * var[0] - (R[0, 0] * hx + R[0, 1] * hy + R[0, 2] * hz)
    oy = hy + fixed[1] + scale * var[1] - (R[1, 0] * hx + R[1, 1] * hy + R[1, 2] * hz)
    oz = g[G_NEUTRAL_HEIGHT] + hz + fixed[2] + scale * var[2] - (R[2, 0] * hx + R[2, 1] * hy + R[2, 2] * hz)
    for i in range(6):
        px, py, pz = g[G_PLAT + 3 * i], g[G_PLAT + 3 * i + 1], g[G_PLAT + 3 * i + 2]
        lx = ox + R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz - g[G_BASE + 3 * i]
        ly = oy + R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz - g[G_BASE + 3 * i + 1]
        lz = oz + R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz - g[G_BASE + 3 * i + 2]
        legs[i] = math.sqrt(lx * lx + ly * ly + lz * lz)


@jit
def stroke_used(g: np.ndarray, legs: np.ndarray) -> float:
    """Largest share of the way from the neutral length to a leg's end, over the legs."""
    u = 0.0
    for i in range(6):
        s = _leg_share(g, legs, i)
        if s > u:
            u = s
    return u


@jit
def _leg_share(g: np.ndarray, legs: np.ndarray, i: int) -> float:
    n = g[G_LEG_NEUTRAL + i]
    d = legs[i] - n
    return d / (g[G_LEG_MAX] - n) if d >= 0.0 else -d / (n - g[G_LEG_MIN])


@jit
def stroke_used_smooth(g: np.ndarray, legs: np.ndarray) -> float:
    """Smooth maximum (log-sum-exp) of the legs' shares: >= the largest, by at most ln 6 / k."""
    k = SMOOTH_MAX_SHARPNESS
    top = stroke_used(g, legs)
    acc = 0.0
    for i in range(6):
        acc += math.exp(k * (_leg_share(g, legs, i) - top))
    return top + math.log(acc) / k


@jit
def _path(tilt, rest, lam: float, out) -> None:
    """The limiter's path through pose space: lam in [0, 1] scales the tilt with no rest,
    lam in [1, 2] keeps the tilt and adds (lam - 1) rest; continuous in lam."""
    a = min(lam, 1.0)
    b = max(lam - 1.0, 0.0)
    for j in range(6):
        out[j] = a * tilt[j] + b * rest[j]


@jit
def _share_on_path(g, tilt, rest, lam: float, pose, R, legs) -> float:
    _path(tilt, rest, lam, pose)
    leg_lengths(g, np.zeros(6), pose, 1.0, R, legs)
    return stroke_used_smooth(g, legs)


@jit
def first_crossing(g, tilt, rest, target: float, pose, R, legs) -> float:
    """The first lam on the path [0, 2] from neutral whose share exceeds ``target``: marched
    in LIMIT_MARCH steps, then bisected. The first crossing, not any crossing: the share
    need not rise monotonically along the path (a translation may first undo a tilt), and
    only the first moves continuously with the pose."""
    lo = 0.0
    hi = 2.0
    for k in range(1, LIMIT_MARCH + 1):
        lam = 2.0 * k / LIMIT_MARCH
        if _share_on_path(g, tilt, rest, lam, pose, R, legs) > target:
            hi = lam
            break
        lo = lam
    for _ in range(LIMIT_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if _share_on_path(g, tilt, rest, mid, pose, R, legs) <= target:
            lo = mid
        else:
            hi = mid
    return lo


@jit
def limit_pose(g: np.ndarray, tilt: np.ndarray, rest: np.ndarray, R: np.ndarray, legs: np.ndarray) -> float:
    """Scale the pose ``tilt + rest`` so its legs use at most the soft-limited share of the
    stroke (module docstring), along the path neutral -> tilt -> tilt + rest: the
    translational and high-passed part ``rest`` goes first, so the tilt keeps its rate
    limit; only if the tilt alone is too much is it scaled too (then ``tilt`` is scaled
    in place). Returns the factor of ``rest``; leaves the limited pose's legs in ``legs``
    and its rotation in R."""
    return limit_pose_from(g, g[G_KNEE], tilt, rest, R, legs)


@jit
def limit_pose_from(
    g: np.ndarray, knee: float, tilt: np.ndarray, rest: np.ndarray, R: np.ndarray, legs: np.ndarray
) -> float:
    """``limit_pose`` with the soft limit starting at ``knee`` (< STROKE_ASYMPTOTE)."""
    leg_lengths(g, tilt, rest, 1.0, R, legs)
    u = stroke_used_smooth(g, legs)
    if u <= knee:
        return 1.0
    top = STROKE_ASYMPTOTE
    target = knee + (top - knee) * math.tanh((u - knee) / (top - knee))
    pose = np.empty(6)
    lam = first_crossing(g, tilt, rest, target, pose, R, legs)
    if lam < 1.0:
        for j in range(6):
            tilt[j] *= lam
    scale = max(lam - 1.0, 0.0)
    leg_lengths(g, tilt, rest, scale, R, legs)
    return scale
