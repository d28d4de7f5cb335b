"""Passive suspension: peak pitch over the step against torsion spring rate.

Shows why the default spring rate (PhysicsSettings.spring_rate) is what it is:
stiff springs make the chain rigid and the middle wheel stalls at the face;
soft ones sag and pitch more. Prints a table (peak pitch, success, time to
cross per step height) and writes a plot with --plot PATH.

    python benchmarks/spring_rate.py [--rates 5,20,50,100,150,200,300] [--plot spring_rate.png]
"""

import argparse
import sys
from pathlib import Path

from suspension.evaluation.harness import evaluate
from suspension.sim.physics import PhysicsSettings
from suspension.task.scenario import Scenario

HEIGHTS = (0.25, 0.28, 0.32)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rates", default="5,20,50,100,150,200,300,500")
    p.add_argument("--plot", type=Path)
    args = p.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    default = PhysicsSettings().spring_rate
    print("| spring N m/rad | " + " | ".join(f"{h * 100:.0f} cm: peak deg / crossed / s" for h in HEIGHTS) + " |")
    print("|---|" + "---|" * len(HEIGHTS))
    series: dict[str, list[float]] = {f"{h * 100:.0f} cm": [] for h in HEIGHTS}
    all_default_cross = True
    for k in rates:
        cells = []
        for h in HEIGHTS:
            m = evaluate("passive", Scenario(step_height=h, spring_rate=k)).episodes[0].metrics
            cells.append(f"{m['peak_pitch_deg']:.1f} / {'yes' if m['success'] else 'NO'} / {m['time_to_cross_s']:.1f}")
            series[f"{h * 100:.0f} cm"].append(m["peak_pitch_deg"] if m["success"] else float("nan"))
            if k == default:
                all_default_cross &= bool(m["success"])
        mark = " (default)" if k == default else ""
        print(f"| {k:g}{mark} | " + " | ".join(cells) + " |")
    if args.plot:
        from suspension.evaluation.plots import sweep_png

        args.plot.write_bytes(
            sweep_png(
                rates,
                series,
                "spring rate (N m/rad)",
                "peak pitch (deg), crossings only",
                "Passive rover: peak pitch against spring rate",
            )
        )
    if default in rates and not all_default_cross:
        print("the default spring rate does not cross every step height", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
