"""Rendering the task: the env's ``rgb_array`` frames offscreen, and the interactive viewer under Xvfb."""

import json
import os
import shutil
import subprocess
import sys
import time

import mujoco
import numpy as np
import pytest

from suspension.envs import StepTraversalEnv


def _gl_available() -> bool:
    try:
        from suspension.sim.rover import RoverSim

        r = mujoco.Renderer(RoverSim().model, 64, 64)
        r.close()
        return True
    except Exception:
        return False


needs_gl = pytest.mark.skipif(not _gl_available(), reason="no offscreen OpenGL (EGL/OSMesa)")


@needs_gl
def test_env_renders_rgb_array_frames_of_the_rover():
    env = StepTraversalEnv(render_mode="rgb_array", approach=1.5)
    env.reset(seed=0)
    first = env.render()
    for _ in range(10):
        env.step(np.ones(4, dtype=np.float32))
    later = env.render()
    env.close()
    assert first is not None and first.shape == (480, 640, 3) and first.dtype == np.uint8
    assert first.std() > 10  # a picture, not a blank
    assert not np.array_equal(first, later)  # the camera follows a moving, posing rover


def test_env_refuses_an_unknown_render_mode():
    from suspension.settings import SettingsError

    with pytest.raises(SettingsError, match="render_mode='window' is not valid"):
        StepTraversalEnv(render_mode="window")


def _xvfb():
    """A virtual display, or skip."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (.ci/run installs Debian's xvfb)")
    display = f":{90 + os.getpid() % 9}"
    proc = subprocess.Popen(["Xvfb", display, "-screen", "0", "1280x720x24"], stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    if proc.poll() is not None:
        pytest.skip("Xvfb did not start")
    return proc, display


def _under_xvfb(argv, timeout):
    """Run ``argv`` on a virtual display of its own (or skip), with MuJoCo's GLFW backend."""
    xvfb, display = _xvfb()
    try:
        env = {**os.environ, "DISPLAY": display, "MUJOCO_GL": "glfw"}
        return subprocess.run(argv, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    finally:
        xvfb.terminate()
        xvfb.wait()


def test_view_opens_the_viewer_and_runs_the_closed_loop_in_real_time():
    view = ["view", "--controller", "passive", "--step-height", "0.1", "--realtime", "50", "--max-seconds", "90"]
    proc = _under_xvfb([sys.executable, "-m", "suspension.evaluation.cli", *view, "--exit-at-end"], 120)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    # The closed loop ran in the viewer until the 0.1 m step was crossed, and the episode's end was reported
    # (--max-seconds only guards against a hang; a loaded machine just takes longer).
    assert "passive: crossed at t=" in proc.stdout


def test_closing_the_viewer_waits_for_its_render_thread():
    """``is_running()`` turns false when the exit is requested; the render thread ends later (the view segfault)."""
    code = (
        "import mujoco, mujoco.viewer, threading\n"
        "from suspension.sim.rover import RoverSim\n"
        "from suspension.sim.viewer import close_viewer, viewer_threads\n"
        "sim = RoverSim()\n"
        "v = mujoco.viewer.launch_passive(sim.model, sim.data)\n"
        "v.sync()\n"
        "assert viewer_threads(), 'no viewer thread found by name'\n"
        "assert close_viewer(v)\n"
        "print('alive after close:', len(viewer_threads()))\n"
    )
    proc = _under_xvfb([sys.executable, "-c", code], 60)
    assert proc.returncode == 0, proc.stderr
    assert "alive after close: 0" in proc.stdout


def test_the_view_camera_tracks_the_chassis_as_it_drives_off():
    """Before: the viewer's free camera kept looking at the origin (after 14 s only the floor was in view)."""
    code = (
        "import json, time\n"
        "import suspension.sim.viewer as sv\n"
        "from suspension.evaluation.cli import main\n"
        "seen = {}\n"
        "close = sv.close_viewer\n"
        "def spy(handle, timeout=10.0):\n"
        "    time.sleep(0.5)  # the render thread moves a tracking camera's look-at point, filtered, each frame\n"
        "    with handle.lock():\n"
        "        body = handle.m.body('chassis').id\n"
        "        seen.update(type=int(handle.cam.type), track=int(handle.cam.trackbodyid), body=int(body),\n"
        "                    lookat_x=float(handle.cam.lookat[0]), chassis_x=float(handle.d.xpos[body][0]))\n"
        "    return close(handle, timeout)\n"
        "sv.close_viewer = spy\n"
        "code = main(['view', '--controller', 'passive', '--step-height', '0.1', '--realtime', '20',\n"
        "             '--max-seconds', '90', '--exit-at-end'])\n"
        "print('SEEN', json.dumps(seen))\n"
        "raise SystemExit(code)\n"
    )
    proc = _under_xvfb([sys.executable, "-c", code], 120)
    assert proc.returncode == 0, proc.stderr
    seen = json.loads(proc.stdout.split("SEEN ", 1)[1])
    assert seen["type"] == int(mujoco.mjtCamera.mjCAMERA_TRACKING) and seen["track"] == seen["body"], seen
    assert seen["chassis_x"] > 2.0, seen  # the rover drove well away from where a free camera looks (x = 0)
    assert abs(seen["lookat_x"] - seen["chassis_x"]) < 0.3, seen  # the rover's centre of mass, by the chassis
