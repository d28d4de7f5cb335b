"""Attitude estimators side by side over the 32 cm step traversal.

Records the clean IMU (200 Hz) and ground truth of one passive traversal and
one open-loop active one (servo links swung asymmetrically, which also rolls
the chassis), then, for every IMU preset and several noise seeds, feeds the
same noisy readings to: our Kalman filter, the accelerometer-only tilt, and
the ``ahrs`` package's Madgwick filter (default IMU gain). Errors are taken
at the control rate (what a controller sees) over the harness's traversal
window (front wheels at the face -> all six on top) and over the whole episode.
The Kalman filter gets each control period's four samples in one call, as in
the closed loop (``--per-sample``: one call per sample, a correction on every
sample, for comparison). Cost is per IMU sample (a call's time over its
samples). Prints medians over seeds; exits 1 when a bmi088 target is missed.

    python benchmarks/estimation.py [--seeds 5] [--out table.json] [--per-sample]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from suspension.controllers import make
from suspension.estimation.base import Array, Estimate, Estimator, ImuSample, update_many
from suspension.estimation.imu import PRESETS, ImuNoise, spec
from suspension.estimation.kalman import AccelTiltEstimator, AttitudeKalmanFilter
from suspension.evaluation.harness import run_episode
from suspension.evaluation.metrics import traversal_window
from suspension.sim.rover import euler_from_xmat
from suspension.task.loop import ClosedLoop, build_loop
from suspension.task.scenario import Scenario

TARGET_PRESET = "bmi088"
TARGET_PITCH_RMS_DEG = 0.3
TARGET_PITCH_PEAK_DEG = 1.5
TARGET_COST_US = 100.0


@dataclass
class Recording:
    """Clean IMU and truth of one episode."""

    name: str
    imu: Array  # (n_steps * per_step + 1, 6): the reset reading, then every sample
    truth: Array  # (n_steps, 2): pitch, roll at the end of each control step
    window: slice  # traversal window in control steps
    per_step: int
    dt: float


class _Recorder(ClosedLoop):
    """A closed loop that keeps every clean IMU sample (use with the ideal preset)."""

    def reset(self, *, seed: int | None = None, speed: float = 0.7):  # type: ignore[no-untyped-def]
        obs = super().reset(seed=seed, speed=speed)
        self.samples = [self.last_imu.copy()]
        return obs

    def step(self, targets):  # type: ignore[no-untyped-def]
        obs = super().step(targets)
        self.samples.append(self.last_imu.copy())
        return obs


class SwingController:
    """Open-loop swing of the four links, left and right in antiphase (excites pitch and roll).

    It holds still for ``start_s`` first: a rover aligns its attitude filter at rest before it moves.
    """

    name = "swing"
    actuation = "servo"

    def __init__(self, amplitude_deg: float = 12.0, hz: float = 0.6, start_s: float = 1.5) -> None:
        self.amplitude = math.radians(amplitude_deg)
        self.hz = hz
        self.start_s = start_s

    def reset(self, *, seed: int | None = None) -> None:
        del seed

    def act(self, obs):  # type: ignore[no-untyped-def]
        s = self.amplitude * math.sin(2 * math.pi * self.hz * max(obs.t - self.start_s, 0.0))
        return np.array([s, -s, -s, s])  # rear_left, rear_right, front_left, front_right


def record(name: str, controller, scenario: Scenario) -> Recording:  # type: ignore[no-untyped-def]
    base = build_loop(scenario, controller.actuation)
    loop = _Recorder(base.sim, imu_noise="ideal", estimator="truth")
    ep = run_episode(controller, scenario, scenario.seed, loop)
    tr = ep.trace
    t_cross = ep.metrics["time_to_cross_s"]
    cross = int(np.argmin(np.abs(tr["t"] - t_cross))) if math.isfinite(t_cross) else None
    faces = loop.sim.faces()
    win = traversal_window(tr, faces[0].x if faces else None, cross)
    imu = np.concatenate(loop.samples, axis=0)
    truth = np.stack([tr["pitch_true"], tr["roll_true"]], axis=1)
    n = len(truth)
    per = scenario.physics.imu_per_control
    return Recording(name, imu[: 1 + n * per], truth, win, per, 1.0 / scenario.physics.imu_hz)


def run_estimator(
    est: Estimator, noisy: Array, dt: float, per: int, per_call: int | None = None
) -> tuple[Array, Array]:
    """Estimates at each control-step end, and the cost per IMU sample in ns of each call.

    Fed as the closed loop feeds it: the reset reading alone, then one call per
    control period of ``per`` samples (:func:`~suspension.estimation.base.update_many`:
    the Kalman filter's correction period; Madgwick row by row). ``per_call``
    samples per call instead (1: the Kalman filter corrects on every sample).
    """
    step = per if per_call is None else per_call
    est.reset(seed=0)
    n = (len(noisy) - 1) // per
    out = np.empty((n, 2))
    times: list[float] = []
    t0 = time.perf_counter_ns()
    update_many(est, noisy[:1], dt)
    times.append(time.perf_counter_ns() - t0)
    for i in range(n):
        for k in range(1 + i * per, 1 + (i + 1) * per, step):
            t0 = time.perf_counter_ns()
            e = update_many(est, noisy[k : k + step], dt)
            times.append((time.perf_counter_ns() - t0) / step)
        out[i] = (e.pitch, e.roll)
    return out, np.array(times)


class MadgwickEstimator:
    """``ahrs.filters.Madgwick`` behind the estimator interface.

    Its quaternion is [w, x, y, z], body-to-world with world z up (it matches the
    accelerometer to R^T [0, 0, 1]), the same rotation as MuJoCo's ``xmat``; gyro
    in rad/s, accelerometer in any unit (normalised).
    """

    name = "madgwick"

    def __init__(self, hz: float) -> None:
        from ahrs.filters import Madgwick

        self.f = Madgwick(frequency=hz)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])

    def reset(self, *, seed: int | None = None) -> None:
        self.q = np.array([1.0, 0.0, 0.0, 0.0])

    def update(self, sample: ImuSample) -> Estimate:
        from ahrs.common.orientation import q2R

        self.q = self.f.updateIMU(self.q, gyr=np.asarray(sample.gyro), acc=np.asarray(sample.accel), dt=sample.dt)
        pitch, roll, _ = euler_from_xmat(q2R(self.q))
        return Estimate(pitch, roll, 0.0, 0.0)


def errors(est: Array, rec: Recording) -> dict[str, float]:
    err = np.degrees(est - rec.truth)
    out: dict[str, float] = {}
    for tag, sl in (("trav", rec.window), ("ep", slice(0, len(err)))):
        e = err[sl]
        for k, ax in ((0, "pitch"), (1, "roll")):
            out[f"{ax}_rms_{tag}"] = float(np.sqrt(np.mean(e[:, k] ** 2)))
            out[f"{ax}_peak_{tag}"] = float(np.max(np.abs(e[:, k])))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=5, help="noise seeds per preset (default 5)")
    p.add_argument("--out", default=None, help="write the table as JSON here")
    p.add_argument(
        "--per-sample",
        action="store_true",
        help="feed the Kalman filter one sample per call (a correction on every sample) instead of a control period",
    )
    args = p.parse_args(argv)
    if not 1 <= args.seeds <= 100:
        print(f"--seeds={args.seeds} is out of range: allowed 1 to 100", file=sys.stderr)
        return 2
    sc = Scenario(imu_noise="ideal")
    t0 = time.time()
    recs = [record("passive", make("passive"), sc), record("swing", SwingController(), sc)]
    print(f"recorded {len(recs)} traversals in {time.time() - t0:.1f} s", file=sys.stderr)
    hz = sc.physics.imu_hz
    estimators: dict[str, Callable[[str], Estimator]] = {
        "kalman": lambda pr: AttitudeKalmanFilter(spec(pr), hz),
        "accel_tilt": lambda pr: AccelTiltEstimator(spec(pr), hz),
        "madgwick": lambda pr: MadgwickEstimator(hz),
    }
    rows: list[dict[str, Any]] = []
    cost: dict[str, list[float]] = {k: [] for k in estimators}
    for rec in recs:
        for preset in PRESETS:
            per_est: dict[str, list[dict[str, float]]] = {k: [] for k in estimators}
            for seed in range(args.seeds):
                noise = ImuNoise(preset, hz)
                noise.reset(seed=seed)
                noisy = noise.corrupt(rec.imu)
                for name, factory in estimators.items():
                    one = 1 if args.per_sample and name == "kalman" else None
                    est, times = run_estimator(factory(preset), noisy, rec.dt, rec.per_step, one)
                    per_est[name].append(errors(est, rec))
                    cost[name].append(float(np.median(times)) / 1e3)
            for name, runs in per_est.items():
                med = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
                worst = {k: float(np.max([r[k] for r in runs])) for k in runs[0]}
                rows.append({"run": rec.name, "preset": preset, "estimator": name, "median": med, "max": worst})
            print(f"  {rec.name}/{preset} done", file=sys.stderr)
    hdr = (
        f"{'run':8s} {'preset':10s} {'estimator':11s} | traversal: {'pitch rms':>9s} {'peak':>6s} {'roll rms':>8s} "
        f"{'peak':>6s} | episode: {'pitch rms':>9s} {'peak':>6s} {'roll rms':>8s} {'peak':>6s}   (deg, median of "
        f"{args.seeds} seeds)"
    )
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        m = r["median"]
        print(
            f"{r['run']:8s} {r['preset']:10s} {r['estimator']:11s} | {'':10s} {m['pitch_rms_trav']:9.3f} "
            f"{m['pitch_peak_trav']:6.2f} {m['roll_rms_trav']:8.3f} {m['roll_peak_trav']:6.2f} | {'':8s} "
            f"{m['pitch_rms_ep']:9.3f} {m['pitch_peak_ep']:6.2f} {m['roll_rms_ep']:8.3f} {m['roll_peak_ep']:6.2f}"
        )
    print()
    for r in rows:
        if r["estimator"] == "kalman" and r["preset"] == TARGET_PRESET:
            w = r["max"]
            print(
                f"kalman/{TARGET_PRESET} worst of {args.seeds} seeds, {r['run']}: traversal pitch RMS "
                f"{w['pitch_rms_trav']:.3f} peak {w['pitch_peak_trav']:.2f}, roll RMS {w['roll_rms_trav']:.3f} "
                f"peak {w['roll_peak_trav']:.2f}; episode pitch peak {w['pitch_peak_ep']:.2f} deg"
            )
    for name, c in cost.items():
        print(f"cost per IMU sample (pitch and roll together), {name:10s}: median {np.median(c):6.1f} us")
    failures = []
    for r in rows:
        if r["preset"] != TARGET_PRESET or r["estimator"] != "kalman":
            continue
        m = r["median"]
        mad = next(
            x for x in rows if x["run"] == r["run"] and x["preset"] == TARGET_PRESET and x["estimator"] == "madgwick"
        )
        if m["pitch_rms_trav"] > TARGET_PITCH_RMS_DEG:
            failures.append(f"{r['run']}: pitch RMS {m['pitch_rms_trav']:.3f} deg > {TARGET_PITCH_RMS_DEG}")
        if m["pitch_peak_trav"] > TARGET_PITCH_PEAK_DEG:
            failures.append(f"{r['run']}: pitch peak {m['pitch_peak_trav']:.3f} deg > {TARGET_PITCH_PEAK_DEG}")
        for k in ("pitch_rms_trav", "pitch_peak_trav"):
            if m[k] >= mad["median"][k]:
                failures.append(f"{r['run']}: {k} {m[k]:.3f} not better than Madgwick's {mad['median'][k]:.3f}")
    kc = float(np.median(cost["kalman"]))
    if kc >= TARGET_COST_US:
        failures.append(f"kalman cost {kc:.1f} us per sample >= {TARGET_COST_US}")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({"rows": rows, "cost_us": {k: float(np.median(v)) for k, v in cost.items()}}, fh, indent=1)
    if failures:
        print("TARGETS MISSED (bmi088): " + "; ".join(failures))
        return 1
    print(
        f"targets met (bmi088: pitch RMS <= {TARGET_PITCH_RMS_DEG} deg, peak <= {TARGET_PITCH_PEAK_DEG} deg over "
        f"the traversal, better than Madgwick; cost < {TARGET_COST_US:.0f} us per sample)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
