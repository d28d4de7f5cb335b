"""``suspension-train``: train a policy on the step-traversal task.

Examples::

    suspension-train --algo sac --seeds 0-4 --jobs 2 --ship   # 5 seeds tested; seed 0 shipped
    suspension-train --algo td3 --seeds 0-2 --jobs 2 --out runs/td3
    suspension-train --algo crossq --seeds 0-4 --backend ray --ray-address 10.0.0.5:6379 --out /shared/crossq
    suspension-train --algo sac --out runs/sac_single     # one run, no test
    suspension-train --algo ppo --timesteps 300000 --n-envs 2 --out runs/ppo
    suspension-train --compare runs/sac runs/td3 runs/ddpg runs/ppo --out runs/figures

Hyperparameters come from ``configs/<algo>.yaml`` (or ``--config FILE``); the
flags override the run's length, seed, vectorisation and reward.

Every input is checked before anything is written: a missing, broken or
out-of-range configuration, a bad flag value or an ``--out`` that cannot be
written ends with a message naming it and exit status 2. The run directory is
created when training starts; an interrupt (Ctrl-C) removes it again if the run
created it, and exits with status 130.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

from suspension.outputs import OutputError, check_writable
from suspension.settings import SettingsError
from suspension.training.config import ALGOS


class UsageError(Exception):
    """A command-line value that cannot be used; the message names it and why."""


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("suspension")
    except metadata.PackageNotFoundError:
        return "unknown"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="suspension-train",
        description=__doc__.split("\n\n")[0].replace("``", ""),  # the docstring's RST markup, not for a terminal
        epilog="examples:\n" + __doc__.split("Examples::\n\n")[1].split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    p.add_argument("--algo", choices=ALGOS, default="sac", help="algorithm (default: sac)")
    p.add_argument("--config", help="YAML run configuration (default: the packaged configs/<algo>.yaml)")
    p.add_argument("--timesteps", type=int, help="environment steps (default: from the config)")
    p.add_argument("--seed", type=int, help="seed of a single run (default: from the config)")
    p.add_argument(
        "--seeds",
        help="train one run per seed (N, A-B or a list: 0-4), test each kept policy on the test worlds and "
        "aggregate them (rliable); default: a single run",
    )
    p.add_argument(
        "--jobs", type=int, default=1, help="with --seeds: seeds trained at once, a process each (default 1)"
    )
    p.add_argument(
        "--test-episodes", type=int, default=20, help="with --seeds: test worlds, episode seeds 0..N-1 (default 20)"
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="with --seeds: a local process pool, or each seed and reference as a Ray task (default local)",
    )
    p.add_argument(
        "--ray-address",
        help="with --backend ray: an existing cluster, HOST:PORT (default: start a local instance of --jobs CPUs)",
    )
    p.add_argument("--test-height", type=float, default=0.32, help="with --seeds: test step height, m (default 0.32)")
    p.add_argument(
        "--ship",
        action="store_true",
        help="with --seeds and --algo sac: copy the first seed's kept policy and metadata into the package as the "
        "shipped sac policy (the first seed, fixed before any result: never the best-testing one)",
    )
    p.add_argument("--n-envs", type=int, help="vectorised environments (default: from the config)")
    p.add_argument("--reward", choices=("paper", "shaped", "v1"), help="reward (default: from the config)")
    p.add_argument("--eval-freq", type=int, help="environment steps between evaluations (default: from the config)")
    p.add_argument(
        "--no-demos", action="store_true", help="train from scratch: no demonstrations, no behaviour cloning"
    )
    p.add_argument("--out", help="output directory (default: runs/<algo>; runs/figures with --compare)")
    p.add_argument(
        "--compare",
        nargs="+",
        metavar="RUN",
        help="only plot the learning curves of these run directories into --out",
    )
    return p


def check_writable_dir(raw: str, flag: str = "--out") -> Path:
    """``raw`` as a directory this process can create or write into, without creating it.

    Raises:
        UsageError: naming the flag, the path and the reason (:func:`suspension.outputs.check_writable`).
    """
    try:
        check_writable(raw, directory=True)
    except OutputError as exc:
        raise UsageError(f"{flag} {exc}") from None
    return Path(raw)


def _load(args: argparse.Namespace) -> Any:
    """The resolved configuration of the command line (raises UsageError)."""
    import yaml

    from suspension.training.config import load_config, override

    where = f"--config {args.config}" if args.config is not None else f"the packaged {args.algo}.yaml"
    if args.config is not None and not args.config.strip():
        raise UsageError("--config '': an empty path; give a YAML file")
    try:
        cfg = load_config(args.algo, args.config)
    except FileNotFoundError:
        raise UsageError(f"{where}: no such file") from None
    except OSError as exc:
        raise UsageError(f"{where}: cannot read: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise UsageError(f"{where}: not valid YAML: {' '.join(str(exc).split())}") from None
    except UnicodeDecodeError as exc:
        raise UsageError(f"{where}: not a text file ({exc.reason})") from None
    except (SettingsError, TypeError, ValueError) as exc:
        raise UsageError(f"{where}: {exc}") from None
    flags = (
        ("--timesteps", "timesteps", args.timesteps),
        ("--seed", "seed", args.seed),
        ("--n-envs", "n_envs", args.n_envs),
        ("--eval-freq", "eval_freq", args.eval_freq),
    )
    train_over: dict[str, Any] = {}
    for flag, key, value in flags:
        if value is None:
            continue
        try:
            override(cfg, train={key: value})
        except SettingsError as exc:
            raise UsageError(f"{flag} {value}: {exc}") from None
        train_over[key] = value
    if args.no_demos:
        train_over.update(demo_controller="", demo_episodes=0, bc_steps=0)
    try:
        return override(cfg, env={"reward": args.reward} if args.reward else {}, train=train_over)
    except SettingsError as exc:
        raise UsageError(f"{where} with the flags: {exc}") from None


def _check_run_dir(raw: str) -> Path:
    """``raw`` as a training run's directory: config.json (naming the algorithm) and curves.csv."""
    import json

    run = Path(raw)
    if not run.is_dir():
        raise UsageError(f"--compare {raw}: not a directory")
    try:
        json.loads((run / "config.json").read_text())["config"]["algo_name"]
    except (OSError, ValueError, KeyError, TypeError):
        raise UsageError(f"--compare {raw}: not a run directory (no readable config.json)") from None
    if not (run / "curves.csv").is_file():
        raise UsageError(f"--compare {raw}: not a run directory (no curves.csv)")
    return run


def _compare(args: argparse.Namespace) -> int:
    from suspension.training.plots import MIN_POINTS, episodes, plot_compare

    if all((Path(r) / "summary.json").is_file() for r in args.compare):
        return _compare_seeds(args)
    runs = [_check_run_dir(r) for r in args.compare]
    out = check_writable_dir(args.out if args.out is not None else "runs/figures")
    short = [
        (raw, n)
        for raw, n in ((raw, episodes(run)) for raw, run in zip(args.compare, runs, strict=True))
        if n < MIN_POINTS
    ]
    path = plot_compare(runs, out)
    if path is None:
        raise UsageError(
            f"--compare: no run with {MIN_POINTS} finished episodes in {', '.join(args.compare)} "
            "(a curve needs two points): nothing to plot"
        )
    for raw, n in short:
        print(f"left out {raw}: {n} finished episode(s), a curve needs {MIN_POINTS}")
    print(f"wrote {path}")
    return 0


def _seeds_plan(args: argparse.Namespace, cfg: Any) -> tuple[list[int], Any]:
    """The seeds and test worlds of a several-seed run (raises UsageError)."""
    from suspension.training.seeds import TestWorlds, parse_seeds

    if args.seed is not None:
        raise UsageError("--seed and --seeds: give one (--seeds 3 trains seed 3 and tests it)")
    try:
        seeds = parse_seeds(args.seeds)
        worlds = TestWorlds(protocol=cfg.env.protocol, height=args.test_height, episodes=args.test_episodes)
    except SettingsError as exc:
        raise UsageError(str(exc)) from None
    if not 1 <= args.jobs <= 64:
        raise UsageError(f"--jobs {args.jobs} is out of range: 1 to 64")
    if args.jobs > 1 and cfg.train.n_envs > 1:
        raise UsageError(f"--jobs {args.jobs} with n_envs {cfg.train.n_envs}: one process per seed needs n_envs 1")
    if args.backend == "local" and args.ray_address is not None:
        raise UsageError("--ray-address needs --backend ray")
    if args.ray_address is not None:
        from suspension.evaluation.parallel import check_ray_address

        try:
            check_ray_address(args.ray_address)
        except SettingsError as exc:
            raise UsageError(str(exc)) from None
    if args.ship and args.algo != "sac":
        raise UsageError(f"--ship ships the SAC policy: --algo {args.algo} cannot be shipped")
    return seeds, worlds


def _compare_seeds(args: argparse.Namespace) -> int:
    """Several-seed runs (each with ``summary.json``): rliable's aggregates side by side and the seed bands."""
    import json

    from suspension.training.plots import plot_seed_curves
    from suspension.training.seeds import compare_markdown, summary_markdown

    summaries = {}
    for raw in args.compare:
        try:
            summaries[raw] = json.loads((Path(raw) / "summary.json").read_text())
        except (OSError, ValueError) as exc:
            raise UsageError(f"--compare {raw}: unreadable summary.json: {exc}") from None
    out = check_writable_dir(args.out if args.out is not None else "runs/figures")
    for summary in summaries.values():
        print(summary_markdown(summary) + "\n")
    print(compare_markdown(summaries))
    groups = {
        f"{s['algo'].upper()} ({Path(raw).name})": sorted(Path(raw).glob("seed_*")) for raw, s in summaries.items()
    }
    path = plot_seed_curves(groups, out / "learning_curves_algos.png")
    if path is not None:
        print(f"wrote {path}")
    else:
        print("not written: learning_curves_algos.png: no run has two periodic evaluations, a curve needs two")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``suspension-train``; returns the exit status."""
    args = _parser().parse_args(argv)
    raw = list(sys.argv[1:] if argv is None else argv)
    try:
        if args.compare:
            return _compare(args)
        cfg = _load(args)
        if args.seeds is None and (args.ship or args.jobs != 1 or args.backend != "local"):
            raise UsageError("--ship, --jobs and --backend need --seeds")
        out = check_writable_dir(args.out if args.out is not None else str(Path("runs") / args.algo))
        plan = _seeds_plan(args, cfg) if args.seeds is not None else None
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted before training: nothing written", file=sys.stderr)
        return 130
    from suspension.training.train import TrainingInterrupted, train

    if plan is not None:
        return _run_seeds(args, cfg, out, plan, ["suspension-train", *raw])
    try:
        result = train(args.algo, cfg, out, argv=["suspension-train", *raw])
    except TrainingInterrupted as exc:
        if exc.removed is not None:
            print(f"interrupted: removed {exc.removed}, which this run had created", file=sys.stderr)
        else:
            print(f"interrupted: {exc.out} existed before this run; its partial files are left", file=sys.stderr)
        return 130
    print(result.summary())
    return 0


def _run_seeds(args: argparse.Namespace, cfg: Any, out: Path, plan: tuple[list[int], Any], argv: list[str]) -> int:
    from suspension.training.seeds import run_seeds, ship, summary_markdown

    seeds, worlds = plan
    try:
        summary = run_seeds(
            args.algo,
            cfg,
            out,
            seeds,
            jobs=args.jobs,
            worlds=worlds,
            argv=argv,
            backend=args.backend,
            ray_address=args.ray_address,
        )
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        print(
            f"interrupted ({signal.Signals(signum).name}): every worker stopped; the finished seeds' directories "
            f"under {out} are kept (an unfinished seed's is removed)",
            file=sys.stderr,
        )
        return 128 + signum
    print(summary_markdown(summary))
    print(f"wrote {out / 'summary.json'}, {out / 'summary.md'}")
    if args.ship:
        for path in ship(out / f"seed_{seeds[0]}"):
            print(f"shipped {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
