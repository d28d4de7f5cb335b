"""Render recorded traversals with MuJoCo's offscreen renderer.

The harness records the rover's joint positions at every control step; this
module replays them (``mj_forward`` per frame, no physics) through the side
camera that follows the rover, draws the pitch trace under each view, and
stacks one view per controller, so passive and active runs play side by side.
``.gif`` and ``.mp4`` write a video (MP4 through imageio's ffmpeg plugin),
``.png`` a single frame at the moment of the first controller's peak pitch.

Offscreen rendering needs an OpenGL backend: on a headless Linux machine the
package selects EGL or OSMesa (``MUJOCO_GL``) before MuJoCo is imported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from suspension.evaluation.harness import ControllerResult
from suspension.outputs import write_files
from suspension.task.loop import build_loop
from suspension.task.scenario import Scenario

WIDTH, HEIGHT, STRIP = 480, 270, 90
FPS = 25


def _strip(
    t: NDArray[np.float64], pitch_deg: NDArray[np.float64], k: int, label: str, t_end: float
) -> NDArray[np.uint8]:
    """The pitch trace up to sample ``k`` as an RGB strip (PIL draws it)."""
    from PIL import Image, ImageDraw

    img = Image.new("RGB", (WIDTH, STRIP), (250, 250, 250))
    d = ImageDraw.Draw(img)
    lim = 25.0

    def xy(i: int) -> tuple[float, float]:
        return (8 + (WIDTH - 16) * t[i] / t_end, STRIP / 2 - (STRIP / 2 - 6) * pitch_deg[i] / lim)

    for level in (-20.0, 0.0, 20.0):
        y = STRIP / 2 - (STRIP / 2 - 6) * level / lim
        d.line([(8, y), (WIDTH - 8, y)], fill=(200, 200, 200) if level else (150, 150, 150))
    if k > 0:
        d.line([xy(i) for i in range(k + 1)], fill=(200, 60, 30), width=2)
    d.text((10, 4), f"{label}   pitch {pitch_deg[k]:+5.1f} deg   t {t[k]:4.1f} s", fill=(20, 20, 20))
    return np.asarray(img, dtype=np.uint8)


def _frames(
    result: ControllerResult, scenario: Scenario, renderer: mujoco.Renderer, steps: Sequence[int], t_end: float
) -> list[NDArray[np.uint8]]:
    ep = result.episodes[0]
    assert ep.qpos is not None
    actuation = result.actuation
    loop = build_loop(scenario, actuation, ep.seed)
    model, data = loop.sim.model, loop.sim.data
    pitch = np.degrees(ep.trace["pitch_true"])
    out = []
    for k in steps:
        kk = min(k, len(ep.qpos) - 1)
        data.qpos[:] = ep.qpos[kk]
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera="side")
        view = renderer.render()
        out.append(np.concatenate([view, _strip(ep.trace["t"], pitch, kk, result.controller, t_end)], axis=0))
    return out


def render_video(path: Path, results: Sequence[ControllerResult], scenario: Scenario) -> None:
    """Write the first episode of each controller to ``path`` (.gif, .mp4 or .png), stacked vertically."""
    import imageio.v3 as iio

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4", ".png"):
        raise ValueError(f"video path {path}: the file must end in .gif, .mp4 or .png")
    n = max(len(r.episodes[0].trace["t"]) for r in results)
    t_end = max(float(r.episodes[0].trace["t"][-1]) for r in results)
    model = build_loop(scenario, "passive").sim.model
    renderer = mujoco.Renderer(model, HEIGHT, WIDTH)
    try:
        if suffix == ".png":
            first = results[0].episodes[0].trace["pitch_true"]
            steps: Sequence[int] = [int(np.argmax(np.abs(first)))]
        else:
            every = max(1, round(scenario.physics.control_hz / FPS))
            steps = range(0, n, every)
        views = [_frames(r, scenario, renderer, steps, t_end) for r in results]
    finally:
        renderer.close()
    frames = [np.concatenate([v[i] for v in views], axis=0) for i in range(len(steps))]
    if suffix == ".png":
        data = iio.imwrite("<bytes>", frames[0], extension=".png")
    elif suffix == ".gif":
        data = iio.imwrite("<bytes>", np.stack(frames), extension=".gif", duration=1000 / FPS, loop=0)
    else:
        data = iio.imwrite("<bytes>", np.stack(frames), extension=".mp4", fps=FPS, codec="libx264")
    write_files(path.parent, {path.name: data})


def frame_count(duration_s: float) -> int:
    """Frames a traversal of ``duration_s`` seconds renders to."""
    return math.ceil(duration_s * FPS)
