"""PID on estimated chassis pitch and roll, with a pose schedule on the obstacle distance.

Command. Per side ``s`` (left, right) the front and rear link targets are

    u_s = u_ff(d, h) + m_p * v_p + sigma_s * m_r * v_r,

    v_p = -g(d) * (kp e_p + ki I_p + kd de_p),     e_p = pitch (estimated),
    v_r = -(roll_kp e_r + roll_ki I_r + roll_kd de_r),   e_r = z(roll),

where ``m_p = (pitch_mix_front, pitch_mix_rear)`` moves front and rear links
against each other, ``m_r`` the same on one side against the other
(``sigma_left = +1``, ``sigma_right = -1``), ``de`` is the estimator's rate
through a first-order low-pass (``rate_filter_tau``; never a finite difference
of a noisy angle), and ``g(d)`` schedules the pitch gain on the distance ``d``
to the face (piecewise linear through ``gain_knots``; 1 beyond ``ff_range``
and with no face); ``z`` is the terrain settings' deadband
(:func:`~suspension.controllers.terrain_mode.deadband`: an IMU mount a degree off
in roll is not levelled).

Signs. On flat ground a positive front link angle against a negative rear one
*lowers* the nose: the quasi-static model's Jacobian
(:mod:`suspension.controllers.mpc_model`) gives ``d pitch / d v = -0.23`` for front
``+v``, rear ``-v``, and the simulation agrees (front +3.8, rear -3.9 deg
pitch the chassis -0.9 deg). So a nose-up error (``v_p < 0``) is levelled by
``m_p = (-1, +1)`` (front, rear); likewise a left-up roll error by
``m_r = (-1, -1)``. With these defaults and
``g = 1`` the loops regulate: an IMU mount tilted 2 deg in pitch (or roll) on
flat ground moves the *estimated* attitude towards zero, where the opposite
signs ran it away (``tests/test_classical.py`` checks both). Inside the climb
window the tuned schedule ``g(d)`` may be negative: there the tuning's data,
not the flat-ground sign, decide whether the loop pushes back or along.

Feedforward. A rigid rover with its links held stalls at a 32 cm face (the
middle wheel meets the corner below its axle). ``u_ff`` pre-positions the
wheels from the observation's distance and height: it lifts each wheel before
it meets the face and leans the chassis while the rover spans the step. It is
a piecewise-linear schedule of (front, rear) link angles over ``ff_distance``,
scaled by ``h / ff_height_ref`` (zero for no face or a drop), identical on
both sides.

Terrain (:mod:`suspension.controllers.terrain_mode`). The law above runs where
the preview shows a square face across both tracks (the case its schedule was
written for); elsewhere (no face, one track stepping up, a ramp, rocks) the
servos act as levelling springs. The loops above keep running there, so that
their state at a face is what it was before the gate.

Limits. The sum is rate limited (``rate_limit``), clipped to +/-37 deg and into
the five-bar's reachable set. Anti-windup: an integrator only integrates while
the command it feeds is unsaturated (or the error drives it back), and it is
clamped to ``integral_limit``.

Faults (:mod:`suspension.controllers.monitor`). The PID watches its links'
tracking and the IMU's health. A link found stuck is held at the angle
measured when it was flagged and the law above stops: the other three links
are driven as the passive rover's springs (the monitor's ``spring_command``;
its docstring gives the training-world measurements behind it: with a stuck
front link the schedule around it crossed 1 of 24 worlds, the springs 22). One that
does not follow but moves (limp) is reported and commanded as before; an
encoder step (a bias) is measured and subtracted (the law above does not
read the encoders anyway). While the IMU is stale or implausible, the
feedback is frozen: ``v_p`` and ``v_r`` keep their last trusted values and
the integrators and rate filters stop; the feedforward schedule goes on. A
non-finite command is never returned.

The gains and schedule come from ``configs/pid.yaml``, produced by
``python -m suspension.training.tuning`` (see that module).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from suspension.controllers.monitor import FaultMonitor, MonitorSettings
from suspension.controllers.terrain_mode import FaceGate, Leveller, TerrainSettings, deadband
from suspension.settings import SettingsError, check_range, load_yaml
from suspension.sim.kinematics import LINK_LIMIT, shipped_fivebar
from suspension.task.observation import Observation
from suspension.types import Array

CONFIG_DIR = Path(__file__).with_name("configs")
DEFAULT_CONFIG = CONFIG_DIR / "pid.yaml"


@dataclass(frozen=True)
class PIDSettings:
    """Gains and schedule of the PID controller (angles in rad unless named _deg)."""

    kp: float = 2.0
    """Pitch proportional gain, rad of link per rad of pitch."""
    ki: float = 0.5
    """Pitch integral gain, rad of link per (rad s) of pitch."""
    kd: float = 0.1
    """Pitch derivative gain on the estimated pitch rate, rad of link per rad/s."""
    roll_kp: float = 2.0
    """Roll proportional gain."""
    roll_ki: float = 0.5
    """Roll integral gain."""
    roll_kd: float = 0.1
    """Roll derivative gain on the estimated roll rate."""
    pitch_mix_front: float = -1.0
    """Weight of the pitch loop on the front links (module docstring: the sign that levels the chassis)."""
    pitch_mix_rear: float = 1.0
    """Weight of the pitch loop on the rear links (against the front: that changes pitch)."""
    roll_mix_front: float = -1.0
    """Weight of the roll loop on the front links (left side; the right side gets the negative)."""
    roll_mix_rear: float = -1.0
    """Weight of the roll loop on the rear links (left side; the right side gets the negative)."""
    integral_limit: float = 0.3
    """Clamp on each integrator's contribution, rad of link."""
    rate_filter_tau: float = 0.02
    """Time constant of the low-pass on the estimated rates, s (0: none)."""
    rate_limit: float = 8.0
    """Largest change of a link target, rad/s."""
    gain_distance: tuple[float, ...] = (-1.0, 1.0)
    """Distances to the face (m, increasing) at which the pitch-gain multiplier is given."""
    gain_knots: tuple[float, ...] = (1.0, 1.0)
    """Pitch-gain multiplier g(d) at ``gain_distance`` (held beyond the ends; 1 with no face; negative: the
    loop pushes the pitch along instead of back, where the climb's data ask for it)."""
    ff_distance: tuple[float, ...] = (-1.0, 1.0)
    """Distances to the face (m, increasing) of the feedforward knots."""
    ff_front_deg: tuple[float, ...] = (0.0, 0.0)
    """Front link feedforward at ``ff_distance``, deg (for a step of ``ff_height_ref``)."""
    ff_rear_deg: tuple[float, ...] = (0.0, 0.0)
    """Rear link feedforward at ``ff_distance``, deg (for a step of ``ff_height_ref``)."""
    ff_height_ref: float = 0.32
    """Step height the feedforward is written for, m; other heights scale it linearly."""
    ff_range: float = 1.5
    """Feedforward acts only within this distance of the face, m (beyond: zero)."""
    terrain: TerrainSettings = field(default_factory=TerrainSettings.load)
    """Where the law above runs (a square face on the preview) and the levelling springs elsewhere
    (:mod:`suspension.controllers.terrain_mode`)."""

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "roll_kp", "roll_ki", "roll_kd"):
            check_range(name, getattr(self, name), 0.0, 100.0)
        for name in ("pitch_mix_front", "pitch_mix_rear", "roll_mix_front", "roll_mix_rear"):
            check_range(name, getattr(self, name), -5.0, 5.0)
        check_range("integral_limit", self.integral_limit, 0.0, 2.0, unit="rad")
        check_range("rate_filter_tau", self.rate_filter_tau, 0.0, 1.0, unit="s")
        check_range("rate_limit", self.rate_limit, 0.1, 100.0, unit="rad/s")
        check_range("ff_height_ref", self.ff_height_ref, 0.05, 0.45, unit="m")
        check_range("ff_range", self.ff_range, 0.0, 10.0, unit="m")
        _check_knots("gain", self.gain_distance, self.gain_knots, lo=-20.0, hi=20.0)
        _check_knots("ff_front_deg", self.ff_distance, self.ff_front_deg, lo=-37.0, hi=37.0)
        _check_knots("ff_rear_deg", self.ff_distance, self.ff_rear_deg, lo=-37.0, hi=37.0)

    @classmethod
    def load(cls, path: str | Path = DEFAULT_CONFIG) -> PIDSettings:
        """Load settings from YAML (unknown keys are errors)."""
        return load_yaml(cls, path)


def _check_knots(name: str, xs: tuple[float, ...], ys: tuple[float, ...], *, lo: float, hi: float) -> None:
    if len(xs) != len(ys) or len(xs) < 2:
        raise SettingsError(f"{name}: need matching knot lists of 2 or more, got {len(xs)} and {len(ys)}")
    if any(b <= a for a, b in itertools.pairwise(xs)):
        raise SettingsError(f"{name}: knot distances must increase, got {list(xs)}")
    for i, y in enumerate(ys):
        check_range(f"{name}[{i}]", y, lo, hi)


@dataclass
class _Loop:
    """One PID loop's memory."""

    integral: float = 0.0
    rate: float = 0.0


@dataclass
class PIDController:
    """Scheduled PID on pitch and roll with an obstacle-distance feedforward (see module docstring)."""

    settings: PIDSettings = field(default_factory=PIDSettings.load)
    name: str = "pid"
    actuation: str = "servo"

    def __post_init__(self) -> None:
        s = self.settings
        self._fivebar = shipped_fivebar()
        self._ff_d = np.asarray(s.ff_distance, float)
        self._ff_f = np.radians(np.asarray(s.ff_front_deg, float))
        self._ff_r = np.radians(np.asarray(s.ff_rear_deg, float))
        self._g_d = np.asarray(s.gain_distance, float)
        self._g_k = np.asarray(s.gain_knots, float)
        self.monitor = FaultMonitor()
        self.gate = FaceGate(s.terrain)
        self.leveller = Leveller(s.terrain)
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        """Clear integrators, filters and the last command (the controller is deterministic)."""
        del seed
        self.gate.reset()
        self.leveller.reset()
        self.mode = ""
        """What the last :meth:`act` ran: ``pid``, ``levelling springs`` or ``fault springs``."""
        self._pitch = _Loop()
        self._roll = _Loop()
        self._last: Array | None = None
        self._sat_p = 0.0
        self._sat_r = 0.0
        self._vp = 0.0
        self._vr = 0.0
        self.monitor.reset()

    def feedforward(self, distance: float, height: float) -> tuple[float, float]:
        """Scheduled (front, rear) link angles for a face ``distance`` m ahead, ``height`` m tall."""
        front, rear = self.schedule(np.array([distance]), height)
        return float(front[0]), float(rear[0])

    def schedule(self, distances: ArrayLike, height: float) -> tuple[Array, Array]:
        """:meth:`feedforward` at many distances at once: (front, rear) arrays, rad."""
        s = self.settings
        d = np.asarray(distances, float)
        if height <= 0.0:
            return np.zeros_like(d), np.zeros_like(d)
        scale = np.where(np.abs(d) > s.ff_range, 0.0, height / s.ff_height_ref)
        return scale * np.interp(d, self._ff_d, self._ff_f), scale * np.interp(d, self._ff_d, self._ff_r)

    def gain(self, distance: float, height: float) -> float:
        """Pitch-gain multiplier g(d)."""
        if height <= 0.0 or abs(distance) > self.settings.ff_range:
            return 1.0
        return float(np.interp(distance, self._g_d, self._g_k))

    def _filter(self, loop: _Loop, rate: float, dt: float) -> float:
        tau = self.settings.rate_filter_tau
        a = dt / (tau + dt) if tau > 0.0 else 1.0
        loop.rate += a * (rate - loop.rate)
        return loop.rate

    def _pid(
        self, loop: _Loop, e: float, rate: float, gains: tuple[float, float, float], sat: float, dt: float
    ) -> float:
        s = self.settings
        kp, ki, kd = gains
        de = self._filter(loop, rate, dt)
        # Conditional integration: hold the integrator while its output is saturated in the error's direction.
        if sat == 0.0 or np.sign(sat) != np.sign(e):
            loop.integral += e * dt
        if ki > 0.0:
            lim = s.integral_limit / ki
            loop.integral = min(max(loop.integral, -lim), lim)
        return -(kp * e + ki * loop.integral + kd * de)

    def act(self, obs: Observation) -> Array:
        """Link targets (rad, paper order) for one observation (integrators and limits use ``obs.dt``)."""
        cmd = self._act(obs)
        self.leveller.sent(cmd, obs)  # the servo replay sees every target, whatever the mode
        return cmd

    def _act(self, obs: Observation) -> Array:
        self.mode = "fault springs"
        s, dt = self.settings, obs.dt
        self.monitor.observe(obs)
        obs = self.monitor.clean(obs)
        if self.monitor.springs:  # a stuck link: the servos act as the passive rover's springs
            cmd = self.monitor.command(self.monitor.spring_command(obs), obs)
            self._last = cmd.copy()
            return cmd
        g = self.gain(obs.distance, obs.obstacle_height)
        if self.monitor.imu_trusted:
            vp = g * self._pid(self._pitch, obs.pitch, obs.pitch_rate, (s.kp, s.ki, s.kd), self._sat_p, dt)
            e_r = deadband(obs.roll, self.leveller.deadband)  # not the IMU mount's error (terrain_mode)
            vr = self._pid(self._roll, e_r, obs.roll_rate, (s.roll_kp, s.roll_ki, s.roll_kd), self._sat_r, dt)
            self._vp, self._vr = vp, vr
        else:
            vp, vr = self._vp, self._vr  # frozen feedback on a stale or implausible IMU
        self.mode = "levelling springs"
        if not self.gate.manoeuvre(obs, self.monitor.imu_trusted):  # no square face ahead: the levelling springs
            cmd = self.leveller.command(obs, self.monitor)
            self._sat_p = self._sat_r = 0.0
            self._last = cmd.copy()
            return cmd
        self.mode = "pid"
        ff_f, ff_r = self.feedforward(obs.distance, obs.obstacle_height)
        raw = np.empty(4)
        for sign, (rear, front) in ((1.0, (0, 2)), (-1.0, (1, 3))):
            raw[front] = ff_f + s.pitch_mix_front * vp + sign * s.roll_mix_front * vr
            raw[rear] = ff_r + s.pitch_mix_rear * vp + sign * s.roll_mix_rear * vr
        # minimum/maximum, not np.clip: the same values at a fraction of np.clip's Python-side cost on 4 values.
        cmd = np.minimum(np.maximum(raw, -LINK_LIMIT), LINK_LIMIT)
        if self._last is not None:
            step = s.rate_limit * dt
            cmd = np.minimum(np.maximum(cmd, self._last - step), self._last + step)
        for rear, front in ((0, 2), (1, 3)):
            cmd[front], cmd[rear] = self._fivebar.clip(float(cmd[front]), float(cmd[rear]), LINK_LIMIT)
        # Saturation seen by each loop: the sign of the part of its command that was cut off.
        cut = raw - cmd
        self._sat_p = float(np.sign(s.pitch_mix_front * (cut[2] + cut[3]) + s.pitch_mix_rear * (cut[0] + cut[1])))
        self._sat_r = float(np.sign(s.roll_mix_front * (cut[2] - cut[3]) + s.roll_mix_rear * (cut[0] - cut[1])))
        # Anti-windup wants the sign of the error that would deepen saturation: v = -g k e, so flip, and
        # flip again where the schedule's g is negative (else the integrator winds up exactly when it should hold).
        self._sat_p, self._sat_r = -float(np.sign(g)) * self._sat_p, -self._sat_r
        cmd = self.monitor.command(cmd, obs)
        self._last = cmd.copy()
        return cmd


def make_pid(
    config: str | Path | None = None, settings: PIDSettings | None = None, monitor: bool = True, **kwargs: object
) -> PIDController:
    """Build the PID controller from ``settings``, a YAML ``config`` path, or the shipped gains.

    ``monitor=False`` turns fault detection and the safe behaviour off (for comparison).
    """
    if settings is None:
        settings = PIDSettings.load(config or DEFAULT_CONFIG)
    elif config is not None:
        raise ValueError("give either config or settings, not both")
    if kwargs:
        raise TypeError(f"unknown PID option(s): {', '.join(sorted(kwargs))}")
    ctrl = PIDController(settings=settings)
    if not monitor:
        ctrl.monitor = FaultMonitor(MonitorSettings(enabled=False))
    return ctrl


def pid_sources(config: str | Path | None = None, settings: PIDSettings | None = None, **kwargs: object) -> list[Path]:
    """The files :func:`make_pid` reads with these options: its YAML and the terrain settings'.

    (The terrain file is its ``terrain`` block's default.) None when ``settings`` are given.
    """
    from suspension.controllers import terrain_mode

    # DEFAULT_CONFIG is read at call time, as make_pid reads it.
    return [] if settings is not None else [Path(config or DEFAULT_CONFIG), Path(terrain_mode.DEFAULT_CONFIG)]


__all__ = ["DEFAULT_CONFIG", "PIDController", "PIDSettings", "make_pid", "pid_sources"]
