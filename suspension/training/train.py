"""Train SAC, TQC, CrossQ, TD3, DDPG or PPO on the step-traversal env (v0, or v1 for the ``v1`` reward).

A run writes into its output directory:

* ``config.json``: the resolved configuration (and the command line);
* ``tb/``: tensorboard logs;
* ``curves.csv``: per finished episode, timesteps, reward, length, outcome;
* ``losses.csv``: every ``LOG_EVERY`` steps, the latest training losses
  (SAC: actor loss and entropy coefficient);
* ``evaluations.csv``: the periodic evaluation on held-out heights, run by the
  evaluation harness itself (default 3 m approach, the controller adapter);
* ``best_model.zip`` (best evaluation: most heights crossed, then lowest worst
  peak pitch; never one made while the actor is frozen) and ``final_model.zip``;
* the PNG figures of :mod:`suspension.training.plots` that have data to draw.

The callbacks doing this live in :mod:`suspension.training.callbacks`. Each phase
(demonstrations, cloning, training) says what it does and how long it took on
stderr; :meth:`TrainResult.summary` says what was kept, and why there is no best
model when there is none.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from suspension.settings import to_dict
from suspension.training.config import config_dict

LOG_EVERY = 500
"""Steps between rows of ``losses.csv``."""


def _make_env(env_kwargs: dict[str, Any]) -> Callable[[], Any]:
    def thunk() -> Any:
        import multiprocessing
        import signal

        if multiprocessing.parent_process() is not None:
            # A subprocess env: Ctrl-C reaches the whole process group, and the main process
            # closes the workers itself (a worker dying of it would print its own traceback).
            signal.signal(signal.SIGINT, signal.SIG_IGN)

        from suspension.envs import make_env  # registers the envs, in subprocesses too

        return make_env(env_kwargs)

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
    rate: Any = h.learning_rate
    if getattr(h, "lr_schedule", "constant") == "linear":
        rate = LinearRate(h.learning_rate)
    common: dict[str, Any] = {
        "env": env,
        "learning_rate": rate,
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
        "train_freq": h.train_freq,
        "gradient_steps": h.gradient_steps,
    }
    if algo != "crossq":  # CrossQ has no target networks
        off["tau"] = h.tau
    if cfg.train.demo_ratio:
        from suspension.training.rlpd import MixedReplayBuffer  # torch: only when asked for

        off["replay_buffer_class"] = MixedReplayBuffer
    ent: float | str = ""
    if algo in ("sac", "tqc", "crossq"):
        ent = h.ent_coef if h.ent_coef.startswith("auto") else float(h.ent_coef)
    if algo == "crossq":
        from sb3_contrib import CrossQ  # sb3-contrib: only when asked for

        crossq_kwargs = {
            **common,
            "policy_kwargs": {
                "net_arch": {"pi": list(h.net_arch), "qf": list(h.critic_arch)},
                "renorm_warmup_steps": h.renorm_warmup_steps,
                "batch_norm_momentum": h.batch_norm_momentum,
            },
        }
        return CrossQ(
            "MlpPolicy",
            ent_coef=ent,
            policy_delay=h.policy_delay,
            **off,
            **crossq_kwargs,
        )
    if algo == "tqc":
        from sb3_contrib import TQC

        tqc_kwargs = {
            **common,
            "policy_kwargs": {"net_arch": list(h.net_arch), "n_quantiles": h.n_quantiles, "n_critics": h.n_critics},
        }
        return TQC(
            "MlpPolicy",
            ent_coef=ent,
            top_quantiles_to_drop_per_net=h.top_quantiles_to_drop_per_net,
            use_sde=h.use_sde,
            sde_sample_freq=h.sde_sample_freq,
            use_sde_at_warmup=h.use_sde_at_warmup,
            **off,
            **tqc_kwargs,
        )
    if algo == "sac":
        sac_cls = _sac_with_actor_rate(h.actor_learning_rate) if h.actor_learning_rate else sb3.SAC
        policy: Any = "MlpPolicy"
        if h.critic_layer_norm:
            from suspension.training.rlpd import LayerNormSacPolicy

            policy = LayerNormSacPolicy
        return sac_cls(
            policy,
            ent_coef=ent,
            use_sde=h.use_sde,
            sde_sample_freq=h.sde_sample_freq,
            use_sde_at_warmup=h.use_sde_at_warmup,
            **off,
            **common,
        )
    k = int(env.action_space.shape[0])
    noise = NormalActionNoise(np.zeros(k), np.full(k, h.action_noise))
    if algo == "td3":
        return sb3.TD3("MlpPolicy", action_noise=noise, policy_delay=h.policy_delay, **off, **common)
    return sb3.DDPG("MlpPolicy", action_noise=noise, **off, **common)


class LinearRate:
    """A learning rate falling linearly to 0, as SB3 calls a schedule: ``rate x progress_remaining`` (1 to 0).

    A class, not a closure: a saved model pickles its schedule, and loads it back by name.
    """

    def __init__(self, rate: float) -> None:
        """Start at ``rate``."""
        self.rate = rate

    def __call__(self, progress_remaining: float) -> float:
        """The rate with ``progress_remaining`` of the run left."""
        return self.rate * progress_remaining


def zero_actor_output(model: Any) -> None:
    """Zero the weights and bias of the actor's last linear layer: its deterministic action is then 0 everywhere.

    SAC: ``actor.mu``; TD3 and DDPG: the last ``Linear`` of ``actor.mu`` (and of its target); PPO: ``action_net``.
    """
    import torch as th

    def last_linear(module: Any) -> Any:
        layers = [m for m in module.modules() if isinstance(m, th.nn.Linear)]
        return layers[-1]

    if hasattr(model, "actor"):
        nets = [model.actor.mu] + ([model.actor_target.mu] if hasattr(model, "actor_target") else [])
    else:
        nets = [model.policy.action_net]
    with th.no_grad():
        for net in nets:
            layer = last_linear(net)
            layer.weight.zero_()
            layer.bias.zero_()


def _sac_with_actor_rate(rate: float) -> Any:
    """SB3's SAC with the actor's optimiser held at ``rate`` (SB3 sets one rate on every optimiser each update)."""
    import stable_baselines3 as sb3

    class SAC(sb3.SAC):
        def _update_learning_rate(self, optimizers: Any) -> None:
            super()._update_learning_rate(optimizers)
            for group in self.actor.optimizer.param_groups:
                group["lr"] = rate

    return SAC


def policy_controller(model: Any, cfg: Any) -> Any:
    """The harness's adapter around a model trained with ``cfg`` (its observation, action and act distance)."""
    from suspension.controllers.sac import SacController

    return SacController(
        model=model,
        observation=cfg.env.observation,
        act_distance=cfg.env.act_distance,
        action=cfg.env.action,
        action_repeat=cfg.env.action_repeat,
    )


def evaluate_model(
    model: Any, cfg: Any, heights: tuple[float, ...], seed: int, episodes: int = 1, terrain_worlds: int = 0
) -> list[dict[str, Any]]:
    """Run the deterministic policy in the evaluation harness on each height, on the run's protocol's worlds.

    Each height gets ``episodes`` episodes with episode seeds ``seed``, ``seed + 1``, ... (the
    validation seeds: each seed is a world of the protocol); then ``terrain_worlds`` worlds of the
    terrain protocol, seeds ``seed`` up (its families in turn, their own heights); one row per episode.
    """
    from suspension.evaluation.harness import run_episode
    from suspension.task import protocol
    from suspension.task.scenario import Scenario

    ctrl = policy_controller(model, cfg)
    rows: list[dict[str, Any]] = []

    def run(world: Scenario, episode_seed: int, **extra: Any) -> None:
        m = run_episode(ctrl, world, episode_seed).metrics
        rows.append(
            {
                "height": world.step_height,
                "seed": episode_seed,
                **extra,
                "crossed": bool(m["crossed"]),
                "peak_pitch_deg": float(m["peak_pitch_deg"]),
            }
        )

    env = cfg.env
    proto = protocol.load(env.protocol)
    for h in heights:
        scen = Scenario(step_height=h, speed=env.speed, imu_noise=env.imu_noise, estimator=env.estimator, seed=seed)
        for k in range(episodes):
            run(proto.world(scen, seed + k), seed + k)
    if terrain_worlds:
        terrain = protocol.load("terrain")
        base = Scenario(speed=env.speed, imu_noise=env.imu_noise, estimator=env.estimator, seed=seed)
        for k in range(terrain_worlds):
            run(terrain.world(base, seed + k), seed + k, terrain=str(terrain.family(seed + k)))
    return rows


def eval_score(rows: list[dict[str, Any]]) -> float:
    """Higher is better: each crossing counts 100, minus the mean peak pitch over the crossings (90 if none)."""
    crossed = [r["peak_pitch_deg"] for r in rows if r["crossed"]]
    return 100.0 * len(crossed) - (float(np.mean(crossed)) if crossed else 90.0)


def build_callbacks(
    algo: str,
    cfg: Any,
    out: Path,
    model: Any,
    demos: Any = None,
    progress: bool = True,
    meta: dict[str, Any] | None = None,
) -> Any:
    """The run's :class:`~suspension.training.callbacks.TrainingCallbacks`, in the order they act on each step.

    Args:
        algo: The algorithm's name.
        cfg: The resolved run configuration.
        out: The run directory (exists).
        model: The SB3 model to be trained (for the number of steps it will run).
        demos: The demonstrations' buffer of interleaved cloning (None: no interleaved cloning).
        progress: Show the progress bar.
        meta: What ``best_model.json`` records beside the evaluation (default: the configuration).
    """
    from suspension.training.callbacks import (
        ActorFreeze,
        CurveLogger,
        EveryTimesteps,
        HarnessEval,
        InterleavedCloning,
        LossLogger,
        ProgressBar,
        TrainingCallbacks,
        planned_timesteps,
    )

    t = cfg.train
    freeze = ActorFreeze(t.actor_freeze_steps) if algo != "ppo" and t.actor_freeze_steps > 0 else None
    curves = CurveLogger(out / "curves.csv")
    worlds = len(t.eval_heights) * t.eval_episodes + t.eval_terrain_worlds
    evaluation = HarnessEval(
        out,
        evaluate=lambda m: evaluate_model(m, cfg, t.eval_heights, t.eval_seed, t.eval_episodes, t.eval_terrain_worlds),
        score=eval_score,
        meta=meta if meta is not None else {"config": config_dict(algo, cfg)},
        freeze=freeze,
        what=f"evaluating {worlds} validation world{'' if worlds == 1 else 's'}",
    )
    # With eval_at_start the first trigger is the first step: the policy before any update.
    schedule = EveryTimesteps(t.eval_freq, evaluation, at_start=t.eval_at_start)
    bar = ProgressBar(
        planned_timesteps(model, t.timesteps),
        f"{algo} training",
        curves,
        evaluation,
        postfix_every=LOG_EVERY,
        disable=not progress,
        schedule=schedule,
    )
    evaluation.watch(bar)
    chain: list[Any] = [
        *([freeze] if freeze else []),
        curves,
        bar,
        EveryTimesteps(LOG_EVERY, LossLogger(out / "losses.csv")),
        schedule,
    ]
    if demos is not None and t.bc_interleave:
        chain.append(InterleavedCloning(t.bc_interleave, cfg.algo.batch_size, demos, t.bc_decay_steps, freeze))
    return TrainingCallbacks(chain, curves=curves, evaluation=evaluation, bar=bar)


@dataclass(frozen=True)
class TrainResult:
    """What a finished run produced, and why a best model is missing when it is."""

    algo: str
    """The algorithm trained."""
    out: Path
    """The run directory."""
    steps: int
    """Environment steps run (the requested ones rounded up to whole rollouts)."""
    requested: int
    """Environment steps requested (``train.timesteps``)."""
    wall_s: float
    """Seconds from the first demonstration to the saved final model."""
    final_model: Path
    """``final_model.zip``: the last policy."""
    best_model: Path | None
    """``best_model.zip``, the best periodic evaluation kept (None: none kept, see ``no_best_reason``)."""
    best_score: float | None
    """Score of the best model (:func:`eval_score`), None without one."""
    best_timesteps: int | None
    """Steps at which the best model was evaluated, None without one."""
    evaluations: int
    """Periodic evaluations run."""
    final_evaluated: bool
    """Whether the last periodic evaluation was of the final policy (at the last step)."""
    no_best_reason: str
    """Why there is no best model ("" when there is one)."""
    episodes: int
    """Training episodes finished (rows of ``curves.csv``)."""
    figures: tuple[Path, ...]
    """Figures written."""
    figures_skipped: tuple[str, ...]
    """Figures not written, each with the reason (no data to draw)."""

    def __post_init__(self) -> None:
        if self.steps < self.requested:
            raise ValueError(f"steps={self.steps} is below the requested {self.requested}")
        if (self.best_model is None) != bool(self.no_best_reason):
            raise ValueError("a run has either a best model or a reason why not, never both or neither")
        if self.best_model is not None and (self.best_score is None or self.best_timesteps is None):
            raise ValueError("a best model needs its score and timesteps")
        if self.evaluations < 0 or self.episodes < 0:
            raise ValueError("counts are never negative")

    def summary(self) -> str:
        """A few readable lines: what ran, what was kept, where the files are."""
        rounded = f" ({self.requested} requested, rounded up to whole rollouts)" if self.steps != self.requested else ""
        lines = [
            f"{self.algo} run in {self.out}: {self.steps} steps{rounded}, {self.episodes} episodes, "
            f"{_count(self.evaluations, 'periodic evaluation')}, {self.wall_s:.1f} s"
        ]
        if self.best_model is not None:
            lines.append(f"best model: {self.best_model} (score {self.best_score:.1f} at {self.best_timesteps} steps)")
        else:
            lines.append(f"best model: none ({self.no_best_reason})")
        tested = "evaluated at the last step" if self.final_evaluated else "not evaluated"
        lines.append(f"final model: {self.final_model} (the last policy, {tested})")
        if self.figures:
            lines.append(f"figures: {', '.join(p.name for p in self.figures)}")
        lines.extend(f"not written: {why}" for why in self.figures_skipped)
        lines.append(f"logs: {self.out} (config.json, curves.csv, losses.csv, evaluations.csv, tb/)")
        return "\n".join(lines)


class TrainingInterrupted(KeyboardInterrupt):
    """Training was interrupted; ``removed`` is the directory the run had created and removed (None: kept)."""

    def __init__(self, out: Path, removed: Path | None) -> None:
        super().__init__(str(out))
        self.out = out
        self.removed = removed


def _no_best_reason(evaluation: Any, steps: int, cfg: Any) -> str:
    if evaluation.best_score is not None:
        return ""
    final = "final_model.zip is the last policy"
    if evaluation.evaluations == 0:
        return (
            f"no periodic evaluation ran ({steps} steps < eval_freq {cfg.train.eval_freq}): "
            f"no best_model.zip; {final}, not evaluated"
        )
    what = "the periodic evaluation" if evaluation.evaluations == 1 else f"all {evaluation.evaluations} evaluations"
    return (
        f"{what} ran while the actor was frozen "
        f"(first {cfg.train.actor_freeze_steps} steps: the cloned demonstrator, never kept): no best_model.zip; {final}"
    )


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _first_missing(path: Path) -> Path | None:
    """The outermost component of ``path`` that does not exist yet (None: ``path`` exists)."""
    path = path.absolute()
    if path.exists():
        return None
    missing = path
    while not missing.parent.exists():
        missing = missing.parent
    return missing


def train(algo: str, cfg: Any, out: Path, *, argv: list[str] | None = None, progress: bool = True) -> TrainResult:
    """Train ``algo`` with ``cfg`` into ``out``; say each phase on stderr.

    An interrupt (``KeyboardInterrupt``) removes the directories the run created and raises
    :class:`TrainingInterrupted`; a directory that existed before is left as it is.

    Args:
        algo: ``sac``, ``td3``, ``ddpg`` or ``ppo``.
        cfg: The resolved run configuration (see :mod:`suspension.training.config`).
        out: Output directory (created, with its missing parents).
        argv: The command line, recorded in ``config.json``.
        progress: Show the progress bar and the phase messages on stderr.

    Returns:
        What the run produced (:class:`TrainResult`).
    """
    created = _first_missing(out)
    try:
        return _train(algo, cfg, out, argv, progress)
    except KeyboardInterrupt:
        if created is not None and created.exists():
            shutil.rmtree(created, ignore_errors=True)
            raise TrainingInterrupted(out, created) from None
        raise TrainingInterrupted(out, None) from None


def _train(algo: str, cfg: Any, out: Path, argv: list[str] | None, progress: bool = True) -> TrainResult:
    import torch

    from suspension.training.callbacks import planned_timesteps, rollout_steps
    from suspension.training.plots import plot_run

    t = cfg.train
    torch.set_num_threads(t.torch_threads)
    os.environ.setdefault("OMP_NUM_THREADS", str(t.torch_threads))
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("best_model.zip", "best_model.json"):
        if (out / stale).is_file():
            # A best model of an earlier run in this directory would pass for this run's.
            (out / stale).unlink()
            _say(f"removed {out / stale} of an earlier run in {out}")
    from suspension.task import splits

    resolved: dict[str, Any] = {"command": argv, "seeds": splits.describe(), "config": config_dict(algo, cfg)}
    (out / "config.json").write_text(json.dumps(resolved, indent=2))
    env = make_vec_env(cfg)
    callbacks: Any = None
    try:
        model = build_model(algo, cfg, env, out / "tb")
        if t.zero_init_actor:
            zero_actor_output(model)
        t0 = time.perf_counter()
        demos: Any = None
        if t.demo_episodes and algo != "ppo":
            from suspension.training.demos import behaviour_clone, demo_buffer, fill, run_demos

            where = f"{t.demo_ratio:.0%} of every batch" if t.demo_ratio else "the replay buffer"
            _say(f"demonstrations: {t.demo_episodes} {t.demo_controller} episodes, for {where} ...")
            rows, stats_f = run_demos(cfg)
            stats: dict[str, Any] = dict(stats_f)
            # Mixed batches keep the demonstrations apart (RLPD); otherwise they join the learner's replay.
            buffers = [] if t.demo_ratio else [model.replay_buffer]
            if t.bc_interleave or t.demo_ratio:
                # Kept out of the model so that it is not saved in the policy zip.
                demos = demo_buffer(model, max(len(rows), 1))
                buffers.append(demos)
            stats["transitions"] = float(fill(buffers, rows))
            if t.demo_ratio:
                model.replay_buffer.attach(demos, t.demo_ratio)
            stats["collect_s"] = time.perf_counter() - t0
            _say(
                f"demonstrations: {int(stats['episodes'])} episodes, {int(stats['transitions'])} transitions, "
                f"{int(stats['crossed'])} crossed, mean peak pitch {stats['mean_peak_pitch_deg']:.1f} deg "
                f"in {stats['collect_s']:.1f} s"
            )
            if t.bc_steps:
                _say(f"cloning: {t.bc_steps} behaviour-cloning steps of the actor on the demonstrations ...")
                t1 = time.perf_counter()
                stats["bc_final_loss"] = behaviour_clone(model, t.bc_steps, cfg.algo.batch_size)
                stats["bc_s"] = time.perf_counter() - t1
                _say(f"cloning: final loss {stats['bc_final_loss']:.5f} in {stats['bc_s']:.1f} s")
            stats["wall_s"] = time.perf_counter() - t0
            resolved["demonstrations"] = stats
        steps = planned_timesteps(model, t.timesteps)
        plan = [f"training: {algo}, {steps} steps"]
        if steps != t.timesteps:
            per_env = (rollout_steps(model) or 0) // t.n_envs
            plan[0] += (
                f" ({t.timesteps} requested, rounded up to whole rollouts of {per_env} steps x {t.n_envs} env(s))"
            )
        first = "at the first step and " if t.eval_at_start else ""
        if t.eval_freq <= steps:
            plan.append(f"evaluation {first}every {t.eval_freq} steps")
        elif t.eval_at_start:
            plan.append(f"one periodic evaluation, at the first step (eval_freq {t.eval_freq} > {steps} steps)")
        else:
            plan.append(f"no periodic evaluation (eval_freq {t.eval_freq} > {steps} steps)")
        if t.actor_freeze_steps and algo != "ppo":
            plan.append(f"actor frozen for the first {t.actor_freeze_steps} steps")
        _say(", ".join(plan))
        meta = {"command": argv, "seeds": resolved["seeds"], "config": resolved["config"]}
        callbacks = build_callbacks(algo, cfg, out, model, demos, progress, meta)
        t1 = time.perf_counter()
        model.learn(total_timesteps=t.timesteps, callback=callbacks, tb_log_name=algo)
        wall = time.perf_counter() - t0
        _say(f"training: {model.num_timesteps} steps in {time.perf_counter() - t1:.1f} s")
        model.save(out / "final_model.zip")
    finally:
        if callbacks is not None:
            callbacks.close()
        env.close()
    resolved["wall_s"] = wall
    (out / "config.json").write_text(json.dumps(resolved, indent=2))
    figures, skipped = plot_run(out, algo)
    for why in skipped:
        _say(f"not written: {why}")
    ev = callbacks.evaluation
    steps_run = int(model.num_timesteps)
    return TrainResult(
        algo=algo,
        out=out,
        steps=steps_run,
        requested=t.timesteps,
        wall_s=wall,
        final_model=out / "final_model.zip",
        best_model=out / "best_model.zip" if ev.best_score is not None else None,
        best_score=ev.best_score,
        best_timesteps=ev.best_timesteps,
        evaluations=ev.evaluations,
        final_evaluated=ev.last_timesteps == steps_run,
        no_best_reason=_no_best_reason(ev, steps_run, cfg),
        episodes=callbacks.curves.rows,
        figures=tuple(figures),
        figures_skipped=tuple(skipped),
    )
