"""The world floor's cost: one terrain of each kind, the field and terrain protocols' first worlds, once each.

Target: <= 2 s per world on this machine. The machine may be shared, so besides the wall time the script
reports the CPU seconds each world used (single-threaded numpy: what an idle core would take). Exits
non-zero when a world's CPU time misses the target.

    python benchmarks/world_floor.py [--field 10] [--terrain 18]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from suspension.analysis.world_floor import solve
from suspension.sim.kinematics import shipped_fivebar
from suspension.task.protocol import load
from suspension.task.scenario import Scenario

TARGET_S = 2.0


def worlds(field: int, terrain: int = 0) -> list[tuple[str, Scenario]]:
    """The terrains timed: one of each registered kind, the field protocol's first ``field`` worlds, then the
    terrain protocol's first ``terrain`` (its families in turn, each with its drawn parameters)."""
    out = [
        ("step 0.32 (paper)", Scenario()),
        ("asymmetric-step 0.20", Scenario(terrain="asymmetric-step", step_height=0.2)),
        ("drop 0.30", Scenario(terrain="drop", step_height=0.3)),
        ("steps 0.25", Scenario(terrain="steps", step_height=0.25)),
        ("rough 0.03", Scenario(terrain="rough", roughness=0.03)),
    ]
    protocol = load("field")
    for seed in range(field):
        w = protocol.world(Scenario(), seed)
        out.append((f"field seed {seed}: yaw {w.face_yaw_deg:+.1f} deg, edge {w.edge_radius * 1e3:.0f} mm", w))
    families = load("terrain")
    out += [(f"terrain seed {s} ({families.family(s)})", families.world(Scenario(), s)) for s in range(terrain)]
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--field", type=int, default=10, help="field protocol worlds to time")
    p.add_argument("--terrain", type=int, default=18, help="terrain protocol worlds to time (seeds 0..N-1)")
    args = p.parse_args()
    for flag in ("field", "terrain"):
        if not 0 <= getattr(args, flag) <= 1000:
            print(f"--{flag}={getattr(args, flag)} is out of range: allowed 0 to 1000", file=sys.stderr)
            return 2
    shipped_fivebar()  # the model parse is a one-off of the process, not of a world
    print("| world | pitch floor deg | roll floor deg | points | solved | wall s | CPU s |")
    print("|---|---|---|---|---|---|---|")
    worst = 0.0
    for name, scen in worlds(args.field, args.terrain):
        terrain = scen.build_terrain(scen.seed)
        c0, w0 = time.process_time(), time.perf_counter()
        f = solve(terrain)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        worst = max(worst, cpu)
        print(
            f"| {name} | {f.pitch_deg:.3f} | {f.roll_deg:.2f} | {len(f.points)} | {f.solved_points} | "
            f"{wall:.2f} | {cpu:.2f} |",
            flush=True,
        )
    print(f"load average: {os.getloadavg()[0]:.1f} (2 cores); worst CPU {worst:.2f} s, target <= {TARGET_S:g} s")
    return 0 if worst <= TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
