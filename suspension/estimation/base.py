"""The estimator interface: IMU samples in, pitch and roll (with rates) out."""

from __future__ import annotations

import math
from collections.abc import Sequence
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


def update_many(estimator: Estimator, samples: Array, dt: float) -> Estimate:
    """Feed rows ``[gyro xyz, accel xyz]`` to ``estimator`` in order, ``dt`` apart; the estimate after the last.

    Uses the estimator's own ``update_many`` when it has one (the built-in
    estimators do: it skips the intermediate estimates, same numbers), else
    calls :meth:`Estimator.update` row by row.

    Raises:
        ValueError: If ``samples`` is not a non-empty (n, 6) array.
    """
    many = getattr(estimator, "update_many", None)
    if many is not None:
        result: Estimate = many(samples, dt)
        return result
    imu_rows(samples)
    est = None
    for row in np.asarray(samples, dtype=float):
        est = estimator.update(ImuSample(row[:3], row[3:], dt))
    assert est is not None
    return est


def gap(estimator: Estimator, seconds: float) -> None:
    """Tell ``estimator`` that ``seconds`` passed with no IMU sample (a dropout), if it keeps a state.

    Calls the estimator's own ``gap`` when it has one (the Kalman filter grows
    its covariance); an estimator without memory (each reading stands alone)
    has nothing to do.
    """
    fn = getattr(estimator, "gap", None)
    if fn is not None:
        fn(seconds)


def imu_rows(samples: Array) -> list[list[float]]:
    """``samples`` as a list of rows of six floats, checked to be a non-empty (n, 6) array."""
    a = np.asarray(samples, dtype=float)
    if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] != 6:
        raise ValueError(f"IMU samples must have shape (n, 6) with n >= 1, got {a.shape}")
    rows: list[list[float]] = a.tolist()
    return rows


def euler_rates(gyro: Array | Sequence[float], pitch: float, roll: float) -> tuple[float, float]:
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
