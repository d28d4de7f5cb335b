"""Compile the rover scene: rover MJCF + ground + terrain, with the plant's settings.

The robot (``assets/rover.xml``) and the flat scene (``assets/scene.xml``) are
package data. :func:`build_spec` loads them with :class:`mujoco.MjSpec`, writes
every :class:`~suspension.sim.physics.PhysicsSettings` field into the spec, adds
the terrain and an optional payload, and leaves compilation to the caller.
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

import mujoco

from suspension.settings import SettingsError, check_choice, check_range
from suspension.sim.physics import PhysicsSettings
from suspension.sim.terrain import Terrain

ROVERS = ("fivebar", "rocker-bogie")
"""``fivebar``: the paper's closed-chain suspension. ``rocker-bogie``: the passive comparison."""
SCENES = {"fivebar": "scene.xml", "rocker-bogie": "scene_rocker_bogie.xml"}
ACTUATIONS = ("servo", "passive")
"""``servo``: position servos on the control links. ``passive``: torsion springs, servos off."""

LINK_JOINTS = ("link_rear_left", "link_rear_right", "link_front_left", "link_front_right")
"""Control-link hinges in the paper's action order (a0..a3)."""

SERVOS = ("servo_rear_left", "servo_rear_right", "servo_front_left", "servo_front_right")
WHEELS = (
    "wheel_front_left",
    "wheel_middle_left",
    "wheel_rear_left",
    "wheel_front_right",
    "wheel_middle_right",
    "wheel_rear_right",
)
DRIVES = tuple(w.replace("wheel_", "drive_") for w in WHEELS)
WHEEL_RADIUS = 0.15
PAYLOAD_RANGE = (0.0, 30.0)
PAYLOAD_X_RANGE = (-0.2, 0.2)
"""Allowed fore-aft position of the payload's centre on the chassis, m: its 0.30 m box stays on the 0.736 m deck."""
SERVO_GAIN_SCALE_RANGE = (0.5, 2.0)
"""Allowed per-link multiplier on the servo's P/I/D gains."""
DEFAULT_SERVO_GAIN_SCALE = (1.0, 1.0, 1.0, 1.0)
"""The nominal servos: every link's gains as in :class:`~suspension.sim.physics.PhysicsSettings`."""


def check_servo_gain_scale(scale: tuple[float, ...]) -> None:
    """Raise :class:`~suspension.settings.SettingsError` unless ``scale`` is four multipliers in range."""
    if not isinstance(scale, tuple) or len(scale) != len(SERVOS):
        raise SettingsError(
            f"servo gain scale={scale!r} must be {len(SERVOS)} values, one per link ({', '.join(SERVOS)})"
        )
    for name, k in zip(SERVOS, scale, strict=True):
        check_range(f"servo gain scale of {name}", k, *SERVO_GAIN_SCALE_RANGE)


def asset_path(name: str) -> Path:
    """Path of an MJCF asset shipped with the package."""
    return Path(str(resources.files("suspension.sim") / "assets" / name))


def rest_front_axle_x() -> float:
    """World x of the front wheel axle in the ``home`` keyframe."""
    model = mujoco.MjModel.from_xml_path(str(asset_path("rover.xml")))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    return float(data.body("wheel_front_left").xpos[0])


_FRONT_AXLE_X: float | None = None


def front_axle_x() -> float:
    """Cached :func:`rest_front_axle_x`."""
    global _FRONT_AXLE_X
    if _FRONT_AXLE_X is None:
        _FRONT_AXLE_X = rest_front_axle_x()
    return _FRONT_AXLE_X


@functools.cache
def _scene_spec(rover: str) -> mujoco.MjSpec:
    """The rover's shipped scene as parsed from its MJCF, once per process (callers edit a copy).

    Parsing the file costs about 20 times a copy, and every loop (every env reset) builds a model.
    """
    return mujoco.MjSpec.from_file(str(asset_path(SCENES[rover])))


def build_spec(
    terrain: Terrain | None = None,
    physics: PhysicsSettings | None = None,
    *,
    actuation: str = "servo",
    payload_kg: float = 0.0,
    rover: str = "fivebar",
    payload_x: float = 0.0,
    servo_gain_scale: tuple[float, float, float, float] = DEFAULT_SERVO_GAIN_SCALE,
) -> mujoco.MjSpec:
    """The scene spec with terrain, payload and every physics setting applied.

    Args:
        terrain: Terrain to add (``None``: flat ground).
        physics: Plant settings (defaults if ``None``).
        actuation: ``"servo"`` or ``"passive"``.
        payload_kg: Extra mass on top of the chassis, kg.
        rover: ``"fivebar"`` or ``"rocker-bogie"`` (passive only).
        payload_x: Fore-aft position of the payload's centre on the chassis, m (+ forward).
        servo_gain_scale: Per-link multiplier on the servos' P and D gains (paper order; the I
            term is applied by :class:`~suspension.sim.rover.RoverSim`).
    """
    physics = physics or PhysicsSettings()
    check_choice("rover", rover, ROVERS)
    check_choice("actuation", actuation, ACTUATIONS)
    check_range("payload", payload_kg, *PAYLOAD_RANGE, unit="kg")
    check_range("payload x", payload_x, *PAYLOAD_X_RANGE, unit="m")
    check_servo_gain_scale(servo_gain_scale)
    if rover == "rocker-bogie" and actuation != "passive":
        raise ValueError("the rocker-bogie has no actuated links: only passive actuation applies")
    spec = _scene_spec(rover).copy()

    spec.option.timestep = physics.timestep
    spec.option.integrator = {
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[physics.integrator]
    spec.option.cone = {
        "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC,
        "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
    }[physics.cone]

    if terrain is not None:
        terrain.add_to(spec, front_axle_x())
        if terrain.start_height:
            home = spec.key("home")
            qpos = list(home.qpos)
            qpos[2] += terrain.start_height
            home.qpos = qpos
    # Contact settings go on every geom, terrain included, so no pair mixes two values.
    friction = (physics.friction, physics.torsional_friction, physics.rolling_friction)
    solref = [physics.contact_timeconst, physics.contact_dampratio]
    for geom in spec.geoms:
        geom.friction = list(friction)
        geom.solref = solref
        geom.solimp = list(physics.contact_solimp)
    for eq in spec.equalities:
        eq.solref = [physics.closure_timeconst, 1.0]

    servo_on = actuation == "servo"
    for name, scale in zip(SERVOS, servo_gain_scale, strict=True) if rover == "fivebar" else ():
        act = spec.actuator(name)
        # A unit's gains scatter about the nominal ones (motor constant, gearing, temperature): scale each link's.
        kp = physics.servo_kp * scale if servo_on else 0.0
        kd = physics.servo_kd * scale if servo_on else 0.0
        act.gainprm[0] = kp
        act.biasprm[1] = -kp
        act.biasprm[2] = -kd
        act.forcerange = [-physics.servo_torque_limit, physics.servo_torque_limit]
    for name in LINK_JOINTS if rover == "fivebar" else ():
        joint = spec.joint(name)
        # MuJoCo 4 stores stiffness and damping as polynomial coefficients: set the linear term.
        if not servo_on:
            joint.stiffness = [physics.spring_rate, 0.0, 0.0]
            joint.damping = [physics.spring_damping, 0.0, 0.0]
    for name in DRIVES:
        act = spec.actuator(name)
        act.gainprm[0] = physics.wheel_kv
        act.biasprm[2] = -physics.wheel_kv
        act.forcerange = [-physics.wheel_torque_limit, physics.wheel_torque_limit]

    if payload_kg > 0.0:
        chassis = spec.body("chassis")
        payload = chassis.add_body()
        payload.name = "payload"
        payload.pos = [payload_x, 0.0, 0.115]
        geom = payload.add_geom()
        geom.name = "payload"
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = [0.15, 0.12, 0.03]
        geom.mass = payload_kg
        geom.contype = 0
        geom.conaffinity = 0
        geom.rgba = [0.3, 0.6, 0.3, 1.0]

    return spec


def build_model(
    terrain: Terrain | None = None,
    physics: PhysicsSettings | None = None,
    *,
    actuation: str = "servo",
    payload_kg: float = 0.0,
    rover: str = "fivebar",
    payload_x: float = 0.0,
    servo_gain_scale: tuple[float, float, float, float] = DEFAULT_SERVO_GAIN_SCALE,
) -> mujoco.MjModel:
    """Compile :func:`build_spec`'s scene into an :class:`mujoco.MjModel`."""
    spec = build_spec(
        terrain,
        physics,
        actuation=actuation,
        payload_kg=payload_kg,
        rover=rover,
        payload_x=payload_x,
        servo_gain_scale=servo_gain_scale,
    )
    return spec.compile()
