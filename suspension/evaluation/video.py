"""Render recorded traversals with MuJoCo's offscreen renderer.

The harness records the rover's joint positions at every control step; this
module replays them (``mj_forward`` per frame, no physics) through the side
camera that follows the rover. Each controller gets a row: its view on the
left and, beside it, its chassis pitch trace (deg, with the paper's 20 deg
limit and the time of the frame marked), drawn up to the current time. Rows
share the time and pitch scales, so passive and active runs compare frame by
frame. ``.gif`` and ``.mp4`` write a video (frames are streamed to the encoder,
never all held in memory), ``.png`` a single frame at the moment of the first
controller's peak pitch.

Layout: with ``n`` controllers a row is ``h = max(360, ceil(720 / n))`` pixels
high (even), its view ``16/9 h`` wide and its trace panel 640 wide, so two
controllers give 1280 x 720 and one 1920 x 720.

Cost: the trace panels are drawn by matplotlib twice per controller (axes
alone, axes with the whole trace); a frame reveals the second up to the
current time's pixel column and adds a cursor, so a frame costs one MuJoCo
render and a few array copies. Shadows and multisampling are off: in software
OpenGL they cost about 5x the rest of the render.

Offscreen rendering needs an OpenGL backend: on a headless Linux machine the
package selects EGL or OSMesa (``MUJOCO_GL``) before MuJoCo is imported.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from suspension.evaluation.harness import ControllerResult, Episode
from suspension.evaluation.metrics import PITCH_LIMIT_DEG
from suspension.outputs import atomic_write
from suspension.task.loop import build_loop
from suspension.task.scenario import Scenario

FPS = 25
MIN_ROW_HEIGHT = 360
"""Smallest row height, px."""
MIN_HEIGHT = 720
"""Smallest frame height, px (one controller gets a 720 px row)."""
TRACE_WIDTH = 640
"""Width of the pitch-trace panel beside each view, px."""
CURSOR = (40, 40, 40)
"""Colour of the time cursor (red is kept for failure)."""

Image = NDArray[np.uint8]


def layout(n: int) -> tuple[int, int, int]:
    """Row height, view width and trace-panel width (px) for ``n`` controllers."""
    h = max(MIN_ROW_HEIGHT, math.ceil(MIN_HEIGHT / max(1, n)))
    h += h % 2
    w = round(h * 16 / 9)
    return h, w + w % 2, TRACE_WIDTH


@dataclass
class _Panel:
    """One controller's pitch-trace panel: the two pre-drawn layers and the data-to-pixel map."""

    bg: Image
    """The axes without the trace."""
    full: Image
    """The axes with the whole trace."""
    col: NDArray[np.int64]
    """Pixel column of each trace sample."""
    row: NDArray[np.int64]
    """Pixel row of each trace sample."""
    top: int
    """Top pixel row of the axes."""
    bottom: int
    """Bottom pixel row of the axes."""

    def at(self, k: int) -> Image:
        """The panel with the trace revealed up to sample ``k`` and a cursor there."""
        out = self.bg.copy()
        c = int(self.col[k])
        out[:, : c + 1] = self.full[:, : c + 1]
        out[self.top : self.bottom, max(c - 1, 0) : c + 1] = CURSOR
        r = int(self.row[k])
        out[max(r - 4, 0) : r + 5, max(c - 4, 0) : c + 5] = CURSOR
        return out


def _outcome(ep: Episode) -> str:
    from suspension.evaluation.plots import outcome

    return outcome(ep.metrics)


def _panel(
    ep: Episode,
    controller: str,
    scenario: Scenario,
    size: tuple[int, int],
    t_end: float,
    lim: float,
    floor_deg: float | None,
) -> _Panel:
    """Draw one controller's trace panel with matplotlib (Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from suspension.evaluation.plots import face_index

    w, h = size
    dpi = 100
    fig, ax = plt.subplots(figsize=(w / dpi, h / dpi), dpi=dpi)
    t = ep.trace["t"]
    pitch = np.degrees(ep.trace["pitch_true"])
    for sign in (1, -1):
        ax.axhline(sign * PITCH_LIMIT_DEG, color="0.2", lw=1.0, ls=":")
    ax.text(0.01 * t_end, PITCH_LIMIT_DEG + 0.6, f"paper's limit +/-{PITCH_LIMIT_DEG:g} deg", fontsize=8, color="0.2")
    if floor_deg is not None:
        for sign in (1, -1):
            ax.axhline(sign * floor_deg, color="purple", lw=1.0, ls=(0, (6, 3)))
        label = f"quasi-static floor {floor_deg:.1f} deg"
        ax.text(0.99 * t_end, floor_deg - 1.2, label, fontsize=8, color="purple", ha="right", va="top")
    ax.axhline(0.0, color="black", lw=0.5)
    k_face = face_index(ep, scenario)
    if k_face is not None:
        ax.axvline(t[k_face], color="0.45", lw=0.8, ls="-.")
        ax.text(t[k_face], -lim * 0.95, " face", fontsize=8, color="0.35")
    ax.set_xlim(0.0, t_end * 1.02)  # room for a failure marker at the very end
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("time since the start (s)", fontsize=9)
    ax.set_ylabel("chassis pitch (deg, nose up +)", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.grid(alpha=0.3)
    peak = float(ep.metrics["peak_pitch_deg"])
    ax.set_title(f"{controller}, seed {ep.seed}: {_outcome(ep)}, peak |pitch| {peak:.1f} deg", fontsize=10)
    fig.tight_layout(pad=0.4)

    def grab() -> Image:
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]

    bg = grab()
    ax.plot(t, pitch, color="tab:blue", lw=1.6)
    if _outcome(ep) != "crossed":
        ax.plot([t[-1]], [pitch[-1]], ls="none", marker="x", ms=10, mew=2.5, color="red")
        at = (t[-1], pitch[-1])
        ax.annotate(_outcome(ep), at, xytext=(-4, 8), textcoords="offset points", ha="right", color="red", fontsize=9)
    full = grab()
    xy = ax.transData.transform(np.column_stack([t, pitch]))
    box = ax.get_window_extent()
    plt.close(fig)
    rows, cols = bg.shape[:2]
    col = np.clip(np.round(xy[:, 0]).astype(np.int64), 0, cols - 1)
    row = np.clip(np.round(rows - xy[:, 1]).astype(np.int64), 0, rows - 1)
    return _Panel(bg, full, col, row, int(rows - box.y1), int(rows - box.y0))


@functools.lru_cache(maxsize=4)
def _font(size: int) -> Any:
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def _label(view: Image, text: str) -> Image:
    """Write ``text`` in the view's top-left corner on a dark box (PIL)."""
    from PIL import Image as PILImage
    from PIL import ImageDraw

    img = PILImage.fromarray(view)
    d = ImageDraw.Draw(img)
    font = _font(max(14, view.shape[0] // 22))
    x0, y0, x1, y1 = d.textbbox((10, 8), text, font=font)
    d.rectangle((x0 - 6, y0 - 4, x1 + 6, y1 + 4), fill=(20, 20, 20))
    d.text((10, 8), text, fill=(245, 245, 245), font=font)
    return np.asarray(img, dtype=np.uint8)


@contextmanager
def _atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path``, renamed onto it only when the block succeeds."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a video is as readable as any other file
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def render_video(
    path: Path,
    results: Sequence[ControllerResult],
    scenario: Scenario,
    *,
    progress: bool = True,
    floor_deg: float | None = None,
) -> None:
    """Write the first episode of each controller to ``path`` (.gif, .mp4 or .png), a row each.

    Args:
        path: Output file; its suffix picks the format. Written atomically.
        results: One result per controller (its first episode is shown).
        scenario: The scenario they ran.
        progress: Show a tqdm progress bar on stderr while frames render.
        floor_deg: The quasi-static floor, deg, drawn in the trace panels when given.
    """
    from tqdm import tqdm

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4", ".png"):
        raise ValueError(f"video path {path}: the file must end in .gif, .mp4 or .png")
    if not results or any(not r.episodes or r.episodes[0].qpos is None for r in results):
        raise ValueError("render_video needs at least one controller, each with a recorded episode")
    eps = [r.episodes[0] for r in results]
    h, w_view, w_trace = layout(len(results))
    t_end = max(float(e.trace["t"][-1]) for e in eps)
    peak = max(float(np.max(np.abs(e.trace["pitch_true"]))) for e in eps)
    lim = max(PITCH_LIMIT_DEG + 5.0, math.ceil(math.degrees(peak) * 1.1 / 5.0) * 5.0)
    panels = [
        _panel(e, r.controller, scenario, (w_trace, h), t_end, lim, floor_deg)
        for e, r in zip(eps, results, strict=True)
    ]
    n = max(len(e.trace["t"]) for e in eps)
    if suffix == ".png":
        steps: Sequence[int] = [int(np.argmax(np.abs(eps[0].trace["pitch_true"])))]
    else:
        every = max(1, round(scenario.physics.control_hz / FPS))
        steps = range(0, n, every)
    # One model and data for every row: the rows differ only in the recorded joint positions.
    model = build_loop(scenario, "passive", eps[0].seed).sim.model
    model.vis.quality.offsamples = 0
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, w_view)
    model.vis.global_.offheight = max(model.vis.global_.offheight, h)
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, h, w_view)
    bar = tqdm(total=len(steps), desc=f"video {path.name}", unit="frame", file=sys.stderr, disable=not progress)

    def frame(k: int) -> Image:
        rows = []
        for r, e, panel in zip(results, eps, panels, strict=True):
            last = len(e.trace["t"]) - 1
            kk = min(k, last)
            data.qpos[:] = e.qpos[kk]  # type: ignore[index]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="side")
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            view = renderer.render()
            pitch = math.degrees(float(e.trace["pitch_true"][kk]))
            state = f"  ({_outcome(e)})" if kk == last else ""
            text = f"{r.controller}  t {e.trace['t'][kk]:5.2f} s  pitch {pitch:+5.1f} deg{state}"
            rows.append(np.concatenate([_label(view, text), panel.at(kk)], axis=1))
        return np.concatenate(rows, axis=0)

    def frames() -> Iterator[Image]:
        for k in steps:
            yield frame(k)
            bar.update()

    try:
        if suffix == ".png":
            import imageio.v3 as iio

            png = iio.imwrite("<bytes>", frame(steps[0]), extension=".png")
            bar.update()
            atomic_write(path, png)
        elif suffix == ".gif":
            from PIL import Image as PILImage

            # One palette for the whole GIF, from a middle and the last frame (every colour the
            # traces and views take): quantising each frame to it is ~7x cheaper than an adaptive
            # palette per frame, and the colours do not flicker.
            sample = np.concatenate([frame(steps[len(steps) // 2]), frame(steps[-1])], axis=0)
            palette = PILImage.fromarray(sample).quantize(256, method=PILImage.Quantize.MEDIANCUT)
            with _atomic_path(path) as tmp:
                it = (PILImage.fromarray(f).quantize(palette=palette, dither=PILImage.Dither.NONE) for f in frames())
                first = next(it)
                first.save(tmp, format="GIF", save_all=True, append_images=it, duration=1000 / FPS, loop=0)
        else:
            import imageio_ffmpeg

            height, width = len(results) * h, w_view + w_trace
            with _atomic_path(path) as tmp:
                writer = imageio_ffmpeg.write_frames(
                    str(tmp),
                    (width, height),
                    fps=FPS,
                    codec="libx264",
                    macro_block_size=2,
                    ffmpeg_log_level="error",
                    output_params=["-preset", "veryfast"],  # the encoder shares the CPU with the renderer
                )
                writer.send(None)
                try:
                    for f in frames():
                        writer.send(np.ascontiguousarray(f))
                finally:
                    writer.close()
    finally:
        bar.close()
        renderer.close()
