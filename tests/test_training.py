"""Training end to end, the SAC controller adapter, and the shipped policy."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from suspension.controllers import available, make
from suspension.controllers.sac import PolicyLoadError, SacController, load_model, shipped_policy_path
from suspension.evaluation.harness import evaluate
from suspension.settings import SettingsError
from suspension.task.scenario import Scenario
from suspension.training.cli import main as train_main
from suspension.training.config import ALGOS, load_config, override


def _tiny(algo: str):  # type: ignore[no-untyped-def]
    cfg = load_config(algo)
    if algo == "ppo":
        algo_cfg = dataclasses.replace(cfg.algo, n_steps=64, batch_size=32, n_epochs=1)
    else:
        algo_cfg = dataclasses.replace(cfg.algo, learning_starts=100, batch_size=32)
    cfg = dataclasses.replace(cfg, algo=algo_cfg)
    return override(
        cfg,
        env={"approach": 0.8, "act_distance": 1.0, "max_steps": 60},
        train={
            "timesteps": 300,
            "n_envs": 1,
            "eval_freq": 200,
            "eval_heights": (0.30,),
            "demo_episodes": 0,
            "bc_steps": 0,
        },
    )


def test_demonstrations_fill_the_buffer_and_cloning_fits_them() -> None:
    import torch

    from suspension.training.demos import behaviour_clone, collect
    from suspension.training.train import build_model, make_vec_env

    cfg = override(_tiny("sac"), train={"demo_controller": "pid", "demo_episodes": 2, "n_envs": 2})
    env = make_vec_env(cfg)
    try:
        model = build_model("sac", cfg, env, None)
        stats = collect(model, cfg)
        assert stats["episodes"] == 2 and stats["transitions"] > 20
        assert model.replay_buffer.size() * 2 == stats["transitions"]
        acts = model.replay_buffer.actions[: model.replay_buffer.size()]
        assert np.all(np.abs(acts) <= 1.0) and np.abs(acts).max() > 0.1  # the pid moved its links
        obs = torch.as_tensor(
            model.replay_buffer.observations[: model.replay_buffer.size()].reshape(-1, model.observation_space.shape[0])
        )
        target = torch.as_tensor(acts.reshape(-1, 4))
        with torch.no_grad():
            before = float(torch.mean((model.actor(obs, deterministic=True) - target) ** 2))
        after = behaviour_clone(model, 200, 64)
        assert after < 0.5 * before
    finally:
        env.close()


def test_demo_settings_need_a_controller() -> None:
    cfg = load_config("sac")
    with pytest.raises(SettingsError, match="demo_controller"):
        override(cfg, train={"demo_controller": "", "demo_episodes": 3})


@pytest.mark.parametrize("algo", ALGOS)
def test_tiny_training_run_saves_loadable_model(algo: str, tmp_path: Path) -> None:
    from suspension.training.train import train

    best = train(algo, _tiny(algo), tmp_path, argv=["test"])
    assert best.is_file() and (tmp_path / "final_model.zip").is_file()
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["config"]["algo_name"] == algo and cfg["config"]["train"]["timesteps"] == 300
    assert (tmp_path / "learning_curves.png").stat().st_size > 1000
    assert (algo != "sac") or (tmp_path / "sac_training.png").is_file()
    assert len((tmp_path / "evaluations.csv").read_text().splitlines()) == 2
    assert len((tmp_path / "curves.csv").read_text().splitlines()) >= 3
    model = load_model(tmp_path / "final_model.zip")
    ctrl = SacController(str(tmp_path / "final_model.zip"))
    assert ctrl.act_distance == 1.0  # read from the run's config.json
    action, _ = model.predict(np.zeros(model.observation_space.shape, dtype=np.float32), deterministic=True)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1.0)


def test_cli_rejects_bad_values_naming_them(capsys: pytest.CaptureFixture[str]) -> None:
    assert train_main(["--algo", "sac", "--timesteps", "0", "--out", "/nonexistent/x"]) == 2
    assert "timesteps=0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        train_main(["--algo", "a2c"])


def test_configs_load_and_refuse_unknown_keys(tmp_path: Path) -> None:
    for algo in ALGOS:
        cfg = load_config(algo)
        assert cfg.train.timesteps > 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("algo:\n  learnin_rate: 0.1\n")
    with pytest.raises(SettingsError, match="learnin_rate"):
        load_config("sac", bad)


def test_sac_registered_without_importing_torch_for_pid() -> None:
    assert "sac" in available()
    import subprocess

    code = "import sys, suspension.controllers as c; c.make('passive'); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_missing_and_corrupt_policy_errors_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.zip"
    with pytest.raises(PolicyLoadError, match=r"nope\.zip"):
        make("sac", policy=str(missing))
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip at all")
    with pytest.raises(PolicyLoadError, match=r"corrupt\.zip"):
        make("sac", policy=str(corrupt))


def test_shipped_policy_metadata_records_command_seed_config() -> None:
    path = shipped_policy_path()
    assert path.is_file(), f"shipped policy {path} missing"
    assert path.stat().st_size < 5_000_000
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["command"].startswith("suspension-train --algo sac")
    assert isinstance(meta["seed"], int)
    assert meta["config"]["algo_name"] == "sac"


def test_shipped_policy_crosses_the_32cm_step() -> None:
    result = evaluate("sac", Scenario(step_height=0.32), episodes=1)
    m = result.episodes[0].metrics
    assert m["crossed"] and not m["flipped"], m
    assert m["peak_pitch_deg"] < 20.0


def test_unknown_demo_controller_is_refused() -> None:
    cfg = load_config("sac")
    with pytest.raises(SettingsError, match=r"demo_controller='nope'.*pid"):
        override(cfg, train={"demo_controller": "nope"})


def test_actor_learning_rate_holds_through_updates_and_the_model_reloads(tmp_path: Path) -> None:
    from suspension.training.train import build_model, make_vec_env

    cfg = _tiny("sac")
    cfg = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, actor_learning_rate=3e-5))
    env = make_vec_env(cfg)
    try:
        model = build_model("sac", cfg, env, None)
        model.learn(total_timesteps=200)
        assert model.actor.optimizer.param_groups[0]["lr"] == 3e-5
        assert model.critic.optimizer.param_groups[0]["lr"] == cfg.algo.learning_rate
        model.save(tmp_path / "m.zip")
    finally:
        env.close()
    assert type(load_model(tmp_path / "m.zip")).__name__ == "SAC"


def test_actor_learning_rate_out_of_range_is_refused() -> None:
    from suspension.training.config import SacHyper

    with pytest.raises(SettingsError, match="actor learning rate"):
        SacHyper(actor_learning_rate=5.0)


def test_periodic_evaluation_runs_every_seed_of_every_height() -> None:
    from suspension.training.train import eval_score, evaluate_model

    cfg = load_config("sac")
    rows = evaluate_model(load_model(shipped_policy_path()), cfg, (0.26, 0.30), 1000, episodes=2)
    assert [(r["height"], r["seed"]) for r in rows] == [(0.26, 1000), (0.26, 1001), (0.30, 1000), (0.30, 1001)]
    single = evaluate_model(load_model(shipped_policy_path()), cfg, (0.30,), 1001)
    assert single[0]["peak_pitch_deg"] == rows[3]["peak_pitch_deg"]  # the same episode either way
    assert eval_score(rows) == 100.0 * sum(r["crossed"] for r in rows) - max(
        r["peak_pitch_deg"] for r in rows if r["crossed"]
    )
