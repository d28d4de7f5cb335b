"""The world floor as a lower bound, at length: passive, PID and MPC over 40 worlds of every terrain kind.

The slow companion of ``tests/test_world_floor.py`` (which runs five worlds): the field protocol's first
20 worlds (yawed and rounded 32 cm steps with the field's friction, payload, run-up and servo scatter)
and 20 more of the other kinds. For every episode it prints the least ``|pitch| - pitch(X)`` over the
samples with all six wheels down and, where such a sample lies where the floor binds, the peak's margin
over the floor (:func:`~suspension.analysis.floor_check.check_trace`). Exits non-zero when either lies
more than ``--tol`` (the peak) or ``--point-tol`` (a sample) deg below.

On rocks and rough ground the profile under a wheel changes within centimetres across the path, so there a
sample counts only while every wheel stays within ``--lateral-tol`` of its track (the floor's profiles run
along the tracks); the samples left out are counted in the ``off track`` column (a rover that steered round
a rock is not held to the rock's floor). Elsewhere the terrain is the same along each side's width and a
yawed chassis is handled by the check's own slack along the path.

    python benchmarks/world_floor_bound.py [--field 20] [--terrain 40] [--tol 0.05]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from suspension.analysis.floor_check import check_trace
from suspension.analysis.world_floor import world_floor
from suspension.controllers import make
from suspension.evaluation.harness import run_episode
from suspension.task.protocol import load
from suspension.task.scenario import Scenario


def worlds(field: int, terrain: int = 0) -> list[tuple[str, Scenario]]:
    """The field protocol's first ``field`` worlds, five each of asymmetric steps, drops, steps, rough, and the
    terrain protocol's first ``terrain`` worlds (every family in turn)."""
    protocol = load("field")
    out = [(f"field {s}", protocol.world(Scenario(), s)) for s in range(field)]
    families = load("terrain")
    out += [(f"terrain {s} ({families.family(s)})", families.world(Scenario(), s)) for s in range(terrain)]
    out += [
        (f"asymmetric-step {h:.2f}", Scenario(terrain="asymmetric-step", step_height=h))
        for h in (0.1, 0.15, 0.2, 0.25, 0.3)
    ]
    out += [(f"drop {h:.2f}", Scenario(terrain="drop", step_height=h)) for h in (0.2, 0.25, 0.3, 0.32, 0.35)]
    out += [(f"steps seed {s}", Scenario(terrain="steps", step_height=0.25, seed=s)) for s in range(5)]
    out += [
        (f"rough {r:.2f} seed {s}", Scenario(terrain="rough", roughness=r, seed=s))
        for s, r in enumerate((0.02, 0.03, 0.03, 0.04, 0.05))
    ]
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--field", type=int, default=20, help="field-protocol worlds (seeds 0..N-1)")
    p.add_argument("--terrain", type=int, default=0, help="terrain-protocol worlds (seeds 0..N-1)")
    p.add_argument("--tol", type=float, default=0.05, help="allowed depth of the peak below the floor, deg")
    p.add_argument("--point-tol", type=float, default=0.1, help="allowed depth of a grounded sample, deg")
    p.add_argument(
        "--lateral-tol", type=float, default=0.05, help="on rocks and rough ground: a wheel's largest offset, m"
    )
    args = p.parse_args()
    for flag, low, high in (
        ("field", 0, 1000),
        ("terrain", 0, 1000),
        ("tol", 0.0, 90.0),
        ("point_tol", 0.0, 90.0),
        ("lateral_tol", 0.0, math.inf),
    ):
        value = getattr(args, flag)
        if not low <= value <= high:
            print(f"--{flag.replace('_', '-')}={value} is out of range: allowed {low} to {high}", file=sys.stderr)
            return 2
    print(
        "| world | controller | outcome | floor deg | roll floor deg | peak deg | grounded samples | off track "
        "| worst pointwise deg | worst roll deg | peak checked | peak - floor deg |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    worst_point, worst_roll, worst_peak, episodes, failures, off = math.inf, math.inf, math.inf, 0, 0, 0
    t0 = time.perf_counter()
    for name, scen in worlds(args.field, args.terrain):
        floor = world_floor(scen.build_terrain(scen.seed))
        lateral = args.lateral_tol if scen.terrain in ("rocks", "rough") else math.inf
        for ctrl in ("passive", "pid", "mpc"):
            ep = run_episode(make(ctrl), scen, scen.seed)
            c = check_trace(floor, ep.trace, args.tol, lateral)
            episodes += 1
            off += c.off_track_samples > 0
            worst_point = min(worst_point, c.worst_below_deg)
            if c.grounded_at_binding:
                worst_peak = min(worst_peak, c.peak_below_deg)
            worst_roll = min(worst_roll, c.worst_roll_below_deg)
            low = min(c.worst_below_deg, c.worst_roll_below_deg) < -args.point_tol
            bad = low or (c.grounded_at_binding and c.peak_below_deg < -args.tol)
            failures += bad
            print(
                f"| {name} | {ctrl} | {ep.metrics['outcome']} | {floor.pitch_deg:.3f} | {floor.roll_deg:.2f} | "
                f"{ep.metrics['peak_pitch_deg']:.3f} | {c.grounded_samples} | {c.off_track_samples} | "
                f"{c.worst_below_deg:+.3f} | "
                f"{c.worst_roll_below_deg:+.3f} | "
                f"{'yes' if c.grounded_at_binding else 'no'} | {c.peak_below_deg:+.3f} |{' BELOW' if bad else ''}",
                flush=True,
            )
    print(
        f"{episodes} episodes in {time.perf_counter() - t0:.0f} s: worst pointwise {worst_point:+.3f} deg (roll "
        f"{worst_roll:+.3f}), worst checked peak {worst_peak:+.3f} deg, {failures} below by more than the tolerances; "
        f"{off} episodes with samples off their tracks (left out)"
    )
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
