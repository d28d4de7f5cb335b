"""Wall time of a field evaluation: four controllers x 20 worlds, --jobs 2, imports included.

Target: <= 90 s on 2 cores. Prints the command's table, then the timing; exits 1 on a miss.

    python benchmarks/field_eval.py [--repeats 1] [--episodes 20] [--jobs 2]
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time

TARGET_S = 90.0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--jobs", type=int, default=2)
    args = p.parse_args()
    exe = shutil.which("suspension-eval")
    cmd = [exe] if exe else [sys.executable, "-m", "suspension.evaluation.cli"]
    cmd += ["run", "--protocol", "field", "--controller", "passive,pid,mpc,sac"]
    cmd += ["--episodes", str(args.episodes), "--jobs", str(args.jobs), "--no-progress", "--format", "markdown"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    times, out = [], ""
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    ok = med <= TARGET_S or args.episodes != 20 or args.jobs != 2
    print(out)
    print(f"load average before the last run: {os.getloadavg()[0]:.1f} (2 cores)")
    print("| command | episodes | runs | median s | min s | max s | target |")
    print("|---|---|---|---|---|---|---|")
    verdict = ("met" if med <= TARGET_S else "MISSED") if args.episodes == 20 and args.jobs == 2 else "-"
    print(
        f"| run --protocol field, 4 controllers, --jobs {args.jobs} | {4 * args.episodes} | {len(times)} | {med:.1f} | "
        f"{min(times):.1f} | {max(times):.1f} | <= {TARGET_S:.0f} s: {verdict} |"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
