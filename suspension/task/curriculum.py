"""A terrain curriculum for learning: each training world climbs through step heights as it is crossed.

After the terrain curriculum of Rudin et al. (2021, *Learning to walk in minutes
using massively parallel deep reinforcement learning*, legged_gym's
``utils/terrain.py``): a fixed set of ``worlds`` training worlds (episode seeds
``first_seed``, ``first_seed + 1``, ...; each one a world of the protocol:
friction, payload, run-up, servo scatter, ...), each at its own **level**. Level
``k`` is a step of height

    h_k = low + k (high - low) / (levels - 1),   k = 0 .. levels - 1,

so level 0 is a step low enough that the rest pose rolls over it and the top
level the hardest height trained on. Every reset picks a world uniformly (the
env's seeded generator) and builds its step at the world's level; the episode's
outcome then moves that world's level: **promoted** by one on a crossing,
**demoted** by one on any failure (stall, flip, yaw, timeout, divergence), held
at the ends. A world crossed at the top level is, with ``refresh`` (the
default), replaced by the next training world, which starts at the top level
(Rudin et al. send a robot that solved the hardest level to a random one; here a
new world brings new friction, payload and run-up to the hardest height instead
of the same 2-5 m of ground every time), so late in training most episodes are
the hardest heights on ever new worlds while a world that starts failing drops
back to where it is learnable. Between refreshes the episodes come from a
finite set of ``(world, level)`` pairs, which a run-up pool can hold
(:mod:`suspension.envs.runups`).

Each env keeps its own curriculum (a vectorised run's envs each promote their own
worlds), seeded from the env's generator, so a run is the same bit for bit for
the same seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suspension.settings import check_range
from suspension.task import splits

STEP_LEVEL_RANGE = (0.05, 0.40)
"""Allowed step heights of a curriculum's levels, m (the scene's step range, short of its ends)."""


@dataclass(frozen=True)
class CurriculumSettings:
    """Which worlds, and which heights their levels span (``levels`` 0: no curriculum)."""

    levels: int = 0
    """Number of height levels (0: off, heights drawn from the env's ``height_range``; 1: only ``high``)."""
    low: float = 0.12
    """Step height of level 0, m."""
    high: float = 0.32
    """Step height of the top level, m."""
    worlds: int = 32
    """Training worlds the curriculum cycles through (episode seeds ``first_seed`` up)."""
    first_seed: int = splits.TRAIN.low
    """Episode seed of the first world: training seeds only (:data:`suspension.task.splits.TRAIN`)."""
    refresh: bool = True
    """Replace a world crossed at the top level by the next training world (seeds ``first_seed + worlds`` up,
    wrapping within the training seeds), at the top level."""

    def __post_init__(self) -> None:
        check_range("curriculum levels", self.levels, 0, 100)
        check_range("curriculum low", self.low, *STEP_LEVEL_RANGE, unit="m")
        check_range("curriculum high", self.high, self.low, STEP_LEVEL_RANGE[1], unit="m")
        check_range("curriculum worlds", self.worlds, 1, 10_000)
        splits.check(list(range(self.first_seed, self.first_seed + self.worlds)), splits.TRAIN, "curriculum world seed")

    @property
    def enabled(self) -> bool:
        """Whether a curriculum is on."""
        return self.levels > 0

    def height(self, level: int) -> float:
        """The step height of ``level``, m."""
        check_range("curriculum level", level, 0, max(self.levels - 1, 0))
        if self.levels <= 1:
            return self.high
        return self.low + level * (self.high - self.low) / (self.levels - 1)


class Curriculum:
    """The levels of a curriculum's worlds, moved by each episode's outcome."""

    def __init__(self, settings: CurriculumSettings) -> None:
        """All worlds start at level 0."""
        if not settings.enabled:
            raise ValueError("a Curriculum needs levels >= 1")
        self.settings = settings
        self._levels = np.zeros(settings.worlds, dtype=int)
        self._seeds = [settings.first_seed + k for k in range(settings.worlds)]
        self._next_seed = settings.first_seed + settings.worlds
        self._world = -1
        self.refreshed = 0
        """Worlds replaced after a crossing at the top level."""

    def draw(self, rng: np.random.Generator) -> tuple[int, int, float]:
        """Pick the next episode's world: ``(episode seed, level, step height m)``."""
        s = self.settings
        self._world = int(rng.integers(s.worlds))
        level = int(self._levels[self._world])
        return self._seeds[self._world], level, s.height(level)

    def update(self, crossed: bool) -> int:
        """Promote (crossed) or demote (failed) the world last drawn; returns its new level."""
        if self._world < 0:
            raise RuntimeError("update() before draw()")
        top = self.settings.levels - 1
        k = self._world
        if crossed and self._levels[k] == top and self.settings.refresh:
            self._seeds[k] = self._next_seed
            self.refreshed += 1
            self._next_seed += 1
            if self._next_seed >= splits.TRAIN.high:
                self._next_seed = splits.TRAIN.low
        self._levels[k] = min(top, self._levels[k] + 1) if crossed else max(0, self._levels[k] - 1)
        self._world = -1  # one update per drawn episode
        return int(self._levels[k])

    def levels(self) -> np.ndarray:
        """A copy of every world's level."""
        return self._levels.copy()

    def seeds(self) -> list[int]:
        """Every world's current episode seed."""
        return list(self._seeds)

    def mean_height(self) -> float:
        """Mean step height over the worlds' current levels, m (a progress figure for logs)."""
        return float(np.mean([self.settings.height(int(k)) for k in self._levels]))
