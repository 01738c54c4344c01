"""The torque converter (physics/torque_converter.py, docs/model.md "Torque converter"): its
torques against hand calculations of the K-factor model, a RAV4 creeping in D at idle, its
lock-up in a high gear at speed, and cars without one packing none."""

import math

import numpy as np
import pytest

import singletrack
from log_helpers import coast_in_d_log
from singletrack.errors import ParameterError
from singletrack.params import P, load_vehicle, pack, vehicle_from_dict
from singletrack.physics import torque_converter as tc
from singletrack.scenario import scenario_from_dict

RPM = math.pi / 30.0
K = 156.0 * RPM  # the RAV4 file's K-factor [rad/s per sqrt(N m)]
TR_S, SR_C = 1.9, 0.85


def test_stall_impeller_torque_is_speed_over_k_squared_and_turbine_gets_the_stall_ratio():
    w = 2200.0 * RPM
    t_p, t_t, g = tc.torques(w, 0.0, K, TR_S, SR_C, 100.0)
    # by hand: 2200 rpm over 156 rpm/sqrt(N m) -> (14.103)^2 = 198.9 N m
    assert t_p == pytest.approx((2200.0 / 156.0) ** 2, rel=1e-12)
    assert t_t == pytest.approx(1.9 * t_p, rel=1e-12)
    assert g == pytest.approx(2.0 * w / K**2, rel=1e-12)


def test_torque_ratio_falls_linearly_to_one_at_the_coupling_point():
    assert tc.torque_ratio(0.0, TR_S, SR_C) == TR_S
    assert tc.torque_ratio(SR_C / 2.0, TR_S, SR_C) == pytest.approx(1.45)
    assert tc.torque_ratio(SR_C, TR_S, SR_C) == 1.0
    assert tc.torque_ratio(0.95, TR_S, SR_C) == 1.0


def test_coupling_range_is_continuous_at_the_coupling_point_and_zero_at_equal_speeds():
    w = 300.0
    below = tc.torques(w, SR_C * w * (1 - 1e-12), K, TR_S, SR_C, 50.0)
    above = tc.torques(w, SR_C * w, K, TR_S, SR_C, 50.0)
    assert above[0] == pytest.approx(below[0], rel=1e-9) and above[1] == above[0]
    assert above[1] == pytest.approx(below[1], rel=1e-9)
    assert tc.torques(w, w, K, TR_S, SR_C, 50.0)[0] == 0.0
    # coupling range by hand: c (w^2 - (0.9 w)^2), c = 1 / (K^2 (1 - 0.85^2))
    t = tc.torques(w, 0.9 * w, K, TR_S, SR_C, 50.0)[0]
    assert t == pytest.approx(w * w * 0.19 / (K * K * (1 - 0.7225)), rel=1e-12)


def test_overrun_passes_torque_back_on_its_own_k_factor():
    t_p, t_t, _ = tc.torques(100.0, 120.0, K, TR_S, SR_C, 20.0)
    assert t_p == t_t == pytest.approx(-(120.0**2 - 100.0**2) / 400.0)


def test_the_semi_implicit_engine_step_lands_on_the_balance_in_one_large_step():
    # engine of 0.2 kg m^2 against its converter, the turbine standing: the engine torque
    # balance (w/K)^2 = T_e is where a long step lands, without overshoot
    t_e = 100.0
    w, w_bal = 150.0, K * math.sqrt(t_e)
    for _ in range(200):
        t_p, _, g = tc.torques(w, 0.0, K, TR_S, SR_C, 50.0)
        w_next = tc.impeller_speed_step(w, t_e, t_p, g, 0.2, 0.01)
        assert (w_next - w_bal) * (w - w_bal) >= 0.0  # never crosses the balance
        w = w_next
    assert w == pytest.approx(w_bal, rel=1e-6)


def test_a_converter_that_would_make_power_is_refused():
    data = _rav4_dict()
    data["torque_converter"]["stall_torque_ratio"] = 3.0
    data["torque_converter"]["coupling_speed_ratio"] = 0.98
    with pytest.raises(ParameterError, match="efficiency"):
        vehicle_from_dict(data)
    del data["torque_converter"]["k_factor_stall_rpmpsqrtnm"]
    data["torque_converter"]["stall_torque_ratio"] = 2.0
    with pytest.raises(ParameterError, match="k_factor_stall_rpmpsqrtnm"):
        vehicle_from_dict(data)


def _rav4_dict():
    import tomllib
    from pathlib import Path

    path = Path(singletrack.__file__).parent / "data" / "vehicles" / "toyota_rav4_2017.toml"
    return tomllib.loads(path.read_text(encoding="utf-8"))


def test_cars_without_a_converter_pack_none_and_the_rav4_packs_its_own(tmp_path):
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "my_car.toml"
    for car in ("bmw_e90_320i", example):
        p, _ = pack(load_vehicle(car))
        assert p[P.HAS_CONVERTER] == 0.0
    p, _ = pack(load_vehicle("toyota_rav4_2017"))
    assert p[P.HAS_CONVERTER] == 1.0
    assert p[P.TC_K_STALL] == pytest.approx(156.0 * RPM)
    assert p[P.TC_K_OVERRUN] == pytest.approx(82.2 * RPM)
    # overrun K absent: the coupling range continued, K sqrt(1 - SR_c^2) = 82.16 rpm/sqrt(N m)
    bare = _rav4_variant(tmp_path, "bare", "[torque_converter]\nk_factor_stall_rpmpsqrtnm = 156.0\n\n")
    p, _ = pack(bare)
    assert p[P.TC_K_OVERRUN] == pytest.approx(156.0 * RPM * math.sqrt(1 - 0.85**2))


def _run(inputs, duration, dt, initial=None):
    data = {"name": "tc", "duration_s": duration, "inputs": inputs}
    if initial:
        data["initial"] = initial
    return singletrack.simulate(scenario_from_dict(data), vehicle="toyota_rav4_2017", dt=dt)


@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_idle_in_d_brake_held_then_the_car_creeps(dt):
    brake = [[0.0, 0.3], [4.0, 0.3], [4.0 + dt, 0.0]]
    res = _run({"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": 0.0, "brake_pedal": brake}, 12.0, dt)
    t, ne, v = res["time_s"], res["engine_speed_rpm"], res["vx_mps"]
    held = (t > 1.0) & (t < 4.0)
    assert np.all(v[held] == 0.0)
    # the engine at its idle (700 rpm) less the governor's droop under the converter's load:
    # (71.4 rad/s / K)^2 = 19.1 N m over 10 N m s/rad -> 1.9 rad/s = 18 rpm; no oscillation
    assert np.all(np.abs(ne[held] - 682.0) < 3.0)
    assert np.ptp(ne[held]) < 1.0
    # released: the stall torque ratio's creep, a walking pace (real automatics: 5-8 km/h)
    end = t > 10.0
    assert 1.0 < v[end].min() and v[end].max() < 2.5
    assert np.all(np.abs(ne[t > 4.0] - 690.0) < 20.0)


@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_lock_up_closes_in_6th_at_speed_and_opens_on_a_closed_throttle(dt):
    r, i6, i_fd = 0.351, 0.609, 4.3
    inputs = {"gear_type_switch": 0, "manual_gear_stick": 6, "throttle_pedal": [[0.0, 0.3], [5.0, 0.3], [5.0, 0.0]]}
    res = _run(inputs, 8.0, dt, initial={"vx_mps": 25.0})
    t, ne, v = res["time_s"], res["engine_speed_rpm"], res["vx_mps"]
    w_t = v / r * i6 * i_fd / RPM  # turbine speed [rpm] (wheel slip below 1 %)
    locked = (t > 3.0) & (t < 5.0)
    assert np.all(np.abs(ne[locked] / w_t[locked] - 1.0) < 0.01)
    # closed throttle below the 100 km/h release: the lock-up opens, the wheels drive the
    # engine through the converter's overrun, slower than the turbine, where the engine's drag
    # (the file's curve) balances (omega_t^2 - omega_p^2) / K_o^2, K_o = 156 sqrt(1 - 0.85^2)
    coast = t > 7.0
    k_o = 156.0 * RPM * math.sqrt(1 - 0.85**2)
    drag_rpm, drag_nm = [800, 1000, 2000, 3000], [15, 16, 21, 28]
    for k in np.flatnonzero(coast)[:: max(1, int(0.2 / dt))]:
        wt = w_t[k] * RPM
        wp = wt
        for _ in range(50):  # fixed point of omega_p = sqrt(omega_t^2 - K_o^2 drag(omega_p))
            wp = math.sqrt(wt * wt - k_o * k_o * np.interp(wp / RPM, drag_rpm, drag_nm))
        assert ne[k] == pytest.approx(wp / RPM, abs=5.0)
        assert ne[k] < w_t[k] - 20.0


def test_the_fit_recovers_a_changed_overrun_k_factor_from_a_coast_of_the_model(tmp_path):
    """A RAV4 whose converter's overrun K-factor is 150 rpm/sqrt(N m) (the file: 82.2) coasts in
    6th at a closed throttle from 90 km/h, logged at 83 Hz with sensor noise: the fit's engine
    torque balance finds 150 within its interval."""
    from importlib import resources

    from singletrack.fit.estimators import FitResult, fit_converter
    from singletrack.fit.report import _set
    from singletrack.validation.theory import Car

    text = (resources.files("singletrack") / "data" / "vehicles" / "toyota_rav4_2017.toml").read_text("utf-8")
    lines = text.splitlines()
    assert _set(lines, "torque_converter", "k_factor_overrun_rpmpsqrtnm", 150.0, "test")
    (tmp_path / "soft.toml").write_text("\n".join(lines) + "\n", encoding="utf-8")
    soft = load_vehicle(tmp_path / "soft.toml")
    data = {
        "name": "coast",
        "duration_s": 20.0,
        "inputs": {"gear_type_switch": 0, "manual_gear_stick": 6, "throttle_pedal": 0.0},
        "initial": {"vx_mps": 25.0},
    }
    res = singletrack.simulate(scenario_from_dict(data, "<coast>"), vehicle=soft)
    coast = coast_in_d_log(tmp_path / "coast.csv", res, seed=3, start_s=0.5)
    base = load_vehicle("toyota_rav4_2017")
    result = FitResult()
    fit_converter([coast], base, Car.from_vehicle(base), result)
    est = result.get("converter overrun K-factor")
    assert est is not None, [r.text() for r in result.refusals]
    assert abs(est.value - 150.0) <= est.half and abs(est.value / 150.0 - 1.0) < 0.05, est.text()
    assert est.key == "torque_converter.k_factor_overrun_rpmpsqrtnm" and est.segments
    refused = {r.what for r in result.refusals}
    assert {"converter stall K-factor", "converter lock-up speeds"} <= refused


def _rav4_variant(tmp_path, name, converter_lines):
    """The RAV4 file with its [torque_converter] section replaced by ``converter_lines``."""
    from pathlib import Path

    text = (Path(singletrack.__file__).parent / "data" / "vehicles" / "toyota_rav4_2017.toml").read_text("utf-8")
    start = text.index("[torque_converter]")
    end = text.index("[automatic]")
    path = tmp_path / f"{name}.toml"
    path.write_text(text[:start] + converter_lines + text[end:], encoding="utf-8")
    return load_vehicle(path)


def test_a_converter_whose_lock_up_never_opens_drives_as_the_car_without_one(tmp_path):
    """The converter changes nothing but what it is for: the RAV4 with its lock-up closed in every
    gear at every speed runs, output for output, as the RAV4 file without [torque_converter]
    (the friction clutch's code, as cars without a converter run it): a launch, upshifts, a
    coast and a stop."""
    none = _rav4_variant(tmp_path, "none", "")
    locked = _rav4_variant(
        tmp_path,
        "locked",
        "[torque_converter]\nk_factor_stall_rpmpsqrtnm = 156.0\nlockup_min_gear = 1\n"
        "lockup_min_speed_mps = 0.0\nlockup_coast_release_mps = 0.0\n\n",
    )
    assert pack(none)[0][P.HAS_CONVERTER] == 0.0 and pack(locked)[0][P.HAS_CONVERTER] == 1.0
    data = {
        "name": "drive",
        "duration_s": 25.0,
        "inputs": {
            "gear_type_switch": 1,
            "automatic_gear": 6,
            "throttle_pedal": [[0.0, 0.8], [12.0, 0.8], [12.0, 0.0]],
            "brake_pedal": [[0.0, 0.0], [18.0, 0.0], [18.0, 0.5]],
        },
    }
    a = singletrack.simulate(scenario_from_dict(data), vehicle=none, dt=0.01)
    b = singletrack.simulate(scenario_from_dict(data), vehicle=locked, dt=0.01)
    assert a["gear"].max() >= 4  # it went through the gears
    for col in ("vx_mps", "engine_speed_rpm", "gear", "ax_mps2", "wheel_speed_front_rpm"):
        assert np.array_equal(a[col], b[col]), col


def test_a_full_throttle_launch_through_the_open_converter_is_stable_at_10_ms():
    """1st and 2nd with the lock-up open at full throttle: the stiff coupling range near the
    coupling point in 1st (the wheels' step takes the turbine's damping implicitly) neither
    rings nor diverges at 10 ms; the 10 ms drive follows the 1 ms one within a few per cent."""
    inputs = {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": 1.0}
    fine, coarse = _run(inputs, 8.0, 0.001), _run(inputs, 8.0, 0.01)
    for res in (fine, coarse):
        assert np.all(np.isfinite(res["engine_speed_rpm"])) and res["gear"].max() >= 2
        assert res["ax_mps2"][res["time_s"] > 0.5].min() > -1.0  # no backward jolt in the shifts
    v_fine = np.interp(coarse["time_s"], fine["time_s"], fine["vx_mps"])
    assert np.all(np.abs(coarse["vx_mps"] - v_fine) < 0.03 * np.maximum(v_fine, 5.0))
