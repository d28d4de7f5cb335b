"""IMU noise models applied to the simulator's clean gyro and accelerometer.

Each axis of each sensor gets three error terms (IEEE Std 952 style):

* white noise, ``sigma = N * sqrt(f_s)`` per sample, with ``N`` the datasheet
  noise density and ``f_s`` the sample rate (angle / velocity random walk);
* a constant turn-on bias drawn once per :meth:`ImuNoise.reset` from
  ``Normal(0, b0)``;
* a bias random walk ``b[k+1] = b[k] + K sqrt(dt) w[k]`` (rate random walk).
  Datasheets quote the in-run bias *instability* ``B`` (the floor of the Allan
  deviation), not ``K``. We place the random-walk line of the Allan plot,
  ``sigma_A(tau) = K sqrt(tau / 3)``, through ``B`` at ``tau = T_B = 100 s`` (a
  typical MEMS Allan minimum): ``K = B sqrt(3 / T_B)``. This is the drift the
  filter must track; over a 10 s episode it is far below the white noise.

Draws come from one :class:`numpy.random.Generator` seeded at reset, so a seed
reproduces a realisation bit for bit. They are drawn ahead, a block of rows at a
time (one set of numpy calls per 16 control periods rather than per period); the
realisation is the row-by-row one, however the samples are split into calls.
A "±x typ." datasheet tolerance is used as the 1-sigma of the turn-on bias
(conservative).

Where the figures come from (values per axis):

``ideal``
    All zero: the paper's perfect IMU.

``bmi088`` (Bosch Sensortec BMI088 data sheet, BST-BMI088-DS001, rev. 1.3/1.4)
    Gyro output noise density 0.014 deg/s/sqrt(Hz); zero-rate offset ±1 deg/s
    (turn-on bias); bias stability 2 deg/h (Bosch's product figure).
    Accelerometer output noise density 175 ug/sqrt(Hz) (the issue's figure,
    ±3 g range). Accelerometer offset: the data sheet's zero-g offset (±20 mg)
    is an *uncalibrated* figure, and a tilt sensor is useless without a
    one-time offset calibration; we model the residual after it as the offset
    temperature drift (0.2 mg/K) over ±10 K about the calibration temperature:
    2 mg. In-run accelerometer bias instability is not on the data sheet:
    assumed 0.05 mg.

``mpu6050`` (InvenSense MPU-6000/6050 Product Specification PS-MPU-6000A-00 rev. 3.4, tables 6.1 and 6.2)
    Gyro rate noise spectral density 0.005 deg/s/sqrt(Hz); initial ZRO
    tolerance ±20 deg/s (the large turn-on bias, left uncalibrated: the filter
    must learn it). In-run bias instability is not on the data sheet: assumed
    10 deg/h (the order reported in Allan-variance studies of the part).
    Accelerometer power spectral density 400 ug/sqrt(Hz). Zero-g initial
    tolerance ±50 mg (x, y) / ±80 mg (z) uncalibrated; after a one-time
    calibration the residual is the zero-g change vs temperature (±35 mg over
    0-70 degC, 0.5 mg/K) over ±10 K: 5 mg. Accelerometer in-run instability
    assumed 0.1 mg.

``adis16470`` (Analog Devices ADIS16470 data sheet, rev. C, specifications table)
    Gyro rate noise density 0.008 deg/s/sqrt(Hz) rms; in-run bias stability
    8 deg/h. Turn-on gyro bias: assumed 0.2 deg/s (the device is factory
    calibrated over temperature). Accelerometer noise density
    100 ug/sqrt(Hz) (the issue's figure); in-run bias stability 13 ug;
    turn-on residual after calibration assumed 1 mg.

Figures marked "assumed" are not on the cited data sheet; they are stated so
that anyone can change them in :data:`SPECS`.

**Mount misalignment** (:class:`ImuMount`). An IMU bolted to the chassis is
rotated from the chassis frame by a small fixed angle: pitch ``dp`` (nose-up)
and roll ``dr`` (left side up), in the chassis's own Euler convention. With
``M = R_y(-dp) R_x(dr)`` the IMU's frame in the chassis frame, the IMU reads
every vector ``v`` (angular rate, specific force) as

    v_imu = M^T v_chassis

before its own noise. At rest the estimator then sees gravity as a chassis
pitched by ``dp`` and rolled by ``dr``: it reports the IMU's attitude, an
error the estimator cannot observe (nothing else measures the chassis's tilt).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from suspension.settings import check_choice, check_range
from suspension.types import Array

G0 = 9.80665
"""Standard gravity, m/s^2 (datasheets quote accelerometer figures in g)."""
ALLAN_FLOOR_TAU = 100.0
"""Averaging time at which the bias-instability floor is taken, s (see module docstring)."""

_DEG = math.pi / 180.0
_UG = 1e-6 * G0
_MG = 1e-3 * G0


@dataclass(frozen=True)
class ImuSpec:
    """One IMU's error figures, per axis, in SI units."""

    name: str
    """Preset name."""
    gyro_density: float = 0.0
    """Gyro white-noise density, rad/s/sqrt(Hz)."""
    gyro_bias: float = 0.0
    """Gyro turn-on bias, 1-sigma, rad/s."""
    gyro_bias_walk: float = 0.0
    """Gyro bias random-walk density K, rad/s/sqrt(s)."""
    accel_density: float = 0.0
    """Accelerometer white-noise density, m/s^2/sqrt(Hz)."""
    accel_bias: float = 0.0
    """Accelerometer turn-on bias, 1-sigma, m/s^2."""
    accel_bias_walk: float = 0.0
    """Accelerometer bias random-walk density, m/s^2/sqrt(s)."""

    def __post_init__(self) -> None:
        check_range("gyro_density", self.gyro_density, 0.0, 0.1, unit="rad/s/sqrt(Hz)")
        check_range("gyro_bias", self.gyro_bias, 0.0, 1.0, unit="rad/s")
        check_range("gyro_bias_walk", self.gyro_bias_walk, 0.0, 0.1, unit="rad/s/sqrt(s)")
        check_range("accel_density", self.accel_density, 0.0, 1.0, unit="m/s^2/sqrt(Hz)")
        check_range("accel_bias", self.accel_bias, 0.0, 5.0, unit="m/s^2")
        check_range("accel_bias_walk", self.accel_bias_walk, 0.0, 1.0, unit="m/s^2/sqrt(s)")

    @property
    def is_ideal(self) -> bool:
        """Whether every error term is zero."""
        return not any(
            (
                self.gyro_density,
                self.gyro_bias,
                self.gyro_bias_walk,
                self.accel_density,
                self.accel_bias,
                self.accel_bias_walk,
            )
        )

    def gyro_sigma(self, rate_hz: float) -> float:
        """Per-sample gyro white-noise standard deviation at ``rate_hz``, rad/s."""
        return self.gyro_density * math.sqrt(rate_hz)

    def accel_sigma(self, rate_hz: float) -> float:
        """Per-sample accelerometer white-noise standard deviation at ``rate_hz``, m/s^2."""
        return self.accel_density * math.sqrt(rate_hz)


def _walk(instability: float) -> float:
    """Random-walk density whose Allan line passes through ``instability`` at :data:`ALLAN_FLOOR_TAU`."""
    return instability * math.sqrt(3.0 / ALLAN_FLOOR_TAU)


SPECS: dict[str, ImuSpec] = {
    "ideal": ImuSpec("ideal"),
    "bmi088": ImuSpec(
        "bmi088",
        gyro_density=0.014 * _DEG,
        gyro_bias=1.0 * _DEG,
        gyro_bias_walk=_walk(2.0 / 3600.0 * _DEG),
        accel_density=175.0 * _UG,
        accel_bias=2.0 * _MG,
        accel_bias_walk=_walk(0.05 * _MG),
    ),
    "mpu6050": ImuSpec(
        "mpu6050",
        gyro_density=0.005 * _DEG,
        gyro_bias=20.0 * _DEG,
        gyro_bias_walk=_walk(10.0 / 3600.0 * _DEG),
        accel_density=400.0 * _UG,
        accel_bias=5.0 * _MG,
        accel_bias_walk=_walk(0.1 * _MG),
    ),
    "adis16470": ImuSpec(
        "adis16470",
        gyro_density=0.008 * _DEG,
        gyro_bias=0.2 * _DEG,
        gyro_bias_walk=_walk(8.0 / 3600.0 * _DEG),
        accel_density=100.0 * _UG,
        accel_bias=1.0 * _MG,
        accel_bias_walk=_walk(13.0 * _UG),
    ),
}
"""Every preset's figures (sources in the module docstring)."""

PRESETS = tuple(SPECS)
"""Preset names, for ``--imu-noise``."""

_NOISE_BLOCK = 64
"""Rows of noise drawn at a time (16 control periods at 200 Hz and 50 Hz)."""

IMU_MOUNT_RANGE = (-5.0, 5.0)
"""Allowed pitch and roll misalignment of the IMU mount, deg (a few times the worst uncalibrated mount)."""


def spec(preset: str) -> ImuSpec:
    """The figures of ``preset`` (one of :data:`PRESETS`)."""
    check_choice("imu noise preset", preset, PRESETS)
    return SPECS[preset]


class ImuNoise:
    """Corrupts clean IMU samples; ``ideal`` returns them unchanged.

    Readings are rows ``[gyro xyz (rad/s), accel xyz (m/s^2)]`` taken every
    ``1 / rate_hz`` seconds. The bias random walk advances once per row.
    """

    def __init__(self, preset: str = "ideal", rate_hz: float = 200.0) -> None:
        """Set up the noise of ``preset`` at ``rate_hz`` (seed 0 until :meth:`reset`).

        Args:
            preset: One of :data:`PRESETS`.
            rate_hz: Sample rate, Hz.
        """
        check_range("imu rate", rate_hz, 1.0, 10_000.0, unit="Hz")
        self.spec = spec(preset)
        self.preset = preset
        self.rate_hz = rate_hz
        s = self.spec
        dt = 1.0 / rate_hz
        self._white = np.array([s.gyro_sigma(rate_hz)] * 3 + [s.accel_sigma(rate_hz)] * 3)
        self._turn_on = np.array([s.gyro_bias] * 3 + [s.accel_bias] * 3)
        self._step = np.array([s.gyro_bias_walk] * 3 + [s.accel_bias_walk] * 3) * math.sqrt(dt)
        self._ideal = s.is_ideal  # read on every corrupt() call
        self._rng = np.random.default_rng(0)
        self.bias = np.zeros(6)
        """Current bias of each channel (turn-on plus walk), same units as the readings."""
        self.reset(seed=0)

    def reset(self, *, seed: int | None = None) -> None:
        """Draw a new noise realisation (and turn-on bias) from ``seed``."""
        self._rng = np.random.default_rng(seed)
        self.bias = self._turn_on * self._rng.standard_normal(6)
        self._noise = self._biases = np.empty((0, 6))
        self._next = 0

    def _extend(self, rows: int) -> None:
        """Draw at least ``rows`` more rows of noise after the ones not yet used."""
        # One row of 12 normals per sample (walk, then white), drawn row-major: a Generator draws each
        # normal from the bit stream in turn, so one block of rows holds the numbers that row-by-row
        # calls would draw, and the realisation does not depend on how the samples are split into calls.
        # Row k's bias includes the walk up to k.
        rows = max(rows, _NOISE_BLOCK)
        draws = self._rng.standard_normal((rows, 12))
        steps = self._step * draws[:, :6]
        steps[0] += self._biases[-1] if len(self._biases) else self.bias  # sequential sums continue bit for bit
        biases = steps.cumsum(axis=0)
        noise = self._white * draws[:, 6:]
        noise += biases  # white + bias: the same sum as bias + white (IEEE addition commutes)
        k = self._next
        self._noise = np.concatenate([self._noise[k:], noise])
        self._biases = np.concatenate([self._biases[k:], biases])
        self._next = 0

    def corrupt(self, clean: Array) -> Array:
        """Noisy copy of ``clean`` samples, shape (n, 6): gyro xyz, accel xyz."""
        a = np.asarray(clean, dtype=float)
        if a.ndim != 2 or a.shape[1] != 6:
            raise ValueError(f"IMU samples must have shape (n, 6), got {a.shape}")
        if self._ideal:
            return a.copy()
        n = a.shape[0]
        if self._next + n > len(self._noise):
            # Drawn ahead in blocks: one set of numpy calls per block instead of per control period.
            self._extend(self._next + n - len(self._noise))
        k = self._next
        self._next = k + n
        if n:
            self.bias = self._biases[k + n - 1]  # a view of a block, which nothing writes into again
        return a + self._noise[k : k + n]


def mount_rotation(pitch_deg: float, roll_deg: float) -> Array:
    """The IMU's frame in the chassis frame, ``R_y(-pitch) R_x(roll)`` (pitch nose-up, roll left-up)."""
    check_range("imu mount pitch", pitch_deg, *IMU_MOUNT_RANGE, unit="deg")
    check_range("imu mount roll", roll_deg, *IMU_MOUNT_RANGE, unit="deg")
    p, r = math.radians(pitch_deg), math.radians(roll_deg)
    cp, sp, cr, sr = math.cos(p), math.sin(p), math.cos(r), math.sin(r)
    ry = np.array([[cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, cp]])  # R_y(-p)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return ry @ rx


class ImuMount:
    """An IMU mounted with a fixed pitch and roll misalignment: rotates clean chassis-frame readings into its frame."""

    def __init__(self, pitch_deg: float = 0.0, roll_deg: float = 0.0) -> None:
        """Set up the mount.

        Args:
            pitch_deg: Mount pitch misalignment, deg (nose-up positive).
            roll_deg: Mount roll misalignment, deg (left side up positive).
        """
        self.rotation = mount_rotation(pitch_deg, roll_deg)
        """The IMU's frame in the chassis frame (module docstring's ``M``)."""
        self.aligned = pitch_deg == 0.0 and roll_deg == 0.0
        """Whether the mount is exact (readings pass through unchanged)."""

    def rotate(self, clean: Array) -> Array:
        """Readings of samples ``clean`` (n, 6), gyro xyz and accel xyz in the chassis frame, in the IMU's frame."""
        if self.aligned:
            return clean
        out = np.empty_like(clean, dtype=float)
        # Rows are vectors: (M^T v^T)^T = v M.
        out[:, :3] = clean[:, :3] @ self.rotation
        out[:, 3:] = clean[:, 3:] @ self.rotation
        return out
