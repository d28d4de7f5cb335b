"""How long an IMU fault corrupts the attitude estimate: pitch error after a spike and after a dropout.

The passive rover (its links do not react to the estimate, so the motion is
the same with and without the fault) drives onto the 32 cm step with the
suite's IMU faults; the table gives the estimated minus the true pitch at
times after the fault fired, for the default estimator and noise (Kalman
filter, BMI088). It explains why controllers that time their moves on the
estimated pitch fail after an IMU fault near the face even though they
detect it: the estimate stays wrong for seconds after the fault itself ends.
Prints the table; exits 0 (a measurement, no target).

    python benchmarks/fault_estimate.py [--seed 1000] [--step-height 0.31]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from suspension.controllers import make
from suspension.evaluation.harness import run_episode
from suspension.task.faults import parse_faults
from suspension.task.scenario import Scenario

FAULTS = ("imu-spike@-0.3,for=0.02,gyro=300", "imu-spike@-2.0,for=0.02,gyro=300", "imu-dropout@-0.3,for=1")
AFTER = (-0.1, 0.05, 0.5, 1.0, 2.0, 3.0, 5.0)


def main() -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=1000, help="episode seed (default: a training seed)")
    p.add_argument("--step-height", type=float, default=0.31, help="step height, m (default: a training height)")
    args = p.parse_args()
    base = Scenario(step_height=args.step_height)
    print(f"Estimated minus true pitch (deg), passive rover, {base.caption()}, seed {args.seed}, imu {base.imu_noise}")
    print()
    print("| fault | fired s | " + " | ".join(f"{dt:+g} s" for dt in AFTER) + " |")
    print("|---|---|" + "---|" * len(AFTER))
    for spec in FAULTS:
        ep = run_episode(make("passive"), dataclasses.replace(base, faults=parse_faults([spec])), args.seed)
        t = ep.trace["t"]
        err = np.degrees(ep.trace["pitch_est"] - ep.trace["pitch_true"])
        fired = float(ep.metrics["fault_fired_s"])
        cells = [f"{float(np.interp(fired + dt, t, err)):+.2f}" for dt in AFTER]
        print(f"| {spec} | {fired:.2f} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
