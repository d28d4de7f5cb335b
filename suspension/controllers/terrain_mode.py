"""What a classical controller does where its step manoeuvre does not apply: the face gate and the levelling springs.

The PID's schedule and the MPC's posture plan are written for a square face across
the path: both wheel tracks rise (or fall) together. On ground they were not
written for (one track stepping up, a ramp, rocks, rough ground) the rigidly held
links of either did worse than the passive springs. So each controller runs its
manoeuvre only where the terrain preview shows such a face, and elsewhere drives
its servos as the passive rover's springs about a rest pose that its attitude
feedback shifts: a levelling suspension.

**Face gate** (:class:`FaceGate`). With the perceived face at ``d`` m ahead of the
chassis centre and ``h`` m high (the observation's ``distance`` and
``obstacle_height``), per wheel track ``i`` of the preview ``P`` (:mod:`suspension.task.preview`)

    Delta_i = median P_i[d + m, d + w] - median P_i[d - w, d - m],     m = 0.15, w = 0.5 m,

(the cells beyond and before the face, clear of its yaw: at 10 deg the tracks meet
it 0.12 m apart). The face is *square* when both ``Delta_i`` have the sign of ``h``,
each is at least half of ``|h|``, they differ by at most ``symmetry |h|``, and,
for a face up, every cell from ``d + m`` to ``d + plateau`` on each track stays
above the middle of its rise (a step, not a rock that falls back within the
wheelbase). ``|h| < min_height``, a drop with ``drops`` off, or no face: not
square. The choice is taken while the face is more than ``decide_distance`` ahead
and then kept until the next face (a perceived distance that jumps up by more than
1 m; a face lost for a few periods, or relocalised by the perception, keeps its
choice), so that a manoeuvre begun is never dropped half way; nor is a choice made
while the fault monitor distrusts the IMU (a sensed preview is levelled by the
estimated attitude) or while the scans return nothing (``Observation.scan_age`` over
:data:`SCAN_STALE_S`: the cells past the last scan's reach are the map's fill, at
the near level, and would read a tall step as no face). Cells the preview has not
seen (NaN) leave the choice as it was; with no choice yet, the face is not square (the levelling springs until the
preview reaches it). Either side of the face the ground must be level: the cells
of either window spreading by more than 0.3 times the rise (plus 1 cm of noise)
are a ramp (on a ramp the ratio is 0.5-1 whatever its angle: about 1 at its foot,
0.54 with both windows on it). An observation with no preview at all (an env that
skips it) runs the manoeuvre, the controller's behaviour before the gate.

**Levelling springs** (:class:`Leveller`). The command makes the servo act as
a torsion spring of rate ``k`` and damping ``b`` (settings; the passive rover's are
50 N m/rad and 5 N m s/rad; the fault monitor's law,
:meth:`~suspension.controllers.monitor.FaultMonitor.spring_command`) about a rest
pose (paper order ``[rear_l, rear_r, front_l, front_r]``)

    r = (-a_p + a_r, -a_p - a_r, a_p + a_r, a_p - a_r),
    a_p = clip(kp_p z(theta) + ki_p int z(theta) dt, +/-L),   a_r likewise on roll phi,
    z(e) = sign(e) max(|e| - e_0, 0),

where ``z`` removes a deadband ``e_0`` (an IMU mount may be a degree off: levelling
the estimate to zero would tilt a rover on flat ground by the mount's error). Signs
(the PID's module docstring): front links up and rear links down lower the nose,
both links of one side up lower that side. ``kp = ki = 0`` gives the springs
themselves, to one control period, once the servo's own integral is undone
(:class:`ServoReplay`). While the IMU is untrusted the offsets hold.
The same deadband applies to each controller's roll feedback at a square face
(the PID's roll loop, the MPC's measured-minus-modelled roll): on a face across
both tracks the chassis stays level in roll by itself, and levelling the
estimate would tilt it by the mount's error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from suspension.controllers.monitor import FaultMonitor
from suspension.settings import check_range, load_yaml
from suspension.sim.kinematics import LINK_LIMIT
from suspension.task.observation import NO_OBSTACLE_DISTANCE, Observation
from suspension.task.preview import PREVIEW_X
from suspension.types import Array

DEFAULT_CONFIG = Path(__file__).with_name("configs") / "terrain.yaml"
"""The shipped terrain settings, read by the PID and the MPC (``python -m suspension.training.tune_terrain``)."""
_MARGIN = 0.15
"""Cells within this of the face (m) are left out of its levels: the tracks meet a yawed face apart."""
_WINDOW = 0.5
"""The levels before and beyond the face are read this far from it, m."""
_RAMP_SHARE = 0.3
"""Either side of a face the ground is level: a spread of the cells there above this share of the rise is a ramp."""
_MIN_CELLS = 3
"""Fewest seen cells beyond the face before it is judged (the preview ends 2 m ahead)."""
_LEVEL_NOISE = 0.01
"""Spread of level cells the preview's noise may add, m."""
SCAN_STALE_S = 0.5
"""Scans older than this (s; the sensor returning nothing: a blackout) leave the gate's choice as it is: the
sensed preview beyond the last scan's reach is the map's fill, which extrapolates the near level."""
_NEW_FACE_JUMP = 1.0
"""A perceived distance that grows by more than this in one period is a new face, m (faces of one terrain
lie 1.6 m or more apart; the perception relocalises a face by up to about half a metre when a wheel
touches it)."""


@dataclass(frozen=True)
class TerrainSettings:
    """Where a controller runs its step manoeuvre, and how it levels elsewhere (module docstring)."""

    gate: bool = True
    """Run the manoeuvre only on a square face (``False``: everywhere, the controller before the gate)."""
    min_height: float = 0.05
    """Smallest face the manoeuvre takes on, m (both ways); lower faces are left to the levelling springs."""
    drops: bool = True
    """Whether a face down (a drop, a ditch's edge) is taken on with the manoeuvre."""
    symmetry: float = 0.35
    """Largest difference of the two tracks' rises, as a share of the face's height."""
    plateau: float = 0.6
    """A face up must stay up this far beyond it on both tracks, m."""
    decide_distance: float = 1.0
    """The choice is kept once the face is this close to the chassis centre, m."""
    spring_rate: float = 50.0
    """Rate of the levelling springs the servos emulate, N m/rad (the passive rover's: 50)."""
    spring_damping: float = 5.0
    """Damping of the levelling springs, N m s/rad (the passive rover's: 5)."""
    pitch_kp: float = 0.0
    """Levelling: rest-pose offset per rad of pitch beyond the deadband, rad/rad."""
    pitch_ki: float = 0.0
    """Levelling: rest-pose offset per rad s of integrated pitch beyond the deadband, rad/(rad s)."""
    roll_kp: float = 0.0
    """Levelling: rest-pose offset per rad of roll beyond the deadband, rad/rad."""
    roll_ki: float = 0.0
    """Levelling: rest-pose offset per rad s of integrated roll beyond the deadband, rad/(rad s)."""
    deadband_deg: float = 1.5
    """Attitude error the levelling leaves alone, deg (the IMU mount's misalignment and the noise)."""
    limit_deg: float = 30.0
    """Largest rest-pose offset of each of pitch and roll, deg."""

    def __post_init__(self) -> None:
        check_range("min_height", self.min_height, 0.0, 0.5, unit="m")
        check_range("symmetry", self.symmetry, 0.0, 2.0)
        check_range("plateau", self.plateau, 0.0, 1.8, unit="m")
        check_range("decide_distance", self.decide_distance, 0.0, 2.0, unit="m")
        check_range("spring_rate", self.spring_rate, 0.0, 2000.0, unit="N m/rad")
        check_range("spring_damping", self.spring_damping, 0.0, 200.0, unit="N m s/rad")
        for name in ("pitch_kp", "pitch_ki", "roll_kp", "roll_ki"):
            check_range(name, getattr(self, name), 0.0, 100.0)
        check_range("deadband_deg", self.deadband_deg, 0.0, 20.0, unit="deg")
        check_range("limit_deg", self.limit_deg, 0.0, 37.0, unit="deg")

    @classmethod
    def load(cls, path: str | Path = DEFAULT_CONFIG) -> TerrainSettings:
        """Load settings from YAML (unknown keys are errors); the shipped file by default."""
        return load_yaml(cls, path)


def deadband(e: float, width: float) -> float:
    """``z(e)`` of the module docstring: ``e`` with ``width`` (rad) taken off its magnitude, 0 within it."""
    return math.copysign(max(abs(e) - width, 0.0), e)


def _cells(row: Array, lo: float, hi: float) -> Array:
    """The seen preview cells of one track whose look-ahead point lies in ``[lo, hi]``."""
    sel = row[(PREVIEW_X >= lo - 1e-9) & (PREVIEW_X <= hi + 1e-9)]
    return sel[np.isfinite(sel)]


def square_face(preview: Array, distance: float, height: float, s: TerrainSettings) -> bool | None:
    """Whether the face ``distance`` m ahead, ``height`` m high, is square on the preview (``None``: not seen).

    The test of the module docstring; ``preview`` is ``Observation.preview`` (2, 28).
    """
    if abs(height) < s.min_height or (height < 0.0 and not s.drops):
        return False
    rises = []
    for row in preview:
        prior = _cells(row, distance - _WINDOW, distance - _MARGIN)
        near = _cells(row, distance + _MARGIN, distance + _WINDOW)
        if prior.size == 0 or near.size < _MIN_CELLS:
            return None
        before = float(np.median(prior))
        if height < 0.0:  # a drop or a ditch's edge: the lowest ground beyond it
            rises.append(float(np.min(near)) - before)
            continue
        rise = float(np.median(near)) - before
        if max(float(np.ptp(prior)), float(np.ptp(near))) > _RAMP_SHARE * abs(rise) + _LEVEL_NOISE:
            return False  # the ground before or beyond keeps rising: a ramp, not a face
        cells = _cells(row, distance + _MARGIN, distance + s.plateau)
        if float(np.min(cells)) < before + 0.5 * rise:
            return False  # it falls back within the plateau: a rock, not a step
        rises.append(rise)
    h = abs(height)
    same_sign = all(math.copysign(1.0, r) == math.copysign(1.0, height) for r in rises)
    return bool(same_sign and min(abs(r) for r in rises) >= 0.5 * h and abs(rises[0] - rises[1]) <= s.symmetry * h)


class FaceGate:
    """Decides per face whether the manoeuvre runs (module docstring); one per controller."""

    def __init__(self, settings: TerrainSettings) -> None:
        """Bind the settings."""
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        """Forget the face and its choice."""
        self._choice: bool | None = None
        self._last_distance = math.inf

    @property
    def rejected(self) -> bool:
        """Whether the face last seen was judged not square (its choice, kept until the next face)."""
        return self._choice is False  # never with the gate off: manoeuvre() then makes no choice

    def manoeuvre(self, obs: Observation, trusted: bool = True) -> bool:
        """Whether the controller's step manoeuvre runs at this observation.

        ``trusted=False`` (the fault monitor distrusts the IMU): a choice made stands, none is made, since
        a sensed preview is levelled by the estimated attitude.
        """
        s = self.settings
        if not s.gate:
            return True
        d, h = obs.distance, obs.obstacle_height
        if d >= NO_OBSTACLE_DISTANCE or h == 0.0:
            return False  # no face perceived now; one that reappears where it was keeps its choice
        if d > self._last_distance + _NEW_FACE_JUMP:
            self._choice = None  # a new face: choose again
        self._last_distance = d
        fresh = obs.scan_age <= SCAN_STALE_S  # the preview beyond the last scans is the map's fill, not a sight
        if trusted and fresh and (d > s.decide_distance or self._choice is None):
            preview = obs.preview
            if not np.isfinite(preview).any():
                return True  # no preview at all (an env that skips it): the controller before the gate
            seen = square_face(preview, d, h, s)
            if seen is not None and self._choice is not False:
                self._choice = seen  # once judged not square, a face stays so: no switching back and forth
        return bool(self._choice)


class ServoReplay:
    """The link servos' integral state, replayed from the targets sent and the encoder angles.

    The servo applies ``c = t + (k_i / k_p) v`` with ``v <- clip(v + (t - q) dt, +/-V)`` each period
    (:meth:`suspension.sim.rover.RoverSim.step`). A spring emulated through it must undo that
    integral, or the emulated spring stiffens by up to the integral's 30 N m clamp as a load
    persists; so the target for a wanted applied command ``c`` is

        t = (c - g (v - q dt)) / (1 + g dt),     g = k_i / k_p,

    with the nominal gains (a servo's +/-15 % gain scatter leaves ``g`` unchanged and moves ``V``).
    """

    def __init__(self) -> None:
        """The nominal servo of :class:`~suspension.sim.physics.PhysicsSettings`."""
        from suspension.sim.physics import PhysicsSettings

        p = PhysicsSettings()
        self._g = p.servo_ki / p.servo_kp
        self._lim = p.servo_integral_limit / p.servo_ki
        self.reset()

    def reset(self) -> None:
        """A servo with no integral (the episode's start)."""
        self.v = np.zeros(4)

    def target(self, applied: Array, q: Array, dt: float) -> Array:
        """The target that makes the servo apply ``applied`` now (rad, paper order)."""
        g = self._g
        return (applied - g * (self.v - q * dt)) / (1.0 + g * dt)

    def sent(self, target: Array, q: Array, dt: float) -> None:
        """Advance the replay by the target sent at encoder angles ``q``."""
        self.v = np.minimum(np.maximum(self.v + (target - q) * dt, -self._lim), self._lim)


class Leveller:
    """The levelling springs' command (module docstring); one per controller."""

    def __init__(self, settings: TerrainSettings) -> None:
        """Bind the settings."""
        self.settings = settings
        self.deadband = math.radians(settings.deadband_deg)
        """The deadband, rad (the controllers' roll feedback at a square face uses it too)."""
        self._limit = math.radians(settings.limit_deg)
        self.servo = ServoReplay()
        self.reset()

    def reset(self) -> None:
        """Zero the integrators, the offsets and the servo replay."""
        self._int_p = 0.0
        self._int_r = 0.0
        self.offsets = (0.0, 0.0)
        self.servo.reset()

    def sent(self, target: Array, obs: Observation) -> None:
        """Tell the servo replay the target sent this period (every period, whatever the mode)."""
        q = np.asarray(obs.link_angles, dtype=float)
        if np.isfinite(q).all():
            self.servo.sent(np.asarray(target, dtype=float), q, obs.dt)

    def rest(self, obs: Observation, dt: float, trusted: bool = True) -> Array:
        """The rest pose the springs pull towards now (rad, paper order)."""
        s = self.settings
        if trusted:
            ep, er = deadband(obs.pitch, self.deadband), deadband(obs.roll, self.deadband)
            lim = self._limit
            a_p = s.pitch_kp * ep + s.pitch_ki * self._int_p
            a_r = s.roll_kp * er + s.roll_ki * self._int_r
            # Conditional integration: no wind-up while an offset sits on its limit.
            if abs(a_p) < lim or math.copysign(1.0, ep) != math.copysign(1.0, a_p):
                self._int_p += ep * dt
            if abs(a_r) < lim or math.copysign(1.0, er) != math.copysign(1.0, a_r):
                self._int_r += er * dt
            self.offsets = (min(max(a_p, -lim), lim), min(max(a_r, -lim), lim))
        a_p, a_r = self.offsets
        return np.array([-a_p + a_r, -a_p - a_r, a_p + a_r, a_p - a_r])

    def command(self, obs: Observation, monitor: FaultMonitor) -> Array:
        """The levelling springs' link targets (rad, paper order), through ``monitor``'s spring law and guard."""
        s = self.settings
        rest = self.rest(obs, obs.dt, monitor.imu_trusted)
        applied = monitor.spring_command(obs, rest, s.spring_rate, s.spring_damping)
        q = np.asarray(obs.link_angles, dtype=float)
        if np.isfinite(q).all():
            applied = np.minimum(np.maximum(self.servo.target(applied, q, obs.dt), -LINK_LIMIT), LINK_LIMIT)
        return monitor.command(applied, obs)


__all__ = ["FaceGate", "Leveller", "ServoReplay", "TerrainSettings", "deadband", "square_face"]
