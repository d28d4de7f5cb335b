"""Training benchmark: env throughput, and the wall time `suspension-train --algo sac` needs.

Prints a table and exits non-zero when a named target is missed:

* env steps/s, single process (random actions, resets included, median of repeats): >= 1,500
  (the shipped policy's task settings, read from ``sac_step.json``; ``env.step`` alone and the
  cost of a reset are printed too);
* env steps/s, vectorised (SubprocVecEnv over the cores): reported;
* wall time of the shipped policy's own training command (read from
  ``suspension/controllers/policies/sac_step.json``) until its periodic
  evaluation first reaches the shipped policy's quality (every held-out height
  crossed, worst peak pitch within QUALITY_TOLERANCE_DEG of the shipped one's): < 30 min.

    python benchmarks/training.py               # everything (trains: minutes)
    python benchmarks/training.py --skip-train  # throughput only
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

TARGET_ENV_STEPS_PER_S = 1500.0
TARGET_TRAIN_WALL_S = 30 * 60.0
QUALITY_TOLERANCE_DEG = 0.5
META = Path(__file__).resolve().parents[1] / "suspension" / "controllers" / "policies" / "sac_step.json"


def shipped_env_kwargs() -> dict:
    """The task settings the shipped policy was trained on (what training steps through)."""
    from suspension.envs import EnvSettings
    from suspension.settings import from_mapping, to_dict

    env = json.loads(META.read_text())["config"]["env"]
    return to_dict(from_mapping(EnvSettings, env))


def single_env_rate(steps: int, repeats: int) -> tuple[float, float, float, float]:
    from suspension.envs import StepTraversalEnv

    rates, step_only, reset_ms, lengths = [], [], [], []
    for rep in range(repeats):
        env = StepTraversalEnv(**shipped_env_kwargs())
        env.reset(seed=rep)
        rng = np.random.default_rng(rep)
        actions = rng.uniform(-1, 1, (steps, 4)).astype(np.float32)
        t0 = time.perf_counter()
        resets, n_resets = 0.0, 0
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                r0 = time.perf_counter()
                env.reset()
                resets += time.perf_counter() - r0
                n_resets += 1
        # Resets (rebuild + run-up) are part of training's cost: the target counts them.
        wall = time.perf_counter() - t0
        rates.append(steps / wall)
        step_only.append(steps / (wall - resets))
        reset_ms.append(1000.0 * resets / max(n_resets, 1))
        lengths.append(steps / max(n_resets, 1))
    med = statistics.median
    return med(rates), med(step_only), med(reset_ms), med(lengths)


def vec_env_rate(n_envs: int, steps: int, repeats: int) -> float:
    import gymnasium as gym
    from stable_baselines3.common.vec_env import SubprocVecEnv

    import suspension.envs

    kwargs = shipped_env_kwargs()

    def thunk() -> gym.Env:
        return gym.make(suspension.envs.ENV_ID, **kwargs)

    venv = SubprocVecEnv([thunk] * n_envs, start_method="forkserver")
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    rates = []
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(steps // n_envs):
                venv.step(rng.uniform(-1, 1, (n_envs, 4)).astype(np.float32))
            rates.append((steps // n_envs) * n_envs / (time.perf_counter() - t0))
    finally:
        venv.close()
    return statistics.median(rates)


def time_to_quality(out: Path) -> tuple[float | None, float, dict]:
    meta = json.loads(META.read_text())
    shipped_worst = max(r["peak_pitch_deg"] for r in meta["evaluation"])
    n_heights = len(meta["evaluation"])
    cmd = shlex.split(meta["command"])
    cmd = [sys.executable, "-m", "suspension.training.cli", *cmd[1:]]
    cmd = [c for c in cmd]
    if "--out" in cmd:
        i = cmd.index("--out")
        cmd[i + 1] = str(out)
    else:
        cmd += ["--out", str(out)]
    print("running:", " ".join(cmd), flush=True)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    total = time.perf_counter() - t0
    reached = None
    # Evaluation times count from the start of learning: the demonstrations and cloning before it are added.
    before = float(json.loads((out / "config.json").read_text()).get("demonstrations", {}).get("wall_s", 0.0))
    # Evaluations while the actor is frozen score the cloned demonstrator, not the learner: skipped.
    frozen_until = int(meta["config"]["train"].get("actor_freeze_steps", 0))
    with (out / "evaluations.csv").open() as fh:
        for row in csv.DictReader(fh):
            if int(row["timesteps"]) <= frozen_until:
                continue
            if (
                int(row["n_crossed"]) == n_heights
                and float(row["worst_peak_pitch_deg"]) <= shipped_worst + QUALITY_TOLERANCE_DEG
            ):
                reached = before + float(row["wall_s"])
                break
    return reached, total, {"shipped_worst_peak_deg": shipped_worst}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--skip-train", action="store_true", help="only measure env throughput")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--n-envs", type=int, default=os.cpu_count() or 2)
    args = p.parse_args()

    single, step_only, reset_ms, length = single_env_rate(args.steps, args.repeats)
    vec = vec_env_rate(args.n_envs, args.steps, args.repeats)
    rows = [
        (
            "env steps/s, single process (median)",
            f"{single:,.0f}",
            f">= {TARGET_ENV_STEPS_PER_S:,.0f}",
            single >= TARGET_ENV_STEPS_PER_S,
        ),
        ("env.step calls/s alone, resets excluded (median)", f"{step_only:,.0f}", "-", True),
        ("env.reset, ms (median; the run-up is simulated once, then restored)", f"{reset_ms:.1f}", "-", True),
        ("random-action episode length, steps (median)", f"{length:.0f}", "-", True),
        (f"env steps/s, {args.n_envs} subprocess envs (median)", f"{vec:,.0f}", f"ratio {vec / single:.2f}x", True),
    ]
    if not args.skip_train:
        with tempfile.TemporaryDirectory() as tmp:
            reached, total, extra = time_to_quality(Path(tmp) / "run")
        ok = reached is not None and reached < TARGET_TRAIN_WALL_S
        shown = f"{reached / 60:.1f} min" if reached is not None else "never"
        rows.append(
            (
                "suspension-train --algo sac: wall time to shipped quality",
                shown,
                f"< {TARGET_TRAIN_WALL_S / 60:.0f} min",
                ok,
            )
        )
        rows.append(("  whole training command", f"{total / 60:.1f} min", "", True))
        rows.append(
            (
                "  shipped policy's worst held-out peak pitch",
                f"{extra['shipped_worst_peak_deg']:.2f} deg",
                f"+{QUALITY_TOLERANCE_DEG} deg tolerance",
                True,
            )
        )
    width = max(len(r[0]) for r in rows)
    print(f"{'measurement':<{width}}  {'value':>12}  {'target':<16} status")
    for name, value, target, ok in rows:
        print(f"{name:<{width}}  {value:>12}  {target:<16} {'ok' if ok else 'MISSED'}")
    missed = [r[0] for r in rows if not r[3]]
    if missed:
        print("missed targets: " + "; ".join(missed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
