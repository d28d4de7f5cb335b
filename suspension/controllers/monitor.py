"""A fault monitor shared by the active controllers: what they can notice from what they observe.

Link tracking. A healthy servo follows its command with a lag; the monitor
models it as a first-order response to the last command,

    e_{n} = e_{n-1} + a (c_{n-1} - e_{n-1}),   a = dt / (tau + dt),

and flags link ``i`` when the measured angle departs from ``e_i`` by more than
``threshold_deg`` for ``persistence`` s in a row (a limp servo, a stuck one,
a biased encoder all show as a link that does not follow). ``c`` is the
command clipped into the five-bar's reachable set, as the sim applies it. The
thresholds (10 deg for 0.3 s) were set from fault-free runs on the training
heights 0.26/0.29/0.31 m, noise seeds 1000 and 1001, never the evaluation
heights: there no residual of the PID or the MPC passed 8 deg at all, and the
PID's longest excursion beyond 6 deg lasted 0.2 s (``tests/test_faults.py``
checks that no fault-free training run is flagged). So an encoder bias under
about 10 deg goes unnoticed. A flagged link stays flagged for the episode, and
the monitor then flags no other link: it assumes one link fault at a time
(with one link held, the chain loads the others differently and they lag
legitimately).

IMU. The estimate is *stale* while ``Observation.imu_age > 0`` (no sample has
reached the estimator since the last control step) and *implausible* while
the estimated pitch or roll rate exceeds ``rate_limit`` (2.5 rad/s; the
fastest true pitch rate of a fault-free traversal of the training heights is
1.3 rad/s). Either makes the IMU untrusted until ``imu_holdoff`` s after the
last stale or implausible observation.

Encoder steps. The link rates come from the servo, not from differencing the
encoder, so over one control period a link's angle must change by what its
rates integrate to (trapezoid rule). A reading that moves more than
``encoder_step_deg`` (4 deg) beyond that is an encoder step, a bias appearing:
its size is measured and subtracted from every later reading (:meth:`clean`),
so the controller sees the true angle again. Over 76 fault-free training runs
(PID and MPC on field worlds 1000-1023, the paper heights 0.26/0.29/0.31 m with
seeds 1000-1001, terrain worlds 1000-1007) the largest mismatch was 1.6 deg; a
12 deg bias is measured within 0.2 deg, one control period after it appears.
A bias that creeps in slowly, or one under 4 deg, is not seen this way.

Safe behaviour (the same for every controller that uses the monitor), per what
was found; the numbers are the field protocol's *training* worlds 1000-1023
(``python benchmarks/faults.py --seed 1000 --worlds 24``), each fault 0.3 m
before the face, on which the passive springs cross 22/24:

* **a stuck link** (flagged, and it moved under ``stuck_motion_deg``, 3 deg, over
  the persistence window) is held at the angle measured when it was flagged,
  and **the other three links become the passive rover's springs**
  (:meth:`spring_command`: 50 N m/rad and 5 N m s/rad written through the
  servo's nominal P and D gains; the servo's own integral term is left to act,
  which pulls the links back to rest over seconds). Why: the controllers'
  own laws stall. A front link held where the PID has it 0.3 m before the
  face (+10 to +12 deg) carries the middle wheel 5 cm low against the line
  through the outer wheels (:func:`middle_lift`); with that link held the
  rear one can lift the middle wheel at most 8 cm above that line, where
  meeting the corner with the outer wheels on their surfaces takes half the
  step (16 cm). The PID's schedule meanwhile drives that rear link to -35 deg
  and the middle wheel stalls under the corner (world 1002: 8 s at the face,
  the rover yawing past 20 deg). The MPC plans around the held link (pinned
  in its QP) but stalls its rear wheels when a rear link is held near 0
  (world 1001: both rear wheels at the face for the last 5 s, the front links
  at -28 and -36 deg). Crossings with a stuck rear / front link:

  ========================================================  ===========  ===========
  after a stuck link is flagged                             pid          mpc
  ========================================================  ===========  ===========
  the controller's own law around the held link (before)    6/24  1/24   15/24 21/24
  every other link to rest (stiff)                          4/12  0/12   -
  the PID hands over to the MPC's pinned plan               6/12  5/12   -
  springs, the servo's integral cancelled (the passive)     23/24 21/24  -
  springs keeping half the servo's damping                  10/12 10/12  10/12 10/12
  springs at rest 0, 20 N m/rad                             8/24  19/24  -
  springs at rest 0, 30 N m/rad                             19/24 21/24  -
  springs at rest 0, 40 N m/rad                             21/24 20/24  -
  springs at rest 0, 50 N m/rad                             24/24 19/24  12/12 12/12
  springs, the partner's rest re-centred always             19/24 23/24  24/24 24/24
  springs, re-centred when the middle wheel is low          24/24 23/24  24/24 24/24
  ========================================================  ===========  ===========

  The last row is shipped (:func:`spring_rest`). x/12: worlds 1000-1011 only;
  the candidates cancelled the servo's damping to 0, the shipped law to the
  springs' 5 N m s/rad; the one PID miss, world 1004, is one the passive
  stalls on too. The cost is the passive's pitch: peaks 17.5 / 16.1 deg (PID)
  and 16.5 / 18.0 deg (MPC), against 14.7 and 14.6 without the fault. The
  springs stay on for the episode unless the held link then moves more than
  ``release_deg`` (12 deg) from its held angle: a stuck servo yields at most
  5.4 deg under load (96 training runs), while a limp link that rested for
  the window and was taken for stuck swings 28-48 deg away (17 runs). It is
  then released (``"link moving: not stuck"``) and treated as below;
* **a flagged link that moved** (a limp servo swinging with the chain, or a
  biased encoder the step check missed) is reported as *not following* and
  commanded as before: with a limp rear or front link the PID and the MPC
  cross 24/24 that way (peaks 14.6-14.8 deg), where the PID with the springs
  crossed 22/24 (rear, 18.0 deg) and 23/24 (front, 15.8 deg);
* **an encoder step** is subtracted (above): the controller goes on as without
  the fault (PID and MPC 24/24 at their fault-free peaks, where the MPC crossed
  11/24 before, holding the biased link as stuck 12 deg off);
* while **the IMU is untrusted**, attitude feedback is frozen (each
  controller's docstring says how): with a 1 s dropout both cross 24/24 (PID
  15.1 deg, MPC 14.6);
* a non-finite command is never returned: the last finite one (initially the
  rest pose) is, and the event is recorded.

``MonitorSettings(springs=False)`` keeps the controller's own law around a held
link (the behaviour before the fallback). ``events`` lists ``(t, what)`` for
every detection, which the harness reports as the episode's ``detected`` metric.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from suspension.settings import check_range
from suspension.sim.kinematics import LINK_LIMIT, FiveBar, shipped_fivebar
from suspension.sim.physics import PhysicsSettings
from suspension.task.faults import LINKS
from suspension.task.observation import NO_OBSTACLE_DISTANCE, Observation
from suspension.types import Array


@dataclass(frozen=True)
class MonitorSettings:
    """Thresholds of the fault monitor."""

    threshold_deg: float = 10.0
    """Tracking residual beyond which a link counts as not following, deg."""
    persistence: float = 0.3
    """How long the residual must stay beyond the threshold, s."""
    servo_tau: float = 0.05
    """Time constant of the modelled servo response, s."""
    rate_limit: float = 2.5
    """Estimated pitch or roll rate beyond which the IMU is implausible, rad/s."""
    imu_holdoff: float = 0.5
    """The IMU stays untrusted this long after its last stale or implausible observation, s."""
    stuck_motion_deg: float = 3.0
    """A flagged link that moved less than this over its persistence window is stuck (held), deg."""
    release_deg: float = 12.0
    """A held link that moves this far from its held angle is not stuck (a limp link that was resting): it is
    released, deg."""
    encoder_step_deg: float = 4.0
    """An encoder reading that moves this much more in one control period than the link's rate says is an
    encoder step (a bias): it is measured and subtracted from then on, deg (0: never)."""
    springs: bool = True
    """With a link stuck, drive the other three as the passive rover's springs (``False``: the controller's own
    law goes on around the held link, the behaviour before the fallback)."""
    spring_rate: float = PhysicsSettings.spring_rate
    """Rate of the emulated springs, N m/rad (the passive rover's)."""
    spring_damping: float = PhysicsSettings.spring_damping
    """Damping the emulated springs keep, N m s/rad (the passive rover's)."""
    servo_kp: float = PhysicsSettings.servo_kp
    """The link servo's nominal P gain, N m/rad (what the emulated spring's command is written through)."""
    servo_kd: float = PhysicsSettings.servo_kd
    """The link servo's nominal D gain on the link rate, N m s/rad (cancelled down to ``spring_damping``)."""
    enabled: bool = True
    """Detect and degrade; ``False`` (``--no-monitor``, for comparison): detect nothing, keep only the
    guard against non-finite commands."""

    def __post_init__(self) -> None:
        check_range("threshold_deg", self.threshold_deg, 0.5, 37.0, unit="deg")
        check_range("persistence", self.persistence, 0.0, 5.0, unit="s")
        check_range("servo_tau", self.servo_tau, 0.0, 1.0, unit="s")
        check_range("rate_limit", self.rate_limit, 0.1, 50.0, unit="rad/s")
        check_range("imu_holdoff", self.imu_holdoff, 0.0, 10.0, unit="s")
        check_range("stuck_motion_deg", self.stuck_motion_deg, 0.0, 37.0, unit="deg")
        check_range("release_deg", self.release_deg, 0.0, 74.0, unit="deg")
        check_range("encoder_step_deg", self.encoder_step_deg, 0.0, 37.0, unit="deg")
        check_range("spring_rate", self.spring_rate, 0.0, 1e4, unit="N m/rad")
        check_range("spring_damping", self.spring_damping, 0.0, 1e3, unit="N m s/rad")
        check_range("servo_kp", self.servo_kp, 1.0, 1e5, unit="N m/rad")
        check_range("servo_kd", self.servo_kd, 0.0, 1e4, unit="N m s/rad")


@dataclass
class FaultMonitor:
    """Link-tracking and IMU-health monitor (see the module docstring)."""

    settings: MonitorSettings = field(default_factory=MonitorSettings)

    def __post_init__(self) -> None:
        self._threshold = math.radians(self.settings.threshold_deg)
        self._fivebar = shipped_fivebar()
        self.reset()

    def reset(self) -> None:
        """Forget every detection and the modelled servo state."""
        self.events: list[tuple[float, str]] = []
        """Detections as ``(t, what)``."""
        self.held: dict[int, float] = {}
        """Flagged links (paper index) and the angle each is held at, rad."""
        self.imu_trusted = True
        """Whether attitude feedback may be used now."""
        self.encoder_offset = np.zeros(4)
        """Measured encoder steps (a bias), subtracted from the readings, rad."""
        self.spring_rest: Array | None = None
        """Rest angles of the emulated springs once a stuck link has switched them on (``None``: off), rad."""
        self._expected: Array | None = None
        self._last_cmd: Array | None = None
        self._over = np.zeros(4)
        self._run_start = np.zeros(4)
        self._flagged = False
        self._distrust_until = -math.inf
        self._imu_flagged = ""
        self._last_finite = np.zeros(4)
        self._prev_raw: Array | None = None
        self._prev_rates: Array | None = None

    @property
    def springs(self) -> bool:
        """Whether the fallback drives the links as springs now (a stuck link was found; see the module docstring)."""
        return self.spring_rest is not None

    def observe(self, obs: Observation) -> None:
        """Update the link residuals and the IMU's health from one observation (call first in ``act``)."""
        s = self.settings
        if not s.enabled:
            return
        links = self._encoder_steps(obs)
        if self._expected is None:
            self._expected = links.copy()
        elif self._last_cmd is not None:
            a = obs.dt / (s.servo_tau + obs.dt) if s.servo_tau > 0.0 else 1.0
            self._expected = self._expected + a * (self._last_cmd - self._expected)
            if not np.isfinite(self._expected).all():
                self._expected = np.where(np.isfinite(self._expected), self._expected, links)
            residual = np.abs(links - self._expected)
            bad = ~np.isfinite(residual) | (residual > self._threshold)
            starting = bad & (self._over == 0.0)
            self._run_start = np.where(starting, links, self._run_start)
            self._over = np.where(bad, self._over + obs.dt, 0.0)
            for i in (self._over >= s.persistence - 1e-9).nonzero()[0].tolist():
                if self._flagged:
                    break  # one link fault at a time (see the module docstring)
                self._flagged = True
                angle = float(links[i]) if math.isfinite(float(links[i])) else 0.0
                moved = abs(angle - float(self._run_start[i]))
                if moved < math.radians(s.stuck_motion_deg):
                    self.held[i] = angle
                    self.events.append((obs.t, f"{LINKS[i]} link stuck"))
                    if s.springs:
                        self.spring_rest = spring_rest(i, angle, self._fivebar)
                else:
                    self.events.append((obs.t, f"{LINKS[i]} link not following"))
        for i, angle in list(self.held.items()):
            if abs(float(links[i]) - angle) > math.radians(s.release_deg):
                # A stuck servo yields a few degrees under load; this one swings with the chain.
                del self.held[i]
                self.spring_rest = None
                self.events.append((obs.t, f"{LINKS[i]} link moving: not stuck"))
        stale = obs.imu_age > 0.0
        rates = (obs.pitch_rate, obs.roll_rate, obs.pitch, obs.roll)
        implausible = not all(map(math.isfinite, rates)) or max(abs(obs.pitch_rate), abs(obs.roll_rate)) > s.rate_limit
        if stale or implausible:
            what = "stale imu" if stale else "implausible imu"
            if self.imu_trusted or what != self._imu_flagged:
                self.events.append((obs.t, what))
            self._imu_flagged = what
            self._distrust_until = obs.t + s.imu_holdoff
        self.imu_trusted = obs.t >= self._distrust_until - 1e-9
        if self.imu_trusted:
            self._imu_flagged = ""

    def _encoder_steps(self, obs: Observation) -> Array:
        """The encoder angles with measured steps removed; a new step (a bias appearing) is measured here.

        The link rates come from the servo, not from differencing the encoder, so a link's angle
        must change over a period by what its rates integrate to (trapezoid rule). A reading that
        jumps ``encoder_step_deg`` beyond that is an encoder step: its size is added to
        :attr:`encoder_offset` (one link fault at a time, as for the tracking check).
        """
        s = self.settings
        raw = np.asarray(obs.link_angles, dtype=float)
        rates = np.asarray(obs.link_rates, dtype=float)
        if s.encoder_step_deg > 0.0 and self._prev_raw is not None and self._prev_rates is not None:
            step = raw - self._prev_raw - 0.5 * obs.dt * (rates + self._prev_rates)
            jumped = np.isfinite(step) & (np.abs(step) > math.radians(s.encoder_step_deg))
            for i in jumped.nonzero()[0].tolist():
                if self._flagged:
                    break
                self._flagged = True
                self.encoder_offset[i] += float(step[i])
                self.events.append((obs.t, f"{LINKS[i]} encoder step {math.degrees(float(step[i])):+.1f} deg"))
        self._prev_raw, self._prev_rates = raw.copy(), rates.copy()
        return raw - self.encoder_offset if self.encoder_offset.any() else raw

    def spring_command(
        self, obs: Observation, rest: Array | None = None, rate: float | None = None, damping: float | None = None
    ) -> Array:
        """Link targets that make the servos act as the passive rover's torsion springs (the stuck-link fallback).

        A position servo gives ``kp (c - q) - kd dq/dt``; the command

            c = q + (k (q_rest - q) + (kd - b) dq/dt) / kp

        turns that into ``k (q_rest - q) - b dq/dt`` (``k``, ``b`` the springs' rate and damping,
        ``kp``, ``kd`` the servo's nominal gains), one control period late. ``obs`` is the cleaned
        observation; the held link's target is set by :meth:`command`. ``rest`` (paper order, rad)
        replaces the springs' rest pose, ``rate`` and ``damping`` their rate and damping (the levelling
        springs of :mod:`suspension.controllers.terrain_mode`).
        """
        s = self.settings
        k = s.spring_rate if rate is None else rate
        b = s.spring_damping if damping is None else damping
        if rest is None:
            rest = self.spring_rest if self.spring_rest is not None else np.zeros(4)
        q = np.asarray(obs.link_angles, dtype=float)
        dq = np.asarray(obs.link_rates, dtype=float)
        cmd = q + (k * (rest - q) + (s.servo_kd - b) * dq) / s.servo_kp
        cmd = np.minimum(np.maximum(cmd, -LINK_LIMIT), LINK_LIMIT)
        for rear, front in ((0, 2), (1, 3)):
            cmd[front], cmd[rear] = self._fivebar.clip(float(cmd[front]), float(cmd[rear]), LINK_LIMIT)
        return cmd

    def clean(self, obs: Observation) -> Observation:
        """``obs`` with its non-finite readings replaced and measured encoder steps removed.

        ``obs`` itself when every value is finite and no encoder step was found. Encoder angles are
        replaced by the modelled ones, rates by 0, and a non-finite distance or height reads as no
        face ahead.
        """
        links, rates = np.asarray(obs.link_angles, float), np.asarray(obs.link_rates, float)
        ok_links, ok_rates = bool(np.isfinite(links).all()), bool(np.isfinite(rates).all())
        ok_face = math.isfinite(obs.distance) and math.isfinite(obs.obstacle_height)
        stepped = bool(self.encoder_offset.any())
        if ok_links and ok_rates and ok_face and not stepped:
            return obs
        model = self._expected if self._expected is not None and np.isfinite(self._expected).all() else None
        fields: dict[str, object] = {}
        if stepped:
            links = links - self.encoder_offset
            fields["link_angles"] = links
        if not ok_links:
            fields["link_angles"] = np.where(np.isfinite(links), links, model if model is not None else 0.0)
        if not ok_rates:
            fields["link_rates"] = np.where(np.isfinite(rates), rates, 0.0)
        if not ok_face:
            fields["distance"], fields["obstacle_height"] = NO_OBSTACLE_DISTANCE, 0.0
        return dataclasses.replace(obs, **fields)  # type: ignore[arg-type]

    def command(self, cmd: Array | None, obs: Observation) -> Array:
        """The command to send: held links at their held angles, never non-finite (call last in ``act``)."""
        out = np.array(cmd, dtype=float) if cmd is not None else self._last_finite.copy()
        for i, angle in self.held.items():
            out[i] = angle
        if not np.isfinite(out).all():
            self.events.append((obs.t, "non-finite command"))
            out = self._last_finite.copy()
        self._last_finite = out.copy()
        # The servo follows the command as the sim applies it: clipped into the reachable set.
        expected = out.copy()
        for rear, front in ((0, 2), (1, 3)):
            expected[front], expected[rear] = self._fivebar.clip(float(out[front]), float(out[rear]), LINK_LIMIT)
        self._last_cmd = expected
        return out

    @property
    def detected(self) -> bool:
        """Whether anything has been detected this episode."""
        return bool(self.events)


def middle_lift(fivebar: FiveBar, theta_front: ArrayLike, theta_rear: ArrayLike) -> Array:
    """Height of the middle wheel's centre above the line through the front and rear ones, chassis frame, m."""
    p = fivebar.pose(theta_front, theta_rear)
    t = (p.C[..., 0] - p.R[..., 0]) / (p.F[..., 0] - p.R[..., 0])
    return np.asarray(p.C[..., 1] - (p.R[..., 1] + t * (p.F[..., 1] - p.R[..., 1])))


def spring_rest(stuck: int, angle: float, fivebar: FiveBar | None = None) -> Array:
    """Rest angles of the emulated springs with link ``stuck`` (paper index) held at ``angle`` rad.

    Every spring rests at 0, as the passive rover's, except the stuck link's partner on its side
    when the held angle lowers the middle wheel against the line through the outer two below
    where the rest pose has it (:func:`middle_lift`; a front link held swung back, a rear one
    swung forward): that spring's rest is then the angle, nearest 0, that puts the middle wheel
    back at its rest-pose lift. A middle wheel carried low meets the face low and cannot be
    raised enough by the one link left (see the module docstring).
    """
    fb = fivebar or shipped_fivebar()
    rest = np.zeros(4)
    partner = _PARTNER[stuck]
    front = stuck in (2, 3)
    ref = float(middle_lift(fb, 0.0, 0.0))
    grid = np.linspace(-LINK_LIMIT, LINK_LIMIT, 741)
    held = np.full_like(grid, angle)
    tf, tr = (held, grid) if front else (grid, held)
    if float(middle_lift(fb, *((angle, 0.0) if front else (0.0, angle)))) >= ref:
        return rest
    lift = middle_lift(fb, tf, tr)
    ok = fb.reachable(tf, tr) & np.isfinite(lift) & (lift >= ref)
    if np.any(ok):
        rest[partner] = float(grid[ok][np.argmin(np.abs(grid[ok]))])
    else:  # nothing reaches the rest lift: the most lift there is
        ok = fb.reachable(tf, tr) & np.isfinite(lift)
        if np.any(ok):
            rest[partner] = float(grid[ok][np.argmax(lift[ok])])
    return rest


_PARTNER = {0: 2, 2: 0, 1: 3, 3: 1}
"""The other link of a link's side (paper indices)."""

__all__ = ["FaultMonitor", "MonitorSettings", "middle_lift", "spring_rest"]
