"""The controller interface: observation in, link targets out.

A controller is reset with a seed and then asked, once per control period, to
turn an :class:`~suspension.task.observation.Observation` into four
control-link angle targets (radians, in the paper's order ``[rear_left,
rear_right, front_left, front_right]``), or ``None`` when it commands nothing
(the passive suspension). The observation is built by the task's closed loop
from the estimator's output, the terrain perception and the rover's own
encoders; it never contains ground truth, and it carries the control period
(``obs.dt``) so that no controller assumes one.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from suspension.sim.kinematics import LINK_LIMIT
from suspension.task.observation import NO_OBSTACLE_DISTANCE, OBS_BOUND, Observation
from suspension.types import Array


@runtime_checkable
class Controller(Protocol):
    """Turns observations into control-link angle targets."""

    name: str
    """Registry name."""
    actuation: str
    """``"servo"`` (commands link angles) or ``"passive"`` (torsion springs, no commands)."""

    def reset(self, *, seed: int | None = None) -> None:
        """Start a new episode; a seed fixes any randomness."""
        ...

    def act(self, obs: Observation) -> Array | None:
        """Four link-angle targets (rad, paper order) or ``None`` to command nothing."""
        ...


def label(controller: Controller) -> str:
    """How results name a controller: its ``label`` when it has one (a loaded policy's file), else its name."""
    return str(getattr(controller, "label", controller.name))


def side_targets(front_left: float, front_right: float, rear_left: float, rear_right: float) -> Array:
    """Assemble targets in the paper's order from named angles."""
    return np.array([rear_left, rear_right, front_left, front_right], dtype=float)


__all__ = ["LINK_LIMIT", "NO_OBSTACLE_DISTANCE", "OBS_BOUND", "Array", "Controller", "Observation", "label"]
