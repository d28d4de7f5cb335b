"""Simulation speed: raw physics, the sim layer, the closed loop, the harness, the env, the CLI.

Two tables, single thread, 32 cm step, 0.7 m/s.

1. Absolute rate of :class:`~suspension.sim.rover.RoverSim` (passive springs, and
   the four link servos tracking a slow scripted motion) over 650 control steps:
   at least 2,000 control steps/s (40 x real time) with the five-bar closure
   under 1 mm.

2. Each layer as a fraction of the raw physics, measured interleaved in one run
   (this machine's speed drifts up to 2x within a minute, so only ratios of
   adjacent measurements mean anything). Every round times ``raw`` before and
   after each layer and divides the mean of the two by the layer's time for the
   same number of control steps; the table prints the median over rounds.
   Times are the process's CPU time, so that another process sharing the cores
   does not count against the layer being timed (it all runs on one thread).

   * ``raw``: ``mj_step`` alone (8 substeps per 50 Hz control step) on the
     passive rover with the wheels driven, no controller, no filter, no reads.
   * ``sim``: ``RoverSim.step`` (passive): servo bookkeeping, IMU sampling,
     health checks.
   * ``closed loop``: ``ClosedLoop.step`` (passive) on the default scenario's
     plant and IMU (bmi088 noise, the Kalman filter), observation included.
     Target >= 60 % of raw (moonshot 80 %).
   * ``closed loop, no KF``: the same with the ``accel_tilt`` estimator (one
     tilt per control period): what the loop costs without the filter, the
     bound that any speed-up of the filter can approach.
   * ``closed loop, filterpy no-ops``: the closed loop with filterpy's ``predict``
     and ``update`` returning their inputs (the estimate stays at its prior):
     everything but filterpy's own arithmetic. Its difference to ``closed loop``
     is filterpy's cost in situ, after the physics has evicted it from the caches.
   * ``filterpy calls alone``: filterpy's ``predict`` and ``update`` calls of one
     closed-loop run, replayed back to back on copies of their recorded
     arguments: the filter library's own share (one ``predict`` per control
     period and one ``update`` unless the accelerometer is skipped), which no
     change around it removes. The note under the table turns it into the
     bound it puts on the closed loop.
   * ``harness episode``: ``harness.run_episode`` with the passive controller
     (the trace and every per-step read of the harness).
   * ``env``: ``StepTraversalEnv`` (default settings) with uniform random
     actions (drawn up front) and the resets they lead to, timed resets
     included (after one untimed first reset, which records the run-up that
     later resets restore). Target >= 55 % of raw.
   * ``suspension-eval``: the marginal passive episode of the CLI, in process:
     ``(T(4 episodes) - T(1 episode)) / 3``, against the raw physics of the same
     number of control steps. Target: at most 2 x raw (>= 50 %).

Exits 1 if any target is missed.

    python benchmarks/sim_speed.py [--repeats 5] [--rounds 7]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import statistics
import sys
import time
from collections.abc import Callable, Iterator

import mujoco
import numpy as np

from suspension.controllers import make
from suspension.envs import StepTraversalEnv
from suspension.estimation import kalman
from suspension.evaluation import cli, harness
from suspension.sim.rover import RoverSim
from suspension.sim.scene import WHEEL_RADIUS
from suspension.sim.terrain import StepTerrain
from suspension.task.loop import ClosedLoop, build_loop
from suspension.task.scenario import Scenario

TARGET_STEPS_PER_S = 2000.0
TARGET_CLOSURE_MM = 1.0
STEPS = 650  # 13 s: the approach plus the paper's 430 steps
RATIO_STEPS = 425
"""Control steps per measurement of the ratio table (a passive episode of the default scenario is 426)."""
TARGETS = {"closed loop": 0.60, "env": 0.55, "suspension-eval": 0.50}
"""Smallest allowed fraction of the raw physics rate (0.5: the CLI's episode at most 2 x raw)."""
MOONSHOT = {"closed loop": 0.80}
EVAL_ARGS = ["run", "--controller", "passive", "--format", "json", "--no-floor", "--no-progress"]
"""The CLI's arguments for the marginal-episode measurement (the episode count is appended)."""


def run(actuation: str) -> tuple[float, float, float]:
    sim = RoverSim(StepTerrain(height=0.32), actuation=actuation)
    worst = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(STEPS):
        cmd = (
            None if actuation == "passive" else np.radians([8 * math.sin(0.03 * k), 8 * math.sin(0.03 * k), -5.0, -5.0])
        )
        sim.step(cmd, 0.7)
        worst = max(worst, sim.closure_violation())
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return STEPS / wall, STEPS / cpu, worst * 1e3


@contextlib.contextmanager
def _filterpy_replaced(wrap: Callable[[Callable[..., object]], Callable[..., object]]) -> Iterator[None]:
    """Within the block, the Kalman filter calls ``wrap(fn)`` in place of filterpy's ``predict`` and ``update``."""
    originals = {name: getattr(kalman, name) for name in ("predict", "update")}
    try:
        for name, fn in originals.items():
            setattr(kalman, name, wrap(fn))
        yield
    finally:
        for name, fn in originals.items():
            setattr(kalman, name, fn)


class Layers:
    """Each measured layer, built once; every method returns (seconds, control steps) for one run."""

    def __init__(self) -> None:
        self.scenario = Scenario()
        self.loop = build_loop(self.scenario, "passive")
        plain = RoverSim(self.scenario.build_terrain(), self.scenario.plant(), actuation="passive")
        self.tilt_loop = ClosedLoop(plain, imu_noise=self.scenario.imu_noise, estimator="accel_tilt")
        self.sim = self.loop.sim
        self.passive = make("passive")
        self.env = StepTraversalEnv()
        self.env.reset(seed=0)  # untimed: records the run-up that later resets restore
        # Random actions drawn up front: drawing them (gymnasium's Box.sample costs ~20 us) is the
        # driver's work, not the env's, as a policy's forward pass would be.
        self._actions = np.random.default_rng(0).uniform(-1.0, 1.0, (100_000, 4)).astype(np.float32)
        self._action = 0
        self._env_done = False
        self._episode_steps = len(harness.run_episode(self.passive, self.scenario, 0, self.loop).trace["t"])
        self._filterpy_calls = self._record_filterpy_calls()

    def _record_filterpy_calls(self) -> list[tuple[Callable[..., object], tuple[object, ...]]]:
        """filterpy's predict and update calls of one closed-loop run, with copies of their arguments."""
        calls: list[tuple[Callable[..., object], tuple[object, ...]]] = []

        def recorder(fn: Callable[..., object]) -> Callable[..., object]:
            def wrapped(*args: object) -> object:
                calls.append((fn, tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)))
                return fn(*args)

            return wrapped

        with _filterpy_replaced(recorder):
            self.closed_loop()
        return calls

    def filterpy_alone(self) -> tuple[float, int]:
        """filterpy's own predict/update calls of a closed-loop run, replayed on their recorded arguments."""
        calls = self._filterpy_calls
        t0 = time.process_time()
        for fn, args in calls:
            fn(*args)
        return time.process_time() - t0, RATIO_STEPS

    def closed_loop_without_filterpy(self) -> tuple[float, int]:
        """The closed loop with filterpy's ``predict`` and ``update`` returning their inputs: the loop and the
        filter's own code around filterpy, so that the difference to the closed loop is filterpy's cost in
        situ (cache-cold after the physics, unlike the replay)."""

        def identity(x: object, p: object, *args: object) -> tuple[object, object]:
            return x, p

        with _filterpy_replaced(lambda fn: identity):
            return self.closed_loop()

    def raw(self, steps: int = RATIO_STEPS) -> tuple[float, int]:
        m, d, sim = self.sim.model, self.sim.data, self.sim
        sim.reset()
        d.ctrl[sim._drive] = self.scenario.speed / WHEEL_RADIUS  # what RoverSim.step writes
        n = sim.physics.substeps
        t0 = time.process_time()
        for _ in range(steps):
            mujoco.mj_step(m, d, nstep=n)
        return time.process_time() - t0, steps

    def sim_step(self) -> tuple[float, int]:
        sim = self.sim
        sim.reset()
        t0 = time.process_time()
        for _ in range(RATIO_STEPS):
            sim.step(None, self.scenario.speed)
        return time.process_time() - t0, RATIO_STEPS

    def closed_loop(self, loop: ClosedLoop | None = None) -> tuple[float, int]:
        loop = loop or self.loop
        loop.reset(seed=0, speed=self.scenario.speed)
        t0 = time.process_time()
        for _ in range(RATIO_STEPS):
            loop.step(None)
        return time.process_time() - t0, RATIO_STEPS

    def episode(self) -> tuple[float, int]:
        t0 = time.process_time()
        ep = harness.run_episode(self.passive, self.scenario, 0, self.loop)
        return time.process_time() - t0, len(ep.trace["t"])

    def env_steps(self) -> tuple[float, int]:
        env = self.env
        t0 = time.process_time()
        for _ in range(RATIO_STEPS):
            if self._env_done:
                env.reset()
            _, _, term, trunc, _ = env.step(self._actions[self._action % len(self._actions)])
            self._action += 1
            self._env_done = term or trunc
        return time.process_time() - t0, RATIO_STEPS

    def cli_marginal(self) -> tuple[float, int]:
        times = []
        for episodes in (1, 4):
            out = io.StringIO()
            t0 = time.process_time()
            with contextlib.redirect_stdout(out):
                code = cli.main([*EVAL_ARGS, "--episodes", str(episodes)])
            times.append(time.process_time() - t0)
            if code != 0:
                raise RuntimeError(f"suspension-eval {' '.join(EVAL_ARGS)} exited {code}")
        return (times[1] - times[0]) / 3.0, self._episode_steps


def ratios(rounds: int) -> tuple[dict[str, list[float]], float]:
    """Per round, each layer's rate as a fraction of the raw rate timed just before and after it; and the
    filterpy calls per control step of the replayed run."""
    layers = Layers()
    measured: dict[str, Callable[[], tuple[float, int]]] = {
        "sim": layers.sim_step,
        "closed loop": layers.closed_loop,
        "closed loop, no KF": lambda: layers.closed_loop(layers.tilt_loop),
        "closed loop, filterpy no-ops": layers.closed_loop_without_filterpy,
        "filterpy calls alone": layers.filterpy_alone,
        "harness episode": layers.episode,
        "env": layers.env_steps,
        "suspension-eval": layers.cli_marginal,
    }
    out: dict[str, list[float]] = {"raw": [], **{k: [] for k in measured}}
    for _ in range(rounds):
        before = layers.raw()
        for name, fn in measured.items():
            seconds, steps = fn()
            after = layers.raw()
            raw_per_step = (before[0] / before[1] + after[0] / after[1]) / 2.0
            out[name].append(raw_per_step * steps / seconds)
            out["raw"].append(before[1] / before[0])
            before = after
    return out, len(layers._filterpy_calls) / RATIO_STEPS


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5, help="runs of the absolute-rate table (default 5)")
    p.add_argument("--rounds", type=int, default=7, help="interleaved rounds of the ratio table (default 7)")
    args = p.parse_args()
    for name in ("repeats", "rounds"):
        value = getattr(args, name)
        if not 1 <= value <= 1000:
            print(f"sim_speed.py: error: --{name}={value} is out of range: allowed 1 to 1000", file=sys.stderr)
            return 2
    ok = True
    dt = 0.02
    print("| actuation | control steps/s (wall, median) | steps/s (CPU, median) | real-time factor ", end="")
    print("| closure max mm | target |")
    print("|---|---|---|---|---|---|")
    for actuation in ("passive", "servo"):
        runs = [run(actuation) for _ in range(args.repeats)]
        wall = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        closure = max(r[2] for r in runs)
        hit = wall >= TARGET_STEPS_PER_S and closure < TARGET_CLOSURE_MM
        ok &= hit
        print(
            f"| {actuation} | {wall:,.0f} | {cpu:,.0f} | {wall * dt:.0f}x | {closure:.3f} | "
            f">= {TARGET_STEPS_PER_S:,.0f}/s, < {TARGET_CLOSURE_MM} mm: {'met' if hit else 'MISSED'} |"
        )

    print()
    res, per_step = ratios(args.rounds)
    raw_rate = statistics.median(res.pop("raw"))
    print(f"| layer (interleaved with raw mj_step, {args.rounds} rounds) ", end="")
    print("| fraction of raw (median) | min | max | target |")
    print("|---|---|---|---|---|")
    print(f"| raw mj_step | 100 % ({raw_rate:,.0f} control steps/s, median) | - | - | - |")
    for name, values in res.items():
        med = statistics.median(values)
        target = TARGETS.get(name)
        if target is None:
            verdict = "-"
        else:
            hit = med >= target
            ok &= hit
            verdict = f">= {target:.0%}: {'met' if hit else 'MISSED'}"
            if name in MOONSHOT:
                verdict += f" (moonshot {MOONSHOT[name]:.0%}: {'met' if med >= MOONSHOT[name] else 'not met'})"
        print(f"| {name} | {med:.0%} | {min(values):.0%} | {max(values):.0%} | {verdict} |")
    fp = statistics.median(res["filterpy calls alone"])
    nokf = statistics.median(res["closed loop, no KF"])
    loop = statistics.median(res["closed loop"])
    noop = statistics.median(res["closed loop, filterpy no-ops"])
    in_situ = 1 / loop - 1 / noop
    print(
        f"\nfilterpy's predict and update ({per_step:.1f} calls per control step) cost {1 / fp:.0%} of the raw "
        f"physics time replayed back to back (cache-warm) and {in_situ:.0%} inside the loop (closed loop against "
        f"the same loop with filterpy's calls as no-ops, {noop:.0%}). With that in-situ cost the closed loop cannot "
        f"exceed 1 / (1 + {in_situ:.2f}) = {1 / (1 + in_situ):.0%} of raw even if everything else cost nothing; "
        f"{TARGETS['closed loop']:.0%} needs the rest of the loop (now {1 / noop - 1:.2f} x raw) at "
        f"{1 / TARGETS['closed loop'] - 1 - in_situ:.2f} x raw or less. The loop without the filter "
        f"(closed loop, no KF) costs {1 / nokf - 1:.2f} x raw on top of the physics."
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
