"""The task: what an episode is, what controllers see, and the closed loop that runs it.

The role dm_control's Task plays, between the simulator and estimators below
and the controllers, environments and harness above:

* :mod:`~suspension.task.observation`: the :class:`Observation` and the policy
  encoders (observation vectors, normalised actions);
* :mod:`~suspension.task.scenario` and :mod:`~suspension.task.terrains`: the
  :class:`Scenario` and the terrain registry;
* :mod:`~suspension.task.rules`: the episode rules (crossed, flipped,
  overturned, stalled, time limit; the paper's 20 deg / 10 deg / 430-step rules);
* :mod:`~suspension.task.loop`: :func:`build_loop`, the one closed-loop builder;
* :mod:`~suspension.task.protocol`: protocols (``paper``, ``field``: YAML files in ``protocols/``), the
  world each episode seed draws from stated ranges;
* :mod:`~suspension.task.perception`: terrain perception from a simulated scan line and wheel odometry
  (presets `ideal`, `lidar`, `stereo`; ``Scenario.perception``);
* :mod:`~suspension.task.protocol`: the protocols (``paper``, ``field``) that draw each seed's world;
* :mod:`~suspension.task.faults`: named faults injected into the closed loop.

Imports run one way: :mod:`suspension.sim` and :mod:`suspension.estimation` ->
:mod:`suspension.task` -> :mod:`suspension.controllers` -> envs, evaluation, training.
"""

from suspension.task.loop import ClosedLoop, build_loop
from suspension.task.observation import Observation
from suspension.task.scenario import Scenario

__all__ = ["ClosedLoop", "Observation", "Scenario", "build_loop"]
