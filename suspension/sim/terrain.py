"""Terrain built with :class:`mujoco.MjSpec`: steps up and down, sequences of steps, rough ground.

A terrain adds its geoms to the scene spec and reports

* its obstacle faces (``x`` of each vertical face and the height change across
  it), which the observation's "distance to the face" and "obstacle height"
  refer to;
* ``finish_x``: the world x that every wheel must pass for the traversal to
  count as crossed;
* ``start_height``: the ground height under the rover at the start (a drop
  starts on a platform).

Positions are given relative to the front axle's rest x (``front_axle_x``) so
that ``approach`` reads as "the front wheel starts this far before the face".
Everything random (step sequences, rough ground) is drawn from the terrain's
own seed, so a terrain is a value: equal fields, equal ground.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from suspension.settings import check_range

STEP_HEIGHT_RANGE = (0.0, 0.45)
APPROACH_RANGE = (0.5, 20.0)
ROUGHNESS_RANGE = (0.0, 0.1)
FINISH_MARGIN = 0.05
"""How far past the last face every wheel centre must be to count as across, m."""
WHEELBASE = 1.36
"""Front to rear axle at rest, m (for sizing terrain beyond the last face)."""


@dataclass(frozen=True)
class Face:
    """A vertical face across the path."""

    x: float
    """World x of the face, m."""

    height: float
    """Height change across the face, m (positive: a step up, negative: a drop)."""


class Terrain(Protocol):
    """What the scene builder and the sim need from a terrain."""

    name: str

    @property
    def start_height(self) -> float:
        """Ground height under the rover at the start, m."""
        ...

    def finish_x(self, front_axle_x: float) -> float:
        """World x every wheel must pass for the traversal to count as crossed."""
        ...

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """The obstacle faces, given the front axle's rest x in the world."""
        ...

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """Add the terrain's geoms to ``spec``."""
        ...


def _box(spec: mujoco.MjSpec, name: str, x0: float, x1: float, y0: float, y1: float, top: float) -> None:
    """An axis-aligned terrain box spanning [x0, x1] x [y0, y1] from the ground up to ``top``."""
    if top <= 0.0:
        return
    spec.worldbody.add_geom(
        default=spec.find_default("terrain"),
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[(x1 - x0) / 2, (y1 - y0) / 2, top / 2],
        pos=[(x0 + x1) / 2, (y0 + y1) / 2, top / 2],
    )


class _FlatStart:
    """A terrain whose rover starts on the ground plane."""

    @property
    def start_height(self) -> float:
        """Ground height under the rover at the start, m."""
        return 0.0


class _OneFace(_FlatStart):
    """A terrain with one face ``approach`` m ahead of the front axle at rest."""

    approach: float

    def finish_x(self, front_axle_x: float) -> float:
        """World x every wheel must pass (just past the face)."""
        return front_axle_x + self.approach + FINISH_MARGIN


@dataclass(frozen=True)
class StepTerrain(_OneFace):
    """Flat ground with one step up (a vertical face across the path)."""

    height: float = 0.32
    """Step height, m; 0 gives flat ground. The paper's step is 0.32 m."""

    approach: float = 3.0
    """Distance from the front wheel axle at rest to the face, m."""

    length: float = 12.0
    """Length of the step's top, m: long enough that the whole rover ends on top and stays there."""

    width: float = 3.0
    """Width of the step across the path, m."""

    name = "step"

    def __post_init__(self) -> None:
        check_range("step height", self.height, *STEP_HEIGHT_RANGE, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_range("step length", self.length, 2.0, 50.0, unit="m")
        check_range("step width", self.width, 1.0, 50.0, unit="m")

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """The obstacle faces, given the front axle's rest x in the world."""
        if self.height == 0.0:
            return ()
        return (Face(x=front_axle_x + self.approach, height=self.height),)

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """Add the step's geom to ``spec``'s world body (contact settings are applied later)."""
        for face in self.faces(front_axle_x):
            _box(spec, "step", face.x, face.x + self.length, -self.width / 2, self.width / 2, face.height)


@dataclass(frozen=True)
class AsymmetricStepTerrain(_OneFace):
    """A step under the left wheels only: it rolls the chassis rather than pitching it."""

    height: float = 0.2
    """Step height, m."""

    approach: float = 3.0
    """Distance from the front wheel axle at rest to the face, m."""

    name = "asymmetric-step"

    def __post_init__(self) -> None:
        check_range("step height", self.height, *STEP_HEIGHT_RANGE, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """The face under the left wheels."""
        return (Face(x=front_axle_x + self.approach, height=self.height),) if self.height > 0 else ()

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """A box from the centre line out to the left, long enough for the whole rover."""
        for face in self.faces(front_axle_x):
            _box(spec, "step", face.x, face.x + 12.0, 0.0, 1.5, face.height)


@dataclass(frozen=True)
class DropTerrain(_OneFace):
    """A step down: the rover starts on a platform and drives off its edge (the bogie-overturn case)."""

    height: float = 0.32
    """Drop height, m."""

    approach: float = 3.0
    """Distance from the front wheel axle at rest to the edge, m."""

    name = "drop"

    def __post_init__(self) -> None:
        check_range("drop height", self.height, *STEP_HEIGHT_RANGE, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")

    @property
    def start_height(self) -> float:
        """The platform's height."""
        return self.height

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """The edge, as a face with a negative height change."""
        return (Face(x=front_axle_x + self.approach, height=-self.height),) if self.height > 0 else ()

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """The platform, from well behind the rover to the edge."""
        edge = front_axle_x + self.approach
        _box(spec, "platform", -5.0, edge, -1.5, 1.5, self.height)


@dataclass(frozen=True)
class StepsTerrain(_FlatStart):
    """A seeded sequence of steps up and down of random heights and spacing."""

    count: int = 4
    """Number of faces."""

    max_height: float = 0.25
    """Largest height change across one face, m."""

    min_spacing: float = 1.6
    """Smallest distance between faces, m (more than the wheelbase, so one face at a time per wheel pair)."""

    max_spacing: float = 3.0
    """Largest distance between faces, m."""

    approach: float = 2.0
    """Distance from the front wheel axle at rest to the first face, m."""

    seed: int = 0
    """Seed of the sequence."""

    name = "steps"

    def __post_init__(self) -> None:
        check_range("step count", self.count, 1, 20)
        check_range("max step height", self.max_height, 0.01, STEP_HEIGHT_RANGE[1], unit="m")
        check_range("min spacing", self.min_spacing, 0.5, 10.0, unit="m")
        check_range("max spacing", self.max_spacing, self.min_spacing, 20.0, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_range("terrain seed", self.seed, 0, 2**31 - 1)

    def _levels(self) -> tuple[list[float], list[float]]:
        rng = np.random.default_rng(self.seed)
        xs, levels, level = [], [], 0.0
        x = self.approach
        for _ in range(self.count):
            # Heights go up or down but never below the ground plane.
            change = float(rng.uniform(-self.max_height, self.max_height))
            if level + change < 0.0:
                change = -change if level - change >= 0 else abs(change)
            level += change
            xs.append(x)
            levels.append(level)
            x += float(rng.uniform(self.min_spacing, self.max_spacing))
        return xs, levels

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """Every face in order."""
        xs, levels = self._levels()
        prev = [0.0, *levels[:-1]]
        return tuple(Face(x=front_axle_x + x, height=lv - p) for x, lv, p in zip(xs, levels, prev, strict=True))

    def finish_x(self, front_axle_x: float) -> float:
        """Just past the last face."""
        return self.faces(front_axle_x)[-1].x + FINISH_MARGIN

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """One box per level, the last one long enough for the whole rover."""
        faces = self.faces(front_axle_x)
        level = 0.0
        for i, face in enumerate(faces):
            level += face.height
            end = faces[i + 1].x if i + 1 < len(faces) else face.x + 12.0
            _box(spec, f"steps_{i}", face.x, end, -1.5, 1.5, level)


@dataclass(frozen=True)
class RoughTerrain(_FlatStart):
    """A seeded heightfield patch of given RMS roughness."""

    roughness: float = 0.03
    """RMS height of the ground, m."""

    correlation: float = 0.3
    """Correlation length of the bumps, m."""

    length: float = 6.0
    """Length of the rough patch, m."""

    approach: float = 1.0
    """Distance from the front wheel axle at rest to the start of the patch, m."""

    seed: int = 0
    """Seed of the ground."""

    name = "rough"

    def __post_init__(self) -> None:
        check_range("roughness", self.roughness, *ROUGHNESS_RANGE, unit="m")
        check_range("correlation length", self.correlation, 0.05, 2.0, unit="m")
        check_range("rough patch length", self.length, 1.0, 50.0, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_range("terrain seed", self.seed, 0, 2**31 - 1)

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """Rough ground has no faces: the observation reads 'no obstacle'."""
        return ()

    def finish_x(self, front_axle_x: float) -> float:
        """The end of the patch."""
        return front_axle_x + self.approach + self.length

    def elevation(self, resolution: float = 0.02) -> np.ndarray:
        """The heightfield, rows along y, columns along x, in m above the ground plane.

        White noise smoothed by a Gaussian of the correlation length, scaled to the
        RMS roughness, and faded in and out over the first and last 0.5 m so the
        patch has no edge to climb.
        """
        from scipy.ndimage import gaussian_filter

        rng = np.random.default_rng(self.seed)
        nx = round(self.length / resolution) + 1
        ny = round(3.0 / resolution) + 1
        z = gaussian_filter(rng.standard_normal((ny, nx)), sigma=self.correlation / resolution, mode="wrap")
        if self.roughness > 0:
            z *= self.roughness / max(float(np.std(z)), 1e-12)
        else:
            z[:] = 0.0
        x = np.linspace(0.0, self.length, nx)
        fade = np.clip(np.minimum(x, self.length - x) / 0.5, 0.0, 1.0)
        z = z * fade[None, :]
        return np.asarray(z - z.min() * fade[None, :])

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """A heightfield asset and its geom."""
        z = self.elevation()
        top = max(float(z.max()), 1e-3)
        hf = spec.add_hfield()
        hf.name = "rough"
        hf.nrow, hf.ncol = z.shape
        hf.size = [self.length / 2, 1.5, top, 0.01]
        hf.userdata = (z / top).ravel().tolist()
        spec.worldbody.add_geom(
            default=spec.find_default("terrain"),
            name="rough",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname="rough",
            pos=[front_axle_x + self.approach + self.length / 2, 0.0, 0.0],
        )


