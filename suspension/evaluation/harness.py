"""Run controllers on scenarios, record traces, score them from ground truth.

An episode builds (or reuses) the scenario's closed loop with
:func:`~suspension.task.loop.build_loop`, resets it and the controller with the
episode seed, then once per control period asks the controller for link
targets (timing the call), steps the loop and records a row of the trace. It
ends by the task's rules (:mod:`suspension.task.rules`): crossed (plus
:data:`~suspension.task.rules.SETTLE_TIME` to catch the last wheel's rebound),
flipped, a bogie overturned, or out of time, and names its ``outcome``
(``crossed``, ``stalled``, ``flipped``, ``overturned``, ``timeout``).
Controllers only ever see the :class:`~suspension.task.observation.Observation`.

A :class:`ControllerResult` summarises its episodes so that failure looks like
failure: the outcome counts are over every episode, while the performance
figures (peak pitch and every other metric's mean, min and max) are over the
episodes that crossed only; a controller that crossed none has no figures
(NaN), never the figures of its failed runs.
"""

from __future__ import annotations

import functools
import math
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from suspension.analysis.world_floor import world_floor
from suspension.controllers import Controller, make
from suspension.controllers.base import label
from suspension.evaluation.metrics import TRACE_COLUMNS, aggregate, episode_metrics
from suspension.sim.terrain import StepTerrain
from suspension.task import rules
from suspension.task.loop import ClosedLoop, build_loop
from suspension.task.preview import map_preview
from suspension.task.scenario import Scenario
from suspension.types import Array


@dataclass
class Episode:
    """One recorded and scored episode."""

    seed: int
    trace: dict[str, Array]
    metrics: dict[str, Any]
    qpos: Array | None = None
    """The rover's joint positions at each trace row (for rendering), shape (rows, nq)."""


@dataclass
class ControllerResult:
    """A controller's episodes on one scenario, and their aggregate."""

    controller: str
    """How the results name the controller (its registry name, or a loaded policy's algorithm and file)."""
    episodes: list[Episode] = field(default_factory=list)
    actuation: str = "servo"
    """``servo`` or ``passive`` (which plant the episodes ran on)."""

    @property
    def summary(self) -> dict[str, dict[str, float]]:
        """Mean/min/max of every metric: outcome rates over every episode, the rest over crossing ones only."""
        return summarise([e.metrics for e in self.episodes])

    @property
    def outcomes(self) -> dict[str, int]:
        """How many episodes ended in each outcome (every outcome named, zeros included)."""
        return count_outcomes([e.metrics for e in self.episodes])


def summarise(episodes: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """:func:`~suspension.evaluation.metrics.aggregate` with failures kept out of the performance figures."""
    return aggregate(episodes, performance=[e for e in episodes if e["success"]])


def count_outcomes(episodes: Iterable[dict[str, Any]]) -> dict[str, int]:
    """Episodes per outcome, in the order of :data:`~suspension.task.rules.OUTCOMES`."""
    counts = Counter(str(e["outcome"]) for e in episodes)
    return {k: counts.get(k, 0) for k in rules.OUTCOMES}


def episode_floors(terrain: Any) -> tuple[float, float]:
    """A world's (pitch floor, roll floor), deg, for its episodes' metrics.

    A square, sharp step across the path is the step floor of :func:`suspension.analysis.floor.floor_deg`
    (the tables' column, bit for bit; the general solver agrees to 1e-4 deg) with no roll (both sides alike);
    every other terrain is :func:`~suspension.analysis.world_floor.world_floor`'s.
    """
    if isinstance(terrain, StepTerrain) and terrain.yaw_deg == 0.0 and terrain.edge_radius == 0.0:
        return step_floor(terrain.height), 0.0
    floor = world_floor(terrain)
    return floor.pitch_deg, floor.roll_deg


@functools.lru_cache(maxsize=16)
def step_floor(height: float) -> float:
    """:func:`suspension.analysis.floor.floor_deg` of a square step ``height`` m high, cached in-process."""
    from suspension.analysis.floor import floor_deg

    return floor_deg(height)


def run_episode(controller: Controller, scenario: Scenario, seed: int, loop: ClosedLoop | None = None) -> Episode:
    """Run and score one episode.

    Args:
        controller: The controller (reset here with ``seed``).
        scenario: The scenario.
        seed: Seed of this episode (noise realisation, seeded terrain, controller randomness).
        loop: A closed loop built for this scenario and the controller's
            actuation, to reuse between episodes; built if ``None`` or if it
            was built on another terrain.
    """
    if scenario.rover != "fivebar" and controller.actuation != "passive":
        raise ValueError(f"the {scenario.rover} rover is passive: controller {controller.name!r} cannot drive it")
    terrain = scenario.build_terrain(seed)
    if loop is None or loop.sim.terrain != terrain or loop.faults != scenario.faults:
        loop = build_loop(scenario, controller.actuation, seed)
    sim = loop.sim
    obs = loop.reset(seed=seed, speed=scenario.speed)
    controller.reset(seed=seed)
    faces = sim.faces()
    face = faces[0] if faces else None
    hz = scenario.physics.control_hz
    n_max = math.ceil(scenario.limit() * hz)
    rows = np.full((n_max, len(TRACE_COLUMNS)), np.nan)
    qpos = np.zeros((n_max, sim.model.nq))
    col = {name: i for i, name in enumerate(TRACE_COLUMNS)}
    # Every column's index as a local, looked up once (a dict look-up per column per step adds up).
    c_t, c_x, c_y, c_z, c_speed = col["t"], col["x"], col["y"], col["z"], col["speed"]
    c_pitch, c_roll, c_yaw, c_rate = col["pitch_true"], col["roll_true"], col["yaw_true"], col["pitch_rate_true"]
    c_pitch_est, c_roll_est, c_vacc = col["pitch_est"], col["roll_est"], col["vertical_accel"]
    c_links, c_cmds = slice(col["link_rl"], col["link_fr"] + 1), slice(col["cmd_rl"], col["cmd_fr"] + 1)
    c_torques, c_rates = slice(col["torque_rl"], col["torque_fr"] + 1), slice(col["rate_rl"], col["rate_fr"] + 1)
    c_contacts = slice(col["contact_fl"], col["contact_rr"] + 1)
    c_closure, c_ctrl = col["closure_violation"], col["ctrl_time"]
    c_front, c_middle, c_rear = col["front_axle_x"], col["middle_axle_x"], col["rear_axle_x"]
    c_dist_est, c_h_est = col["distance_est"], col["height_est"]
    c_dist_true, c_h_true = col["distance_true"], col["height_true"]
    c_profile = col["profile_err"]
    no_cmd = np.full(4, np.nan)
    # Exact perception hands the controller the map's own distance and height: the truth columns are those.
    exact = loop.perception.spec.exact
    cross_index: int | None = None
    outcome = ""
    finish = sim.finish_x()
    settle_steps = int(rules.SETTLE_TIME * hz)
    n = 0
    prev_vz = float(sim.chassis_velocity()[2])
    dt = scenario.physics.control_dt
    for n in range(n_max):
        t0 = time.perf_counter_ns()
        targets = controller.act(obs)
        ctrl_time = (time.perf_counter_ns() - t0) * 1e-9
        obs = loop.step(targets)
        truth = loop.truth()
        pos = sim.chassis_position()
        vel = sim.chassis_velocity()
        yaw = sim.chassis_pitch_roll_yaw()[2]  # cached with the pitch and roll the truth just read
        wx = sim.wheel_x()  # order FL, ML, RL, FR, MR, RR
        vz = float(vel[2])
        row = rows[n]
        row[c_t] = sim.time
        row[c_x], row[c_y], row[c_z] = pos[0], pos[1], pos[2]
        row[c_speed] = vel[0]
        row[c_pitch], row[c_roll], row[c_yaw] = truth.pitch, truth.roll, yaw
        row[c_pitch_est], row[c_roll_est] = obs.pitch, obs.roll
        row[c_rate] = truth.pitch_rate
        row[c_vacc] = (vz - prev_vz) / dt
        prev_vz = vz
        row[c_links] = obs.link_angles
        row[c_cmds] = targets if targets is not None else no_cmd
        row[c_torques] = sim.link_torques()
        row[c_rates] = obs.link_rates
        row[c_contacts] = sim.wheel_contacts()
        row[c_closure] = sim.closure_violation()
        row[c_ctrl] = ctrl_time
        row[c_front] = max(wx[0], wx[3])
        row[c_middle] = max(wx[1], wx[4])
        row[c_rear] = max(wx[2], wx[5])
        row[c_dist_est], row[c_h_est] = obs.distance, obs.obstacle_height
        if exact:
            row[c_dist_true], row[c_h_true] = obs.distance, obs.obstacle_height
            row[c_profile] = 0.0  # the preview handed over is the map's own at this pose
        else:
            row[c_dist_true], row[c_h_true] = loop.terrain_truth()
            err = obs.preview - map_preview(sim.terrain, pos)
            row[c_profile] = math.sqrt(float(np.mean(err * err)))
        qpos[n] = sim.data.qpos
        if rules.flipped(truth.pitch, truth.roll):
            outcome = "flipped"
            break
        if sim.overturned():
            outcome = "overturned"
            break
        if cross_index is None and all(x > finish for x in wx):
            cross_index = n
        if cross_index is not None and n - cross_index >= settle_steps:
            break
    trace = {name: rows[: n + 1, i].copy() for name, i in col.items()}
    detail = ""
    if not outcome:
        if cross_index is not None:
            outcome = "crossed"
        else:
            outcome = rules.timeout_outcome(trace["x"], hz)
            detail = rules.held_wheels(sim)
    floors = episode_floors(terrain) if scenario.rover == "fivebar" else (math.nan, math.nan)  # five-bar only
    metrics = episode_metrics(
        trace,
        face_x=face.x if face else None,
        cross_index=cross_index,
        outcome=outcome,
        failure=f"{outcome} ({detail})" if detail else outcome,
        floor_deg=floors[0],
        roll_floor_deg=floors[1],
    )
    if scenario.faults:
        metrics.update(fault_metrics(controller, loop))
    return Episode(seed=seed, trace=trace, metrics=metrics, qpos=qpos[: n + 1].copy())


def fault_metrics(controller: Controller, loop: ClosedLoop) -> dict[str, Any]:
    """What a faulted episode adds to its metrics: the faults, when each fired, what the controller detected.

    ``detected`` lists the controller's own detections (``"rear_left link at 5.62 s"``; a controller
    without a fault monitor detects nothing), so a table can say whether it noticed.
    """
    fired = loop.schedule.fired if loop.schedule is not None else []
    monitor = getattr(controller, "monitor", None)
    events = list(getattr(monitor, "events", []))
    return {
        "faults": "; ".join(f.spec() for f in loop.faults),
        "fault_fired_s": "; ".join("-" if t is None else f"{t:.2f}" for t in fired),
        "detected": "; ".join(f"{what} at {t:.2f} s" for t, what in events),
    }


def evaluate(
    controller: str | Controller,
    scenario: Scenario,
    *,
    episodes: int = 1,
    on_episode: Callable[[Episode], None] | None = None,
    controller_kwargs: dict[str, Any] | None = None,
    world: Callable[[Scenario, int], Scenario] | None = None,
) -> ControllerResult:
    """Run ``episodes`` seeded episodes of one controller on one scenario.

    Args:
        controller: A registered name or a controller instance.
        scenario: The scenario; episode ``i`` uses seed ``scenario.seed + i``.
        episodes: Number of episodes.
        on_episode: Called after each episode (progress reporting).
        controller_kwargs: Passed to the registry factory when ``controller`` is a name.
        world: The episode's world from the scenario and its seed (a protocol's ``world``); default:
            the scenario itself, every seed (the paper's world).
    """
    ctrl = make(controller, **(controller_kwargs or {})) if isinstance(controller, str) else controller
    loop: ClosedLoop | None = None
    built: Scenario | None = None
    result = ControllerResult(controller=label(ctrl), actuation=ctrl.actuation)
    for seed in seeds(scenario, episodes):
        scen = scenario if world is None else world(scenario, seed)
        if loop is None or scen != built or loop.sim.terrain != scen.build_terrain(seed):
            loop, built = build_loop(scen, ctrl.actuation, seed), scen
        ep = run_episode(ctrl, scen, seed, loop)
        result.episodes.append(ep)
        if on_episode is not None:
            on_episode(ep)
    return result


def seeds(scenario: Scenario, episodes: int) -> Iterable[int]:
    """The episode seeds of a scenario."""
    return range(scenario.seed, scenario.seed + episodes)
