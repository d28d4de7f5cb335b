"""Gymnasium environments; importing this module registers them.

>>> import gymnasium as gym
>>> import suspension.envs
>>> env = gym.make("suspension/StepTraversal-v0", reward="shaped")
>>> env = gym.make("suspension/StepTraversal-v1", curriculum={"levels": 11})
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from suspension.envs.step_traversal import (
    ENV_ID,
    ENV_ID_V1,
    V1_DEFAULTS,
    EnvSettings,
    ShapedWeights,
    StepTraversalEnv,
    V1Weights,
)
from suspension.task.observation import action_to_targets, observation_vector
from suspension.task.rules import paper_reward

if ENV_ID not in gym.registry:
    # The env ends its own episodes (430 agent steps), so no TimeLimit wrapper.
    gym.register(id=ENV_ID, entry_point="suspension.envs.step_traversal:StepTraversalEnv")
if ENV_ID_V1 not in gym.registry:
    # Version 1: the same class with the v1 reward, the scaled observation and the run-up pool as defaults.
    gym.register(id=ENV_ID_V1, entry_point="suspension.envs.step_traversal:StepTraversalEnv", kwargs=V1_DEFAULTS)


def make_env(env_kwargs: dict[str, Any]) -> Any:
    """The registered task for these settings (v1 when its reward is, else v0), through ``gymnasium.make``."""
    return gym.make(ENV_ID_V1 if env_kwargs.get("reward") == "v1" else ENV_ID, **env_kwargs)


__all__ = [
    "ENV_ID",
    "ENV_ID_V1",
    "V1_DEFAULTS",
    "EnvSettings",
    "ShapedWeights",
    "StepTraversalEnv",
    "V1Weights",
    "action_to_targets",
    "make_env",
    "observation_vector",
    "paper_reward",
]
