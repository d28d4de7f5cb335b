"""Parallel speed-up of a sweep: the same episodes serially and with ``--jobs N``, side by side.

A 40-episode sweep (passive and pid, step height 0.20..0.32 m in 5 cells, 4 seeds)
runs serially and on N local processes, alternately, ``--repeats`` times; the
table gives the median wall time of each and their ratio, and checks that
every episode's metrics are identical bit for bit. Target: speed-up of at least
1.7 with 2 jobs on this 2-core machine. Exits 1 if missed or if results differ.

    python benchmarks/sweep.py [--jobs 2] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

from suspension.evaluation.parallel import Job, run_jobs
from suspension.evaluation.sweep import Sweep
from suspension.task.scenario import Scenario

TARGET_SPEEDUP = 1.7


def same(a: dict, b: dict) -> bool:
    for k, v in a.items():
        if k.startswith("ctrl_time"):
            continue  # wall-clock timing, not a result
        w = b[k]
        if isinstance(v, float) and math.isnan(v) and isinstance(w, float) and math.isnan(w):
            continue
        if v != w:
            return False
    return True


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    sweep = Sweep.parse("step_height=0.20:0.32:0.03")
    jobs = [
        Job(name, scen, seed)
        for name in ("passive", "pid")
        for scen in sweep.scenarios(Scenario())
        for seed in range(4)
    ]
    serial_t, par_t = [], []
    reference = None
    identical = True
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        a = run_jobs(jobs, jobs_n=1)
        serial_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        b = run_jobs(jobs, jobs_n=args.jobs)
        par_t.append(time.perf_counter() - t0)
        reference = reference or a
        identical &= all(same(x.metrics, y.metrics) for x, y in zip(reference, b, strict=True))
        identical &= all(same(x.metrics, y.metrics) for x, y in zip(reference, a, strict=True))
    s, q = statistics.median(serial_t), statistics.median(par_t)
    ratio = s / q
    ok = ratio >= TARGET_SPEEDUP or args.jobs != 2
    print(f"{len(jobs)} episodes, {args.repeats} repeats, {os.cpu_count()} CPUs\n")
    print("| run | median wall s | min s | max s |")
    print("|---|---|---|---|")
    print(f"| serial | {s:.2f} | {min(serial_t):.2f} | {max(serial_t):.2f} |")
    print(f"| --jobs {args.jobs} | {q:.2f} | {min(par_t):.2f} | {max(par_t):.2f} |")
    print(f"\nspeed-up {ratio:.2f}x (target >= {TARGET_SPEEDUP} with 2 jobs: {'met' if ok else 'MISSED'})")
    print(f"identical metrics across runs and backends: {identical}")
    return 0 if ok and identical else 1


if __name__ == "__main__":
    sys.exit(main())
