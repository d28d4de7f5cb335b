r"""Rerunnable tuning of the PID's gains and pose schedule on simulated traversals.

Procedure (``python -m suspension.training.tuning pid [--protocol field]``):

1. Training worlds only: episode seeds from the train split
   (:data:`suspension.task.splits.TRAIN`, 1000-9999; every reported number uses
   test seeds 0..999) and step heights in the 25-32 cm range. ``--protocol``
   says what a seed's world is (:mod:`suspension.task.protocol`):

   * ``paper`` (the default, so the commands recorded before ``--protocol``
     existed still reproduce): the paper's world, where only the IMU noise
     differs between seeds, so a training episode differs from an evaluation
     episode by its height alone; its heights default to 0.26, 0.29 and 0.31 m,
     never the evaluation heights (0.25/0.28/0.32), with seed 1000.
   * ``field``: each episode runs on ``protocol.world(Scenario(height), seed)``,
     a world of its own (friction, payload, approach, face yaw, edge rounding,
     servo gain scatter, IMU mount, lidar perception), so a training seed's
     0.32 m step is not any evaluation world; defaults: heights 0.32, 0.29 and
     0.26 m x train seeds 1000-1007 (:data:`FIELD_TRAIN_HEIGHTS`,
     :data:`FIELD_TRAIN_SEEDS`: 24 episodes a trial).
2. Cost of a parameter vector: mean peak |pitch| (deg) over the training
   episodes plus half the worst one, plus 50 per episode that does not cross
   (a diverged simulation counts as a failure with a 60 deg peak).
3. Search: optuna's TPE sampler, seeded and sequential, so the same command
   gives the same settings bit for bit. Its first trial is the starting YAML
   (``configs/pid_start.yaml``: the schedule that first crossed the step; or
   ``configs/mpc_start.yaml``); the others are drawn within each parameter's
   range (:data:`PID_RANGE`, :data:`MPC_TUNED`). The study is stored in an
   SQLite file (``--study``, default ``runs/tuning/<controller>_study.db`` on
   ``paper``, ``runs/tuning/<controller>_field_study.db`` on ``field``), so an
   interrupted or shorter search is resumed by rerunning the command: trials
   already in the study count towards ``--budget``. The study records its
   training set and refuses to resume under another one.
   ``--prune`` stops a trial as soon as its cost must exceed the best so far
   (a lower bound after each episode, :func:`_cost`); ``--span`` narrows every
   range around the starting values (a local refinement of them).
4. The best vector is written as YAML (``--out``) with a header recording the
   command, the training set and the final cost.

Which parameters are tuned: the pitch loop's kp, ki, kd, the pitch-gain
schedule on the distance, and the feedforward pose knots. The roll loop is not
excited on a step across the path (roll stays near zero), so it cannot be tuned
here; it keeps the YAML's hand-set gains.

The MPC (``python -m suspension.training.tuning mpc``) is tuned by the same
search on the same training episodes, over the settings that shape its plan
(:data:`MPC_TUNED`: the planned-lift ramp, the pitch, contact, effort and rate
weights, the rate limit and the fade of the model-mismatch feedback); the
horizon, the reference, the solver and its caps are not tuned. Weights are
searched in log space.

Both shipped files came from the field protocol's training worlds, each search
started from the paper-protocol tuning it replaced (``configs/pid_paper.yaml``,
``configs/mpc_paper.yaml``, kept beside them); each file's header records its
command. The MPC's::

    python -m suspension.training.tuning mpc --protocol field --budget 40 --seed 0 --prune \
        --start suspension/controllers/configs/mpc_paper.yaml --set horizon=25 \
        --study runs/tuning/mpc_field_h25_study.db

(``--set`` fixes a setting the search does not move; the horizon is 25 steps,
not the start's 50, because the same study at 50 gave a controller call over
the 1 ms target on training episodes at no lower training cost.)

(``configs/mpc_paper.yaml`` itself came from ``python -m suspension.training.tuning mpc
--budget 80 --seed 0``, from ``configs/mpc_start.yaml``.)
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from suspension.controllers.pid import CONFIG_DIR, DEFAULT_CONFIG, PIDController, PIDSettings
from suspension.settings import from_mapping, to_dict

TRAIN_HEIGHTS = (0.26, 0.29, 0.31)
"""Default training step heights, m (inside 25-32 cm, not the evaluation heights)."""
TRAIN_SEED = 1000
"""The paper protocol's training seed (the first of the train split; evaluation uses 0..N)."""
FIELD_TRAIN_HEIGHTS = (0.32, 0.29, 0.26)
"""The field protocol's default training heights, m (each seed's world differs from every test world;
tallest first, so a pruned trial stops soonest)."""
FIELD_TRAIN_SEEDS = tuple(range(1000, 1008))
"""The field protocol's default training seeds (train split): eight worlds per height."""
START_CONFIG = CONFIG_DIR / "pid_start.yaml"
"""The hand-made schedule the PID search starts from."""
MPC_START_CONFIG = CONFIG_DIR / "mpc_start.yaml"
"""The hand-set MPC settings its search starts from."""
FAIL_PENALTY = 50.0
"""Cost added per training episode that does not cross."""

_GAIN_SCALE = {"kp": 0.3, "ki": 0.3, "kd": 0.03}


MPC_TUNED: dict[str, tuple[float, float, bool]] = {
    "ramp_length": (0.0, 0.6, False),
    "ramp_end": (-0.1, 0.3, False),
    "q_pitch": (0.1, 1e4, True),
    "q_contact": (1.0, 1e5, True),
    "r_effort": (1e-3, 1e2, True),
    "r_rate": (1e-2, 1e3, True),
    "rate_limit": (1.0, 20.0, False),
    "bias_decay": (0.0, 1.0, False),
}
"""MPC settings the search moves: name -> (low, high, log-scaled)."""
PID_RANGE = {"kp": (0.0, 0.3), "ki": (0.0, 1.0), "kd": (0.0, 0.3), "gain_knots": (-3.0, 3.0), "ff_deg": (-37.0, 37.0)}
"""PID search ranges: the pitch loop's gains, the gain-schedule knots, the feedforward knots (deg)."""


def _ranges(base: Any, span: float = 1.0) -> dict[str, tuple[float, float, bool]]:
    """Each tuned parameter's search range: name -> (low, high, log-scaled).

    ``span`` < 1 narrows every range to the starting value +/- ``span`` times the full range's
    width (in log space for log-scaled ones), clipped to the full range: a local refinement of
    ``base`` instead of a search of the whole box.
    """
    if isinstance(base, PIDSettings):
        full: dict[str, tuple[float, float, bool]] = {k: (*PID_RANGE[k], False) for k in ("kp", "ki", "kd")}
        full |= {f"gain_{i}": (*PID_RANGE["gain_knots"], False) for i in range(len(base.gain_knots))}
        full |= {f"front_{i}": (*PID_RANGE["ff_deg"], False) for i in range(len(base.ff_front_deg))}
        full |= {f"rear_{i}": (*PID_RANGE["ff_deg"], False) for i in range(len(base.ff_rear_deg))}
    else:
        full = dict(MPC_TUNED)
    if span >= 1.0:
        return full
    start = _start_params(base, full)
    out = {}
    for k, (lo, hi, log) in full.items():
        f = math.log if log else float
        inv = math.exp if log else float
        half = span * (f(hi) - f(lo))
        out[k] = (max(lo, inv(f(start[k]) - half)), min(hi, inv(f(start[k]) + half)), log)
    return out


def _suggest(trial: Any, base: Any, ranges: dict[str, tuple[float, float, bool]]) -> Any:
    """Settings for one optuna trial: the tuned fields drawn from ``ranges``, the rest as in ``base``."""
    vals = {name: trial.suggest_float(name, lo, hi, log=log) for name, (lo, hi, log) in ranges.items()}
    if isinstance(base, PIDSettings):
        return dataclasses.replace(
            base,
            kp=vals["kp"],
            ki=vals["ki"],
            kd=vals["kd"],
            gain_knots=tuple(vals[f"gain_{i}"] for i in range(len(base.gain_knots))),
            ff_front_deg=tuple(vals[f"front_{i}"] for i in range(len(base.ff_front_deg))),
            ff_rear_deg=tuple(vals[f"rear_{i}"] for i in range(len(base.ff_rear_deg))),
        )
    return dataclasses.replace(base, **{k: round(v, 6) for k, v in vals.items()})


def _start_params(base: Any, ranges: dict[str, tuple[float, float, bool]]) -> dict[str, float]:
    """The starting settings as an optuna trial's parameters (clipped into the ranges)."""
    if isinstance(base, PIDSettings):
        out = {k: float(getattr(base, k)) for k in ("kp", "ki", "kd")}
        out |= {f"gain_{i}": float(v) for i, v in enumerate(base.gain_knots)}
        out |= {f"front_{i}": float(v) for i, v in enumerate(base.ff_front_deg)}
        out |= {f"rear_{i}": float(v) for i, v in enumerate(base.ff_rear_deg)}
    else:
        out = {name: float(getattr(base, name)) for name in ranges}
    return {k: float(np.clip(out[k], lo, hi)) for k, (lo, hi, _) in ranges.items()}


def _build(settings: Any) -> Any:
    if isinstance(settings, PIDSettings):
        return PIDController(settings=settings)
    from suspension.controllers.mpc import MPCController

    return MPCController(settings=settings)


def training_cost(
    settings: Any,
    heights: Sequence[float] = TRAIN_HEIGHTS,
    seeds: Sequence[int] = (TRAIN_SEED,),
    protocol: str = "paper",
) -> tuple[float, list[float], int]:
    """Cost of PID or MPC settings on the training episodes (every height x every seed).

    Args:
        settings: The controller's settings.
        heights: Step heights, m.
        seeds: Episode seeds (train split).
        protocol: A protocol name or YAML (:func:`suspension.task.protocol.load`): episode ``seed``
            runs on ``protocol.world(Scenario(step_height=h), seed)``.

    Returns:
        (cost, peak pitch of every episode in deg, number of failures).
    """
    cost, peaks, fails, _ = _cost(settings, heights, seeds, protocol)
    return cost, peaks, fails


def _cost(
    settings: Any, heights: Sequence[float], seeds: Sequence[int], protocol: str, stop_above: float | None = None
) -> tuple[float, list[float], int, bool]:
    """:func:`training_cost`, stopped as soon as the cost must exceed ``stop_above``.

    After ``k`` of ``n`` episodes the cost is at least ``sum(peaks) / n + max(peaks) / 2 + 50 fails``
    (the episodes still to run add a peak of 0 at best), so a candidate whose bound is already above
    the best cost found cannot become the best: it is stopped there.

    Returns:
        (the cost, or the bound when stopped; the peaks run; the failures among them; complete).
    """
    from suspension.evaluation.harness import run_episode
    from suspension.task import Scenario, build_loop
    from suspension.task import protocol as protocols

    proto = protocols.load(protocol)
    peaks: list[float] = []
    fails = 0
    total = len(heights) * len(seeds)
    for h in heights:
        base = Scenario(step_height=h)
        ctrl = _build(settings)
        loop = build_loop(base, ctrl.actuation)
        for seed in seeds:
            try:
                scenario = proto.world(base, seed)
                if scenario is not base:  # a world of its own: its own plant, terrain and sensors
                    loop = build_loop(scenario, ctrl.actuation, seed)
                ep = run_episode(ctrl, scenario, seed, loop)
                peaks.append(float(ep.metrics["peak_pitch_deg"]))
                fails += 0 if ep.metrics["success"] else 1
            except Exception:  # a diverged simulation is a failed candidate, not a crash of the search
                peaks.append(60.0)
                fails += 1
            if stop_above is not None and len(peaks) < total:
                bound = float(math.fsum(peaks) / total + 0.5 * max(peaks) + FAIL_PENALTY * fails)
                if bound > stop_above:
                    return bound, peaks, fails, False
    cost = float(np.mean(peaks) + 0.5 * np.max(peaks) + FAIL_PENALTY * fails)
    return cost, peaks, fails, True


def tune(
    base: Any,
    *,
    budget: int,
    seed: int,
    heights: Sequence[float] = TRAIN_HEIGHTS,
    seeds: Sequence[int] = (TRAIN_SEED,),
    protocol: str = "paper",
    prune: bool = False,
    span: float = 1.0,
    study_path: Path | None = None,
    verbose: bool = True,
    fixed: dict[str, Any] | None = None,
) -> tuple[Any, float]:
    """Optuna TPE search (seeded, sequential) over the PID's or the MPC's tuned settings.

    Args:
        base: Starting settings (the first trial; the untuned fields of every trial).
        budget: Trials in the study in all (those already stored count).
        seed: The sampler's seed.
        heights: Training step heights, m.
        seeds: Training episode seeds.
        protocol: The protocol whose worlds the seeds draw (:func:`training_cost`).
        prune: Stop a trial once its cost must exceed the best so far (:func:`_cost`); it is stored as
            pruned, its bound reported as its last intermediate value. A stopped trial could not have
            been the best, but the sampler learns less about bad regions, so the search differs from
            an unpruned one (both are deterministic).
        span: Search ranges narrowed around ``base`` (:func:`_ranges`; 1: the full ranges).
        study_path: SQLite file holding the study (``None``: in memory).
        verbose: Print every improvement.
        fixed: Untuned settings that ``base`` carries in place of its start file's (``--set``); recorded
            in the study's training set, so a study is never resumed under other fixed settings.

    Returns:
        The best settings and their cost.

    Raises:
        SettingsError: If the stored study was run on another training set.
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{study_path}" if study_path is not None else None
    from suspension.settings import SettingsError

    kind = "pid" if isinstance(base, PIDSettings) else "mpc"
    # The paper study keeps its pre-protocol name, so its stored studies still resume.
    name = f"{kind}-seed{seed}" if protocol == "paper" else f"{kind}-{Path(protocol).stem}-seed{seed}"
    study = optuna.create_study(
        study_name=name,
        storage=storage,
        load_if_exists=True,
        direction="minimize",
        sampler=optuna.samplers.TPESampler(seed=seed, n_startup_trials=10, multivariate=True),
    )
    ranges = _ranges(base, span)
    training: dict[str, Any] = {
        "protocol": protocol,
        "heights": [float(h) for h in heights],
        "seeds": [int(s) for s in seeds],
    }
    if span < 1.0:
        training["span"] = span
    if fixed:
        training["set"] = dict(sorted(fixed.items()))
    stored = study.user_attrs.get("training")
    if stored is not None and stored != training:
        raise SettingsError(
            f"study {study_path} ({name}) was run on {stored}, not {training}: pass another --study or --seed"
        )
    study.set_user_attr("training", training)
    finished = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    done = [t for t in study.trials if t.state in finished]
    if not study.trials:
        study.enqueue_trial(_start_params(base, ranges))
    t0 = time.perf_counter()

    def objective(trial: Any) -> float:
        cand = _suggest(trial, base, ranges)
        values = [t.value for t in study.trials if t.value is not None and t.state == optuna.trial.TrialState.COMPLETE]
        f, peaks, fails, complete = _cost(cand, heights, seeds, protocol, min(values) if prune and values else None)
        trial.set_user_attr("peaks", [round(p, 3) for p in peaks])
        trial.set_user_attr("fails", fails)
        if verbose:
            mark = "*" if complete and f <= min([f, *values]) else " "
            what = "cost" if complete else f"stopped after {len(peaks)} episodes, cost >="
            print(
                f"{mark}[{trial.number + 1}/{budget}, {time.perf_counter() - t0:.0f} s] {what} {f:.3f} "
                f"peaks {np.round(peaks, 2).tolist()} fails {fails}",
                flush=True,
            )
        if not complete:
            trial.report(f, step=len(peaks))
            raise optuna.TrialPruned()
        return f

    remaining = max(0, budget - len(done))
    if remaining:
        study.optimize(objective, n_trials=remaining)
    best = _suggest(optuna.trial.FixedTrial(study.best_trial.params), base, ranges)
    return best, float(study.best_value)


def _parse_set(items: Sequence[str], base: Any) -> dict[str, Any]:
    """``--set KEY=VALUE`` items as settings (values read as YAML scalars), refusing tuned and unknown keys.

    Raises:
        SettingsError: On a malformed item, an unknown key or a key the search moves.
    """
    from suspension.settings import SettingsError

    names = {f.name for f in dataclasses.fields(base)}
    tuned = set(_ranges(base))
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SettingsError(f"--set {item!r}: expected KEY=VALUE")
        if key not in names:
            raise SettingsError(f"--set {key}: unknown setting; allowed: {', '.join(sorted(names - tuned))}")
        if key in tuned:
            raise SettingsError(f"--set {key}: the search moves it; allowed: {', '.join(sorted(names - tuned))}")
        out[key] = yaml.safe_load(value)
    return out


def write_settings(settings: Any, path: Path, header: str) -> None:
    """Write settings as YAML with a comment header (atomically: nothing half written)."""
    body = yaml.safe_dump(to_dict(settings), sort_keys=False, default_flow_style=False)
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text("".join(f"# {line}\n" for line in header.splitlines()) + body)
    tmp.replace(path)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry: ``python -m suspension.training.tuning pid [--budget N]``."""
    p = argparse.ArgumentParser(prog="python -m suspension.training.tuning", description=__doc__.splitlines()[0])
    p.add_argument("controller", choices=["pid", "mpc"], help="what to tune")
    p.add_argument("--budget", type=int, default=80, help="trials in the study (default 80)")
    p.add_argument("--seed", type=int, default=0, help="search seed (default 0)")
    p.add_argument(
        "--protocol",
        default="paper",
        help="the worlds the training seeds draw: paper (default), field, or a protocol YAML",
    )
    p.add_argument(
        "--heights",
        type=float,
        nargs="+",
        help="training step heights, m, 0.25 to 0.32 (default: paper 0.26 0.29 0.31; field 0.32 0.29 0.26)",
    )
    p.add_argument(
        "--train-seeds",
        type=int,
        nargs="+",
        help="training episode seeds, train split 1000-9999 (default: paper 1000; field 1000-1007)",
    )
    p.add_argument(
        "--prune",
        action="store_true",
        help="stop a trial once its cost must exceed the best so far (same best trial, much faster search)",
    )
    p.add_argument(
        "--span",
        type=float,
        default=1.0,
        help="search within the start +/- SPAN x each range's width (0 < SPAN <= 1; default 1: the full ranges)",
    )
    p.add_argument("--start", type=Path, help="starting YAML (default: configs/pid_start.yaml, configs/mpc_start.yaml)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an untuned setting overriding the start's for the whole search, e.g. horizon=25 (repeatable)",
    )
    p.add_argument("--out", type=Path, help="output YAML (default: configs/pid.yaml, configs/mpc.yaml)")
    p.add_argument(
        "--study", type=Path, help="optuna study, SQLite (a rerun resumes it; default: runs/tuning/CONTROLLER_study.db)"
    )
    args = p.parse_args(argv)
    from suspension.controllers.mpc import DEFAULT_CONFIG as MPC_CONFIG
    from suspension.controllers.mpc import MPCSettings
    from suspension.outputs import OutputError, check_writable
    from suspension.settings import SettingsError
    from suspension.task import protocol as protocols
    from suspension.task import splits

    if args.budget < 0:
        p.error(f"--budget={args.budget} is out of range: allowed 0 or more")
    if not 0.0 < args.span <= 1.0:
        p.error(f"--span={args.span} is out of range: allowed above 0 up to 1")
    try:
        protocols.load(args.protocol)
    except SettingsError as exc:
        p.error(f"--protocol: {exc}")
    field_like = args.protocol != "paper"
    if args.heights is None:
        args.heights = list(FIELD_TRAIN_HEIGHTS if field_like else TRAIN_HEIGHTS)
    if args.train_seeds is None:
        args.train_seeds = list(FIELD_TRAIN_SEEDS if field_like else (TRAIN_SEED,))
    for h in args.heights:
        if not 0.25 <= h <= 0.32:
            p.error(f"--heights value {h} is out of range: training heights lie in 0.25 to 0.32 m")
    try:
        splits.check(args.train_seeds, splits.TRAIN, "--train-seeds value")
    except SettingsError as exc:
        p.error(f"{exc}")

    cls: Any = PIDSettings if args.controller == "pid" else MPCSettings
    start = args.start or (START_CONFIG if args.controller == "pid" else MPC_START_CONFIG)
    out = args.out or (DEFAULT_CONFIG if args.controller == "pid" else MPC_CONFIG)
    try:
        base = cls.load(start)
        fixed = _parse_set(args.set, base)
        base = from_mapping(cls, {**to_dict(base), **fixed}, where="--set")
        check_writable(out, directory=False)  # fail now, not after the search
    except (OSError, SettingsError, OutputError) as exc:
        p.error(f"{exc}")
    # Never beside the packaged YAML: the study is a work file, and a stale one would be resumed.
    tag = "" if args.protocol == "paper" else f"_{Path(args.protocol).stem}"
    study = args.study or Path("runs") / "tuning" / f"{args.controller}{tag}_study.db"
    try:
        check_writable(study, directory=False)
    except OutputError as exc:
        p.error(f"{exc}")
    study.parent.mkdir(parents=True, exist_ok=True)  # input validated: the run may create its work files now
    try:
        best, _ = tune(
            base,
            budget=args.budget,
            seed=args.seed,
            heights=args.heights,
            seeds=args.train_seeds,
            protocol=args.protocol,
            prune=args.prune,
            span=args.span,
            study_path=study,
            fixed=fixed,
        )
    except SettingsError as exc:
        p.error(f"{exc}")
    final, peaks, fails = training_cost(best, args.heights, args.train_seeds, args.protocol)
    start_arg = (f" --start {args.start}" if args.start else "") + (" --prune" if args.prune else "")
    start_arg += f" --span {args.span}" if args.span < 1.0 else ""
    start_arg += "".join(f" --set {item}" for item in args.set)
    header = (
        f"{args.controller.upper()} settings, written by\n"
        f"  python -m suspension.training.tuning {args.controller} --protocol {args.protocol} --budget {args.budget} "
        f"--seed {args.seed}{start_arg} --heights {' '.join(str(h) for h in args.heights)} "
        f"--train-seeds {' '.join(map(str, args.train_seeds))}\n"
        f"optuna study {study}\n"
        f"training cost {final:.3f}, peak pitch {', '.join(f'{v:.2f}' for v in peaks)} deg, failures {fails}"
    )
    write_settings(best, out, header)
    print(f"wrote {out} (cost {final:.3f}; {math.fsum(peaks) / len(peaks):.2f} deg mean peak)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
