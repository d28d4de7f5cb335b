"""``suspension-eval suite``: the five-bar's controllers against the passive rocker-bogie on four terrains.

With ``--faults``: every controller against every named fault instead.

Examples::

    suspension-eval suite --jobs 2
    suspension-eval suite --faults --jobs 2 --out faults/
"""

from __future__ import annotations

import argparse
from typing import Any

from suspension.evaluation.commands import common, flags
from suspension.evaluation.report import settings_lines
from suspension.outputs import write_files
from suspension.settings import SettingsError
from suspension.task import terrains


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``suite`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "suite",
        help="five-bar controllers against the passive rocker-bogie on four terrains",
        description="Every controller on the five-bar and the passive ones on the rocker-bogie, on the 32 cm step, "
        "the 32 cm drop, a 20 cm step under the left wheels and 3 cm RMS rough ground.",
        formatter_class=flags.Formatter,
        epilog=flags.examples(
            "suspension-eval suite --jobs 2",
            "suspension-eval suite --controller passive,mpc --seeds 5",
            "suspension-eval suite --faults --jobs 2 --out faults/   # every controller against every fault",
        ),
    )
    flags.controller_flags(p, policy=False)
    p.add_argument(
        "--terrain",
        default=None,
        metavar="LIST",
        help="the suite's terrains, a comma list of "
        f"{', '.join(n for n in terrains.available())} (default: step,drop,asymmetric-step,rough)",
    )
    flags.scenario_flags(p, terrain=False, seed_help="seed of each cell's first episode")
    flags.parallel_flags(p)
    p.add_argument(
        "--out", type=flags.path_arg, metavar="DIR", help="write suite.md here (with --faults: faults.md, faults.png)"
    )
    p.add_argument(
        "--faults",
        action="store_true",
        help="instead: every controller against every named fault (suspension.evaluation.faults_suite.FAULTS); "
        "exit 1 if an episode raised or a command was not finite",
    )
    p.add_argument(
        "--no-monitor",
        action="store_true",
        help="with --faults: the active controllers without fault detection and safe behaviour (for comparison)",
    )
    p.add_argument(
        "--protocol",
        default=None,
        help="with --faults: a comma list of protocols (registered in suspension.evaluation.faults_suite.PROTOCOLS; "
        "default: paper)",
    )
    flags.progress_flag(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ``suite`` subcommand (with ``--faults``: the faults suite)."""
    from suspension.evaluation import suite as st

    if args.faults:
        if args.terrain is not None:
            raise common.CliError("--terrain picks the suite's terrains; the --faults suite runs on the step only")
        return _faults_suite(args)
    # Both only shape the faults suite: accepted here they were ignored and the full suite ran.
    given = [f for f, on in (("--no-monitor", args.no_monitor), ("--protocol", args.protocol is not None)) if on]
    if given:
        verb = "apply" if len(given) > 1 else "applies"
        raise common.CliError(f"{' and '.join(given)} {verb} to the faults suite only: add --faults")
    common.check_counts(args)
    scenario = common.build_scenario(args)
    controllers = common.controller_names(args.controller)
    try:
        cells_of = st.select(None if args.terrain is None else [t.strip() for t in args.terrain.split(",")])
    except SettingsError as exc:
        raise common.CliError(f"--terrain {args.terrain!r}: {exc}") from None
    common.check_outputs(directory=args.out)
    bar = common.Progress(len(st.pairs(controllers)) * len(cells_of) * args.seeds, not args.no_progress)
    try:
        cells = st.run_suite(
            scenario,
            controllers,
            args.seeds,
            jobs_n=args.jobs,
            backend=args.backend,
            ray_address=args.ray_address,
            on_result=bar.result,
            terrains=cells_of,
        )
    finally:
        bar.close()
    text = st.markdown(cells)
    if args.out is not None:
        write_files(args.out, {"suite.md": text + "\n"})
    print(text)
    footer = settings_lines(scenario, args.seeds)
    footer[0] = footer[0].replace("scenario: ", "scenario (terrain, height and rover per column and row): ", 1)
    print("", *footer, sep="\n")
    return 0


def _faults_suite(args: argparse.Namespace) -> int:
    from suspension.evaluation import faults_suite as fs

    common.check_counts(args)
    if args.fault:
        raise common.CliError("--fault and --faults: the faults suite injects its own faults, one per row")
    if args.backend != "local":
        raise common.CliError("--faults runs on the local backend only")
    scenario = common.build_scenario(args)
    controllers = common.controller_names(args.controller)
    protocol = args.protocol if args.protocol is not None else "paper"
    protocols = [p.strip() for p in protocol.split(",") if p.strip()]
    bad = [p for p in protocols if p not in fs.PROTOCOLS]
    if bad or not protocols:
        raise common.CliError(
            f"--protocol {protocol!r}: unknown {', '.join(bad) or 'protocol'}; choose from {', '.join(fs.PROTOCOLS)}"
        )
    planned = fs.plan(scenario, protocols, fs.FAULTS)  # validates every fault before anything runs
    common.check_outputs(directory=args.out)
    bar = common.Progress(len(planned) * len(controllers) * args.seeds, not args.no_progress)
    try:
        cells = fs.run_faults_suite(
            scenario,
            controllers,
            args.seeds,
            protocols=protocols,
            jobs_n=args.jobs,
            on_result=bar.result,
            monitor=not args.no_monitor,
        )
    finally:
        bar.close()
    text = fs.markdown(cells)
    if args.no_monitor:
        text = "Controllers without fault detection or safe behaviour (--no-monitor).\n\n" + text
    if args.out is not None:
        write_files(args.out, {"faults.md": text + "\n", "faults.png": fs.plot_png(cells)})
    print(text)
    footer = settings_lines(scenario, args.seeds)
    footer[0] = footer[0].replace("scenario: ", "scenario (terrain and height per protocol): ", 1)
    print("", *footer, sep="\n")
    return 1 if fs.failed(cells) else 0
