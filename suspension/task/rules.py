"""The episode rules: when an episode ends, how it ended, and the paper's limits.

Every rule that decides an episode lives here, read by the evaluation harness
and the gymnasium task alike:

* **crossed**: every wheel centre past the terrain's finish line (for a step:
  on top, :data:`~suspension.sim.terrain.FINISH_MARGIN` past the face); the
  harness then records :data:`SETTLE_TIME` more to catch the last rebound.
* **flipped**: true ``|pitch|`` or ``|roll|`` past :data:`FLIP_LIMIT_DEG`.
* **overturned**: a bogie rotated past 90 deg relative to its parent link.
* **timeout**: the time limit (the run to the last face at the commanded speed
  plus the paper's :data:`PAPER_STEPS` control steps) ran out; it is named
  **stalled** when the chassis advanced less than :data:`STALL_DISTANCE` over the
  last :data:`STALL_WINDOW` seconds (a wheel held at a face), and the wheel
  pair held is named.

The paper's own task (the gymnasium env, :func:`paper_reward`) ends an episode
on ``|pitch| > 20 deg`` or ``|yaw| > 10 deg`` (-100), on crossing (+100), or
after 430 agent steps (-50).
"""

from __future__ import annotations

import math

import numpy as np

from suspension.sim.rover import RoverSim

PAPER_STEPS = 430
"""The paper's episode limit in control steps after the approach."""
PITCH_LIMIT_DEG = 20.0
"""The paper's pitch limit (its episodes end past it; the harness counts it as ``exceeded_20deg``)."""
YAW_LIMIT_DEG = 10.0
"""The paper's yaw limit."""
FLIP_LIMIT_DEG = 60.0
"""|pitch| or |roll| beyond which the rover counts as flipped."""
FLIP_LIMIT = math.radians(FLIP_LIMIT_DEG)
""":data:`FLIP_LIMIT_DEG` in rad."""
SETTLE_TIME = 1.0
"""Seconds recorded after crossing."""
STALL_WINDOW = 2.0
"""Seconds over which a timed-out rover must have advanced :data:`STALL_DISTANCE` not to count as stalled."""
STALL_DISTANCE = 0.05
"""Forward chassis travel, m, below which the last :data:`STALL_WINDOW` seconds count as a stall."""
ACT_DISTANCE = 1.2
"""A learned policy takes over when the chassis centre is this close to the face, m (the paper's
threshold distance; the env and the SAC adapter share it)."""

CRASH_REWARD = -100.0
CROSS_REWARD = 100.0
TIMEOUT_REWARD = -50.0

OUTCOMES = ("crossed", "stalled", "flipped", "overturned", "timeout")
"""How a harness episode ends; every one but ``crossed`` is a failure."""
FAILURES = OUTCOMES[1:]
WHEEL_PAIRS = ("front", "middle", "rear")


def crossed(sim: RoverSim) -> bool:
    """Whether every wheel is past the terrain's finish line (for a step: on top, past the face)."""
    finish = sim.finish_x()
    # Six Python floats: cheaper than a numpy reduction every step; a NaN compares False, as in numpy.
    return all(x > finish for x in sim.wheel_x())


def flipped(pitch: float, roll: float) -> bool:
    """Whether a true attitude counts as a flip."""
    return abs(pitch) > FLIP_LIMIT or abs(roll) > FLIP_LIMIT


def held_wheels(sim: RoverSim) -> str:
    """Which wheel pair is held at the next face (``""`` when no face is ahead).

    The foremost pair (front, middle, rear) with a wheel centre still short of
    the face: the one that has not climbed it.
    """
    face = sim.next_face()
    if face is None:
        return ""
    x = sim.wheel_positions()[:, 0]  # order FL, ML, RL, FR, MR, RR
    for k, pair in enumerate(WHEEL_PAIRS):
        if min(x[k], x[k + 3]) < face.x:
            return f"{pair} wheels at the face"
    return "past the face"


def timeout_outcome(chassis_x: np.ndarray, control_hz: float) -> str:
    """``stalled`` or ``timeout`` for an episode that ran out of time, from its chassis x trace."""
    window = max(1, round(STALL_WINDOW * control_hz))
    if len(chassis_x) > window and chassis_x[-1] - chassis_x[-1 - window] < STALL_DISTANCE:
        return "stalled"
    return "timeout"


def paper_reward(
    pitch: float, yaw: float, is_crossed: bool, steps: int, max_steps: int = PAPER_STEPS
) -> tuple[float, str]:
    """The paper's sparse reward and the outcome it ends on.

    Args:
        pitch: True chassis pitch, rad.
        yaw: True chassis yaw, rad.
        is_crossed: Whether the rover has crossed the step.
        steps: Agent steps taken so far in the episode (this one included).
        max_steps: Steps allowed without crossing.

    Returns:
        ``(reward, outcome)`` with outcome ``"pitch"``, ``"yaw"``, ``"crossed"``,
        ``"timeout"`` or ``""`` (episode goes on, reward 0).
    """
    if abs(math.degrees(pitch)) > PITCH_LIMIT_DEG:
        return CRASH_REWARD, "pitch"
    if abs(math.degrees(yaw)) > YAW_LIMIT_DEG:
        return CRASH_REWARD, "yaw"
    if is_crossed:
        return CROSS_REWARD, "crossed"
    if steps >= max_steps:
        return TIMEOUT_REWARD, "timeout"
    return 0.0, ""
