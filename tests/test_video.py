"""Offscreen rendering of a traversal (needs an OpenGL backend: EGL or OSMesa)."""

import os

import pytest

from suspension.evaluation.cli import main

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
    assert img.shape == (360, 480, 3)
    assert img.std() > 10  # a picture, not a blank


@needs_gl
def test_gif(tmp_path):
    from suspension.evaluation.harness import evaluate
    from suspension.evaluation.video import render_video
    from suspension.task.scenario import Scenario

    scen = Scenario(step_height=0.1, approach=0.6, time_limit=0.6)
    res = evaluate("passive", scen)
    out = tmp_path / "v.gif"
    render_video(out, [res], scen)
    import imageio.v3 as iio

    frames = iio.imread(out, index=None)
    assert frames.shape[0] == len(range(0, len(res.episodes[0].trace["t"]), 2))


def test_bad_video_suffix(capsys, tmp_path):
    assert main(["--controller", "passive", "--video", str(tmp_path / "v.avi")]) == 2
    assert "must end in .mp4, .gif, .png" in capsys.readouterr().err
    assert main(["video", str(tmp_path / "v.avi")]) == 2
    assert list(tmp_path.iterdir()) == []
