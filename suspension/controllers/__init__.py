"""Controllers: observation in, control-link angle targets out.

>>> from suspension.controllers import make, available
>>> ctrl = make("passive")

Every controller follows :class:`~suspension.controllers.base.Controller`; the
registry maps ``--controller`` names to factories that import heavy packages
lazily.
"""

from __future__ import annotations

from typing import Any

from suspension.controllers.base import LINK_LIMIT, Controller, Observation
from suspension.controllers.registry import UnknownControllerError, available, describe, make, register


def _passive(**kwargs: Any) -> Controller:
    from suspension.controllers.passive import PassiveController

    return PassiveController(**kwargs)


register("passive", _passive, "torsion springs at the control-link hinges, no servo")


def _pid(config: str | None = None, **kwargs: Any) -> Controller:
    from suspension.controllers.pid import make_pid

    return make_pid(config, **kwargs)


register("pid", _pid, "PID on estimated pitch and roll with a pose schedule on the obstacle distance (tuned gains)")


def _mpc(config: str | None = None, **kwargs: Any) -> Controller:
    from suspension.controllers.mpc import make_mpc  # OSQP/qpsolvers load here

    return make_mpc(config, **kwargs)


register("mpc", _mpc, "MPC on pitch and roll (CasADi model, terrain preview, its own posture plan), OSQP QP")


def _sac(policy: str | None = None, **kwargs: Any) -> Controller:
    from suspension.controllers.sac import SacController  # loads torch only when built

    return SacController(policy, **kwargs)


register("sac", _sac, "Soft Actor-Critic policy (shipped policies/sac_step.zip, or policy=PATH), acting every step")

__all__ = [
    "LINK_LIMIT",
    "Controller",
    "Observation",
    "UnknownControllerError",
    "available",
    "describe",
    "make",
    "register",
]
