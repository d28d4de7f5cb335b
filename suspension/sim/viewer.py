"""Closing MuJoCo's passive viewer so that nothing of it outlives the model it draws.

``mujoco.viewer.launch_passive`` renders on a daemon thread (``_launch_internal``)
that, after ``Handle.close()``, still leaves its render loop, joins its helper
thread and destroys the GL context. ``Handle.is_running()`` turns false as soon
as the exit is *requested*, so waiting on it does not wait for any of that: a
process that then exits (or frees the model and data) races the thread, and
the interpreter's shutdown (GLFW's ``atexit`` terminate, the daemon thread
stopped mid-call) segfaulted one ``view`` in about ten on a loaded machine.
:func:`close_viewer` joins the thread itself.
"""

from __future__ import annotations

import threading
from typing import Any

VIEWER_THREAD = "_launch_internal"
"""The name of the function MuJoCo's viewer thread runs (Python names threads ``Thread-N (target)``)."""


def viewer_threads() -> list[threading.Thread]:
    """The live threads running MuJoCo's passive viewer."""
    return [t for t in threading.enumerate() if VIEWER_THREAD in t.name and t is not threading.current_thread()]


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
