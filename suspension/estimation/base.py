"""The estimator interface: IMU samples in, pitch and roll (with rates) out."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from suspension.types import Array


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading in the chassis frame."""

    gyro: Array
    """Angular velocity, rad/s, chassis frame (x forward, y left, z up)."""
    accel: Array
    """Specific force, m/s^2, chassis frame (reads +g on z when level and still)."""
    dt: float
    """Time since the previous sample, s."""


@dataclass(frozen=True)
class Estimate:
    """An attitude estimate."""

    pitch: float
    """Pitch, rad, nose-up positive."""
    roll: float
    """Roll, rad, left-side-up positive."""
    pitch_rate: float
    """Pitch rate, rad/s, nose-up positive."""
    roll_rate: float
    """Roll rate, rad/s."""
    covariance: Array = field(default_factory=lambda: np.zeros((2, 2)))
    """Covariance of (pitch, roll), rad^2 (zeros where the estimator keeps none)."""


@runtime_checkable
class Estimator(Protocol):
    """Turns a stream of IMU samples into attitude estimates."""

    name: str

    def reset(self, *, seed: int | None = None) -> None:
        """Forget the past; a seed fixes any randomness."""
        ...

    def update(self, sample: ImuSample) -> Estimate:
        """Take one sample and return the current estimate."""
        ...


def euler_rates(gyro: Array, pitch: float, roll: float) -> tuple[float, float]:
    """(pitch rate nose-up, roll rate) from body rates, for Z-Y-X Euler angles.

    With the standard pitch ``theta_s = -pitch``:
    ``roll_dot = wx + sin(roll) tan(theta_s) wy + cos(roll) tan(theta_s) wz`` and
    ``theta_s_dot = cos(roll) wy - sin(roll) wz``.
    """
    wx, wy, wz = float(gyro[0]), float(gyro[1]), float(gyro[2])
    ts = -pitch
    sr, cr = math.sin(roll), math.cos(roll)
    roll_dot = wx + (sr * wy + cr * wz) * math.tan(ts)
    pitch_dot = -(cr * wy - sr * wz)
    return pitch_dot, roll_dot
