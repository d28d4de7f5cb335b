"""Protocols: the world an episode seed draws, from stated ranges.

A :class:`Protocol` says how much of the world the rover does not know
exactly. ``paper`` is the paper's world: deterministic physics, the map's exact
terrain (``ideal`` perception), and only the IMU's noise changes with the
episode seed; its worlds are the base scenario itself, so its numbers (and the
committed regression baseline) do not move. ``field`` draws, per episode seed,
the ground's friction, a payload's mass and fore-aft position, the run-up, the
face's yaw to the path, the rounding of the step's edge, each link servo's gain
scatter and the IMU mount's misalignment, and perceives the terrain with the
simulated ``lidar``.

**Draws.** Each randomised quantity ``q`` with range ``[lo, hi]`` is

    q = lo + u (hi - lo),   u ~ U[0, 1)

(uniform: the ranges below are intervals a real rover may be anywhere in, not
distributions anyone measured). The twelve ``u`` of an episode (friction,
payload mass, payload x, approach, face yaw, edge radius, four servo scales,
mount pitch, mount roll, in that order) come from one generator seeded with
``numpy.random.SeedSequence([seed, WORLD_STREAM])``: the episode seed only, so
the same seed gives every controller the same world (paired comparisons), in
any process, serially, on ``--jobs`` or on Ray; the stream constant keeps the
world's draws apart from the IMU's (seeded with ``seed``) and the scan's
(``[seed, 1]``). Every ``u`` is drawn whether or not its quantity is
randomised, so switching one range off leaves the others' draws as they were.
Face yaw and edge rounding shape a step terrain only (other terrains keep the
base's); a drawn edge radius larger than the step is cut to the step height.

**Terrain families.** A protocol with ``terrains`` (``terrain``) also gives
each episode a terrain family, the families in turn (``terrains[seed mod n]``,
so any ``n`` consecutive seeds cover every family once and 20 n seeds give 20
worlds each), and draws the family's parameters from the ranges stated in
:mod:`suspension.task.terrains` with a generator of its own,
``SeedSequence([seed, TERRAIN_STREAM])``: the twelve world draws above are the
field protocol's whatever the terrain. A drawn step gets the field's face yaw
and edge; every other family a square, sharp one (its terrain has none).

**The field ranges and why** (``protocols/field.yaml`` repeats them; figures
marked (mem) are from the project's shared reference notes, which could not
check them against a source, or are assumptions of this module):

* friction 0.6-1.0: rubber on dry concrete or rock is about 0.6-0.85, a tyre's
  peak on dry pavement up to about 1.0; dust or damp brings it to about 0.6
  (mem: engineering-handbook figures). The base is 1.0.
* payload 0-10 kg at x -0.2..0.2 m: from none to about a fifth of the rover's
  45.8 kg (an instrument or sample payload of this rover class, assumed), its
  centre anywhere on the 0.736 m deck that keeps the 0.30 m box on it.
* approach 2-5 m: the paper starts about 5 m from the face; 2 m still leaves
  about 2.9 s at 0.7 m/s to reach speed (under 0.5 s) and let the estimator and
  the scan settle before the front wheel meets the face.
* face yaw -10..10 deg: a planner aiming square at a mapped face leaves a few
  degrees of heading and map error; a natural ledge is never square. 10 deg is
  the paper's own yaw limit (its episodes end past |yaw| 10 deg): the largest
  heading error its task counts as on course. At 10 deg the left and right
  wheels meet the face 0.12 m (0.17 s) apart.
* edge radius 0-50 mm: from a cut or cast sharp edge to a weathered or
  bullnosed one (assumed; up to a third of the wheel radius).
* servo gain scale 0.85-1.15 per link: a current-controlled servo's torque per
  unit command scales with the motor's torque constant, about +/-10 % unit to
  unit (a common datasheet tolerance, mem), and NdFeB magnets lose about
  0.1 %/K over +/-40 K (about +/-4 %): P, I and D move together.
* IMU mount -1..1 deg in pitch and in roll: an uncalibrated mechanical mount
  is 0.5-2 deg off, about 0.1 deg remains after calibration (sensors.md,
  mem); consumer MEMS packages add about 1 deg of cross-axis (MPU-9250
  +/-2 %). The middle of the uncalibrated figure: a field rover whose mount
  was not levelled.
* terrain perception ``lidar`` (:mod:`suspension.task.perception`): what a
  rover without a map has.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from suspension.estimation.imu import IMU_MOUNT_RANGE
from suspension.settings import SettingsError, check_choice, load_yaml
from suspension.sim.physics import FRICTION_RANGE
from suspension.sim.scene import PAYLOAD_RANGE, PAYLOAD_X_RANGE, SERVO_GAIN_SCALE_RANGE
from suspension.sim.terrain import APPROACH_RANGE, EDGE_RADIUS_RANGE, FACE_YAW_RANGE
from suspension.task.perception import PRESETS as PERCEPTION_PRESETS
from suspension.task.scenario import Scenario
from suspension.task.terrains import FAMILIES, draw_family
from suspension.task.terrains import get as terrain_entry

WORLD_STREAM = 0x776F726C
"""The world generator's stream constant (ASCII ``worl``): ``SeedSequence([seed, WORLD_STREAM])``."""
TERRAIN_STREAM = 0x74657272
"""The terrain family's parameters' stream constant (ASCII ``terr``): ``SeedSequence([seed, TERRAIN_STREAM])``."""

RANGES: dict[str, tuple[tuple[float, float], str]] = {
    "friction": (FRICTION_RANGE, ""),
    "payload_kg": (PAYLOAD_RANGE, "kg"),
    "payload_x": (PAYLOAD_X_RANGE, "m"),
    "approach": (APPROACH_RANGE, "m"),
    "face_yaw_deg": (FACE_YAW_RANGE, "deg"),
    "edge_radius": (EDGE_RADIUS_RANGE, "m"),
    "servo_gain_scale": (SERVO_GAIN_SCALE_RANGE, ""),
    "imu_mount_deg": (IMU_MOUNT_RANGE, "deg"),
}
"""Each randomised quantity's allowed range (the Scenario field's own) and unit."""

_DRAWS = 12
"""Uniform draws per world (the module docstring's layout)."""


@dataclass(frozen=True)
class Range:
    """A closed interval a quantity is drawn from, uniformly."""

    low: float
    """Smallest value."""
    high: float
    """Largest value (at least ``low``)."""

    def __post_init__(self) -> None:
        for end, v in (("low", self.low), ("high", self.high)):
            if not _is_number(v) or not math.isfinite(v):
                raise SettingsError(f"range {end}={v!r} must be a finite number")
        if self.low > self.high:
            raise SettingsError(f"range low {self.low!r} is above its high {self.high!r}")

    @classmethod
    def parse(cls, key: str, value: object) -> Range:
        """A range from a YAML value ``[low, high]``, checked against ``key``'s allowed range (errors name it).

        Args:
            key: The protocol key (one of :data:`RANGES`).
            value: ``[low, high]`` (a list or tuple of two numbers) or a :class:`Range`.
        """
        (lo_ok, hi_ok), unit = RANGES[key]
        u = f" {unit}" if unit else ""
        if isinstance(value, Range):
            pair: tuple[object, ...] = (value.low, value.high)
        elif isinstance(value, (list, tuple)) and len(value) == 2:
            pair = tuple(value)
        else:
            raise SettingsError(f"{key}={value!r} must be a range [low, high] (allowed {lo_ok:g} to {hi_ok:g}{u})")
        low, high = pair
        for end, v in (("low", low), ("high", high)):
            if not _is_number(v) or not math.isfinite(float(v)):  # type: ignore[arg-type]
                raise SettingsError(f"{key}: {end}={v!r} must be a finite number")
        lo, hi = float(low), float(high)  # type: ignore[arg-type]
        if lo > hi:
            raise SettingsError(f"{key}=[{lo:g}, {hi:g}] is inverted: low must not exceed high")
        if lo < lo_ok or hi > hi_ok:
            raise SettingsError(f"{key}=[{lo:g}, {hi:g}] is out of range: allowed {lo_ok:g} to {hi_ok:g}{u}")
        return cls(lo, hi)

    def at(self, u: float) -> float:
        """The value at fraction ``u`` in [0, 1) of the interval: ``low + u (high - low)``."""
        return self.low + u * (self.high - self.low)

    def text(self, scale: float = 1.0) -> str:
        """``low-high`` (``low..high`` when either end is negative), in units of ``1 / scale``."""
        lo, hi = self.low * scale, self.high * scale
        sep = ".." if lo < 0 or hi < 0 else "-"
        return f"{lo:g}{sep}{hi:g}"


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class Protocol:
    """How an episode seed draws its world (ranges: ``None`` keeps the base scenario's value)."""

    name: str
    """The protocol's name (a packaged protocol's file is ``protocols/<name>.yaml``)."""
    description: str = ""
    """One sentence: what the protocol stands for."""
    perception: str = "ideal"
    """Terrain perception of every episode (:data:`suspension.task.sensors.PRESETS`)."""
    friction: Range | None = None
    """Wheel-terrain sliding friction coefficient."""
    payload_kg: Range | None = None
    """Payload mass on the chassis, kg."""
    payload_x: Range | None = None
    """Payload's fore-aft position on the chassis, m (+ forward)."""
    approach: Range | None = None
    """Run-up: front axle to the face at the start, m."""
    face_yaw_deg: Range | None = None
    """The step face's yaw to the path, deg (step terrain only)."""
    edge_radius: Range | None = None
    """Rounding radius of the step's top edge, m (step terrain only; cut to the step height)."""
    servo_gain_scale: Range | None = None
    """Multiplier on a link servo's P/I/D gains, drawn for each of the four links independently."""
    imu_mount_deg: Range | None = None
    """IMU mount misalignment, deg, drawn for pitch and for roll independently."""
    terrains: tuple[str, ...] | None = None
    """Terrain families the episodes cycle through (:data:`suspension.task.terrains.FAMILIES`), each world's
    parameters drawn from the family's ranges; ``None`` keeps the base scenario's terrain."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise SettingsError(f"protocol name={self.name!r} must be a non-empty string")
        where = f"protocol {self.name}"
        if not isinstance(self.description, str):
            raise SettingsError(f"{where}: description={self.description!r} must be a string")
        try:
            check_choice("perception", self.perception, PERCEPTION_PRESETS)
            for key in RANGES:
                value = getattr(self, key)
                if value is not None:
                    # YAML gives [low, high] lists: keep them as validated Ranges (frozen, so set through object).
                    object.__setattr__(self, key, Range.parse(key, value))
            if self.terrains is not None:
                if isinstance(self.terrains, str) or not isinstance(self.terrains, list | tuple) or not self.terrains:
                    raise SettingsError(f"terrains={self.terrains!r} must be a non-empty list of terrain families")
                for name in self.terrains:
                    check_choice("terrain family", name, FAMILIES)
                if len(set(self.terrains)) != len(self.terrains):
                    raise SettingsError(f"terrains={list(self.terrains)!r} names a family twice")
                object.__setattr__(self, "terrains", tuple(self.terrains))
        except SettingsError as e:
            raise SettingsError(f"{where}: {e}") from None

    @property
    def randomised(self) -> tuple[str, ...]:
        """The keys this protocol draws (in :data:`RANGES` order; ``terrain`` last when it draws terrain families)."""
        keys = tuple(k for k in RANGES if getattr(self, k) is not None)
        return (*keys, "terrain") if self.terrains is not None else keys

    def restricted(self, families: tuple[str, ...]) -> Protocol:
        """This protocol drawing only ``families`` (in its own order), e.g. for ``--terrain step,ditch``.

        Raises:
            SettingsError: If the protocol draws no terrain families, or one of ``families`` is not among them.
        """
        if self.terrains is None:
            raise SettingsError(f"protocol {self.name} draws no terrain families: --terrain needs --protocol terrain")
        for name in families:
            check_choice(f"terrain family of protocol {self.name}", name, self.terrains)
        return dataclasses.replace(self, terrains=tuple(n for n in self.terrains if n in families))

    def family(self, seed: int) -> str | None:
        """The terrain family of episode ``seed``: the families in turn (``seed`` modulo their count), or None."""
        return None if self.terrains is None else self.terrains[int(seed) % len(self.terrains)]

    def world(self, base: Scenario, seed: int) -> Scenario:
        """The world of episode ``seed``: ``base`` with each randomised field drawn (module docstring).

        Args:
            base: The scenario the protocol varies (its other fields are kept).
            seed: The episode seed (a non-negative integer); the world depends on it only.

        Returns:
            ``base`` itself when the protocol randomises nothing and keeps its perception
            (the ``paper`` protocol), else a new scenario.
        """
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise SettingsError(f"world seed={seed!r} must be a non-negative integer")
        if not self.randomised and base.perception == self.perception:
            return base
        u = np.random.default_rng(np.random.SeedSequence([int(seed), WORLD_STREAM])).random(_DRAWS).tolist()
        change: dict[str, Any] = {"perception": self.perception}
        if self.friction is not None:
            change["friction"] = self.friction.at(u[0])
        if self.payload_kg is not None:
            change["payload_kg"] = self.payload_kg.at(u[1])
        if self.payload_x is not None:
            change["payload_x"] = self.payload_x.at(u[2])
        if self.approach is not None:
            change["approach"] = self.approach.at(u[3])
        terrain, height = base.terrain, base.step_height
        family = self.family(seed)
        if family is not None:
            rng = np.random.default_rng(np.random.SeedSequence([int(seed), TERRAIN_STREAM]))
            height, params = draw_family(family, rng)
            terrain = family
            change.update(terrain=family, step_height=height, terrain_params=params, face_yaw_deg=0.0, edge_radius=0.0)
        if terrain_entry(terrain).shapes_face and height > 0.0:
            if self.face_yaw_deg is not None:
                change["face_yaw_deg"] = self.face_yaw_deg.at(u[4])
            if self.edge_radius is not None:
                change["edge_radius"] = min(self.edge_radius.at(u[5]), height)
        if self.servo_gain_scale is not None:
            r = self.servo_gain_scale
            change["servo_gain_scale"] = (r.at(u[6]), r.at(u[7]), r.at(u[8]), r.at(u[9]))
        if self.imu_mount_deg is not None:
            change["imu_mount_deg"] = (self.imu_mount_deg.at(u[10]), self.imu_mount_deg.at(u[11]))
        return dataclasses.replace(base, **change)

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly: the YAML's keys, each range as ``[low, high]`` or ``None``."""
        out: dict[str, Any] = {"name": self.name, "description": self.description, "perception": self.perception}
        for key in RANGES:
            r = getattr(self, key)
            out[key] = None if r is None else [r.low, r.high]
        if self.terrains is not None:
            out["terrains"] = list(self.terrains)
        return out

    def lines(self) -> list[str]:
        """Caption lines, e.g. ``protocol field: friction 0.6-1, payload 0-10 kg at -0.2..0.2 m, ...``."""
        parts = []
        if self.friction is not None:
            parts.append(f"friction {self.friction.text()}")
        if self.payload_kg is not None:
            at = f" at {self.payload_x.text()} m" if self.payload_x is not None else ""
            parts.append(f"payload {self.payload_kg.text()} kg{at}")
        elif self.payload_x is not None:
            parts.append(f"payload at {self.payload_x.text()} m")
        if self.approach is not None:
            parts.append(f"approach {self.approach.text()} m")
        if self.face_yaw_deg is not None:
            parts.append(f"face yaw {self.face_yaw_deg.text()} deg")
        if self.edge_radius is not None:
            parts.append(f"edge radius {self.edge_radius.text(1000.0)} mm")
        if self.servo_gain_scale is not None:
            parts.append(f"servo gains x{self.servo_gain_scale.text()} per link")
        if self.imu_mount_deg is not None:
            parts.append(f"imu mount {self.imu_mount_deg.text()} deg pitch and roll")
        if self.terrains is not None:
            parts.append(f"terrain families {', '.join(self.terrains)} in turn (ranges: suspension.task.terrains)")
        drawn = ", ".join(parts) + " (uniform, drawn per episode seed)" if parts else "nothing drawn"
        return [f"protocol {self.name}: {drawn}; terrain perception {self.perception}"]


def _packaged() -> dict[str, Path]:
    root = Path(str(resources.files("suspension.task") / "protocols"))
    return {p.stem: p for p in sorted(root.glob("*.yaml"))}


def available() -> list[str]:
    """The packaged protocols' names, ``paper`` first."""
    return sorted(_packaged(), key=lambda n: (n != "paper", n))


def load(name: str) -> Protocol:
    """A packaged protocol by name, or a protocol YAML file by path.

    Raises:
        SettingsError: If ``name`` is neither, or the file is invalid (the key named).
    """
    packaged = _packaged()
    if name in packaged:
        path = packaged[name]
    else:
        path = Path(name)
        if path.suffix not in (".yaml", ".yml") or not path.is_file():
            raise SettingsError(
                f"protocol={name!r} is not valid: choose one of {', '.join(available())} or a path to a YAML file"
            )
    try:
        protocol = load_yaml(Protocol, path)
    except SettingsError as e:
        msg = str(e)
        raise SettingsError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None
    except (TypeError, ValueError, yaml.YAMLError) as e:  # not YAML, or not a mapping of the protocol's keys
        raise SettingsError(f"{path}: {e}") from None
    return protocol
