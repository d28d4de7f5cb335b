"""``suspension-eval baseline check|update``: rerun a protocol's committed regression table of peak pitch.

Examples::

    suspension-eval baseline check                    # CI: exit 1 if peak pitch regressed
    suspension-eval baseline update
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from suspension.controllers import available
from suspension.evaluation import baseline as bl
from suspension.evaluation.commands import common, flags
from suspension.outputs import check_writable
from suspension.task.protocol import available as protocol_names
from suspension.task.protocol import load as load_protocol
from suspension.task.scenario import Scenario


def _table_flags(p: argparse.ArgumentParser) -> None:
    """``baseline check|update``: which protocol's table, and where it is."""
    p.add_argument("--protocol", default="paper", choices=protocol_names(), help="whose table")
    p.add_argument(
        "--file", type=flags.path_arg, default=None, metavar="FILE", help="the table (default: the protocol's own)"
    )


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``baseline`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "baseline",
        help="the regression table of peak pitch: check or update",
        description="Rerun the committed regression table of a protocol (paper: three heights x seeds 0..2; "
        "field: 0.32 m x 20 worlds; terrain: each family x 3 worlds) and compare.",
        formatter_class=flags.Formatter,
        epilog=flags.examples("suspension-eval baseline check", "suspension-eval baseline update"),
    )
    bsub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    check = bsub.add_parser(
        "check",
        help="rerun and exit 1 on a regression",
        description="Exit 1 when a row's peak pitch is worse or better than its baseline by more than the row's "
        "tolerance, its success count changed, or a registered controller has no row.",
        formatter_class=flags.Formatter,
        epilog=flags.examples("suspension-eval baseline check", "suspension-eval baseline check --controller pid"),
    )
    _table_flags(check)
    check.add_argument("--controller", default="all", help="a comma list of controllers to check, or all")
    flags.progress_flag(check)
    update = bsub.add_parser(
        "update",
        help="rerun and rewrite the table",
        description="Rerun every registered controller on the baseline's scenarios and rewrite the file.",
        formatter_class=flags.Formatter,
        epilog=flags.examples(
            "suspension-eval baseline update", "suspension-eval baseline update --file my_table.json"
        ),
    )
    _table_flags(update)
    update.add_argument(
        "--no-rounding",
        action="store_true",
        help="skip the reruns under other BLAS kernels (rounding spread and success range not recorded)",
    )
    update.add_argument(
        "--controller",
        default="all",
        help="with --no-rounding: a comma list of controllers to rerun and rewrite, or all",
    )
    flags.progress_flag(update)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``baseline check`` or ``baseline update``."""
    protocol = load_protocol(args.protocol)
    path = Path(args.file) if args.file is not None else bl.default_path(args.protocol)
    if args.action == "check":
        if not path.is_file():
            raise common.CliError(
                f"--file {path}: no such file (make one: suspension-eval baseline update --file {path})"
            )
        try:
            doc = bl.load(path)
            base = bl.base_scenario(doc)
        except (ValueError, KeyError) as exc:
            raise common.CliError(f"--file {path}: {exc}") from None
        if doc.get("protocol", "paper") != protocol.name:
            raise common.CliError(
                f"--file {path} is the {doc.get('protocol', 'paper')} protocol's table, not {protocol.name}'s"
            )
        heights, episodes, tol = doc["heights"], int(doc["episodes"]), float(doc["tolerance_deg"])
        families = bl.families_of(doc)
        controllers = common.controller_names(args.controller)
    else:
        if not args.no_rounding and args.controller != "all":
            # Without --no-rounding every controller is rerun under the other kernels: the list would be ignored.
            raise common.CliError(
                f"--controller {args.controller!r} needs --no-rounding (update reruns every controller)"
            )
        check_writable(path, directory=False)
        base = dataclasses.replace(Scenario(), seed=0)
        heights, episodes, families = bl.protocol_plan(protocol)
        tol = bl.DEFAULT_TOLERANCE_DEG
        controllers = common.controller_names(args.controller) if args.no_rounding else available()
    bar = common.Progress(len(controllers) * (len(heights) + len(families)) * episodes, not args.no_progress)
    try:
        rows = bl.run(
            controllers,
            base,
            heights,
            episodes,
            on_episode=bar,
            world=protocol.world,
            families=families,
            protocol=protocol,
        )
    finally:
        bar.close()
    if args.action == "update":
        if not args.no_rounding:
            try:
                rows = bl.with_rounding(rows, bl.rerun_under_kernels(args.protocol, controllers, not args.no_progress))
            except RuntimeError as exc:
                raise common.CliError(str(exc)) from None
        bl.write(path, rows, base, heights, episodes, tol, protocol.name, families)
        print(bl.markdown(bl.compare(rows, rows, tol), tol))
        print(f"\nwrote {path}")
        return 0
    old = [r for r in bl.rows_from(doc) if r.controller in controllers]
    verdicts = bl.compare(old, rows, tol)
    print(bl.markdown(verdicts, tol))
    return 1 if any(v.failed for v in verdicts) else 0
