"""How a learned policy's action becomes link targets: absolute, or a residual on a classical controller.

:class:`ActionHead` is shared by the training env and the
:class:`~suspension.controllers.sac.SacController` adapter, so a policy acts the
same way in both. With the normalised action ``a`` in ``[-1, 1]^k``:

* ``form: absolute`` (the paper's): the four link targets are ``u = 37 deg * a``.
* ``form: delta`` (a rate): each action moves the previous targets,
  ``u_t = clip(u_{t-1} + s * a, -37 deg, 37 deg)`` with ``s = scale_deg`` per
  control period, from the rest pose at the start; exploration noise then
  integrates into held postures instead of 50 Hz jitter.
* ``form: residual``: a classical controller (``base``, a registry name, e.g. the
  tuned ``pid``) runs every control step on the same observation, and the policy
  corrects it: ``u = clip(u_base + s * a, -37 deg, 37 deg)`` with ``s =
  scale_deg``. The zero action is the base controller itself, so learning starts
  from a policy that already crosses, and a small ``s`` bounds how far a bad
  update can move the links. The policy also sees the base command (deg,
  :meth:`ActionHead.features`): the residual is a function of what it corrects.

``symmetric: true`` gives the policy two actions, ``[rear, front]``, each applied
to the left and the right link alike: ``u = [a_r, a_r, a_f, a_f]`` (scaled as
above). The policy then cannot roll the chassis; on a step square to the path
the roll is the base controller's alone (zero with the rest pose). Left/right
corrections (a yawed face) stay the base controller's job.

Far from the face (farther than the run's ``act_distance``, or no face ahead)
the policy does not act: the links take the base command (residual) or the
rest pose (absolute).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from suspension.settings import check_choice, check_range
from suspension.sim.kinematics import LINK_LIMIT
from suspension.task.observation import OBS_BOUND, Observation
from suspension.types import Array, clip_in_place

ACTION_FORMS = ("absolute", "delta", "residual")
"""How an action maps to link targets (module docstring)."""
_MIRROR = np.array([0, 0, 1, 1])
"""Symmetric actions ``[rear, front]`` to the paper's link order ``[rl, rr, fl, fr]``."""


@dataclass(frozen=True)
class ActionSettings:
    """The policy's action: its form, size and, for a residual, the controller it corrects."""

    form: str = "absolute"
    """``absolute`` (targets = 37 deg x action), ``delta`` (previous targets + ``scale_deg`` x action) or
    ``residual`` (base controller + ``scale_deg`` x action)."""
    base: str = "pid"
    """Registered controller a residual corrects (ignored when absolute)."""
    scale_deg: float = 8.0
    """Residual: the link correction of a full action, deg; delta: the change of a full action per period."""
    symmetric: bool = False
    """Two actions (rear, front), each applied to the left and right link alike (no roll by construction)."""

    def __post_init__(self) -> None:
        check_choice("action form", self.form, ACTION_FORMS)
        check_range("action scale_deg", self.scale_deg, 0.1, float(np.degrees(LINK_LIMIT)), unit="deg")
        if self.form == "residual":
            from suspension.controllers.registry import available

            check_choice("action base", self.base, [n for n in available() if n != "sac"])

    @property
    def size(self) -> int:
        """Number of actions the policy outputs."""
        return 2 if self.symmetric else 4

    @property
    def features(self) -> int:
        """Observation values the head appends (the base command, residual only)."""
        return 4 if self.form == "residual" else 0


class ActionHead:
    """Turns the policy's normalised action into link targets (module docstring)."""

    def __init__(self, settings: ActionSettings | None = None, **kwargs: Any) -> None:
        """Build the head and, for a residual, its base controller.

        Args:
            settings: The action settings (default: absolute, four actions).
            **kwargs: Passed to the base controller's factory.
        """
        self.settings = s = settings or ActionSettings()
        self.base: Any = None
        if s.form == "residual":
            from suspension.controllers.registry import make

            self.base = make(s.base, **kwargs)
        self._scale = LINK_LIMIT if s.form == "absolute" else float(np.radians(s.scale_deg))
        self._rest = np.zeros(4)
        self.command = self._rest
        self.last = self._rest
        """The targets of the latest :meth:`targets` call (rad; the rest pose after :meth:`reset`)."""
        """The base command of the latest :meth:`observe` (rad; the rest pose when absolute)."""

    def reset(self, *, seed: int | None = None) -> None:
        """Reset the base controller for a new episode."""
        if self.base is not None:
            self.base.reset(seed=seed)
        self.command = self._rest
        self.last = self._rest

    def observe(self, obs: Observation) -> Array:
        """Run the base controller on this step's observation (every step, far or near); its command."""
        if self.base is not None:
            cmd = self.base.act(obs)
            self.command = self._rest if cmd is None else np.asarray(cmd, dtype=float)
        return self.command

    def features(self) -> np.ndarray[Any, np.dtype[np.float32]]:
        """The base command in degrees (clipped to the observation bound) for the policy's input; empty if absolute."""
        if self.base is None:
            return np.zeros(0, dtype=np.float32)
        return np.clip(np.degrees(self.command), -OBS_BOUND, OBS_BOUND).astype(np.float32)

    def targets(self, action: Any) -> Array:
        """Link targets (rad, paper order) for a normalised action and the latest base command."""
        a = clip_in_place(np.array(action, dtype=np.float64).reshape(self.settings.size), -1.0, 1.0)
        if self.settings.symmetric:
            a = a[_MIRROR]
        if self.settings.form == "delta":
            self.last = clip_in_place(self.last + a * self._scale, -LINK_LIMIT, LINK_LIMIT)
        elif self.base is None:
            self.last = a * self._scale
        else:
            self.last = clip_in_place(self.command + a * self._scale, -LINK_LIMIT, LINK_LIMIT)
        return self.last.copy()  # the caller may clip its copy into the reachable set; the head keeps its own
