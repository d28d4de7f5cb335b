"""The reinforcement-learning task: climb one step, keep the chassis level.

:class:`StepTraversalEnv` is a :class:`gymnasium.Env` built on
:class:`~suspension.loop.ClosedLoop`, so the policy sees exactly the
:class:`~suspension.controllers.base.Observation` every other controller sees in
the evaluation harness (the estimator's pitch and roll, never ground truth).
Reward and termination read ground truth, as the harness's metrics do.

Episode. Each reset draws a step height from ``height_range`` (the paper's 25 to
32 cm) and an **episode seed from the training seeds**
(:data:`suspension.task.splits.TRAIN`, 1000-9999), both from the env's seeded
generator. As in the evaluation harness, the episode seed fixes the world of the
``protocol`` (``paper``: only the IMU noise; ``field``: friction, payload,
run-up, face yaw and rounding, servo scatter, IMU mount, lidar) and the noise,
so a training episode is a harness episode on a training world. The rover then
drives at the commanded speed, its links at the rest pose (or on the residual's
base controller, below), until the chassis centre is ``act_distance`` from the
face (the paper's "threshold distance from the obstacle" at which the agent
starts acting); only then does the first observation reach the agent. From
there the policy acts at every 50 Hz control step, closed loop, unlike the
paper's once-per-episode scripted sequence. In the paper's world with the links
at rest the run-up never reaches the step, so its physics is the same at every
height: the env simulates it once and later resets restore its end state and
replay its clean IMU samples through the new episode's noise and estimator
(``reuse_approach``; the same numbers bit for bit, at about a third of the
reset's cost). A drawn world or a residual simulates every run-up.
The :class:`~suspension.controllers.sac.SacController` adapter applies the same
rule in the harness (links at rest while the face is farther than
``act_distance``), so training and evaluation see the same task.

Observation (``observation="paper"``, the default): the paper's four values
``[pitch deg, roll deg, distance m, height cm]`` (:meth:`Observation.paper_vector`),
bounded to +/-50. ``observation="full"`` appends the four link angles (deg) and
rates (rad/s), also clipped to +/-50.

Action (``action``, :mod:`suspension.controllers.residual`): by default four
values in [-1, 1], times 37 deg, the paper's order ``[rear_left, rear_right,
front_left, front_right]``; or a residual on a classical controller (its
command plus ``scale_deg`` times the action; the observation then ends with
that command, deg), and either of them symmetric (two values, rear and front,
applied to both sides). The sim clips the targets into the five-bar's
reachable set.

Reward ``paper`` (the paper's sparse reward, exactly): |pitch| > 20 deg: -100
and end; |yaw| > 10 deg: -100 and end; crossed: +100 and end; 430 agent steps
without crossing: -50 and end; 0 otherwise. The 430 steps count from the first
step the agent acts (the paper's agent also started acting near the obstacle).
The 430-step end is reported as ``truncated`` (a time limit the observation does
not show, so value bootstrapping stays correct); the three others as
``terminated``. A diverging simulation ends the episode like a flip (-100).
"Crossed" is the harness's criterion (every wheel on top, chassis past the face).

Reward ``shaped`` adds, every step, with the weights of :class:`ShapedWeights`::

    r = r_paper - w_peak (P_t - P_{t-1}) - w_pitch (pitch / 10 deg)^2
        - w_rate (pitch_rate / 50 deg/s)^2 - w_effort mean((a_t - a_{t-1})^2)
        - w_sym mean((a_left - a_right)^2) + w_progress dx

where ``P_t`` is the running peak of |pitch| in degrees since the agent took
over (so the peak term sums to ``-w_peak`` times the episode's peak pitch, the
harness's headline metric, and is bounded, unlike a per-step penalty that could
make an early crash look better than a slow, level climb) and ``dx`` the
chassis's forward travel in the step (m). The symmetry term penalises
left/right differences of the rear and front link commands: the step runs
across the path, so they only yaw the rover (independent exploration noise per
link otherwise ends many early episodes on the yaw limit). Every term is in
``info`` (``reward_paper``, ``reward_peak``, ``reward_pitch``,
``reward_pitch_rate``, ``reward_effort``, ``reward_symmetry``,
``reward_progress``).

With the shaped reward, ``stall_steps`` (default 100, 0 disables) also ends an
episode early, as the 430-step limit would (-50, truncated), when the chassis
has advanced less than ``STALL_DISTANCE`` in the last ``stall_steps`` steps: a
rover stalled against the face teaches nothing more, and the paper reward keeps
the paper's rule alone.

The ``-v0`` suffix names this observation and reward; change it when either changes.

**Version 1** (``suspension/StepTraversal-v1``, :data:`V1_DEFAULTS`): the same
class with ``reward: v1`` (:mod:`suspension.task.reward_v1`: any crossing above
any failure, a lower peak above a higher one, terms of order one, a stall or
timeout a terminal failure, a crossing ending one settle second after the
harness's criterion as a harness episode does), ``observation: scaled``
(:mod:`suspension.task.observation`: every value on a unit scale, the previous
link targets and the 2 x 28 terrain preview, so the lidar's preview is sensed),
the field protocol and a run-up pool (:mod:`suspension.envs.runups`: a reset
whose ``(world, height)`` was simulated before restores a copy of it, the same
episode bit for bit). A ``curriculum`` (:mod:`suspension.task.curriculum`, off
unless set) draws each reset's world and its step height from the worlds'
levels instead of ``height_range`` and the training seeds, and moves the level
by the episode's outcome. ``terrain_share`` (v1, off unless set) makes that
fraction of resets a world of the ``terrain`` protocol instead: a training
seed's family (flat, step, drop, asymmetric step, ditch, steps, slope, rough,
rocks in turn by seed) with its own drawn parameters. Most families have no
face to take over at, so such a run acts from the start (``act_distance`` 50,
the no-face sentinel: every episode is its whole course, run-up included, and
the step limit is the harness's own, the course's driving time plus
``max_steps``). v0's settings keep v0's behaviour exactly.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from suspension.controllers.residual import ActionHead, ActionSettings
from suspension.estimation.factory import DEFAULT_ESTIMATOR
from suspension.settings import check_choice, check_range
from suspension.sim.physics import PhysicsSettings
from suspension.sim.rover import SPEED_RANGE, SimSnapshot, SimulationError
from suspension.sim.scene import WHEEL_RADIUS
from suspension.sim.terrain import APPROACH_RANGE, STEP_HEIGHT_RANGE, Face
from suspension.task import protocol as protocols
from suspension.task import reward_v1, rules, splits
from suspension.task.curriculum import Curriculum, CurriculumSettings
from suspension.task.loop import ClosedLoop, build_loop
from suspension.task.observation import (
    NO_OBSTACLE_DISTANCE,
    OBS_BOUND,
    OBSERVATIONS,
    Observation,
    observation_size,
    observation_vector,
)
from suspension.task.reward_v1 import V1State, V1Weights
from suspension.task.rules import (
    CRASH_REWARD,
    PAPER_STEPS,
    TIMEOUT_REWARD,
    paper_reward,
)
from suspension.task.scenario import Scenario
from suspension.types import clip_in_place

ENV_ID = "suspension/StepTraversal-v0"
"""The registered gymnasium id of the paper's task (observation, reward and episode of v0)."""
ENV_ID_V1 = "suspension/StepTraversal-v1"
"""The registered id of version 1: the ``v1`` reward, the ``scaled`` observation, the run-up pool
(:func:`v1_settings`)."""
REWARDS = ("paper", "shaped", "v1")
V1_DEFAULTS: dict[str, Any] = {
    "reward": "v1",
    "observation": "scaled",
    "protocol": "field",
    "act_distance": 1.2,
    "pool": 512,
}
"""What ``suspension/StepTraversal-v1`` sets beyond :class:`EnvSettings`' defaults (``gym.make`` kwargs)."""
V1_TERMS = reward_v1.TERMS
"""Names of the v1 reward's terms, as reported in ``info`` (``reward_<name>``)."""
TERRAIN_COURSE_STEPS = 2_000
"""A bound on the control periods of driving any course from its start at the slowest speed (40 s at 50 Hz:
the longest terrain course, four faces 3 m apart after a 5 m run-up, is about 17 m), for the reward's margin."""
PAPER_HEIGHTS = (0.25, 0.32)
"""The paper's step-height range, m."""
RENDER_MODES = ("rgb_array", "human")
RENDER_SIZE = (480, 640)
"""Height and width of ``rgb_array`` frames, px."""
SHAPED_TERMS = ("peak", "pitch", "pitch_rate", "effort", "symmetry", "progress")
"""Names of the shaped reward's dense terms, as reported in ``info`` (``reward_<name>``)."""
STALL_DISTANCE = rules.STALL_DISTANCE
"""Forward travel, m, below which ``stall_steps`` steps count as a stall (shaped reward)."""
MAX_APPROACH_STEPS = 5000
"""Safety bound on the hands-off approach (the rover covers 20 m at 0.2 m/s in it)."""
APPROACH_CLEARANCE = 0.05
"""A run-up is reused only if no wheel came closer than this to the face, m (then the step's height
cannot have touched it)."""


@dataclass(frozen=True)
class _RunUp:
    """The hands-off run-up, identical for every step height: where it ends and what the IMU read."""

    end: SimSnapshot
    imu: NDArray[np.float64]
    """The run-up's clean IMU samples, shape (n, 6), replayed through the episode's own noise."""


@dataclass(frozen=True)
class ShapedWeights:
    """Weights of the shaped reward's dense terms (see the module docstring)."""

    peak: float = 5.0
    """Reward per degree by which the running peak |pitch| grows."""
    pitch: float = 0.02
    """Weight of (pitch / 10 deg)^2 per step."""
    pitch_rate: float = 0.02
    """Weight of (pitch rate / 50 deg/s)^2 per step."""
    effort: float = 0.1
    """Weight of the mean squared change of the normalised action per step."""
    symmetry: float = 0.2
    """Weight of the mean squared left/right difference of the normalised commands."""
    progress: float = 10.0
    """Reward per metre of forward chassis travel."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check_range(f"shaped weight {f.name}", getattr(self, f.name), 0.0, 1e4)


def _default_imu_noise() -> str:
    # Follow the harness's default scenario so training sees what evaluation sees.
    return str(Scenario.imu_noise)


@dataclass(frozen=True)
class EnvSettings:
    """The task's settings."""

    reward: str = "paper"
    """``paper`` (sparse, the paper's), ``shaped`` or ``v1`` (any crossing above any failure, O(1) terms)."""
    observation: str = "paper"
    """``paper`` (4 values), ``full`` (adds link angles and rates) or ``scaled`` (everything on a unit scale,
    the previous targets and the terrain preview: :mod:`suspension.task.observation`)."""
    height_range: tuple[float, float] = PAPER_HEIGHTS
    """Step heights are drawn uniformly from this range each reset, m."""
    approach: float = 3.0
    """Distance from the front axle to the face at the start, m (shorter trains faster)."""
    act_distance: float = rules.ACT_DISTANCE
    """The agent starts acting when the chassis centre is this close to the face, m."""
    speed: float = 0.7
    """Commanded forward speed, m/s."""
    imu_noise: str = field(default_factory=_default_imu_noise)
    """IMU noise preset (default: the harness scenario's)."""
    estimator: str = DEFAULT_ESTIMATOR
    """Attitude estimator name (default: the closed loop's)."""
    protocol: str = "paper"
    """The world each episode draws (:mod:`suspension.task.protocol`: ``paper``, ``field`` or a YAML path),
    from the episode seed, which every reset draws from the training seeds (:data:`suspension.task.splits.TRAIN`)."""
    action: ActionSettings = field(default_factory=ActionSettings)
    """The action's form (absolute, or a residual on a classical controller) and size
    (:mod:`suspension.controllers.residual`)."""
    max_steps: int = PAPER_STEPS
    """Control periods of the agent without crossing before the episode ends (paper, shaped: -50; v1: failure)."""
    action_repeat: int = 1
    """v1 only: control periods each action is held for (the policy decides at 50 Hz / ``action_repeat``; the
    SAC adapter holds it alike). Rewards of the periods are summed; every limit still counts periods."""
    shaped: ShapedWeights = field(default_factory=ShapedWeights)
    """Weights of the shaped reward."""
    stall_steps: int = 100
    """Shaped and v1 rewards: end the episode (shaped: -50, truncated; v1: a failure, terminated) after this
    many steps without progress (0: never)."""
    v1: V1Weights = field(default_factory=V1Weights)
    """Weights of the v1 reward."""
    curriculum: CurriculumSettings = field(default_factory=CurriculumSettings)
    """Terrain curriculum (:mod:`suspension.task.curriculum`; ``levels: 0``, the default, is off): replaces
    ``height_range`` and the drawn training seed by a world and its level."""
    pool: int = 0
    """Run-up pool capacity (0: off): the simulated run-up of a ``(world, height)`` is kept, and a later reset
    of the same pair restores a copy of it instead of simulating it again (:mod:`suspension.envs.runups`)."""
    terrain_share: float = 0.0
    """v1: the fraction of resets whose world is the ``terrain`` protocol's (a training seed's family and its
    drawn parameters) instead of ``protocol``'s step or the curriculum's; needs ``act_distance`` 50 (acting from
    the start: most families have no face to take over at)."""
    reuse_approach: bool = True
    """Record the first reset's hands-off run-up and restore it at later resets instead of simulating it
    again (same numbers bit for bit, as the step is not reached in it; only the IMU noise is replayed)."""

    def __post_init__(self) -> None:
        check_choice("reward", self.reward, REWARDS)
        check_choice("observation", self.observation, OBSERVATIONS)
        lo, hi = self.height_range
        check_range("height range low", lo, STEP_HEIGHT_RANGE[0] + 0.01, STEP_HEIGHT_RANGE[1], unit="m")
        check_range("height range high", hi, lo, STEP_HEIGHT_RANGE[1], unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_range("speed", self.speed, *SPEED_RANGE, unit="m/s")
        check_range("max steps", self.max_steps, 1, 100_000)
        check_range("action repeat", self.action_repeat, 1, 50)
        if self.action_repeat > 1 and self.reward != "v1":
            from suspension.settings import SettingsError

            raise SettingsError(f"action_repeat={self.action_repeat} needs reward v1 (v0 acts every period)")
        check_range("stall steps", self.stall_steps, 0, 100_000)
        # The agent needs to start on flat ground, ahead of the face.
        check_range("act distance", self.act_distance, 0.8, 50.0, unit="m")
        check_range("pool", self.pool, 0, 100_000)
        check_range("terrain share", self.terrain_share, 0.0, 1.0)
        if self.terrain_share and (self.reward != "v1" or self.act_distance < NO_OBSTACLE_DISTANCE):
            from suspension.settings import SettingsError

            raise SettingsError(
                f"terrain_share={self.terrain_share} needs reward v1 and act_distance {NO_OBSTACLE_DISTANCE:g} "
                f"(acting from the start; most terrain families have no face), not reward {self.reward} "
                f"and act_distance {self.act_distance:g}"
            )
        if self.pool and self.action.form == "residual" and self.action.base == "mpc":
            from suspension.settings import SettingsError

            # The MPC's casadi buffers point at numpy memory: a deep copy of it is not the same controller.
            raise SettingsError(f"pool={self.pool} with a residual on the mpc: the mpc cannot be pooled; set pool: 0")
        protocols.load(self.protocol)  # a bad name or file is refused here, naming it
        if self.reward == "v1":
            settle = round(rules.SETTLE_TIME * PhysicsSettings().control_hz)
            # Acting from the start, an episode also drives its course: bound it by the longest one drawn.
            course = TERRAIN_COURSE_STEPS if self.act_distance >= NO_OBSTACLE_DISTANCE else 0
            margin = self.v1.margin(self.max_steps + settle + course)
            if margin <= 0:
                from suspension.settings import SettingsError

                raise SettingsError(
                    f"v1 weights {self.v1} let a failure return as much as a crossing (margin {margin:.2f}): "
                    "raise success or failure, or lower peak, progress x progress_cap or effort"
                )
        object.__setattr__(self, "height_range", (float(lo), float(hi)))


class StepTraversalEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Cross a step of random height with the chassis as level as possible."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}  # noqa: RUF012 - gymnasium's convention

    def __init__(
        self, settings: EnvSettings | None = None, *, render_mode: str | None = None, **overrides: Any
    ) -> None:
        """Set up the task (the rover is built at each reset, on that episode's step).

        Args:
            settings: The task settings (default :class:`EnvSettings`).
            render_mode: ``None``, ``"rgb_array"`` (:meth:`render` returns the side camera's
                frame) or ``"human"`` (MuJoCo's interactive viewer, synced every step).
            **overrides: Fields of :class:`EnvSettings` to replace (as ``gymnasium.make`` kwargs).
        """
        if render_mode is not None:
            check_choice("render_mode", render_mode, RENDER_MODES)
        self.render_mode = render_mode
        self._renderer: Any = None
        self._viewer: Any = None
        base = settings or EnvSettings()
        if isinstance(overrides.get("shaped"), dict):
            overrides["shaped"] = ShapedWeights(**overrides["shaped"])
        if isinstance(overrides.get("action"), dict):
            overrides["action"] = ActionSettings(**overrides["action"])
        if isinstance(overrides.get("v1"), dict):
            overrides["v1"] = V1Weights(**overrides["v1"])
        if isinstance(overrides.get("curriculum"), dict):
            overrides["curriculum"] = CurriculumSettings(**overrides["curriculum"])
        if "height_range" in overrides:
            overrides["height_range"] = tuple(overrides["height_range"])
        self.settings = dataclasses.replace(base, **overrides) if overrides else base
        act = self.settings.action
        n = observation_size(self.settings.observation) + act.features
        self.observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(n,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(act.size,), dtype=np.float32)
        self.head = ActionHead(act)
        """Maps the policy's action to link targets (a residual runs its base controller here)."""
        self._protocol = protocols.load(self.settings.protocol)
        self._terrain = protocols.load("terrain") if self.settings.terrain_share else None
        self._limit = self.settings.max_steps
        self._scenario = Scenario(
            approach=self.settings.approach,
            speed=self.settings.speed,
            imu_noise=self.settings.imu_noise,
            estimator=self.settings.estimator,
        )
        self._loop: ClosedLoop | None = None
        self._approach: _RunUp | None = None
        self._height = float("nan")
        self._face: Face | None = None
        self._steps = 0
        self._prev_action = np.zeros(act.size)
        self._x = 0.0
        self._xs: list[float] = []
        self._peak_pitch = 0.0
        self._v1 = V1State()
        self._cross_step: int | None = None
        self._settle_steps = 0
        self.curriculum = Curriculum(self.settings.curriculum) if self.settings.curriculum.enabled else None
        """The terrain curriculum's levels (None when off), moved at the end of each episode."""
        self._curriculum_open = False
        from suspension.envs.runups import RunUpPool

        self.pool = RunUpPool(self.settings.pool)
        """The pool of simulated run-ups (capacity 0: off)."""

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Draw a step height and an episode seed, drive up to ``act_distance``, return the first observation.

        The episode seed is drawn from the training seeds (:data:`suspension.task.splits.TRAIN`); it
        fixes the protocol's world and the noise, exactly as the evaluation harness's seed does.

        Args:
            seed: Seeds the env's generator (heights and episode seeds follow from it).
            options: ``{"height": h}`` fixes this episode's step height (m); ``{"episode_seed": s}``
                its episode seed (any non-negative integer: for tests and demonstrations).
        """
        super().reset(seed=seed)
        s = self.settings
        options = options or {}
        level = -1
        self._close_curriculum(crossed=False)  # an episode abandoned by a reset is not a crossing
        terrain = bool(options.get("terrain", False))
        if self._terrain is not None and not ({"height", "episode_seed", "terrain"} & options.keys()):
            terrain = bool(self.np_random.random() < s.terrain_share)
        if terrain:
            if self._terrain is None:
                from suspension.settings import SettingsError

                raise SettingsError("reset option terrain needs terrain_share above 0")
            seed_t = options.get("episode_seed")
            if seed_t is None:
                seed_t = int(self.np_random.integers(splits.TRAIN.low, splits.TRAIN.high))
            return self._reset_terrain(int(seed_t))
        if self.curriculum is not None and not ({"height", "episode_seed"} & options.keys()):
            episode_seed, level, height = self.curriculum.draw(self.np_random)
            self._curriculum_open = True
            options = {"height": height, "episode_seed": episode_seed}
        if "height" in options:
            height = float(options["height"])
            check_range("height", height, STEP_HEIGHT_RANGE[0] + 0.01, STEP_HEIGHT_RANGE[1], unit="m")
        else:
            height = float(self.np_random.uniform(*s.height_range))
        if "episode_seed" in options:
            episode_seed = int(options["episode_seed"])
            check_range("episode seed", episode_seed, 0, 2**31 - 1)
        else:
            episode_seed = int(self.np_random.integers(splits.TRAIN.low, splits.TRAIN.high))
        self._close_render()  # a new model each episode: renderers are bound to the old one
        info: dict[str, Any] = {"height": height, "episode_seed": episode_seed}
        if level >= 0:
            info["level"] = level
        base = dataclasses.replace(self._scenario, step_height=height)
        world = self._protocol.world(base, episode_seed)
        self._limit = self._episode_limit(world) if s.act_distance >= NO_OBSTACLE_DISTANCE else s.max_steps
        pooled = self.pool.take((episode_seed, height))
        if pooled is not None:
            # A copy of this world's run-up at this height, simulated by an earlier reset: the same state
            # bit for bit (the loop, its estimator, perception and noise generators, and the action head).
            self._loop, self.head, obs, self._face = pooled
            self._height = height
            self._start_episode()
            info["pooled"] = True
            return self._input(obs), info
        loop, obs = self._new_loop(world, episode_seed)
        sim = loop.sim
        self._height = height
        # The recorded run-up is valid only where every episode's run-up is the same physics: the paper's
        # world (nothing drawn, exact perception) with the links at rest (a residual's base moves them).
        reusable = world is base and self.head.base is None and loop.perception.spec.exact
        if self._approach is not None and reusable:
            # Same run-up physics as recorded; only this episode's IMU noise is new.
            sim.restore(self._approach.end)
            loop.sense(self._approach.imu)
            obs = loop.observation()
        else:
            obs = self._drive_up(loop, obs, record=reusable)
        self.head.observe(obs)
        if self.pool.capacity:
            self.pool.put((episode_seed, height), (loop, self.head, obs, self._face))
        self._start_episode()
        return self._input(obs), info

    def _new_loop(self, world: Scenario, episode_seed: int) -> tuple[ClosedLoop, Observation]:
        """Build and reset the closed loop of ``world`` (and the action head); its first observation."""
        self._loop = loop = build_loop(world, "servo", episode_seed)
        # The scaled observation reads the terrain preview, as does a residual's base controller (the classical
        # controllers' face gate); otherwise its scans are skipped (the rest is the same bit for bit).
        loop.perception.sense_preview = self.head.base is not None or self.settings.observation == "scaled"
        obs = loop.reset(seed=episode_seed, speed=world.speed)
        self.head.reset(seed=episode_seed)
        faces = loop.sim.faces()
        self._face = faces[0] if faces else None  # most terrain families have none
        return loop, obs

    def _episode_limit(self, world: Scenario) -> int:
        """Acting from the start, the harness's own step limit for ``world``.

        That is its course's driving time plus ``max_steps`` periods (after a run-up to ``act_distance`` the
        limit is ``max_steps``).
        """
        return math.ceil(world.limit() * world.physics.control_hz) - PAPER_STEPS + self.settings.max_steps

    def _reset_terrain(self, episode_seed: int) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """A world of the terrain protocol (``terrain_share``): its whole course from the start, no run-up driven."""
        assert self._terrain is not None
        check_range("episode seed", episode_seed, 0, 2**31 - 1)
        self._close_render()
        world = self._terrain.world(self._scenario, episode_seed)
        family = self._terrain.family(episode_seed)
        info: dict[str, Any] = {"height": world.step_height, "episode_seed": episode_seed, "terrain": family}
        key = ("terrain", episode_seed)
        pooled = self.pool.take(key)
        if pooled is not None:
            self._loop, self.head, obs, self._face = pooled
            info["pooled"] = True
        else:
            loop, obs = self._new_loop(world, episode_seed)
            self.head.observe(obs)
            if self.pool.capacity:
                self.pool.put(key, (loop, self.head, obs, self._face))
        self._height = world.step_height
        self._limit = self._episode_limit(world)
        self._start_episode()
        return self._input(obs), info

    def _start_episode(self) -> None:
        """The agent's counters at its first step."""
        assert self._loop is not None
        self._steps = 0
        self._prev_action = np.zeros(self.settings.action.size)
        self._x = self._loop.sim.chassis_x()
        self._xs = [self._x]
        self._peak_pitch = 0.0
        self._v1 = V1State()
        self._cross_step = None
        self._settle_steps = round(rules.SETTLE_TIME / self._loop.control_dt)

    def _close_curriculum(self, *, crossed: bool) -> None:
        """Move the drawn world's level once per episode: up on a crossing, down on anything else."""
        if self.curriculum is not None and self._curriculum_open:
            self.curriculum.update(crossed)
            self._curriculum_open = False

    def _input(self, obs: Observation) -> NDArray[np.float32]:
        """The policy's input: the observation vector, then the action head's features (the base command)."""
        x = observation_vector(obs, self.settings.observation, self.head.last)
        f = self.head.features()
        return np.concatenate([x, f]) if f.size else x

    def _drive_up(self, loop: ClosedLoop, obs: Observation, *, record: bool) -> Observation:
        """Drive to ``act_distance`` on the rest pose or the base command; record a reusable run-up."""
        s, sim = self.settings, loop.sim
        assert self._face is not None
        samples: list[NDArray[np.float64]] = []
        clear = True
        for _ in range(MAX_APPROACH_STEPS):
            if obs.distance <= s.act_distance:
                break
            if not record:
                obs = loop.step(self.head.observe(obs))
                continue
            # Recorded: the clean IMU samples are kept to be replayed through later episodes' noise.
            clean = sim.step(self.head.observe(obs), loop.speed).imu
            loop.sense(clean)
            obs = loop.observation()
            samples.append(clean)
            lead = float(sim.wheel_positions()[:, 0].max()) + WHEEL_RADIUS
            clear = clear and lead < self._face.x - APPROACH_CLEARANCE
        if record and s.reuse_approach and clear and samples:
            self._approach = _RunUp(end=sim.snapshot(), imu=np.concatenate(samples))
        return obs

    def step(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply one action for one control period."""
        if self._loop is None:
            raise RuntimeError("call reset() before step()")
        s = self.settings
        loop, sim = self._loop, self._loop.sim
        a = clip_in_place(np.array(action, dtype=np.float64).reshape(s.action.size), -1.0, 1.0)
        self._steps += 1
        if s.reward == "v1":
            return self._step_v1(a)
        try:
            obs = loop.step(self.head.targets(a))
        except SimulationError:
            info = self._info(0.0, (0.0,) * len(SHAPED_TERMS), "diverged")
            info["reward_paper"] = CRASH_REWARD
            return self._input(loop.observation()), CRASH_REWARD, True, False, info
        self.head.observe(obs)
        truth = loop.truth()
        _, _, yaw = sim.chassis_pitch_roll_yaw()
        r_paper, outcome = paper_reward(truth.pitch, yaw, rules.crossed(sim), self._steps, s.max_steps)
        peak = max(self._peak_pitch, abs(math.degrees(truth.pitch)))
        rise, self._peak_pitch = peak - self._peak_pitch, peak
        x = sim.chassis_x()
        dx, self._x = x - self._x, x
        terms: tuple[float, ...] = (0.0,) * len(SHAPED_TERMS)
        if s.reward == "shaped":
            w = s.shaped
            # The policy's own left/right difference (none when symmetric by construction).
            asym = float(np.mean((a[[0, 2]] - a[[1, 3]]) ** 2)) if a.size == 4 else 0.0
            terms = (
                -w.peak * rise,
                -w.pitch * (math.degrees(truth.pitch) / 10.0) ** 2,
                -w.pitch_rate * (math.degrees(truth.pitch_rate) / 50.0) ** 2,
                -w.effort * float(np.mean((a - self._prev_action) ** 2)),
                -w.symmetry * asym,
                w.progress * dx,
            )
        self._prev_action = a
        self._xs.append(x)
        if s.reward == "shaped" and s.stall_steps and not outcome and len(self._xs) > s.stall_steps:
            if x - self._xs[-1 - s.stall_steps] < STALL_DISTANCE:
                r_paper, outcome = TIMEOUT_REWARD, "stalled"
        reward = r_paper + sum(terms)
        info = self._info(r_paper, terms, outcome)
        terminated = outcome in ("pitch", "yaw", "crossed")
        truncated = outcome in ("timeout", "stalled")
        if self.render_mode == "human":
            self.render()
        return self._input(obs), float(reward), terminated, truncated, info

    def _step_v1(self, a: NDArray[np.float64]) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """``action_repeat`` periods under the v1 reward (:mod:`suspension.task.reward_v1`).

        Every end but a crossing fails. The periods' terms are summed; the episode's counters and limits
        count periods.
        """
        s = self.settings
        assert self._loop is not None
        loop, sim = self._loop, self._loop.sim
        change = float(np.mean((a - self._prev_action) ** 2))
        self._prev_action = a
        targets = self.head.targets(a)
        total = dict.fromkeys(V1_TERMS, 0.0)
        obs: Observation | None = None
        outcome = ""
        for k in range(s.action_repeat):
            if k:
                self._steps += 1  # step() counted the first period
            try:
                obs = loop.step(targets.copy())
            except SimulationError:
                outcome = "diverged"
                break
            self.head.observe(obs)
            truth = loop.truth()
            _, _, yaw = sim.chassis_pitch_roll_yaw()
            x = sim.chassis_x()
            dx, self._x = x - self._x, x
            terms = reward_v1.step_terms(s.v1, self._v1, truth.pitch, dx, change if k == 0 else 0.0)
            for name, value in terms.items():
                total[name] += value
            self._peak_pitch = self._v1.peak
            self._xs.append(x)
            if abs(math.degrees(truth.pitch)) > rules.PITCH_LIMIT_DEG:
                outcome = "pitch"
            elif abs(math.degrees(yaw)) > rules.YAW_LIMIT_DEG:
                outcome = "yaw"
            elif self._cross_step is None and rules.crossed(sim):
                self._cross_step = self._steps
            settled = self._cross_step is not None and self._steps - self._cross_step >= self._settle_steps
            if not outcome and settled:
                # Ended as the harness ends it: a settle second after the crossing catches the last rebound.
                outcome = "crossed"
            elif not outcome and self._cross_step is None:
                window = s.stall_steps
                if window and len(self._xs) > window and x - self._xs[-1 - window] < STALL_DISTANCE:
                    outcome = "stalled"
                elif self._steps >= self._limit:
                    outcome = "timeout"
            if outcome:
                break
        # Built only when the first period diverged: every other path ends on a stepped observation.
        return self._end_v1(obs if obs is not None else loop.observation(), outcome, total)

    def _end_v1(
        self, obs: Observation, outcome: str, terms: dict[str, float]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        terms.update(reward_v1.end_terms(self.settings.v1, outcome))
        if outcome:
            self._close_curriculum(crossed=outcome == "crossed")
        info = {
            **{f"reward_{k}": v for k, v in terms.items()},
            "outcome": outcome,
            "is_success": outcome == "crossed",
            "height": self._height,
            "steps": self._steps,
            "peak_pitch_deg": self._peak_pitch,
        }
        if self.curriculum is not None:
            info["curriculum_height"] = self.curriculum.mean_height()
        if self.render_mode == "human":
            self.render()
        return self._input(obs), float(sum(terms.values())), bool(outcome), False, info

    # ------------------------------------------------------------------ rendering
    def render(self) -> NDArray[np.uint8] | None:
        """``rgb_array``: the side camera's frame (H, W, 3); ``human``: sync the viewer (returns ``None``)."""
        if self.render_mode is None:
            return None
        sim = self.loop.sim
        if self.render_mode == "rgb_array":
            import mujoco

            if self._renderer is None:
                self._renderer = mujoco.Renderer(sim.model, *RENDER_SIZE)
            self._renderer.update_scene(sim.data, camera="side")
            return np.asarray(self._renderer.render(), dtype=np.uint8)
        if self._viewer is None:
            import mujoco.viewer

            from suspension.sim.viewer import follow

            self._viewer = mujoco.viewer.launch_passive(sim.model, sim.data, show_left_ui=False, show_right_ui=False)
            follow(self._viewer, sim.model)
        if self._viewer.is_running():
            self._viewer.sync()
        return None

    def _close_render(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            from suspension.sim.viewer import close_viewer

            close_viewer(self._viewer)
            self._viewer = None

    def close(self) -> None:
        """Release the renderer or viewer."""
        self._close_render()
        super().close()

    def _info(self, paper: float, terms: tuple[float, ...], outcome: str) -> dict[str, Any]:
        return {
            "reward_paper": paper,
            **{f"reward_{k}": v for k, v in zip(SHAPED_TERMS, terms, strict=True)},
            "outcome": outcome,
            "is_success": outcome == "crossed",
            "height": self._height,
            "steps": self._steps,
            "peak_pitch_deg": self._peak_pitch,
        }

    @property
    def loop(self) -> ClosedLoop:
        """The current closed loop (after :meth:`reset`)."""
        if self._loop is None:
            raise RuntimeError("call reset() first")
        return self._loop
