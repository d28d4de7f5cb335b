"""The classical suite against the mechanism's floor, and the MPC's solvers side by side.

Part 1, targets (issue "Controllers that earn their names"; the paper's
protocol: its step, 0.7 m/s, evaluation seeds 0..2): on the 32 cm step, peak
pitch of passive, pid and mpc beside the quasi-static floor; ``pid < passive``,
``mpc < pid`` and ``mpc`` within 1% of the floor; on the held-out heights 27 and
30 cm (never tuned on) ``mpc < pid``; every seed of pid and mpc crosses the 25,
28 and 32 cm steps; the MPC's whole controller call (model, reference, QP build
and solve) median <= 1.0 ms and p99 <= 2.5 ms on the 32 cm step.

Part 2, solvers: the MPC on the 32 cm step with each QP solver (OSQP through
its own API, the others through qpsolvers): peak pitch, solve-time median and
p99 for horizons 25 and 50, controller-call median, fallbacks (failed solves
that reused the plan). Target for the shipped settings (OSQP, the horizon of
``configs/mpc.yaml``): solve median under 1 ms and p99 under 5 ms.

Prints markdown tables; exits 1 when a Part 1 target is missed.

    python benchmarks/mpc.py [--seeds 3] [--solvers osqp clarabel daqp] [--skip-heights]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from suspension.analysis.floor import floor_deg
from suspension.controllers import make
from suspension.controllers.mpc import MPCSettings, make_mpc
from suspension.evaluation.harness import run_episode
from suspension.task.scenario import Scenario

SOLVE_MEDIAN_US = 1000.0
SOLVE_P99_US = 5000.0
CALL_MEDIAN_US = 1000.0
CALL_P99_US = 2500.0
FLOOR_MARGIN = 0.01
HELD_OUT = (0.27, 0.30)


CALL_TIMES: list[float] = []
"""Every MPC controller call on the 32 cm step, s (from the harness's trace)."""


def peaks(name: str, height: float, seeds: list[int]) -> tuple[list[float], list[bool]]:
    out, ok = [], []
    for s in seeds:
        ep = run_episode(make(name), Scenario(step_height=height, seed=s), s)
        m = ep.metrics
        out.append(float(m["peak_pitch_deg"]))
        ok.append(bool(m["success"]))
        if name == "mpc" and height == 0.32:
            CALL_TIMES.extend(float(t) for t in np.asarray(ep.trace["ctrl_time"]) if t > 0.0)
    return out, ok


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3, help="evaluation seeds 0..N-1 (default 3)")
    p.add_argument("--solvers", nargs="+", default=["osqp", "clarabel", "daqp"])
    p.add_argument("--skip-heights", action="store_true", help="only the 32 cm step in part 1")
    args = p.parse_args()
    seeds = list(range(args.seeds))
    failures: list[str] = []

    floor = floor_deg(0.32)
    print("## Peak pitch on the 32 cm step against the floor\n")
    print(f"floor_deg (quasi-static, every wheel on its surface): {floor:.2f}\n")
    print("| controller | peak pitch mean deg | max deg | gap to floor | crossed |")
    print("|---|---|---|---|---|")
    means = {}
    for name in ("passive", "pid", "mpc"):
        pk, ok = peaks(name, 0.32, seeds)
        means[name] = float(np.mean(pk))
        gap = 100.0 * (means[name] - floor) / floor
        print(f"| {name} | {means[name]:.2f} | {max(pk):.2f} | {gap:+.1f}% | {sum(ok)}/{len(ok)} |", flush=True)
        if name != "passive" and not all(ok):
            failures.append(f"{name} failed to cross 0.32 m on some seed")
    if not means["pid"] < means["passive"]:
        failures.append(f"pid {means['pid']:.2f} deg is not below passive {means['passive']:.2f} deg")
    if not means["mpc"] < means["pid"]:
        failures.append(f"mpc {means['mpc']:.2f} deg is not below pid {means['pid']:.2f} deg")
    if not means["mpc"] <= (1.0 + FLOOR_MARGIN) * floor:
        failures.append(
            f"mpc {means['mpc']:.2f} deg is not within {FLOOR_MARGIN:.0%} of the floor {floor:.2f} deg "
            f"(<= {(1.0 + FLOOR_MARGIN) * floor:.2f})"
        )
    ct = np.asarray(CALL_TIMES) * 1e6
    c_med, c_p99 = float(np.median(ct)), float(np.percentile(ct, 99))
    print(
        f"\nMPC controller call on the 32 cm step ({len(ct)} calls, seeds {seeds}): median {c_med:.0f} us, "
        f"p99 {c_p99:.0f} us (targets <= {CALL_MEDIAN_US:.0f} / {CALL_P99_US:.0f} us)"
    )
    if not (c_med <= CALL_MEDIAN_US and c_p99 <= CALL_P99_US):
        failures.append(f"mpc controller call median {c_med:.0f} us / p99 {c_p99:.0f} us over target")

    print("\n## Held-out heights (never tuned on)\n")
    print("| height m | pid mean deg | mpc mean deg | floor deg | mpc < pid |")
    print("|---|---|---|---|---|")
    for h in HELD_OUT:
        pp, pok = peaks("pid", h, seeds)
        mp, mok = peaks("mpc", h, seeds)
        below = float(np.mean(mp)) < float(np.mean(pp))
        print(f"| {h:.2f} | {np.mean(pp):.2f} | {np.mean(mp):.2f} | {floor_deg(h):.2f} | {below} |", flush=True)
        if not below:
            failures.append(f"mpc {np.mean(mp):.2f} deg is not below pid {np.mean(pp):.2f} deg at {h} m")
        if not (all(pok) and all(mok)):
            failures.append(f"pid or mpc failed to cross {h} m on some seed")

    if not args.skip_heights:
        print("\n## Every seed crosses\n")
        print("| controller | height m | crossed | peak pitch mean deg | floor deg |")
        print("|---|---|---|---|---|")
        for h in (0.25, 0.28):
            f = floor_deg(h)
            for name in ("pid", "mpc"):
                pk, ok = peaks(name, h, seeds)
                print(f"| {name} | {h:.2f} | {sum(ok)}/{len(ok)} | {np.mean(pk):.2f} | {f:.2f} |", flush=True)
                if not all(ok):
                    failures.append(f"{name} failed to cross {h} m on some seed")

    print("\n## MPC solvers on the 32 cm step (seed 0)\n")
    shipped = MPCSettings.load().horizon
    print(
        f"solve-time target for the shipped settings (osqp, horizon {shipped}): median < {SOLVE_MEDIAN_US:.0f} us, "
        f"p99 < {SOLVE_P99_US:.0f} us\n"
    )
    print("| horizon | solver | peak pitch deg | crossed | solve median us | solve p99 us | call us | fallbacks |")
    print("|---|---|---|---|---|---|---|---|")
    for horizon in sorted({25, 50, shipped}):
        for solver in args.solvers:
            ctrl = make_mpc(solver=solver, horizon=horizon)
            m = run_episode(ctrl, Scenario(), 0).metrics
            st = np.asarray(ctrl.solve_times) * 1e6
            med, p99 = float(np.median(st)), float(np.percentile(st, 99))
            print(
                f"| {horizon} | {solver} | {m['peak_pitch_deg']:.2f} | {m['success']} | {med:.0f} | "
                f"{p99:.0f} | {m['ctrl_time_median_us']:.0f} | {ctrl.fallbacks} |",
                flush=True,
            )
            if solver == "osqp" and horizon == shipped and not (med < SOLVE_MEDIAN_US and p99 < SOLVE_P99_US):
                failures.append(f"osqp horizon {shipped} solve time median {med:.0f} us / p99 {p99:.0f} us over target")

    print()
    for f in failures:
        print(f"TARGET MISSED: {f}")
    if not failures:
        print("all targets met")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
