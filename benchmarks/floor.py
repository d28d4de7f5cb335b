"""The floor command's speed: a sweep of ten link limits at three step heights on two processes.

Target: under a minute on 2 cores. The machine may be shared, so besides the
wall time the script reports the CPU seconds the sweep used (this process and
its workers) and checks ``CPU / 2``, the wall time two idle cores would take.
Exits non-zero on a missed target.

    python benchmarks/floor.py
"""

from __future__ import annotations

import os
import sys
import time

from suspension.evaluation.cli import main

TARGET_S = 60.0
ARGS = ["floor", "--sweep", "link_limit=37:82:5", "--heights", "0.25,0.32,0.35", "--jobs", "2"]


def _cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def run() -> int:
    """Time the sweep once and print the table."""
    c0, w0 = _cpu(), time.perf_counter()
    with open(os.devnull, "w") as sink:
        saved, sys.stdout = sys.stdout, sink
        try:
            code = main(ARGS)
        finally:
            sys.stdout = saved
    wall, cpu = time.perf_counter() - w0, _cpu() - c0
    print("| sweep | cells | wall s | CPU s | CPU/2 s (two idle cores) | target s |")
    print("|---|---|---|---|---|---|")
    print(f"| link_limit=37:82:5 x 25,32,35 cm | 30 | {wall:.1f} | {cpu:.1f} | {cpu / 2:.1f} | {TARGET_S:.0f} |")
    if code != 0:
        print("the sweep failed")
        return 1
    if cpu / 2 > TARGET_S:
        print(f"missed: {cpu / 2:.1f} s on two cores > {TARGET_S:.0f} s")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(run())
