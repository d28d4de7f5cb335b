"""Training benchmark: env throughput (v1 beside v0), several from-scratch seeds to their targets, the shipped SAC.

Prints a table and exits 1 when a named target is missed:

* env steps/s on one core with resets, random actions, median of repeats: v1 (the shipped configuration's
  task: the scaled observation with the lidar's preview, the curriculum and the run-up pool) >= 1,500;
  v0 (``configs/sac_scratch.yaml``'s task: the same field worlds, every run-up simulated) beside it, with
  ``env.step`` alone and the cost of a reset for each, and the ratio;
* every seed of ``suspension-train --algo sac --seeds 0-4 --jobs 2`` (the shipped configuration, from
  scratch; or ``--run DIR``, a finished run), on the field protocol's test worlds 0-19 at 32 cm: success
  >= 95 % and mean peak pitch <= 1.05 x the worlds' floor (15.34 deg); wall time per seed (training and
  test, two seeds at once on the 2 cores) <= 45 min. Reported beside, not targets: the moonshots (at or
  below the PID; 15 min);
* each seed's kept policy on the terrain protocol's test worlds (``--terrain-worlds`` per family): crosses
  at least as often as passive on every family, and its mean peak pitch no worse than passive's (the
  paired 95 % interval, policy minus passive, reaches 0 or below);
* the shipped SAC policy (``sac_step.zip``): a trained checkpoint (its record's ``timesteps`` above 1) that
  meets the seed targets above on the same field test worlds.

``--targets ci`` (what CI checks of the seeds it trains on its clean clone): each seed crosses >= 90 % of
the test worlds with a mean peak pitch below the passive springs' on the same worlds (learning beats no
control); the issue's targets (95 %, the floor, the wall time) are printed, not checked. CI's machine is
not this one: its CPU trains other bits (torch's arithmetic), and a command that met 95 % here by one world
(19/20) must not fail there on one world.

Every world here is a test world: none took part in training (train seeds) or in choosing a checkpoint
(validation seeds); :mod:`suspension.task.splits`.

    python benchmarks/training.py                      # everything (trains 5 seeds: about 2 h)
    python benchmarks/training.py --run runs/sac       # a finished several-seed run
    python benchmarks/training.py --skip-train         # throughput and the shipped policy
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

TARGET_ENV_STEPS_PER_S = 1500.0
CI_SUCCESS = 0.90
"""``--targets ci``: each seed's (and the shipped policy's) share of test worlds crossed."""
TARGET_SEED_WALL_S = 45 * 60.0
MOONSHOT_SEED_WALL_S = 15 * 60.0
ROOT = Path(__file__).resolve().parents[1]
META = ROOT / "suspension" / "controllers" / "policies" / "sac_step.json"
CONFIGS = ROOT / "suspension" / "training" / "configs"
Row = tuple[str, str, str, bool]
REPORTED = " (reported)"
"""A row whose target ends with this is printed with its status but does not count in the exit status
(``--targets ci``: the issue's targets, which CI reports and does not check)."""


def env_kwargs(config: str) -> dict[str, Any]:
    """The task settings of a packaged training configuration."""
    from suspension.settings import to_dict
    from suspension.training.config import load_config

    return to_dict(load_config("sac", CONFIGS / config).env)


def single_env_rate(kwargs: dict[str, Any], steps: int, repeats: int) -> tuple[float, float, float, float]:
    """(steps/s with resets, env.step calls/s alone, reset ms, steps per episode), medians over repeats."""
    from suspension.envs import StepTraversalEnv

    rates, step_only, reset_ms, lengths = [], [], [], []
    for rep in range(repeats):
        env = StepTraversalEnv(**kwargs)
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
        # Resets (rebuild + run-up, or the pool's copy) are part of training's cost: the target counts them.
        wall = time.perf_counter() - t0
        rates.append(steps / wall)
        step_only.append(steps / (wall - resets))
        reset_ms.append(1000.0 * resets / max(n_resets, 1))
        lengths.append(steps / max(n_resets, 1))
    med = statistics.median
    return med(rates), med(step_only), med(reset_ms), med(lengths)


def throughput_rows(steps: int, repeats: int) -> list[Row]:
    v1 = single_env_rate(env_kwargs("sac.yaml"), steps, repeats)
    v0 = single_env_rate(env_kwargs("sac_scratch.yaml"), steps, repeats)
    return [
        (
            "env steps/s with resets, one core, v1 (shipped task, pool)",
            f"{v1[0]:,.0f}",
            f">= {TARGET_ENV_STEPS_PER_S:,.0f}",
            v1[0] >= TARGET_ENV_STEPS_PER_S,
        ),
        (
            "env steps/s with resets, one core, v0 (sac_scratch.yaml)",
            f"{v0[0]:,.0f}",
            f"v1/v0 {v1[0] / v0[0]:.2f}x",
            True,
        ),
        ("env.step calls/s alone, v1 / v0", f"{v1[1]:,.0f} / {v0[1]:,.0f}", "-", True),
        ("env.reset ms, v1 / v0", f"{v1[2]:.1f} / {v0[2]:.1f}", "-", True),
        ("random-action episode, steps, v1 / v0", f"{v1[3]:.0f} / {v0[3]:.0f}", "-", True),
    ]


def run_seeds_command(out: Path, seeds: str, jobs: int) -> None:
    """The several-seed command of the shipped configuration, in a subprocess (as a user runs it)."""
    cmd = [sys.executable, "-m", "suspension.training.cli", "--algo", "sac", "--seeds", seeds, "--jobs", str(jobs)]
    cmd += ["--out", str(out)]
    print("running:", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def seed_rows(summary: dict[str, Any], targets: str = "full") -> list[Row]:
    """The field targets of every seed of a several-seed summary (``summary.json``); ``ci``: CI's own."""
    rows: list[Row] = []
    seeds = summary["seeds"]
    passive = summary["references"]["passive"]["mean_peak_pitch_deg"]
    if targets == "ci":
        ok = [k for k, r in seeds.items() if r["success"] >= CI_SUCCESS and r["mean_peak_pitch_deg"] < passive]
        rows.append(
            (
                f"CI: seeds crossing >= {CI_SUCCESS:.0%} below passive's {passive:.2f} deg ({summary['worlds']})",
                f"{len(ok)}/{len(seeds)}",
                f"{len(seeds)}/{len(seeds)}",
                len(ok) == len(seeds) and bool(seeds),
            )
        )
    meeting = [k for k, r in seeds.items() if r["meets_success"] and r["meets_peak"]]
    pid = summary["references"]["pid"]["mean_peak_pitch_deg"]
    target = next(iter(seeds.values()))["peak_target_deg"] if seeds else math.nan
    rows.append(
        (
            f"seeds meeting success >= 95 % and peak <= {target:.2f} deg ({summary['worlds']})",
            f"{len(meeting)}/{len(seeds)}",
            f"{len(seeds)}/{len(seeds)}" + (REPORTED if targets == "ci" else ""),
            len(meeting) == len(seeds) and bool(seeds),
        )
    )
    for k, r in seeds.items():
        fails = ", ".join(f"{o} {n}" for o, n in r["failures"].items()) or "no failure"
        below = "at or below pid" if r["at_or_below_pid"] else "above pid"
        rows.append(
            (
                f"  seed {k}: crossed, mean peak pitch (pid {pid:.2f}; {below}), {fails}",
                f"{r['crossed']}/{r['worlds']}, {r['mean_peak_pitch_deg']:.2f}",
                "",
                True,
            )
        )
    walls = [r["wall_s"] for r in seeds.values()]
    worst = max(walls, default=math.nan)
    rows.append(
        (
            f"wall time per seed, training + test (max; 2 cores; moonshot {MOONSHOT_SEED_WALL_S / 60:.0f} min)",
            f"{worst / 60:.1f} min",
            f"<= {TARGET_SEED_WALL_S / 60:.0f} min" + (REPORTED if targets == "ci" else ""),
            worst <= TARGET_SEED_WALL_S,
        )
    )
    agg = summary.get("aggregate") or {}
    if agg:
        from suspension.training.seeds import interval_text

        i = agg["iqm_peak_pitch_deg"]
        rows.append(
            (
                "rliable IQM peak pitch over seeds x worlds (crossings)",
                interval_text(i["value"], i["interval"]),
                "",
                True,
            )
        )
    return rows


def terrain_doc(policy: str | None, worlds: int, jobs: int) -> dict[str, Any]:
    """``suspension-eval run --protocol terrain`` of passive and a policy (default: the shipped one), as JSON."""
    exe = shutil.which("suspension-eval")
    cmd = [exe] if exe else [sys.executable, "-m", "suspension.evaluation.cli"]
    cmd += ["run", "--protocol", "terrain", "--controller", "passive,sac", "--episodes", str(9 * worlds)]
    cmd += [*(["--policy", policy] if policy else []), "--jobs", str(jobs), "--format", "json", "--no-progress"]
    print("$ " + " ".join(["suspension-eval", *cmd[1 if exe else 3 :]]), flush=True)
    done = subprocess.run(cmd, check=True, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    return json.loads(done.stdout)  # type: ignore[no-any-return]


def terrain_rows(doc: dict[str, Any], what: str) -> list[Row]:
    """Per family: the policy's crossings against passive's, its peak pitch minus passive's (paired)."""
    from suspension.evaluation.stats import paired

    eps: dict[str, dict[str, dict[int, dict[str, Any]]]] = {}
    for name, block in doc["controllers"].items():
        key = "passive" if name == "passive" else "policy"
        for e in block["episodes"]:
            eps.setdefault(e["world"]["terrain"], {}).setdefault(key, {})[e["seed"]] = e["metrics"]
    rows: list[Row] = []
    for fam, per in eps.items():
        base, mine = per["passive"], per["policy"]
        n_pass = sum(bool(m["success"]) for m in base.values())
        n_mine = sum(bool(m["success"]) for m in mine.values())
        d = paired("policy", "passive", mine, base, "peak_pitch_deg").difference
        ok_pitch = not (math.isfinite(d.low) and d.low > 0.0) and (math.isfinite(d.low) or n_pass == 0)
        rows.append(
            (
                f"  {what}, terrain {fam}: crossed (passive), pitch - passive [95%]",
                f"{n_mine}/{len(mine)} ({n_pass}), {d.mean:+.2f} [{d.low:+.2f}, {d.high:+.2f}]",
                ">= passive, <= 0",
                n_mine >= n_pass and ok_pitch,
            )
        )
    return rows


def shipped_rows(targets: str = "full") -> list[Row]:
    """The shipped SAC: a trained checkpoint that meets the seed targets on the field test worlds."""
    from suspension.controllers import make
    from suspension.training.seeds import TestWorlds, score_controller, seed_record

    meta = json.loads(META.read_text())
    steps = int(meta.get("timesteps", 0))
    worlds = TestWorlds()
    refs = {"passive": score_controller(make("passive"), worlds), "pid": score_controller(make("pid"), worlds)}
    rec = seed_record(score_controller(make("sac"), worlds), refs)
    passive = float(np.mean([r["peak_pitch_deg"] for r in refs["passive"] if r["crossed"]]))
    rows = [("shipped sac: kept checkpoint's training steps", f"{steps:,}", "> 1 (trained)", steps > 1)]
    value = f"{rec['crossed']}/{rec['worlds']}, {rec['mean_peak_pitch_deg']:.2f}"
    if targets == "ci":
        rows.append(
            (
                f"CI: shipped sac on the {worlds.text()}: crossed, mean peak pitch",
                value,
                f">= {CI_SUCCESS:.0%}, < passive {passive:.2f}",
                bool(rec["success"] >= CI_SUCCESS and rec["mean_peak_pitch_deg"] < passive),
            )
        )
    rows.append(
        (
            f"shipped sac on the {worlds.text()}: crossed, mean peak pitch",
            value,
            f">= 95 %, <= {rec['peak_target_deg']:.2f}" + (REPORTED if targets == "ci" else ""),
            bool(rec["meets_success"] and rec["meets_peak"]),
        )
    )
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--skip-train", action="store_true", help="no training: throughput and the shipped policy only")
    p.add_argument("--run", type=Path, help="a finished several-seed run directory (summary.json) instead of training")
    p.add_argument("--seeds", default="0-4", help="seeds to train when no --run is given (default 0-4)")
    p.add_argument("--jobs", type=int, default=2, help="seeds (and evaluation workers) at once (default 2)")
    p.add_argument("--no-shipped", action="store_true", help="skip the shipped policy's checks")
    p.add_argument(
        "--targets",
        choices=("full", "ci"),
        default="full",
        help="the seeds' targets: the issue's (full) or CI's own (ci; see the module docstring) (default full)",
    )
    p.add_argument("--no-throughput", action="store_true", help="skip the env throughput rows")
    p.add_argument("--no-terrain", action="store_true", help="skip the terrain protocol's rows")
    p.add_argument("--terrain-worlds", type=int, default=20, help="terrain test worlds per family (default 20)")
    p.add_argument("--steps", type=int, default=3000, help="throughput: env steps per repeat (default 3000)")
    p.add_argument("--repeats", type=int, default=3, help="throughput: repeats, the median reported (default 3)")
    args = p.parse_args()
    for name, value, lo, hi in (
        ("--jobs", args.jobs, 1, 64),
        ("--terrain-worlds", args.terrain_worlds, 1, 100),
        ("--steps", args.steps, 100, 1_000_000),
        ("--repeats", args.repeats, 1, 100),
    ):
        if not lo <= value <= hi:
            print(f"{name}={value} is out of range: allowed {lo} to {hi}", file=sys.stderr)
            return 2

    rows: list[Row] = []
    if not args.no_throughput:
        rows += throughput_rows(args.steps, args.repeats)
    summary: dict[str, Any] | None = None
    with tempfile.TemporaryDirectory() as tmp:
        if args.run is not None:
            summary = json.loads((args.run / "summary.json").read_text())
        elif not args.skip_train:
            run_seeds_command(Path(tmp) / "run", args.seeds, args.jobs)
            summary = json.loads((Path(tmp) / "run" / "summary.json").read_text())
        if summary is not None:
            rows += seed_rows(summary, args.targets)
            if not args.no_terrain:
                for k, r in summary["seeds"].items():
                    rows += terrain_rows(terrain_doc(r["policy"], args.terrain_worlds, args.jobs), f"seed {k}")
    if not args.no_shipped:
        rows += shipped_rows(args.targets)
        if not args.no_terrain and summary is None:
            rows += terrain_rows(terrain_doc(None, args.terrain_worlds, args.jobs), "shipped sac")
    width = max(len(r[0]) for r in rows)
    print(f"{'measurement':<{width}}  {'value':>22}  {'target':<18} status")
    for name, value, target, ok in rows:
        status = "ok" if ok else ("missed, not checked" if target.endswith(REPORTED) else "MISSED")
        print(f"{name:<{width}}  {value:>22}  {target:<18} {status}")
    missed = [r[0].strip() for r in rows if not r[3] and not r[2].endswith(REPORTED)]
    if missed:
        print(f"{len(missed)} missed targets: " + "; ".join(missed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
