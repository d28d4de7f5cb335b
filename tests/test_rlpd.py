"""Learning beside demonstrations: RLPD's mixed batches and LayerNorm critics, the demonstrations' worlds."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces
from test_training import _tiny

from suspension.controllers.residual import ActionSettings
from suspension.settings import SettingsError
from suspension.sim.kinematics import LINK_LIMIT
from suspension.training.config import ALGOS, default_config_path, load_config, override

ROUTES = sorted((default_config_path("sac").parent / "routes").glob("*.yaml"))
MPC_ROUTE = default_config_path("sac").parent / "routes" / "sac_mpc_demos.yaml"


def _buffer(size: int, reward: float, n: int):  # type: ignore[no-untyped-def]
    from stable_baselines3.common.buffers import ReplayBuffer

    from suspension.training.rlpd import MixedReplayBuffer

    obs = spaces.Box(-1.0, 1.0, (3,), np.float32)
    act = spaces.Box(-1.0, 1.0, (2,), np.float32)
    cls = MixedReplayBuffer if reward == 0.0 else ReplayBuffer
    buf = cls(size, obs, act, device="cpu")
    for k in range(n):
        o = np.full((1, 3), k, np.float32)
        buf.add(o, o, np.zeros((1, 2), np.float32), np.array([reward], np.float32), np.array([0.0]), [{}])
    return buf


@pytest.mark.parametrize("ratio", [0.25, 0.5, 0.75])
def test_mixed_batches_take_their_share_from_the_demonstrations(ratio: float) -> None:
    own, demos = _buffer(100, 0.0, 50), _buffer(100, 1.0, 40)
    plain = own.sample(64)
    assert float(plain.rewards.sum()) == 0.0  # before attach: the learner's replay alone
    own.attach(demos, ratio)
    batch = own.sample(256)
    assert batch.observations.shape == (256, 3) and batch.actions.shape == (256, 2)
    k = round(ratio * 256)
    # Rewards mark the source: the learner's transitions first, then exactly k demonstrations.
    assert float(batch.rewards[: 256 - k].sum()) == 0.0 and float(batch.rewards[256 - k :].sum()) == k
    assert own.split(256) == (256 - k, k)


@pytest.mark.parametrize("ratio", [0.0, 1.0, -0.1, 1.5])
def test_attach_refuses_a_ratio_outside_the_open_interval(ratio: float) -> None:
    own, demos = _buffer(10, 0.0, 5), _buffer(10, 1.0, 5)
    with pytest.raises(ValueError, match=f"demo ratio {ratio}"):
        own.attach(demos, ratio)


def test_attach_refuses_empty_demonstrations() -> None:
    own, demos = _buffer(10, 0.0, 5), _buffer(10, 1.0, 0)
    with pytest.raises(ValueError, match="empty"):
        own.attach(demos, 0.5)


def test_layer_norm_critics_have_a_norm_after_every_hidden_layer_and_the_actor_none(tmp_path: Path) -> None:
    import torch

    from suspension.training.train import build_model, make_vec_env

    cfg = _tiny("sac")
    cfg = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, critic_layer_norm=True, net_arch=(32, 16)))
    env = make_vec_env(cfg)
    try:
        model = build_model("sac", cfg, env, None)
        for critic in (model.critic, model.critic_target):
            assert len(critic.q_networks) == 2
            for q in critic.q_networks:
                norms = [m for m in q if isinstance(m, torch.nn.LayerNorm)]
                assert [n.normalized_shape for n in norms] == [(32,), (16,)]
        # The critic's optimiser holds the rebuilt networks' parameters (not SB3's discarded ones).
        held = {id(p) for g in model.critic.optimizer.param_groups for p in g["params"]}
        assert all(id(p) in held for q in model.critic.q_networks for p in q.parameters())
        assert not any(isinstance(m, torch.nn.LayerNorm) for m in model.actor.modules())
        model.learn(total_timesteps=150)  # trains through them
        model.save(tmp_path / "m.zip")
        from suspension.controllers.sac import load_model

        back = load_model(tmp_path / "m.zip")
        assert any(isinstance(m, torch.nn.LayerNorm) for m in back.critic.modules())
    finally:
        env.close()


def test_a_tqc_run_refuses_layer_norm_critics() -> None:
    cfg = load_config("tqc")
    with pytest.raises(SettingsError, match="critic_layer_norm"):
        dataclasses.replace(cfg.algo, critic_layer_norm=True)


def test_demo_ratio_needs_demonstrations_and_an_off_policy_learner() -> None:
    with pytest.raises(SettingsError, match=r"demo_ratio 0\.5 needs demonstrations"):
        override(load_config("sac"), train={"demo_ratio": 0.5})
    with pytest.raises(SettingsError, match="PPO is on-policy"):
        override(load_config("ppo"), train={"demo_controller": "pid", "demo_episodes": 2, "demo_ratio": 0.5})
    with pytest.raises(SettingsError, match="demo ratio"):
        override(load_config("sac"), train={"demo_controller": "pid", "demo_episodes": 2, "demo_ratio": 1.0})
    with pytest.raises(SettingsError, match="action form absolute, not delta"):
        override(
            load_config("sac"),
            env={"action": ActionSettings(form="delta")},
            train={"demo_controller": "pid", "demo_episodes": 2},
        )


def test_demonstrations_visit_every_curriculum_world_at_every_level() -> None:
    from suspension.training.demos import demo_options

    cfg = load_config("sac", MPC_ROUTE)
    cur = cfg.env.curriculum
    n = cfg.train.demo_episodes
    assert n == cur.worlds * cur.levels  # the route demonstrates each (world, level) once
    seen = {(o["episode_seed"], round(o["height"], 6)) for o in (demo_options(cfg, k) for k in range(n))}
    heights = {round(cur.height(k), 6) for k in range(cur.levels)}
    assert seen == {(cur.first_seed + w, h) for w in range(cur.worlds) for h in heights}
    no_curriculum = override(cfg, env={"curriculum": dataclasses.replace(cur, levels=0)})
    assert demo_options(no_curriculum, 3) == {}


def test_a_symmetric_demonstration_is_the_mean_of_each_side_pair() -> None:
    from suspension.training.demos import demo_action

    cmd = np.array([0.1, 0.3, -0.2, -0.4]) * LINK_LIMIT
    four = demo_action(cmd, ActionSettings())
    two = demo_action(cmd, ActionSettings(symmetric=True))
    assert np.allclose(four, [0.1, 0.3, -0.2, -0.4]) and np.allclose(two, [0.2, -0.3])
    assert np.allclose(demo_action(3 * cmd, ActionSettings()), [0.3, 0.9, -0.6, -1.0])  # clipped to the limit
    # Through the env's own head, the demonstrated action gives back the command (symmetric: the pair's mean).
    from suspension.controllers.residual import ActionHead

    assert np.allclose(ActionHead(ActionSettings()).targets(four), cmd, atol=1e-7)


def test_a_demonstrated_run_keeps_its_demonstrations_apart_and_mixes_them(tmp_path: Path) -> None:
    from suspension.training.demos import demo_buffer, fill, run_demos
    from suspension.training.train import build_model, make_vec_env

    cfg = override(
        _tiny("sac"), train={"demo_controller": "pid", "demo_episodes": 2, "demo_ratio": 0.5, "timesteps": 300}
    )
    rows, stats = run_demos(cfg)
    assert stats["episodes"] == 2 and stats["transitions"] == len(rows) > 20
    assert all(r[2].shape == (2,) and np.all(np.abs(r[2]) <= 1.0) for r in rows)  # symmetric absolute actions
    env = make_vec_env(cfg)
    try:
        model = build_model("sac", cfg, env, None)
        demos = demo_buffer(model, len(rows))
        assert fill([demos], rows) == len(rows) and demos.size() == len(rows)
        model.replay_buffer.attach(demos, cfg.train.demo_ratio)
        assert model.replay_buffer.size() == 0  # the learner's own replay holds no demonstration
        model.learn(total_timesteps=cfg.train.timesteps)
        assert model.replay_buffer.size() == 300 and model.replay_buffer.split(256) == (128, 128)
    finally:
        env.close()


@pytest.mark.parametrize("path", ROUTES, ids=[p.stem for p in ROUTES])
def test_every_route_config_loads(path: Path) -> None:
    algo = path.stem.split("_")[0]
    assert algo in ALGOS
    assert load_config(algo, path).train.timesteps > 0
