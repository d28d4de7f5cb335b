"""Offscreen rendering of a traversal (needs an OpenGL backend: EGL or OSMesa)."""

import os

import numpy as np
import pytest

from suspension.evaluation.cli import main
from suspension.evaluation.video import TRACE_WIDTH, layout

needs_gl = pytest.mark.skipif(
    os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"), reason="no headless OpenGL backend on this machine"
)


@needs_gl
def test_still_frame(tmp_path):
    out = tmp_path / "frame.png"
    assert (
        main(
            [
                "--controller",
                "passive",
                "--episodes",
                "1",
                "--step-height",
                "0.1",
                "--no-floor",
                "--video",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    import imageio.v3 as iio

    img = iio.imread(out)
    h, w_view, w_trace = layout(1)
    assert img.shape == (h, w_view + w_trace, 3)
    assert img.shape[0] >= 720 and img.shape[1] >= 1280
    assert img.std() > 10  # a picture, not a blank


def _short(controller: str = "passive", **kw):
    from suspension.evaluation.harness import evaluate
    from suspension.task.scenario import Scenario

    scen = Scenario(step_height=0.1, approach=0.6, time_limit=0.6, **kw)
    return evaluate(controller, scen), scen


@needs_gl
def test_trace_panel_beside_each_view(tmp_path):
    """Two controllers: 1280 x 720, each row a MuJoCo view on the left and its pitch trace on the right."""
    from suspension.evaluation.video import render_video

    (a, scen), (b, _) = _short("passive"), _short("pid")
    out = tmp_path / "still.png"
    render_video(out, [a, b], scen, progress=False)
    import imageio.v3 as iio

    img = iio.imread(out)
    h, w_view, _ = layout(2)
    assert img.shape[:2] == (720, 1280) == (2 * h, w_view + TRACE_WIDTH)
    for row in (img[:h], img[h:]):
        view, trace = row[:, :w_view], row[:, w_view:]
        white = lambda part: float(np.mean(np.all(part > 245, axis=-1)))  # noqa: E731
        assert white(trace) > 0.5  # a matplotlib panel: mostly white paper
        assert white(view) < 0.05  # the rendered scene
    # The pitch trace is drawn in the panel (tab:blue), never over the view.
    blue = np.all(np.abs(img.astype(int) - (31, 119, 180)) < 40, axis=-1)
    assert blue[:, w_view:].sum() > 50


@needs_gl
def test_progress_bar(tmp_path, capsys):
    from suspension.evaluation.video import render_video

    res, scen = _short()
    render_video(tmp_path / "a.gif", [res], scen, progress=True)
    assert "frame" in capsys.readouterr().err
    render_video(tmp_path / "b.gif", [res], scen, progress=False)
    assert capsys.readouterr().err == ""


@needs_gl
def test_failed_render_leaves_nothing(tmp_path, monkeypatch):
    """The video is streamed to a temporary file, renamed only when complete."""
    import mujoco

    from suspension.evaluation.video import render_video

    res, scen = _short()
    calls = {"n": 0}
    real = mujoco.Renderer.render

    def flaky(self, *a, **kw):
        calls["n"] += 1
        if calls["n"] > 5:
            raise RuntimeError("GPU gone")
        return real(self, *a, **kw)

    monkeypatch.setattr(mujoco.Renderer, "render", flaky)
    with pytest.raises(RuntimeError, match="GPU gone"):
        render_video(tmp_path / "v.mp4", [res], scen, progress=False)
    assert list(tmp_path.iterdir()) == []


@needs_gl
def test_gif(tmp_path):
    from suspension.evaluation.harness import evaluate
    from suspension.evaluation.video import render_video
    from suspension.task.scenario import Scenario

    scen = Scenario(step_height=0.1, approach=0.6, time_limit=0.6)
    res = evaluate("passive", scen)
    out = tmp_path / "v.gif"
    render_video(out, [res], scen, progress=False)
    import imageio.v3 as iio

    frames = iio.imread(out, index=None)
    assert frames.shape[0] == len(range(0, len(res.episodes[0].trace["t"]), 2))
    assert frames.shape[1] >= 720 and frames.shape[2] >= 1280


@needs_gl
def test_mp4(tmp_path):
    from suspension.evaluation.video import render_video

    res, scen = _short()
    out = tmp_path / "v.mp4"
    render_video(out, [res, res], scen, progress=False)
    import imageio.v3 as iio

    frames = iio.imread(out, index=None)
    assert frames.shape[1:] == (720, 1280, 3)
    assert frames.shape[0] == len(range(0, len(res.episodes[0].trace["t"]), 2))
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]  # no temporary left behind


def test_bad_video_suffix(capsys, tmp_path):
    assert main(["--controller", "passive", "--video", str(tmp_path / "v.avi")]) == 2
    assert "must end in .mp4, .gif, .png" in capsys.readouterr().err
    assert main(["video", str(tmp_path / "v.avi")]) == 2
    assert list(tmp_path.iterdir()) == []
