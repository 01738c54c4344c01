"""Gymnasium environments on the compiled model (``docs/gym.md``); needs ``singletrack[gym]``.

Importing this package registers ``singletrack/PathFollow-v0`` and ``singletrack/Racing-v0``::

    import gymnasium, singletrack.gym
    env = gymnasium.make("singletrack/PathFollow-v0", action_mode="by_wire")
    envs = gymnasium.make_vec("singletrack/PathFollow-v0", num_envs=64, vectorization_mode="vector_entry_point")
"""

from __future__ import annotations

import gymnasium

from .core import ACTION_MODES, TASK_DEFAULTS, GymError
from .envs import PathFollowEnv, RacingEnv, SingletrackEnv
from .vector import PathFollowVectorEnv, RacingVectorEnv, SingletrackVectorEnv

ENV_IDS = ("singletrack/PathFollow-v0", "singletrack/Racing-v0")

_ENTRIES = {
    "singletrack/PathFollow-v0": ("PathFollowEnv", "PathFollowVectorEnv", "path_follow"),
    "singletrack/Racing-v0": ("RacingEnv", "RacingVectorEnv", "racing"),
}

for _id, (_single, _vector, _task) in _ENTRIES.items():
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point=f"singletrack.gym.envs:{_single}",
            vector_entry_point=f"singletrack.gym.vector:{_vector}",
            max_episode_steps=TASK_DEFAULTS[_task]["max_episode_steps"],
            disable_env_checker=False,
        )

__all__ = [
    "ENV_IDS",
    "ACTION_MODES",
    "GymError",
    "SingletrackEnv",
    "PathFollowEnv",
    "RacingEnv",
    "SingletrackVectorEnv",
    "PathFollowVectorEnv",
    "RacingVectorEnv",
]
