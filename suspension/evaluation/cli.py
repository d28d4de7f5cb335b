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
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from suspension.controllers import Controller, available, describe, make
from suspension.controllers.sac import PolicyLoadError
from suspension.estimation.factory import ESTIMATORS
from suspension.estimation.imu import PRESETS
from suspension.evaluation import baseline as bl
from suspension.evaluation.harness import ControllerResult, Episode, evaluate
from suspension.evaluation.helpformat import HelpFormatter
from suspension.evaluation.metrics import NUMERIC_METRICS
from suspension.evaluation.parallel import BACKENDS, check_ray_address
from suspension.evaluation.report import (
    format_csv,
    format_json,
    format_markdown,
    format_table,
    settings_lines,
    trace_csv,
)
from suspension.evaluation.sweep import SWEEPABLE, SweepError
from suspension.outputs import OutputError, check_writable, write_files
from suspension.settings import SettingsError, check_range
from suspension.sim.physics import PhysicsSettings
from suspension.sim.rover import SimulationError
from suspension.sim.scene import ROVERS
from suspension.task import terrains
from suspension.task.faults import SYNTAX as FAULT_SYNTAX
from suspension.task.faults import parse_faults
from suspension.task.perception import PRESETS as PERCEPTION_PRESETS
from suspension.task.protocol import Protocol
from suspension.task.protocol import available as protocol_names
from suspension.task.protocol import load as load_protocol
from suspension.task.rules import PITCH_LIMIT_DEG
from suspension.task.scenario import Scenario

PROG = "suspension-eval"
FORMATS = ("table", "json", "csv", "markdown")
EPISODES_RANGE = (1, 1000)
VIDEO_SUFFIXES = (".mp4", ".gif", ".png")
SUBCOMMANDS = ("run", "sweep", "suite", "baseline", "video", "view", "floor")
LEGACY_FLAGS = {
    "--check-baseline": "suspension-eval baseline check",
    "--update-baseline": "suspension-eval baseline update",
    "--sweep": "suspension-eval sweep PARAM=START:STOP:STEP",
    "--suite": "suspension-eval suite",
}
"""Flags of the former single parser, and the subcommand that replaces each."""


class CliError(Exception):
    """A user error: printed without a traceback, exit code 2."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, with what was kept (the default message: nothing was written)."""


INPUT_ERRORS = (CliError, SettingsError, SweepError, PolicyLoadError, OutputError)
"""Errors that mean the input was wrong (exit 2), as opposed to a bug (a traceback)."""


class _Formatter(HelpFormatter):
    """Defaults shown where informative; descriptions wrapped, examples kept as written."""


def package_version() -> str:
    """The installed package's version (its metadata), or ``unknown`` when run from a bare checkout."""
    from importlib import metadata

    try:
        return metadata.version("suspension")
    except metadata.PackageNotFoundError:
        return "unknown"


# ----------------------------------------------------------------------------- argument types
def _number(kind: type, name: str) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {'whole ' if kind is int else ''}number") from None

    parse.__name__ = name  # argparse names the type in its message
    return parse


_int = _number(int, "int")
_float = _number(float, "float")


def _path(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path: give a file or directory name")
    return Path(text)


# ----------------------------------------------------------------------------- flag groups
def _controller_flags(p: argparse.ArgumentParser, *, one: bool = False, policy: bool = True) -> None:
    names = available()
    if one:
        p.add_argument("--controller", default="mpc", help=f"the controller: one of {', '.join(names)}")
    else:
        p.add_argument("--controller", default="all", help=f"one of {', '.join(names)}, a comma list, or all")
    if policy:
        p.add_argument(
            "--policy", type=_path, metavar="PATH", help="a saved SB3 model (SAC/TD3/DDPG/PPO) for the sac controller"
        )


def _scenario_flags(p: argparse.ArgumentParser, *, terrain: bool = True, seed_help: str = "") -> None:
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
        g.add_argument("--step-height", type=_float, default=0.32, metavar="M", help="step height (drop: its depth), m")
        g.add_argument("--roughness", type=_float, default=0.03, metavar="M", help="RMS height of rough ground, m")
    g.add_argument("--speed", type=_float, default=0.7, metavar="MPS", help="commanded forward speed, m/s")
    g.add_argument("--friction", type=_float, default=1.0, metavar="MU", help="wheel-terrain sliding friction")
    g.add_argument("--payload-kg", type=_float, default=0.0, metavar="KG", help="payload on the chassis, kg")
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
        type=_float,
        default=PhysicsSettings.spring_rate,
        metavar="NM_PER_RAD",
        help="passive torsion spring rate, N m/rad",
    )
    g.add_argument("--seed", type=_int, default=0, help=seed_help or "seed of the first episode (episode i: seed + i)")
    g.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help=f"inject a fault (repeatable; several per episode allowed): {FAULT_SYNTAX}",
    )


def _parallel_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("parallel episodes")
    g.add_argument("--seeds", type=_int, default=3, help="episodes (seeds) per cell")
    g.add_argument("--jobs", type=_int, default=1, help="parallel worker processes")
    g.add_argument("--backend", default="local", choices=BACKENDS, help="where the episodes run")
    g.add_argument("--ray-address", help="an existing Ray cluster's address (default: start a local instance)")


def _protocol_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--protocol",
        default="paper",
        metavar="NAME|YAML",
        help=f"how each seed draws its world: {', '.join(protocol_names())}, or a protocol YAML file",
    )


def _table_flags(p: argparse.ArgumentParser) -> None:
    """``baseline check|update``: which protocol's table, and where it is."""
    p.add_argument("--protocol", default="paper", choices=protocol_names(), help="whose table")
    p.add_argument("--file", type=_path, default=None, metavar="FILE", help="the table (default: the protocol's own)")


def _progress_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser: one subparser per subcommand."""
    top = argparse.ArgumentParser(
        prog=PROG,
        description="Score rover suspension controllers on a step (peak chassis pitch first, failures named).",
        formatter_class=_Formatter,
        epilog=_examples(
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

    run = sub.add_parser(
        "run",
        help="score controllers on one scenario (the default)",
        description="Run seeded episodes of each controller on one scenario and print the comparison table.",
        formatter_class=_Formatter,
        epilog=_examples(
            "suspension-eval run --controller sac",
            "suspension-eval run --step-height 0.28 --speed 0.5 --episodes 5 --format markdown",
            "suspension-eval run --controller pid,mpc --out results/ --video traversal.mp4",
            "suspension-eval run --controller pid,mpc --fault servo-limp:rear_left@-0.3",
            "suspension-eval run --fault imu-dropout@t=4,for=1 --fault encoder-bias:front_right@-0.5,bias=12",
        ),
    )
    _controller_flags(run)
    _scenario_flags(run)
    _protocol_flag(run)
    run.add_argument(
        "--episodes", type=_int, default=None, help="episodes per controller (default: 3 on paper, 20 on field)"
    )
    run.add_argument("--jobs", type=_int, default=1, help="parallel worker processes (the same numbers as serial)")
    run.add_argument("--format", default="table", choices=FORMATS, help="output format")
    run.add_argument("--wide", action="store_true", help="every metric in the table (default: the 120-column set)")
    run.add_argument("--out", type=_path, metavar="DIR", help="write results.json, trace CSVs and plots here")
    run.add_argument("--no-floor", action="store_true", help="skip the quasi-static floor computation")
    run.add_argument(
        "--video", type=_path, metavar="PATH", help="also render each controller's first episode (.mp4, .gif, .png)"
    )
    _progress_flag(run)
    run.set_defaults(func=_run)

    sweep = sub.add_parser(
        "sweep",
        help="one scenario field over a range, every controller, several seeds per cell",
        description="Sweep one scenario field; each cell: the metric's mean and 95% t interval over the episodes "
        "that crossed, with the failures counted.",
        formatter_class=_Formatter,
        epilog=_examples(
            "suspension-eval sweep step_height=0.20:0.32:0.04 --seeds 3 --jobs 2 --out sweep/",
            "suspension-eval sweep speed=0.3,0.5,0.7 --controller pid,mpc",
            "suspension-eval sweep imu_noise=ideal,bmi088,mpu6050 --metric rms_pitch_deg",
        ),
    )
    sweep.add_argument(
        "spec", metavar="PARAM=START:STOP:STEP", help=f"PARAM=a,b,c lists values; PARAM one of {', '.join(SWEEPABLE)}"
    )
    _controller_flags(sweep)
    _scenario_flags(sweep, seed_help="seed of each cell's first episode")
    _parallel_flags(sweep)
    sweep.add_argument("--metric", default="peak_pitch_deg", choices=NUMERIC_METRICS, help="the metric tabulated")
    sweep.add_argument(
        "--out",
        type=_path,
        metavar="DIR",
        help="write sweep.md and sweep.png here, and each finished episode to DIR/episodes/ as it completes "
        "(kept if the sweep is killed or interrupted)",
    )
    sweep.add_argument(
        "--resume", action="store_true", help="with --out: skip the episodes already finished in DIR/episodes/"
    )
    _progress_flag(sweep)
    sweep.set_defaults(func=_sweep)

    suite = sub.add_parser(
        "suite",
        help="five-bar controllers against the passive rocker-bogie on four terrains",
        description="Every controller on the five-bar and the passive ones on the rocker-bogie, on the 32 cm step, "
        "the 32 cm drop, a 20 cm step under the left wheels and 3 cm RMS rough ground.",
        formatter_class=_Formatter,
        epilog=_examples(
            "suspension-eval suite --jobs 2",
            "suspension-eval suite --controller passive,mpc --seeds 5",
            "suspension-eval suite --faults --jobs 2 --out faults/   # every controller against every fault",
        ),
    )
    _controller_flags(suite, policy=False)
    suite.add_argument(
        "--terrain",
        default=None,
        metavar="LIST",
        help="the suite's terrains, a comma list of "
        f"{', '.join(n for n in terrains.available())} (default: step,drop,asymmetric-step,rough)",
    )
    _scenario_flags(suite, terrain=False, seed_help="seed of each cell's first episode")
    _parallel_flags(suite)
    suite.add_argument(
        "--out", type=_path, metavar="DIR", help="write suite.md here (with --faults: faults.md, faults.png)"
    )
    suite.add_argument(
        "--faults",
        action="store_true",
        help="instead: every controller against every named fault (suspension.evaluation.faults_suite.FAULTS); "
        "exit 1 if an episode raised or a command was not finite",
    )
    suite.add_argument(
        "--no-monitor",
        action="store_true",
        help="with --faults: the active controllers without fault detection and safe behaviour (for comparison)",
    )
    suite.add_argument(
        "--protocol",
        default=None,
        help="with --faults: a comma list of protocols (registered in suspension.evaluation.faults_suite.PROTOCOLS; "
        "default: paper)",
    )
    _progress_flag(suite)
    suite.set_defaults(func=_suite)

    base = sub.add_parser(
        "baseline",
        help="the regression table of peak pitch: check or update",
        description="Rerun the committed regression table of a protocol (paper: three heights x seeds 0..2; "
        "field: 0.32 m x 20 worlds) and compare.",
        formatter_class=_Formatter,
        epilog=_examples("suspension-eval baseline check", "suspension-eval baseline update"),
    )
    bsub = base.add_subparsers(dest="action", metavar="ACTION", required=True)
    check = bsub.add_parser(
        "check",
        help="rerun and exit 1 on a regression",
        description="Exit 1 when a row's peak pitch is worse or better than its baseline by more than the row's "
        "tolerance, its success count changed, or a registered controller has no row.",
        formatter_class=_Formatter,
        epilog=_examples("suspension-eval baseline check", "suspension-eval baseline check --controller pid"),
    )
    _table_flags(check)
    check.add_argument("--controller", default="all", help="a comma list of controllers to check, or all")
    _progress_flag(check)
    update = bsub.add_parser(
        "update",
        help="rerun and rewrite the table",
        description="Rerun every registered controller on the baseline's scenarios and rewrite the file.",
        formatter_class=_Formatter,
        epilog=_examples("suspension-eval baseline update", "suspension-eval baseline update --file my_table.json"),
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
    _progress_flag(update)
    base.set_defaults(func=_baseline)

    video = sub.add_parser(
        "video",
        help="render each controller's traversal side by side (.mp4, .gif, or a .png still)",
        description="Run one episode per controller and render it (camera following from the side, pitch trace "
        "beside it). A .png is a still at the first controller's peak pitch.",
        formatter_class=_Formatter,
        epilog=_examples(
            "suspension-eval video traversal.mp4 --controller passive,mpc",
            "suspension-eval video peak.png --controller sac --step-height 0.28",
        ),
    )
    video.add_argument("path", type=_path, metavar="PATH", help="output file: .mp4, .gif or .png")
    _controller_flags(video)
    _scenario_flags(video, seed_help="the episode's seed")
    _progress_flag(video)
    video.set_defaults(func=_video)

    view = sub.add_parser(
        "view",
        help="watch one controller in MuJoCo's interactive viewer, in real time",
        description="Open MuJoCo's viewer (mujoco.viewer.launch_passive) on the closed loop and step it in real time; "
        "close the window (or wait --max-seconds) to end. Needs a display.",
        formatter_class=_Formatter,
        epilog=_examples(
            "suspension-eval view --controller mpc", "suspension-eval view --controller passive --realtime 0.5"
        ),
    )
    _controller_flags(view, one=True)
    _scenario_flags(view, seed_help="the episode's seed")
    view.add_argument("--realtime", type=_float, default=1.0, metavar="X", help="simulated seconds per wall second")
    view.add_argument(
        "--max-seconds", type=_float, metavar="S", help="close the viewer after this many wall seconds (default: never)"
    )
    view.add_argument("--exit-at-end", action="store_true", help="close the viewer when the episode ends")
    view.set_defaults(func=_view)

    _add_floor(sub)
    return top


def _add_floor(sub: Any) -> None:
    """The ``floor`` subcommand (its flags and its run live in :mod:`suspension.evaluation.floor_cmd`)."""
    from suspension.evaluation.floor_cmd import add_parser

    add_parser(sub)


# ----------------------------------------------------------------------------- validation
def _controllers(arg: str) -> list[str]:
    names = available()
    if arg == "all":
        return names
    chosen = [c.strip() for c in arg.split(",") if c.strip()]
    bad = [c for c in chosen if c not in names]
    if bad or not chosen:
        unknown = ", ".join(bad) or "controller"
        raise CliError(f"--controller {arg!r}: unknown {unknown}; choose from {', '.join(names)} or all")
    return list(dict.fromkeys(chosen))


def _terrain_names(args: argparse.Namespace) -> list[str]:
    """``--terrain``'s names (one, or a comma list of families), each a registered terrain."""
    arg = getattr(args, "terrain", None)
    if arg is None:
        return [Scenario.terrain]
    names = list(dict.fromkeys(t.strip() for t in arg.split(",") if t.strip()))
    bad = [t for t in names if t not in terrains.available()]
    if bad or not names:
        raise CliError(f"--terrain {arg!r}: unknown {', '.join(bad) or 'terrain'}; choose from "
                       f"{', '.join(terrains.available())}")
    return names


def _scenario(args: argparse.Namespace, **fixed: Any) -> Scenario:
    fields = {
        "speed": args.speed,
        "friction": args.friction,
        "payload_kg": args.payload_kg,
        "imu_noise": args.imu_noise,
        "estimator": args.estimator,
        "perception": args.perception or Scenario.perception,
        "spring_rate": args.spring_rate,
        "seed": args.seed,
    }
    for key in ("rover", "step_height", "roughness"):
        if hasattr(args, key):
            fields[key] = getattr(args, key)
    if hasattr(args, "terrain"):
        names = _terrain_names(args)
        # Under a protocol of families each world brings its own terrain: the base keeps the default step.
        fields["terrain"] = names[0] if len(names) == 1 else Scenario.terrain
    fields.update(fixed)
    if getattr(args, "fault", None):
        try:
            fields["faults"] = parse_faults(args.fault)
        except SettingsError as exc:
            raise CliError(f"--fault: {exc}") from None
    try:
        return Scenario(**fields)
    except SettingsError as exc:
        raise CliError(_flag_message(str(exc))) from None


def _flag_message(message: str) -> str:
    """A settings message in the flags' words: ``step height=0.9`` -> ``--step-height 0.9``."""
    for name in ("step height", "speed", "friction", "payload", "spring rate", "roughness", "seed", "approach"):
        flag = {"payload": "payload-kg"}.get(name, name.replace(" ", "-"))
        if message.startswith(f"{name}="):
            return f"--{flag} {message[len(name) + 1 :]}"
    return message


def _check_counts(args: argparse.Namespace) -> None:
    try:
        for name in ("episodes", "seeds"):
            if hasattr(args, name):
                check_range(f"--{name}", getattr(args, name), *EPISODES_RANGE)
        if hasattr(args, "jobs"):
            check_range("--jobs", args.jobs, 1, 256)
        if getattr(args, "ray_address", None) is not None:
            if args.backend != "ray":
                raise CliError("--ray-address needs --backend ray")
            check_ray_address(args.ray_address)  # before anything runs or is written
    except SettingsError as exc:
        raise CliError(str(exc)) from None


def _for_rover(controllers: list[str], rover: str, *, explicit: bool) -> list[str]:
    """The controllers that can drive ``rover`` (the rocker-bogie is passive)."""
    if rover == "fivebar":
        return controllers
    ok = [c for c in controllers if make(c).actuation == "passive"]
    dropped = [c for c in controllers if c not in ok]
    if dropped and explicit:
        raise CliError(f"the {rover} rover is passive: {', '.join(dropped)} cannot drive it (use --controller passive)")
    if dropped:
        print(f"{PROG}: the {rover} rover is passive; skipping {', '.join(dropped)}", file=sys.stderr)
    return ok


def _policy_kwargs(args: argparse.Namespace, controllers: list[str]) -> dict[str, dict[str, Any]]:
    """``{"sac": {"policy": PATH}}`` for ``--policy``, after checking the file loads and fits the task."""
    if getattr(args, "policy", None) is None:
        return {}
    if "sac" not in controllers:
        raise CliError("--policy applies to the sac controller: add sac to --controller")
    make("sac", policy=str(args.policy))  # PolicyLoadError names the file and the reason
    return {"sac": {"policy": str(args.policy)}}


def _outputs(*, directory: Path | None = None, file: Path | None = None) -> None:
    if directory is not None:
        check_writable(directory, directory=True)
    if file is not None:
        if file.suffix.lower() not in VIDEO_SUFFIXES:
            raise CliError(f"{file}: the file must end in {', '.join(VIDEO_SUFFIXES)}")
        check_writable(file, directory=False)


class Progress:
    """A tqdm bar on stderr when more than a few episodes run."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.bar: Any = None
        if enabled and total > 3:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="episode", file=sys.stderr, leave=False)

    def __call__(self, episode: Episode) -> None:
        """Advance the bar by one finished episode."""
        self.metrics(episode.metrics)

    def result(self, result: Any) -> None:
        """Advance the bar by one finished parallel job."""
        self.metrics(result.metrics)

    def metrics(self, metrics: dict[str, Any]) -> None:
        """Advance the bar, showing the last peak pitch (or how the episode failed)."""
        if self.bar is not None:
            shown = f"{metrics['peak_pitch_deg']:.1f}" if metrics["success"] else str(metrics["outcome"])
            self.bar.set_postfix(peak_pitch=shown)
            self.bar.update(1)

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.close()


def compute_floor(scenario: Scenario) -> float | None:
    """The quasi-static floor on peak pitch (the five-bar on a step up; ``None`` elsewhere)."""
    if scenario.terrain != "step" or scenario.rover != "fivebar" or scenario.step_height <= 0.0:
        return None  # the floor solves the five-bar's climb of one face
    from suspension.evaluation.harness import step_floor

    return float(step_floor(scenario.step_height))  # floor_deg's, shared with the episodes' (cached)


def _evaluate_all(
    controllers: Sequence[str],
    scenario: Scenario,
    episodes: int,
    kwargs: dict[str, dict[str, Any]],
    progress: bool,
    *,
    jobs: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    keep: bool = True,
    world: Callable[[Scenario, int], Scenario] | None = None,
) -> list[ControllerResult]:
    """Every controller's episodes: serially in this process, or as parallel jobs (the same numbers).

    ``world`` draws each episode's world from its seed (a protocol's); the same seed gives every
    controller the same world, so comparisons are paired.
    """
    bar = Progress(len(controllers) * episodes, progress)
    try:
        if jobs == 1 and backend == "local":
            return [
                evaluate(
                    name, scenario, episodes=episodes, on_episode=bar, controller_kwargs=kwargs.get(name), world=world
                )
                for name in controllers
            ]
        from suspension.evaluation.harness import seeds
        from suspension.evaluation.parallel import Job, run_jobs

        plan = [
            Job(
                name,
                scenario if world is None else world(scenario, seed),
                seed,
                tuple(sorted(kwargs.get(name, {}).items())),
                keep_episode=keep,
            )
            for name in controllers
            for seed in seeds(scenario, episodes)
        ]
        done = run_jobs(plan, jobs_n=jobs, backend=backend, ray_address=ray_address, on_result=bar.result)
    finally:
        bar.close()
    results = []
    for name in controllers:
        mine = [r for r in done if r.job.controller == name]
        eps = [r.episode or Episode(r.job.seed, {}, r.metrics) for r in mine]
        results.append(ControllerResult(mine[0].label, eps, mine[0].actuation))
    return results


# ----------------------------------------------------------------------------- subcommands
def _world(args: argparse.Namespace) -> tuple[Protocol, Callable[[Scenario, int], Scenario]]:
    """The protocol of ``--protocol`` and the world function episodes run in (``--perception`` overrides).

    Under a protocol of terrain families, ``--terrain`` restricts it to the families named.
    """
    protocol = load_protocol(args.protocol)
    if protocol.terrains is not None and getattr(args, "terrain", None) is not None:
        try:
            protocol = protocol.restricted(tuple(_terrain_names(args)))
        except SettingsError as exc:
            raise CliError(f"--terrain: {exc}") from None
    elif getattr(args, "terrain", None) is not None and len(_terrain_names(args)) > 1:
        raise CliError(f"--terrain {args.terrain!r}: a list of families needs a protocol of families "
                       f"(--protocol terrain); {args.protocol} runs one terrain")
    if args.perception is None:
        return protocol, protocol.world
    perception = args.perception

    def world(base: Scenario, seed: int) -> Scenario:
        return dataclasses.replace(protocol.world(base, seed), perception=perception)

    return protocol, world


FIELD_EPISODES = 20
"""Episodes per controller by default on a protocol that draws worlds (the paper's: 3)."""


def _run(args: argparse.Namespace) -> int:
    protocol, world = _world(args)
    if args.episodes is None:
        args.episodes = FIELD_EPISODES if protocol.randomised else 3
    _check_counts(args)
    scenario = _scenario(args)
    controllers = _for_rover(_controllers(args.controller), scenario.rover, explicit=args.controller != "all")
    kwargs = _policy_kwargs(args, controllers)
    _outputs(directory=args.out, file=args.video)
    results = _evaluate_all(
        controllers,
        scenario,
        args.episodes,
        kwargs,
        not args.no_progress,
        jobs=args.jobs,
        keep=args.out is not None or args.video is not None,
        world=world,
    )
    floor = None if args.no_floor else compute_floor(scenario)
    render = {"table": format_table, "json": format_json, "csv": format_csv, "markdown": format_markdown}[args.format]
    text = render(results, scenario, floor, wide=args.wide, protocol=protocol)
    files = output_files(results, scenario, floor, protocol) if args.out is not None else {}
    video = _render(args.video, results, scenario, not args.no_progress, floor) if args.video is not None else None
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
    from suspension.evaluation.floor_cmd import phases_table
    from suspension.sim.scene import front_axle_x

    face_x = front_axle_x() + scenario.approach
    traces = {r.controller: r.episodes[0].trace for r in results}
    table, _ = phases_table(traces, face_x, scenario.step_height)
    title = f"Peak pitch against the floor, per phase of the climb ({scenario.caption()}, each first episode)"
    return {"phases.md": f"## {title}\n\n{table}\n", "phases.png": phases_png(traces, face_x, scenario.step_height)}


def _render(
    path: Path, results: Sequence[ControllerResult], scenario: Scenario, progress: bool, floor: float | None
) -> bytes:
    """The video (or still) as bytes, written by the caller with the run's other files."""
    import tempfile

    from suspension.evaluation.video import render_video

    # render_video streams frames to a file; render into a scratch directory and hand back the bytes.
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / f"video{path.suffix.lower()}"
        render_video(target, results, scenario, progress=progress, floor_deg=floor)
        return target.read_bytes()


def _sweep(args: argparse.Namespace) -> int:
    from suspension.evaluation import sweep as sw

    _check_counts(args)
    scenario = _scenario(args)
    controllers = _for_rover(_controllers(args.controller), scenario.rover, explicit=args.controller != "all")
    kwargs = _policy_kwargs(args, controllers)
    spec = sw.Sweep.parse(args.spec)
    spec.scenarios(scenario)  # validate every value before running anything
    if args.resume and args.out is None:
        raise CliError("--resume needs --out DIR (the directory of the sweep to resume)")
    _outputs(directory=args.out)
    bar = Progress(len(spec.values) * len(controllers) * args.seeds, not args.no_progress)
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
        raise Interrupted(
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


def _suite(args: argparse.Namespace) -> int:
    from suspension.evaluation import suite as st

    if args.faults:
        if args.terrain is not None:
            raise CliError("--terrain picks the suite's terrains; the --faults suite runs on the step only")
        return _faults_suite(args)
    # Both only shape the faults suite: accepted here they were ignored and the full suite ran.
    given = [f for f, on in (("--no-monitor", args.no_monitor), ("--protocol", args.protocol is not None)) if on]
    if given:
        verb = "apply" if len(given) > 1 else "applies"
        raise CliError(f"{' and '.join(given)} {verb} to the faults suite only: add --faults")
    _check_counts(args)
    scenario = _scenario(args)
    controllers = _controllers(args.controller)
    try:
        cells_of = st.select(None if args.terrain is None else [t.strip() for t in args.terrain.split(",")])
    except SettingsError as exc:
        raise CliError(f"--terrain {args.terrain!r}: {exc}") from None
    _outputs(directory=args.out)
    bar = Progress(len(st.pairs(controllers)) * len(cells_of) * args.seeds, not args.no_progress)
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

    _check_counts(args)
    if args.fault:
        raise CliError("--fault and --faults: the faults suite injects its own faults, one per row")
    if args.backend != "local":
        raise CliError("--faults runs on the local backend only")
    scenario = _scenario(args)
    controllers = _controllers(args.controller)
    protocol = args.protocol if args.protocol is not None else "paper"
    protocols = [p.strip() for p in protocol.split(",") if p.strip()]
    bad = [p for p in protocols if p not in fs.PROTOCOLS]
    if bad or not protocols:
        raise CliError(
            f"--protocol {protocol!r}: unknown {', '.join(bad) or 'protocol'}; choose from {', '.join(fs.PROTOCOLS)}"
        )
    planned = fs.plan(scenario, protocols, fs.FAULTS)  # validates every fault before anything runs
    _outputs(directory=args.out)
    bar = Progress(len(planned) * len(controllers) * args.seeds, not args.no_progress)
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


def _baseline(args: argparse.Namespace) -> int:
    protocol = load_protocol(args.protocol)
    path = Path(args.file) if args.file is not None else bl.default_path(args.protocol)
    if args.action == "check":
        if not path.is_file():
            raise CliError(f"--file {path}: no such file (make one: suspension-eval baseline update --file {path})")
        try:
            doc = bl.load(path)
            base = bl.base_scenario(doc)
        except (ValueError, KeyError) as exc:
            raise CliError(f"--file {path}: {exc}") from None
        if doc.get("protocol", "paper") != protocol.name:
            raise CliError(
                f"--file {path} is the {doc.get('protocol', 'paper')} protocol's table, not {protocol.name}'s"
            )
        heights, episodes, tol = doc["heights"], int(doc["episodes"]), float(doc["tolerance_deg"])
        controllers = _controllers(args.controller)
    else:
        if not args.no_rounding and args.controller != "all":
            # Without --no-rounding every controller is rerun under the other kernels: the list would be ignored.
            raise CliError(f"--controller {args.controller!r} needs --no-rounding (update reruns every controller)")
        check_writable(path, directory=False)
        base = dataclasses.replace(Scenario(), seed=0)
        heights, episodes = bl.protocol_plan(protocol)
        tol = bl.DEFAULT_TOLERANCE_DEG
        controllers = _controllers(args.controller) if args.no_rounding else available()
    bar = Progress(len(controllers) * len(heights) * episodes, not args.no_progress)
    try:
        rows = bl.run(controllers, base, heights, episodes, on_episode=bar, world=protocol.world)
    finally:
        bar.close()
    if args.action == "update":
        if not args.no_rounding:
            try:
                rows = bl.with_rounding(rows, bl.rerun_under_kernels(args.protocol, controllers, not args.no_progress))
            except RuntimeError as exc:
                raise CliError(str(exc)) from None
        bl.write(path, rows, base, heights, episodes, tol, protocol.name)
        print(bl.markdown(bl.compare(rows, rows, tol), tol))
        print(f"\nwrote {path}")
        return 0
    old = [r for r in bl.rows_from(doc) if r.controller in controllers]
    verdicts = bl.compare(old, rows, tol)
    print(bl.markdown(verdicts, tol))
    return 1 if any(v.failed for v in verdicts) else 0


def _video(args: argparse.Namespace) -> int:
    scenario = _scenario(args)
    controllers = _for_rover(_controllers(args.controller), scenario.rover, explicit=args.controller != "all")
    kwargs = _policy_kwargs(args, controllers)
    _outputs(file=args.path)
    results = _evaluate_all(controllers, scenario, 1, kwargs, not args.no_progress)
    data = _render(args.path, results, scenario, not args.no_progress, compute_floor(scenario))
    write_files(args.path.parent, {args.path.name: data})
    print(f"wrote {args.path}")
    return 0


VIEW_HINT = f"view opens a window: run it on a desktop, or under a virtual display (xvfb-run -a {PROG} view ...)"


def _check_display() -> None:
    """Refuse ``view`` without a display (MuJoCo's viewer would end the process with a bare GLFW error)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise CliError(f"no display (neither DISPLAY nor WAYLAND_DISPLAY is set): {VIEW_HINT}")
    try:
        import glfw
    except ImportError:
        return  # the viewer reports it
    import warnings

    # GLFW warns and returns False when it cannot open the display; initialised once, the viewer reuses it.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if not glfw.init():
            raise CliError(f"cannot open the display {os.environ.get('DISPLAY', '')!r}: {VIEW_HINT}")


def _view(args: argparse.Namespace) -> int:
    import mujoco.viewer

    from suspension.sim.viewer import close_viewer
    from suspension.task import rules
    from suspension.task.loop import build_loop

    names = _controllers(args.controller)
    if len(names) != 1:
        raise CliError(f"--controller {args.controller!r}: view shows one controller at a time")
    try:
        check_range("--realtime", args.realtime, 0.01, 100.0)
        if args.max_seconds is not None:
            check_range("--max-seconds", args.max_seconds, 0.1, 86400.0, unit="s")
    except SettingsError as exc:
        raise CliError(str(exc)) from None
    scenario = _scenario(args)
    _for_rover(names, scenario.rover, explicit=True)
    kwargs = _policy_kwargs(args, names)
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
