"""``suspension-eval view``: one controller in MuJoCo's interactive viewer, stepped in real time.

Example::

    suspension-eval view --controller mpc
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import Any

from suspension.controllers import Controller, make
from suspension.evaluation.commands import common, flags
from suspension.settings import SettingsError, check_range

VIEW_HINT = f"view opens a window: run it on a desktop, or under a virtual display (xvfb-run -a {flags.PROG} view ...)"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``view`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "view",
        help="watch one controller in MuJoCo's interactive viewer, in real time",
        description="Open MuJoCo's viewer (mujoco.viewer.launch_passive) on the closed loop and step it in real time; "
        "close the window (or wait --max-seconds) to end. Needs a display.",
        formatter_class=flags.Formatter,
        epilog=flags.examples(
            "suspension-eval view --controller mpc", "suspension-eval view --controller passive --realtime 0.5"
        ),
    )
    flags.controller_flags(p, one=True)
    flags.scenario_flags(p, seed_help="the episode's seed")
    p.add_argument(
        "--realtime", type=flags.float_arg, default=1.0, metavar="X", help="simulated seconds per wall second"
    )
    p.add_argument(
        "--max-seconds",
        type=flags.float_arg,
        metavar="S",
        help="close the viewer after this many wall seconds (default: never)",
    )
    p.add_argument("--exit-at-end", action="store_true", help="close the viewer when the episode ends")
    p.set_defaults(func=run)
    return p


def _check_display() -> None:
    """Refuse ``view`` without a display (MuJoCo's viewer would end the process with a bare GLFW error)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise common.CliError(f"no display (neither DISPLAY nor WAYLAND_DISPLAY is set): {VIEW_HINT}")
    try:
        import glfw
    except ImportError:
        return  # the viewer reports it
    import warnings

    # GLFW warns and returns False when it cannot open the display; initialised once, the viewer reuses it.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if not glfw.init():
            raise common.CliError(f"cannot open the display {os.environ.get('DISPLAY', '')!r}: {VIEW_HINT}")


def run(args: argparse.Namespace) -> int:
    """Run the ``view`` subcommand (needs a display)."""
    import mujoco.viewer

    from suspension.sim.viewer import close_viewer, follow
    from suspension.task import rules
    from suspension.task.loop import build_loop

    names = common.controller_names(args.controller)
    if len(names) != 1:
        raise common.CliError(f"--controller {args.controller!r}: view shows one controller at a time")
    try:
        check_range("--realtime", args.realtime, 0.01, 100.0)
        if args.max_seconds is not None:
            check_range("--max-seconds", args.max_seconds, 0.1, 86400.0, unit="s")
    except SettingsError as exc:
        raise common.CliError(str(exc)) from None
    scenario = common.build_scenario(args)
    common.for_rover(names, scenario.rover, explicit=True)
    kwargs = common.policy_kwargs(args, names)
    _check_display()
    ctrl: Controller = make(names[0], **kwargs.get(names[0], {}))
    loop = build_loop(scenario, ctrl.actuation, scenario.seed)
    obs = loop.reset(seed=scenario.seed, speed=scenario.speed)
    ctrl.reset(seed=scenario.seed)
    sim = loop.sim
    limit = scenario.limit()
    start = time.perf_counter()
    outcome = ""
    peak = 0.0
    with mujoco.viewer.launch_passive(sim.model, sim.data) as viewer:
        follow(viewer, sim.model)  # the camera stays on the chassis as it drives off
        while viewer.is_running():
            wall = time.perf_counter() - start
            if args.max_seconds is not None and wall >= args.max_seconds:
                break
            if not outcome:
                obs = loop.step(ctrl.act(obs))
                truth = loop.truth()
                peak = max(peak, abs(truth.pitch))
                if rules.flipped(truth.pitch, truth.roll):
                    outcome = "flipped"
                elif sim.overturned():
                    outcome = "overturned"
                elif rules.crossed(sim):
                    outcome = "crossed"
                elif sim.time >= limit:
                    outcome = "timeout"
                if outcome:
                    print(f"{ctrl.name}: {outcome} at t={sim.time:.2f} s, peak pitch {math.degrees(peak):.2f} deg")
                viewer.sync()
            if outcome and args.exit_at_end:
                break
            # Real time: wait until the wall clock catches up with the simulation.
            lag = sim.time / args.realtime - (time.perf_counter() - start)
            time.sleep(max(0.0, min(lag, 0.05)) if not outcome else 0.05)
        # The viewer renders on its own thread: it must end before the model and data it reads go away.
        close_viewer(viewer)
    return 0
