"""Washout filters: the discrete filters against the continuous transfer functions
(scipy.signal, with the polynomials written out here from the equations), the
matrix exponential against scipy's, and the washout/tilt behaviour against hand
calculations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from extras_helpers import need
from singletrack.errors import ParameterError
from singletrack.motion import washout as wo
from singletrack.motion.cue import CUE_COLUMNS, Cue
from singletrack.validation.motion_checks import filter_errors, sustained_force_cue

linalg = need("scipy.linalg", "test")
DT = 0.001
COL = {n: i for i, n in enumerate(CUE_COLUMNS)}


def run_discrete(d: wo.Discrete, u: np.ndarray, output: int = 0) -> np.ndarray:
    x = np.zeros(3)
    y = np.empty(u.size)
    for k in range(u.size):
        y[k] = d.Cd[output] @ x + d.Dd[output] * u[k]
        x = d.Ad @ x + d.Bd * u[k]
    return y


def test_expm_matches_scipy():
    rng = np.random.default_rng(1)
    for scale in (1e-3, 0.3, 5.0, 40.0):
        M = rng.normal(size=(4, 4)) * scale
        assert np.allclose(wo.expm(M), linalg.expm(M), rtol=1e-12, atol=1e-14 * np.abs(linalg.expm(M)).max())


@pytest.mark.parametrize(
    "make, num, den, output",
    [
        # 3rd-order translational channel: position k s / ((s^2 + 2 z w s + w^2)(s + wb))
        (
            lambda: wo.translational_highpass(0.5, 2.0, 0.7, 0.3),
            [0.5, 0],
            np.polymul([1, 2 * 0.7 * 2.0, 4.0], [1, 0.3]),
            0,
        ),
        # its acceleration: k s^3 / D(s)
        (lambda: wo.translational_highpass(0.5, 2.0, 0.7, 0.3), [0.5, 0, 0, 0], np.polymul([1, 2.8, 4.0], [1, 0.3]), 2),
        (lambda: wo.lowpass2(0.8, 1.0), [0.64], [1, 1.6, 0.64], 0),
        (lambda: wo.rotational_highpass(0.6, 1.2, 0.9), [0.6, 0], [1, 2 * 0.9 * 1.2, 1.44], 0),
    ],
)
def test_discrete_step_equals_continuous(make, num, den, output):
    d = wo.discretise(make(), DT)
    t = np.arange(0.0, 20.0, DT)
    signal = need("scipy.signal", "test")  # here, not at collection: its import takes about 2 s
    _, ref = signal.step(signal.lti(num, den), T=t)
    y = run_discrete(d, np.ones(t.size), output)
    if output == 2:  # a biproper filter: compare after the initial jump, where lsim samples at t = 0+
        ref[0] = y[0]
    assert np.max(np.abs(y - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_every_default_filter_within_the_zero_order_hold_bound():
    for name, step_err, freq_err, bound in filter_errors(DT):
        assert step_err < 1e-9, name
        assert freq_err <= bound, name
        assert freq_err > 0.3 * bound, name  # the check can fail: the hold's delay is really there


def test_third_order_channel_washes_back_second_order_does_not():
    """Position under a sustained unit force: the 3rd-order channel returns to 0; a
    2nd-order high-pass, k s^2 / (s^2 + 2 z w s + w^2) integrated twice, ends at k / w^2."""
    t = np.arange(0.0, 80.0, DT)
    u = np.ones(t.size)
    third = run_discrete(wo.discretise(wo.translational_highpass(0.5, 2.0, 1.0, 0.3), DT), u)
    assert abs(third[-1]) < 1e-6
    second = wo.StateSpace(
        np.array([[0.0, 1.0], [-4.0, -4.0]]), np.array([0.0, 0.5]), np.array([[1.0, 0.0]]), np.array([0.0])
    )
    pos2 = run_discrete(wo.discretise(second, DT), u)
    assert pos2[-1] == pytest.approx(0.5 / 4.0, rel=1e-6)


def test_sustained_force_tilts_to_asin_within_rate_and_angle_limit_and_surge_returns():
    w = wo.WashoutParams()
    g = 9.81
    # the tilt-angle limit of the built-in rig: the washout's 10 deg, or less where the rig's
    # stroke needs it (test_cue_limits checks that limit against the inverse kinematics)
    lim = Cue(DT).limits.tilt_angle_limit_deg
    assert lim <= w.tilt_angle_limit_deg
    for f_x in (-1.0, -3.0, 2.0):
        tab = sustained_force_cue(f_x, 40.0, DT)
        pitch = np.radians(tab[:, COL["pitch_deg"]])
        target = -math.asin(
            max(
                -math.sin(math.radians(lim)),
                min(math.sin(math.radians(lim)), w.tilt_gain_x * f_x / g),
            )
        )
        assert pitch[-1] == pytest.approx(target, rel=1e-6)
        rate = np.abs(np.diff(np.degrees(pitch))) / DT
        assert rate.max() <= w.tilt_rate_limit_dps * (1 + 1e-9)
        assert rate.max() >= 0.999 * w.tilt_rate_limit_dps  # the limit was reached: the check can fail
        acc = np.abs(np.diff(np.degrees(pitch), 2)) / DT**2
        assert acc.max() <= 1.25 * w.tilt_acc_limit_dps2  # the rate ramps, never jumps
        assert np.abs(np.degrees(pitch)).max() <= lim + 1e-9
        assert abs(tab[-1, COL["surge_m"]]) < 2e-3
        assert np.abs(tab[:, COL["surge_m"]]).max() > 0.01  # it moved first
        # the tilted, resting platform reproduces g sin(theta) = k f_x (inside the angle limit)
        if abs(w.tilt_gain_x * f_x) < g * math.sin(math.radians(lim)):
            assert tab[-1, COL["platform_fx_mps2"]] == pytest.approx(w.tilt_gain_x * f_x, rel=1e-5)
        # braking (f_x < 0) pitches the nose down: ISO pitch > 0
        assert np.sign(pitch[-1]) == -np.sign(f_x)


def test_bad_washout_setting_is_one_line_naming_it():
    with pytest.raises(ParameterError, match=r"washout tilt_rate_limit_dps = -1: out of range, allowed \[0, 90\]"):
        wo.WashoutParams(tilt_rate_limit_dps=-1).check()
    with pytest.raises(ParameterError, match=r"washout sway.w_rad_s = 0"):
        wo.WashoutParams(sway=wo.Axis(0.5, 0.0, 1.0, 0.2)).check()


def test_step_peak_against_the_analytic_step_responses():
    """``step_peak`` (the cue limits' compiled sampling loop) against closed forms: a first-order
    lag 1/(s + a) rises to 1/a; a second-order w^2/(s^2 + 2 zeta w s + w^2) overshoots to
    1 + exp(-pi zeta / sqrt(1 - zeta^2)); a first-order high-pass s/(s + a) peaks at once, |D| = 1."""
    a = 2.0
    lag = wo.StateSpace(np.array([[-a]]), np.array([1.0]), np.array([[1.0]]), np.array([0.0]))
    assert wo.step_peak(lag) == pytest.approx(1.0 / a, rel=1e-12)
    w, zeta = 2.0 * math.pi * 0.5, 0.3
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    second = wo.StateSpace(A, np.array([0.0, w * w]), np.array([[1.0, 0.0]]), np.array([0.0]))
    overshoot = 1.0 + math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))
    # exact samples every 10 ms: the sampled peak is within the curvature's w^2 (dt/2)^2 of the true one
    assert overshoot - 0.5 * w * w * 0.005**2 * overshoot <= wo.step_peak(second) <= overshoot
    highpass = wo.StateSpace(np.array([[-a]]), np.array([a]), np.array([[-1.0]]), np.array([1.0]))
    assert wo.step_peak(highpass) == 1.0
