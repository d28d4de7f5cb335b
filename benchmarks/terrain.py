"""Controllers on every terrain family against the springs and the floor: the terrain protocol's test worlds.

Runs ``suspension-eval run --protocol terrain --controller passive,pid,mpc`` on seeds ``0 .. 9 N - 1``
(``--worlds N`` per family; the families take the seeds in turn, all in the test split) and checks, per
family:

* pid and mpc cross at least as often as passive;
* their mean peak pitch and mean peak roll are no worse than passive's: the 95 % interval of the paired
  difference (controller minus passive, over the seeds both crossed; :func:`suspension.evaluation.stats.paired`)
  reaches 0 or below;
* the mpc's mean peak pitch is within 10 % of its worlds' mean floor where that floor is above 2 deg, and its
  mean peak roll within 1 deg of the worlds' mean roll floor;
* the mpc's call: median <= 0.5 ms and p99 <= 5 ms (the worst episode's ``ctrl_time_p99_us``); the pid's
  p99 <= 0.5 ms.

Prints the plant (the run's own header), a table by family with the floors beside every figure, each miss by
name, and exits 1 on any miss.

    python benchmarks/terrain.py [--worlds 20] [--jobs 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
from typing import Any

from suspension.evaluation.stats import paired

CONTROLLERS = ("passive", "pid", "mpc")
FLOOR_SHARE = 0.10
"""The mpc's mean peak pitch may exceed its worlds' mean floor by this share (where the floor is above 2 deg)."""
FLOOR_MIN_DEG = 2.0
ROLL_MARGIN_DEG = 1.0
MPC_MEDIAN_US, MPC_P99_US, PID_P99_US = 500.0, 5000.0, 500.0


def _mean(values: list[float]) -> float:
    v = [x for x in values if math.isfinite(x)]
    return sum(v) / len(v) if v else math.nan


def _f(x: float, fmt: str = ".2f") -> str:
    return "-" if not math.isfinite(x) else format(x, fmt)


def evaluate(doc: dict[str, Any]) -> tuple[list[str], list[str]]:
    """The table's lines and the misses, from a ``run --format json`` document of the terrain protocol."""
    eps: dict[str, dict[str, dict[int, dict[str, Any]]]] = {}
    for name in CONTROLLERS:
        for e in doc["controllers"][name]["episodes"]:
            fam = e["world"]["terrain"]
            eps.setdefault(fam, {}).setdefault(name, {})[e["seed"]] = e["metrics"]
    lines = [
        "| family | controller | crossed | peak pitch deg | floor deg | peak roll deg | roll floor deg "
        "| pitch - passive [95%] | roll - passive [95%] | call median / p99 us |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    misses: list[str] = []
    for fam, per in eps.items():
        base = per["passive"]
        n_pass = sum(bool(m["success"]) for m in base.values())
        for name in CONTROLLERS:
            ms = per[name]
            crossed = [m for m in ms.values() if m["success"]]
            pitch = _mean([float(m["peak_pitch_deg"]) for m in crossed])
            roll = _mean([float(m["peak_roll_deg"]) for m in crossed])
            floor = _mean([float(m.get("floor_deg", math.nan)) for m in ms.values()])
            roll_floor = _mean([float(m.get("roll_floor_deg", math.nan)) for m in ms.values()])
            med = max((float(m.get("ctrl_time_median_us", math.nan)) for m in ms.values()), default=math.nan)
            p99 = max((float(m.get("ctrl_time_p99_us", math.nan)) for m in ms.values()), default=math.nan)
            cells = ["-", "-"]
            if name != "passive":
                for k, metric in enumerate(("peak_pitch_deg", "peak_roll_deg")):
                    d = paired(name, "passive", ms, base, metric).difference
                    cells[k] = f"{_f(d.mean, '+.2f')} [{_f(d.low, '+.2f')}, {_f(d.high, '+.2f')}]"
                    if math.isfinite(d.low) and d.low > 0.0:
                        misses.append(f"{fam}: {name} {metric} worse than passive ({d.mean:+.2f} [{d.low:+.2f}, ..])")
                if len(crossed) < n_pass:
                    misses.append(f"{fam}: {name} crossed {len(crossed)} < passive's {n_pass}")
            if name == "mpc":
                if floor > FLOOR_MIN_DEG and not pitch <= (1.0 + FLOOR_SHARE) * floor:
                    misses.append(f"{fam}: mpc pitch {pitch:.2f} > {1 + FLOOR_SHARE:.2f} x floor {floor:.2f}")
                if not roll <= roll_floor + ROLL_MARGIN_DEG:
                    misses.append(f"{fam}: mpc roll {roll:.2f} > roll floor {roll_floor:.2f} + {ROLL_MARGIN_DEG:g}")
                if not (med <= MPC_MEDIAN_US and p99 <= MPC_P99_US):
                    misses.append(f"{fam}: mpc call median {med:.0f} / p99 {p99:.0f} us")
            if name == "pid" and not p99 <= PID_P99_US:
                misses.append(f"{fam}: pid call p99 {p99:.0f} us")
            lines.append(
                f"| {fam} | {name} | {len(crossed)}/{len(ms)} | {_f(pitch)} | {_f(floor)} | {_f(roll)} | "
                f"{_f(roll_floor)} | {cells[0]} | {cells[1]} | {_f(med, '.0f')} / {_f(p99, '.0f')} |"
            )
    return lines, misses


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worlds", type=int, default=20, help="test worlds per family (default 20)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the run's JSON document here")
    args = p.parse_args()
    if not 1 <= args.worlds <= 100:
        print(f"--worlds={args.worlds} is out of range: allowed 1 to 100", file=sys.stderr)
        return 2
    if not 1 <= args.jobs <= 64:
        print(f"--jobs={args.jobs} is out of range: allowed 1 to 64", file=sys.stderr)
        return 2
    exe = shutil.which("suspension-eval")
    cmd = [exe] if exe else [sys.executable, "-m", "suspension.evaluation.cli"]
    n = 9 * args.worlds
    cmd += ["run", "--protocol", "terrain", "--controller", ",".join(CONTROLLERS), "--episodes", str(n)]
    cmd += ["--jobs", str(args.jobs), "--format", "json", "--no-progress"]
    print("$ " + " ".join(["suspension-eval", *cmd[1 if exe else 3 :]]), flush=True)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, check=True, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    doc = json.loads(done.stdout)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(done.stdout)
    print(f"{n} worlds x {len(CONTROLLERS)} controllers in {time.perf_counter() - t0:.0f} s; plant and protocol:")
    print(json.dumps({"scenario": doc["scenario"], "protocol": doc["protocol"]}, sort_keys=True))
    lines, misses = evaluate(doc)
    print("\n".join(lines))
    if misses:
        print(f"\n{len(misses)} targets missed:\n- " + "\n- ".join(misses))
        return 1
    print("\nevery target met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
