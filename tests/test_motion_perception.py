"""Vestibular models against their transfer functions evaluated by hand (complex
arithmetic), thresholds, and the no-motion baseline."""

from __future__ import annotations

import numpy as np
import pytest

from singletrack.motion.cue import CUE_COLUMNS, Cue
from singletrack.motion.perception import PerceptionParams, canal, otolith, perception_figures, rms
from singletrack.motion.washout import discretise
from singletrack.signals import OUTPUT_NAMES

DT = 0.001


def discrete_gain(ss, w: float) -> complex:
    d = discretise(ss, DT)
    z = np.exp(1j * w * DT)
    n = 3
    H = d.Cd[0] @ np.linalg.solve(z * np.eye(n) - d.Ad, d.Bd) + d.Dd[0]
    return complex(H)


@pytest.mark.parametrize("w", [0.05, 0.5, 2.0])
def test_otolith_gain_by_hand(w):
    p = PerceptionParams()
    s = 1j * w
    by_hand = 0.4 * (13.2 * s + 1) / ((5.33 * s + 1) * (0.66 * s + 1))  # Telban & Cardullo 2005
    H = discrete_gain(otolith(p.otolith_gain, p.otolith_tau_a_s, p.otolith_tau_l_s, p.otolith_tau_s_s), w)
    assert abs(H / by_hand - 1) < w * DT  # the hold's half-step delay
    assert abs(discrete_gain(otolith(0.4, 13.2, 5.33, 0.66), 1e-6)) == pytest.approx(0.4, rel=1e-5)


@pytest.mark.parametrize("w", [0.05, 1.0, 10.0])
def test_canal_gain_by_hand(w):
    s = 1j * w
    by_hand = 80.0 * 5.73 * s * s / ((80.0 * s + 1) * (5.73 * s + 1) * (0.005 * s + 1))
    H = discrete_gain(canal(80.0, 5.73, 0.005), w)
    assert abs(H / by_hand - 1) < w * DT


def rows_with(n: int, **columns) -> np.ndarray:
    rows = np.zeros((n, len(OUTPUT_NAMES)))
    rows[:, OUTPUT_NAMES.index("time_s")] = np.arange(n) * DT
    for name, value in columns.items():
        rows[:, OUTPUT_NAMES.index(name)] = value
    return rows


def test_below_threshold_is_not_perceived_above_it_is():
    C = {n: i for i, n in enumerate(CUE_COLUMNS)}
    t = np.arange(6000) * DT
    weak = Cue(DT).run(rows_with(6000, ax_mps2=np.where(t > 1, 0.1, 0.0)))  # 0.1 < 0.17 m/s^2
    assert np.all(weak[:, C["perceived_car_fx_mps2"]] == 0.0)
    strong = Cue(DT).run(rows_with(6000, ax_mps2=np.where(t > 1, 2.0, 0.0)))
    peak = strong[:, C["perceived_car_fx_mps2"]].max()
    # otolith response to a 2 m/s^2 step peaks near K tau_a / tau_L of it (~1.0 x), minus the threshold
    assert 1.2 < peak < 2.0 - 0.17
    slow_yaw = Cue(DT).run(rows_with(6000, yaw_rate_dps=np.where(t > 1, 2.0, 0.0)))  # below 2.6 deg/s
    assert np.all(slow_yaw[:, C["perceived_car_yaw_rate_dps"]] == 0.0)


def test_figures_use_the_car_signal_as_the_no_motion_error():
    rng = np.random.default_rng(3)
    n = 500
    table = np.zeros((n, len(CUE_COLUMNS)))
    C = {c: i for i, c in enumerate(CUE_COLUMNS)}
    table[:, C["time_s"]] = np.arange(n) * DT
    car = rng.normal(size=n)
    plat = 0.5 * car
    table[:, C["perceived_car_fy_mps2"]] = car
    table[:, C["perceived_platform_fy_mps2"]] = plat
    table[:, C["tilt_roll_deg"]] = np.arange(n) * DT * 2.0  # the tilt channel: 2 deg/s
    table[:, C["roll_deg"]] = np.arange(n) * DT * 5.0  # tilt plus the rotational channel: 5 deg/s
    f = perception_figures(table, CUE_COLUMNS, 3.0, PerceptionParams())
    assert f["axes"]["sway"]["rms_error_no_motion"] == pytest.approx(np.sqrt(np.mean(car**2)))
    assert f["axes"]["sway"]["rms_error"] == pytest.approx(0.5 * np.sqrt(np.mean(car**2)))
    assert f["beats_no_motion"] == {"sway": True}  # peak of |N(0, 1)| over 500 samples > 0.17
    assert f["tilt_rate_max_dps"] == pytest.approx(2.0)
    assert f["share_over_tilt_rate_limit"] == 0.0  # the rotational channel is not the tilt's
    assert f["angle_rate_max_dps"] == pytest.approx(5.0)
    table[:, C["tilt_roll_deg"]] = np.arange(n) * DT * 4.0
    assert perception_figures(table, CUE_COLUMNS, 3.0, PerceptionParams())["share_over_tilt_rate_limit"] == 1.0
    assert rms(np.array([3.0, -4.0])) == pytest.approx(np.sqrt(12.5))
