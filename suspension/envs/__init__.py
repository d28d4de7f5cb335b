"""Gymnasium environments; importing this module registers them.

>>> import gymnasium as gym
>>> import suspension.envs
>>> env = gym.make("suspension/StepTraversal-v0", reward="shaped")
"""

from __future__ import annotations

import gymnasium as gym

from suspension.envs.step_traversal import ENV_ID, EnvSettings, ShapedWeights, StepTraversalEnv
from suspension.task.observation import action_to_targets, observation_vector
from suspension.task.rules import paper_reward

if ENV_ID not in gym.registry:
    # The env ends its own episodes (430 agent steps), so no TimeLimit wrapper.
    gym.register(id=ENV_ID, entry_point="suspension.envs.step_traversal:StepTraversalEnv")

__all__ = [
    "ENV_ID",
    "EnvSettings",
    "ShapedWeights",
    "StepTraversalEnv",
    "action_to_targets",
    "observation_vector",
    "paper_reward",
]
