"""Road friction per axle as a cockpit input (``road_friction_front``, ``road_friction_rear``).

docs/model.md "Road friction per axle": 0 means the vehicle file's
``environment.road_friction``, any other value must lie in 0.01 ... 1.5; it scales the
tyres' peak friction, never their (PAC2002) stiffness, and may change at every step.

The references here are independent of the model code: the tyre file's own Magic Formula
coefficients for the PAC2002 peak, the thesis's D = mu m g a / L from the vehicle data,
and runs of a vehicle file whose ``road_friction`` is the value the inputs give.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

import singletrack as st
from realtime_helpers import server_thread
from singletrack.errors import InputError, ScenarioError
from singletrack.realtime.cockpit import run_cockpit
from singletrack.scenario import load_scenario, scenario_from_dict
from singletrack.signals import INPUT_NAMES, INPUTS, N_INPUTS, N_OUTPUTS, U, Y

FRICTION_INPUTS = ("road_friction_front", "road_friction_rear")
TIR = Path(st.__file__).resolve().parent / "data" / "tyres" / "sedan_pac02.tir"
MU_ICE = 0.1
DT = 0.001
#: The ice patch: from 2 s to 3 s of a steady 15 m/s corner.
PATCH = [[0.0, 0.0], [2.0, 0.0], [2.0, MU_ICE], [3.0, MU_ICE], [3.0, 0.0]]


def phases(r: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows before the patch (from 1.5 s), on it, and after it (half a step clear of its edges)."""
    t = r[:, Y.TIME_S]
    h = 0.5 * dt
    return (t > 1.5) & (t < 2.0 - h), (t > 2.0 + h) & (t < 3.0 - h), t > 3.0 + h


def corner(target=15.0, **channels) -> dict:
    """A steady corner at about 15 m/s and 3.9 m/s^2 (steer 3.2 deg, speed held by the driver)."""
    inputs = {"steer_deg": 3.2, "target_speed_mps": target, "gear_type_switch": 1, "automatic_gear": 6}
    inputs.update(channels)
    return {"name": "corner", "duration_s": 4.5, "initial": {"vx_mps": 15.0, "gear": 3}, "inputs": inputs}


def run(data: dict, vehicle=None, variant="default", dt=DT) -> np.ndarray:
    return st.simulate(scenario_from_dict(data), vehicle=vehicle, variant=variant, dt=dt).data


def tir_coefficients() -> dict[str, float]:
    """The lateral peak coefficients, read from the tyre file itself."""
    text = TIR.read_text(encoding="utf-8")
    out = {}
    for key in ("PDY1", "PDY2", "PVY1", "PVY2", "FNOMIN", "LFZO"):
        m = re.search(rf"^{key}\s*=\s*([-+0-9.eE]+)", text, flags=re.MULTILINE)
        assert m, key
        out[key] = float(m.group(1))
    return out


def pac_peak_ratio(fz_axle: np.ndarray, mu: float) -> np.ndarray:
    """Upper bound of |F_y| / F_z of an axle on a road of friction mu: the Magic Formula's peak
    D / F_z = (PDY1 + PDY2 df_z) lambda_mu plus its vertical shift |S_V| / F_z =
    |PVY1 + PVY2 df_z| lambda_mu (MF-Tyre 5.2), each tyre at half the axle's load,
    lambda_mu = mu (the file's LMUY is 1)."""
    c = tir_coefficients()
    dfz = (fz_axle / 2.0 - c["FNOMIN"] * c["LFZO"]) / (c["FNOMIN"] * c["LFZO"])
    return mu * (c["PDY1"] + c["PDY2"] * dfz + np.abs(c["PVY1"] + c["PVY2"] * dfz))


def test_the_inputs_close_the_list_and_zero_is_their_default():
    assert INPUT_NAMES[-2:] == FRICTION_INPUTS and N_INPUTS == 16
    for name in FRICTION_INPUTS:
        s = INPUTS[INPUT_NAMES.index(name)]
        assert (s.lo, s.hi, s.zero_is_vehicle_value) == (0.01, 1.5, True)
    tyres = st.load_vehicle().tyre_model  # the bound below reads the same tyre, unscaled in its peak
    assert TIR.stem in tyres.source and tyres.front["LMUY"] == tyres.rear["LMUY"] == 1.0


# ------------------------------------------------------------------------------ (a) ice patch
@pytest.mark.parametrize("dt", [0.001, 0.01])
@pytest.mark.parametrize("axles", [("road_friction_rear",), FRICTION_INPUTS], ids=["rear", "both"])
def test_an_ice_patch_caps_the_axle_force_and_grip_returns_after(axles, dt):
    r = run(corner(**{a: PATCH for a in axles}), dt=dt)
    before, on_ice, after = phases(r, dt)
    for name in axles:
        fy, fz = ("fy_rear_n", "fz_rear_n") if name.endswith("rear") else ("fy_front_n", "fz_front_n")
        fy, fz = r[:, Y[fy.upper()]], r[:, Y[fz.upper()]]
        bound = pac_peak_ratio(fz, MU_ICE) * fz
        assert np.all(np.abs(fy[on_ice]) <= bound[on_ice] * (1 + 1e-9)), name
        assert np.min(np.abs(fy[before]) / bound[before]) > 3.0  # dry: the corner asks far more
        assert np.max(np.abs(fy[after]) / bound[after]) > 2.0  # off the ice the tyre grips again
    if axles == ("road_friction_rear",):  # the front stayed dry and kept its force on the ice
        fy1, fz1 = r[on_ice, Y.FY_FRONT_N], r[on_ice, Y.FZ_FRONT_N]
        assert np.max(np.abs(fy1) / (pac_peak_ratio(fz1, MU_ICE) * fz1)) > 3.0


@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_thesis_reads_them_its_mu_in_d_equals_mu_fz(dt):
    """The thesis's Magic Formula peak is D = mu F_z at the static load, m g a / L on the rear."""
    r = run(corner(road_friction_rear=PATCH), variant="thesis", dt=dt)
    before, on_ice, after = phases(r, dt)
    veh = st.load_vehicle()
    mass, wheelbase, a = (veh.get(f"body.{k}") for k in ("mass_kg", "wheelbase_m", "cg_to_front_axle_m"))
    d_ice = MU_ICE * mass * veh.get("environment.gravity_mps2") * a / wheelbase
    fy2 = np.abs(r[:, Y.FY_REAR_N])
    assert np.all(fy2[on_ice] <= d_ice * (1 + 1e-9))
    assert np.max(fy2[on_ice]) > 0.9 * d_ice  # the corner asks for all of it
    assert np.min(fy2[before]) > 3 * d_ice and np.max(fy2[after]) > 3 * d_ice


# ------------------------------------------------------------------ (b), (c) the vehicle's value
@pytest.mark.parametrize("variant", ["default", "thesis"])
@pytest.mark.parametrize("scenario", ["stop_and_go", "parking"])
def test_zero_is_bit_for_bit_the_run_without_the_channels(scenario, variant):
    sc = load_scenario(scenario)
    ref = st.simulate(sc, variant=variant).data
    channels = {"road_friction_front": [(0.0, 0.0)], "road_friction_rear": [(0.0, 0.0), (1.0, 0.0)]}
    zero = dataclasses.replace(sc, inputs={**sc.inputs, **channels})
    assert np.array_equal(st.simulate(zero, variant=variant).data, ref)


@pytest.mark.parametrize("variant", ["default", "thesis"])
@pytest.mark.parametrize("mu", [1.0, 0.5])
def test_an_input_equals_a_vehicle_file_of_that_friction_bit_for_bit(mu, variant):
    vehicle = st.load_vehicle().with_values({"environment.road_friction": mu})
    braking = {"target": [[0.0, 15.0], [2.0, 15.0], [2.1, 0.0]]}  # the driver brakes hard in the corner
    by_file = run(corner(**braking), vehicle=vehicle, variant=variant)
    by_input = run(corner(road_friction_front=mu, road_friction_rear=mu, **braking), variant=variant)
    assert np.array_equal(by_input, by_file)
    if mu != 1.0:  # and the friction does change the run
        assert not np.array_equal(by_input, run(corner(**braking), variant=variant))


def front_force(sim, deg: float, mu: float) -> float:
    """F_y of the front axle at road-wheel angle ``deg`` with no side slip or yaw (alpha = delta),
    started there (so the side force's relaxation is at its steady state, docs/tyres.md)."""
    u = np.zeros(N_INPUTS)
    u[U.CONTACT_KEY] = 1.0
    u[U.STEERING_WHEEL] = deg / st.load_vehicle().get("steering.max_road_wheel_angle_deg")
    u[U.ROAD_FRICTION_FRONT] = mu
    sim.set_initial({"vx_mps": 15.0}, u)
    out = np.empty(N_OUTPUTS)
    sim.outputs_array(u, out)
    assert out[Y.ALPHA_FRONT_DEG] == pytest.approx(deg, rel=1e-9)
    return float(out[Y.FY_FRONT_N])


def test_pac2002_peak_scales_with_the_input_and_its_stiffness_does_not():
    sim = st.Simulator(initial={"vx_mps": 15.0})
    small = front_force(sim, 0.1, 0.5) / front_force(sim, 0.1, 1.0)
    assert small == pytest.approx(1.0, abs=0.01)  # cornering stiffness kept
    angles = np.linspace(0.5, 30.0, 60)
    peak = {mu: max(abs(front_force(sim, a, mu)) for a in angles) for mu in (1.0, 0.5)}
    assert peak[0.5] / peak[1.0] == pytest.approx(0.5, abs=0.02)


# ----------------------------------------------------------------------------- (d) the range
BAD = [0.005, 2.0, math.nan, -1.0, math.inf, 1e-12]


@pytest.mark.parametrize("name", FRICTION_INPUTS)
@pytest.mark.parametrize("value", BAD)
def test_out_of_range_is_refused_in_one_line_naming_the_input(name, value):
    sim = st.Simulator(initial={"vx_mps": 10.0})
    before = sim.x.copy()
    with pytest.raises(InputError) as err:
        sim.step({name: value})
    msg = str(err.value)
    assert msg.startswith(f"input {name} = ") and "0 (the vehicle's value) or [0.01, 1.5]" in msg
    assert "\n" not in msg
    u = np.zeros(N_INPUTS)
    u[U.CONTACT_KEY] = 1.0
    u[INPUT_NAMES.index(name)] = value
    with pytest.raises(InputError, match=f"^input {name} = "):
        sim.step_array(u, np.empty(N_OUTPUTS))
    with pytest.raises(InputError, match=f"^input {name} = "):
        sim.set_initial({"vx_mps": 10.0}, u)
    assert np.array_equal(sim.x, before)
    if math.isfinite(value):
        with pytest.raises(ScenarioError) as err:
            scenario_from_dict(corner(**{name: [[0.0, 1.0], [1.0, value]]}))
        msg = str(err.value)
        assert f"inputs.{name}[1] value = {value!r}" in msg and "[0.01, 1.5]" in msg and "\n" not in msg


@pytest.mark.parametrize("value", [0.0, 0.01, 1.5])
def test_zero_and_both_ends_are_taken(value):
    sim = st.Simulator(initial={"vx_mps": 10.0})
    out = sim.step({"road_friction_front": value, "road_friction_rear": value})
    assert math.isfinite(out["vx_mps"])
    scenario_from_dict(corner(road_friction_front=value, road_friction_rear=[[0.0, value]]))


def test_a_ramp_from_a_zero_point_starts_at_the_vehicles_value():
    """0 is the vehicle's value at that point, so the ramp never passes through 0 ... 0.01."""
    ramp = [[0.0, 0.0], [2.0, 0.0], [3.0, 0.2]]
    same = [[0.0, 1.0], [2.0, 1.0], [3.0, 0.2]]  # the vehicle file's road_friction is 1.0
    assert st.load_vehicle().get("environment.road_friction") == 1.0
    assert np.array_equal(run(corner(road_friction_rear=ramp)), run(corner(road_friction_rear=same)))
    grippy = st.load_vehicle().with_values({"environment.road_friction": 1.8})
    with pytest.raises(ScenarioError, match=r"inputs\.road_friction_rear: a 0 point .* = 1\.8 within \[0\.01, 1\.5\]"):
        st.simulate(scenario_from_dict(corner(road_friction_rear=ramp)), vehicle=grippy)
    assert st.simulate(scenario_from_dict(corner(road_friction_rear=0)), vehicle=grippy).data.shape[0] == 4501


# ------------------------------------------------------------------------- (f) the packet path
def test_lockstep_packets_carry_road_friction_bit_for_bit():
    sc = scenario_from_dict(corner(road_friction_front=[[0, 0.0], [1.0, 0.6]], road_friction_rear=PATCH))
    sc.inputs.pop("target_speed_mps")  # the cockpit plays open-loop inputs
    sc.inputs["throttle_pedal"] = [(0.0, 0.25)]
    sc.duration_s = 3.5
    ref = st.simulate(sc, dt=DT).data
    with server_thread() as srv:
        got = run_cockpit(sc, srv.address)
        assert srv.stats.bad == 0
    assert np.array_equal(got.data, ref)
    dry = scenario_from_dict(corner())
    dry.inputs.pop("target_speed_mps")
    dry.inputs["throttle_pedal"] = [(0.0, 0.25)]
    dry.duration_s = 3.5
    assert not np.array_equal(st.simulate(dry, dt=DT).data, ref)


# ------------------------------------------------------------------- any friction, any step
@pytest.mark.parametrize("variant", ["default", "thesis"])
@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_friction_jumping_between_the_extremes_every_step_keeps_every_output_finite(variant, dt):
    """Random pedals and steering every 20 ms, each axle's friction jumping between 0 (the
    vehicle's), the ends 0.01 and 1.5 and ice from one step to the next: finite outputs throughout."""
    rng = np.random.default_rng(19)
    n = 400
    t = np.round(np.arange(n) * 0.02, 6)
    steps = np.round(np.arange(int(8.0 / dt)) * dt, 9)

    def random_points(lo, hi):
        return [[float(a), float(b)] for a, b in zip(t, rng.uniform(lo, hi, n), strict=True)]

    def every_step(values):  # a new value at every step
        return [[float(k), float(v)] for k, v in zip(steps, rng.choice(values, steps.size), strict=True)]

    data = {
        "name": "slippery",
        "duration_s": 8.0,
        "initial": {"vx_mps": 20.0, "gear": 3},
        "inputs": {
            "manual_gear_stick": 3,
            "steering_wheel": random_points(-1.0, 1.0),
            "throttle_pedal": random_points(0.0, 1.0),
            "brake_pedal": random_points(0.0, 0.5),
            "handbrake": random_points(0.0, 0.2),
            "road_friction_front": every_step([0.0, 0.01, 0.1, 1.5]),
            "road_friction_rear": every_step([0.0, 0.01, 0.1, 1.5]),
        },
    }
    r = run(data, variant=variant, dt=dt)
    assert np.isfinite(r).all()
    assert np.ptp(r[:, Y.VX_MPS]) > 1.0  # it drove
