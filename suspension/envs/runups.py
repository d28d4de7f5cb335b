"""A pool of simulated run-ups: a reset that has been simulated once is restored, not simulated again.

Every reset of :class:`~suspension.envs.step_traversal.StepTraversalEnv` drives
the rover hands-off from its start to ``act_distance`` before the face (2-5 m
on the field protocol's worlds): 150-600 control periods of physics, IMU
filtering and lidar scans, 0.2-0.6 s, which cost more than the agent's own
episode. That run-up is a function of the episode seed (the world and its noise)
and the step height alone, so under a curriculum, whose episodes come from a
finite set of ``(world, level)`` pairs (:mod:`suspension.task.curriculum`), the
same run-ups recur. The pool keeps, per ``(episode seed, height)``, a deep copy
of everything the episode continues from: the closed loop (the MjModel and
MjData, copied whole with their warm start, the servo integrators, the
estimator's filter, the perception's map and odometry, every noise generator's
state) and the action head, with the first observation and the face. A hit
returns a fresh copy of it: the episode that follows is the one a simulated
run-up would give, bit for bit (``tests/test_env_v1.py`` steps both and compares
every value). A full copy rather than ``mj_getState``/``mj_setState`` alone
because the episode also continues from the Python side's state (filters, maps,
generators), which the physics state does not hold.

Capacity is in entries (about 1.1 MB each on the field protocol); when full the
oldest entry is dropped (first in, first out: under a curriculum the pairs of
past levels are the ones not drawn again).
"""

from __future__ import annotations

import copy
from collections import OrderedDict
from collections.abc import Hashable
from typing import Any


class RunUpPool:
    """Copies of simulated run-ups by key, up to ``capacity`` entries (0: the pool is off)."""

    def __init__(self, capacity: int) -> None:
        """An empty pool."""
        if capacity < 0:
            raise ValueError(f"capacity={capacity} is not valid: 0 (off) or more entries")
        self.capacity = capacity
        self._entries: OrderedDict[Hashable, Any] = OrderedDict()
        self.hits = 0
        """Resets served from the pool."""
        self.misses = 0
        """Resets that simulated their run-up (with the pool on)."""

    def __len__(self) -> int:
        return len(self._entries)

    def take(self, key: Hashable) -> Any:
        """A fresh deep copy of the entry under ``key``, or None (also when the pool is off)."""
        if not self.capacity:
            return None
        entry = self._entries.get(key)
        if entry is None:
            self.misses += 1
            return None
        self.hits += 1
        return copy.deepcopy(entry)

    def put(self, key: Hashable, value: Any) -> None:
        """Keep a deep copy of ``value`` (taken now, before the episode moves it) under ``key``."""
        if not self.capacity:
            return
        self._entries[key] = copy.deepcopy(value)
        self._entries.move_to_end(key)
        while len(self._entries) > self.capacity:
            self._entries.popitem(last=False)
