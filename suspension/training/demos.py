"""Learning from demonstrations: another controller's episodes in the replay buffer, and behaviour cloning.

An off-policy learner (SAC, TD3, DDPG) can start from a registered controller's
experience instead of from scratch:

1. ``demo_episodes`` episodes of ``demo_controller`` (e.g. ``pid``) run in the
   training task itself, on the vectorised envs' own settings (step heights drawn
   from the training range, noise seeds from :data:`DEMO_SEED` up, never the
   evaluation seeds). Each transition, with the task's own reward, goes into the
   learner's replay buffer, so the critic sees what a good climb is worth.
2. ``bc_steps`` gradient steps fit the actor's deterministic action to the
   demonstrator's (mean squared error, the actor's own optimiser), so the first
   rollouts already climb; reinforcement learning then improves on the
   demonstrator with the task's reward.
3. ``bc_interleave`` cloning steps after every rollout, decaying to zero over
   ``bc_decay_steps``, keep the actor near the demonstrations while the critic
   is still wrong about actions it has not seen (without it, the first actor
   updates of SAC wipe the cloned behaviour out: measured, the periodic
   evaluation went from crossing every height to crossing none within 5,000
   steps). A separate buffer holds the demonstrations for this.

The demonstrator sees the same :class:`~suspension.controllers.base.Observation`
the harness gives it; its link targets become actions by dividing by 37 deg
(clipped to [-1, 1]; a symmetric action takes the mean of each left/right pair).
With a curriculum the demonstrations visit its training worlds at every level
(:func:`demo_options`). With ``demo_ratio`` the demonstrations stay in a buffer of
their own and make up that fraction of every gradient batch (RLPD's symmetric
sampling, :mod:`suspension.training.rlpd`). PPO, being on-policy, has no replay
buffer and ignores these settings.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from suspension.controllers.base import LINK_LIMIT

DEMO_SEED = 20_000
"""First env seed of the demonstration episodes."""


def demo_options(cfg: Any, episode: int) -> dict[str, Any]:
    """The reset options of demonstration ``episode``: with a curriculum, its worlds at every level in turn.

    With ``env.curriculum`` on, episode ``k`` is the curriculum's world ``k mod worlds`` at level
    ``(k div worlds) mod levels``: the first ``worlds`` episodes at the lowest step, the next at the
    one above, ..., so that ``worlds x levels`` episodes show every training world at every height the
    learner will meet (training seeds only). Without one the env draws both from its seeded generator
    (empty options), as for a training episode.
    """
    cur = cfg.env.curriculum
    if not cur.enabled:
        return {}
    level = (episode // cur.worlds) % cur.levels
    return {"episode_seed": cur.first_seed + episode % cur.worlds, "height": cur.height(level)}


def demo_action(command: Any, action: Any) -> np.ndarray[Any, np.dtype[np.float32]]:
    """The normalised absolute action whose link targets are the demonstrator's ``command`` (rad, paper order).

    ``u = 37 deg x a`` inverted and clipped to [-1, 1]; a ``symmetric`` action (``[rear, front]``) takes the
    mean of the left and right link of each pair (equal on a step square to the path).
    """
    a = np.clip(np.asarray(command, dtype=float) / LINK_LIMIT, -1.0, 1.0)
    if action.symmetric:
        a = np.array([a[0:2].mean(), a[2:4].mean()])
    return a.astype(np.float32)


def run_demos(cfg: Any) -> tuple[list[tuple[Any, ...]], dict[str, float]]:
    """Run the demonstrator in the training task: its transitions and their counts (the env's own reward).

    Returns:
        The transitions ``(obs, next_obs, action, reward, done, info)`` in order, and the counts and means
        (episodes, transitions, crossed, mean peak pitch over the episodes).
    """
    from suspension.controllers import make
    from suspension.envs import make_env
    from suspension.settings import to_dict

    kwargs = to_dict(cfg.env)
    kwargs["pool"] = 0  # each demonstrated (world, height) is run once: nothing to restore
    env = make_env(kwargs)
    ctrl = make(cfg.train.demo_controller)
    rows: list[tuple[Any, ...]] = []
    crossed = 0
    peaks: list[float] = []
    for ep in range(cfg.train.demo_episodes):
        options = demo_options(cfg, ep)
        obs, _ = env.reset(seed=DEMO_SEED + ep, options=options or None)
        ctrl.reset(seed=DEMO_SEED + ep)
        while True:
            target = ctrl.act(env.unwrapped.loop.observation())  # type: ignore[attr-defined]
            action = demo_action(np.zeros(4) if target is None else target, cfg.env.action)
            nxt, reward, term, trunc, info = env.step(action)
            timeout = {"TimeLimit.truncated": trunc and not term}
            rows.append((obs, nxt, action, float(reward), float(term or trunc), timeout))
            obs = nxt
            if term or trunc:
                crossed += int(info.get("outcome") == "crossed")
                peaks.append(float(info.get("peak_pitch_deg", np.nan)))
                break
    env.close()
    stats = {
        "episodes": float(cfg.train.demo_episodes),
        "transitions": float(len(rows)),
        "crossed": float(crossed),
        "mean_peak_pitch_deg": float(np.mean(peaks)) if peaks else float("nan"),
    }
    return rows, stats


def fill(buffers: list[Any], rows: list[tuple[Any, ...]]) -> int:
    """Add the transitions to each buffer, ``n_envs`` per row (any order is a valid replay); how many went in."""
    n = buffers[0].n_envs
    usable = len(rows) - len(rows) % n
    for k in range(0, usable, n):
        chunk = rows[k : k + n]
        for buf in buffers:
            buf.add(
                np.stack([c[0] for c in chunk]),
                np.stack([c[1] for c in chunk]),
                np.stack([c[2] for c in chunk]),
                np.array([c[3] for c in chunk], np.float32),
                np.array([c[4] for c in chunk], np.float32),
                [c[5] for c in chunk],
            )
    return usable


def collect(model: Any, cfg: Any, buffers: list[Any] | None = None) -> dict[str, float]:
    """Run the demonstrator in the task and add every transition to ``model.replay_buffer`` (or ``buffers``).

    Args:
        model: The SB3 off-policy model.
        cfg: The run configuration (``cfg.train.demo_*`` and the task ``cfg.env``).
        buffers: Replay buffers to fill (default: the model's own).

    Returns:
        Counts and means of the demonstrations (episodes, transitions stored, crossed, mean peak pitch).
    """
    rows, stats = run_demos(cfg)
    stats["transitions"] = float(fill(buffers or [model.replay_buffer], rows))
    return stats


def demo_buffer(model: Any, size: int) -> Any:
    """An empty replay buffer like the model's, to keep the demonstrations apart."""
    from stable_baselines3.common.buffers import ReplayBuffer

    rb = model.replay_buffer
    return ReplayBuffer(
        size, model.observation_space, model.action_space, device="cpu", n_envs=rb.n_envs, optimize_memory_usage=False
    )


def behaviour_clone(model: Any, steps: int, batch_size: int, buffer: Any = None) -> float:
    """Fit the actor's deterministic action to a buffer's actions (default: the model's); returns the last loss."""
    import torch as th

    actor = model.actor
    source = buffer if buffer is not None else model.replay_buffer
    loss_value = float("nan")
    for _ in range(steps):
        batch = source.sample(batch_size)
        pred = actor(batch.observations, deterministic=True) if _is_sac(model) else actor(batch.observations)
        loss = th.nn.functional.mse_loss(pred, batch.actions)
        actor.optimizer.zero_grad()
        loss.backward()
        actor.optimizer.step()
        loss_value = float(loss.item())
    if hasattr(model, "actor_target"):
        model.actor_target.load_state_dict(actor.state_dict())
    return loss_value


def _is_sac(model: Any) -> bool:
    return type(model).__name__ == "SAC"
