"""Vestibular perception: otolith and semicircular-canal models with thresholds
(Telban & Cardullo, NASA CR-2005-213747, 2005), and the per-run figures.

- Otolith, per axis, specific force [m/s^2] to perceived specific force:
  ``K (tau_a s + 1) / ((tau_L s + 1)(tau_S s + 1))`` with K = 0.4, tau_a = 13.2 s,
  tau_L = 5.33 s, tau_S = 0.66 s (gain about 1 between 0.2 and 1.5 rad/s, where
  driving cues live).
- Semicircular canals, per axis, angular rate [rad/s] to perceived rate:
  ``tau_a tau_L s^2 / ((tau_a s + 1)(tau_L s + 1)(tau_S s + 1))`` with tau_a = 80 s
  (adaptation), tau_L = 5.73 s, tau_S = 0.005 s.
- Thresholds, applied as a dead zone to the perceived signal
  (``sign(x) max(|x| - threshold, 0)``): specific force 0.17 m/s^2 (surge, sway),
  0.28 m/s^2 (heave); rotation 3.0, 3.6, 2.6 deg/s (roll, pitch, yaw).

The otolith input is the specific force's deviation from standing still
(``f - (0, 0, g)``), so a platform that does not move perceives exactly zero: the
"no motion" baseline of a run is the RMS of the car's perceived signal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .washout import StateSpace

DEG = math.pi / 180.0


@dataclass(frozen=True)
class PerceptionParams:
    otolith_gain: float = 0.4
    otolith_tau_a_s: float = 13.2
    otolith_tau_l_s: float = 5.33
    otolith_tau_s_s: float = 0.66
    canal_tau_a_s: float = 80.0
    canal_tau_l_s: float = 5.73
    canal_tau_s_s: float = 0.005
    threshold_fx_mps2: float = 0.17
    threshold_fy_mps2: float = 0.17
    threshold_fz_mps2: float = 0.28
    threshold_roll_dps: float = 3.0
    threshold_pitch_dps: float = 3.6
    threshold_yaw_dps: float = 2.6

    def filters(self) -> list[StateSpace]:
        """Otolith x, y, z then canal roll, pitch, yaw (one copy; the cue runs it for car and platform)."""
        oto = otolith(self.otolith_gain, self.otolith_tau_a_s, self.otolith_tau_l_s, self.otolith_tau_s_s)
        scc = canal(self.canal_tau_a_s, self.canal_tau_l_s, self.canal_tau_s_s)
        return [oto, oto, oto, scc, scc, scc]

    def thresholds_si(self) -> np.ndarray:
        """Dead-zone widths in SI: fx, fy, fz [m/s^2], roll, pitch, yaw rate [rad/s]."""
        return np.array(
            [
                self.threshold_fx_mps2,
                self.threshold_fy_mps2,
                self.threshold_fz_mps2,
                self.threshold_roll_dps * DEG,
                self.threshold_pitch_dps * DEG,
                self.threshold_yaw_dps * DEG,
            ]
        )


def otolith(gain: float, tau_a: float, tau_l: float, tau_s: float) -> StateSpace:
    """``K (tau_a s + 1) / ((tau_L s + 1)(tau_S s + 1))`` in controllable form."""
    a0 = 1.0 / (tau_l * tau_s)
    a1 = (tau_l + tau_s) / (tau_l * tau_s)
    b1 = gain * tau_a / (tau_l * tau_s)
    b0 = gain / (tau_l * tau_s)
    A = np.array([[0.0, 1.0], [-a0, -a1]])
    B = np.array([0.0, 1.0])
    C = np.array([[b0, b1]])
    D = np.array([0.0])
    return StateSpace(A, B, C, D, (b1, b0), (1.0, a1, a0))


def canal(tau_a: float, tau_l: float, tau_s: float) -> StateSpace:
    """``tau_a tau_L s^2 / ((tau_a s + 1)(tau_L s + 1)(tau_S s + 1))`` in controllable form."""
    p = tau_a * tau_l * tau_s
    a2 = (tau_a * tau_l + tau_a * tau_s + tau_l * tau_s) / p
    a1 = (tau_a + tau_l + tau_s) / p
    a0 = 1.0 / p
    b2 = tau_a * tau_l / p
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-a0, -a1, -a2]])
    B = np.array([0.0, 0.0, 1.0])
    C = np.array([[0.0, 0.0, b2]])
    D = np.array([0.0])
    return StateSpace(A, B, C, D, (b2, 0.0, 0.0), (1.0, a2, a1, a0))


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


#: (axis, perceived car column, perceived platform column, unit, threshold field)
AXES = (
    ("surge", "perceived_car_fx_mps2", "perceived_platform_fx_mps2", "m/s^2", "threshold_fx_mps2"),
    ("sway", "perceived_car_fy_mps2", "perceived_platform_fy_mps2", "m/s^2", "threshold_fy_mps2"),
    ("heave", "perceived_car_fz_mps2", "perceived_platform_fz_mps2", "m/s^2", "threshold_fz_mps2"),
    ("roll", "perceived_car_roll_rate_dps", "perceived_platform_roll_rate_dps", "deg/s", "threshold_roll_dps"),
    ("pitch", "perceived_car_pitch_rate_dps", "perceived_platform_pitch_rate_dps", "deg/s", "threshold_pitch_dps"),
    ("yaw", "perceived_car_yaw_rate_dps", "perceived_platform_yaw_rate_dps", "deg/s", "threshold_yaw_dps"),
)
#: Axes a car on a flat road excites: the cue must beat "no motion" on these.
EXCITED_AXES = ("surge", "sway", "yaw")
#: A drive excites an axis when the car's perceived signal, after the threshold's dead
#: zone, peaks at this many thresholds or more (the motion is clearly felt, twice the
#: threshold); below that both the cue and no motion are about imperceptible.
EXCITED_PEAK = 1.0
#: Relative slack on the tilt-rate comparison: a rate-limited step lands on the limit to rounding.
RATE_SLACK = 1e-9


def cue_shares(car: np.ndarray, platform: np.ndarray) -> tuple[float, float]:
    """(false-cue share, missing-cue share) of one axis's perceived signals (thresholds
    applied): a false cue is a platform cue the driver feels that the car's motion does
    not give or gives the other way; a missing cue is a car cue the platform does not give."""
    if car.size == 0:
        return 0.0, 0.0
    felt_car = car != 0.0
    felt_platform = platform != 0.0
    false = felt_platform & (~felt_car | (np.sign(car) != np.sign(platform)))
    missing = felt_car & ~felt_platform
    return float(np.mean(false)), float(np.mean(missing))


def _angle_rate(table: np.ndarray, ix: dict, roll: str, pitch: str) -> np.ndarray:
    """max(|d roll / dt|, |d pitch / dt|) per step [deg/s]."""
    t = table[:, ix["time_s"]]
    if t.size < 2:
        return np.zeros(0)
    dt = np.diff(t)
    return np.maximum(np.abs(np.diff(table[:, ix[roll]])) / dt, np.abs(np.diff(table[:, ix[pitch]])) / dt)


def perception_figures(
    table: np.ndarray, columns: tuple[str, ...], tilt_rate_limit_dps: float, perception: PerceptionParams
) -> dict:
    """Per-axis RMS perceived errors of the cue and of "no motion" (a still
    platform perceives nothing, so its error is the car's perceived signal), the false-
    and missing-cue shares (``cue_shares``); which axes the drive excites and whether the
    cue beats no motion there; the largest rate of the tilt channel alone
    (``tilt_roll_deg``, ``tilt_pitch_deg``) and the share of time over its limit, and the
    largest rate of the platform's roll and pitch angles (tilt plus rotational channels)."""
    ix = {n: i for i, n in enumerate(columns)}
    errors = {}
    beats = {}
    for axis, car, plat, unit, thr in AXES:
        base = rms(table[:, ix[car]])
        e = rms(table[:, ix[car]] - table[:, ix[plat]])
        peak = float(np.abs(table[:, ix[car]]).max()) if table.shape[0] else 0.0
        excited = axis in EXCITED_AXES and peak >= EXCITED_PEAK * getattr(perception, thr)
        false, missing = cue_shares(table[:, ix[car]], table[:, ix[plat]])
        errors[axis] = {
            "rms_error": e,
            "rms_error_no_motion": base,
            "unit": unit,
            "excited": bool(excited),
            "false_cue_share": false,
            "missing_cue_share": missing,
        }
        if excited:
            beats[axis] = bool(e < base)
    tilt_cols = ("tilt_roll_deg", "tilt_pitch_deg") if "tilt_roll_deg" in ix else ("roll_deg", "pitch_deg")
    tilt = _angle_rate(table, ix, *tilt_cols)
    angles = _angle_rate(table, ix, "roll_deg", "pitch_deg")
    over = tilt > tilt_rate_limit_dps * (1.0 + RATE_SLACK)
    return {
        "axes": errors,
        "beats_no_motion": beats,
        "tilt_rate_max_dps": float(tilt.max()) if tilt.size else 0.0,
        "tilt_rate_limit_dps": tilt_rate_limit_dps,
        "share_over_tilt_rate_limit": float(np.mean(over)) if over.size else 0.0,
        "angle_rate_max_dps": float(angles.max()) if angles.size else 0.0,
    }
