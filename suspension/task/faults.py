"""Named faults, injected into the closed loop at a stated time or distance to the face.

A :class:`Fault` is a value (frozen, hashable) and part of the
:class:`~suspension.task.scenario.Scenario` (``Scenario.faults``), so it is in
every result's JSON and in the key of every cached loop. The closed loop
(:mod:`suspension.task.loop`) evaluates each fault's trigger once per control
step from ground truth and applies the active ones:

=================  ======================================================================
``servo-limp``     one link's servo produces no torque (its P, D and I gains are zeroed
                   in the MuJoCo model; the link swings with the chain) from the trigger on
``servo-stuck``    one link's servo holds the angle the link had at the trigger, whatever
                   it is commanded (the other link of that side is kept inside the
                   five-bar's reachable set with it)
``encoder-bias``   one link's encoder reads ``bias`` deg more than the true angle (the
                   servo's own joint-level loop is unaffected: only what the controller
                   sees is wrong)
``imu-dropout``    no IMU sample reaches the estimator for ``for`` s: the estimate is held
                   and ``Observation.imu_age`` counts the time since the last sample
``imu-spike``      ``gyro`` deg/s on every gyro axis and ``accel`` m/s^2 on every
                   accelerometer axis are added to the clean samples for ``for`` s
``scan-dropout``   the terrain scan returns nothing for ``for`` s (a hook on
                   :class:`~suspension.task.perception.TerrainPerception`: its
                   ``dropout`` is set to 1; under the paper's exact map, the default, there
                   is no scan and the fault changes nothing)
=================  ======================================================================

Trigger. ``at`` is either a time (``trigger="time"``: s since the episode
started) or a distance (``trigger="distance"``: the front axle's x minus the
first face's x, m, so ``-0.3`` is 0.3 m before the face and ``0.2`` is 0.2 m
past it; ``Scenario.approach`` is the same distance at the start). A fault
fires at the first control step at which its trigger is reached and stays
active for ``for`` s (``duration``; 0 for the permanent faults: servo and
encoder).

CLI syntax (:func:`parse_fault`, ``suspension-eval run --fault SPEC``, repeatable)::

    KIND[:LINK]@WHEN[,KEY=VALUE...]
    WHEN   -0.3 (m, front axle relative to the first face) or t=4.5 (s)
    LINK   rear_left, rear_right, front_left, front_right
    KEY    for=S (dropouts, spike), bias=DEG (encoder-bias), gyro=DEG_S, accel=M_S2 (imu-spike)

e.g. ``servo-limp:rear_left@-0.3``, ``imu-dropout@t=4,for=1``,
``encoder-bias:front_right@-0.5,bias=8``, ``imu-spike@0.1,gyro=300``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from suspension.settings import SettingsError, check_choice, check_range
from suspension.sim.scene import LINK_JOINTS
from suspension.types import Array

if TYPE_CHECKING:
    from suspension.sim.rover import RoverSim

KINDS = ("servo-limp", "servo-stuck", "encoder-bias", "imu-dropout", "imu-spike", "scan-dropout")
"""Fault names."""
LINK_KINDS = ("servo-limp", "servo-stuck", "encoder-bias")
"""Faults of one control link (they name it)."""
TIMED_KINDS = ("imu-dropout", "imu-spike", "scan-dropout")
"""Faults that last ``for`` seconds (the others are permanent once fired)."""
LINKS = ("rear_left", "rear_right", "front_left", "front_right")
"""Link names in the paper's order (the index of a link in every four-vector)."""
TRIGGERS = ("distance", "time")
DISTANCE_RANGE = (-10.0, 10.0)
"""Allowed distance trigger, m (front axle relative to the first face)."""
TIME_RANGE = (0.0, 600.0)
"""Allowed time trigger, s."""
DURATION_RANGE = (0.005, 60.0)
"""Allowed ``for`` of a dropout, s."""
SPIKE_DURATION_RANGE = (0.005, 1.0)
"""Allowed ``for`` of an IMU spike, s."""
BIAS_RANGE_DEG = (-30.0, 30.0)
"""Allowed encoder bias, deg (not 0)."""
GYRO_RANGE = (-2000.0, 2000.0)
"""Allowed gyro spike, deg/s (a BMI088's full scale)."""
ACCEL_RANGE = (-240.0, 240.0)
"""Allowed accelerometer spike, m/s^2 (a BMI088's 24 g)."""
DEFAULTS: dict[str, dict[str, float]] = {
    "encoder-bias": {"bias": 8.0},
    "imu-dropout": {"for": 1.0},
    "imu-spike": {"for": 0.02, "gyro": 300.0, "accel": 0.0},
    "scan-dropout": {"for": 1.0},
}
"""Values a spec may leave out, per kind."""
_KEYS = {"for": "duration", "bias": "bias_deg", "gyro": "gyro_deg_s", "accel": "accel"}
_ALLOWED_KEYS = {
    "encoder-bias": ("bias",),
    "imu-dropout": ("for",),
    "imu-spike": ("for", "gyro", "accel"),
    "scan-dropout": ("for",),
}

SYNTAX = (
    "KIND[:LINK]@WHEN[,KEY=VALUE...]: KIND one of " + ", ".join(KINDS) + "; LINK (servo-limp, servo-stuck, "
    "encoder-bias) one of " + ", ".join(LINKS) + f"; WHEN a distance in m of the front axle relative to the first "
    f"face ({DISTANCE_RANGE[0]:g} to {DISTANCE_RANGE[1]:g}; -0.3 is 0.3 m before it) or t=SECONDS "
    f"({TIME_RANGE[0]:g} to {TIME_RANGE[1]:g}); KEY for=S (imu-dropout, scan-dropout {DURATION_RANGE[0]:g} to "
    f"{DURATION_RANGE[1]:g}, default 1; imu-spike {SPIKE_DURATION_RANGE[0]:g} to {SPIKE_DURATION_RANGE[1]:g}, "
    f"default 0.02), bias=DEG (encoder-bias, {BIAS_RANGE_DEG[0]:g} to {BIAS_RANGE_DEG[1]:g}, default 8), "
    f"gyro=DEG_S ({GYRO_RANGE[0]:g} to {GYRO_RANGE[1]:g}, default 300) and accel=M_S2 ({ACCEL_RANGE[0]:g} to "
    f"{ACCEL_RANGE[1]:g}, default 0) (imu-spike)"
)
"""The spec syntax with every allowed name and range (for --help and error messages)."""


@dataclass(frozen=True)
class Fault:
    """One named fault, its trigger and its size."""

    kind: str
    """Fault name, one of :data:`KINDS`."""
    link: str = ""
    """The control link of a link fault (one of :data:`LINKS`); empty for the others."""
    at: float = 0.0
    """Trigger value: m (front axle relative to the first face) or s (since the start), per ``trigger``."""
    trigger: str = "distance"
    """``distance`` or ``time``."""
    duration: float = 0.0
    """How long a dropout or spike lasts, s (0 for the permanent servo and encoder faults)."""
    bias_deg: float = 0.0
    """Encoder bias, deg (encoder-bias only; not 0)."""
    gyro_deg_s: float = 0.0
    """Gyro spike added to every axis, deg/s (imu-spike only)."""
    accel: float = 0.0
    """Accelerometer spike added to every axis, m/s^2 (imu-spike only)."""

    def __post_init__(self) -> None:
        check_choice("fault", self.kind, KINDS)
        check_choice(f"{self.kind} trigger", self.trigger, TRIGGERS)
        if self.trigger == "distance":
            check_range(f"{self.kind} distance", self.at, *DISTANCE_RANGE, unit="m")
        else:
            check_range(f"{self.kind} time", self.at, *TIME_RANGE, unit="s")
        if self.kind in LINK_KINDS:
            check_choice(f"{self.kind} link", self.link, LINKS)
        elif self.link:
            raise SettingsError(f"{self.kind} names no link (got {self.link!r})")
        if self.kind in TIMED_KINDS:
            lo, hi = SPIKE_DURATION_RANGE if self.kind == "imu-spike" else DURATION_RANGE
            check_range(f"{self.kind} for", self.duration, lo, hi, unit="s")
        elif self.duration != 0.0:
            raise SettingsError(f"{self.kind} is permanent once fired: for={self.duration!r} is not allowed")
        if self.kind == "encoder-bias":
            check_range("encoder-bias bias", self.bias_deg, *BIAS_RANGE_DEG, unit="deg")
            if self.bias_deg == 0.0:
                raise SettingsError("encoder-bias bias=0 is no fault: give a bias other than 0 deg")
        elif self.bias_deg != 0.0:
            raise SettingsError(f"{self.kind} takes no bias")
        if self.kind == "imu-spike":
            check_range("imu-spike gyro", self.gyro_deg_s, *GYRO_RANGE, unit="deg/s")
            check_range("imu-spike accel", self.accel, *ACCEL_RANGE, unit="m/s^2")
            if self.gyro_deg_s == 0.0 and self.accel == 0.0:
                raise SettingsError("imu-spike with gyro=0 and accel=0 is no fault")
        elif self.gyro_deg_s != 0.0 or self.accel != 0.0:
            raise SettingsError(f"{self.kind} takes no gyro or accel")

    @property
    def index(self) -> int:
        """The link's index in the paper's order (link faults only)."""
        return LINKS.index(self.link)

    def spec(self) -> str:
        """The CLI spec of this fault (:func:`parse_fault` reads it back to an equal fault)."""
        head = self.kind + (f":{self.link}" if self.link else "")
        when = f"t={self.at:g}" if self.trigger == "time" else f"{self.at:g}"
        extra = [f"{k}={getattr(self, f):g}" for k, f in _KEYS.items() if k in _ALLOWED_KEYS.get(self.kind, ())]
        return ",".join([f"{head}@{when}", *extra])

    def __str__(self) -> str:
        return self.spec()


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise SettingsError(f"fault {what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise SettingsError(f"fault {what}: {text!r} is not a finite number")
    return v


def parse_fault(text: str) -> Fault:
    """A :class:`Fault` from its CLI spec (see the module docstring); errors name the allowed values.

    Raises:
        SettingsError: For an unknown name, link or key, or a value out of its range.
    """
    raw = text.strip()
    if "@" not in raw:
        raise SettingsError(f"fault {text!r}: no @WHEN; the syntax is {SYNTAX}")
    head, rest = raw.split("@", 1)
    kind, _, link = head.strip().partition(":")
    kind = kind.strip().lower()
    check_choice("fault", kind, KINDS)
    parts = [p.strip() for p in rest.split(",")]
    when = parts[0]
    if when.startswith("t="):
        trigger, at = "time", _number(when[2:], f"{text!r} time")
    else:
        trigger, at = "distance", _number(when, f"{text!r} distance")
    values: dict[str, Any] = dict(DEFAULTS.get(kind, {}))
    for p in parts[1:]:
        key, eq, val = p.partition("=")
        key = key.strip()
        allowed = _ALLOWED_KEYS.get(kind, ())
        if not eq or key not in allowed:
            names = ", ".join(allowed) or "none"
            raise SettingsError(f"fault {text!r}: unknown key {key!r} for {kind} (allowed: {names})")
        values[key] = _number(val.strip(), f"{text!r} {key}")
    fields = {_KEYS[k]: v for k, v in values.items()}
    return Fault(kind=kind, link=link.strip(), at=at, trigger=trigger, **fields)


def parse_faults(specs: Iterable[str]) -> tuple[Fault, ...]:
    """Several specs (each may itself be a ``;``-separated list) as a tuple of faults."""
    out: list[Fault] = []
    for s in specs:
        out += [parse_fault(p) for p in s.split(";") if p.strip()]
    return tuple(out)


def as_faults(items: Sequence[Any]) -> tuple[Fault, ...]:
    """Faults from faults, mappings (a JSON scenario's) or specs."""
    from suspension.settings import from_mapping

    out = []
    for f in items:
        if isinstance(f, Fault):
            out.append(f)
        elif isinstance(f, str):
            out.append(parse_fault(f))
        elif isinstance(f, dict):
            out.append(from_mapping(Fault, f, where="fault"))
        else:
            raise SettingsError(f"fault {f!r} is not a fault, a mapping or a spec string")
    return tuple(out)


def scan_blackout(perception: Any, active: bool) -> None:
    """Black a :class:`~suspension.task.perception.TerrainPerception` out (``dropout`` 1) or restore it.

    The hook the closed loop calls for ``scan-dropout`` once perception is part
    of the loop. The perception's own spec is kept on the object the first
    time and put back when ``active`` is false, so repeated calls are safe.
    """
    saved = getattr(perception, "_spec_before_blackout", None)
    if active:
        if saved is None:
            perception._spec_before_blackout = perception.spec
            perception.spec = dataclasses.replace(perception.spec, dropout=1.0)
    elif saved is not None:
        perception.spec = saved
        perception._spec_before_blackout = None


class FaultSchedule:
    """The faults of one closed loop: which are active, and their effect on the sim and the sensing.

    :meth:`update` is called by the loop before every control period with the
    simulated time and the front axle's position relative to the first face
    (ground truth); it fires triggers and applies servo faults to the sim. The
    sensing side reads :attr:`encoder_offset`, :attr:`imu_dropped`,
    :meth:`imu_spike` and :attr:`scan_dropped`.
    """

    def __init__(self, faults: Sequence[Fault], sim: RoverSim) -> None:
        """Bind ``faults`` to ``sim``.

        Raises:
            SettingsError: If a link fault is given for a rover without control links.
        """
        self.faults = tuple(faults)
        self.sim = sim
        if any(f.kind in LINK_KINDS for f in self.faults) and not sim.fivebar:
            raise SettingsError(f"the {sim.rover} rover has no control links for a link fault")
        if len(LINK_JOINTS) != len(LINKS):  # the sim's order is the paper's
            raise RuntimeError("link order mismatch")
        self.reset()

    def reset(self) -> None:
        """Forget every fired trigger (the sim's servo faults are cleared by its own reset)."""
        self.fired: list[float | None] = [None] * len(self.faults)
        """Time each fault fired, s (``None``: not yet)."""
        self.active = [False] * len(self.faults)
        self.encoder_offset: Array = np.zeros(4)
        """Added to the measured link angles, rad."""
        self.imu_dropped = False
        self.scan_dropped = False
        self._spike = np.zeros(6)
        self._spiking = False

    def update(self, t: float, front_rel: float | None) -> None:
        """Fire triggers reached at time ``t`` and front-axle position ``front_rel`` (m past the first face)."""
        if not self.faults:
            return
        offset = np.zeros(4)
        spike = np.zeros(6)
        dropped = scan = spiking = False
        for i, f in enumerate(self.faults):
            if self.fired[i] is None:
                reached = t >= f.at - 1e-9 if f.trigger == "time" else front_rel is not None and front_rel >= f.at
                if not reached:
                    continue
                self.fired[i] = t
                self._fire(f)
            t0 = self.fired[i]
            assert t0 is not None
            on = f.duration == 0.0 or t < t0 + f.duration - 1e-9
            self.active[i] = on
            if not on:
                continue
            if f.kind == "encoder-bias":
                offset[f.index] += math.radians(f.bias_deg)
            elif f.kind == "imu-dropout":
                dropped = True
            elif f.kind == "scan-dropout":
                scan = True
            elif f.kind == "imu-spike":
                spiking = True
                spike[:3] += math.radians(f.gyro_deg_s)
                spike[3:] += f.accel
        self.encoder_offset = offset
        self.imu_dropped, self.scan_dropped = dropped, scan
        self._spike, self._spiking = spike, spiking

    def _fire(self, f: Fault) -> None:
        if f.kind == "servo-limp":
            self.sim.set_link_fault(f.index, "limp")
        elif f.kind == "servo-stuck":
            self.sim.set_link_fault(f.index, "stuck")

    def imu_spike(self, clean: Array) -> Array:
        """The clean IMU samples (n, 6) with the active spike added."""
        return clean + self._spike if self._spiking else clean


__all__ = [
    "KINDS",
    "LINKS",
    "SYNTAX",
    "Fault",
    "FaultSchedule",
    "as_faults",
    "parse_fault",
    "parse_faults",
    "scan_blackout",
]
