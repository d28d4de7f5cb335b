"""``suspension-eval run``: seeded episodes of each controller on one scenario, and the comparison table.

Examples::

    suspension-eval run --controller sac
    suspension-eval run --step-height 0.28 --speed 0.5 --episodes 5 --format markdown
    suspension-eval run --controller pid,mpc --out results/ --video traversal.mp4

``run`` is the default subcommand: a command line that starts with a flag runs it.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

from suspension.evaluation.commands import common, flags
from suspension.evaluation.harness import ControllerResult
from suspension.evaluation.report import format_csv, format_json, format_markdown, format_table, trace_csv
from suspension.outputs import write_files
from suspension.settings import SettingsError
from suspension.task.protocol import Protocol
from suspension.task.protocol import available as protocol_names
from suspension.task.protocol import load as load_protocol
from suspension.task.scenario import Scenario

FORMATS = ("table", "json", "csv", "markdown")
FIELD_EPISODES = 20
"""Episodes per controller by default on a protocol that draws worlds (the paper's: 3)."""


def _protocol_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--protocol",
        default="paper",
        metavar="NAME|YAML",
        help=f"how each seed draws its world: {', '.join(protocol_names())}, or a protocol YAML file",
    )


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``run`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "run",
        help="score controllers on one scenario (the default)",
        description="Run seeded episodes of each controller on one scenario and print the comparison table.",
        formatter_class=flags.Formatter,
        epilog=flags.examples(
            "suspension-eval run --controller sac",
            "suspension-eval run --step-height 0.28 --speed 0.5 --episodes 5 --format markdown",
            "suspension-eval run --controller pid,mpc --out results/ --video traversal.mp4",
            "suspension-eval run --controller pid,mpc --fault servo-limp:rear_left@-0.3",
            "suspension-eval run --fault imu-dropout@t=4,for=1 --fault encoder-bias:front_right@-0.5,bias=12",
        ),
    )
    flags.controller_flags(p)
    flags.scenario_flags(p)
    _protocol_flag(p)
    p.add_argument(
        "--episodes",
        type=flags.int_arg,
        default=None,
        help="episodes per controller (default: 3 on paper, 20 on field)",
    )
    p.add_argument(
        "--jobs", type=flags.int_arg, default=1, help="parallel worker processes (the same numbers as serial)"
    )
    p.add_argument("--format", default="table", choices=FORMATS, help="output format")
    p.add_argument("--wide", action="store_true", help="every metric in the table (default: the 120-column set)")
    p.add_argument("--out", type=flags.path_arg, metavar="DIR", help="write results.json, trace CSVs and plots here")
    p.add_argument("--no-floor", action="store_true", help="skip the quasi-static floor computation")
    p.add_argument(
        "--video",
        type=flags.path_arg,
        metavar="PATH",
        help="also render each controller's first episode (.mp4, .gif, .png)",
    )
    flags.progress_flag(p)
    p.set_defaults(func=run)
    return p


def _world(args: argparse.Namespace) -> tuple[Protocol, Callable[[Scenario, int], Scenario]]:
    """The protocol of ``--protocol`` and the world function episodes run in (``--perception`` overrides).

    Under a protocol of terrain families, ``--terrain`` restricts it to the families named.
    """
    protocol = load_protocol(args.protocol)
    if protocol.terrains is not None and getattr(args, "terrain", None) is not None:
        try:
            protocol = protocol.restricted(tuple(common.terrain_names(args)))
        except SettingsError as exc:
            raise common.CliError(f"--terrain: {exc}") from None
    elif getattr(args, "terrain", None) is not None and len(common.terrain_names(args)) > 1:
        raise common.CliError(
            f"--terrain {args.terrain!r}: a list of families needs a protocol of families "
            f"(--protocol terrain); {args.protocol} runs one terrain"
        )
    if args.perception is None:
        return protocol, protocol.world
    perception = args.perception

    def world(base: Scenario, seed: int) -> Scenario:
        return dataclasses.replace(protocol.world(base, seed), perception=perception)

    return protocol, world


def run(args: argparse.Namespace) -> int:
    """Run the ``run`` subcommand."""
    protocol, world = _world(args)
    if args.episodes is None:
        args.episodes = FIELD_EPISODES if protocol.randomised else 3
    common.check_counts(args)
    scenario = common.build_scenario(args)
    controllers = common.for_rover(
        common.controller_names(args.controller), scenario.rover, explicit=args.controller != "all"
    )
    kwargs = common.policy_kwargs(args, controllers)
    common.check_outputs(directory=args.out, file=args.video)
    results = common.evaluate_all(
        controllers,
        scenario,
        args.episodes,
        kwargs,
        not args.no_progress,
        jobs=args.jobs,
        keep=args.out is not None or args.video is not None,
        world=world,
    )
    floor = None if args.no_floor else common.compute_floor(scenario)
    render = {"table": format_table, "json": format_json, "csv": format_csv, "markdown": format_markdown}[args.format]
    text = render(results, scenario, floor, wide=args.wide, protocol=protocol)
    files = output_files(results, scenario, floor, protocol) if args.out is not None else {}
    video = (
        common.video_bytes(args.video, results, scenario, not args.no_progress, floor)
        if args.video is not None
        else None
    )
    # Everything is rendered before the first byte is written, so a failure leaves nothing half done.
    if args.out is not None:
        write_files(args.out, files)
    if args.video is not None and video is not None:
        write_files(args.video.parent, {args.video.name: video})
    print(text)
    return 0


def output_files(
    results: Sequence[ControllerResult], scenario: Scenario, floor: float | None, protocol: Protocol | None = None
) -> dict[str, str | bytes]:
    """``--out``'s files: results.json, one trace CSV per episode, and the plots."""
    from suspension.evaluation import plots

    files: dict[str, str | bytes] = {"results.json": format_json(results, scenario, floor, protocol=protocol) + "\n"}
    for r in results:
        stem = r.controller.replace("/", "_").replace(":", "").replace(" ", "_")
        for e in r.episodes:
            files[f"traces/{stem}_seed{e.seed}.csv"] = trace_csv(e.trace)
    # Under a protocol of terrain families the base step's floor is no world's: each world's is in families.png.
    families = protocol is not None and protocol.terrains is not None
    files["pitch.png"] = plots.pitch_png(results, scenario, floor_deg=None if families else floor)
    files["speed.png"] = plots.speed_png(results, scenario)
    files["links.png"] = plots.links_png(results, scenario)
    if floor is not None and (protocol is None or protocol.terrains is None):
        # The phases of the base step's climb; a protocol of terrain families runs other terrains.
        files.update(_phase_files(results, scenario))
    if protocol is not None and protocol.terrains is not None:
        files["families.png"] = plots.families_png(results, protocol)
    return files


def _phase_files(results: Sequence[ControllerResult], scenario: Scenario) -> dict[str, str | bytes]:
    """Where each controller loses to the floor: a per-phase table and figure (the five-bar on a step up)."""
    from suspension.analysis.floor_plots import phases_png
    from suspension.evaluation.commands.floor import phases_table
    from suspension.sim.scene import front_axle_x

    face_x = front_axle_x() + scenario.approach
    traces = {r.controller: r.episodes[0].trace for r in results}
    table, _ = phases_table(traces, face_x, scenario.step_height)
    title = f"Peak pitch against the floor, per phase of the climb ({scenario.caption()}, each first episode)"
    return {"phases.md": f"## {title}\n\n{table}\n", "phases.png": phases_png(traces, face_x, scenario.step_height)}
