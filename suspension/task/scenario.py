"""A scenario: the terrain, the plant and the conditions an episode runs under.

A :class:`Scenario` is a value (frozen, hashable): the same scenario and episode
seed give the same world bit for bit. Its ``terrain`` names an entry of the
terrain registry (:mod:`suspension.task.terrains`), which builds the terrain for
an episode seed; everything else is the plant (:class:`PhysicsSettings`, with
the friction and spring rate given here), the payload, the sensing (IMU noise
preset, attitude estimator) and the episode's time limit.

The world fields (``payload_x``, ``face_yaw_deg``, ``edge_radius``,
``servo_gain_scale``, ``imu_mount_deg``) default to the paper's world (a
centred payload, a square sharp-edged step, nominal servos, an aligned IMU),
which builds exactly today's model; a protocol
(:mod:`suspension.task.protocol`) draws them per episode seed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from suspension.estimation.factory import DEFAULT_ESTIMATOR, ESTIMATORS
from suspension.estimation.imu import IMU_MOUNT_RANGE, PRESETS
from suspension.settings import SettingsError, check_choice, check_range, to_dict
from suspension.sim.physics import PhysicsSettings
from suspension.sim.rover import SPEED_RANGE
from suspension.sim.scene import (
    DEFAULT_SERVO_GAIN_SCALE,
    PAYLOAD_RANGE,
    PAYLOAD_X_RANGE,
    ROVERS,
    check_servo_gain_scale,
    front_axle_x,
)
from suspension.sim.terrain import (
    APPROACH_RANGE,
    EDGE_RADIUS_RANGE,
    FACE_YAW_RANGE,
    ROUGHNESS_RANGE,
    STEP_HEIGHT_RANGE,
    Terrain,
)
from suspension.task.faults import LINK_KINDS, Fault, as_faults
from suspension.task.perception import PRESETS as PERCEPTION_PRESETS
from suspension.task.rules import PAPER_STEPS
from suspension.task.terrains import get as terrain_entry


@dataclass(frozen=True)
class Scenario:
    """Everything but the controller that decides an episode's outcome."""

    terrain: str = "step"
    """Terrain kind, a name of the terrain registry (:func:`suspension.task.terrains.available`)."""
    step_height: float = 0.32
    """Step height, m (0 is flat ground); for ``drop`` the drop, for ``steps`` the largest change."""
    roughness: float = 0.03
    """RMS height of ``rough`` ground, m."""
    rover: str = "fivebar"
    """Rover: ``fivebar`` (the paper's) or ``rocker-bogie`` (passive comparison)."""
    approach: float = 3.0
    """Distance from the front axle to the step's face at the start, m."""
    speed: float = 0.7
    """Commanded forward speed, m/s."""
    friction: float = 1.0
    """Wheel-terrain sliding friction coefficient."""
    payload_kg: float = 0.0
    """Extra mass on top of the chassis, kg."""
    imu_noise: str = "bmi088"
    """IMU noise preset."""
    estimator: str = DEFAULT_ESTIMATOR
    """Attitude estimator that turns the IMU into what controllers see."""
    perception: str = "ideal"
    """Terrain perception: ``ideal`` (the map's exact distance and height, the paper's assumption),
    ``lidar`` or ``stereo`` (a simulated scan line with wheel odometry, :mod:`suspension.task.perception`)."""
    spring_rate: float = PhysicsSettings.spring_rate
    """Passive torsion spring rate, N m/rad (only the passive suspension uses it)."""
    seed: int = 0
    """Seed of the first episode; episode i uses seed + i."""
    time_limit: float | None = None
    """Episode time limit, s; default: the approach at the commanded speed plus the paper's 430 steps."""
    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    """The rest of the plant (its friction and spring rate are replaced by the fields above)."""
    payload_x: float = 0.0
    """Fore-aft position of the payload's centre on the chassis, m (+ forward; no effect without a payload)."""
    face_yaw_deg: float = 0.0
    """The step's face rotated about z relative to the path, deg (0: square; positive: left wheels meet it first)."""
    edge_radius: float = 0.0
    """Rounding radius of the step's top edge, m (0: the sharp edge; at most the step height)."""
    servo_gain_scale: tuple[float, float, float, float] = DEFAULT_SERVO_GAIN_SCALE
    """Per-link multiplier on the link servos' P/I/D gains, paper order (rear left/right, front left/right)."""
    imu_mount_deg: tuple[float, float] = (0.0, 0.0)
    """The IMU mount's (pitch, roll) misalignment, deg: readings are rotated by it before the noise."""
    faults: tuple[Fault, ...] = ()
    """Faults injected into the closed loop (:mod:`suspension.task.faults`); none by default."""
    terrain_params: tuple[tuple[str, Any], ...] = ()
    """A terrain family's drawn parameters beyond the step height, ``(name, value)`` pairs sorted by name (the
    terrain protocol draws them, :data:`suspension.task.terrains.FAMILIES`); empty: the terrain's defaults."""

    def __post_init__(self) -> None:
        terrain_entry(self.terrain)
        check_choice("rover", self.rover, ROVERS)
        check_range("step height", self.step_height, *STEP_HEIGHT_RANGE, unit="m")
        check_range("roughness", self.roughness, *ROUGHNESS_RANGE, unit="m")
        if self.terrain == "steps" and self.step_height == 0.0:
            raise SettingsError("the steps terrain needs a step height above 0 m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_range("speed", self.speed, *SPEED_RANGE, unit="m/s")
        check_range("payload", self.payload_kg, *PAYLOAD_RANGE, unit="kg")
        check_choice("imu noise", self.imu_noise, PRESETS)
        check_choice("estimator", self.estimator, ESTIMATORS)
        check_choice("perception", self.perception, PERCEPTION_PRESETS)
        check_range("seed", self.seed, 0, 2**31 - 1)
        if self.time_limit is not None:
            check_range("time limit", self.time_limit, 0.1, 600.0, unit="s")
        check_range("payload x", self.payload_x, *PAYLOAD_X_RANGE, unit="m")
        check_range("face yaw", self.face_yaw_deg, *FACE_YAW_RANGE, unit="deg")
        check_range("edge radius", self.edge_radius, *EDGE_RADIUS_RANGE, unit="m")
        if (self.face_yaw_deg != 0.0 or self.edge_radius != 0.0) and not terrain_entry(self.terrain).shapes_face:
            raise SettingsError(
                f"face yaw and edge radius shape the step terrain only, not {self.terrain!r} "
                f"(got face yaw {self.face_yaw_deg!r} deg, edge radius {self.edge_radius!r} m)"
            )
        if self.edge_radius > self.step_height:
            raise SettingsError(
                f"edge radius={self.edge_radius!r} is out of range: at most the step height {self.step_height:g} m"
            )
        check_servo_gain_scale(self.servo_gain_scale)
        if not isinstance(self.imu_mount_deg, tuple) or len(self.imu_mount_deg) != 2:
            raise SettingsError(f"imu mount={self.imu_mount_deg!r} must be two angles, (pitch, roll) in deg")
        check_range("imu mount pitch", self.imu_mount_deg[0], *IMU_MOUNT_RANGE, unit="deg")
        check_range("imu mount roll", self.imu_mount_deg[1], *IMU_MOUNT_RANGE, unit="deg")
        # Validates friction and spring rate with the plant's own ranges.
        self.plant()
        if self.terrain_params:
            # A JSON scenario gives them as lists: make them hashable tuples, then let the terrain check them.
            object.__setattr__(self, "terrain_params", tuple((str(k), _frozen(v)) for k, v in self.terrain_params))
            self.build_terrain()
        if self.faults:
            self._check_faults()

    def _check_faults(self) -> None:
        # A JSON scenario gives its faults as mappings: make them faults (the field stays a hashable tuple).
        object.__setattr__(self, "faults", as_faults(self.faults))
        if self.rover != "fivebar" and any(f.kind in LINK_KINDS for f in self.faults):
            raise SettingsError(f"the {self.rover} rover has no control links: link faults need the fivebar rover")
        if any(f.trigger == "distance" for f in self.faults) and not self.build_terrain().faces(front_axle_x()):
            raise SettingsError(f"the {self.terrain} terrain has no face: give fault triggers as a time (t=SECONDS)")

    def plant(self) -> PhysicsSettings:
        """The effective plant settings."""
        return dataclasses.replace(self.physics, friction=self.friction, spring_rate=self.spring_rate)

    def build_terrain(self, seed: int | None = None) -> Terrain:
        """The scenario's terrain; seeded kinds (steps, rough) draw theirs from the episode seed."""
        return terrain_entry(self.terrain).build(self, self.seed if seed is None else seed)

    def caption(self) -> str:
        """The terrain in a few words, for a table's caption."""
        return terrain_entry(self.terrain).caption(self)

    def limit(self) -> float:
        """The episode time limit, s."""
        if self.time_limit is not None:
            return self.time_limit
        # Time to drive to the last face (or the end of rough ground) plus the paper's 430 steps.
        course = self.build_terrain().finish_x(front_axle_x()) - front_axle_x()
        return course / self.speed + PAPER_STEPS / self.physics.control_hz

    def world_lines(self) -> list[str]:
        """The world fields that differ from the paper's world, as one caption line (none when all are default)."""
        default = WORLD_DEFAULTS
        parts = []
        if self.payload_x != default["payload_x"]:
            parts.append(f"payload at x {self.payload_x:+.3f} m")
        if self.face_yaw_deg != default["face_yaw_deg"]:
            parts.append(f"face yaw {self.face_yaw_deg:+.2f} deg")
        if self.edge_radius != default["edge_radius"]:
            parts.append(f"edge radius {self.edge_radius * 1000:.1f} mm")
        if self.servo_gain_scale != default["servo_gain_scale"]:
            parts.append("servo gain scale " + "/".join(f"{k:.3f}" for k in self.servo_gain_scale))
        if self.imu_mount_deg != default["imu_mount_deg"]:
            parts.append(f"imu mount pitch {self.imu_mount_deg[0]:+.2f} roll {self.imu_mount_deg[1]:+.2f} deg")
        return ["world: " + ", ".join(parts)] if parts else []

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description, with every effective physics setting."""
        out = to_dict(self)
        out["physics"] = to_dict(self.plant())
        out["time_limit"] = self.limit()
        return out


def _frozen(v: Any) -> Any:
    """Lists (from JSON) as tuples, recursively, so that the scenario stays hashable."""
    return tuple(_frozen(x) for x in v) if isinstance(v, list | tuple) else v


WORLD_FIELDS = ("payload_x", "face_yaw_deg", "edge_radius", "servo_gain_scale", "imu_mount_deg")
"""The scenario's world fields beyond the plant and payload mass (see the module docstring)."""
WORLD_DEFAULTS: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(Scenario) if f.name in WORLD_FIELDS}
"""Their defaults: the paper's world."""
