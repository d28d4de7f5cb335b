"""Train SAC, TD3, DDPG or PPO on :data:`~suspension.envs.step_traversal.ENV_ID`.

A run writes into its output directory:

* ``config.json``: the resolved configuration (and the command line);
* ``tb/``: tensorboard logs;
* ``curves.csv``: per finished episode, timesteps, reward, length, outcome;
* ``losses.csv``: every ``LOG_EVERY`` steps, the latest training losses
  (SAC: actor loss and entropy coefficient);
* ``evaluations.csv``: the periodic evaluation on held-out heights, run by the
  evaluation harness itself (default 3 m approach, the controller adapter);
* ``best_model.zip`` (best evaluation: most heights crossed, then lowest worst
  peak pitch) and ``final_model.zip``;
* the PNG figures of :mod:`suspension.training.plots`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from suspension.envs.step_traversal import ENV_ID
from suspension.settings import to_dict
from suspension.training.config import config_dict

LOG_EVERY = 500
"""Steps between rows of ``losses.csv``."""


def _make_env(env_kwargs: dict[str, Any]) -> Callable[[], Any]:
    def thunk() -> Any:
        import gymnasium as gym

        import suspension.envs  # noqa: F401 - registers the env in subprocesses

        return gym.make(ENV_ID, **env_kwargs)

    return thunk


def make_vec_env(cfg: Any) -> Any:
    """The vectorised training envs (subprocesses when ``n_envs > 1``), each wrapped in a Monitor."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    env_kwargs = to_dict(cfg.env)
    n = cfg.train.n_envs
    vec_cls = SubprocVecEnv if n > 1 else DummyVecEnv
    kwargs: dict[str, Any] = {"start_method": "forkserver"} if n > 1 else {}
    return sb3_make_vec_env(
        _make_env(env_kwargs),
        n_envs=n,
        seed=cfg.train.seed,
        vec_env_cls=vec_cls,
        vec_env_kwargs=kwargs,
        monitor_kwargs={"info_keywords": ("outcome", "peak_pitch_deg", "height")},
    )


def build_model(algo: str, cfg: Any, env: Any, tb_dir: Path | None) -> Any:
    """The SB3 model of ``algo`` with the configured hyperparameters."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.noise import NormalActionNoise

    h = cfg.algo
    common: dict[str, Any] = {
        "env": env,
        "learning_rate": h.learning_rate,
        "gamma": h.gamma,
        "batch_size": h.batch_size,
        "seed": cfg.train.seed,
        "verbose": 0,
        "device": "cpu",
        "tensorboard_log": str(tb_dir) if tb_dir else None,
        "policy_kwargs": {"net_arch": list(h.net_arch)},
    }
    if algo == "ppo":
        return sb3.PPO(
            "MlpPolicy",
            n_steps=h.n_steps,
            n_epochs=h.n_epochs,
            gae_lambda=h.gae_lambda,
            clip_range=h.clip_range,
            ent_coef=h.ent_coef,
            **common,
        )
    off: dict[str, Any] = {
        "buffer_size": h.buffer_size,
        "learning_starts": h.learning_starts,
        "tau": h.tau,
        "train_freq": h.train_freq,
        "gradient_steps": h.gradient_steps,
    }
    if algo == "sac":
        ent: float | str = h.ent_coef if h.ent_coef.startswith("auto") else float(h.ent_coef)
        sac_cls = _sac_with_actor_rate(h.actor_learning_rate) if h.actor_learning_rate else sb3.SAC
        return sac_cls(
            "MlpPolicy",
            ent_coef=ent,
            use_sde=h.use_sde,
            sde_sample_freq=h.sde_sample_freq,
            use_sde_at_warmup=h.use_sde_at_warmup,
            **off,
            **common,
        )
    noise = NormalActionNoise(np.zeros(4), np.full(4, h.action_noise))
    if algo == "td3":
        return sb3.TD3("MlpPolicy", action_noise=noise, policy_delay=h.policy_delay, **off, **common)
    return sb3.DDPG("MlpPolicy", action_noise=noise, **off, **common)


def _sac_with_actor_rate(rate: float) -> Any:
    """SB3's SAC with the actor's optimiser held at ``rate`` (SB3 sets one rate on every optimiser each update)."""
    import stable_baselines3 as sb3

    class SAC(sb3.SAC):
        def _update_learning_rate(self, optimizers: Any) -> None:
            super()._update_learning_rate(optimizers)
            for group in self.actor.optimizer.param_groups:
                group["lr"] = rate

    return SAC


def evaluate_model(
    model: Any, cfg: Any, heights: tuple[float, ...], seed: int, episodes: int = 1
) -> list[dict[str, Any]]:
    """Run the deterministic policy in the evaluation harness on each height (default scenario otherwise).

    Each height gets ``episodes`` episodes with noise seeds ``seed``, ``seed + 1``, ...; one row per episode.
    """
    from suspension.controllers.sac import SacController
    from suspension.evaluation.harness import run_episode
    from suspension.task.scenario import Scenario

    ctrl = SacController(model=model, observation=cfg.env.observation, act_distance=cfg.env.act_distance)
    rows = []
    for h in heights:
        scen = Scenario(step_height=h, speed=cfg.env.speed, imu_noise=cfg.env.imu_noise, seed=seed)
        for k in range(episodes):
            m = run_episode(ctrl, scen, seed + k).metrics
            rows.append(
                {
                    "height": h,
                    "seed": seed + k,
                    "crossed": bool(m["crossed"]),
                    "peak_pitch_deg": float(m["peak_pitch_deg"]),
                }
            )
    return rows


def eval_score(rows: list[dict[str, Any]]) -> float:
    """Higher is better: each crossing counts 100, minus the worst peak pitch among crossings."""
    crossed = [r for r in rows if r["crossed"]]
    worst = max((r["peak_pitch_deg"] for r in crossed), default=90.0)
    return 100.0 * len(crossed) - worst


def _callbacks(algo: str, cfg: Any, out: Path, total: int, demos: Any = None) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList
    from tqdm import tqdm

    class Recorder(BaseCallback):
        """Episode curves, loss samples, periodic evaluation with best-model saving, progress bar."""

        def __init__(self) -> None:
            super().__init__()
            self.curves = (out / "curves.csv").open("w", newline="")
            self.losses = (out / "losses.csv").open("w", newline="")
            self.evals = (out / "evaluations.csv").open("w", newline="")
            self.cw = csv.writer(self.curves)
            self.lw = csv.writer(self.losses)
            self.ew = csv.writer(self.evals)
            self.cw.writerow(["timesteps", "wall_s", "reward", "length", "outcome", "peak_pitch_deg", "height"])
            self.lw.writerow(["timesteps", "actor_loss", "critic_loss", "ent_coef", "policy_loss", "value_loss"])
            self.ew.writerow(["timesteps", "wall_s", "score", "n_crossed", "worst_peak_pitch_deg", "heights_crossed"])
            self.best = -math.inf
            self.next_eval = cfg.train.eval_freq
            self.next_log = LOG_EVERY
            self.t0 = time.perf_counter()
            self.bar = tqdm(total=total, desc=f"{algo} training", unit="step", file=sys.stderr, mininterval=2.0)
            self.recent: list[bool] = []

        def _on_rollout_end(self) -> None:
            k = cfg.train.bc_interleave
            if demos is None or not k or self.frozen:
                return
            if cfg.train.bc_decay_steps:
                k = round(k * max(0.0, 1.0 - self.num_timesteps / cfg.train.bc_decay_steps))
            if k > 0:
                from suspension.training.demos import behaviour_clone

                behaviour_clone(self.model, k, cfg.algo.batch_size, demos)

        def _on_training_start(self) -> None:
            self.frozen = cfg.train.actor_freeze_steps > 0 and hasattr(self.model, "actor") and algo != "ppo"
            if self.frozen:
                self.model.actor.requires_grad_(False)  # type: ignore[attr-defined]

        def _on_step(self) -> bool:
            n = self.num_timesteps
            if self.frozen and n > cfg.train.actor_freeze_steps:
                self.model.actor.requires_grad_(True)  # type: ignore[attr-defined]
                self.frozen = False
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    self.cw.writerow(
                        [
                            n,
                            round(time.perf_counter() - self.t0, 2),
                            ep["r"],
                            ep["l"],
                            info.get("outcome", ""),
                            info.get("peak_pitch_deg", ""),
                            info.get("height", ""),
                        ]
                    )
                    self.recent = ([*self.recent, info.get("outcome") == "crossed"])[-20:]
            self.bar.update(n - self.bar.n)
            if n >= self.next_log:
                self.next_log += LOG_EVERY
                self.log_losses()
                if self.recent:
                    self.bar.set_postfix(cross=f"{np.mean(self.recent):.2f}", best=f"{self.best:.1f}")
            if n >= self.next_eval:
                self.next_eval += cfg.train.eval_freq
                self.evaluate()
            return True

        def log_losses(self) -> None:
            v = self.model.logger.name_to_value
            keys = ("actor_loss", "critic_loss", "ent_coef", "policy_gradient_loss", "value_loss")
            if any(f"train/{k}" in v for k in keys):
                self.lw.writerow([self.num_timesteps, *(v.get(f"train/{k}", "") for k in keys)])

        def evaluate(self) -> None:
            t = cfg.train
            rows = evaluate_model(self.model, cfg, t.eval_heights, t.eval_seed, t.eval_episodes)
            score = eval_score(rows)
            crossed = [r for r in rows if r["crossed"]]
            worst = max((r["peak_pitch_deg"] for r in crossed), default=float("nan"))
            self.ew.writerow(
                [
                    self.num_timesteps,
                    round(time.perf_counter() - self.t0, 2),
                    round(score, 3),
                    len(crossed),
                    round(worst, 3),
                    " ".join(f"{r['height']:.3f}" for r in crossed),
                ]
            )
            self.evals.flush()
            self.curves.flush()
            self.losses.flush()
            self.logger.record("eval/score", score)
            self.logger.record("eval/n_crossed", len(crossed))
            # While the actor is frozen the policy is the cloned demonstrator, not the learner's work:
            # it is evaluated and logged, never kept as the best model.
            if score > self.best and not getattr(self, "frozen", False):
                self.best = score
                self.model.save(out / "best_model.zip")
                with (out / "best_model.json").open("w") as fh:
                    json.dump(
                        {
                            "timesteps": self.num_timesteps,
                            "wall_s": time.perf_counter() - self.t0,
                            "score": score,
                            "evaluation": rows,
                            "config": config_dict(algo, cfg),
                        },
                        fh,
                        indent=2,
                    )

        def _on_training_end(self) -> None:
            self.log_losses()
            self.bar.close()
            for fh in (self.curves, self.losses, self.evals):
                fh.close()

    return CallbackList([Recorder()])


def train(algo: str, cfg: Any, out: Path, *, argv: list[str] | None = None) -> Path:
    """Train ``algo`` with ``cfg`` into ``out``; return the path of the best model.

    Args:
        algo: ``sac``, ``td3``, ``ddpg`` or ``ppo``.
        cfg: The resolved run configuration (see :mod:`suspension.training.config`).
        out: Output directory (created).
        argv: The command line, recorded in ``config.json``.
    """
    import torch

    from suspension.training.plots import plot_run

    torch.set_num_threads(cfg.train.torch_threads)
    os.environ.setdefault("OMP_NUM_THREADS", str(cfg.train.torch_threads))
    out.mkdir(parents=True, exist_ok=True)
    resolved: dict[str, Any] = {"command": argv, "config": config_dict(algo, cfg)}
    (out / "config.json").write_text(json.dumps(resolved, indent=2))
    env = make_vec_env(cfg)
    try:
        model = build_model(algo, cfg, env, out / "tb")
        t0 = time.perf_counter()
        demos: Any = None
        if cfg.train.demo_episodes and algo != "ppo":
            from suspension.training.demos import behaviour_clone, collect, demo_buffer

            buffers = [model.replay_buffer]
            if cfg.train.bc_interleave:
                # Kept out of the model so that it is not saved in the policy zip.
                demos = demo_buffer(model, 600 * cfg.train.demo_episodes)
                buffers.append(demos)
            resolved["demonstrations"] = collect(model, cfg, buffers)
            if cfg.train.bc_steps:
                resolved["demonstrations"]["bc_final_loss"] = behaviour_clone(
                    model, cfg.train.bc_steps, cfg.algo.batch_size
                )
            resolved["demonstrations"]["wall_s"] = time.perf_counter() - t0
            print(f"demonstrations: {resolved['demonstrations']}", file=sys.stderr, flush=True)
        model.learn(
            total_timesteps=cfg.train.timesteps,
            callback=_callbacks(algo, cfg, out, cfg.train.timesteps, demos),
            tb_log_name=algo,
        )
        wall = time.perf_counter() - t0
        model.save(out / "final_model.zip")
    finally:
        env.close()
    resolved["wall_s"] = wall
    (out / "config.json").write_text(json.dumps(resolved, indent=2))
    plot_run(out, algo)
    best = out / "best_model.zip"
    return best if best.is_file() else out / "final_model.zip"
