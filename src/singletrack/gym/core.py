"""The cars of an environment: their arrays, the task's settings, and the two kernel calls.

``CarCore(num_envs, task, **options)`` holds everything the compiled kernel works on and is
shared by the vector environment (``num_envs`` cars) and the single environment (one car).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._jit import JIT_ENABLED, compile_notice
from ..errors import SingletrackError
from ..inputs import check_dt
from ..model import model_name
from ..params import P, Vehicle, gear_ratio, load_vehicle, pack
from ..signals import INPUT_NAMES, N_INPUTS, N_OUTPUTS, N_STATE, OUTPUT_NAMES, U
from ..simulation import OUTPUT_SCALE, initial_state
from ..tracks import Track, load_track, track_rows
from . import kernel as K
from .randomisation import DEFAULT_TABLE, pool_vehicles


class GymError(SingletrackError, ValueError):
    """An environment option or action that cannot be used."""


def check_seed(
    seed: Any, name: str = "seed", allowed: str = "a whole number >= 0 (a Python or numpy integer) or None"
) -> int | None:
    """``seed`` as a Python int (numpy integers too, so ``np.int64(5)`` seeds exactly as ``5``),
    or None; anything else (``1.5``, ``True``, ``-1``, ``"5"``) is a one-line GymError."""
    if seed is None:
        return None
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)) and seed >= 0:
        return int(seed)
    raise GymError(f"{name} = {seed!r} ({type(seed).__name__}): must be {allowed}")


ACTION_MODES = ("cockpit", "by_wire")
TASKS = {"path_follow": K.TASK_PATH_FOLLOW, "racing": K.TASK_RACING}

#: Defaults per task (every one can be given to ``gymnasium.make``).
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "path_follow": {
        "track": "handling_circuit",
        "target_speed_mps": 12.0,
        "max_episode_steps": 1500,
        "random_start": True,
        "init_lateral_m": 0.5,
        "init_heading_deg": 3.0,
    },
    "racing": {
        "track": "handling_circuit",
        "target_speed_mps": 0.0,
        "max_episode_steps": 6000,
        "random_start": False,
        "init_lateral_m": 0.0,
        "init_heading_deg": 0.0,
    },
}
COMMON_DEFAULTS: dict[str, Any] = {
    "action_mode": "cockpit",
    "vehicle": "bmw_e90_320i",
    "variant": "default",
    "dt": 0.001,
    "control_period_s": 0.02,
    "preview_m": (5.0, 10.0, 20.0, 40.0),
    "randomisation": None,
    "sigma_lateral_m": 1.0,
    "sigma_speed_mps": 2.0,
    "max_heading_error_deg": 90.0,
    "off_track_penalty": 20.0,
    "time_cost_per_s": 1.0,
    "progress_scale_m": 10.0,
}

#: Observation bounds (generous: a car on the road stays far inside them).
OBS_BOUNDS = {
    "vx_mps": (-100.0, 100.0),
    "vy_mps": (-100.0, 100.0),
    "yaw_rate_radps": (-20.0, 20.0),
    "alpha_front_rad": (-math.pi, math.pi),
    "alpha_rear_rad": (-math.pi, math.pi),
    "beta_rad": (-math.pi, math.pi),
    "engine_speed_krpm": (0.0, 30.0),
    "gear": (-1.0, 6.0),
    "lateral_error_m": (-1e4, 1e4),
    "heading_error_rad": (-math.pi, math.pi),
    "target_speed_mps": (0.0, 100.0),
}
CURVATURE_BOUND = 100.0
#: A vector env of at least this many cars uses the prange kernel; fewer, the plain loop.
PARALLEL_FROM = 32


def _check_number(name: str, v: Any, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not lo <= v <= hi:
        raise GymError(f"{name} = {v!r}: must be a number in [{lo:g}, {hi:g}]")
    return float(v)


def options_for(task: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """The task's defaults updated with ``options``; unknown names are refused."""
    merged = {**COMMON_DEFAULTS, **TASK_DEFAULTS[task]}
    unknown = sorted(set(options) - set(merged))
    if unknown:
        raise GymError(f"unknown option '{unknown[0]}' (allowed: {', '.join(sorted(merged))})")
    merged.update(options)
    return merged


def observation_names(n_preview: int) -> tuple[str, ...]:
    return K.OBS_FIXED + tuple(f"curvature_{k}_1pm" for k in range(n_preview))


class CarCore:
    """All cars of one environment (one track, one task, one action mode)."""

    def __init__(self, num_envs: int, task: str, **options: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or not 1 <= num_envs <= 1 << 20:
            raise GymError(f"num_envs = {num_envs!r}: must be an integer in [1, 1048576]")
        o = options_for(task, options)
        self.options = o
        self.task = task
        self.num_envs = int(num_envs)
        if o["action_mode"] not in ACTION_MODES:
            raise GymError(f"action_mode = {o['action_mode']!r}: allowed values are {', '.join(ACTION_MODES)}")
        self.action_mode = o["action_mode"]
        self.track: Track = load_track(o["track"])
        self.dt = check_dt(o["dt"], error=GymError)
        period = _check_number("control_period_s", o["control_period_s"], self.dt, 10.0)
        n_sub = round(period / self.dt)
        if abs(n_sub * self.dt - period) > 1e-9 * period:
            raise GymError(f"control_period_s = {period!r}: must be a whole number of physics steps dt = {self.dt:g} s")
        self.n_sub = int(n_sub)
        self.control_period_s = self.n_sub * self.dt
        preview = o["preview_m"]
        if not isinstance(preview, Sequence) or len(preview) > K.MAX_PREVIEW:
            raise GymError(f"preview_m = {preview!r}: must be a list of at most {K.MAX_PREVIEW} distances [m]")
        self.preview_m = tuple(_check_number(f"preview_m[{i}]", d, 0.0, 1000.0) for i, d in enumerate(preview))
        steps = o["max_episode_steps"]
        if steps is not None and (isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1):
            raise GymError(f"max_episode_steps = {steps!r}: must be a whole number >= 1 (or None: no limit)")
        self.max_episode_steps = None if steps is None else int(steps)
        self._build_pool(o)
        self.cfg = self._config(o)
        self._allocate()

    # ---- set-up --------------------------------------------------------------------------------

    def _build_pool(self, o: dict[str, Any]) -> None:
        base = load_vehicle(o["vehicle"])
        table = o["randomisation"]
        if table is True:
            table = DEFAULT_TABLE
        elif table is False:
            table = None
        if table is not None and not isinstance(table, (Mapping, str, Path)):
            raise GymError(f"randomisation = {table!r}: must be None, True, a table (dict) or a TOML file path")
        self.vehicles: list[Vehicle] = pool_vehicles(table, base)
        v0 = _check_number("target_speed_mps", o["target_speed_mps"], 0.0, 70.0)
        self.target_speed_mps = v0
        u0 = self.rest_inputs()
        packed = [pack(v, o["variant"]) for v in self.vehicles]
        self.p_pool = np.ascontiguousarray(np.stack([p for p, _ in packed]))
        self.tab_pool = np.ascontiguousarray(np.stack([t for _, t in packed]))
        self.x0_pool = np.ascontiguousarray(
            np.stack([initial_state(p, {"vx_mps": v0, "gear": start_gear(p, v0)}, u0, t) for p, t in packed])
        )
        self.delta_max_rad = float(self.p_pool[0, P.DELTA_MAX])

    def _config(self, o: dict[str, Any]) -> np.ndarray:
        t = self.track
        c = np.zeros(K.C_N)
        c[K.C_DT] = self.dt
        c[K.C_N_SUB] = self.n_sub
        c[K.C_TASK] = TASKS[self.task]
        c[K.C_MODE] = K.MODE_BY_WIRE if self.action_mode == "by_wire" else K.MODE_COCKPIT
        c[K.C_TARGET_SPEED] = self.target_speed_mps
        c[K.C_MAX_STEPS] = math.inf if self.max_episode_steps is None else self.max_episode_steps
        c[K.C_LENGTH] = t.length_m
        c[K.C_CLOSED] = 1.0 if t.closed else 0.0
        c[K.C_HALF_WIDTH] = t.half_width_m
        c[K.C_START_X] = t.start_x_m
        c[K.C_START_Y] = t.start_y_m
        c[K.C_START_HEADING] = t.start_heading_rad
        c[K.C_RANDOM_START] = 1.0 if o["random_start"] else 0.0
        c[K.C_INIT_LATERAL] = _check_number("init_lateral_m", o["init_lateral_m"], 0.0, t.half_width_m)
        c[K.C_INIT_HEADING] = math.radians(_check_number("init_heading_deg", o["init_heading_deg"], 0.0, 45.0))
        c[K.C_SIGMA_LATERAL] = _check_number("sigma_lateral_m", o["sigma_lateral_m"], 1e-3, 100.0)
        c[K.C_SIGMA_SPEED] = _check_number("sigma_speed_mps", o["sigma_speed_mps"], 1e-3, 100.0)
        c[K.C_MAX_HEADING_ERROR] = math.radians(
            _check_number("max_heading_error_deg", o["max_heading_error_deg"], 1.0, 180.0)
        )
        c[K.C_OFF_TRACK_PENALTY] = _check_number("off_track_penalty", o["off_track_penalty"], 0.0, 1e6)
        c[K.C_TIME_COST] = _check_number("time_cost_per_s", o["time_cost_per_s"], 0.0, 1e6)
        c[K.C_PROGRESS_SCALE] = _check_number("progress_scale_m", o["progress_scale_m"], 1e-3, 1e6)
        c[K.C_WINDOW_AHEAD] = K.WINDOW_AHEAD_M + K.WINDOW_SPEED_MPS * self.control_period_s
        c[K.C_N_PREVIEW] = len(self.preview_m)
        for k, d in enumerate(self.preview_m):
            c[K.C_PREVIEW + k] = d
        return c

    def _allocate(self) -> None:
        n = self.num_envs
        t = self.track
        self.tr = track_rows(t)
        self.X = np.zeros((n, N_STATE))
        self.U = np.zeros((n, N_INPUTS))
        self.Y = np.zeros((n, N_OUTPUTS))
        self.E = np.zeros((n, K.E_N))
        self.E[:, K.E_NEEDS_RESET] = 1.0
        self.rng = np.ones(n, dtype=np.uint64)
        self.obs_names = observation_names(len(self.preview_m))
        self.obs = np.zeros((n, len(self.obs_names)), dtype=np.float32)
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=np.bool_)
        self.truncated = np.zeros(n, dtype=np.bool_)
        self.out = np.zeros((n, N_OUTPUTS))
        if self.action_mode == "cockpit":
            self.action_low = np.array([-1.0, 0.0, 0.0])
            self.action_high = np.array([1.0, 1.0, 1.0])
        else:
            self.action_low = np.array([-self.delta_max_rad, -1.0])
            self.action_high = np.array([self.delta_max_rad, 1.0])
        self.action_names = (
            ("steering_wheel", "throttle_pedal", "brake_pedal")
            if self.action_mode == "cockpit"
            else ("road_wheel_angle_rad", "accel_request_g")
        )
        self.obs_low = np.array(
            [OBS_BOUNDS[k][0] for k in K.OBS_FIXED] + [-CURVATURE_BOUND] * len(self.preview_m), dtype=np.float32
        )
        self.obs_high = np.array(
            [OBS_BOUNDS[k][1] for k in K.OBS_FIXED] + [CURVATURE_BOUND] * len(self.preview_m), dtype=np.float32
        )
        parallel = JIT_ENABLED and n >= PARALLEL_FROM
        self.parallel = parallel
        model = model_name(self.p_pool[0])  # one variant per environment: one model
        self._kernel = K.FLEET[parallel][model]
        # what the call that does not use them gets: the types the other call passes
        self._no_mask = np.zeros(n, dtype=np.bool_)
        self._no_actions = np.zeros((0, len(self.action_low)))
        compile_notice([K.FLEET[parallel].kernel_name(model)])

    @staticmethod
    def rest_inputs() -> np.ndarray:
        """Cockpit inputs at a start: key on, automatic gearbox in D, pedals and wheel at rest."""
        u = np.zeros(N_INPUTS)
        u[U.CONTACT_KEY] = 1.0
        u[U.GEAR_TYPE_SWITCH] = 1.0
        u[U.AUTOMATIC_GEAR] = 6.0
        return u

    # ---- seeding, reset and step -----------------------------------------------------------------

    def seed_car(self, i: int, generator: np.random.Generator) -> None:
        """Car i's random numbers from a NumPy generator (the env's ``np_random``)."""
        self.rng[i] = np.uint64(generator.integers(1, 2**63 - 1))

    def _fleet(self) -> tuple:
        """The cars' arrays in the order both kernels take them (pools, states, inputs,
        outputs, events, random streams, tracks, settings)."""
        return (
            self.p_pool,
            self.tab_pool,
            self.x0_pool,
            self.X,
            self.U,
            self.Y,
            self.E,
            self.rng,
            self.tr,
            self.cfg,
        )

    def _run(self, what: int, mask: np.ndarray, actions: np.ndarray) -> None:
        """One kernel call, ``K.RESET`` or ``K.STEP``, over the fleet into the result arrays."""
        self._kernel(
            what,
            mask,
            actions,
            *self._fleet(),
            self.obs,
            self.reward,
            self.terminated,
            self.truncated,
            self.out,
            OUTPUT_SCALE,
        )

    def reset(self, mask: np.ndarray) -> None:
        """Restart the cars of ``mask``; the others keep their observation and outputs (the
        arrays are new ones, so what an earlier call returned never changes)."""
        self.obs = self.obs.copy()
        self.out = self.out.copy()
        self._run(K.RESET, mask, self._no_actions)

    def step(self, actions: Any) -> None:
        a = np.ascontiguousarray(actions, dtype=np.float64)
        width = len(self.action_names)
        if a.shape != (self.num_envs, width):
            raise GymError(
                f"actions have shape {np.shape(actions)}: must be ({self.num_envs}, {width}) "
                f"({', '.join(self.action_names)})"
            )
        car, j = K.first_bad_action(a, self.action_low, self.action_high)
        if car >= 0:
            raise GymError(
                f"action {self.action_names[j]} = {float(a[car, j])!r} (env {car}): must be a finite value in "
                f"[{self.action_low[j]:g}, {self.action_high[j]:g}]"
            )
        # fresh result arrays every step (the kernel writes every row): nothing returned earlier
        # changes, and nothing needs copying out
        n = self.num_envs
        self.obs = np.empty_like(self.obs)
        self.out = np.empty_like(self.out)
        self.reward = np.empty(n)
        self.terminated = np.empty(n, dtype=np.bool_)
        self.truncated = np.empty(n, dtype=np.bool_)
        self._run(K.STEP, self._no_mask, a)

    def info_arrays(self) -> dict[str, np.ndarray]:
        """Per-car info values (views of one copy of the episode memory, and the outputs)."""
        e = self.E[:, INFO_COLUMNS].T.copy()
        return {
            "lateral_error_m": e[0],
            "heading_error_rad": e[1],
            "progress_m": e[2],
            "lap_time_s": e[3],
            "parameter_set": e[4].astype(np.int64),
            "outputs": self.out,
        }


INFO_COLUMNS = [K.E_LATERAL, K.E_HEADING_ERROR, K.E_PROGRESS, K.E_LAP_TIME, K.E_POOL]


def start_gear(p: np.ndarray, speed_mps: float) -> int:
    """The gear a start at ``speed_mps`` is made in: the highest that keeps the engine at or
    above 1500 rpm, else 1st."""
    for gear in range(6, 0, -1):
        w = speed_mps / p[P.WHEEL_RADIUS] * gear_ratio(p, gear) * p[P.FINAL_DRIVE]
        if w * 30.0 / math.pi >= START_GEAR_MIN_RPM:
            return gear
    return 1


START_GEAR_MIN_RPM = 1500.0

__all__ = ["CarCore", "GymError", "ACTION_MODES", "INPUT_NAMES", "OUTPUT_NAMES"]
