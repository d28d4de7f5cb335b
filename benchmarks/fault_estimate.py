"""How long an IMU fault corrupts the attitude estimate: pitch error after a spike and after a dropout.

The passive rover (its links do not react to the estimate, so the motion is
the same with and without the fault) drives onto the 32 cm step with the
suite's IMU faults; the table gives the estimated minus the true pitch at
times after the fault fired, for the default estimator and noise (Kalman
filter, BMI088). A spike's readings are beyond any chassis rate, so the
filter takes them as a gap and does not integrate them; a dropout holds the
estimate for its length (1 s here: the chassis pitches on meanwhile), and
when readings return the filter, told how long the gap was, re-levels on the
accelerometer within a few samples. Before the gap handling the estimate
stayed 5-8 deg wrong for seconds after either fault (which is why the MPC
stalled after both).
Prints the table; exits 0 (a measurement, no target).

    python benchmarks/fault_estimate.py [--seed 1000] [--step-height 0.31] [--no-gaps]

``--no-gaps`` runs the filter without its gap handling (``gap_rate_sigma_deg_s``
0, ``max_rate_deg_s`` 1e5: spikes integrated, nothing grown over a dropout), to
show what the handling is worth. ``--rates`` also prints the fastest gyro reading of
fault-free episodes (passive, pid, mpc on the 32 cm step and the drop, paper and
field worlds of the same training seed): the evidence for ``max_rate_deg_s``.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

import numpy as np

from suspension.controllers import make
from suspension.estimation.imu import spec as imu_spec
from suspension.estimation.kalman import AttitudeKalmanFilter, load_settings
from suspension.evaluation.harness import run_episode
from suspension.task.faults import parse_faults
from suspension.task.loop import build_loop
from suspension.task.scenario import Scenario

FAULTS = ("imu-spike@-0.3,for=0.02,gyro=300", "imu-spike@-2.0,for=0.02,gyro=300", "imu-dropout@-0.3,for=1")
AFTER = (-0.1, 0.05, 0.5, 1.0, 1.1, 1.5, 2.0, 3.0, 5.0)


def main() -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=1000, help="episode seed (default: a training seed)")
    p.add_argument("--step-height", type=float, default=0.31, help="step height, m (default: a training height)")
    p.add_argument("--no-gaps", action="store_true", help="the filter without its gap handling (for comparison)")
    p.add_argument("--rates", action="store_true", help="also the fastest gyro reading of fault-free episodes")
    args = p.parse_args()
    base = Scenario(step_height=args.step_height)
    settings = load_settings()
    if args.no_gaps:
        settings = dataclasses.replace(settings, gap_rate_sigma_deg_s=0.0, max_rate_deg_s=1e5)
    what = "without gap handling" if args.no_gaps else "with gap handling"
    print(
        f"Estimated minus true pitch (deg), passive rover, {base.caption()}, seed {args.seed}, imu {base.imu_noise}, "
        f"Kalman filter {what}"
    )
    print()
    print("| fault | fired s | " + " | ".join(f"{dt:+g} s" for dt in AFTER) + " |")
    print("|---|---|" + "---|" * len(AFTER))
    for spec in FAULTS:
        scenario = dataclasses.replace(base, faults=parse_faults([spec]))
        loop = build_loop(scenario, "passive", args.seed)
        loop.estimator = AttitudeKalmanFilter(imu_spec(scenario.imu_noise), loop.sim.physics.imu_hz, settings)
        ep = run_episode(make("passive"), scenario, args.seed, loop)
        t = ep.trace["t"]
        err = np.degrees(ep.trace["pitch_est"] - ep.trace["pitch_true"])
        fired = float(ep.metrics["fault_fired_s"])
        cells = [f"{float(np.interp(fired + dt, t, err)):+.2f}" for dt in AFTER]
        print(f"| {spec} | {fired:.2f} | " + " | ".join(cells) + " |")
    if args.rates:
        fastest = max(_fastest_gyro(name, terrain, proto, args.seed) for name, terrain, proto in _RATE_RUNS)
        print(
            f"\nfastest gyro reading, fault-free, {len(_RATE_RUNS)} episodes (passive, pid, mpc x step 0.32 m, drop x "
            f"paper, field; seed {args.seed}): {fastest:.0f} deg/s (the filter's limit: "
            f"{settings.max_rate_deg_s:g} deg/s)"
        )
    return 0


_RATE_RUNS = [(n, t, p) for n in ("passive", "pid", "mpc") for t in ("step", "drop") for p in ("paper", "field")]


def _fastest_gyro(name: str, terrain: str, protocol: str, seed: int) -> float:
    """The largest |gyro| reading (any axis, deg/s) the estimator sees in one fault-free episode."""
    from suspension.task import protocol as protocols

    base = Scenario(step_height=0.32) if terrain == "step" else Scenario(terrain=terrain)
    scenario = protocols.load(protocol).world(base, seed)
    ctrl = make(name)
    loop = build_loop(scenario, ctrl.actuation, seed)
    seen = [0.0]
    estimator: Any = loop.estimator  # the Kalman filter (it has update_many)
    many = estimator.update_many

    def spy(samples: np.ndarray, dt: float) -> object:
        seen[0] = max(seen[0], float(np.max(np.abs(samples[:, :3]))))
        return many(samples, dt)

    estimator.update_many = spy
    run_episode(ctrl, scenario, seed, loop)
    return float(np.degrees(seen[0]))


if __name__ == "__main__":
    raise SystemExit(main())
