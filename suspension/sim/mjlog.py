"""Where MuJoCo's warnings go: to the console, not to ``MUJOCO_LOG.TXT`` in the working directory.

MuJoCo appends every warning (a diverging simulation: "Nan, Inf or huge value in
QACC") and error to ``MUJOCO_LOG.TXT`` in the current directory as well as
printing it, so a run left that file wherever it was started. Importing
:mod:`suspension.sim` turns the file off (the console copy stays, and the
closed loop reports divergence itself: :class:`~suspension.sim.rover.SimulationError`);
``SUSPENSION_MUJOCO_LOG=PATH`` keeps a log file at ``PATH`` instead.
"""

from __future__ import annotations

import os

import mujoco

LOG_ENV = "SUSPENSION_MUJOCO_LOG"
"""Environment variable: a path to keep MuJoCo's log file at (default: no file)."""


def configure_log() -> None:
    """Send MuJoCo's log to the console only, or to the file ``$SUSPENSION_MUJOCO_LOG`` if set."""
    config = getattr(mujoco, "MjLogConfig", None)
    if config is None:  # older MuJoCo: no log configuration to set
        return
    cfg = config.get()
    path = os.environ.get(LOG_ENV, "").strip()
    if path:
        cfg.logfile = os.path.abspath(path)
        cfg.logto_file = True
    else:
        cfg.logto_file = False
    cfg.set()
