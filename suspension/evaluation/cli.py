"""``suspension-eval``: score controllers on a scenario, sweep, compare rovers, regress, render, view.

Subcommands, each with only its own flags (``suspension-eval SUBCOMMAND --help``)::

    suspension-eval                                   # = run: every controller on the 32 cm step
    suspension-eval run --controller sac --episodes 5
    suspension-eval sweep step_height=0.2:0.32:0.04 --seeds 3 --jobs 2 --out sweep/
    suspension-eval suite --jobs 2                    # five-bar vs rocker-bogie on four terrains
    suspension-eval baseline check                    # CI: exit 1 if peak pitch regressed
    suspension-eval video traversal.mp4 --controller passive,mpc
    suspension-eval view --controller mpc             # MuJoCo's interactive viewer, real time
    suspension-eval floor --step-height 0.25 0.32     # the mechanism's quasi-static floor

``run`` is the default: a command line that starts with a flag (``suspension-eval
--controller sac``) runs it. Bad input exits 2 with the value and the allowed
range named, before anything runs or is written; an interrupt exits 130 and
leaves nothing behind.

This module is the entry point: the top-level parser, the default subcommand,
and how each error exits. Each subcommand's flags and its run are in its own
module of :mod:`suspension.evaluation.commands`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from suspension.controllers import describe
from suspension.controllers.sac import PolicyLoadError
from suspension.evaluation.commands import baseline, floor, run, suite, sweep, video, view
from suspension.evaluation.commands.common import CliError, Interrupted
from suspension.evaluation.commands.flags import PROG, Formatter, examples
from suspension.evaluation.sweep import SweepError
from suspension.outputs import OutputError
from suspension.settings import SettingsError
from suspension.sim.rover import SimulationError

SUBCOMMANDS = ("run", "sweep", "suite", "baseline", "video", "view", "floor")
COMMANDS = (run, sweep, suite, baseline, video, view, floor)
"""Each subcommand's module (its ``add_parser`` and ``run``), in :data:`SUBCOMMANDS`' order (``--help``'s)."""
LEGACY_FLAGS = {
    "--check-baseline": "suspension-eval baseline check",
    "--update-baseline": "suspension-eval baseline update",
    "--sweep": "suspension-eval sweep PARAM=START:STOP:STEP",
    "--suite": "suspension-eval suite",
}
"""Flags of the former single parser, and the subcommand that replaces each."""

INPUT_ERRORS = (CliError, SettingsError, SweepError, PolicyLoadError, OutputError)
"""Errors that mean the input was wrong (exit 2), as opposed to a bug (a traceback)."""


def package_version() -> str:
    """The installed package's version (its metadata), or ``unknown`` when run from a bare checkout."""
    from importlib import metadata

    try:
        return metadata.version("suspension")
    except metadata.PackageNotFoundError:
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser: one subparser per subcommand."""
    top = argparse.ArgumentParser(
        prog=PROG,
        description="Score rover suspension controllers on a step (peak chassis pitch first, failures named).",
        formatter_class=Formatter,
        epilog=examples(
            "suspension-eval                                   # run every controller on the 32 cm step",
            "suspension-eval run --controller sac --episodes 5",
            "suspension-eval sweep speed=0.3:0.9:0.2 --jobs 2",
            "suspension-eval baseline check",
        )
        + "\n\ncontrollers:\n"
        + "\n".join(f"  {k}: {v}" for k, v in describe().items()),
    )
    top.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = top.add_subparsers(dest="command", metavar="SUBCOMMAND", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return top


# ----------------------------------------------------------------------------- entry point
def _with_default_subcommand(argv: list[str]) -> list[str]:
    for token in argv:
        # argparse drops a bare "--" value and keeps the default: refuse it rather than run on a guess.
        if token.startswith("--") and token.endswith("=--"):
            raise CliError(f"{token}: '--' is not a value for {token.split('=', 1)[0]}")
    if argv and argv[0] in (*SUBCOMMANDS, "-h", "--help", "--version"):
        return argv
    if argv and not argv[0].startswith("-"):
        # run takes no positional argument: a bare first word is a mistyped subcommand, not run's argument.
        raise CliError(f"unknown subcommand {argv[0]!r}: choose one of {', '.join(SUBCOMMANDS)} (see {PROG} --help)")
    # A run invocation: the former single parser's mode flags are subcommands now.
    for flag, replacement in LEGACY_FLAGS.items():
        if any(a == flag or a.startswith(flag + "=") for a in argv):
            raise CliError(f"{flag} is now a subcommand: use `{replacement}` (see suspension-eval --help)")
    return ["run", *argv]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``suspension-eval``."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    try:
        parsed = build_parser().parse_args(_with_default_subcommand(args_in))
        return int(parsed.func(parsed))
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2), already printed
        return int(exc.code) if isinstance(exc.code, int) else 2
    except INPUT_ERRORS as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        kept = str(exc) if isinstance(exc, Interrupted) else "nothing was written"
        print(f"{PROG}: interrupted; {kept}", file=sys.stderr)
        return 130
    except SimulationError as exc:
        print(f"{PROG}: simulation diverged: {exc}", file=sys.stderr)
        return 3
    except BrokenPipeError:
        # The reader went away (``| head``): no traceback. Python would retry the flush at exit and fail
        # again, so point stdout at nothing first.
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):  # a stdout without a file descriptor (a test's capture)
            pass
        return 0


if __name__ == "__main__":
    sys.exit(main())
