"""``suspension-eval sweep``: one scenario field over a range, every controller, several seeds per cell.

Examples::

    suspension-eval sweep step_height=0.20:0.32:0.04 --seeds 3 --jobs 2 --out sweep/
    suspension-eval sweep speed=0.3,0.5,0.7 --controller pid,mpc
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from suspension.evaluation.commands import common, flags
from suspension.evaluation.metrics import NUMERIC_METRICS
from suspension.evaluation.report import settings_lines
from suspension.evaluation.sweep import SWEEPABLE
from suspension.outputs import write_files
from suspension.task.rules import PITCH_LIMIT_DEG


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "sweep",
        help="one scenario field over a range, every controller, several seeds per cell",
        description="Sweep one scenario field; each cell: the metric's mean and 95% t interval over the episodes "
        "that crossed, with the failures counted.",
        formatter_class=flags.Formatter,
        epilog=flags.examples(
            "suspension-eval sweep step_height=0.20:0.32:0.04 --seeds 3 --jobs 2 --out sweep/",
            "suspension-eval sweep speed=0.3,0.5,0.7 --controller pid,mpc",
            "suspension-eval sweep imu_noise=ideal,bmi088,mpu6050 --metric rms_pitch_deg",
        ),
    )
    p.add_argument(
        "spec", metavar="PARAM=START:STOP:STEP", help=f"PARAM=a,b,c lists values; PARAM one of {', '.join(SWEEPABLE)}"
    )
    flags.controller_flags(p)
    flags.scenario_flags(p, seed_help="seed of each cell's first episode")
    flags.parallel_flags(p)
    p.add_argument("--metric", default="peak_pitch_deg", choices=NUMERIC_METRICS, help="the metric tabulated")
    p.add_argument(
        "--out",
        type=flags.path_arg,
        metavar="DIR",
        help="write sweep.md and sweep.png here, and each finished episode to DIR/episodes/ as it completes "
        "(kept if the sweep is killed or interrupted)",
    )
    p.add_argument(
        "--resume", action="store_true", help="with --out: skip the episodes already finished in DIR/episodes/"
    )
    flags.progress_flag(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ``sweep`` subcommand."""
    from suspension.evaluation import sweep as sw

    common.check_counts(args)
    scenario = common.build_scenario(args)
    controllers = common.for_rover(
        common.controller_names(args.controller), scenario.rover, explicit=args.controller != "all"
    )
    kwargs = common.policy_kwargs(args, controllers)
    spec = sw.Sweep.parse(args.spec)
    spec.scenarios(scenario)  # validate every value before running anything
    if args.resume and args.out is None:
        raise common.CliError("--resume needs --out DIR (the directory of the sweep to resume)")
    common.check_outputs(directory=args.out)
    bar = common.Progress(len(spec.values) * len(controllers) * args.seeds, not args.no_progress)
    try:
        cells = sw.run_sweep(
            spec,
            scenario,
            controllers,
            args.seeds,
            metric=args.metric,
            jobs_n=args.jobs,
            backend=args.backend,
            ray_address=args.ray_address,
            controller_kwargs=kwargs,
            on_result=bar.result,
            out_dir=args.out,
            resume=args.resume,
        )
    except KeyboardInterrupt:
        if args.out is None:
            raise
        bar.close()
        kept = len(list((args.out / "episodes").glob("*.json")))
        raise common.Interrupted(
            f"{kept} finished episodes are kept in {args.out / 'episodes'}: rerun with --resume to continue"
        ) from None
    finally:
        bar.close()
    text = sw.markdown(cells, spec, args.metric)
    pitch = args.metric == "peak_pitch_deg"
    footer = settings_lines(dataclasses.replace(scenario, **{spec.param: spec.values[0]}), args.seeds)
    footer[0] = footer[0].replace("scenario: ", f"scenario ({spec.param} swept, first value shown): ", 1)
    if args.out is not None:
        write_files(
            args.out,
            {
                "sweep.md": text + "\n",
                "sweep.png": sw.plot_png(
                    cells,
                    spec,
                    args.metric,
                    f"{sw.metric_label(args.metric)} against {sw.AXIS_LABELS.get(spec.param, spec.param)}",
                    limit=PITCH_LIMIT_DEG if pitch else None,
                    limit_label="paper's 20 deg limit" if pitch else None,
                ),
            },
        )
    print(text)
    print("", *footer, sep="\n")
    return 0
