"""Training configuration: per-algorithm hyperparameters, the task and the run, from YAML.

Each ``configs/<algo>.yaml`` has three sections, loaded into frozen dataclasses
with :func:`suspension.settings.load_yaml` (an unknown key is an error):

* ``algo``: the stable-baselines3 (and sb3-contrib) hyperparameters (:class:`SacHyper`,
  :class:`TqcHyper`, :class:`CrossqHyper`, :class:`Td3Hyper`, :class:`DdpgHyper`, :class:`PpoHyper`);
* ``env``: the task (:class:`~suspension.envs.step_traversal.EnvSettings`);
* ``train``: timesteps, vectorisation and evaluation (:class:`TrainSettings`).

Command-line flags override single fields; the resolved result is written
beside the run as ``config.json``.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from suspension.envs.step_traversal import EnvSettings
from suspension.settings import SettingsError, check_choice, check_range, load_yaml, to_dict

ALGOS = ("sac", "tqc", "crossq", "td3", "ddpg", "ppo")
LR_SCHEDULES = ("constant", "linear")
"""Learning-rate schedules of the SAC family (:attr:`SacHyper.lr_schedule`)."""


_KINDS: dict[Any, tuple[tuple[type, ...], str]] = {
    bool: ((bool,), "true or false"),
    int: ((int,), "an integer"),
    float: ((int, float), "a number"),
    str: ((str,), "a string"),
}


def _check_types(obj: Any) -> None:
    """Raise :class:`SettingsError` for a field whose YAML value has the wrong type (``5`` for a list, ...)."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value, hint = getattr(obj, f.name), hints[f.name]
        if typing.get_origin(hint) is tuple:
            if not isinstance(value, tuple):
                raise SettingsError(f"{f.name}={value!r} is not valid: expected a list")
            continue
        kinds, what = _KINDS.get(hint, ((object,), ""))
        # bool is an int in Python, never a number in a settings file.
        if not isinstance(value, kinds) or (hint is not bool and isinstance(value, bool)):
            raise SettingsError(f"{f.name}={value!r} is not valid: expected {what}")


def _check_common(h: Any) -> None:
    _check_types(h)
    check_range("learning rate", h.learning_rate, 1e-6, 1.0)
    check_range("gamma", h.gamma, 0.0, 1.0)
    check_range("batch size", h.batch_size, 1, 1_000_000)
    if not h.net_arch or any(not isinstance(n, int) or n < 1 for n in h.net_arch):
        raise SettingsError(f"net_arch={h.net_arch!r} is not valid: a list of positive layer widths")


def _ent_coef_text(value: Any) -> Any:
    """A bare number (``ent_coef: 0.1``) as its text; anything else as it is (checked by the types)."""
    return str(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else value


def _check_ent_coef(value: str) -> None:
    if not value.startswith("auto"):
        try:
            check_range("ent_coef", float(value), 0.0, 100.0)
        except ValueError:
            raise SettingsError(f"ent_coef={value!r} is not valid: 'auto', 'auto_<x>' or a number") from None


@dataclass(frozen=True)
class SacHyper:
    """Soft Actor-Critic hyperparameters (stable-baselines3 names)."""

    learning_rate: float = 1e-3
    """Adam learning rate of actor, critics and temperature."""
    lr_schedule: str = "constant"
    """``constant``, or ``linear``: the rate falls in proportion to the steps left, from ``learning_rate`` at
    the first update to 0 at the last (SB3's progress schedule; rl-zoo's ``lin_``), so that the policy settles
    on what it learned instead of moving by full steps until the run stops."""
    actor_learning_rate: float = 0.0
    """The actor's own rate during reinforcement learning (0: ``learning_rate``): a smaller one fine-tunes a
    cloned actor by small steps while the critics still learn at ``learning_rate``."""
    buffer_size: int = 300_000
    """Replay buffer capacity, transitions."""
    learning_starts: int = 2_000
    """Transitions of uniform random actions before learning."""
    batch_size: int = 256
    """Minibatch size."""
    tau: float = 0.01
    """Target-network Polyak coefficient."""
    gamma: float = 0.99
    """Discount factor."""
    train_freq: int = 1
    """Vectorised env steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    ent_coef: str = "auto"
    """Entropy coefficient: ``auto`` (learned), ``auto_<init>`` or a number."""
    net_arch: tuple[int, ...] = (128, 128)
    """Hidden layer widths of actor and critics."""
    use_sde: bool = True
    """Generalised state-dependent exploration: the noise is a function of the state, fixed for a
    rollout of ``train_freq`` steps, so exploration holds a pose instead of averaging 50 Hz jitter away."""
    sde_sample_freq: int = -1
    """Steps between fresh gSDE noise matrices (-1: once per rollout)."""
    use_sde_at_warmup: bool = True
    """Explore with gSDE instead of uniform random actions before ``learning_starts``."""
    critic_layer_norm: bool = False
    """A LayerNorm after every hidden layer of the critics (RLPD's, :mod:`suspension.training.rlpd`): bounds
    their extrapolation beyond the data, for runs that learn beside demonstrations. SAC only."""

    def __post_init__(self) -> None:
        # A bare number in the YAML (ent_coef: 0.1) means that fixed coefficient.
        object.__setattr__(self, "ent_coef", _ent_coef_text(self.ent_coef))
        _check_common(self)
        check_choice("lr_schedule", self.lr_schedule, LR_SCHEDULES)
        if self.actor_learning_rate:
            check_range("actor learning rate", self.actor_learning_rate, 1e-7, 1.0)
        check_range("tau", self.tau, 0.0, 1.0)
        check_range("sde sample freq", self.sde_sample_freq, -1, 100_000)
        check_range("learning starts", self.learning_starts, 0, 10_000_000)
        check_range("buffer size", self.buffer_size, 1, 100_000_000)
        check_range("train freq", self.train_freq, 1, 100_000)
        check_range("gradient steps", self.gradient_steps, 1, 100_000)
        _check_ent_coef(self.ent_coef)


@dataclass(frozen=True)
class TqcHyper(SacHyper):
    """Truncated Quantile Critics (sb3-contrib's ``TQC``): SAC's settings plus its distributional critics."""

    n_quantiles: int = 25
    """Quantiles per critic."""
    n_critics: int = 2
    """Critic networks."""
    top_quantiles_to_drop_per_net: int = 2
    """Highest quantiles of each critic dropped from the target (the overestimation control)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.critic_layer_norm:
            raise SettingsError("critic_layer_norm: SAC's critics only; TQC's quantile critics have no such setting")
        check_range("n_quantiles", self.n_quantiles, 1, 1000)
        check_range("n_critics", self.n_critics, 1, 20)
        check_range("top quantiles to drop per net", self.top_quantiles_to_drop_per_net, 0, self.n_quantiles - 1)


@dataclass(frozen=True)
class CrossqHyper:
    """CrossQ (sb3-contrib's ``CrossQ``): SAC without target networks, batch-normalised critics."""

    learning_rate: float = 1e-3
    """Adam learning rate of actor, critics and temperature."""
    buffer_size: int = 300_000
    """Replay buffer capacity, transitions."""
    learning_starts: int = 2_000
    """Transitions of uniform random actions before learning."""
    batch_size: int = 256
    """Minibatch size."""
    gamma: float = 0.99
    """Discount factor."""
    train_freq: int = 1
    """Vectorised env steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    ent_coef: str = "auto"
    """Entropy coefficient: ``auto`` (learned), ``auto_<init>`` or a number."""
    net_arch: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the actor."""
    critic_arch: tuple[int, ...] = (512, 512)
    """Hidden layer widths of the critics (CrossQ's critics are wider than the actor)."""
    policy_delay: int = 3
    """Critic updates per actor update."""
    renorm_warmup_steps: int = 5_000
    """Gradient steps before the batch renormalisation uses its running statistics (sb3-contrib's 100k is
    set for a million-step budget)."""
    batch_norm_momentum: float = 0.01
    """Momentum of the batch renormalisation's running statistics."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "ent_coef", _ent_coef_text(self.ent_coef))
        _check_common(self)
        if not self.critic_arch or any(not isinstance(n, int) or n < 1 for n in self.critic_arch):
            raise SettingsError(f"critic_arch={self.critic_arch!r} is not valid: a list of positive layer widths")
        check_range("learning starts", self.learning_starts, 0, 10_000_000)
        check_range("buffer size", self.buffer_size, 1, 100_000_000)
        check_range("train freq", self.train_freq, 1, 100_000)
        check_range("gradient steps", self.gradient_steps, 1, 100_000)
        check_range("policy delay", self.policy_delay, 1, 100)
        check_range("renorm warmup steps", self.renorm_warmup_steps, 0, 100_000_000)
        check_range("batch norm momentum", self.batch_norm_momentum, 0.0, 1.0)
        _check_ent_coef(self.ent_coef)


@dataclass(frozen=True)
class Td3Hyper:
    """TD3 hyperparameters (stable-baselines3 names)."""

    learning_rate: float = 1e-3
    """Adam learning rate."""
    buffer_size: int = 300_000
    """Replay buffer capacity, transitions."""
    learning_starts: int = 2_000
    """Transitions of uniform random actions before learning."""
    batch_size: int = 256
    """Minibatch size."""
    tau: float = 0.005
    """Target-network Polyak coefficient."""
    gamma: float = 0.99
    """Discount factor."""
    train_freq: int = 1
    """Vectorised env steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    action_noise: float = 0.2
    """Standard deviation of the Gaussian exploration noise (normalised action)."""
    policy_delay: int = 2
    """Critic updates per actor update."""
    net_arch: tuple[int, ...] = (128, 128)
    """Hidden layer widths of actor and critics."""

    def __post_init__(self) -> None:
        _check_common(self)
        check_range("tau", self.tau, 0.0, 1.0)
        check_range("action noise", self.action_noise, 0.0, 2.0)
        check_range("policy delay", self.policy_delay, 1, 100)
        check_range("train freq", self.train_freq, 1, 100_000)
        check_range("gradient steps", self.gradient_steps, 1, 100_000)


@dataclass(frozen=True)
class DdpgHyper:
    """DDPG hyperparameters (stable-baselines3 names)."""

    learning_rate: float = 1e-3
    """Adam learning rate."""
    buffer_size: int = 300_000
    """Replay buffer capacity, transitions."""
    learning_starts: int = 2_000
    """Transitions of uniform random actions before learning."""
    batch_size: int = 256
    """Minibatch size."""
    tau: float = 0.005
    """Target-network Polyak coefficient."""
    gamma: float = 0.99
    """Discount factor."""
    train_freq: int = 1
    """Vectorised env steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    action_noise: float = 0.2
    """Standard deviation of the Gaussian exploration noise (normalised action)."""
    net_arch: tuple[int, ...] = (128, 128)
    """Hidden layer widths of actor and critic."""

    def __post_init__(self) -> None:
        _check_common(self)
        check_range("tau", self.tau, 0.0, 1.0)
        check_range("action noise", self.action_noise, 0.0, 2.0)
        check_range("train freq", self.train_freq, 1, 100_000)
        check_range("gradient steps", self.gradient_steps, 1, 100_000)


@dataclass(frozen=True)
class PpoHyper:
    """PPO hyperparameters (stable-baselines3 names)."""

    learning_rate: float = 3e-4
    """Adam learning rate."""
    n_steps: int = 1024
    """Steps per env per rollout."""
    batch_size: int = 64
    """Minibatch size."""
    n_epochs: int = 10
    """Optimisation epochs per rollout."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_range: float = 0.2
    """Policy-ratio clipping."""
    ent_coef: float = 0.0
    """Entropy bonus coefficient."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layer widths of policy and value networks."""

    def __post_init__(self) -> None:
        _check_common(self)
        check_range("n_steps", self.n_steps, 2, 1_000_000)
        check_range("n_epochs", self.n_epochs, 1, 1000)
        check_range("gae lambda", self.gae_lambda, 0.0, 1.0)
        check_range("clip range", self.clip_range, 0.0, 10.0)
        check_range("ent_coef", self.ent_coef, 0.0, 100.0)


@dataclass(frozen=True)
class TrainSettings:
    """How long and how a run trains and evaluates."""

    timesteps: int = 100_000
    """Environment steps (summed over the vectorised envs)."""
    seed: int = 0
    """Seed of the algorithm, the envs and the evaluation."""
    n_envs: int = 1
    """Vectorised environments (subprocesses when more than one)."""
    eval_freq: int = 5_000
    """Environment steps between evaluations of the deterministic policy."""
    eval_heights: tuple[float, ...] = (0.28, 0.32)
    """Step heights of the periodic evaluation (checkpoint selection), m."""
    eval_seed: int = 10_000
    """First episode seed of the periodic evaluation: validation seeds only (:data:`suspension.task.splits.VALIDATION`),
    so the worlds that choose the kept model are neither trained on nor reported."""
    eval_episodes: int = 1
    """Episodes (validation worlds, seeds ``eval_seed`` up) per height in each evaluation."""
    eval_terrain_worlds: int = 0
    """Terrain-protocol validation worlds added to each periodic evaluation (episode seeds ``eval_seed`` up, so
    the families in turn: 9 is one world of each); 0: none. For runs that train on ``env.terrain_share``."""
    torch_threads: int = 1
    """Torch intra-op threads (small MLPs train fastest on one)."""
    demo_controller: str = ""
    """Registered controller whose episodes seed the replay buffer ("" for none; off-policy algorithms)."""
    demo_episodes: int = 0
    """Episodes of ``demo_controller`` put in the replay buffer before training (noise seeds from 20000 up)."""
    demo_ratio: float = 0.0
    """Fraction of every gradient batch drawn from the demonstrations, kept in a buffer of their own (RLPD's
    symmetric sampling, :mod:`suspension.training.rlpd`: 0.5); 0: they go into the learner's replay buffer."""
    bc_steps: int = 0
    """Behaviour-cloning gradient steps of the actor on the demonstrations before training (0: none)."""
    bc_interleave: int = 0
    """Behaviour-cloning steps on the demonstrations after every rollout during training (0: none): a
    regulariser that keeps the actor near the demonstrated behaviour while the critic is still wrong."""
    bc_decay_steps: int = 0
    """The interleaved cloning steps fall linearly to zero by this many environment steps (0: no decay)."""
    actor_freeze_steps: int = 0
    """Environment steps at the start during which the actor is frozen, so the critic first learns the values
    of the (cloned) behaviour instead of dragging the actor by its random initial estimates (off-policy only)."""
    eval_at_start: bool = False
    """Evaluate the initial policy too, before any learning step, as a candidate for the kept model: with
    ``zero_init_actor`` and a residual it is the base controller itself, so a run in which learning only
    makes the policy worse on the validation worlds keeps its untrained start (and says so)."""
    zero_init_actor: bool = False
    """Zero the actor's output layer at the start: the first deterministic policy is the zero action, which for
    a residual is the base controller itself (exploration noise still varies around it)."""

    def __post_init__(self) -> None:
        _check_types(self)
        check_range("timesteps", self.timesteps, 1, 1_000_000_000)
        check_range("demo episodes", self.demo_episodes, 0, 10_000)
        check_range("demo ratio", self.demo_ratio, 0.0, 0.95)
        if self.demo_ratio and not self.demo_episodes:
            raise SettingsError(f"demo_ratio {self.demo_ratio} needs demonstrations: set demo_episodes above 0")
        check_range("bc steps", self.bc_steps, 0, 1_000_000)
        check_range("bc interleave", self.bc_interleave, 0, 10_000)
        check_range("bc decay steps", self.bc_decay_steps, 0, 1_000_000_000)
        check_range("actor freeze steps", self.actor_freeze_steps, 0, 1_000_000_000)
        if (self.demo_episodes or self.bc_steps) and not self.demo_controller:
            raise SettingsError("demo_episodes and bc_steps need a demo_controller (e.g. pid)")
        if self.demo_controller:
            from suspension.controllers import available

            check_choice("demo_controller", self.demo_controller, available())
        check_range("seed", self.seed, 0, 2**31 - 1)
        check_range("n_envs", self.n_envs, 1, 64)
        check_range("eval freq", self.eval_freq, 1, 1_000_000_000)
        check_range("eval episodes", self.eval_episodes, 1, 1000)
        check_range("eval terrain worlds", self.eval_terrain_worlds, 0, 1000)
        from suspension.task import splits

        n = max(self.eval_episodes, self.eval_terrain_worlds)
        splits.check(list(range(self.eval_seed, self.eval_seed + n)), splits.VALIDATION, "eval seed")
        check_range("torch threads", self.torch_threads, 1, 64)
        for h in self.eval_heights:
            check_range("eval height", h, 0.05, 0.45, unit="m")


def _check_sections(run: Any, hyper: type[Any]) -> None:
    """A section written as a scalar (``algo: 5``) is refused, not passed on unchecked."""
    for name, cls in (("algo", hyper), ("env", EnvSettings), ("train", TrainSettings)):
        value = getattr(run, name)
        if not isinstance(value, cls):
            raise SettingsError(f"{name}: expected a mapping of {cls.__name__} settings, got {value!r}")
    act = run.env.action
    if run.train.demo_episodes and act.form != "absolute":
        raise SettingsError(
            f"demonstrations (demo_episodes) record absolute link targets: they need env.action form absolute, "
            f"not {act.form}"
        )
    if run.train.demo_ratio and hyper is PpoHyper:
        raise SettingsError("demo_ratio: PPO is on-policy and has no replay buffer to mix demonstrations into")


@dataclass(frozen=True)
class SacRun:
    """A SAC run."""

    algo: SacHyper = field(default_factory=SacHyper)
    """Hyperparameters."""
    env: EnvSettings = field(default_factory=EnvSettings)
    """The task."""
    train: TrainSettings = field(default_factory=TrainSettings)
    """Run length, vectorisation, evaluation."""

    def __post_init__(self) -> None:
        _check_sections(self, SacHyper)


@dataclass(frozen=True)
class TqcRun:
    """A TQC run."""

    algo: TqcHyper = field(default_factory=TqcHyper)
    """Hyperparameters."""
    env: EnvSettings = field(default_factory=EnvSettings)
    """The task."""
    train: TrainSettings = field(default_factory=TrainSettings)
    """Run length, vectorisation, evaluation."""

    def __post_init__(self) -> None:
        _check_sections(self, TqcHyper)


@dataclass(frozen=True)
class CrossqRun:
    """A CrossQ run."""

    algo: CrossqHyper = field(default_factory=CrossqHyper)
    """Hyperparameters."""
    env: EnvSettings = field(default_factory=EnvSettings)
    """The task."""
    train: TrainSettings = field(default_factory=TrainSettings)
    """Run length, vectorisation, evaluation."""

    def __post_init__(self) -> None:
        _check_sections(self, CrossqHyper)


@dataclass(frozen=True)
class Td3Run:
    """A TD3 run."""

    algo: Td3Hyper = field(default_factory=Td3Hyper)
    """Hyperparameters."""
    env: EnvSettings = field(default_factory=EnvSettings)
    """The task."""
    train: TrainSettings = field(default_factory=TrainSettings)
    """Run length, vectorisation, evaluation."""

    def __post_init__(self) -> None:
        _check_sections(self, Td3Hyper)


@dataclass(frozen=True)
class DdpgRun:
    """A DDPG run."""

    algo: DdpgHyper = field(default_factory=DdpgHyper)
    """Hyperparameters."""
    env: EnvSettings = field(default_factory=EnvSettings)
    """The task."""
    train: TrainSettings = field(default_factory=TrainSettings)
    """Run length, vectorisation, evaluation."""

    def __post_init__(self) -> None:
        _check_sections(self, DdpgHyper)


@dataclass(frozen=True)
class PpoRun:
    """A PPO run."""

    algo: PpoHyper = field(default_factory=PpoHyper)
    """Hyperparameters."""
    env: EnvSettings = field(default_factory=EnvSettings)
    """The task."""
    train: TrainSettings = field(default_factory=TrainSettings)
    """Run length, vectorisation, evaluation."""

    def __post_init__(self) -> None:
        _check_sections(self, PpoHyper)


RunConfig = SacRun | TqcRun | CrossqRun | Td3Run | DdpgRun | PpoRun
RUN_TYPES: dict[str, type[Any]] = {
    "sac": SacRun,
    "tqc": TqcRun,
    "crossq": CrossqRun,
    "td3": Td3Run,
    "ddpg": DdpgRun,
    "ppo": PpoRun,
}


def default_config_path(algo: str) -> Path:
    """The packaged YAML of ``algo``."""
    check_choice("algo", algo, ALGOS)
    return Path(str(resources.files("suspension.training") / "configs" / f"{algo}.yaml"))


def load_config(algo: str, path: str | Path | None = None) -> Any:
    """Load the run configuration of ``algo`` from ``path`` (default: the packaged YAML)."""
    check_choice("algo", algo, ALGOS)
    return load_yaml(RUN_TYPES[algo], path or default_config_path(algo))


def override(cfg: Any, *, env: dict[str, Any] | None = None, train: dict[str, Any] | None = None) -> Any:
    """``cfg`` with some ``env`` and ``train`` fields replaced (re-validated)."""
    new_env = dataclasses.replace(cfg.env, **env) if env else cfg.env
    new_train = dataclasses.replace(cfg.train, **train) if train else cfg.train
    return dataclasses.replace(cfg, env=new_env, train=new_train)


def config_dict(algo: str, cfg: Any) -> dict[str, Any]:
    """JSON-friendly resolved configuration."""
    return {"algo_name": algo, **to_dict(cfg)}
