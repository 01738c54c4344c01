"""A classical driver for the environments' cockpit mode: pure pursuit plus PI speed control.

It steers with the scenario driver's pure pursuit (``path_driver.pure_pursuit``, with its
understeer feed-forward) on the track's centre line and holds the speed with the scenario
driver's PI law (``driver.speed_hold``), run once per control period. It reads the car's pose
from ``info["outputs"]`` (track frame) and the target speed from the observation; with no
target (Racing) it drives at the speed the curvature preview allows at ``lateral_accel_mps2``.
It is the yardstick the learning example is compared with (``docs/gym.md``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..driver import speed_hold
from ..path_driver import driver_params, pure_pursuit
from ..signals import OUTPUT_NAMES
from . import kernel as K

_X = OUTPUT_NAMES.index("x_m")
_Y = OUTPUT_NAMES.index("y_m")
_HEADING = OUTPUT_NAMES.index("heading_deg")
_YAW = OUTPUT_NAMES.index("yaw_rate_dps")
_VX = OUTPUT_NAMES.index("vx_mps")


class BaselineDriver:
    """Pure pursuit + PI speed for ``num_envs`` cars of a cockpit-mode environment."""

    def __init__(self, env: Any, lateral_accel_mps2: float = 6.0, max_speed_mps: float = 40.0):
        core = env.unwrapped.core if hasattr(env, "unwrapped") else env.core
        if core.action_mode != "cockpit":
            raise ValueError("BaselineDriver drives action_mode = 'cockpit' environments")
        self.core = core
        t = core.track
        if t.closed:  # two laps of points: the pursuit looks ahead across the start line
            self.path_x = np.ascontiguousarray(np.concatenate([t.x_m, t.x_m, t.x_m[:1]]))
            self.path_y = np.ascontiguousarray(np.concatenate([t.y_m, t.y_m, t.y_m[:1]]))
        else:
            self.path_x = np.ascontiguousarray(t.x_m)
            self.path_y = np.ascontiguousarray(t.y_m)
        self.params = driver_params(core.p_pool[0])
        self.lateral_accel_mps2 = lateral_accel_mps2
        self.max_speed_mps = max_speed_mps
        n = core.num_envs
        self.cursor = np.zeros((n, 1))
        self.integral = np.zeros(n)
        self.actions = np.zeros((n, 3), dtype=np.float32)

    def restart(self, i: int, outputs_row: np.ndarray) -> None:
        """Car i started a new episode: find it on the path, clear the integral."""
        self.cursor[i, 0] = self.core.track.project(float(outputs_row[_X]), float(outputs_row[_Y])).segment
        self.integral[i] = 0.0

    def act(self, obs: np.ndarray, outputs: np.ndarray) -> np.ndarray:
        """Actions (N, 3) for observations (N, n_obs) and ``info["outputs"]`` (N, n_outputs)."""
        dt = self.core.control_period_s
        for i in range(obs.shape[0]):
            row = outputs[i]
            steer = pure_pursuit(
                self.path_x,
                self.path_y,
                self.params,
                row[_X],
                row[_Y],
                math.radians(row[_HEADING]),
                row[_VX],
                math.radians(row[_YAW]),
                self.cursor[i],
            )
            target = float(obs[i, K.OBS_FIXED.index("target_speed_mps")])
            if target <= 0.0:
                kappa = float(np.max(np.abs(obs[i, K.O_CURV :]))) if obs.shape[1] > K.O_CURV else 0.0
                target = min(self.max_speed_mps, math.sqrt(self.lateral_accel_mps2 / max(kappa, 1e-6)))
            thr, brk, self.integral[i] = speed_hold(target, row[_VX], self.integral[i], dt)
            self.actions[i, 0] = steer
            self.actions[i, 1] = thr
            self.actions[i, 2] = brk
        return self.actions.copy()


def run_baseline(env: Any, seeds: list[int], **driver_options: Any) -> np.ndarray:
    """Return of one episode per seed for the baseline driver on a vector env with
    ``len(seeds)`` cars (each car one episode, seeded with its own seed)."""
    driver = BaselineDriver(env, **driver_options)
    obs, info = env.reset(seed=[int(s) for s in seeds])
    n = len(seeds)
    for i in range(n):
        driver.restart(i, info["outputs"][i])
    returns = np.zeros(n)
    done = np.zeros(n, dtype=bool)
    while not done.all():
        obs, reward, term, trunc, info = env.step(driver.act(obs, info["outputs"]))
        returns += np.where(done, 0.0, reward)
        done |= term | trunc
    return returns
