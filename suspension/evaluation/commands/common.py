"""What several ``suspension-eval`` subcommands do alike: their errors, the flags' checks, the episodes run.

Every check here runs before anything is simulated or written: bad input
raises :class:`CliError` (exit 2, the value and the allowed range named).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from suspension.controllers import available, make
from suspension.evaluation.commands.flags import PROG
from suspension.evaluation.harness import ControllerResult, Episode, evaluate
from suspension.evaluation.parallel import check_ray_address
from suspension.outputs import check_writable
from suspension.settings import SettingsError, check_range
from suspension.task import terrains
from suspension.task.faults import parse_faults
from suspension.task.scenario import Scenario

EPISODES_RANGE = (1, 1000)
VIDEO_SUFFIXES = (".mp4", ".gif", ".png")


class CliError(Exception):
    """A user error: printed without a traceback, exit code 2."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, with what was kept (the default message: nothing was written)."""


# ----------------------------------------------------------------------------- validation
def controller_names(arg: str) -> list[str]:
    """The controllers ``--controller`` names (a comma list, or all), each registered."""
    names = available()
    if arg == "all":
        return names
    chosen = [c.strip() for c in arg.split(",") if c.strip()]
    bad = [c for c in chosen if c not in names]
    if bad or not chosen:
        unknown = ", ".join(bad) or "controller"
        raise CliError(f"--controller {arg!r}: unknown {unknown}; choose from {', '.join(names)} or all")
    return list(dict.fromkeys(chosen))


def terrain_names(args: argparse.Namespace) -> list[str]:
    """``--terrain``'s names (one, or a comma list of families), each a registered terrain."""
    arg = getattr(args, "terrain", None)
    if arg is None:
        return [Scenario.terrain]
    names = list(dict.fromkeys(t.strip() for t in arg.split(",") if t.strip()))
    bad = [t for t in names if t not in terrains.available()]
    if bad or not names:
        raise CliError(
            f"--terrain {arg!r}: unknown {', '.join(bad) or 'terrain'}; choose from {', '.join(terrains.available())}"
        )
    return names


def build_scenario(args: argparse.Namespace, **fixed: Any) -> Scenario:
    """The scenario of the scenario flags (and ``fixed``), its errors in the flags' words."""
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
        names = terrain_names(args)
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


def check_counts(args: argparse.Namespace) -> None:
    """Check ``--episodes``, ``--seeds``, ``--jobs`` and ``--ray-address`` where the subcommand has them."""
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


def for_rover(controllers: list[str], rover: str, *, explicit: bool) -> list[str]:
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


def policy_kwargs(args: argparse.Namespace, controllers: list[str]) -> dict[str, dict[str, Any]]:
    """``{"sac": {"policy": PATH}}`` for ``--policy``, after checking the file loads and fits the task."""
    if getattr(args, "policy", None) is None:
        return {}
    if "sac" not in controllers:
        raise CliError("--policy applies to the sac controller: add sac to --controller")
    make("sac", policy=str(args.policy))  # PolicyLoadError names the file and the reason
    return {"sac": {"policy": str(args.policy)}}


def check_outputs(*, directory: Path | None = None, file: Path | None = None) -> None:
    """Check an output directory, and a video file's suffix, can be written (nothing is created)."""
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


def evaluate_all(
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


def video_bytes(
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
