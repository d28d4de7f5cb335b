"""Faults under the field protocol: do the active controllers cross whenever the springs do?

Runs passive, pid and mpc over the field protocol's test worlds (seeds 0..N-1) under each of six
faults fired 0.3 m before the face and a scan blackout from 1.5 m before it (and without a fault, for
the reference peak), and prints a
markdown table: per fault and controller, crossed/N, the mean peak pitch over the crossings and the
same controller's mean peak pitch without the fault on the worlds that crossed both. Exits 1 when pid
or mpc crosses less often than passive under any fault.

    python benchmarks/faults.py [--worlds 6] [--jobs 2] [--seed 0] [--episodes]

``--seed 1000`` runs training worlds instead (where the fallbacks were chosen); ``--episodes``
adds a line per episode (outcome, peak pitch, what the monitor flagged and when).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time

import numpy as np

from suspension.evaluation.faults_suite import PROTOCOLS, fault_job
from suspension.evaluation.parallel import Job, run_jobs
from suspension.evaluation.report import settings_lines
from suspension.task.faults import parse_fault
from suspension.task.protocol import load as load_protocol
from suspension.task.scenario import Scenario

FAULTS = (
    "servo-stuck:rear_left@-0.3",
    "servo-stuck:front_left@-0.3",
    "servo-limp:rear_left@-0.3",
    "servo-limp:front_left@-0.3",
    "encoder-bias:rear_left@-0.3,bias=12",
    "imu-dropout@-0.3,for=1",
    "scan-dropout@-1.5,for=2",
)
"""The faults the targets name, each 0.3 m before the first face; and a 2 s terrain-scan blackout from 1.5 m
before it (the faults suite's, where the face gate once judged the face on the map's fill and lost a
crossing to the springs)."""
CONTROLLERS = ("passive", "pid", "mpc")
ACTIVE = ("pid", "mpc")


def jobs_for(seeds: list[int], faults: tuple[str, ...]) -> tuple[Scenario, list[Job]]:
    """The field protocol's scenario and a job per (fault or none, controller, world)."""
    proto = PROTOCOLS["field"]
    base = proto.scenario(Scenario())
    assert proto.world is not None
    jobs = []
    for spec in ("none", *faults):
        scen = dataclasses.replace(base, faults=() if spec == "none" else (parse_fault(spec),))
        for c in CONTROLLERS:
            jobs += [Job(c, proto.world(scen, seed), seed) for seed in seeds]
    return base, jobs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worlds", type=int, default=6, help="worlds (episode seeds) per cell (default 6)")
    p.add_argument("--seed", type=int, default=0, help="first world's seed (default 0: test worlds 0..N-1)")
    p.add_argument("--jobs", type=int, default=1, help="parallel workers (default 1)")
    p.add_argument("--fault", action="append", help="run only this fault (repeatable; default: the six)")
    p.add_argument("--episodes", action="store_true", help="print a line per episode too")
    args = p.parse_args(argv)
    faults = tuple(args.fault) if args.fault else FAULTS
    seeds = list(range(args.seed, args.seed + args.worlds))
    base, jobs = jobs_for(seeds, faults)
    t0 = time.perf_counter()
    results = run_jobs(jobs, jobs_n=args.jobs, worker=fault_job)
    wall = time.perf_counter() - t0
    m: dict[tuple[str, str, int], dict] = {}
    for r in results:
        spec = r.job.scenario.faults[0].spec() if r.job.scenario.faults else "none"
        m[(spec, r.job.controller, r.job.seed)] = r.metrics
    specs = {f: parse_fault(f).spec() for f in faults}
    n = len(seeds)

    def crossed(spec: str, c: str) -> list[int]:
        return [s for s in seeds if m[(spec, c, s)]["outcome"] == "crossed"]

    def peak(spec: str, c: str, over: list[int]) -> float:
        return float(np.mean([m[(spec, c, s)]["peak_pitch_deg"] for s in over])) if over else math.nan

    def fmt(x: float) -> str:
        return "-" if not math.isfinite(x) else f"{x:.1f}"

    print(f"Field protocol, worlds {seeds[0]}..{seeds[-1]}, each fault 0.3 m before the first face.")
    print("Per cell: crossed/worlds; mean peak pitch deg over the crossings (the same controller without the")
    print("fault on those worlds in brackets); first detection (mean s after the fault fired).")
    print()
    print("| fault | " + " | ".join(CONTROLLERS) + " |")
    print("|---|" + "---|" * len(CONTROLLERS))
    none_row = []
    for c in CONTROLLERS:
        ok = crossed("none", c)
        none_row.append(f"{len(ok)}/{n}, {fmt(peak('none', c, ok))}")
    print("| none | " + " | ".join(none_row) + " |")
    short = []
    for f in faults:
        spec = specs[f]
        row = []
        got = {c: len(crossed(spec, c)) for c in CONTROLLERS}
        for c in CONTROLLERS:
            ok = crossed(spec, c)
            both = [s for s in ok if m[("none", c, s)]["outcome"] == "crossed"]
            det = []
            for s in seeds:
                e = m[(spec, c, s)]
                fired = e.get("fault_fired_s", "-")
                if math.isfinite(e.get("detected_s", math.nan)) and fired not in ("-", ""):
                    det.append(e["detected_s"] - float(fired))
            text = f"{got[c]}/{n}, {fmt(peak(spec, c, ok))} ({fmt(peak('none', c, both))})"
            if det:
                text += f"; detected {len(det)}/{n} +{np.mean(det):.2f} s"
            row.append(text)
        print(f"| {f} | " + " | ".join(row) + " |")
        short += [
            f"{c} {got[c]}/{n} < passive {got['passive']}/{n} under {f}" for c in ACTIVE if got[c] < got["passive"]
        ]
    print()
    if args.episodes:
        for f in ("none", *faults):
            spec = specs.get(f, "none")
            for c in CONTROLLERS:
                for s in seeds:
                    e = m[(spec, c, s)]
                    print(
                        f"  {f:38s} {c:8s} world {s:5d}: {e['outcome']:9s} peak {e['peak_pitch_deg']:5.1f} deg"
                        f"  fired {e.get('fault_fired_s', '-')}  {e.get('detected', '')}"
                    )
        print()
    for line in settings_lines(dataclasses.replace(base, seed=seeds[0]), n, load_protocol("field")):
        print(line)
    print(f"{len(jobs)} episodes, --jobs {args.jobs}, {wall:.0f} s")
    print()
    if short:
        print("MISSED: " + "; ".join(short))
        return 1
    print("met: pid and mpc cross at least as often as passive under every fault")
    return 0


if __name__ == "__main__":
    sys.exit(main())
