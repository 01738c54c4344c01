"""Classical washout filter (Reid & Nahon, UTIAS Report 296, 1985; Nahon & Reid,
J. Guidance 13(2), 1990): the continuous filters, their exact discretisation and
the tuned defaults for car driving.

Channels (each SISO, continuous transfer function, SI units):

- translational, per axis i = x, y, z: head position of the platform
  ``X_i(s) = k_i s / ((s^2 + 2 zeta_i w_i s + w_i^2)(s + wb_i)) F_i(s)``, i.e. the
  3rd-order high-pass ``s^3 / D(s)`` of the scaled specific force, integrated
  twice. The extra first-order term ``s / (s + wb)`` brings the position back to
  neutral under a sustained force (a 2nd-order high-pass leaves an offset
  ``k F / w^2``).
- tilt coordination, x and y: low-pass ``w^2 / (s^2 + 2 zeta w s + w^2)`` of the
  scaled specific force, turned into an attitude (``cue.py``: pitch
  ``theta = -asin(f_x,lp / g)``, roll ``phi = +asin(f_y,lp / g)``) with an angle and a
  rate limit.
- rotational, roll, pitch, yaw: angle ``k s / (s^2 + 2 zeta w s + w^2)`` of the
  angular rate (a 2nd-order high-pass of the rate, integrated once), which
  returns to zero under a sustained rate.

Every filter is a state-space model ``x' = A x + B u``, ``y = C x + D u``
discretised by zero-order hold (``Ad = e^(A dt)``, ``Bd = int_0^dt e^(A t) dt B``,
exact for an input held over each step), so its samples are the continuous
filter's samples. The discrete matrices are padded to 3 states and 3 outputs,
so one compiled loop runs every filter at about 30 flops each.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from .._jit import jit
from ..errors import ParameterError

N_STATES = 3  # every filter is padded to 3 states and 3 outputs


@dataclass(frozen=True)
class StateSpace:
    """Continuous SISO state-space model with up to 3 outputs (rows of C)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    num: tuple[float, ...] = ()  # transfer function of output 0, highest power first (for the docs and checks)
    den: tuple[float, ...] = ()


def translational_highpass(gain: float, w: float, zeta: float, wb: float) -> StateSpace:
    """Outputs: head position [m], velocity [m/s], acceleration [m/s^2] of the
    3rd-order channel ``k s^3 / ((s^2 + 2 zeta w s + w^2)(s + wb))`` integrated twice.

    Controllable form: z = k U / D(s); position z', velocity z'', acceleration z'''."""
    d2 = 2.0 * zeta * w + wb
    d1 = w * w + 2.0 * zeta * w * wb
    d0 = w * w * wb
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-d0, -d1, -d2]])
    B = np.array([0.0, 0.0, gain])
    C = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-d0, -d1, -d2]])
    D = np.array([0.0, 0.0, gain])
    return StateSpace(A, B, C, D, (gain, 0.0), (1.0, d2, d1, d0))


def lowpass2(w: float, zeta: float) -> StateSpace:
    """Tilt low-pass ``w^2 / (s^2 + 2 zeta w s + w^2)``; output 0 is the filtered input."""
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    B = np.array([0.0, w * w])
    C = np.array([[1.0, 0.0]])
    D = np.array([0.0])
    return StateSpace(A, B, C, D, (w * w,), (1.0, 2.0 * zeta * w, w * w))


def rotational_highpass(gain: float, w: float, zeta: float) -> StateSpace:
    """Outputs: angle [rad] ``k s / (s^2 + 2 zeta w s + w^2)`` of the rate, and its
    derivative (the high-passed rate)."""
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    B = np.array([0.0, gain])
    C = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    D = np.array([0.0, gain])
    return StateSpace(A, B, C, D, (gain, 0.0), (1.0, 2.0 * zeta * w, w * w))


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a 24-term Taylor series
    (exact to rounding for the small, well-conditioned matrices here)."""
    norm = float(np.max(np.sum(np.abs(M), axis=1))) if M.size else 0.0
    squarings = max(0, int(math.ceil(math.log2(norm / 0.25)))) if norm > 0.25 else 0
    X = M / (2.0**squarings)
    n = M.shape[0]
    E = np.eye(n)
    term = np.eye(n)
    for j in range(1, 25):
        term = term @ X / j
        E = E + term
    for _ in range(squarings):
        E = E @ E
    return E


@dataclass(frozen=True)
class Discrete:
    """Zero-order-hold discretisation, padded to 3 states / 3 outputs.
    ``ss_gain``: the state a constant input u holds forever is ``ss_gain * u``."""

    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    ss_gain: np.ndarray
    n: int


def discretise(ss: StateSpace, dt: float) -> Discrete:
    """``x[k+1] = Ad x[k] + Bd u[k]``, ``y[k] = C x[k] + D u[k]`` (ZOH, exact samples)."""
    n = ss.A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = ss.A * dt
    M[:n, n] = ss.B * dt
    E = expm(M)
    Ad = np.zeros((N_STATES, N_STATES))
    Bd = np.zeros(N_STATES)
    Cd = np.zeros((N_STATES, N_STATES))
    Dd = np.zeros(N_STATES)
    Ad[:n, :n] = E[:n, :n]
    Bd[:n] = E[:n, n]
    m = ss.C.shape[0]
    Cd[:m, :n] = ss.C
    Dd[:m] = ss.D
    g = np.zeros(N_STATES)
    g[:n] = np.linalg.solve(np.eye(n) - E[:n, :n], E[:n, n])
    return Discrete(Ad, Bd, Cd, Dd, g, n)


@dataclass(frozen=True)
class Axis:
    """One translational axis: gain, high-pass natural frequency and damping, and
    the 3rd-order break frequency wb [rad/s]."""

    gain: float
    w_rad_s: float
    zeta: float
    wb_rad_s: float


@dataclass(frozen=True)
class Rotation:
    gain: float
    w_rad_s: float
    zeta: float


@dataclass(frozen=True)
class WashoutParams:
    """Washout settings; every default and its source is listed in docs/motion.md.

    The structure and damping are Reid & Nahon's; the break frequencies and
    gains are tuned for car driving on a 0.4 m-stroke hexapod: surge
    w = 1.5 rad/s (wb = 0.5), sway w = 1 rad/s (a lane change's lateral force lies at
    1 to 3 rad/s, which Reid & Nahon's 2.5 rad/s would remove), tilt low-pass 4 rad/s
    (x) and 1 rad/s (y); tilt rate 3 deg/s, below the rotation thresholds (Groen &
    Bles 2004; Telban & Cardullo 2005), reached with at most 20 deg/s^2; tilt angle
    10 deg.
    """

    surge: Axis = Axis(0.3, 1.5, 1.0, 0.5)
    sway: Axis = Axis(0.5, 1.0, 1.0, 0.2)
    heave: Axis = Axis(0.5, 4.0, 1.0, 0.5)
    tilt_gain_x: float = 0.8
    tilt_gain_y: float = 0.3
    tilt_x_w_rad_s: float = 4.0
    tilt_y_w_rad_s: float = 1.0
    tilt_zeta: float = 1.0
    tilt_rate_limit_dps: float = 3.0
    tilt_acc_limit_dps2: float = 20.0
    tilt_angle_limit_deg: float = 10.0
    roll: Rotation = Rotation(0.5, 1.0, 1.0)
    pitch: Rotation = Rotation(0.5, 1.0, 1.0)
    yaw: Rotation = Rotation(0.9, 0.4, 1.0)

    def check(self) -> None:
        """One-line errors naming the setting, the value and the allowed range."""
        problems = []
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (Axis, Rotation)):
                for sub in fields(v):
                    x = getattr(v, sub.name)
                    lo, hi = (0.0, 10.0) if sub.name == "gain" else (1e-3, 100.0)
                    if not (isinstance(x, (int, float)) and math.isfinite(x) and lo <= x <= hi):
                        problems.append(f"washout {f.name}.{sub.name} = {x!r}: out of range, allowed [{lo:g}, {hi:g}]")
        limits = {
            "tilt_gain_x": (0.0, 10.0),
            "tilt_gain_y": (0.0, 10.0),
            "tilt_x_w_rad_s": (1e-3, 100.0),
            "tilt_y_w_rad_s": (1e-3, 100.0),
            "tilt_zeta": (1e-3, 100.0),
            "tilt_rate_limit_dps": (0.0, 90.0),
            "tilt_acc_limit_dps2": (1e-3, 1000.0),
            "tilt_angle_limit_deg": (0.0, 45.0),
        }
        for name, (lo, hi) in limits.items():
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) and math.isfinite(x) and lo <= x <= hi):
                problems.append(f"washout {name} = {x!r}: out of range, allowed [{lo:g}, {hi:g}]")
        if problems:
            raise ParameterError(problems)

    def filters(self) -> list[StateSpace]:
        """The continuous filters in the order the cue step runs them (see cue.F)."""
        return [
            translational_highpass(self.surge.gain, self.surge.w_rad_s, self.surge.zeta, self.surge.wb_rad_s),
            translational_highpass(self.sway.gain, self.sway.w_rad_s, self.sway.zeta, self.sway.wb_rad_s),
            translational_highpass(self.heave.gain, self.heave.w_rad_s, self.heave.zeta, self.heave.wb_rad_s),
            lowpass2(self.tilt_x_w_rad_s, self.tilt_zeta),
            lowpass2(self.tilt_y_w_rad_s, self.tilt_zeta),
            rotational_highpass(self.roll.gain, self.roll.w_rad_s, self.roll.zeta),
            rotational_highpass(self.pitch.gain, self.pitch.w_rad_s, self.pitch.zeta),
            rotational_highpass(self.yaw.gain, self.yaw.w_rad_s, self.yaw.zeta),
        ]


#: The platform file's cueing tables (docs/motion.md#the-cueing-tables): (section, key,
#: lowest, highest, unit, the WashoutParams field it sets; "a.b" for a channel's field).
#: The ranges lie inside those ``WashoutParams.check`` allows.
def _channel_rows(axis: str, translational: bool) -> tuple[tuple[str, str, float, float, str, str], ...]:
    """The [washout] rows of one channel: gain, high-pass corner and damping, and for a
    translation the break frequency of its extra first-order high-pass."""
    rows: tuple[tuple[str, str, float, float, str, str], ...] = (
        ("washout", f"{axis}_gain", 0.0, 10.0, "1", f"{axis}.gain"),
        ("washout", f"{axis}_hp_omega_radps", 0.001, 50.0, "rad/s", f"{axis}.w_rad_s"),
        ("washout", f"{axis}_hp_zeta", 0.05, 5.0, "1", f"{axis}.zeta"),
    )
    if translational:
        rows += (("washout", f"{axis}_break_omega_radps", 0.001, 50.0, "rad/s", f"{axis}.wb_rad_s"),)
    return rows


CUEING_TABLES: tuple[tuple[str, str, float, float, str, str], ...] = (
    *(row for axis in ("surge", "sway", "heave") for row in _channel_rows(axis, True)),
    *(row for axis in ("roll", "pitch", "yaw") for row in _channel_rows(axis, False)),
    ("tilt", "gain_x", 0.0, 10.0, "1", "tilt_gain_x"),
    ("tilt", "gain_y", 0.0, 10.0, "1", "tilt_gain_y"),
    ("tilt", "lowpass_x_omega_radps", 0.001, 50.0, "rad/s", "tilt_x_w_rad_s"),
    ("tilt", "lowpass_y_omega_radps", 0.001, 50.0, "rad/s", "tilt_y_w_rad_s"),
    ("tilt", "lowpass_zeta", 0.05, 5.0, "1", "tilt_zeta"),
    ("limits", "tilt_rate_dps", 0.0, 90.0, "deg/s", "tilt_rate_limit_dps"),
    ("limits", "tilt_acc_dps2", 0.001, 1000.0, "deg/s^2", "tilt_acc_limit_dps2"),
    ("limits", "tilt_angle_deg", 0.0, 45.0, "deg", "tilt_angle_limit_deg"),
)


def _field(w: WashoutParams, target: str) -> float:
    obj: Any = w
    for part in target.split("."):
        obj = getattr(obj, part)
    return float(obj)


def washout_from_tables(values: dict[str, Any]) -> WashoutParams:
    """The settings of a platform file's checked tables (``values`` keyed ``section.key``);
    a key the file leaves out keeps the default."""
    w = WashoutParams()
    top: dict[str, Any] = {}
    channels: dict[str, dict[str, float]] = {}
    for section, key, _lo, _hi, _unit, target in CUEING_TABLES:
        if f"{section}.{key}" not in values:
            continue
        v = float(values[f"{section}.{key}"])
        if "." in target:
            channel, name = target.split(".")
            channels.setdefault(channel, {})[name] = v
        else:
            top[target] = v
    for channel, changes in channels.items():
        top[channel] = replace(getattr(w, channel), **changes)
    return replace(w, **top)


def washout_tables(w: WashoutParams) -> dict[str, dict[str, float]]:
    """The settings as the platform file's tables ({section: {key: value}})."""
    out: dict[str, dict[str, float]] = {}
    for section, key, _lo, _hi, _unit, target in CUEING_TABLES:
        out.setdefault(section, {})[key] = _field(w, target)
    return out


def step_peak(ss: StateSpace, dt: float = 0.01) -> float:
    """Largest |output 0| of the filter's response to a unit step, from rest: for a
    translational channel the largest head displacement per m/s^2 of sustained force
    [m / (m/s^2)], for a rotational one the largest angle per rad/s of sustained rate.
    Exact samples every ``dt`` (ZOH of a held step) until the response has died away
    (60 time constants of the slowest pole)."""
    return _step_peak(ss.A.tobytes(), ss.A.shape[0], ss.B.tobytes(), ss.C[0].tobytes(), float(ss.D[0]), dt)


@functools.lru_cache(maxsize=64)
def _step_peak(a: bytes, n: int, b: bytes, c: bytes, d: float, dt: float) -> float:
    A = np.frombuffer(a).reshape(n, n)
    ss = StateSpace(A, np.frombuffer(b), np.frombuffer(c).reshape(1, n), np.array([d]))
    disc = discretise(ss, dt)
    slowest = float(np.min(np.abs(np.linalg.eigvals(A).real)))
    steps = int(math.ceil(60.0 / max(slowest, 1e-3) / dt))
    return float(held_step_peak(disc.Ad, disc.Bd, np.ascontiguousarray(disc.Cd[0]), d, min(steps, 200_000)))


@jit
def held_step_peak(Ad: np.ndarray, Bd: np.ndarray, c0: np.ndarray, d: float, steps: int) -> float:
    """Largest ``|c0 x[k] + d|`` over ``steps`` samples of ``x[k+1] = Ad x[k] + Bd`` from
    ``x[0] = 0`` (and ``|d|``): compiled, since a cue's limits sample six filters for up to
    200 000 steps each (the products are numba's BLAS calls, bit for bit numpy's)."""
    x = np.zeros(Ad.shape[0])
    peak = abs(d)
    for _ in range(steps):
        x = Ad @ x + Bd
        peak = max(peak, abs(c0 @ x + d))
    return peak
