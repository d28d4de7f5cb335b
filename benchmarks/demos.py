"""The demonstrators in the learner's own task: what an MPC or PID demonstration is worth, by action repeat.

The MPC-guided route (``configs/routes/sac_mpc_demos.yaml``) fills half of every
gradient batch with a classical controller's episodes run in the training task
itself (:func:`suspension.training.demos.run_demos`: the curriculum's 16 training
worlds at each of its 6 heights, 12-32 cm, the controller's link targets as the
policy's symmetric absolute action). A demonstration is only worth copying if it
is good *in that task*: the task decides every ``action_repeat`` control periods
and holds the action in between, which a 50 Hz controller was not designed for.
This table runs each demonstrator at each action repeat on the same worlds and
prints how many episodes crossed and their mean peak pitch, over every height
and then at the top height alone (each of the 16 worlds once at 32 cm).

Prints the table; exits 0 (a measurement, no target). Training worlds only.

    python benchmarks/demos.py [--controllers mpc pid] [--repeats 1 2] [--episodes 96]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any

import numpy as np

from suspension.training.config import default_config_path, load_config, override
from suspension.training.demos import run_demos

ROUTE = default_config_path("sac").parent / "routes" / "sac_mpc_demos.yaml"
"""The MPC-guided route whose task the demonstrations run in."""


def main() -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controllers", nargs="+", default=["mpc", "pid"], help="demonstrators (default: mpc pid)")
    p.add_argument("--repeats", nargs="+", type=int, default=[1, 2], help="action repeats (default: 1 2)")
    p.add_argument(
        "--episodes", type=int, default=96, help="episodes per row, the route's worlds x heights in turn (default 96)"
    )
    args = p.parse_args()
    if args.episodes < 1:
        p.error(f"--episodes {args.episodes}: must be at least 1")
    if any(r < 1 or r > 50 for r in args.repeats):
        p.error(f"--repeats {args.repeats}: each must be within 1-50")
    base = load_config("sac", ROUTE)
    cur = base.env.curriculum
    print(
        f"Demonstrators in the task of {ROUTE.name}: {args.episodes} episodes each, training worlds "
        f"{cur.first_seed}-{cur.first_seed + cur.worlds - 1} at {cur.levels} heights "
        f"{cur.low:.2f}-{cur.high:.2f} m in turn\n"
    )
    print(
        "| demonstrator | action repeat | heights | crossed | mean peak pitch deg (every episode) | transitions "
        "| wall s |"
    )
    print("|---|---|---|---|---|---|---|")
    # Every height in turn, then the top one alone (each world once at 32 cm: a curriculum of one level).
    top = dataclasses.replace(cur, levels=1)
    for heights, cur_h, n in (("all", cur, args.episodes), (f"{cur.high:.2f} m", top, cur.worlds)):
        for name in args.controllers:
            for rep in args.repeats:
                cfg = override(
                    base,
                    env={"action_repeat": rep, "curriculum": cur_h},
                    train={"demo_controller": name, "demo_episodes": n},
                )
                _row(cfg, name, rep, heights)
    return 0


def _row(cfg: Any, name: str, rep: int, heights: str) -> None:
    """Run one demonstrator at one action repeat and print its row."""
    t0 = time.perf_counter()
    rows, stats = run_demos(cfg)
    wall = time.perf_counter() - t0
    peak = stats["mean_peak_pitch_deg"]
    peak_text = f"{peak:.2f}" if np.isfinite(peak) else "-"
    print(
        f"| {name} | {rep} | {heights} | {int(stats['crossed'])}/{int(stats['episodes'])} | {peak_text} "
        f"| {len(rows)} | {wall:.0f} |",
        flush=True,
    )


if __name__ == "__main__":
    raise SystemExit(main())
