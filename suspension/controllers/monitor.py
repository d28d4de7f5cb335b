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

Safe behaviour (the same for every controller that uses the monitor):

* a flagged link that barely moved while it was not following (under
  ``stuck_motion_deg``, 3 deg, over the persistence window) is *stuck*: it is
  held at the angle measured when it was flagged, so its command stays there
  (the servo is not fought, and the MPC plans around it). A flagged link that
  moved (a limp servo swinging with the chain, or a biased encoder tracking
  its command with an offset) is reported as *not following* and commanded
  as before: the suite measured that holding such a link costs more than it
  saves (``suspension-eval suite --faults`` against ``--no-monitor``);
* while the IMU is untrusted, attitude feedback is frozen (each controller's
  docstring says how);
* a non-finite command is never returned: the last finite one (initially the
  rest pose) is, and the event is recorded.

``events`` lists ``(t, what)`` for every detection, which the harness reports
as the episode's ``detected`` metric.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from suspension.settings import check_range
from suspension.sim.kinematics import LINK_LIMIT, shipped_fivebar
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
        self._expected: Array | None = None
        self._last_cmd: Array | None = None
        self._over = np.zeros(4)
        self._run_start = np.zeros(4)
        self._flagged = False
        self._distrust_until = -math.inf
        self._imu_flagged = ""
        self._last_finite = np.zeros(4)

    def observe(self, obs: Observation) -> None:
        """Update the link residuals and the IMU's health from one observation (call first in ``act``)."""
        s = self.settings
        if not s.enabled:
            return
        links = np.asarray(obs.link_angles, dtype=float)
        if self._expected is None:
            self._expected = links.copy()
        elif self._last_cmd is not None:
            a = obs.dt / (s.servo_tau + obs.dt) if s.servo_tau > 0.0 else 1.0
            self._expected = self._expected + a * (self._last_cmd - self._expected)
            if not np.all(np.isfinite(self._expected)):
                self._expected = np.where(np.isfinite(self._expected), self._expected, links)
            residual = np.abs(links - self._expected)
            bad = ~np.isfinite(residual) | (residual > self._threshold)
            starting = bad & (self._over == 0.0)
            self._run_start = np.where(starting, links, self._run_start)
            self._over = np.where(bad, self._over + obs.dt, 0.0)
            for i in np.flatnonzero(self._over >= s.persistence - 1e-9).tolist():
                if self._flagged:
                    break  # one link fault at a time (see the module docstring)
                self._flagged = True
                angle = float(links[i]) if math.isfinite(float(links[i])) else 0.0
                moved = abs(angle - float(self._run_start[i]))
                if moved < math.radians(s.stuck_motion_deg):
                    self.held[i] = angle
                    self.events.append((obs.t, f"{LINKS[i]} link stuck"))
                else:
                    self.events.append((obs.t, f"{LINKS[i]} link not following"))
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

    def clean(self, obs: Observation) -> Observation:
        """``obs`` with its non-finite readings replaced; ``obs`` itself when every value is finite.

        Encoder angles are replaced by the modelled ones, rates by 0, and a
        non-finite distance or height reads as no face ahead.
        """
        links, rates = np.asarray(obs.link_angles, float), np.asarray(obs.link_rates, float)
        ok_links, ok_rates = bool(np.all(np.isfinite(links))), bool(np.all(np.isfinite(rates)))
        ok_face = math.isfinite(obs.distance) and math.isfinite(obs.obstacle_height)
        if ok_links and ok_rates and ok_face:
            return obs
        model = self._expected if self._expected is not None and np.all(np.isfinite(self._expected)) else None
        fields: dict[str, object] = {}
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
        if not np.all(np.isfinite(out)):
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


__all__ = ["FaultMonitor", "MonitorSettings"]
