"""Version 1 of the task: its reward's ordering, its terminal failures, the run-up pool, the curriculum."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import suspension.envs  # noqa: F401 - registers the envs
from suspension.controllers import make
from suspension.controllers.residual import ActionHead, ActionSettings
from suspension.envs.step_traversal import ENV_ID_V1, V1_DEFAULTS, StepTraversalEnv
from suspension.evaluation.harness import run_episode
from suspension.settings import SettingsError
from suspension.sim.kinematics import LINK_LIMIT
from suspension.task import protocol
from suspension.task.curriculum import Curriculum, CurriculumSettings
from suspension.task.observation import Observation, observation_size, observation_vector
from suspension.task.reward_v1 import TERMS, V1Weights, episode_return
from suspension.task.scenario import Scenario

WORLDS = (1000, 1001, 1002)
"""Field training worlds (never reported) on which the reward's ordering is checked."""


class HoldRest:
    """Links held at the rest pose through the servos: stalls at a 32 cm face."""

    name = "hold"
    actuation = "servo"

    def reset(self, *, seed: int | None = None) -> None:
        """Stateless."""

    def act(self, obs: Observation) -> np.ndarray:
        """The rest pose."""
        return np.zeros(4)


def _episodes() -> list[tuple[str, int, str, float, float, float]]:
    """(controller, world, outcome, peak deg, v1 return, discounted v1 return) on the 32 cm step."""
    field = protocol.load("field")
    rows = []
    for name in ("passive", "pid", "mpc", "hold"):
        ctrl: Any = HoldRest() if name == "hold" else make(name)
        for seed in WORLDS:
            ep = run_episode(ctrl, field.world(Scenario(step_height=0.32, seed=seed), seed), seed)
            outcome = str(ep.metrics["outcome"])
            rows.append(
                (
                    name,
                    seed,
                    outcome,
                    float(ep.metrics["peak_pitch_deg"]),
                    episode_return(ep.trace, outcome),
                    episode_return(ep.trace, outcome, gamma=0.99),
                )
            )
    return rows


@pytest.fixture(scope="module")
def episodes() -> list[tuple[str, int, str, float, float, float]]:
    return _episodes()


def test_any_crossing_returns_more_than_any_failure(episodes: list[Any]) -> None:
    crossings = [r for r in episodes if r[2] == "crossed"]
    failures = [r for r in episodes if r[2] != "crossed"]
    # The classical controllers cross these training worlds (the springs stall on world 1000); the held
    # rest pose stalls at every face.
    assert {r[0] for r in crossings} == {"passive", "pid", "mpc"} and len(crossings) >= 7
    assert [r[2] for r in failures if r[0] == "hold"] == ["stalled"] * 3
    for col in (4, 5):  # undiscounted, and discounted at the shipped configuration's gamma
        assert min(r[col] for r in crossings) > max(r[col] for r in failures), (col, episodes)


def test_a_lower_peak_returns_more_on_the_same_world(episodes: list[Any]) -> None:
    by = {(r[0], r[1]): r for r in episodes if r[2] == "crossed"}
    pairs = [seed for seed in WORLDS if all((c, seed) in by for c in ("passive", "pid", "mpc"))]
    assert len(pairs) >= 2
    for seed in pairs:
        passive, pid, mpc = by[("passive", seed)], by[("pid", seed)], by[("mpc", seed)]
        # The springs peak about 2.7 deg above the active controllers on the 32 cm step.
        assert passive[3] > pid[3] + 1.0 and passive[3] > mpc[3] + 1.0
        assert pid[4] > passive[4] and mpc[4] > passive[4], (seed, passive, pid, mpc)


def test_weights_whose_failure_can_beat_a_crossing_are_refused() -> None:
    assert V1Weights().margin(480) > 10.0
    with pytest.raises(SettingsError, match="margin"):
        StepTraversalEnv(reward="v1", v1={"success": 1.0, "failure": 1.0})
    with pytest.raises(SettingsError, match="peak"):
        V1Weights(peak=-1.0)


def test_v1_registered_with_its_defaults() -> None:
    env = gym.make(ENV_ID_V1)
    s = env.unwrapped.settings  # type: ignore[attr-defined]
    for key, value in V1_DEFAULTS.items():
        assert getattr(s, key) == value
    assert env.observation_space.shape == (observation_size("scaled"),)


def _v1(**kw: Any) -> StepTraversalEnv:
    settings = {"approach": 1.6, "action": {"form": "absolute", "symmetric": True}, **kw}
    return StepTraversalEnv(**{**V1_DEFAULTS, **settings})


def test_a_stall_is_a_terminal_failure_and_the_terms_sum_to_the_reward() -> None:
    env = _v1(pool=0, stall_steps=40)
    env.reset(seed=0, options={"height": 0.32, "episode_seed": 1000})
    total, info, steps = 0.0, {}, 0
    while True:
        _, r, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))  # the rest pose: stalls at the face
        steps += 1
        assert math.isclose(r, sum(info[f"reward_{k}"] for k in TERMS), abs_tol=1e-12)
        total += r
        if term or trunc:
            break
    assert info["outcome"] == "stalled" and term and not trunc  # never bootstrapped through
    assert info["reward_failure"] == -10.0 and total < -7.0


def test_a_crossing_ends_a_settle_second_after_the_criterion() -> None:
    env = _v1(pool=0)
    env.reset(seed=0, options={"height": 0.12, "episode_seed": 1000})  # the rest pose rolls over 12 cm
    rewards, info = [], {}
    while True:
        _, r, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        rewards.append(r)
        if term or trunc:
            break
    assert info["outcome"] == "crossed" and info["reward_success"] == 10.0
    assert env._cross_step is not None and info["steps"] - env._cross_step == 50  # 1 s at 50 Hz
    assert 5.0 < sum(rewards) < 10.0 + 3.0


def test_pooled_run_up_gives_the_simulated_episode_bit_for_bit() -> None:
    pooled, fresh = _v1(pool=8), _v1(pool=0)
    options = {"height": 0.2, "episode_seed": 1003}
    pooled.reset(seed=0, options=options)
    pooled.step(np.ones(2, dtype=np.float32))  # the first episode moves its loop: the pool kept a copy
    a, info = pooled.reset(seed=0, options=options)
    b, _ = fresh.reset(seed=0, options=options)
    assert info.get("pooled") and pooled.pool.hits == 1 and pooled.pool.misses == 1
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(5)
    for _ in range(120):
        act = rng.uniform(-1, 1, 2).astype(np.float32)
        ra, rb = pooled.step(act), fresh.step(act)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1:4] == rb[1:4]
        if ra[2]:
            break
    assert pooled.loop.sim.data.time == fresh.loop.sim.data.time


def test_pool_capacity_drops_the_oldest() -> None:
    from suspension.envs.runups import RunUpPool

    pool = RunUpPool(2)
    for k in range(3):
        pool.put(k, [k])
    assert len(pool) == 2 and pool.take(0) is None and pool.take(2) == [2]
    taken = pool.take(1)
    taken.append(9)
    assert pool.take(1) == [1]  # a copy each time
    with pytest.raises(ValueError, match="capacity"):
        RunUpPool(-1)


def test_curriculum_promotes_on_a_crossing_and_demotes_on_a_failure() -> None:
    s = CurriculumSettings(levels=3, low=0.1, high=0.3, worlds=2)
    assert [s.height(k) for k in range(3)] == pytest.approx([0.1, 0.2, 0.3])
    cur = Curriculum(s)
    rng = np.random.default_rng(0)
    seed, level, height = cur.draw(rng)
    assert level == 0 and height == pytest.approx(0.1) and seed in (1000, 1001)
    assert cur.update(True) == 1
    with pytest.raises(RuntimeError):
        cur.update(True)  # one update per drawn episode
    for _ in range(20):
        cur.draw(rng)
        cur.update(True)
    assert list(cur.levels()) == [2, 2]  # held at the top, on ever new worlds
    assert cur.refreshed >= 10 and min(cur.seeds()) >= 1002 and len(set(cur.seeds())) == 2
    for _ in range(20):
        cur.draw(rng)
        cur.update(False)
    assert list(cur.levels()) == [0, 0]  # held at the bottom


@pytest.mark.parametrize(
    ("field", "value"),
    [("levels", -1), ("low", 0.01), ("high", 0.5), ("worlds", 0), ("first_seed", 0), ("first_seed", 9990)],
)
def test_curriculum_settings_refuse_bad_values(field: str, value: Any) -> None:
    with pytest.raises(SettingsError, match=field.replace("_", " ") if field != "first_seed" else "seed"):
        CurriculumSettings(**{"levels": 3, field: value})


def test_env_curriculum_moves_the_drawn_worlds_level() -> None:
    env = _v1(pool=16, curriculum={"levels": 4, "low": 0.12, "high": 0.3, "worlds": 2})
    _, info = env.reset(seed=3)
    assert info["level"] == 0 and info["height"] == pytest.approx(0.12)
    while True:
        *_, term, trunc, end = env.step(np.zeros(2, dtype=np.float32))
        if term or trunc:
            break
    assert end["outcome"] == "crossed"
    assert env.curriculum is not None and sorted(env.curriculum.levels()) == [0, 1]


def test_scaled_observation_reads_zeros_level_on_flat_ground() -> None:
    obs = Observation(
        t=0.0, pitch=0.0, roll=0.0, pitch_rate=0.0, roll_rate=0.0, distance=50.0, obstacle_height=0.0, speed=0.7
    )
    v = observation_vector(obs, "scaled", np.zeros(4))
    assert v.shape == (75,) and v.dtype == np.float32
    assert v[4] == 3.0 and v[14] == pytest.approx(1.0)  # no face ahead reads 3 m; speed / 0.7
    assert np.all(v[19:] == 0.0)  # an unseen preview is the flat ground at rest
    tilted = observation_vector(Observation(0.0, math.radians(10.0), 0.0, 0.0, 0.0, 1.0, 0.3), "scaled")
    assert tilted[0] == pytest.approx(1.0) and tilted[5] == pytest.approx(1.0)


def test_delta_action_integrates_and_clips() -> None:
    head = ActionHead(ActionSettings(form="delta", scale_deg=5.0, symmetric=True))
    first = head.targets(np.array([1.0, -1.0]))
    np.testing.assert_allclose(np.degrees(first), [5.0, 5.0, -5.0, -5.0])
    for _ in range(20):
        last = head.targets(np.array([1.0, 0.0]))
    np.testing.assert_allclose(last, [LINK_LIMIT, LINK_LIMIT, math.radians(-5.0), math.radians(-5.0)])
    head.reset()
    np.testing.assert_array_equal(head.last, np.zeros(4))


def test_action_repeat_holds_the_action_and_the_adapter_holds_it_alike() -> None:
    from suspension.controllers.sac import SacController

    env = _v1(pool=0, action_repeat=3)
    env.reset(seed=0, options={"height": 0.2, "episode_seed": 1000})
    *_, info = env.step(np.full(2, 0.5, dtype=np.float32))
    assert info["steps"] == 3  # three control periods for one decision
    with pytest.raises(SettingsError, match="action_repeat"):
        StepTraversalEnv(reward="shaped", action_repeat=2)

    class Counting:
        """A model that counts its decisions and answers a constant action."""

        observation_space = env.observation_space
        action_space = env.action_space
        calls = 0

        def predict(self, x: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
            Counting.calls += 1
            return np.full(2, 0.25, dtype=np.float32), None

    ctrl = SacController(
        model=Counting(), observation="scaled", act_distance=1.2, action=ActionSettings(symmetric=True), action_repeat=3
    )
    ctrl.reset(seed=0)
    obs = env.loop.observation()
    near = Observation(
        **{
            **{f: getattr(obs, f) for f in ("t", "pitch", "roll", "pitch_rate", "roll_rate")},
            "distance": 1.0,
            "obstacle_height": 0.2,
        }
    )
    out = [ctrl.act(near) for _ in range(7)]
    assert Counting.calls == 3  # periods 1, 4 and 7 decide
    for u in out:
        np.testing.assert_allclose(u, np.full(4, 0.25 * LINK_LIMIT))


@pytest.mark.parametrize("curriculum", [False, True])
def test_v1_passes_gymnasiums_env_checker(curriculum: bool) -> None:
    from gymnasium.utils.env_checker import check_env

    extra = {"curriculum": {"levels": 3, "worlds": 2}} if curriculum else {}
    check_env(_v1(**extra), skip_render_check=True)  # reseeded resets hit the pool: the same observation


def test_a_pool_under_a_residual_on_the_mpc_is_refused() -> None:
    with pytest.raises(SettingsError, match=r"pool=8 .*mpc"):
        StepTraversalEnv(pool=8, action={"form": "residual", "base": "mpc"})


def _terrain_env(**kw: Any) -> Any:
    return _v1(pool=0, act_distance=50.0, terrain_share=kw.pop("terrain_share", 1.0), **kw)


def test_terrain_share_needs_v1_acting_from_the_start() -> None:
    with pytest.raises(SettingsError, match=r"terrain_share=0.5 needs reward v1 and act_distance 50.*act_distance 1.2"):
        _v1(terrain_share=0.5)
    with pytest.raises(SettingsError, match="reward shaped"):
        StepTraversalEnv(reward="shaped", act_distance=50.0, terrain_share=0.5)
    with pytest.raises(SettingsError, match="terrain share"):
        _terrain_env(terrain_share=1.5)
    with pytest.raises(SettingsError, match="terrain_share above 0"):
        _v1(pool=0).reset(seed=0, options={"terrain": True})


def test_terrain_resets_draw_the_terrain_protocols_worlds_and_leave_the_curriculum_alone() -> None:
    from suspension.task.terrains import FAMILIES

    env = _terrain_env(terrain_share=0.5, curriculum={"levels": 3, "worlds": 2})
    kinds = []
    for k in range(12):
        _, info = env.reset(seed=k)
        kinds.append(info.get("terrain"))
        if info.get("terrain") is not None:
            assert info["terrain"] == protocol.load("terrain").family(info["episode_seed"]) in FAMILIES
            assert "level" not in info
            env.step(np.zeros(2, dtype=np.float32))
        else:
            assert "level" in info
    assert 0 < sum(k is not None for k in kinds) < 12  # both kinds at a share of one half
    cur = env.curriculum
    assert cur is not None
    cur._levels[:] = [1, 2]
    _, info = env.reset(seed=1, options={"episode_seed": 1000, "height": 0.12})
    env.reset(seed=0, options={"terrain": True, "episode_seed": 1008})  # a flat world: crossed at the zero action
    levels, seeds = cur.levels(), cur.seeds()
    done = False
    while not done:
        *_, term, trunc, out = env.step(np.zeros(2, dtype=np.float32))
        done = term or trunc
    assert out["outcome"] == "crossed"
    env.reset(seed=2, options={"terrain": True, "episode_seed": 1009})
    # The terrain episode's crossing moved no curriculum world's level, nor did the reset after it.
    assert list(cur.levels()) == list(levels) == [1, 2] and cur.seeds() == seeds


def test_a_terrain_episode_is_the_harness_episode_of_the_same_policy() -> None:
    """The env acting from the start on a terrain world runs the harness's episode of its adapter, bit for bit."""
    from suspension.controllers.sac import SacController

    seed = 1003  # a training seed of the ditch family
    terrain = protocol.load("terrain")
    env = _terrain_env()
    _, info = env.reset(seed=0, options={"terrain": True, "episode_seed": seed})
    assert info["terrain"] == terrain.family(seed)
    action = np.array([0.3, -0.2], dtype=np.float32)
    while True:
        *_, term, trunc, out = env.step(action)
        if term or trunc:
            break

    class Constant:
        observation_space = env.observation_space
        action_space = env.action_space

        def predict(self, x: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
            return action.copy(), None

    act = ActionSettings(symmetric=True)
    ctrl = SacController(model=Constant(), observation="scaled", act_distance=50.0, action=act, action_repeat=2)
    world = terrain.world(Scenario(), seed)
    ep = run_episode(ctrl, world, seed)
    assert out["outcome"] == ep.metrics["outcome"]
    assert out["peak_pitch_deg"] == ep.metrics["peak_pitch_deg"]
    # The env's step limit is the harness's own for this world (its course plus the paper's 430 periods).
    assert env.unwrapped._limit == math.ceil(world.limit() * world.physics.control_hz)
