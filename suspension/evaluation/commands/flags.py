"""The flags several ``suspension-eval`` subcommands share, and their argument types.

Each subcommand's module (:mod:`suspension.evaluation.commands`) builds its own
subparser from these groups (the controller, the scenario, parallel episodes, the
progress bar) plus its own flags, so a flag reads and validates the same way
wherever it appears.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from suspension.controllers import available
from suspension.estimation.factory import ESTIMATORS
from suspension.estimation.imu import PRESETS
from suspension.evaluation.helpformat import HelpFormatter
from suspension.evaluation.parallel import BACKENDS
from suspension.sim.physics import PhysicsSettings
from suspension.sim.scene import ROVERS
from suspension.task import terrains
from suspension.task.faults import SYNTAX as FAULT_SYNTAX
from suspension.task.perception import PRESETS as PERCEPTION_PRESETS
from suspension.task.scenario import Scenario

PROG = "suspension-eval"


class Formatter(HelpFormatter):
    """Defaults shown where informative; descriptions wrapped, examples kept as written."""


# ----------------------------------------------------------------------------- argument types
def _number(kind: type, name: str) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {'whole ' if kind is int else ''}number") from None

    parse.__name__ = name  # argparse names the type in its message
    return parse


int_arg = _number(int, "int")
"""A whole number (argparse's ``type``), refused with the text named."""
float_arg = _number(float, "float")
"""A number (argparse's ``type``), refused with the text named."""


def path_arg(text: str) -> Path:
    """A file or directory name (argparse's ``type``): an empty one is refused."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path: give a file or directory name")
    return Path(text)


# ----------------------------------------------------------------------------- flag groups
def controller_flags(p: argparse.ArgumentParser, *, one: bool = False, policy: bool = True) -> None:
    """``--controller`` (one, or a comma list or all) and, with ``policy``, ``--policy``."""
    names = available()
    if one:
        p.add_argument("--controller", default="mpc", help=f"the controller: one of {', '.join(names)}")
    else:
        p.add_argument("--controller", default="all", help=f"one of {', '.join(names)}, a comma list, or all")
    if policy:
        p.add_argument(
            "--policy",
            type=path_arg,
            metavar="PATH",
            help="a saved SB3 model (SAC/TD3/DDPG/PPO) for the sac controller",
        )


def scenario_flags(p: argparse.ArgumentParser, *, terrain: bool = True, seed_help: str = "") -> None:
    """The scenario group: terrain (unless ``terrain`` is false), rover, speed, sensing, faults, seed."""
    g = p.add_argument_group("scenario")
    if terrain:
        g.add_argument(
            "--scenario",
            "--terrain",
            dest="terrain",
            default=None,
            metavar="TERRAIN",
            help=f"terrain: one of {', '.join(terrains.available())} (default: step); under --protocol terrain, "
            "a comma list of families restricts the run to them (default: every family)",
        )
        g.add_argument("--rover", default="fivebar", choices=ROVERS, help="rover")
        g.add_argument(
            "--step-height", type=float_arg, default=0.32, metavar="M", help="step height (drop: its depth), m"
        )
        g.add_argument("--roughness", type=float_arg, default=0.03, metavar="M", help="RMS height of rough ground, m")
    g.add_argument("--speed", type=float_arg, default=0.7, metavar="MPS", help="commanded forward speed, m/s")
    g.add_argument("--friction", type=float_arg, default=1.0, metavar="MU", help="wheel-terrain sliding friction")
    g.add_argument("--payload-kg", type=float_arg, default=0.0, metavar="KG", help="payload on the chassis, kg")
    g.add_argument("--imu-noise", default=Scenario.imu_noise, choices=PRESETS, help="IMU noise preset")
    g.add_argument("--estimator", default=Scenario.estimator, choices=list(ESTIMATORS), help="attitude estimator")
    g.add_argument(
        "--perception",
        default=None,
        choices=PERCEPTION_PRESETS,
        help="terrain perception (default: the protocol's; paper: ideal, the map's exact distance and height)",
    )
    g.add_argument(
        "--spring-rate",
        type=float_arg,
        default=PhysicsSettings.spring_rate,
        metavar="NM_PER_RAD",
        help="passive torsion spring rate, N m/rad",
    )
    g.add_argument(
        "--seed", type=int_arg, default=0, help=seed_help or "seed of the first episode (episode i: seed + i)"
    )
    g.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help=f"inject a fault (repeatable; several per episode allowed): {FAULT_SYNTAX}",
    )


def parallel_flags(p: argparse.ArgumentParser) -> None:
    """The parallel-episodes group: ``--seeds``, ``--jobs``, ``--backend``, ``--ray-address``."""
    g = p.add_argument_group("parallel episodes")
    g.add_argument("--seeds", type=int_arg, default=3, help="episodes (seeds) per cell")
    g.add_argument("--jobs", type=int_arg, default=1, help="parallel worker processes")
    g.add_argument("--backend", default="local", choices=BACKENDS, help="where the episodes run")
    g.add_argument("--ray-address", help="an existing Ray cluster's address (default: start a local instance)")


def progress_flag(p: argparse.ArgumentParser) -> None:
    """``--no-progress``."""
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def examples(*lines: str) -> str:
    """An epilog of example command lines, as ``--help`` prints them."""
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)
