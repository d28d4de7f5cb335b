"""The learned controller: a thin adapter over a stable-baselines3 policy.

``act`` turns the :class:`Observation` into the policy's input with
:func:`suspension.task.observation.observation_vector` (the same function the
training env uses), calls ``model.predict(x, deterministic=True)`` and scales
the action by 37 deg. As in the env, the links are held at the rest pose while
the face is farther than the run's ``act_distance`` (the agent only ever acted
from there on) and once no face is ahead.

By default it loads the shipped policy ``policies/sac_step.zip`` (package data,
with ``sac_step.json`` recording the command, seed and configuration that made
it). ``policy=PATH`` loads any SB3 model of SAC, TD3, DDPG or PPO; the task
settings come from a ``<name>.json`` or a ``config.json`` beside it when there
is one. torch and stable-baselines3 are imported only when a policy is loaded.
A policy that is not the shipped one is labelled in results by its algorithm
and file (``ppo: runs/ppo/best_model.zip``), so a PPO model never reads as "sac".
A file that is not an SB3 model, or whose observation or action size does not
fit the task, is refused with :class:`PolicyLoadError` naming the file.

Faults (:mod:`suspension.controllers.monitor`). The adapter watches the links'
tracking and the IMU's health for the policy, which cannot. A link found
stuck is held at the angle measured when it was flagged, and the policy is
shown that angle for its encoder; one that does not follow but moves (limp,
or a biased encoder) is reported and left to the policy. While the IMU is
stale or implausible, the policy is shown the last trusted pitch and roll. A
non-finite action is never passed on: the last finite command is held.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from suspension.controllers.monitor import FaultMonitor, MonitorSettings
from suspension.controllers.residual import ActionHead, ActionSettings
from suspension.task.observation import (
    NO_OBSTACLE_DISTANCE,
    Observation,
    observation_mode,
    observation_size,
    observation_vector,
)
from suspension.task.rules import ACT_DISTANCE
from suspension.types import Array

SHIPPED_POLICY = "sac_step.zip"
"""File name of the shipped policy inside ``suspension/controllers/policies``."""


class PolicyLoadError(ValueError):
    """A policy file is missing, unreadable or not a stable-baselines3 model."""


def shipped_policy_path() -> Path:
    """Path of the shipped SAC policy."""
    return Path(str(resources.files("suspension.controllers") / "policies" / SHIPPED_POLICY))


def _algo_of(path: Path) -> str:
    """The algorithm from the policy class recorded in an SB3 zip (DDPG saves TD3's policy)."""
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError, OSError) as exc:
        raise PolicyLoadError(f"policy file {path} is not a stable-baselines3 model zip: {exc}") from exc
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for algo in ("sac", "tqc", "crossq", "td3", "ppo"):
        if f".{algo}." in module:
            return algo
    if module.endswith("common.policies"):  # PPO saves the generic ActorCriticPolicy
        return "ppo"
    if module == "suspension.training.rlpd":  # SAC's policy with LayerNorm critics (RLPD's)
        return "sac"
    raise PolicyLoadError(
        f"policy file {path}: unsupported policy class module {module!r} (SAC, TQC, CrossQ, TD3, DDPG or PPO)"
    )


def _task_settings(path: Path) -> dict[str, Any]:
    """The ``env`` section saved beside a policy, or ``{}``."""
    for meta in (path.with_suffix(".json"), path.parent / "config.json"):
        if meta.is_file():
            try:
                data = json.loads(meta.read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise PolicyLoadError(f"policy metadata {meta} is unreadable: {exc}") from exc
            env = data.get("config", data).get("env", {})
            if isinstance(env, dict):
                return env
    return {}


def sac_sources(
    policy: str | None = None, *, model: Any = None, action: ActionSettings | None = None, **kwargs: Any
) -> list[Path]:
    """The files :class:`SacController` reads with these options.

    The policy zip, the task settings' files beside it (each that exists: :func:`_task_settings` may read
    either), and for a residual policy its base controller's files. An already loaded ``model`` reads none.
    """
    if model is not None:
        return []
    path = Path(policy) if policy is not None else shipped_policy_path()
    files = [path, *(m for m in (path.with_suffix(".json"), path.parent / "config.json") if m.is_file())]
    if action is None:
        saved = _task_settings(path).get("action", {}) if path.is_file() else {}
        try:
            action = ActionSettings(**saved) if isinstance(saved, dict) else ActionSettings()
        except (TypeError, ValueError):
            return files  # the controller refuses it with its own message
    if action.form == "residual":
        from suspension.controllers.registry import sources

        files += sources(action.base)  # built with no options (ActionHead passes the monitor flag only)
    return files


def load_model(path: str | Path) -> Any:
    """Load an SB3 model (SAC, TD3, DDPG or PPO) on the CPU, with an error naming the file."""
    return _load(Path(path))[0]


def _load(p: Path) -> tuple[Any, str]:
    """The model in ``p`` and its algorithm's name (``ddpg`` for a DDPG zip)."""
    if not p.is_file():
        raise PolicyLoadError(f"policy file {p} not found")
    algo = _algo_of(p)
    import stable_baselines3 as sb3  # heavy (torch): only when a policy is loaded

    classes: dict[str, Any] = {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}
    if algo in ("tqc", "crossq"):
        import sb3_contrib

        classes.update(tqc=sb3_contrib.TQC, crossq=sb3_contrib.CrossQ)
    cls = classes[algo]
    try:
        model = cls.load(str(p), device="cpu")
    except Exception as exc:  # SB3 raises many types on a damaged zip
        raise PolicyLoadError(f"policy file {p} could not be loaded as {algo.upper()}: {exc}") from exc
    # DDPG is TD3 with one critic update per actor update and no target smoothing (how SB3 builds it).
    if algo == "td3" and getattr(model, "policy_delay", 0) == 1 and getattr(model, "target_noise_clip", 1.0) == 0.0:
        algo = "ddpg"
    return model, algo


class SacController:
    """Link targets from a trained policy, acting at every control step near the face."""

    name = "sac"
    actuation = "servo"

    def __init__(
        self,
        policy: str | None = None,
        *,
        model: Any = None,
        observation: str | None = None,
        act_distance: float | None = None,
        action: ActionSettings | None = None,
        monitor: bool = True,
        action_repeat: int | None = None,
    ) -> None:
        """Load the policy.

        Args:
            policy: Path of an SB3 model zip; default: the shipped SAC policy.
            model: An already loaded SB3 model (used instead of ``policy``; training's evaluation).
            observation: ``paper`` or ``full``; default: from the model's observation size.
            act_distance: Distance to the face at which the policy takes over, m;
                default: the saved task settings, else the env's default.
            action: The action's form and size (:mod:`suspension.controllers.residual`); default: the
                saved task settings, else absolute link targets.
            monitor: Fault detection and the safe behaviour (``False``: off, for comparison).
            action_repeat: Periods each v1 action is held for; default: the saved task settings, else 1.
        """
        # Bound once: act() runs every control step.
        self._to_input = observation_vector

        settings: dict[str, Any] = {}
        self.label = self.name
        if model is None:
            path = Path(policy) if policy is not None else shipped_policy_path()
            model, algo = _load(path)
            settings = _task_settings(path)
            self.policy_path: Path | None = path
            if policy is not None:
                self.label = f"{algo}: {path}"
        else:
            self.policy_path = None
        self.model = model
        if action is None:
            saved = settings.get("action", {})
            try:
                action = ActionSettings(**saved) if isinstance(saved, dict) else ActionSettings()
            except (TypeError, ValueError) as exc:
                raise PolicyLoadError(f"policy {self.policy_path}: invalid saved action settings: {exc}") from exc
        self.head = ActionHead(action, monitor=monitor)  # the kwargs reach a residual's base controller only
        shape = getattr(model.observation_space, "shape", None)
        n = int(shape[0]) - action.features if shape else -1
        if observation is None:
            observation = observation_mode(n)
            if observation is None:
                raise PolicyLoadError(
                    f"policy {self.policy_path}: observation size {n} fits no observation mode of the task "
                    f"(paper: {observation_size('paper')}, full: {observation_size('full')}, "
                    f"scaled: {observation_size('scaled')})"
                )
        elif observation_size(observation) != n:
            raise PolicyLoadError(f"policy {self.policy_path} takes {n} observations, not {observation!r}")
        action_shape = getattr(model.action_space, "shape", None)
        if action_shape != (action.size,):
            raise PolicyLoadError(
                f"policy {self.policy_path}: action shape {action_shape} does not fit the task's "
                f"{action.size} actions ({action.form}{', symmetric' if action.symmetric else ''})"
            )
        self.observation = observation
        self.act_distance = float(
            act_distance if act_distance is not None else settings.get("act_distance", ACT_DISTANCE)
        )
        self.action_repeat = int(action_repeat if action_repeat is not None else settings.get("action_repeat", 1))
        self.monitor = FaultMonitor(MonitorSettings(enabled=monitor))
        self._trusted: tuple[float, float] = (0.0, 0.0)
        self._acting = False
        self._period = 0
        self._held: Array | None = None

    def reset(self, *, seed: int | None = None) -> None:
        """Deterministic policy: the fault monitor and a residual's base controller are reset."""
        self.head.reset(seed=seed)
        self.monitor.reset()
        self._trusted = (0.0, 0.0)
        self._acting = False
        self._period = 0
        self._held = None

    def act(self, obs: Observation) -> Array | None:
        """Far from the face the rest pose (or a residual's base command), else the policy's deterministic action."""
        # The base controller sees what it would see on its own (it has its own fault monitor), every step.
        base = self.head.observe(obs)
        mon = self.monitor
        mon.observe(obs)
        obs = mon.clean(obs)
        if self.observation == "scaled":
            # Version 1's rule, as in its env: the policy takes over at act_distance and keeps acting to the end,
            # deciding every action_repeat periods and holding its targets in between.
            self._acting = self._acting or obs.distance <= self.act_distance
            if not self._acting:
                return mon.command(base, obs)
            self._period += 1
            if self._held is not None and (self._period - 1) % self.action_repeat:
                return mon.command(self._held.copy(), obs)
        elif obs.distance > self.act_distance or obs.distance >= NO_OBSTACLE_DISTANCE:
            return mon.command(base, obs)
        if mon.imu_trusted:
            self._trusted = (obs.pitch, obs.roll)
        if mon.held or not mon.imu_trusted:
            links = np.array(obs.link_angles, dtype=float)
            for i, angle in mon.held.items():
                links[i] = angle
            pitch, roll = (obs.pitch, obs.roll) if mon.imu_trusted else self._trusted
            obs = dataclasses.replace(obs, pitch=pitch, roll=roll, link_angles=links)
        x = self._to_input(obs, self.observation, self.head.last)
        f = self.head.features()
        action, _ = self.model.predict(np.concatenate([x, f]) if f.size else x, deterministic=True)
        a = np.asarray(action, dtype=float)
        targets = self.head.targets(a) if np.all(np.isfinite(a)) else None
        self._held = targets
        return mon.command(targets, obs)
