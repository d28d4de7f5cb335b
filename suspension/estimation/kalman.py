r"""Pitch/roll Kalman filter with gyro-bias states, on filterpy's Kalman equations.

State, per correction period ``k`` (rad, rad/s):

.. math::  x = [\theta, \phi, b_x, b_y, b_z]^T

with :math:`\theta` pitch (nose-up), :math:`\phi` roll (left-up) and ``b`` the
gyro biases in the chassis frame.

**Periods.** The filter runs once per correction period, the ``n`` IMU samples
(``dt_s`` apart) that arrive in one control period (4 at 200 Hz and 50 Hz): the
controller reads the estimate once a period, and two filterpy calls per period
instead of two per sample are what keeps the closed loop near the physics'
speed (``benchmarks/sim_speed.py``). Nothing of the readings is thrown away:
the gyro is pre-integrated, and the mean of ``n`` accelerometer readings
carries the information of ``n`` sequential corrections of the same state
(its white noise has ``1/n`` of the variance).

**Prediction** (gyro-driven, ``u = \bar w`` the mean measured body rate over
the period, ``dt = n dt_s`` its length). Euler-angle kinematics (see
:func:`~suspension.estimation.base.euler_rates`) with :math:`\theta_s = -\theta`:

.. math::

    [\dot\theta, \dot\phi]^T = M(\theta, \phi)(w - b), \quad
    M = \begin{bmatrix} 0 & -\cos\phi & \sin\phi \\
                        1 & \sin\phi\tan\theta_s & \cos\phi\tan\theta_s \end{bmatrix}

With ``M`` frozen at the current estimate this is linear in ``x`` and fits
filterpy's ``x- = F x + B u``, ``P- = F P F^T + Q``:

.. math::

    F = \begin{bmatrix} I_2 & -dt\,M \\ 0 & I_3 \end{bmatrix}, \quad
    B = \begin{bmatrix} dt\,M \\ 0 \end{bmatrix}, \quad
    Q = \begin{bmatrix} dt\,N_g^2\,M M^T & 0 \\ 0 & dt\,K_g^2 I_3 \end{bmatrix}

where ``N_g`` is the gyro noise density (angle random walk) and ``K_g`` the
bias random-walk density of the IMU preset. The mean is the exact Euler step;
the covariance drops the (second-order) derivative of ``M`` with the angles.
``M`` frozen over the period (20 ms) instead of a sample (5 ms) is the only
approximation of pre-integrating; the mean rate's noise is the angle random
walk's over ``dt`` either way (``N_g^2 dt``).

**Correction** (accelerometer tilt). With ``a`` the mean specific force over the
period:

.. math::

    z = [\operatorname{atan2}(a_x, \sqrt{a_y^2 + a_z^2}),\ \operatorname{atan2}(a_y, a_z)]^T
        + M(\bar w - b)\,\frac{(n - 1)\,dt_s}{2},
    \quad H = [I_2\ 0]

The second term carries the mean reading's tilt, which is that of the period's
mean sample time, forward to the period's end, where the predicted state is.

The tilt is only gravity's while the chassis does not accelerate. The
departure ``| |a| - g |`` is a lower bound on the non-gravitational
acceleration's magnitude (triangle inequality), which tilts the measured
vector by up to ``asin(|a_lin| / g)``. So the filter inflates ``R``:

.. math::

    R = \left(\frac{\sigma_a^2}{n g^2} + c^2\tan^2\arcsin\frac{d}{g}\right) I_2, \quad
    \sigma_a = N_a\sqrt{f_s}, \quad
    d_k = \max_{k - n_\tau < j \le k} \max\left(\bigl||a_j| - g\bigr| - n_\sigma\sigma_a,\ 0\right)

with ``d`` taken over single readings ``a_j`` (the motion term is not white
noise and does not average down). (``tan asin(d/g)`` is the worst tilt error an acceleration of size ``d`` can
cause; at ``d >= g`` the reading can point anywhere and is skipped.) ``d`` is
the peak over the last ``tau`` seconds (``n_tau`` samples) because an impact
rings: ``|a|`` passes through ``g`` many times while the chassis still
accelerates hard. Below ``n_sigma`` sensor sigmas the departure is noise and
ignored, so a still rover uses the plain sensor noise (the case the Riccati
test checks).

A horizontal acceleration barely changes ``|a|`` (second order), so a second,
Huber-type guard acts on the innovation ``y = z - H x``: with
``S = H P H^T + R`` and ``m^2 = y^T S^{-1} y``, when ``m^2`` exceeds the
chi-square(2) quantile ``gamma^2`` of ``gate_probability`` the update uses
``R' = R + (m^2 / gamma^2 - 1) S``, which puts the innovation exactly on the
gate (``y^T S'^{-1} y = gamma^2``): an outlier moves the estimate by a bounded
step and shrinks ``P`` less, and is never dropped, so the filter cannot lock
itself out after a real error.

Prior at reset: level, ``initial_tilt_sigma_deg`` on pitch and roll, zero
bias with the preset's turn-on bias sigma. All noise figures come from the
preset (:mod:`suspension.estimation.imu`), floored at the best real preset's
figures so that the ``ideal`` preset's filter stays well posed; ``c``, ``tau``,
``n_sigma``, the gate and the prior are :class:`KalmanSettings`, chosen from
the arguments above and not fitted to the evaluation run.

**Gaps** (faults). Time ``T`` the filter cannot integrate, an IMU dropout
(the closed loop reports its length through :meth:`AttitudeKalmanFilter.gap`)
or a gyro reading above ``max_rate_deg_s`` on any axis (no chassis turns that
fast; the sample's own interval is the gap), leaves the state where it was and
grows its covariance:

.. math::

    P \leftarrow P + \operatorname{diag}(\sigma_g^2 T^2, \sigma_g^2 T^2, K_g^2 T, K_g^2 T, K_g^2 T)

with ``sigma_g`` (``gap_rate_sigma_deg_s``) the chassis rate assumed unseen. So
the first readings after the gap weigh against an uncertain attitude and
re-level it at once; without the growth the filter resumed as sure of a
stale attitude as before the gap and the accelerometer, weighted down while
the chassis moves, took seconds to pull it back (``benchmarks/fault_estimate.py``).
Fault-free runs never reach either branch, so their numbers do not change.

Known limit: a turn-on accelerometer bias tilts the measured gravity and is
not observable from these states (about 0.06 deg per mg); it sets the floor
of the steady-state error.

Cost: one call each of filterpy's functional ``predict`` and ``update`` per
period, on preallocated ``F``, ``B``, ``Q``, ``H``, ``R``. The functional forms do
the same arithmetic as ``KalmanFilter.predict``/``update`` (the same products in
the same order, so the same numbers bit for bit) without the class's per-call
bookkeeping (copies of prior and posterior, a deep copy of ``z``). A control
period's samples go through :meth:`AttitudeKalmanFilter.update_many`: one
``predict``, one ``update`` and one :class:`~suspension.estimation.base.Estimate`
(see ``benchmarks/estimation.py`` and ``benchmarks/sim_speed.py``).
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from filterpy.kalman import predict, update
from scipy.stats import chi2

from suspension.estimation.base import Array, Estimate, ImuSample, euler_rates, imu_rows
from suspension.estimation.imu import ImuSpec
from suspension.settings import check_range, load_yaml

GRAVITY = 9.81
"""Gravity magnitude the accelerometer should read at rest, m/s^2 (MuJoCo's model default)."""
CONFIG = Path(__file__).with_name("configs") / "kalman.yaml"
"""Default settings file."""


@dataclass(frozen=True)
class KalmanSettings:
    """Design choices of the attitude filter (the noise figures come from the IMU preset)."""

    initial_tilt_sigma_deg: float = 10.0
    """Prior 1-sigma of pitch and roll at reset, deg (the first reading may be taken in free fall)."""
    departure_gain: float = 1.0
    """``c``: tilt-error sigma per unit of ``| |a| - g | / g``; 1 takes the departure at face value."""
    departure_hold_s: float = 0.25
    """``tau``: the departure used is the largest of the last ``tau`` seconds (an impact rings for a few
    bounce periods, and ``|a|`` crosses ``g`` while it does)."""
    departure_deadband_sigmas: float = 3.0
    """``n_sigma``: departures below this many accelerometer sigmas count as sensor noise."""
    gate_probability: float = 0.99
    """Innovations beyond this chi-square(2) quantile are down-weighted onto it (Huber-type), never dropped."""
    gyro_density_floor: float = 8.7e-5
    """Smallest gyro noise density used, rad/s/sqrt(Hz): the best preset's (0.005 deg/s/sqrt(Hz)), so the
    ``ideal`` preset's filter is designed as for the best real gyro rather than trusting a perfect one."""
    accel_density_floor: float = 9.8e-4
    """Smallest accelerometer noise density used, m/s^2/sqrt(Hz): the best preset's (100 ug/sqrt(Hz))."""
    bias_sigma_floor: float = 1e-4
    """Smallest prior gyro-bias 1-sigma, rad/s."""
    max_rate_deg_s: float = 250.0
    """A gyro reading above this on any axis is a fault, not motion, deg/s (the fastest fault-free chassis
    rate on a training seed's worlds, a 32 cm step and the drop, is 146 deg/s:
    ``benchmarks/fault_estimate.py --rates``): the reading is not integrated and the sample counts as a gap
    (:meth:`AttitudeKalmanFilter.gap`)."""
    gap_rate_sigma_deg_s: float = 20.0
    """1-sigma chassis rate assumed over time the filter could not integrate (an IMU dropout, an implausible
    gyro reading), deg/s: pitch and roll variance grow by ``(sigma T)^2`` over a gap of ``T`` s, so the
    accelerometer re-levels the estimate as soon as readings return instead of over seconds."""

    def __post_init__(self) -> None:
        check_range("initial_tilt_sigma_deg", self.initial_tilt_sigma_deg, 0.01, 90.0, unit="deg")
        check_range("departure_gain", self.departure_gain, 0.0, 100.0)
        check_range("departure_hold_s", self.departure_hold_s, 0.0, 10.0, unit="s")
        check_range("departure_deadband_sigmas", self.departure_deadband_sigmas, 0.0, 10.0)
        check_range("gate_probability", self.gate_probability, 0.5, 1.0 - 1e-9)
        check_range("gyro_density_floor", self.gyro_density_floor, 1e-9, 1e-2, unit="rad/s/sqrt(Hz)")
        check_range("accel_density_floor", self.accel_density_floor, 1e-9, 1.0, unit="m/s^2/sqrt(Hz)")
        check_range("bias_sigma_floor", self.bias_sigma_floor, 1e-9, 1.0, unit="rad/s")
        check_range("max_rate_deg_s", self.max_rate_deg_s, 1.0, 1e5, unit="deg/s")
        check_range("gap_rate_sigma_deg_s", self.gap_rate_sigma_deg_s, 0.0, 1e4, unit="deg/s")


def load_settings(path: str | Path | None = None) -> KalmanSettings:
    """Settings from ``path`` (default :data:`CONFIG`, parsed once per process)."""
    return load_yaml(KalmanSettings, path) if path is not None else _default_settings()


@functools.lru_cache(maxsize=1)
def _default_settings() -> KalmanSettings:
    # Every episode builds a filter; the shipped file does not change under a running process.
    return load_yaml(KalmanSettings, CONFIG)


@functools.lru_cache(maxsize=8)
def _gate2(probability: float) -> float:
    """Chi-square(2) quantile of ``probability`` (scipy's ppf costs more than a whole filter step)."""
    return float(chi2.ppf(probability, 2))


def tilt_from_accel(ax: float, ay: float, az: float) -> tuple[float, float]:
    """(pitch nose-up, roll left-up) of the gravity direction in a specific-force reading."""
    return math.atan2(ax, math.hypot(ay, az)), math.atan2(ay, az)


def _wrap(angle: float) -> float:
    """``angle`` wrapped to (-pi, pi]."""
    return angle - 2.0 * math.pi * math.floor((angle + math.pi) / (2.0 * math.pi)) if abs(angle) > math.pi else angle


_FLAT_VIEWS = {"_B_flat": "_B", "_F_flat": "_F", "_Q_flat": "_Q"}
"""The filter's flat views and the matrices they view."""


class AttitudeKalmanFilter:
    """Gyro-driven, accelerometer-corrected pitch/roll filter with gyro-bias states."""

    name = "kalman"

    def __init__(self, imu: ImuSpec, imu_hz: float, settings: KalmanSettings | None = None) -> None:
        """Build the filter for one IMU.

        Args:
            imu: The IMU's noise figures (the filter's Q, R and prior follow from them).
            imu_hz: Nominal sample rate, Hz (sets the accelerometer's per-sample sigma).
            settings: Design settings (default: :func:`load_settings`).
        """
        check_range("imu rate", imu_hz, 1.0, 10_000.0, unit="Hz")
        self.settings = settings if settings is not None else load_settings()
        self.imu = imu
        s = self.settings
        self.imu_hz = imu_hz
        self.gyro_density = max(imu.gyro_density, s.gyro_density_floor)
        self.bias_walk = imu.gyro_bias_walk
        self.accel_sigma = max(imu.accel_density, s.accel_density_floor) * math.sqrt(imu_hz)
        self.r_sensor = (self.accel_sigma / GRAVITY) ** 2
        """Tilt variance from accelerometer white noise, rad^2."""
        self.deadband = s.departure_deadband_sigmas * self.accel_sigma
        bias0 = max(imu.gyro_bias, s.bias_sigma_floor)
        tilt0 = math.radians(s.initial_tilt_sigma_deg)
        self.p0 = np.diag([tilt0**2, tilt0**2, bias0**2, bias0**2, bias0**2])
        """Prior covariance at reset."""
        self.x = np.zeros((5, 1))
        """State estimate ``[pitch, roll, b_x, b_y, b_z]``, shape (5, 1)."""
        self.P = self.p0.copy()
        """State covariance after the latest sample, shape (5, 5)."""
        self.P_prior = self.P
        """Covariance after the latest prediction, before its correction (read-only)."""
        self.H = np.hstack([np.eye(2), np.zeros((2, 3))])
        """Measurement matrix ``[I_2 0]``."""
        self._F = np.eye(5)
        self._B = np.zeros((5, 3))
        self._Q = np.zeros((5, 5))
        self._R = np.eye(2) * self.r_sensor
        self._B_flat = self._B.reshape(-1)  # views (the arrays are C-contiguous): element writes by flat index
        self._F_flat = self._F.reshape(-1)
        self._Q_flat = self._Q.reshape(-1)
        self._u = np.zeros((3, 1))
        self._z = np.zeros((2, 1))
        self._gyro_var = self.gyro_density**2
        self._model_dt = math.nan  # dt the bias block of Q was last filled for
        self._departure_gain = s.departure_gain
        self._departure = 0.0
        self._history = [0.0] * max(1, round(s.departure_hold_s * imu_hz))
        self._slot = 0
        self._started = False
        self._gate2 = _gate2(s.gate_probability)
        self._max_rate = math.radians(s.max_rate_deg_s)
        self._gap_rate_var = math.radians(s.gap_rate_sigma_deg_s) ** 2
        self._I5 = np.eye(5)
        self._Q_gap = np.zeros((5, 5))
        self.gaps = 0
        """Gaps taken since reset (dropouts reported by :meth:`gap`, implausible gyro readings)."""
        self.reset()

    def __deepcopy__(self, memo: dict[int, Any]) -> AttitudeKalmanFilter:
        """An independent filter in the same state, its flat views bound to its own matrices.

        (A plain deep copy turns the views into free arrays: writes through them would miss the matrices.)
        """
        new = object.__new__(type(self))
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            if k not in _FLAT_VIEWS:
                new.__dict__[k] = copy.deepcopy(v, memo)
        for k, v in _FLAT_VIEWS.items():
            new.__dict__[k] = new.__dict__[v].reshape(-1)
        return new

    def reset(self, *, seed: int | None = None) -> None:
        """Back to the prior: level attitude, zero bias, covariance :attr:`p0`."""
        del seed  # deterministic
        self.x = np.zeros((5, 1))
        self.P = self.p0.copy()
        self.P_prior = self.P
        self._departure = 0.0
        self._history = [0.0] * len(self._history)
        self._slot = 0
        self._started = False
        self.gaps = 0

    def gap(self, seconds: float) -> None:
        """``seconds`` passed without a gyro reading the filter could integrate (an IMU dropout, a spike).

        The state stays; its covariance grows (filterpy's ``predict`` with ``F = I``):
        pitch and roll by ``(gap_rate_sigma * seconds)^2``, the biases by their random
        walk over ``seconds``. Without it the filter would resume after a dropout as
        sure of a stale attitude as before it, and the accelerometer (whose weight is
        small while the chassis moves) would take seconds to pull it back.

        Raises:
            ValueError: If ``seconds`` is negative or not finite.
        """
        if not (math.isfinite(seconds) and seconds >= 0.0):
            raise ValueError(f"gap of {seconds} s is out of range: allowed 0 or more, finite")
        if seconds == 0.0 or not self._started:
            return
        q = self._Q_gap
        q[0, 0] = q[1, 1] = self._gap_rate_var * seconds * seconds
        q[2, 2] = q[3, 3] = q[4, 4] = self.bias_walk**2 * seconds
        self.x, self.P = predict(self.x, self.P, self._I5, q)
        self.P_prior = self.P
        self.gaps += 1

    def _set_model(self, dt: float, pitch: float, roll: float) -> None:
        """Fill F, B and Q in place for ``dt`` and the current estimate's ``pitch`` and ``roll``, rad."""
        sr, cr = math.sin(roll), math.cos(roll)
        tn = math.tan(-pitch)
        m01, m02, m11, m12 = -cr, sr, sr * tn, cr * tn  # m[0, 0] = 0 and m[1, 0] = 1 always
        if dt != self._model_dt:
            # The entries that depend on dt alone (M's constant column, the bias block of Q): refilled
            # only when the sample interval changes.
            self._B[0, 0], self._B[1, 0] = 0.0 * dt, 1.0 * dt
            self._F[0, 2], self._F[1, 2] = 0.0 * -dt, 1.0 * -dt
            q_b = dt * self.bias_walk**2
            self._Q[2, 2] = self._Q[3, 3] = self._Q[4, 4] = q_b
            self._model_dt = dt
        # Element writes through flat views: the same IEEE products as np.multiply(m, dt, out=...) on the
        # blocks (elementwise, so bit for bit), at a third of the cost of three ufunc calls on strided views.
        b, f, q = self._B_flat, self._F_flat, self._Q_flat
        b[1], b[2], b[4], b[5] = m01 * dt, m02 * dt, m11 * dt, m12 * dt
        f[3], f[4], f[8], f[9] = m01 * -dt, m02 * -dt, m11 * -dt, m12 * -dt
        # M M^T in Python floats (m00 = 0, m10 = 1): no BLAS call, so no rounding that depends on its kernel.
        c = dt * self._gyro_var
        q01 = (m01 * m11 + m02 * m12) * c
        q[0], q[1], q[5], q[6] = (m01 * m01 + m02 * m02) * c, q01, q01, (1.0 + m11 * m11 + m12 * m12) * c

    def _set_measurement(
        self, ax: float, ay: float, az: float, n: int, lead: tuple[float, float], x0: float, x1: float
    ) -> bool:
        """Fill z and R in place from the mean of ``n`` accelerometer readings; False if it holds no tilt.

        The readings' white noise averages down (variance ``sigma_a^2 / n``); the
        motion term does not (a non-gravitational acceleration is not white), so it
        comes from the hold window's peak departure of single readings. ``lead``,
        rad, is added to the tilt (pitch, roll): the motion from the readings' mean
        time to the period's end. ``x0``, ``x1``: the state's pitch and roll now.
        """
        z = self._z
        z0, z1 = tilt_from_accel(ax, ay, az)
        z0 += lead[0]
        z1 += lead[1]
        ratio = self._departure / GRAVITY
        if ratio >= 1.0:
            # A non-gravitational acceleration as large as g can point the reading anywhere.
            return False
        # tan of the worst tilt error that an acceleration of this size can cause.
        motion = self._departure_gain * ratio / math.sqrt(1.0 - ratio * ratio)
        r = self.r_sensor / n + motion * motion
        p = self.P
        # Innovations wrapped to (-pi, pi] (roll reads +-180 deg upside down); filterpy forms z - Hx itself.
        y0 = _wrap(z0 - x0)
        y1 = _wrap(z1 - x1)
        z[0, 0], z[1, 0] = x0 + y0, x1 + y1
        # Huber-type robust weight: scale S so that the innovation sits on the gate.
        s00, s01, s11 = p.item(0, 0) + r, p.item(0, 1), p.item(1, 1) + r
        det = s00 * s11 - s01 * s01
        m2 = (s11 * y0 * y0 - 2.0 * s01 * y0 * y1 + s00 * y1 * y1) / det
        excess = m2 / self._gate2 - 1.0
        rr = self._R
        if excess > 0.0:
            rr[0, 0], rr[0, 1], rr[1, 1] = r + excess * s00, excess * s01, r + excess * s11
            rr[1, 0] = rr[0, 1]
        else:
            rr[0, 0] = rr[1, 1] = r
            rr[0, 1] = rr[1, 0] = 0.0
        return True

    def _advance(self, rows: list[list[float]], dt: float) -> None:
        """One correction period: rows ``[gyro xyz, accel xyz]``, ``dt`` apart.

        The gyro readings are pre-integrated into one prediction over the period
        (their mean rate for ``n dt``; none on the first period after a reset), a
        reading above ``max_rate_deg_s`` is left out and its interval counts as a
        gap, and the accelerometer corrects once, with the mean of the readings.
        """
        limit = self._max_rate
        sx = sy = sz = 0.0
        mx = my = mz = 0.0
        valid = 0
        # The departure window (module docstring's d) as locals for the loop: a ring of single readings'
        # departures max(| |a| - g | - n_sigma sigma_a, 0), and its maximum kept incrementally (a full scan
        # only when the reading leaving the window was the maximum).
        hist, slot, size = self._history, self._slot, len(self._history)
        deadband, departure = self.deadband, self._departure
        for gx, gy, gz, ax, ay, az in rows:
            if -limit <= gx <= limit and -limit <= gy <= limit and -limit <= gz <= limit:
                sx += gx
                sy += gy
                sz += gz
                valid += 1
            # else: no chassis turns this fast: a fault (a spike, a saturated axis). Integrating it would
            # tilt the estimate by rate x dt; the reading's interval counts as a gap instead.
            mx += ax
            my += ay
            mz += az
            dep = max(abs(math.sqrt(ax * ax + ay * ay + az * az) - GRAVITY) - deadband, 0.0)
            evicted = hist[slot]
            hist[slot] = dep
            slot = slot + 1 if slot + 1 < size else 0
            if dep >= departure:
                departure = dep
            elif evicted == departure:
                departure = max(hist)
        self._slot, self._departure = slot, departure
        n = len(rows)
        lead = (0.0, 0.0)
        x = self.x.ravel().tolist()  # Python floats straight from the array, one call for all five
        if self._started:
            if valid:
                self._set_model(valid * dt, x[0], x[1])
                u = self._u
                wx, wy, wz = sx / valid, sy / valid, sz / valid
                u[0, 0], u[1, 0], u[2, 0] = wx, wy, wz
                self._predict()
                x = self.x.ravel().tolist()
                if n > 1:
                    # The mean reading's tilt is that of the period's mean sample time, (n - 1) dt / 2
                    # before its end, where the state now is: carried forward by the gyro's Euler rates
                    # (without it, a 0.5 rad/s pitch motion read 0.2 deg late).
                    rates = euler_rates((wx - x[2], wy - x[3], wz - x[4]), x[0], x[1])
                    lag = 0.5 * (n - 1) * dt
                    lead = (rates[0] * lag, rates[1] * lag)
            if valid < n:
                self.gap((n - valid) * dt)
                x = self.x.ravel().tolist()
        self._started = True
        if self._set_measurement(mx / n, my / n, mz / n, n, lead, x[0], x[1]):
            self._correct()

    def _predict(self) -> None:
        """Predict with filterpy on the model :meth:`_set_model` filled and the input in ``_u``."""
        self.x, self.P = predict(self.x, self.P, self._F, self._Q, self._u, self._B)
        self.P_prior = self.P

    def _correct(self) -> None:
        """Correct with filterpy on the measurement :meth:`_set_measurement` filled."""
        self.x, self.P = update(self.x, self.P, self._z, self._R, self.H)

    def _estimate(self, gx: float, gy: float, gz: float) -> Estimate:
        """The estimate after the latest sample, whose gyro read ``(gx, gy, gz)``."""
        x = self.x.ravel().tolist()
        pitch, roll = x[0], x[1]
        pitch_rate, roll_rate = euler_rates((gx - x[2], gy - x[3], gz - x[4]), pitch, roll)
        # A view, not a copy: filterpy returns a new P each sample and nothing writes into an old one.
        return Estimate(pitch, roll, pitch_rate, roll_rate, self.P[:2, :2])

    def update(self, sample: ImuSample) -> Estimate:
        """One sample as a correction period of its own: predict over ``sample.dt``, correct with its tilt."""
        gx, gy, gz = (float(v) for v in sample.gyro)
        ax, ay, az = (float(v) for v in sample.accel)
        self._advance([[gx, gy, gz, ax, ay, az]], sample.dt)
        return self._estimate(gx, gy, gz)

    def update_many(self, samples: Array, dt: float) -> Estimate:
        """Take rows ``[gyro xyz, accel xyz]``, ``dt`` apart, as one correction period; the estimate after the last.

        The closed loop passes one control period's samples: one filterpy
        ``predict`` on the pre-integrated gyro and one ``update`` on the mean
        accelerometer reading (see the module docstring). The rates reported
        are the last sample's gyro less the bias estimate.

        Raises:
            ValueError: If ``samples`` is not a non-empty (n, 6) array.
        """
        rows = imu_rows(samples)
        self._advance(rows, dt)
        return self._estimate(*rows[-1][:3])

    @property
    def gyro_bias(self) -> Array:
        """Current gyro-bias estimate, rad/s."""
        return np.asarray(self.x[2:, 0], dtype=float).copy()


class AccelTiltEstimator:
    """The naive baseline: tilt straight from each accelerometer reading.

    Rates are the raw gyro through the Euler kinematics (no bias estimate). Its
    covariance is the accelerometer's white-noise tilt variance, which says
    nothing about the (much larger) error while the chassis accelerates.
    """

    name = "accel_tilt"

    def __init__(self, imu: ImuSpec, imu_hz: float) -> None:
        """Build the baseline.

        Args:
            imu: IMU figures (for the reported covariance).
            imu_hz: Sample rate, Hz.
        """
        var = (imu.accel_sigma(imu_hz) / GRAVITY) ** 2
        self._cov = np.eye(2) * var

    def reset(self, *, seed: int | None = None) -> None:
        """Nothing to reset."""

    def update(self, sample: ImuSample) -> Estimate:
        """Tilt of this reading's specific force."""
        a = sample.accel
        pitch, roll = tilt_from_accel(float(a[0]), float(a[1]), float(a[2]))
        pitch_rate, roll_rate = euler_rates(sample.gyro, pitch, roll)
        return Estimate(pitch, roll, pitch_rate, roll_rate, self._cov.copy())

    def update_many(self, samples: Array, dt: float) -> Estimate:
        """The tilt of the last of ``samples`` (rows ``[gyro xyz, accel xyz]``): each reading stands alone."""
        del dt
        gx, gy, gz, ax, ay, az = imu_rows(samples)[-1]
        pitch, roll = tilt_from_accel(ax, ay, az)
        pitch_rate, roll_rate = euler_rates((gx, gy, gz), pitch, roll)
        return Estimate(pitch, roll, pitch_rate, roll_rate, self._cov.copy())
