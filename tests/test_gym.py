"""Gymnasium environments: API conformance, determinism, the vector env against single envs,
geometry against the numpy track, reward and termination by hand, the by-wire controller."""

from __future__ import annotations

import math
import types
import warnings

import gymnasium
import numpy as np
import pytest

import singletrack
import singletrack.gym
from script_helpers import load_script
from singletrack.gym import GymError
from singletrack.gym import kernel as K
from singletrack.gym.baseline import run_baseline
from singletrack.gym.core import start_gear, track_rows
from singletrack.gym.randomisation import pool_points
from singletrack.params import load_vehicle
from singletrack.signals import INPUT_NAMES, OUTPUT_NAMES
from singletrack.tracks import load_track, track_from_dict

COL = {n: i for i, n in enumerate(OUTPUT_NAMES)}


def vec(env_id="singletrack/PathFollow-v0", n=4, **kw):
    return gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def straight(length=3000.0):
    return track_from_dict(
        {"schema_version": 1, "name": "straight", "width_m": 20.0, "centre_line_m": [[0, 0], [length, 0]]}
    )


@pytest.mark.parametrize("env_id", singletrack.gym.ENV_IDS)
@pytest.mark.parametrize("mode", singletrack.gym.ACTION_MODES)
def test_check_env_passes_without_warnings(env_id, mode):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(env_id, action_mode=mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    assert env.unwrapped.action_names == (
        ("steering_wheel", "throttle_pedal", "brake_pedal")
        if mode == "cockpit"
        else ("road_wheel_angle_rad", "accel_request_g")
    )


def test_make_vec_returns_the_compiled_vector_env():
    envs = vec(n=3, action_mode="by_wire")
    assert isinstance(envs, singletrack.gym.SingletrackVectorEnv)
    assert envs.num_envs == 3
    assert envs.observation_space.shape == (3, len(envs.observation_names))
    assert envs.single_action_space.shape == (2,)
    assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP


def _random_actions(space, steps, seed):
    space.seed(seed)
    return [space.sample() for _ in range(steps)]


def _run_single(env, seed, actions):
    obs, info = env.reset(seed=seed)
    rows = [(obs, 0.0, False, False, info["outputs"]["vx_mps"])]
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        rows.append((obs, r, te, tr, info["outputs"]["vx_mps"]))
        if te or tr:
            break
    return rows


def test_same_seed_same_episode_bit_for_bit_and_another_seed_differs():
    env = gymnasium.make("singletrack/PathFollow-v0", randomisation=True)
    acts = _random_actions(env.action_space, 150, 5)
    a = _run_single(env, 42, acts)
    b = _run_single(env, 42, acts)
    c = _run_single(env, 43, acts)
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert np.array_equal(ra[0], rb[0]) and ra[1:] == rb[1:]
    assert not np.array_equal(a[0][0], c[0][0])


def test_vector_env_matches_single_envs_bit_for_bit_through_autoresets():
    """64 cars seeded s match 64 single envs seeded s + i, including the next-step autoreset
    (short episodes force several), domain randomisation and the by-wire controller."""
    n, seed, steps = 64, 1000, 45
    opts = {"max_episode_steps": 20, "randomisation": True, "action_mode": "by_wire"}
    envs = vec(n=n, **opts)
    rng = np.random.default_rng(3)
    acts = rng.uniform(envs.single_action_space.low, envs.single_action_space.high, size=(steps, n, 2))
    obs, info = envs.reset(seed=seed)
    v_obs, v_rew, v_done, v_lat, v_out = [obs], [], [], [info["lateral_error_m"]], [info["outputs"]]
    for t in range(steps):
        obs, rew, te, tr, info = envs.step(acts[t].astype(np.float32))
        v_obs.append(obs)
        v_rew.append(rew)
        v_done.append((te, tr))
        v_lat.append(info["lateral_error_m"])
        v_out.append(info["outputs"])
    assert any(tr.any() for _, tr in v_done)
    # gymnasium.make hands max_episode_steps to its TimeLimit wrapper, make_vec to the kernel
    single = gymnasium.make("singletrack/PathFollow-v0", **opts)
    for i in range(n):
        obs, info = single.reset(seed=seed + i)
        assert np.array_equal(obs, v_obs[0][i])
        need_reset = False
        for t in range(steps):
            if need_reset:
                obs, info = single.reset()
                r, te, tr = 0.0, False, False
                need_reset = False
            else:
                obs, r, te, tr, info = single.step(acts[t, i].astype(np.float32))
                need_reset = te or tr
            assert np.array_equal(obs, v_obs[t + 1][i]), (i, t)
            assert r == v_rew[t][i] and te == v_done[t][0][i] and tr == v_done[t][1][i], (i, t)
            assert info["lateral_error_m"] == v_lat[t + 1][i]
            assert list(info["outputs"].values()) == v_out[t + 1][i].tolist()


#: The outputs the environment reports in the track's frame (its start pose), not the car's own.
POSE_COLUMNS = ("x_m", "y_m", "heading_deg")


def test_a_control_period_is_the_simulators_steps_then_the_outputs_of_the_state_reached():
    """The environment's car against ``Simulator`` (another kernel, stepped here one step at a
    time): the same start (target speed, start gear, inputs at rest in D), then each action held
    for ``n_sub`` steps and the outputs of the state they reach. Every output but the pose,
    which the environment gives in the track's frame, is bit for bit the same."""
    env = gymnasium.make("singletrack/PathFollow-v0", init_lateral_m=0.0, init_heading_deg=0.0).unwrapped
    core = env.core
    v0 = core.target_speed_mps
    _, info = env.reset(seed=0)
    sim = singletrack.Simulator(dt=core.dt, initial={"vx_mps": v0, "gear": start_gear(core.p_pool[0], v0)})
    u, y = core.rest_inputs(), np.empty(len(OUTPUT_NAMES))

    def same(outputs):
        sim.outputs_array(u, y)
        return {n: outputs[n] for n in OUTPUT_NAMES if n not in POSE_COLUMNS} == {
            n: y[COL[n]] for n in OUTPUT_NAMES if n not in POSE_COLUMNS
        }

    assert same(info["outputs"])
    for k in range(60):
        action = np.float32([0.05, 0.4, 0.0] if k < 40 else [-0.1, 0.0, 0.3])
        _, _, terminated, truncated, info = env.step(action)
        assert not (terminated or truncated)
        for name, value in zip(("steering_wheel", "throttle_pedal", "brake_pedal"), action, strict=True):
            u[INPUT_NAMES.index(name)] = float(value)
        for _ in range(core.n_sub):
            sim.step_array(u, y)
        assert same(info["outputs"]), k
    assert info["outputs"]["yaw_rate_dps"] != 0.0 and info["outputs"]["gear"] > 0  # it drove and turned


def test_vector_seed_list_and_reset_mask():
    envs = vec(n=3)
    o1, _ = envs.reset(seed=[7, 8, 9])
    o2, _ = envs.reset(seed=7)
    assert np.array_equal(o1, o2)
    envs.step(np.zeros((3, 3), np.float32))
    before = envs.core.X.copy()
    o3, _ = envs.reset(options={"reset_mask": np.array([False, True, False])})
    assert np.array_equal(envs.core.X[0], before[0]) and not np.array_equal(envs.core.X[1], before[1])
    with pytest.raises(GymError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.ones(2, bool)})


def _nearest_on_centre_line(t, px, py):
    """The nearest point of the track's segments to (px, py), by brute force over every
    segment in numpy (an independent reference for the compiled projections): its segment,
    arc length, signed lateral offset (+ left) and heading."""
    dx, dy = t.seg_dx_m, t.seg_dy_m
    u = np.clip(((px - t.seg_x_m) * dx + (py - t.seg_y_m) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    qx, qy = t.seg_x_m + u * dx, t.seg_y_m + u * dy
    j = int(np.argmin(np.hypot(px - qx, py - qy)))
    ux, uy = dx[j] / t.seg_len_m[j], dy[j] / t.seg_len_m[j]
    lateral = ux * (py - t.seg_y_m[j]) - uy * (px - t.seg_x_m[j])
    return types.SimpleNamespace(
        segment=j, s_m=t.s_m[j] + u[j] * t.seg_len_m[j], lateral_m=lateral, heading_rad=math.atan2(dy[j], dx[j])
    )


@pytest.mark.parametrize("name", ["handling_circuit", "iso3888_lane_change", "skidpad"])
def test_compiled_geometry_matches_the_numpy_track(name):
    t = load_track(name)
    tr = track_rows(t)
    rng = np.random.default_rng(1)
    for s in rng.uniform(0, t.length_m, 40):
        x, y, h = t.point_at(s)
        off = rng.uniform(-0.9, 0.9) * t.half_width_m
        px, py = x - math.sin(h) * off, y + math.cos(h) * off
        ref = _nearest_on_centre_line(t, px, py)
        seg, s_g, lat_g, head_g = K.project_global(tr, px, py)
        seg_l, s_l, lat_l, head_l = K.project_local(tr, t.closed, max(ref.segment - 2, 0), px, py, 12.0)
        for got in ((seg, s_g, lat_g, head_g), (seg_l, s_l, lat_l, head_l)):
            assert got[0] == ref.segment
            assert got[1] == pytest.approx(ref.s_m, abs=1e-9)
            assert got[2] == pytest.approx(ref.lateral_m, abs=1e-9)
            assert got[3] == pytest.approx(ref.heading_rad, abs=1e-12)
        cx, cy, ch = K.point_at(tr, t.closed, t.length_m, s)
        assert (cx, cy, ch) == pytest.approx((x, y, h), abs=1e-9)
        for d in (0.0, 7.5, 40.0, 0.7 * t.length_m):
            sd = ref.s_m + d
            want = t.curvature_at(sd) if t.closed else t.curvature_at(min(sd, t.length_m))
            assert K.curvature_ahead(tr, t.closed, t.length_m, seg, ref.s_m, d) == pytest.approx(want, abs=1e-12)


def test_observation_and_info_agree_with_the_track_and_the_outputs():
    envs = vec(n=4, randomisation=True)
    t = envs.core.track
    obs, info = envs.reset(seed=11)
    names = envs.observation_names
    for _ in range(30):
        obs, _, _, _, info = envs.step(np.tile(np.float32([0.02, 0.3, 0.0]), (4, 1)))
    out = info["outputs"]
    for i in range(4):
        proj = t.project(out[i, COL["x_m"]], out[i, COL["y_m"]])
        assert info["lateral_error_m"][i] == pytest.approx(proj.lateral_m, abs=1e-9)
        herr = math.remainder(math.radians(out[i, COL["heading_deg"]]) - proj.heading_rad, 2 * math.pi)
        assert obs[i, names.index("heading_error_rad")] == pytest.approx(herr, abs=1e-6)
        assert obs[i, names.index("vx_mps")] == pytest.approx(out[i, COL["vx_mps"]], rel=1e-6)
        assert obs[i, names.index("yaw_rate_radps")] == pytest.approx(
            math.radians(out[i, COL["yaw_rate_dps"]]), rel=1e-6
        )
        assert obs[i, names.index("engine_speed_krpm")] == pytest.approx(
            out[i, COL["engine_speed_rpm"]] / 1e3, rel=1e-6
        )
        assert obs[i, names.index("gear")] == out[i, COL["gear"]]
        for k, d in enumerate(envs.core.preview_m):
            assert obs[i, names.index(f"curvature_{k}_1pm")] == pytest.approx(t.curvature_at(proj.s_m + d), abs=1e-6)
        # progress: the arc length covered, the wheels' distance minus what the start offset skews
        assert info["progress_m"][i] == pytest.approx(out[i, COL["distance_m"]], rel=0.03)


def test_path_follow_reward_by_hand_and_starts_on_the_line():
    env = gymnasium.make("singletrack/PathFollow-v0", init_lateral_m=0.0, init_heading_deg=0.0).unwrapped
    obs, info = env.reset(seed=3)
    names = env.observation_names
    assert abs(info["lateral_error_m"]) < 1e-9 and abs(obs[names.index("heading_error_rad")]) < 1e-6
    assert obs[names.index("vx_mps")] == pytest.approx(12.0)
    for _ in range(20):
        obs, r, te, tr, info = env.step(np.float32([0.1, 0.0, 0.2]))
        herr = float(info["heading_error_rad"])
        ey = info["lateral_error_m"] / 1.0
        ev = (info["outputs"]["vx_mps"] - 12.0) / 2.0
        assert r == pytest.approx(max(math.cos(herr), 0.0) * math.exp(-0.5 * (ey * ey + ev * ev)), rel=1e-9)


def test_racing_leaves_the_road_terminates_with_the_penalty_and_truncation_counts_steps():
    env = gymnasium.make("singletrack/Racing-v0", track="skidpad").unwrapped
    obs, info = env.reset(seed=0)
    t = env.core.track
    assert (info["outputs"]["x_m"], info["outputs"]["y_m"]) == pytest.approx((t.start_x_m, t.start_y_m))
    assert info["outputs"]["vx_mps"] == 0.0
    for _ in range(2000):
        obs, r, te, tr, info = env.step(np.float32([-1.0, 1.0, 0.0]))  # full right on a left-hand circle
        if te:
            break
    assert te and not tr
    assert abs(info["lateral_error_m"]) > t.half_width_m
    assert r < -20.0 + 0.2
    with pytest.raises(GymError, match="call reset"):
        env.step(np.float32([0, 0, 0]))
    envs = vec(n=2, max_episode_steps=7)
    envs.reset(seed=0)
    ends = [tuple(x.tolist() for x in envs.step(np.zeros((2, 3), np.float32))[2:4]) for _ in range(8)]
    assert ends == [([False] * 2, [False] * 2)] * 6 + [([False] * 2, [True] * 2), ([False] * 2, [False] * 2)]
    assert envs.core.E[:, K.E_STEPS].tolist() == [0.0, 0.0]  # the eighth step was the autoreset


def test_registered_episode_length_single_through_time_limit_vector_in_the_kernel():
    assert gymnasium.spec("singletrack/PathFollow-v0").max_episode_steps == 1500
    assert gymnasium.spec("singletrack/Racing-v0").max_episode_steps == 6000
    assert vec(n=2).core.max_episode_steps == 1500
    opts = {"track": straight(), "init_lateral_m": 0.0, "init_heading_deg": 0.0}
    env = gymnasium.make("singletrack/PathFollow-v0", max_episode_steps=1510, **opts)
    assert env.unwrapped.core.max_episode_steps is None
    env.reset(seed=0)
    for k in range(1510):
        _, _, te, tr, _ = env.step(np.float32([0.0, 0.1, 0.0]))
        assert not te and tr == (k == 1509)


def test_baseline_follows_the_circuit_and_laps_the_skidpad():
    envs = vec(n=4)
    returns = run_baseline(envs, [1, 2, 3, 4])
    assert (returns > 0.95 * envs.core.max_episode_steps).all()
    racing = vec("singletrack/Racing-v0", n=2, track="skidpad", max_episode_steps=3000)
    run_baseline(racing, [0, 1])
    lap = racing.core.E[:, K.E_LAP_TIME]
    # a 251 m lap from a standing start at up to sqrt(6 * 40) = 15.5 m/s
    assert np.all((lap > 251.0 / 15.5) & (lap < 40.0))


@pytest.mark.parametrize("request_g", [0.1, -0.3, 0.0])
def test_by_wire_controller_tracks_the_acceleration_request(request_g):
    """At 20 m/s in 6th: +0.1 g needs a kickdown (about 1 s of the gearbox's shifts), so the
    car is judged from 1.5 s to 3 s: mean a_x and the speed gained against the request."""
    env = gymnasium.make(
        "singletrack/PathFollow-v0",
        track=straight(),
        action_mode="by_wire",
        random_start=False,
        init_lateral_m=0.0,
        init_heading_deg=0.0,
        target_speed_mps=20.0,
    ).unwrapped
    env.reset(seed=0)
    ax, v = [], []
    for k in range(150):
        _, _, te, _, info = env.step(np.float32([0.0, request_g]))
        assert not te
        if k >= 75:
            ax.append(info["outputs"]["ax_mps2"])
            v.append(info["outputs"]["vx_mps"])
    want = request_g * 9.81
    assert np.mean(ax) == pytest.approx(want, abs=0.1)
    assert (v[-1] - v[0]) / (74 * 0.02) == pytest.approx(want, abs=0.1)


def test_randomisation_table_forms_and_errors():
    base = load_vehicle("bmw_e90_320i")
    pts = pool_points(
        {
            "random": {
                "seed": 1,
                "n": 50,
                "body.mass_kg": {"low": 1200.0, "high": 1300.0},
                "environment.road_friction": [0.5, 0.9],
                "tyre_front.b_per_rad": {"scale_low": 0.5, "scale_high": 0.6},
            }
        },
        base,
    )
    assert len(pts) == 50
    assert all(1200 <= p["body.mass_kg"] <= 1300 and p["environment.road_friction"] in (0.5, 0.9) for p in pts)
    b = base.values["tyre_front.b_per_rad"]
    assert all(0.5 * b <= p["tyre_front.b_per_rad"] <= 0.6 * b for p in pts)
    grid = pool_points({"grid": {"body.mass_kg": [1200.0, 1500.0], "environment.road_friction": [0.6, 0.8, 1.0]}}, base)
    assert len(grid) == 6
    with pytest.raises(Exception, match="'body.mass' is not a numeric vehicle parameter"):
        pool_points({"random": {"seed": 1, "n": 2, "body.mass": {"low": 1, "high": 2}}}, base)
    with pytest.raises(Exception, match=r"random.body.mass_kg = \{'lo': 1\}"):
        pool_points({"random": {"seed": 1, "n": 2, "body.mass_kg": {"lo": 1}}}, base)
    env = vec(n=8, randomisation={"grid": {"body.mass_kg": [1000.0, 2000.0]}}).unwrapped
    env.reset(seed=0)
    masses = {v.values["body.mass_kg"] for v in env.core.vehicles}
    assert masses == {1000.0, 2000.0}
    used = env._info()["parameter_set"]
    assert set(used.tolist()) <= {0, 1}


def test_bad_actions_and_options_are_refused_in_one_line():
    env = gymnasium.make("singletrack/PathFollow-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(GymError, match=r"action throttle_pedal = 1.5 \(env 0\): must be a finite value in \[0, 1\]"):
        env.step(np.float32([0.0, 1.5, 0.0]))
    with pytest.raises(GymError, match="steering_wheel = nan"):
        env.step(np.float32([np.nan, 0.0, 0.0]))
    with pytest.raises(GymError, match="action_mode = 'wire'"):
        gymnasium.make("singletrack/PathFollow-v0", action_mode="wire")
    with pytest.raises(GymError, match="control_period_s = 0.0125"):
        gymnasium.make("singletrack/PathFollow-v0", control_period_s=0.0125, dt=0.01)
    with pytest.raises(GymError, match="unknown option 'speed'"):
        gymnasium.make("singletrack/PathFollow-v0", speed=3)


def test_cem_example_smoke(tmp_path):
    cem = load_script("examples/gym_cem.py")
    result = cem.train(
        iterations=2,
        population=4,
        elite=2,
        episodes=1,
        eval_seeds=2,
        env_options={"max_episode_steps": 15},
        log=lambda *_: None,
    )
    assert len(result["curve"]) == 2 and result["env_steps"] > 0
    assert 0.0 < result["baseline_return"] <= 15.0 and math.isfinite(result["final_return"])
    cem.plot(result, tmp_path / "curve.png")
    assert (tmp_path / "curve.png").stat().st_size > 1000
