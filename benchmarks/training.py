"""Training benchmark: env throughput, several seeds to their targets, and the shipped SAC policy.

Prints a table and exits non-zero when a named target is missed:

* env steps/s, single process (random actions, resets included, median of repeats): >= 1,500
  (the shipped policy's task settings, read from ``sac_step.json``: field worlds, the residual on
  the PID; ``env.step`` alone and the cost of a reset are printed too); vectorised: reported;
* every seed of ``suspension-train --algo sac --seeds 0-4 --jobs 2`` (the shipped configuration;
  or ``--run DIR``, a finished run), on the field protocol's 20 test worlds at 32 cm: success
  >= 95 % and mean peak pitch at least 2 deg below passive's on the same worlds; wall time per
  seed (training and test) <= 15 min;
* the shipped SAC policy: peak pitch minus pid's on the same test worlds, the paired 95 %
  interval reaching 0 or below; at least passive's crossings on the paper's 20 and 25 cm steps
  and on the drop (seeds 0-2); peak roll on the paper's square 32 cm step <= 1 deg.

Every world here is a test world (seeds 0..19, or 0..2): none took part in training (train
seeds) or in choosing a checkpoint (validation seeds); :mod:`suspension.task.splits`.

    python benchmarks/training.py                      # everything (trains 5 seeds: about 30 min)
    python benchmarks/training.py --run runs/sac       # a finished several-seed run
    python benchmarks/training.py --skip-train         # throughput and the shipped policy
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

TARGET_ENV_STEPS_PER_S = 1500.0
TARGET_SEED_WALL_S = 15 * 60.0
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
        actions = rng.uniform(-1, 1, (steps, *env.action_space.shape)).astype(np.float32)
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
    shape = venv.action_space.shape
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    rates = []
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(steps // n_envs):
                venv.step(rng.uniform(-1, 1, (n_envs, *shape)).astype(np.float32))
            rates.append((steps // n_envs) * n_envs / (time.perf_counter() - t0))
    finally:
        venv.close()
    return statistics.median(rates)


def run_seeds_command(out: Path, seeds: str, jobs: int) -> None:
    """The several-seed command of the shipped configuration, in a subprocess (as a user runs it)."""
    cmd = [sys.executable, "-m", "suspension.training.cli", "--algo", "sac", "--seeds", seeds, "--jobs", str(jobs)]
    cmd += ["--out", str(out)]
    print("running:", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def seed_rows(summary: dict) -> list[tuple[str, str, str, bool]]:
    """Targets 1 and 4 of every seed of a several-seed summary (``summary.json``)."""
    rows = []
    seeds = summary["seeds"]
    meeting = [k for k, r in seeds.items() if r["meets_success"] and r["meets_margin"]]
    passive = summary["references"]["passive"]["mean_peak_pitch_deg"]
    rows.append(
        (
            f"seeds meeting success >= 95 % and <= passive - 2 deg ({summary['worlds']})",
            f"{len(meeting)}/{len(seeds)}",
            f"{len(seeds)}/{len(seeds)}",
            len(meeting) == len(seeds),
        )
    )
    for k, r in seeds.items():
        fails = ", ".join(f"{o} {n}" for o, n in r["failures"].items()) or "no failure"
        rows.append(
            (
                f"  seed {k}: crossed, mean peak pitch (passive {passive:.2f}), {fails}",
                f"{r['crossed']}/{r['worlds']}, {r['mean_peak_pitch_deg']:.2f}",
                "",
                True,
            )
        )
    walls = [r["wall_s"] for r in seeds.values()]
    worst = max(walls)
    rows.append(
        (
            "wall time per seed, training + test (max; 2 cores)",
            f"{worst / 60:.1f} min",
            f"<= {TARGET_SEED_WALL_S / 60:.0f} min",
            worst <= TARGET_SEED_WALL_S,
        )
    )
    agg = summary.get("aggregate") or {}
    if agg:
        i = agg["iqm_peak_pitch_deg"]
        rows.append(
            (
                "rliable IQM peak pitch over seeds x worlds (crossings)",
                f"{i['value']:.2f} [{i['interval'][0]:.2f}, {i['interval'][1]:.2f}]",
                "",
                True,
            )
        )
    return rows


def shipped_rows() -> list[tuple[str, str, str, bool]]:
    """Target 2: the shipped SAC against pid and passive (test seeds only)."""
    from suspension.controllers import make
    from suspension.evaluation.harness import run_episode
    from suspension.evaluation.stats import paired
    from suspension.task.scenario import Scenario
    from suspension.training.seeds import TestWorlds, by_seed, score_controller

    worlds = TestWorlds()
    sac, pid = score_controller(make("sac"), worlds), score_controller(make("pid"), worlds)
    d = paired("sac", "pid", by_seed(sac), by_seed(pid), "peak_pitch_deg").difference
    k = sum(r["crossed"] for r in sac)
    rows = [
        (
            f"shipped sac - pid, peak pitch, {worlds.text()} (sac crossed {k}/{len(sac)})",
            f"{d.mean:+.3f} [{d.low:+.3f}, {d.high:+.3f}]",
            "interval low <= 0",
            math.isfinite(d.low) and d.low <= 0.0,
        )
    ]
    cases = [("step 20 cm", Scenario(step_height=0.20)), ("step 25 cm", Scenario(step_height=0.25))]
    cases.append(("drop", Scenario(terrain="drop")))
    for name, scen in cases:
        n = {
            c: sum(bool(run_episode(make(c), scen, s).metrics["crossed"]) for s in range(3)) for c in ("sac", "passive")
        }
        rows.append(
            (
                f"shipped sac crossings on the paper {name}, seeds 0-2 (passive {n['passive']}/3)",
                f"{n['sac']}/3",
                f">= {n['passive']}/3",
                n["sac"] >= n["passive"],
            )
        )
    roll = max(
        float(run_episode(make("sac"), Scenario(step_height=0.32), s).metrics["peak_roll_deg"]) for s in range(3)
    )
    rows.append(
        ("shipped sac peak roll, paper 32 cm square step, seeds 0-2 (max)", f"{roll:.3f} deg", "<= 1 deg", roll <= 1.0)
    )
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--skip-train", action="store_true", help="no training: throughput and the shipped policy only")
    p.add_argument("--run", type=Path, help="a finished several-seed run directory (summary.json) instead of training")
    p.add_argument("--seeds", default="0-4", help="seeds to train when no --run is given (default 0-4)")
    p.add_argument("--jobs", type=int, default=2, help="seeds at once (default 2)")
    p.add_argument("--no-shipped", action="store_true", help="skip the shipped policy's checks")
    p.add_argument("--no-throughput", action="store_true", help="skip the env throughput rows")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--n-envs", type=int, default=os.cpu_count() or 2)
    args = p.parse_args()

    rows: list[tuple[str, str, str, bool]] = []
    if not args.no_throughput:
        single, step_only, reset_ms, length = single_env_rate(args.steps, args.repeats)
        vec = vec_env_rate(args.n_envs, args.steps, args.repeats)
        rows += [
            (
                "env steps/s, single process (median)",
                f"{single:,.0f}",
                f">= {TARGET_ENV_STEPS_PER_S:,.0f}",
                single >= TARGET_ENV_STEPS_PER_S,
            ),
            ("env.step calls/s alone, resets excluded (median)", f"{step_only:,.0f}", "-", True),
            ("env.reset, ms (median; rebuild, world and run-up)", f"{reset_ms:.1f}", "-", True),
            ("random-action episode length, steps (median)", f"{length:.0f}", "-", True),
            (f"env steps/s, {args.n_envs} subprocess envs (median)", f"{vec:,.0f}", f"ratio {vec / single:.2f}x", True),
        ]
    if args.run is not None:
        rows += seed_rows(json.loads((args.run / "summary.json").read_text()))
    elif not args.skip_train:
        with tempfile.TemporaryDirectory() as tmp:
            run_seeds_command(Path(tmp) / "run", args.seeds, args.jobs)
            rows += seed_rows(json.loads((Path(tmp) / "run" / "summary.json").read_text()))
    if not args.no_shipped:
        rows += shipped_rows()
    width = max(len(r[0]) for r in rows)
    print(f"{'measurement':<{width}}  {'value':>16}  {'target':<18} status")
    for name, value, target, ok in rows:
        print(f"{name:<{width}}  {value:>16}  {target:<18} {'ok' if ok else 'MISSED'}")
    missed = [r[0].strip() for r in rows if not r[3]]
    if missed:
        print("missed targets: " + "; ".join(missed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
