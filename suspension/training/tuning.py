"""Rerunnable tuning of the PID's gains and pose schedule on simulated traversals.

Procedure (``python -m suspension.training.tuning pid``):

1. Training scenarios only: step heights drawn from the 25-32 cm training
   range but never the evaluation heights (default 0.26, 0.29, 0.31 m) and
   episode seeds from 1000 up (evaluation uses seeds 0..N).
2. Cost of a parameter vector: mean peak |pitch| (deg) over the training
   episodes plus half the worst one, plus 50 per episode that does not cross.
3. Search: optuna's TPE sampler, seeded and sequential, so the same command
   gives the same settings bit for bit. Its first trial is the starting YAML
   (``configs/pid_start.yaml``: the schedule that first crossed the step; or
   ``configs/mpc_start.yaml``); the others are drawn within each parameter's
   range (:data:`PID_RANGE`, :data:`MPC_TUNED`). The study is stored in an
   SQLite file (``--study``, default ``runs/tuning/<controller>_study.db``), so an interrupted or
   shorter search is resumed by rerunning the command: trials already in the
   study count towards ``--budget``.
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
searched in log space. The shipped ``configs/mpc.yaml`` (its own posture plan as
reference) came from::

    python -m suspension.training.tuning mpc --budget 80 --seed 0

The shipped ``configs/pid.yaml`` predates the optuna search: it was written by
the (1+1) evolution strategy this module used before (``--budget 150 --seed 0``).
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
from suspension.settings import to_dict

TRAIN_HEIGHTS = (0.26, 0.29, 0.31)
"""Default training step heights, m (inside 25-32 cm, not the evaluation heights)."""
TRAIN_SEED = 1000
"""First training seed (evaluation uses 0..N)."""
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
PID_RANGE = {"kp": (0.0, 0.3), "ki": (0.0, 1.0), "kd": (0.0, 0.3), "gain_knots": (0.0, 3.0), "ff_deg": (-37.0, 37.0)}
"""PID search ranges: the pitch loop's gains, the gain-schedule knots, the feedforward knots (deg)."""


def _suggest(trial: Any, base: Any) -> Any:
    """Settings for one optuna trial: the tuned fields drawn, the rest as in ``base``."""
    if isinstance(base, PIDSettings):
        lo, hi = PID_RANGE["gain_knots"]
        flo, fhi = PID_RANGE["ff_deg"]
        return dataclasses.replace(
            base,
            kp=trial.suggest_float("kp", *PID_RANGE["kp"]),
            ki=trial.suggest_float("ki", *PID_RANGE["ki"]),
            kd=trial.suggest_float("kd", *PID_RANGE["kd"]),
            gain_knots=tuple(trial.suggest_float(f"gain_{i}", lo, hi) for i in range(len(base.gain_knots))),
            ff_front_deg=tuple(trial.suggest_float(f"front_{i}", flo, fhi) for i in range(len(base.ff_front_deg))),
            ff_rear_deg=tuple(trial.suggest_float(f"rear_{i}", flo, fhi) for i in range(len(base.ff_rear_deg))),
        )
    vals = {name: trial.suggest_float(name, lo, hi, log=log) for name, (lo, hi, log) in MPC_TUNED.items()}
    return dataclasses.replace(base, **{k: round(v, 6) for k, v in vals.items()})


def _start_params(base: Any) -> dict[str, float]:
    """The starting settings as an optuna trial's parameters (clipped into the ranges)."""
    if isinstance(base, PIDSettings):
        out = {k: float(getattr(base, k)) for k in ("kp", "ki", "kd")}
        out |= {f"gain_{i}": float(v) for i, v in enumerate(base.gain_knots)}
        out |= {f"front_{i}": float(v) for i, v in enumerate(base.ff_front_deg)}
        out |= {f"rear_{i}": float(v) for i, v in enumerate(base.ff_rear_deg)}
        rng = {"kp": PID_RANGE["kp"], "ki": PID_RANGE["ki"], "kd": PID_RANGE["kd"]}
        knots = {k: PID_RANGE["gain_knots" if k.startswith("gain") else "ff_deg"] for k in out if k not in rng}
        return {k: float(np.clip(v, *(rng | knots)[k])) for k, v in out.items()}
    return {name: float(np.clip(getattr(base, name), lo, hi)) for name, (lo, hi, _) in MPC_TUNED.items()}


def _build(settings: Any) -> Any:
    if isinstance(settings, PIDSettings):
        return PIDController(settings=settings)
    from suspension.controllers.mpc import MPCController

    return MPCController(settings=settings)


def training_cost(
    settings: Any, heights: Sequence[float] = TRAIN_HEIGHTS, seeds: Sequence[int] = (TRAIN_SEED,)
) -> tuple[float, list[float], int]:
    """Cost of PID settings on the training episodes.

    Returns:
        (cost, peak pitch of every episode in deg, number of failures).
    """
    from suspension.evaluation.harness import run_episode
    from suspension.task import Scenario, build_loop

    peaks: list[float] = []
    fails = 0
    for h in heights:
        scenario = Scenario(step_height=h)
        ctrl = _build(settings)
        loop = build_loop(scenario, ctrl.actuation)
        for seed in seeds:
            try:
                ep = run_episode(ctrl, scenario, seed, loop)
                peaks.append(float(ep.metrics["peak_pitch_deg"]))
                fails += 0 if ep.metrics["success"] else 1
            except Exception:  # a diverged simulation is a failed candidate, not a crash of the search
                peaks.append(60.0)
                fails += 1
    cost = float(np.mean(peaks) + 0.5 * np.max(peaks) + FAIL_PENALTY * fails)
    return cost, peaks, fails


def tune(
    base: Any,
    *,
    budget: int,
    seed: int,
    heights: Sequence[float] = TRAIN_HEIGHTS,
    seeds: Sequence[int] = (TRAIN_SEED,),
    study_path: Path | None = None,
    verbose: bool = True,
) -> tuple[Any, float]:
    """Optuna TPE search (seeded, sequential) over the PID's or the MPC's tuned settings.

    Args:
        base: Starting settings (the first trial; the untuned fields of every trial).
        budget: Trials in the study in all (those already stored count).
        seed: The sampler's seed.
        heights: Training step heights, m.
        seeds: Training episode seeds.
        study_path: SQLite file holding the study (``None``: in memory).
        verbose: Print every improvement.

    Returns:
        The best settings and their cost.
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{study_path}" if study_path is not None else None
    kind = "pid" if isinstance(base, PIDSettings) else "mpc"
    study = optuna.create_study(
        study_name=f"{kind}-seed{seed}",
        storage=storage,
        load_if_exists=True,
        direction="minimize",
        sampler=optuna.samplers.TPESampler(seed=seed, n_startup_trials=10, multivariate=True),
    )
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not study.trials:
        study.enqueue_trial(_start_params(base))
    t0 = time.perf_counter()

    def objective(trial: Any) -> float:
        cand = _suggest(trial, base)
        f, peaks, fails = training_cost(cand, heights, seeds)
        trial.set_user_attr("peaks", [round(p, 3) for p in peaks])
        trial.set_user_attr("fails", fails)
        if verbose:
            best = min([f] + [t.value for t in study.trials if t.value is not None])
            mark = "*" if f <= best else " "
            print(
                f"{mark}[{trial.number + 1}/{budget}, {time.perf_counter() - t0:.0f} s] cost {f:.3f} "
                f"peaks {np.round(peaks, 2).tolist()} fails {fails}",
                flush=True,
            )
        return f

    remaining = max(0, budget - len(done))
    if remaining:
        study.optimize(objective, n_trials=remaining)
    best = _suggest(optuna.trial.FixedTrial(study.best_trial.params), base)
    return best, float(study.best_value)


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
    p.add_argument("--heights", type=float, nargs="+", default=list(TRAIN_HEIGHTS), help="training step heights, m")
    p.add_argument("--train-seeds", type=int, nargs="+", default=[TRAIN_SEED], help="training episode seeds (>= 1000)")
    p.add_argument("--start", type=Path, help="starting YAML (default: configs/pid_start.yaml, configs/mpc_start.yaml)")
    p.add_argument("--out", type=Path, help="output YAML (default: configs/pid.yaml, configs/mpc.yaml)")
    p.add_argument(
        "--study", type=Path, help="optuna study, SQLite (a rerun resumes it; default: runs/tuning/CONTROLLER_study.db)"
    )
    args = p.parse_args(argv)
    if args.budget < 0:
        p.error(f"--budget={args.budget} is out of range: allowed 0 or more")
    for h in args.heights:
        if not 0.25 <= h <= 0.32:
            p.error(f"--heights value {h} is out of range: training heights lie in 0.25 to 0.32 m")
    for s in args.train_seeds:
        if s < 1000:
            p.error(f"--train-seeds value {s} is out of range: training seeds are 1000 or more (0..N evaluate)")
    from suspension.controllers.mpc import DEFAULT_CONFIG as MPC_CONFIG
    from suspension.controllers.mpc import MPCSettings
    from suspension.outputs import OutputError, check_writable
    from suspension.settings import SettingsError

    cls: Any = PIDSettings if args.controller == "pid" else MPCSettings
    start = args.start or (START_CONFIG if args.controller == "pid" else MPC_START_CONFIG)
    out = args.out or (DEFAULT_CONFIG if args.controller == "pid" else MPC_CONFIG)
    try:
        base = cls.load(start)
        check_writable(out, directory=False)  # fail now, not after the search
    except (OSError, SettingsError, OutputError) as exc:
        p.error(f"{exc}")
    # Never beside the packaged YAML: the study is a work file, and a stale one would be resumed.
    study = args.study or Path("runs") / "tuning" / f"{args.controller}_study.db"
    try:
        check_writable(study, directory=False)
    except OutputError as exc:
        p.error(f"{exc}")
    study.parent.mkdir(parents=True, exist_ok=True)  # input validated: the run may create its work files now
    best, _ = tune(
        base, budget=args.budget, seed=args.seed, heights=args.heights, seeds=args.train_seeds, study_path=study
    )
    final, peaks, fails = training_cost(best, args.heights, args.train_seeds)
    header = (
        f"{args.controller.upper()} settings, written by\n"
        f"  python -m suspension.training.tuning {args.controller} --budget {args.budget} --seed {args.seed} "
        f"--heights {' '.join(str(h) for h in args.heights)} --train-seeds {' '.join(map(str, args.train_seeds))}\n"
        f"optuna study {study}\n"
        f"training cost {final:.3f}, peak pitch {', '.join(f'{v:.2f}' for v in peaks)} deg, failures {fails}"
    )
    write_settings(best, out, header)
    print(f"wrote {out} (cost {final:.3f}; {math.fsum(peaks) / len(peaks):.2f} deg mean peak)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
