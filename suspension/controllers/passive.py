"""The passive suspension: torsion springs at the control-link hinges, no commands."""

from __future__ import annotations

from suspension.task.observation import Observation
from suspension.types import Array


class PassiveController:
    """Commands nothing; the scenario's torsion springs hold the links."""

    name = "passive"
    actuation = "passive"

    def reset(self, *, seed: int | None = None) -> None:
        """Nothing to reset."""

    def act(self, obs: Observation) -> Array | None:
        """Always ``None``: the springs act, not a controller."""
        del obs
        return None
