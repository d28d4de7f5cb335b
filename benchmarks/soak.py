"""Soak: many episodes in one process (and on --jobs workers) without growing memory or file descriptors.

Runs ``--episodes`` short episodes (0.5 m approach, ``--time-limit`` s) cycling
through every controller, four terrains (the paper's 32 cm step, the 32 cm
drop, the asymmetric step, rough ground), two perception presets (the paper's
exact map, the lidar) and the faults (none and one of each kind, time
triggered so that every terrain takes them), through the same
:func:`~suspension.evaluation.parallel.run_jobs` as a sweep. After every
episode it samples the resident memory (``VmRSS``) and the open file
descriptors of this process and, with ``--jobs N``, of its live workers
(summed). Target: neither grows by more than 5% from the sample after the
first ``--warmup`` episodes (default 100; imports, the policy, compiled models
and caches fill up by then) to the end; the peak after the warm-up is printed
too. Exits 1 if missed, 2 on bad arguments.

    python benchmarks/soak.py                       # 1,000 episodes in this process
    python benchmarks/soak.py --jobs 2              # the same on two worker processes
    python benchmarks/soak.py --episodes 200 --warmup 50
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import os
import sys
import time
from pathlib import Path

from suspension.controllers import available
from suspension.evaluation.parallel import Job, JobResult, run_jobs
from suspension.task.faults import parse_faults
from suspension.task.scenario import Scenario

TARGET_GROWTH = 0.05
TERRAINS = (
    {"terrain": "step", "step_height": 0.32},
    {"terrain": "drop", "step_height": 0.32},
    {"terrain": "asymmetric-step", "step_height": 0.2},
    {"terrain": "rough", "roughness": 0.03},
)
PERCEPTIONS = ("ideal", "lidar")
FAULTS = (
    "",
    "servo-limp:rear_left@t=0.3",
    "servo-stuck:front_right@t=0.3",
    "encoder-bias:rear_right@t=0.3,bias=12",
    "imu-dropout@t=0.3,for=0.5",
    "imu-spike@t=0.3,gyro=300",
    "scan-dropout@t=0.3,for=0.5",
)


def rss_kb(pid: int) -> int:
    """Resident set size of process ``pid``, kB (0 if it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def fds(pid: int) -> int:
    """Open file descriptors of process ``pid`` (0 if it is gone)."""
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return 0


def jobs(n: int, time_limit: float) -> list[Job]:
    """``n`` jobs cycling controllers fastest, then terrains, perceptions and faults."""
    ctrls = available()
    out = []
    for i in range(n):
        c = ctrls[i % len(ctrls)]
        k = i // len(ctrls)
        terrain = TERRAINS[k % len(TERRAINS)]
        perception = PERCEPTIONS[(k // len(TERRAINS)) % len(PERCEPTIONS)]
        fault = FAULTS[(k // (len(TERRAINS) * len(PERCEPTIONS))) % len(FAULTS)]
        base = Scenario(approach=0.5, time_limit=time_limit, perception=perception, **terrain)  # type: ignore[arg-type]
        scen = dataclasses.replace(base, faults=parse_faults([fault]) if fault else ())
        out.append(Job(c, scen, i))
    return out


def main() -> int:
    """Run the soak and print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=1000, help="episodes to run")
    p.add_argument("--warmup", type=int, default=100, help="episodes before the reference sample")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (1: this process)")
    p.add_argument("--time-limit", type=float, default=2.0, help="episode time limit, s")
    args = p.parse_args()
    if not 1 <= args.warmup < args.episodes <= 100_000 or not 1 <= args.jobs <= 64 or not 0.2 <= args.time_limit:
        need = "1 <= --warmup < --episodes <= 100000, 1 <= --jobs <= 64, --time-limit >= 0.2"
        print(f"soak: need {need}", file=sys.stderr)
        return 2
    plan = jobs(args.episodes, args.time_limit)
    samples: list[tuple[int, int]] = []
    outcomes: dict[str, int] = {}
    me = os.getpid()

    def sample(r: JobResult) -> None:
        pids = [me, *(c.pid for c in multiprocessing.active_children() if c.pid is not None)]
        samples.append((sum(rss_kb(q) for q in pids), sum(fds(q) for q in pids)))
        outcomes[str(r.metrics["outcome"])] = outcomes.get(str(r.metrics["outcome"]), 0) + 1
        if len(samples) % 100 == 0:
            print(f"  {len(samples)} episodes: rss {samples[-1][0] / 1024:.1f} MB, fds {samples[-1][1]}", flush=True)

    t0 = time.perf_counter()
    run_jobs(plan, jobs_n=args.jobs, on_result=sample)
    wall = time.perf_counter() - t0
    ref = samples[args.warmup - 1]
    end = samples[-1]
    peak = (max(s[0] for s in samples[args.warmup :]), max(s[1] for s in samples[args.warmup :]))
    ok = True
    print()
    where = "this process" if args.jobs == 1 else f"{args.jobs} workers (summed with this process)"
    print(f"soak: {len(samples)} episodes on {where} in {wall:.0f} s; outcomes {outcomes}")
    print()
    print(f"| quantity | after {args.warmup} episodes | end | growth | peak after warm-up | target |")
    print("|---|---|---|---|---|---|")
    for name, i, unit, scale in (("resident memory", 0, "MB", 1 / 1024), ("open file descriptors", 1, "", 1.0)):
        growth = (end[i] - ref[i]) / ref[i]
        met = growth <= TARGET_GROWTH
        ok &= met
        print(
            f"| {name} | {ref[i] * scale:.1f} {unit} | {end[i] * scale:.1f} {unit} | {growth * 100:+.1f}% | "
            f"{peak[i] * scale:.1f} {unit} | <= +{TARGET_GROWTH * 100:.0f}%: {'met' if met else 'MISSED'} |"
        )
    print()
    print("all targets met" if ok else "target missed")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
