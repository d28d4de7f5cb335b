"""The step-traversal gymnasium env: checkers, the paper reward's four cases, determinism."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import suspension.envs
from suspension.envs import ENV_ID, EnvSettings, StepTraversalEnv, paper_reward
from suspension.envs.step_traversal import SHAPED_TERMS
from suspension.settings import SettingsError
from suspension.sim.scene import WHEEL_RADIUS


@pytest.mark.parametrize("reward", ["paper", "shaped"])
@pytest.mark.parametrize("observation", ["paper", "full"])
def test_env_checkers_pass(reward: str, observation: str) -> None:
    env = gym.make(ENV_ID, reward=reward, observation=observation, approach=1.0)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    assert env.observation_space.shape == ((4,) if observation == "paper" else (12,))
    assert env.action_space.shape == (4,)


def test_registered_on_import() -> None:
    assert suspension.envs.ENV_ID in gym.registry
    env = gym.make(ENV_ID)
    assert isinstance(env.unwrapped, StepTraversalEnv)


def test_paper_reward_function_cases() -> None:
    deg = math.radians
    assert paper_reward(deg(20.5), 0.0, False, 1) == (-100.0, "pitch")
    assert paper_reward(deg(-20.5), 0.0, True, 1) == (-100.0, "pitch")
    assert paper_reward(deg(5.0), deg(10.5), False, 1) == (-100.0, "yaw")
    assert paper_reward(deg(5.0), deg(2.0), True, 1) == (100.0, "crossed")
    assert paper_reward(deg(5.0), deg(2.0), False, 430) == (-50.0, "timeout")
    assert paper_reward(deg(19.9), deg(9.9), False, 429) == (0.0, "")


def _env() -> StepTraversalEnv:
    env = StepTraversalEnv(reward="paper", approach=1.0)
    env.reset(seed=3, options={"height": 0.30})
    return env


def _pose_chassis(
    env: StepTraversalEnv, *, pitch_deg: float = 0.0, yaw_deg: float = 0.0, dx: float = 0.0, dz: float = 0.0
) -> None:
    """Place the whole rover by hand: rotate and shift its free joint."""
    sim = env.loop.sim
    d = sim.data
    q = np.zeros(4)
    # Nose-up pitch is a negative rotation about +y in this model's convention.
    mujoco.mju_euler2Quat(q, [0.0, -math.radians(pitch_deg), math.radians(yaw_deg)], "xyz")
    d.qpos[3:7] = q
    d.qpos[0] += dx
    d.qpos[2] += dz
    d.qvel[:] = 0.0
    mujoco.mj_forward(sim.model, d)


def test_paper_reward_pitch_case_in_env() -> None:
    env = _env()
    _pose_chassis(env, pitch_deg=30.0, dz=0.3)
    _, r, term, trunc, info = env.step(np.zeros(4, dtype=np.float32))
    assert (r, term, trunc, info["outcome"]) == (-100.0, True, False, "pitch")


def test_paper_reward_yaw_case_in_env() -> None:
    env = _env()
    _pose_chassis(env, yaw_deg=15.0, dz=0.02)
    _, r, term, trunc, info = env.step(np.zeros(4, dtype=np.float32))
    assert (r, term, trunc, info["outcome"]) == (-100.0, True, False, "yaw")


def test_paper_reward_crossed_case_in_env() -> None:
    env = _env()
    sim = env.loop.sim
    face = sim.faces()[0]
    rear_x = float(sim.wheel_positions()[:, 0].min())
    # Lift the rover onto the step with its rearmost wheel 0.2 m past the face.
    _pose_chassis(env, dx=face.x + 0.2 - rear_x, dz=face.height + 0.01)
    assert np.all(sim.wheel_positions()[:, 2] > face.height + WHEEL_RADIUS - 0.03)
    _, r, term, trunc, info = env.step(np.zeros(4, dtype=np.float32))
    assert (r, term, trunc, info["outcome"]) == (100.0, True, False, "crossed")


def test_paper_reward_timeout_case_in_env() -> None:
    env = _env()
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.zeros(4, dtype=np.float32))  # links at rest: stalls at the face
        total += r
        steps += 1
        if term or trunc:
            break
    assert (steps, total, term, trunc, info["outcome"]) == (430, -50.0, False, True, "timeout")


def test_shaped_terms_are_reported_and_sum_to_reward() -> None:
    env = StepTraversalEnv(reward="shaped", approach=1.0)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        parts = info["reward_paper"] + sum(info[f"reward_{k}"] for k in SHAPED_TERMS)
        assert r == pytest.approx(parts)
        if term or trunc:
            break
    assert info["reward_effort"] < 0.0
    assert info["reward_progress"] != 0.0


def _rollout(seed: int, n: int = 120) -> tuple[np.ndarray, np.ndarray, float]:
    env = StepTraversalEnv(reward="shaped", approach=1.0)
    obs0, info = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    rows, rewards = [obs0], []
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        rows.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(rows), np.array(rewards), info["height"]


def test_seeded_reset_reproduces_episode_bit_for_bit() -> None:
    a_obs, a_r, a_h = _rollout(7)
    b_obs, b_r, b_h = _rollout(7)
    assert a_h == b_h
    np.testing.assert_array_equal(a_obs, b_obs)
    np.testing.assert_array_equal(a_r, b_r)
    _, _, c_h = _rollout(8, n=1)
    assert c_h != a_h


def test_heights_drawn_from_range_and_widened_option() -> None:
    env = StepTraversalEnv(approach=1.0)
    heights = [env.reset(seed=s)[1]["height"] for s in range(8)]
    assert all(0.25 <= h <= 0.32 for h in heights)
    wide = StepTraversalEnv(approach=1.0, height_range=(0.10, 0.40))
    heights = [wide.reset(seed=s)[1]["height"] for s in range(8)]
    assert all(0.10 <= h <= 0.40 for h in heights)
    assert min(heights) < 0.25 or max(heights) > 0.32


def test_agent_starts_at_act_distance() -> None:
    env = StepTraversalEnv(approach=3.0, act_distance=1.2)
    obs, _ = env.reset(seed=0)
    assert 1.15 < obs[2] <= 1.2
    assert obs[3] == pytest.approx(100 * env.loop.sim.faces()[0].height)


@pytest.mark.parametrize(
    ("field", "value"),
    [("reward", "dense"), ("observation", "pixels"), ("height_range", (0.3, 0.2)), ("act_distance", 0.1)],
)
def test_bad_settings_name_value(field: str, value: object) -> None:
    with pytest.raises(SettingsError, match=str(value).split(",")[0].strip("(")):
        EnvSettings(**{field: value})


@pytest.mark.parametrize("act_distance", [1.2, 0.8])
def test_reused_run_up_gives_the_same_episodes_bit_for_bit(act_distance: float) -> None:
    # At 0.8 m the front wheel reaches the face before the agent acts, so the run-up must not be reused.
    def rollout(reuse: bool) -> tuple[list[bytes], StepTraversalEnv]:
        env = StepTraversalEnv(
            reward="shaped", approach=1.5, act_distance=act_distance, stall_steps=20, reuse_approach=reuse
        )
        rng = np.random.default_rng(4)
        obs, info = env.reset(seed=11)
        rows, heights = [obs.tobytes()], {info["height"]}
        for _ in range(300):
            obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
            rows.append(obs.tobytes() + np.float64(r).tobytes())
            if term or trunc:
                obs, info = env.reset()
                rows.append(obs.tobytes())
                heights.add(info["height"])
        assert len(heights) >= 3  # several resets, each on its own step height
        return rows, env

    fresh, _ = rollout(False)
    reused, env = rollout(True)
    assert reused == fresh
    assert (env._approach is not None) == (act_distance == 1.2)
