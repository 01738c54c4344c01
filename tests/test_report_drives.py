"""The report's test drives (docs/reference/scenarios.md#test-drives) against the report's own observations and hand
calculations."""

import math

import numpy as np
import pytest

import singletrack as st
from singletrack.derived import understeer_gradient
from singletrack.params import load_vehicle, pack


@pytest.fixture(scope="module")
def thesis_runs():
    return {n: st.simulate(n, variant="thesis") for n in ("test1", "test2", "test3")}


def _at(r, t):
    return int(round(t / r.meta["dt_s"]))


def test_test1_thesis_inside_the_report_bands(thesis_runs):
    r = thesis_runs["test1"]
    vx = r["vx_mps"]
    # "the model reached a velocity of 18 m/s within 8 sec" (from 12 s to 20 s)
    assert 16.5 <= vx[_at(r, 20.0)] <= 19.5
    assert vx[: _at(r, 10.0)].max() == 0.0
    # "rolls out" 20 ... 60 s: monotonic decrease
    assert np.all(np.diff(vx[_at(r, 21.0) : _at(r, 60.0)]) <= 1e-12)
    # "dropped sharply ... within the interval of (60 to 64.9 sec)": stop time
    stopped = np.nonzero(vx[_at(r, 60.0) :] == 0.0)[0][0] * r.meta["dt_s"] + 60.0
    assert 63.0 <= stopped <= 67.0
    assert vx.min() == 0.0 and np.all(vx[_at(r, stopped) :] == 0.0)


def test_test1_step_steer_matches_linear_theory(thesis_runs):
    """a_y settles at u^2 delta / (L + K u^2) of the linear single track (K from the file)."""
    r = thesis_runs["test1"]
    p, _ = pack(load_vehicle(None), "thesis")
    k = understeer_gradient(p)
    i = _at(r, 33.0)
    u = r["vx_mps"][i]
    delta = math.radians(2.0)
    expected = u * u * delta / (2.76 + k * u * u)
    assert r["ay_mps2"][i] == pytest.approx(expected, rel=0.03)


def test_test2_lateral_acceleration_within_report_band(thesis_runs):
    r = thesis_runs["test2"]
    ay = r["ay_mps2"]
    assert np.abs(ay).max() <= 0.7  # report: within +-0.7 m/s^2
    assert np.abs(ay).max() >= 0.3  # and the sine actually steers the car
    assert np.abs(r["alpha_front_deg"]).max() < 1.0  # report: front slip angle below 1 deg


def test_test3_rear_longitudinal_force_band(thesis_runs):
    r = thesis_runs["test3"]
    fx2 = r["fx_rear_n"]
    assert fx2.max() <= 8000.0 * 1.1
    # braking: the rear brake cannot exceed its friction limit mu * F_z2 (report band: about -4.5 kN)
    assert np.all(fx2 >= -r["fz_rear_n"] * 1.0 - 1e-6)
    assert fx2.min() >= -4500.0 * 1.1


def test_default_variant_drives_are_finite_and_stop():
    for name in ("test1", "test2", "test3", "stop_and_go", "reverse", "parking"):
        r = st.simulate(name)
        assert np.all(np.isfinite(r.data)), name
        if name == "stop_and_go":  # ends driving off again after the stop
            assert r["vx_mps"][-1] > 5.0 and r["vx_mps"][_at(r, 14.0)] == 0.0
        else:
            assert r["vx_mps"][-1] == 0.0, name
