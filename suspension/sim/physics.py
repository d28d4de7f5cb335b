"""Physics, contact, actuator and sensing settings: the one place they are named.

Every number that shapes the plant (timestep, contact softness, friction, the
servo and drive gains, the passive spring) is a field of
:class:`PhysicsSettings`. The scene builder writes them into the MJCF before
compiling, and every results table prints them, so two controllers are only
ever compared on one plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from suspension.settings import check_choice, check_range

INTEGRATORS = ("implicitfast", "implicit", "euler", "rk4")
CONES = ("elliptic", "pyramidal")
FRICTION_RANGE = (0.05, 3.0)
"""Allowed sliding friction coefficient."""


@dataclass(frozen=True)
class PhysicsSettings:
    """The plant: solver, contact, actuation and sensing rates."""

    timestep: float = 0.0025
    """Physics timestep in seconds (400 Hz: 8 substeps per 50 Hz control period, 2 per 200 Hz IMU sample)."""

    integrator: str = "implicitfast"
    """MuJoCo integrator; implicitfast integrates the servo and drive damping implicitly."""

    cone: str = "elliptic"
    """Friction cone: elliptic is the physically faithful one."""

    friction: float = 1.0
    """Sliding friction coefficient between wheels and terrain (MuJoCo uses the larger of the pair)."""

    torsional_friction: float = 0.005
    """Torsional friction coefficient (m) of every contact."""

    rolling_friction: float = 0.0001
    """Rolling friction coefficient (m) of every contact."""

    contact_timeconst: float = 0.005
    """Contact solref time constant in seconds; softer contact climbs a vertical face more easily."""

    contact_dampratio: float = 1.0
    """Contact solref damping ratio."""

    contact_solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    """Contact solimp (dmin, dmax, width, midpoint, power)."""

    closure_timeconst: float = 0.005
    """Time constant of the five-bar closure equality; MuJoCo's floor is twice the timestep."""

    servo_kp: float = 1100.0
    """Control-link servo proportional gain, N m/rad (the paper's P)."""

    servo_ki: float = 200.0
    """Control-link servo integral gain, N m/(rad s) (the paper's I), applied at the control rate."""

    servo_kd: float = 100.0
    """Control-link servo derivative gain, N m s/rad (the paper's D)."""

    servo_torque_limit: float = 100.0
    """Control-link servo effort limit, N m."""

    servo_integral_limit: float = 30.0
    """Anti-windup clamp on the servo's integral torque, N m."""

    wheel_kv: float = 20.0
    """Wheel drive velocity gain, N m s/rad."""

    wheel_torque_limit: float = 30.0
    """Wheel drive torque limit, N m."""

    spring_rate: float = 50.0
    """Passive torsion spring rate at each control-link hinge, N m/rad (see benchmarks/spring_rate.py)."""

    spring_damping: float = 5.0
    """Passive damping at each control-link hinge, N m s/rad."""

    control_hz: float = 50.0
    """Control loop rate, Hz (the paper's 50 Hz)."""

    imu_hz: float = 200.0
    """IMU sample rate, Hz; must divide the physics rate and be a multiple of the control rate."""

    closure_tolerance: float = 0.005
    """Closure violation (m) beyond which the simulation is declared diverged."""

    def __post_init__(self) -> None:
        check_range("timestep", self.timestep, 1e-4, 0.01, unit="s")
        check_choice("integrator", self.integrator, INTEGRATORS)
        check_choice("cone", self.cone, CONES)
        check_range("friction", self.friction, *FRICTION_RANGE)
        check_range("torsional_friction", self.torsional_friction, 0.0, 0.1, unit="m")
        check_range("rolling_friction", self.rolling_friction, 0.0, 0.01, unit="m")
        check_range("contact_timeconst", self.contact_timeconst, 2 * self.timestep, 0.1, unit="s")
        check_range("contact_dampratio", self.contact_dampratio, 0.1, 5.0)
        if len(self.contact_solimp) != 5:
            raise ValueError(f"contact_solimp={self.contact_solimp!r} must have 5 values")
        check_range("closure_timeconst", self.closure_timeconst, 2 * self.timestep, 0.05, unit="s")
        check_range("servo_kp", self.servo_kp, 0.0, 1e5, unit="N m/rad")
        check_range("servo_ki", self.servo_ki, 0.0, 1e5, unit="N m/(rad s)")
        check_range("servo_kd", self.servo_kd, 0.0, 1e4, unit="N m s/rad")
        check_range("servo_torque_limit", self.servo_torque_limit, 1.0, 1e4, unit="N m")
        check_range("servo_integral_limit", self.servo_integral_limit, 0.0, 1e4, unit="N m")
        check_range("wheel_kv", self.wheel_kv, 0.1, 1e3, unit="N m s/rad")
        check_range("wheel_torque_limit", self.wheel_torque_limit, 0.1, 1e3, unit="N m")
        check_range("spring_rate", self.spring_rate, 0.0, 1e4, unit="N m/rad")
        check_range("spring_damping", self.spring_damping, 0.0, 1e3, unit="N m s/rad")
        check_range("control_hz", self.control_hz, 1.0, 1000.0, unit="Hz")
        check_range("imu_hz", self.imu_hz, self.control_hz, 1.0 / self.timestep, unit="Hz")
        check_range("closure_tolerance", self.closure_tolerance, 1e-4, 0.1, unit="m")
        for name, ratio in (
            ("1/(timestep*control_hz)", 1.0 / (self.timestep * self.control_hz)),
            ("imu_hz/control_hz", self.imu_hz / self.control_hz),
            ("1/(timestep*imu_hz)", 1.0 / (self.timestep * self.imu_hz)),
        ):
            if abs(ratio - round(ratio)) > 1e-9:
                raise ValueError(f"{name}={ratio:g} must be a whole number")

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return round(1.0 / (self.timestep * self.control_hz))

    @property
    def imu_per_control(self) -> int:
        """IMU samples per control period."""
        return round(self.imu_hz / self.control_hz)

    @property
    def control_dt(self) -> float:
        """Control period in seconds."""
        return 1.0 / self.control_hz


def degrees(x: float) -> float:
    """Radians to degrees (named so call sites read as units)."""
    return math.degrees(x)
