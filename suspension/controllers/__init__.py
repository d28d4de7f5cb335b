"""Controllers: observation in, control-link angle targets out.

>>> from suspension.controllers import make, available
>>> ctrl = make("passive")

Every controller follows :class:`~suspension.controllers.base.Controller`; the
registry maps ``--controller`` names to factories that import heavy packages
lazily.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from suspension.controllers.base import LINK_LIMIT, Controller, Observation
from suspension.controllers.registry import (
    UnknownControllerError,
    available,
    describe,
    fingerprint,
    make,
    register,
    sources,
)


def _passive(**kwargs: Any) -> Controller:
    from suspension.controllers.passive import PassiveController

    return PassiveController(**kwargs)


register("passive", _passive, "torsion springs at the control-link hinges, no servo")


def _pid(config: str | None = None, **kwargs: Any) -> Controller:
    from suspension.controllers.pid import make_pid

    return make_pid(config, **kwargs)


def _pid_sources(**kwargs: Any) -> list[Path]:
    from suspension.controllers.pid import pid_sources

    return pid_sources(**kwargs)


register(
    "pid",
    _pid,
    "PID on estimated pitch and roll with a pose schedule on the obstacle distance (tuned gains)",
    _pid_sources,
)


def _mpc(config: str | None = None, **kwargs: Any) -> Controller:
    from suspension.controllers.mpc import make_mpc  # OSQP/qpsolvers load here

    return make_mpc(config, **kwargs)


def _mpc_sources(**kwargs: Any) -> list[Path]:
    from suspension.controllers.mpc import mpc_sources

    return mpc_sources(**kwargs)


register(
    "mpc", _mpc, "MPC on pitch and roll (CasADi model, terrain preview, its own posture plan), OSQP QP", _mpc_sources
)


def _sac(policy: str | None = None, **kwargs: Any) -> Controller:
    from suspension.controllers.sac import SacController  # loads torch only when built

    return SacController(policy, **kwargs)


def _sac_sources(policy: str | None = None, **kwargs: Any) -> list[Path]:
    from suspension.controllers.sac import sac_sources

    return sac_sources(policy, **kwargs)


register(
    "sac",
    _sac,
    "Soft Actor-Critic policy (shipped policies/sac_step.zip, or policy=PATH), acting every step",
    _sac_sources,
)

__all__ = [
    "LINK_LIMIT",
    "Controller",
    "Observation",
    "UnknownControllerError",
    "available",
    "describe",
    "fingerprint",
    "make",
    "register",
    "sources",
]
