r"""Rerunnable tuning of the terrain settings (the face gate and the levelling springs) against the springs.

``python -m suspension.training.tune_terrain [--budget 24] [--jobs 2]`` searches
:class:`~suspension.controllers.terrain_mode.TerrainSettings` (the levelling springs' pitch and
roll gains and deadband, and whether drops are taken on with the manoeuvre)
on the terrain protocol's **training** worlds (train split seeds, default 1008-1079: eight
worlds of each of the nine families) and writes ``configs/terrain.yaml``, which the PID and
the MPC both read (:class:`~suspension.controllers.pid.PIDSettings`,
:class:`~suspension.controllers.mpc.MPCSettings`). The host controller is the shipped PID
(its levelling springs are the MPC's; the gate is the same object in both).

Cost of a candidate, from each training world's episode against the passive springs' episode
of the same world (paired): per family ``f`` the mean differences of peak pitch ``dp_f`` and
peak roll ``dr_f`` (deg, over the worlds both crossed), and

    J = sum_f [dp_f + dr_f + 3 max(dp_f, 0) + 3 max(dr_f, 0)] + 10 (worlds passive crossed and it did not),

so a family where the candidate is worse than the springs costs four times what a family where
it is better gains, and a lost crossing costs more than any attitude. The search is optuna's TPE,
seeded and sequential; its first trial is the springs themselves (50 N m/rad, no levelling), the
second a hand-set start. (A first study also searched the springs' rate and damping: see
:data:`SEARCHED`.) The study is stored in SQLite (``--study``) and resumed by rerunning.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing as mp
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from suspension.controllers.terrain_mode import DEFAULT_CONFIG, TerrainSettings
from suspension.settings import SettingsError, to_dict
from suspension.task import splits

TRAIN_SEEDS = range(1008, 1080)
"""Default training worlds: eight of each family (the terrain protocol's families take the seeds in turn)."""
WORSE_WEIGHT = 3.0
"""Extra weight on a family's mean difference where it is worse than the springs."""
FAIL_PENALTY = 10.0
"""Cost of a world the springs crossed and the candidate did not."""
SEARCHED: dict[str, tuple[float, float, bool]] = {
    "pitch_kp": (0.0, 3.0, False),
    "pitch_ki": (0.0, 3.0, False),
    "roll_kp": (0.0, 3.0, False),
    "roll_ki": (0.0, 3.0, False),
    "deadband_deg": (0.5, 3.0, False),
}
"""Settings the search moves: name -> (low, high, log-scaled); and ``drops`` (True or False). The springs'
rate and damping stay the passive rover's (50 N m/rad, 5 N m s/rad): a study that moved them too (30-400,
2-40) picked 43 and 8.6, which on the flat training worlds pitched 0.036 deg more than the springs (at the
springs' own rate: 0.005): on flat ground and rough roads a consistent difference that no levelling pays
back, and that a paired interval finds."""
SPRINGS = {"pitch_kp": 0.0, "pitch_ki": 0.0, "roll_kp": 0.0}
START = {"pitch_kp": 1.0, "pitch_ki": 0.5, "roll_kp": 1.0}


def _episode(job: tuple[str, int, dict[str, Any] | None]) -> dict[str, Any]:
    """One training episode: ``(controller, seed, terrain settings or None)`` -> its family and metrics."""
    name, seed, terrain = job
    from suspension.controllers import make
    from suspension.controllers.pid import PIDController, PIDSettings
    from suspension.evaluation.harness import run_episode
    from suspension.task import Scenario
    from suspension.task.protocol import load

    proto = load("terrain")
    world = proto.world(Scenario(), seed)
    if terrain is None:
        ctrl = make(name)
    else:
        ctrl = PIDController(settings=dataclasses.replace(PIDSettings.load(), terrain=TerrainSettings(**terrain)))
    m = run_episode(ctrl, world, seed).metrics
    return {
        "seed": seed,
        "family": proto.family(seed),
        "crossed": bool(m["success"]),
        "pitch": float(m["peak_pitch_deg"]),
        "roll": float(m["peak_roll_deg"]),
    }


def cost(runs: Sequence[dict[str, Any]], springs: dict[int, dict[str, Any]]) -> tuple[float, dict[str, Any]]:
    """``J`` of the module docstring for a candidate's ``runs`` against the springs' runs (by seed)."""
    by: dict[str, list[tuple[float, float]]] = {}
    lost = 0
    for r in runs:
        b = springs[r["seed"]]
        if not r["crossed"]:
            lost += int(b["crossed"])
            continue
        if b["crossed"]:
            by.setdefault(r["family"], []).append((r["pitch"] - b["pitch"], r["roll"] - b["roll"]))
    total, per = FAIL_PENALTY * lost, {}
    for fam, d in by.items():
        dp, dr = float(np.mean([x[0] for x in d])), float(np.mean([x[1] for x in d]))
        total += dp + dr + WORSE_WEIGHT * (max(dp, 0.0) + max(dr, 0.0))
        per[fam] = (round(dp, 3), round(dr, 3))
    return float(total), {"lost": lost, "families": per}


def _candidate(trial: Any) -> dict[str, Any]:
    vals: dict[str, Any] = {k: trial.suggest_float(k, lo, hi, log=log) for k, (lo, hi, log) in SEARCHED.items()}
    vals["drops"] = trial.suggest_categorical("drops", [True, False])
    return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in vals.items()}


def _first(overrides: dict[str, float]) -> dict[str, Any]:
    base = {k: float(getattr(TerrainSettings(), k)) for k in SEARCHED}
    return base | {"roll_ki": 0.0} | overrides | {"drops": True}


def tune(
    *, budget: int, seed: int, seeds: Sequence[int], jobs: int, study_path: Path, verbose: bool = True
) -> tuple[TerrainSettings, float, dict[str, Any]]:
    """Run (or resume) the search; the best settings, their cost and their per-family differences."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study_path.parent.mkdir(parents=True, exist_ok=True)
    study = optuna.create_study(
        sampler=optuna.samplers.TPESampler(seed=seed),
        storage=f"sqlite:///{study_path}",
        study_name="terrain",
        load_if_exists=True,
    )
    key = ",".join(map(str, seeds))
    if study.user_attrs.get("train_seeds", key) != key:
        raise SettingsError(f"{study_path} was run on other training seeds; give another --study")
    study.set_user_attr("train_seeds", key)
    with mp.get_context("spawn").Pool(jobs) as pool:
        springs = {r["seed"]: r for r in pool.map(_episode, [("passive", s, None) for s in seeds], chunksize=1)}
        if not study.trials:
            study.enqueue_trial(_first(SPRINGS))
            study.enqueue_trial(_first(START))
        t0 = time.perf_counter()
        while len(study.trials) < budget:
            trial = study.ask()
            cand = _candidate(trial)
            runs = pool.map(_episode, [("pid", s, cand) for s in seeds], chunksize=1)
            value, info = cost(runs, springs)
            trial.set_user_attr("info", info)
            study.tell(trial, value)
            if verbose:
                fams = ", ".join(f"{f} {dp:+.2f}/{dr:+.2f}" for f, (dp, dr) in info["families"].items())
                print(
                    f"trial {trial.number + 1}/{budget}: cost {value:.3f}, lost {info['lost']}, "
                    f"{time.perf_counter() - t0:.0f} s, {cand}; pitch/roll minus the springs' by family: {fams}",
                    file=sys.stderr,
                    flush=True,
                )
    best = study.best_trial
    params = dict(best.params)
    value = best.value if best.value is not None else math.inf
    return TerrainSettings(**params), float(value), best.user_attrs.get("info", {})


def _seed_range(text: str) -> range:
    lo, sep, hi = text.partition("-")
    try:
        r = range(int(lo), int(hi) + 1) if sep else range(int(lo), int(lo) + 1)
    except ValueError:
        raise SettingsError(f"--train-seeds {text!r}: expected FIRST-LAST, e.g. 1008-1079") from None
    if not r:
        raise SettingsError(f"--train-seeds {text!r}: the range is empty")
    return r


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry: ``python -m suspension.training.tune_terrain``."""
    p = argparse.ArgumentParser(
        prog="python -m suspension.training.tune_terrain",
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog="example: python -m suspension.training.tune_terrain --budget 24 --jobs 2",
    )
    p.add_argument("--budget", type=int, default=24, help="trials in the study, 1 to 1000")
    p.add_argument("--seed", type=int, default=0, help="search seed")
    p.add_argument("--train-seeds", default="1008-1079", help="training worlds FIRST-LAST (train split)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes, 1 to 64")
    p.add_argument("--study", type=Path, default=Path("runs/tuning/terrain_study.db"), help="optuna study file")
    p.add_argument(
        "--out", type=Path, default=None, help="YAML written with the best settings (default: the shipped terrain.yaml)"
    )
    args = p.parse_args(argv)
    try:
        if not 1 <= args.budget <= 1000:
            raise SettingsError(f"--budget {args.budget} is out of range: allowed 1 to 1000")
        if not 1 <= args.jobs <= 64:
            raise SettingsError(f"--jobs {args.jobs} is out of range: allowed 1 to 64")
        seeds = _seed_range(args.train_seeds)
        splits.check(list(seeds), splits.TRAIN, "--train-seeds")
        best, value, info = tune(budget=args.budget, seed=args.seed, seeds=seeds, jobs=args.jobs, study_path=args.study)
    except SettingsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    cmd = "python -m suspension.training.tune_terrain " + " ".join(sys.argv[1:] if argv is None else argv)
    fams = ", ".join(f"{f} {dp:+.2f}/{dr:+.2f}" for f, (dp, dr) in info.get("families", {}).items())
    header = (
        f"Terrain settings (face gate, levelling springs), written by\n  {cmd.strip()}\n"
        f"training worlds: terrain protocol seeds {seeds.start}-{seeds.stop - 1} (train split), host: the shipped PID\n"
        f"cost {value:.3f}, worlds lost against the springs {info.get('lost', 0)}; per family, mean peak pitch/roll "
        f"minus the springs', deg:\n  {fams}"
    )
    out = args.out or DEFAULT_CONFIG
    body = yaml.safe_dump(to_dict(best), sort_keys=False, default_flow_style=False)
    tmp = out.with_suffix(".yaml.tmp")
    tmp.write_text("".join(f"# {line}\n" for line in header.splitlines()) + body)
    tmp.replace(out)
    print(f"wrote {out} (cost {value:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["SEARCHED", "TRAIN_SEEDS", "cost", "main", "tune"]
