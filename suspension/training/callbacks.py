"""The training run's callbacks, one job each, in the shape of stable-baselines3's ``EvalCallback``.

:func:`suspension.training.train.train` composes them in a
:class:`~stable_baselines3.common.callbacks.CallbackList`, in this order (the
order in which they act on each step):

1. :class:`ActorFreeze`: the actor takes no gradient for the first
   ``actor_freeze_steps`` steps (off-policy only);
2. :class:`CurveLogger`: one ``curves.csv`` row per finished episode;
3. :class:`ProgressBar`: a tqdm bar on stderr whose total is the steps the
   algorithm will actually run (:func:`planned_timesteps`), labelled while an
   evaluation runs, its remaining time estimated from training steps only
   (:class:`TrainingPace`);
4. :class:`EveryTimesteps` (``LOG_EVERY``) of :class:`LossLogger`: ``losses.csv``;
5. :class:`EveryTimesteps` (``eval_freq``) of :class:`HarnessEval`: the periodic
   evaluation in the harness, ``evaluations.csv``, ``best_model.zip``;
6. :class:`InterleavedCloning`: behaviour-cloning steps after each rollout.

The steps SB3 runs for ``total_timesteps`` are whole rollouts of ``c`` steps,
``c = n_steps * n_envs`` (PPO) or ``c = train_freq * n_envs`` (off-policy)::

    T = ceil(total_timesteps / c) * c

This module imports stable-baselines3 (and so torch) at import time: import it
inside functions.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EventCallback

LOSS_KEYS = ("actor_loss", "critic_loss", "ent_coef", "policy_gradient_loss", "value_loss")
"""SB3 logger keys (under ``train/``) written to ``losses.csv``."""


def rollout_steps(model: Any) -> int | None:
    """Environment steps of one rollout, summed over the envs (None: counted in episodes, not known ahead).

    Args:
        model: An SB3 model (on-policy: rollouts of ``n_steps`` per env; off-policy: ``train_freq``).
    """
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.type_aliases import TrainFrequencyUnit

    # Not hasattr(model, "n_steps"): off-policy models have one too (their n-step returns).
    if isinstance(model, OnPolicyAlgorithm):
        return int(model.n_steps) * int(model.n_envs)
    freq = getattr(model, "train_freq", None)
    if freq is not None and freq.unit == TrainFrequencyUnit.STEP:
        return int(freq.frequency) * int(model.n_envs)
    return None


def planned_timesteps(model: Any, total: int) -> int:
    """The environment steps ``model.learn(total)`` will run: ``total`` rounded up to whole rollouts.

    Args:
        model: An SB3 model.
        total: The requested ``total_timesteps``.

    Returns:
        The steps run; ``total`` itself when a rollout is counted in episodes.
    """
    chunk = rollout_steps(model)
    return total if chunk is None else math.ceil(total / chunk) * chunk


class EveryTimesteps(EventCallback):
    """Call ``callback`` at the first step at or past each multiple of ``n_steps`` (and the first step: ``at_start``).

    SB3's ``EveryNTimesteps`` counts the next period from the step it fired at, so with
    ``n_envs = 2`` and an odd period its triggers drift off the grid; this one stays on it
    (the schedule every earlier run used, hence the same evaluation timesteps).
    """

    def __init__(self, n_steps: int, callback: BaseCallback, at_start: bool = False) -> None:
        super().__init__(callback)
        if n_steps < 1:
            raise ValueError(f"n_steps={n_steps} is out of range: at least 1")
        self.n_steps = n_steps
        self.next_trigger = 0 if at_start else n_steps
        """Steps at or past which the next call fires (0: the first step, before any update)."""

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_trigger:
            self.next_trigger += self.n_steps
            return self._on_event()
        return True

    def _on_training_end(self) -> None:
        if self.callback is not None:
            self.callback.on_training_end()


class _CsvCallback(BaseCallback):
    """A callback owning one CSV file, opened at training start and closed at its end (or by :meth:`close`)."""

    def __init__(self, path: Path, header: list[str]) -> None:
        super().__init__()
        self.path = path
        self.header = header
        self._fh: IO[str] | None = None
        self._writer: Any = None
        self.t0 = time.perf_counter()
        self.rows = 0

    def _init_callback(self) -> None:
        self._fh = self.path.open("w", newline="")
        self._writer = csv.writer(self._fh)
        self._writer.writerow(self.header)
        self.t0 = time.perf_counter()

    def write(self, row: list[Any]) -> None:
        """Append one row and flush (a crashed run keeps what it logged)."""
        assert self._fh is not None, "write() before the callback was initialised"
        self._writer.writerow(row)
        self._fh.flush()
        self.rows += 1

    def wall(self) -> float:
        """Seconds since training started, rounded as the CSVs store it."""
        return round(time.perf_counter() - self.t0, 2)

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def _on_training_end(self) -> None:
        self.close()


class CurveLogger(_CsvCallback):
    """``curves.csv``: per finished episode, timesteps, wall time, reward, length, outcome, peak pitch, height."""

    def __init__(self, path: Path, recent: int = 20) -> None:
        super().__init__(path, ["timesteps", "wall_s", "reward", "length", "outcome", "peak_pitch_deg", "height"])
        self.recent: list[bool] = []
        self._keep = recent

    def crossing_rate(self) -> float | None:
        """Fraction of the last ``recent`` episodes that crossed (None before the first episode)."""
        return float(np.mean(self.recent)) if self.recent else None

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            ep = info.get("episode")
            if ep is None:
                continue
            self.write(
                [
                    self.num_timesteps,
                    self.wall(),
                    ep["r"],
                    ep["l"],
                    info.get("outcome", ""),
                    info.get("peak_pitch_deg", ""),
                    info.get("height", ""),
                ]
            )
            self.recent = [*self.recent, info.get("outcome") == "crossed"][-self._keep :]
        return True


class LossLogger(_CsvCallback):
    """``losses.csv``: the latest training losses, each time it is called and once at the end of training."""

    def __init__(self, path: Path) -> None:
        super().__init__(path, ["timesteps", "actor_loss", "critic_loss", "ent_coef", "policy_loss", "value_loss"])

    def log(self) -> None:
        """Write the logger's current losses, if the algorithm has trained yet."""
        v = self.model.logger.name_to_value
        if any(f"train/{k}" in v for k in LOSS_KEYS):
            self.write([self.model.num_timesteps, *(v.get(f"train/{k}", "") for k in LOSS_KEYS)])

    def _on_step(self) -> bool:
        self.log()
        return True

    def _on_training_end(self) -> None:
        if self._fh is not None:
            self.log()
        self.close()


class ActorFreeze(BaseCallback):
    """No actor gradient for the first ``steps`` environment steps (the actor unfreezes past them)."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = steps
        self.frozen = False

    def _on_training_start(self) -> None:
        self.frozen = self.steps > 0 and hasattr(self.model, "actor")
        if self.frozen:
            self.model.actor.requires_grad_(False)  # type: ignore[attr-defined]

    def _on_step(self) -> bool:
        if self.frozen and self.num_timesteps > self.steps:
            self.model.actor.requires_grad_(True)  # type: ignore[attr-defined]
            self.frozen = False
        return True


class InterleavedCloning(BaseCallback):
    """``steps`` behaviour-cloning steps on ``demos`` after every rollout, decaying linearly to 0 by ``decay_steps``.

    Nothing while ``freeze`` holds the actor (cloning a frozen actor would move it anyway).
    """

    def __init__(
        self, steps: int, batch_size: int, demos: Any, decay_steps: int = 0, freeze: ActorFreeze | None = None
    ) -> None:
        super().__init__()
        self.steps = steps
        self.batch_size = batch_size
        self.demos = demos
        self.decay_steps = decay_steps
        self.freeze = freeze
        self.calls = 0

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if self.freeze is not None and self.freeze.frozen:
            return
        k = self.steps
        if self.decay_steps:
            k = round(k * max(0.0, 1.0 - self.num_timesteps / self.decay_steps))
        if k > 0:
            from suspension.training.demos import behaviour_clone

            behaviour_clone(self.model, k, self.batch_size, self.demos)
            self.calls += 1


class HarnessEval(_CsvCallback):
    """The periodic evaluation (SB3's ``EvalCallback`` with the harness as evaluator); keeps the best model.

    Each call runs ``evaluate(model)`` (rows with ``height``, ``crossed``, ``peak_pitch_deg``),
    scores it with ``score``, writes an ``evaluations.csv`` row and the tensorboard scalars, and
    saves ``best_model.zip`` and ``best_model.json`` on a new best score. While ``freeze`` holds
    the actor the policy is the cloned demonstrator, not the learner's work: it is evaluated and
    logged, never kept as the best model.
    """

    def __init__(
        self,
        out: Path,
        evaluate: Callable[[Any], list[dict[str, Any]]],
        score: Callable[[list[dict[str, Any]]], float],
        meta: dict[str, Any],
        freeze: ActorFreeze | None = None,
        what: str = "evaluating",
    ) -> None:
        super().__init__(
            out / "evaluations.csv",
            ["timesteps", "wall_s", "score", "n_crossed", "worst_peak_pitch_deg", "heights_crossed"],
        )
        self.out = out
        self.evaluate = evaluate
        self.score = score
        self.meta = meta
        self.freeze = freeze
        self.best_score: float | None = None
        """Best score kept so far (None: no model kept yet)."""
        self.best_timesteps: int | None = None
        self.last_timesteps: int | None = None
        """Steps of the latest evaluation (None: none yet)."""
        self.frozen_evals = 0
        """Evaluations made while the actor was frozen (never kept)."""
        self.what = what
        """What an evaluation does, in words (the progress bar's label while one runs)."""
        self._watchers: list[Any] = []

    def watch(self, watcher: Any) -> None:
        """Tell ``watcher`` of each evaluation: ``evaluation_started(what)``, then ``evaluation_ended(seconds)``."""
        self._watchers.append(watcher)

    @property
    def evaluations(self) -> int:
        """Evaluations run so far."""
        return self.rows

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        self.last_timesteps = n
        for w in self._watchers:
            w.evaluation_started(self.what)
        t0 = time.perf_counter()
        try:
            rows = self.evaluate(self.model)
        finally:
            for w in self._watchers:
                w.evaluation_ended(time.perf_counter() - t0)
        score = self.score(rows)
        crossed = [r for r in rows if r["crossed"]]
        worst = max((r["peak_pitch_deg"] for r in crossed), default=float("nan"))
        self.write(
            [
                n,
                self.wall(),
                round(score, 3),
                len(crossed),
                round(worst, 3),
                " ".join(f"{r['height']:.3f}" for r in crossed),
            ]
        )
        self.logger.record("eval/score", score)
        self.logger.record("eval/n_crossed", len(crossed))
        if self.freeze is not None and self.freeze.frozen:
            self.frozen_evals += 1
        elif self.best_score is None or score > self.best_score:
            self.best_score = score
            self.best_timesteps = n
            self.model.save(self.out / "best_model.zip")
            record = {"timesteps": n, "wall_s": self.wall(), "score": score, "evaluation": rows, **self.meta}
            (self.out / "best_model.json").write_text(json.dumps(record, indent=2))
        return True


class TrainingPace:
    """Steps per second of training alone and the evaluations' durations: the progress bar's remaining time.

    tqdm's own rate counts every second since the start, the periodic evaluations' too: the first evaluation
    (at the first step, 33 s with no step taken) made its first estimate 1:28:30 for a 35 s run. Here the
    seconds spent evaluating are left out of the pace, an exponential moving average (like tqdm's) over
    samples of at least ``min_seconds`` of training; the remaining time is the steps left at that pace plus the
    evaluations left at their mean duration (:meth:`remaining`).

    Args:
        smoothing: Weight of the newest sample in the moving average (tqdm's default, 0.3).
        min_seconds: Training seconds a sample spans at least (none before: no estimate).
    """

    def __init__(self, smoothing: float = 0.3, min_seconds: float = 1.0) -> None:
        self.smoothing = smoothing
        self.min_seconds = min_seconds
        self.steps = 0
        """Steps at the latest :meth:`step`."""
        self.train_s = 0.0
        """Seconds of training so far, evaluations left out."""
        self.evaluations: list[float] = []
        """Seconds of each evaluation so far."""
        self.rate: float | None = None
        """Steps per second of training (None: not a sample's worth of training yet)."""
        self._last: float | None = None
        self._evaluating = 0.0
        self._mark = (0, 0.0)

    def start(self, t: float) -> None:
        """Training starts at time ``t`` (seconds, any clock the other calls use)."""
        self._last = t

    def evaluated(self, seconds: float) -> None:
        """An evaluation took ``seconds`` since the latest :meth:`step` (left out of the training time)."""
        self.evaluations.append(seconds)
        self._evaluating += seconds

    def step(self, n: int, t: float) -> None:
        """``n`` steps done at time ``t``."""
        if self._last is None:
            self._last = t
        self.train_s += max(0.0, t - self._last - self._evaluating)
        self._last, self._evaluating, self.steps = t, 0.0, n
        n0, s0 = self._mark
        if self.train_s - s0 >= self.min_seconds and n > n0:
            r = (n - n0) / (self.train_s - s0)
            self.rate = r if self.rate is None else self.smoothing * r + (1.0 - self.smoothing) * self.rate
            self._mark = (n, self.train_s)

    def remaining(self, total: int, evaluations_left: int = 0) -> float | None:
        """Seconds left: ``total - steps`` at :attr:`rate`, plus ``evaluations_left`` at their mean duration.

        None before a rate is known. Before any evaluation was timed the evaluations left count nothing.
        """
        if self.rate is None:
            return None
        per_eval = sum(self.evaluations) / len(self.evaluations) if self.evaluations else 0.0
        return max(0, total - self.steps) / self.rate + evaluations_left * per_eval


def evaluations_left(schedule: EveryTimesteps | None, total: int) -> int:
    """Evaluations still to run of ``schedule`` (an :class:`EveryTimesteps`) by step ``total``."""
    if schedule is None or schedule.next_trigger > total:
        return 0
    return (total - schedule.next_trigger) // schedule.n_steps + 1


class ProgressBar(BaseCallback):
    """A tqdm bar on stderr from 0 to the steps the algorithm will run, ending exactly there.

    Its postfix, refreshed every ``postfix_every`` steps, shows the recent crossing rate and,
    once an evaluation kept a model, the best score. While an evaluation runs the bar says so
    (``sac training [evaluating 20 validation worlds]``); its rate and remaining time are the
    training's own (:class:`TrainingPace`), with the evaluations of ``schedule`` still to run
    added at their mean duration.
    """

    def __init__(
        self,
        total: int,
        desc: str,
        curves: CurveLogger | None = None,
        evaluation: HarnessEval | None = None,
        postfix_every: int = 500,
        file: IO[str] | None = None,
        disable: bool = False,
        schedule: EveryTimesteps | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        super().__init__()
        self.total = total
        self.desc = desc
        self.curves = curves
        self.evaluation = evaluation
        self.postfix_every = postfix_every
        self.file = file
        self.disable = disable
        """No bar (a worker process of a several-seed run: the parent reports per seed)."""
        self.schedule = schedule
        """The periodic evaluation's trigger (None: no evaluation counted in the remaining time)."""
        self.clock = clock
        self.pace = TrainingPace()
        self.bar: Any = None
        self._next_postfix = postfix_every

    def _format(self, d: dict[str, Any]) -> dict[str, Any]:
        """The bar's format fields and two of its own: ``pace``, the training's rate, and ``left``, the time left."""
        from tqdm import tqdm

        left = self.pace.remaining(self.total, evaluations_left(self.schedule, self.total))
        r = self.pace.rate
        pace = "?step/s" if not r else f"{r:5.2f}step/s" if r >= 1 else f"{1 / r:5.2f}s/step"
        return {**d, "pace": pace, "left": "?" if left is None else tqdm.format_interval(left)}

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        owner = self

        class _Bar(tqdm):  # type: ignore[type-arg]
            @property
            def format_dict(self) -> dict[str, Any]:
                return owner._format(dict(super().format_dict))

        self.pace.start(self.clock())
        self.bar = _Bar(
            total=self.total,
            desc=self.desc,
            unit="step",
            file=self.file or sys.stderr,
            mininterval=2.0,
            disable=self.disable,
            bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{left}, {pace}{postfix}]",
        )

    def evaluation_started(self, what: str) -> None:
        """Label the bar while an evaluation runs (shown at once)."""
        if self.bar is not None:
            self.bar.set_description(f"{self.desc} [{what}]", refresh=True)

    def evaluation_ended(self, seconds: float) -> None:
        """The evaluation took ``seconds``: out of the training's pace, into the evaluations' mean."""
        self.pace.evaluated(seconds)
        if self.bar is not None:
            self.bar.set_description(self.desc, refresh=False)

    def _on_step(self) -> bool:
        n = self.num_timesteps
        self.pace.step(n, self.clock())
        self.bar.update(n - self.bar.n)
        if n >= self._next_postfix:
            self._next_postfix += self.postfix_every
            post: dict[str, str] = {}
            rate = self.curves.crossing_rate() if self.curves else None
            if rate is not None:
                post["cross"] = f"{rate:.2f}"
            if self.evaluation is not None and self.evaluation.best_score is not None:
                post["best"] = f"{self.evaluation.best_score:.1f}"
            if post:
                self.bar.set_postfix(post)
        return True

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        """Close the bar (idempotent)."""
        if self.bar is not None:
            self.bar.refresh()
            self.bar.close()
            self.bar = None


class TrainingCallbacks(CallbackList):
    """The run's callbacks, with :meth:`close` to release their files and the bar on an interrupt.

    Args:
        callbacks: The chain, in the order they act.
        curves: The chain's curve logger.
        evaluation: The chain's periodic evaluation.
        bar: The chain's progress bar.
    """

    def __init__(
        self, callbacks: list[BaseCallback], *, curves: CurveLogger, evaluation: HarnessEval, bar: ProgressBar
    ) -> None:
        super().__init__(callbacks)
        self.curves = curves
        self.evaluation = evaluation
        self.bar = bar

    def close(self) -> None:
        """Close every file and the progress bar (idempotent; for runs that end by an exception)."""
        stack: list[Any] = list(self.callbacks)
        while stack:
            cb = stack.pop()
            if isinstance(cb, EventCallback) and cb.callback is not None:
                stack.append(cb.callback)
            close = getattr(cb, "close", None)
            if close is not None:
                close()
