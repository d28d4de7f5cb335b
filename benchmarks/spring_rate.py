"""Passive suspension: the torsion spring rate chosen on training worlds, reported on the test world.

The trade-off behind the default spring rate (PhysicsSettings.spring_rate):
stiff springs make the chain rigid and the middle wheel stalls at the face;
soft ones sag and pitch more. The choice is made on training worlds only (the
seed split of suspension/task/splits.py): the passive rover at every rate on
the tuning's training heights and train seeds (by default the field
protocol's worlds, python -m suspension.training.tuning's FIELD_TRAIN_HEIGHTS
0.32/0.29/0.26 m, seeds 1000-1002), scored by the tuning's cost (mean peak
|pitch| plus half the worst, plus 50 per episode that does not cross). The
rate of lowest cost is the choice; beside it each rate's result on the test
world of the reported passive figures (the paper's 32 cm step, test seed 0),
which chooses nothing.

Measured (the table's rates 5-500): on the field protocol's training worlds
the choice is 100 N m/rad, by crossings: 7 of 9 episodes cross against 6 at
50, 20 and 150 (seeds 1000-1007: 22 of 24 against 18 at 50, 19 at 150); the
mean peak over the crossings is flat from 50 to 150 N m/rad (15.8, 15.5, 15.7
deg). On the paper protocol's (--protocol paper: 0.26/0.29/0.31 m) every rate
up to 300 crosses and the peak is flat from 50 to 150 N m/rad (mean 15.58,
15.53, 15.52 deg; the cost picks 150 by 0.08); on the test world too (17.34,
17.31, 17.30 deg), while softer springs sag (20.4 deg at 5) and stiffer ones
make the chain rigid (28.7 deg at 300; at 500 the middle wheel stalls). The
shipped 50 N m/rad, chosen when this benchmark ran on the test world where 50
to 150 tie, is not what the training worlds choose; it is kept: changing it
changes the plant of every controller and every baseline.

Prints a table, the choice and the shipped default; writes a plot with --plot
PATH. Exits 1 when the shipped default does not cross the test world.

    python benchmarks/spring_rate.py [--rates 5,20,50,100,150,200,300,500] [--protocol field]
        [--seeds 1000-1002] [--plot spring_rate.png]
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from suspension.evaluation.harness import evaluate
from suspension.sim.physics import PhysicsSettings
from suspension.task import protocol as protocols
from suspension.task import splits
from suspension.task.scenario import Scenario
from suspension.training.tuning import FAIL_PENALTY, FIELD_TRAIN_HEIGHTS, TRAIN_HEIGHTS

TEST_HEIGHT = 0.32
"""The test world's step, m: the paper's 32 cm step at test seed 0 (README's passive figures)."""
TEST_SEED = 0
HEADER = "| spring N m/rad | training cost | crossed | mean peak over crossings, deg | test world: peak deg / crossed |"


def train_heights(protocol: str) -> tuple[float, ...]:
    """The tuning's training heights on ``protocol`` (the paper protocol's avoid the evaluation heights)."""
    return TRAIN_HEIGHTS if protocol == "paper" else FIELD_TRAIN_HEIGHTS


def parse_seeds(text: str) -> list[int]:
    """``1000-1002`` or ``1000,1005``: train seeds only (splits.TRAIN)."""
    if "-" in text:
        lo, hi = (int(v) for v in text.split("-", 1))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(v) for v in text.split(",")]
    splits.check(seeds, splits.TRAIN, "--seeds")
    return seeds


def cost(peaks: list[float], crossed: list[bool]) -> float:
    """The tuning's cost of one setting (suspension.training.tuning, step 2 of its procedure)."""
    return float(np.mean(peaks) + 0.5 * np.max(peaks) + FAIL_PENALTY * crossed.count(False))


def train_result(rate: float, protocol: str, heights: tuple[float, ...], seeds: list[int]) -> dict[str, float]:
    """The passive rover at ``rate`` on every training world: cost, crossings, mean peak over the crossings."""
    proto = protocols.load(protocol)
    peaks: list[float] = []
    crossed: list[bool] = []
    for h in heights:
        for seed in seeds:
            scenario = Scenario(step_height=h, spring_rate=rate, seed=seed)
            m = evaluate("passive", scenario, world=proto.world).episodes[0].metrics
            peaks.append(float(m["peak_pitch_deg"]) if math.isfinite(m["peak_pitch_deg"]) else 60.0)
            crossed.append(bool(m["success"]))
    good = [p for p, c in zip(peaks, crossed, strict=True) if c]
    return {
        "cost": cost(peaks, crossed),
        "crossed": float(sum(crossed)),
        "episodes": float(len(crossed)),
        "mean_peak": float(np.mean(good)) if good else math.nan,
    }


def test_result(rate: float) -> dict[str, float]:
    """The passive rover at ``rate`` on the test world: peak pitch and whether it crossed."""
    m = evaluate("passive", Scenario(step_height=TEST_HEIGHT, spring_rate=rate, seed=TEST_SEED)).episodes[0].metrics
    return {"peak": float(m["peak_pitch_deg"]), "crossed": float(bool(m["success"]))}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rates", default="5,20,50,100,150,200,300,500", help="spring rates, N m/rad")
    p.add_argument("--protocol", default="field", help="the training worlds' protocol (default field)")
    p.add_argument("--seeds", default="1000-1002", help="train seeds (default 1000-1002)")
    p.add_argument("--plot", type=Path)
    args = p.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    seeds = parse_seeds(args.seeds)
    heights = train_heights(args.protocol)
    default = PhysicsSettings().spring_rate
    print(
        f"training worlds: protocol {args.protocol}, heights {', '.join(f'{h:g}' for h in heights)} m x "
        f"train seeds {', '.join(map(str, seeds))}; test world: the paper's {TEST_HEIGHT * 100:.0f} cm step, "
        f"seed {TEST_SEED} (reported, chooses nothing)"
    )
    rows = [(k, train_result(k, args.protocol, heights, seeds), test_result(k)) for k in rates]
    best = min(rows, key=lambda row: row[1]["cost"])[0]
    print(HEADER)
    print("|---|---|---|---|---|")
    for k, tr, te in rows:
        mark = ", ".join(w for w, hit in (("chosen", k == best), ("shipped", k == default)) if hit)
        print(
            f"| {k:g}{f' ({mark})' if mark else ''} | {tr['cost']:.2f} | {tr['crossed']:.0f}/{tr['episodes']:.0f} "
            f"| {tr['mean_peak']:.2f} | {te['peak']:.2f} / {'yes' if te['crossed'] else 'NO'} |"
        )
    chosen_test = next(te for k, _, te in rows if k == best)
    print(
        f"chosen on the training worlds: {best:g} N m/rad (test world {chosen_test['peak']:.2f} deg); "
        f"shipped: {default:g} N m/rad"
        + ("" if best == default or default not in rates else " (differs: the shipped value is not changed here)")
    )
    if args.plot:
        from suspension.evaluation.plots import sweep_png

        args.plot.write_bytes(
            sweep_png(
                rates,
                {
                    "training worlds: mean peak over crossings": [tr["mean_peak"] for _, tr, _ in rows],
                    f"test world ({TEST_HEIGHT * 100:.0f} cm, seed {TEST_SEED})": [
                        te["peak"] if te["crossed"] else math.nan for _, _, te in rows
                    ],
                },
                "spring rate (N m/rad)",
                "peak pitch (deg), crossings only",
                "Passive rover: peak pitch against spring rate",
            )
        )
    shipped = [te for k, _, te in rows if k == default]
    if shipped and not shipped[0]["crossed"]:
        print("the shipped spring rate does not cross the test world", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
