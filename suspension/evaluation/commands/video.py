"""``suspension-eval video``: each controller's traversal rendered side by side (.mp4, .gif, or a .png still).

Example::

    suspension-eval video traversal.mp4 --controller passive,mpc
"""

from __future__ import annotations

import argparse
from typing import Any

from suspension.evaluation.commands import common, flags
from suspension.outputs import write_files


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``video`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "video",
        help="render each controller's traversal side by side (.mp4, .gif, or a .png still)",
        description="Run one episode per controller and render it (camera following from the side, pitch trace "
        "beside it). A .png is a still at the first controller's peak pitch.",
        formatter_class=flags.Formatter,
        epilog=flags.examples(
            "suspension-eval video traversal.mp4 --controller passive,mpc",
            "suspension-eval video peak.png --controller sac --step-height 0.28",
        ),
    )
    p.add_argument("path", type=flags.path_arg, metavar="PATH", help="output file: .mp4, .gif or .png")
    flags.controller_flags(p)
    flags.scenario_flags(p, seed_help="the episode's seed")
    flags.progress_flag(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ``video`` subcommand."""
    scenario = common.build_scenario(args)
    controllers = common.for_rover(
        common.controller_names(args.controller), scenario.rover, explicit=args.controller != "all"
    )
    kwargs = common.policy_kwargs(args, controllers)
    common.check_outputs(file=args.path)
    results = common.evaluate_all(controllers, scenario, 1, kwargs, not args.no_progress)
    data = common.video_bytes(args.path, results, scenario, not args.no_progress, common.compute_floor(scenario))
    write_files(args.path.parent, {args.path.name: data})
    print(f"wrote {args.path}")
    return 0
