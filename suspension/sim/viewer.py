"""Closing MuJoCo's passive viewer so that nothing of it outlives the model it draws.

``mujoco.viewer.launch_passive`` renders on a daemon thread (``_launch_internal``)
that, after ``Handle.close()``, still leaves its render loop, joins its helper
thread and destroys the GL context. ``Handle.is_running()`` turns false as soon
as the exit is *requested*, so waiting on it does not wait for any of that: a
process that then exits (or frees the model and data) races the thread, and
the interpreter's shutdown (GLFW's ``atexit`` terminate, the daemon thread
stopped mid-call) segfaulted one ``view`` in about ten on a loaded machine.
:func:`close_viewer` joins the thread itself.

The viewer's camera starts free, looking at the world's origin: a rover driving
off at 0.6 m/s leaves the picture in seconds (after 14 s only the floor is in
view). :func:`follow` makes it a tracking camera on the chassis, seen from the
side like the scene's ``side`` camera; dragging still turns and zooms it.
"""

from __future__ import annotations

import threading
from typing import Any

VIEWER_THREAD = "_launch_internal"
"""The name of the function MuJoCo's viewer thread runs (Python names threads ``Thread-N (target)``)."""


def viewer_threads() -> list[threading.Thread]:
    """The live threads running MuJoCo's passive viewer."""
    return [t for t in threading.enumerate() if VIEWER_THREAD in t.name and t is not threading.current_thread()]


FOLLOW_BODY = "chassis"
"""The body the viewer's camera tracks."""
FOLLOW_VIEW = {"distance": 3.0, "azimuth": 90.0, "elevation": -12.0}
"""The tracking camera's start: 3 m off, from the rover's right (-y) side, 12 deg above (the ``side`` camera's
view, scene.xml)."""


def follow(handle: Any, model: Any, body: str = FOLLOW_BODY) -> int:
    """Make a passive viewer's camera track ``body``: ``mjCAMERA_TRACKING`` on it, from :data:`FOLLOW_VIEW`.

    Args:
        handle: The ``mujoco.viewer.Handle`` that ``launch_passive`` returned.
        model: The model it draws.
        body: The body to follow.

    Returns:
        The tracked body's id.
    """
    import mujoco

    body_id = int(model.body(body).id)
    with handle.lock():  # the render thread reads the camera
        handle.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        handle.cam.trackbodyid = body_id
        handle.cam.fixedcamid = -1
        for name, value in FOLLOW_VIEW.items():
            setattr(handle.cam, name, value)
    return body_id


def close_viewer(handle: Any, timeout: float = 10.0) -> bool:
    """Close a passive viewer and wait until its render thread has ended.

    Args:
        handle: The ``mujoco.viewer.Handle`` that ``launch_passive`` returned.
        timeout: Longest wait for the thread, s.

    Returns:
        Whether every viewer thread ended within ``timeout``.
    """
    threads = viewer_threads()
    handle.close()
    for t in threads:
        t.join(timeout)
    return not any(t.is_alive() for t in threads)
