"""Terrain built with :class:`mujoco.MjSpec`: what a terrain is, and the step family (steps, drops, a ditch).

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

Here: the :class:`Terrain` protocol, the ranges every terrain is checked
against, and the terrains built of boxes (a step up, a step under one side, a
drop, a sequence of steps, a ditch, flat ground). The terrains sampled onto a
heightfield (rough ground, a ramp, an ISO 8608 road, rocks) are in
:mod:`suspension.sim.heightfields`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from suspension.settings import check_choice, check_range
from suspension.types import Array

STEP_HEIGHT_RANGE = (0.0, 0.45)
APPROACH_RANGE = (0.5, 20.0)
ROUGHNESS_RANGE = (0.0, 0.1)
FACE_YAW_RANGE = (-30.0, 30.0)
"""Allowed yaw of a step's face to the path, deg (beyond 30 deg a step is more a ramp across the path than a face)."""
EDGE_RADIUS_RANGE = (0.0, 0.15)
"""Allowed rounding radius of a step's top edge, m (at most the wheel radius, and at most the step height)."""
FINISH_MARGIN = 0.05
"""How far past the last face every wheel centre must be to count as across, m."""
WHEELBASE = 1.36
"""Front to rear axle at rest, m (for sizing terrain beyond the last face)."""
SIDES = ("left", "right")
"""The rover's sides (left: y > 0)."""
WHEEL_TRACK_HALF = 0.34
"""Lateral offset of the wheel centres from the centre line, m (sizes features under one side's wheels)."""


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

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        """The ground's height at world ``x`` (any shape) and lateral ``y`` (+ left), m: the map of the terrain."""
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


def _as_x(x: ArrayLike) -> Array:
    return np.asarray(x, dtype=float)


def _box_height(x: Array, x0: float, x1: float, top: float) -> Array:
    """Height of a box's top over [x0, x1] (0 elsewhere), the ground plane's 0 outside it."""
    return np.where((x >= x0) & (x <= x1), max(top, 0.0), 0.0)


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
    """Flat ground with one step up: a vertical face across the path, optionally yawed and with a rounded edge.

    The face is a vertical plane through ``(x_f, 0)`` (``x_f`` = :meth:`faces`'s
    ``x``: where the face crosses the rover's centre line) rotated by
    ``yaw_deg`` about z; at lateral offset ``y`` it stands at

        x_face(y) = x_f - y tan(yaw)

    so a positive yaw brings it to the left wheels first (by
    ``2 * 0.34 tan(yaw)`` m of travel before the right ones). A rounded top
    edge of radius ``r`` replaces the corner by a quarter cylinder: the face is
    vertical from the ground to ``h - r``, then the arc
    ``(u - r)^2 + (z - (h - r))^2 = r^2`` (``u`` the distance past the face)
    meets the top at ``u = r``. It is built from a box under the arc, a capsule
    along the edge (capsule contacts are MuJoCo's smoothest: the wheels are
    capsules too) and the top box from ``u = r`` on; every part shares the
    edge's tangent lines, so the surface has no step of its own.
    """

    height: float = 0.32
    """Step height, m; 0 gives flat ground. The paper's step is 0.32 m."""

    approach: float = 3.0
    """Distance from the front wheel axle at rest to the face (on the centre line), m."""

    length: float = 12.0
    """Length of the step's top, m: long enough that the whole rover ends on top and stays there."""

    width: float = 3.0
    """Width of the step across the path, m (a yawed step is widened so the rover stays on its top)."""

    yaw_deg: float = 0.0
    """The face's rotation about z relative to the path, deg (0: square; positive: the left wheels meet it first)."""

    edge_radius: float = 0.0
    """Rounding radius of the top edge, m (0: the sharp edge; at most the step height)."""

    name = "step"

    def __post_init__(self) -> None:
        check_range("step height", self.height, *STEP_HEIGHT_RANGE, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_range("step length", self.length, 2.0, 50.0, unit="m")
        check_range("step width", self.width, 1.0, 50.0, unit="m")
        check_range("face yaw", self.yaw_deg, *FACE_YAW_RANGE, unit="deg")
        top = min(EDGE_RADIUS_RANGE[1], self.height)
        check_range("edge radius", self.edge_radius, EDGE_RADIUS_RANGE[0], top, unit="m")

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """The obstacle faces, given the front axle's rest x in the world (x where a face crosses the centre line)."""
        if self.height == 0.0:
            return ()
        return (Face(x=front_axle_x + self.approach, height=self.height),)

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """Add the step's geoms to ``spec``'s world body (contact settings are applied later)."""
        for face in self.faces(front_axle_x):
            if self.yaw_deg == 0.0 and self.edge_radius == 0.0:
                # Today's step, geom for geom (the paper protocol's model must not change by a bit).
                _box(spec, "step", face.x, face.x + self.length, -self.width / 2, self.width / 2, face.height)
            else:
                self._add_shaped(spec, face)

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        """The step's surface at world ``x`` and lateral ``y``: 0 before the face, the edge's arc, the top (m)."""
        x = _as_x(x)
        faces = self.faces(front_axle_x)
        if not faces:
            return np.zeros_like(x)
        face = faces[0]
        yaw = math.radians(self.yaw_deg)
        cu, su = math.cos(yaw), math.sin(yaw)
        width = self.width + 2.0 * self.length * abs(su) if (self.yaw_deg or self.edge_radius) else self.width
        # Into the face's frame: u past the face, v along it (the inverse of _add_shaped's world()).
        dx = x - face.x
        u = dx * cu + y * su
        v = -dx * su + y * cu
        h, r = face.height, self.edge_radius
        on = (u >= 0.0) & (u <= self.length) & (np.abs(v) <= width / 2)
        z = np.full_like(u, h)
        if r > 0.0:
            arc = u < r
            z = np.where(arc, h - r + np.sqrt(np.maximum(r * r - (r - u) ** 2, 0.0)), z)
        return np.where(on, z, 0.0)

    def _add_shaped(self, spec: mujoco.MjSpec, face: Face) -> None:
        """The yawed and/or rounded step, from parts placed in the face's frame (u past the face, v along it)."""
        yaw = math.radians(self.yaw_deg)
        cu, su = math.cos(yaw), math.sin(yaw)
        # Widen a yawed step by the lateral drift of the path over its length, so the rover stays on top.
        width = self.width + 2.0 * self.length * abs(su)
        h, r = face.height, self.edge_radius
        quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        default = spec.find_default("terrain")

        def world(u: float, v: float) -> tuple[float, float]:
            return face.x + u * cu - v * su, u * su + v * cu

        def box(name: str, u0: float, u1: float, top: float) -> None:
            if top <= 0.0 or u1 <= u0:
                return
            x, y = world((u0 + u1) / 2, 0.0)
            spec.worldbody.add_geom(
                default=default,
                name=name,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[(u1 - u0) / 2, width / 2, top / 2],
                pos=[x, y, top / 2],
                quat=quat,
            )

        box("step", r, self.length, h)
        if r > 0.0:
            box("step_riser", 0.0, r, h - r)
            x0, y0 = world(r, -width / 2)
            x1, y1 = world(r, width / 2)
            spec.worldbody.add_geom(
                default=default,
                name="step_edge",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                size=[r, 0.0, 0.0],
                fromto=[x0, y0, h - r, x1, y1, h - r],
            )


@dataclass(frozen=True)
class AsymmetricStepTerrain(_OneFace):
    """A step under the left or the right wheels only: it rolls the chassis rather than pitching it."""

    height: float = 0.2
    """Step height, m."""

    approach: float = 3.0
    """Distance from the front wheel axle at rest to the face, m."""

    side: str = "left"
    """Which wheels climb it: ``left`` (the half of the path at y >= 0) or ``right`` (y <= 0)."""

    name = "asymmetric-step"

    def __post_init__(self) -> None:
        check_range("step height", self.height, *STEP_HEIGHT_RANGE, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_choice("asymmetric step side", self.side, SIDES)

    def _span(self) -> tuple[float, float]:
        return (0.0, 1.5) if self.side == "left" else (-1.5, 0.0)

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """The face under the left wheels."""
        return (Face(x=front_axle_x + self.approach, height=self.height),) if self.height > 0 else ()

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """A box from the centre line out to its side, long enough for the whole rover."""
        y0, y1 = self._span()
        for face in self.faces(front_axle_x):
            _box(spec, "step", face.x, face.x + 12.0, y0, y1, face.height)

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        """The step's top under its half of the path, the ground elsewhere (m)."""
        x = _as_x(x)
        y0, y1 = self._span()
        if not self.faces(front_axle_x) or not y0 <= y <= y1:
            return np.zeros_like(x)
        face = self.faces(front_axle_x)[0]
        return _box_height(x, face.x, face.x + 12.0, face.height)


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

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        """The platform's top up to the edge, the ground beyond it (m)."""
        x = _as_x(x)
        if abs(y) > 1.5:
            return np.zeros_like(x)
        return _box_height(x, -5.0, front_axle_x + self.approach, self.height)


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

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        """Each level's top between its face and the next (m)."""
        x = _as_x(x)
        z = np.zeros_like(x)
        if abs(y) > 1.5:
            return z
        faces = self.faces(front_axle_x)
        level = 0.0
        for i, face in enumerate(faces):
            level += face.height
            end = faces[i + 1].x if i + 1 < len(faces) else face.x + 12.0
            z = np.where((x >= face.x) & (x <= end), max(level, 0.0), z)
        return z


@dataclass(frozen=True)
class FlatTerrain(_FlatStart):
    """Flat ground: the zero case (no face, nothing to climb; the course is ``approach + length``)."""

    approach: float = 3.0
    """Distance from the front wheel axle at rest to the start of the scored course, m."""

    length: float = 3.0
    """Length of the scored course, m."""

    name = "flat"

    def __post_init__(self) -> None:
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_range("flat course length", self.length, 0.5, 50.0, unit="m")

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """None."""
        return ()

    def finish_x(self, front_axle_x: float) -> float:
        """The end of the course."""
        return front_axle_x + self.approach + self.length

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """Nothing: the scene's ground plane is the terrain."""

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        """Zero everywhere."""
        return np.zeros_like(_as_x(x))


DITCH_WIDTH_RANGE = (0.05, 1.2)
"""Allowed width of a ditch, m."""


@dataclass(frozen=True)
class DitchTerrain(_OneFace):
    """A ditch across the path: the rover drives on a platform ``depth`` high with a gap ``width`` wide in it.

    The ground plane is the ditch's floor, so the rover starts on the platform
    (like a drop) and the terrain has two faces: the near edge (a drop of
    ``depth``) and the far wall (a step up of ``depth``). A wheel of radius
    ``r`` whose centre crosses a gap of width ``w`` touches both edges while
    ``w < 2 r``; its lowest point then dips ``r - sqrt(r^2 - w^2/4)`` below the
    edges, so it reaches the floor only if that dip exceeds the depth:

        bridged  <=>  w < 2 sqrt(2 r d - d^2)  (d < r),   w < 2 r  (d >= r).

    With the rover's 0.15 m wheels a ditch narrower than 0.3 m is bridged by
    every wheel whatever its depth (the centre dips at most 15 cm); a wider one
    drops each wheel to the floor, from where it climbs out a step of ``depth``
    against the far wall. Wheels of one side are 0.68 m apart, so a ditch up to
    0.6 m wide never holds two wheels of a side at once.
    """

    width: float = 0.4
    """Width of the gap along the path, m."""

    depth: float = 0.2
    """Depth of the ditch (the platform's height), m."""

    approach: float = 3.0
    """Distance from the front wheel axle at rest to the near edge, m."""

    name = "ditch"

    def __post_init__(self) -> None:
        check_range("ditch width", self.width, *DITCH_WIDTH_RANGE, unit="m")
        check_range("ditch depth", self.depth, 0.01, STEP_HEIGHT_RANGE[1], unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")

    @property
    def start_height(self) -> float:
        """The platform's height."""
        return self.depth

    def bridged(self, radius: float = 0.15) -> bool:
        """Whether a wheel of ``radius`` crosses the gap without reaching its floor (the class docstring)."""
        d, r = self.depth, radius
        span = 2.0 * math.sqrt(2.0 * r * d - d * d) if d < r else 2.0 * r
        return self.width < span

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """The near edge (a drop) and the far wall (a step up)."""
        edge = front_axle_x + self.approach
        return (Face(x=edge, height=-self.depth), Face(x=edge + self.width, height=self.depth))

    def finish_x(self, front_axle_x: float) -> float:
        """Just past the far wall."""
        return front_axle_x + self.approach + self.width + FINISH_MARGIN

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """The platform before the gap and after it."""
        edge = front_axle_x + self.approach
        _box(spec, "platform", -5.0, edge, -1.5, 1.5, self.depth)
        _box(spec, "platform_far", edge + self.width, edge + self.width + 12.0, -1.5, 1.5, self.depth)

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        """The platform's top, the floor (0) in the gap (m)."""
        x = _as_x(x)
        if abs(y) > 1.5:
            return np.zeros_like(x)
        edge = front_axle_x + self.approach
        far = edge + self.width
        return np.maximum(_box_height(x, -5.0, edge, self.depth), _box_height(x, far, far + 12.0, self.depth))
