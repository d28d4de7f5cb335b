"""Video rendering cost: the side-by-side 1280 x 720 renderer against the one it replaced.

Runs passive and pid once on the paper's 32 cm step, then renders both to MP4
(two rows: view and pitch trace) with the current renderer and with the
previous one (``git show REV:suspension/evaluation/video.py``: 480 x 360 rows,
shadows and 4x multisampling, every frame held in memory), interleaved,
``--reps`` times each. Prints the median seconds, the seconds per frame and
the time a 10 s traversal (250 frames) would take; exits 1 when that misses
:data:`TARGET_10S`.

    python benchmarks/video.py [--reps 2] [--old-rev 3ea8c20]
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import suspension  # noqa: F401  (selects the headless GL backend before mujoco is imported)
from suspension.evaluation import video
from suspension.evaluation.harness import evaluate
from suspension.task.scenario import Scenario

TARGET_10S = 40.0
"""Seconds to render a 10 s traversal (250 frames) of two controllers, on this 2-core software-GL machine."""


def _old_module(rev: str):  # type: ignore[no-untyped-def]
    src = subprocess.run(
        ["git", "show", f"{rev}:suspension/evaluation/video.py"], check=True, capture_output=True, text=True
    ).stdout
    path = Path(tempfile.mkdtemp()) / "old_video.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("old_video", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--old-rev", default="3ea8c20", help="git revision of the previous renderer")
    args = ap.parse_args()
    scen = Scenario()
    results = [evaluate("passive", scen), evaluate("pid", scen)]
    rows = max(len(r.episodes[0].trace["t"]) for r in results)
    frames = len(range(0, rows, max(1, round(scen.physics.control_hz / video.FPS))))
    old = _old_module(args.old_rev)
    out = Path(tempfile.mkdtemp())
    times: dict[str, list[float]] = {"new (1280x720, side by side)": [], f"old ({args.old_rev}, 480x720)": []}
    for _ in range(args.reps):
        for name in times:
            t0 = time.perf_counter()
            if name.startswith("new"):
                video.render_video(out / "new.mp4", results, scen, progress=False)
            else:
                old.render_video(out / "old.mp4", results, scen)
            times[name].append(time.perf_counter() - t0)
    print(f"two controllers, {frames} frames ({frames / video.FPS:.1f} s of video), median of {args.reps}\n")
    print("| renderer | s | ms/frame | s per 10 s traversal |\n|---|---|---|---|")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"| {name} | {med:.1f} | {1e3 * med / frames:.0f} | {med / frames * 250:.1f} |")
    new = statistics.median(times["new (1280x720, side by side)"]) / frames * 250
    ok = new <= TARGET_10S
    print(f"\nnew renderer: {new:.1f} s per 10 s traversal (target <= {TARGET_10S:g} s): {'ok' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
