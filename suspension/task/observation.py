"""What a controller sees, and the policy encoders built on it.

An :class:`Observation` is assembled by the closed loop (:mod:`suspension.task.loop`)
once per control period from the attitude estimator, the terrain perception
and the rover's own encoders; it never contains ground truth. The encoders turn
it into the vectors a learned policy takes (:func:`observation_vector`) and a
policy's normalised action back into link targets (:func:`action_to_targets`),
one definition shared by the gymnasium env and the SAC adapter.

The paper's observation is ``[pitch deg, roll deg, distance m, height cm]``,
each clipped to +/-50; ``full`` appends the four link angles (deg) and rates
(rad/s), clipped alike. Actions are four values in [-1, 1] times the 37 deg link
range, in the paper's order ``[rear_left, rear_right, front_left, front_right]``.

``scaled`` (the v1 env's) puts every value on a scale of about one, so that no
input dominates the network's first layer by its unit:

    [pitch, roll] / 10 deg, [pitch rate, roll rate] / 1 rad/s,
    clip(distance, -1, 3) / 1 m, height / 0.3 m,
    link angles / 37 deg, link rates / 2 rad/s, speed / 0.7 m/s,
    previous link targets / 37 deg,
    (preview + 0.425 m) / 0.3 m   (2 x 28 cells; unseen cells 0, the flat ground at rest)

each clipped to +/-5 (:data:`SCALED_BOUND`): 75 values. The distance's "no face
ahead" sentinel (50 m) reads as 3, just beyond the preview's 2 m; the preview is
relative to the chassis centre, so a level chassis on flat ground reads zeros.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from suspension.sim.kinematics import LINK_LIMIT
from suspension.types import Array, clip_in_place

OBS_BOUND = 50.0
"""The paper's bound on each observation value."""
NO_OBSTACLE_DISTANCE = 50.0
"""Distance reported when no face lies ahead, m (the paper's bound)."""
OBSERVATIONS = ("paper", "full", "scaled")
"""Policy observation modes: the paper's four values, those plus link angles and rates, or everything scaled."""
_SIZES = {"paper": 4, "full": 12, "scaled": 75}
SCALED_BOUND = 5.0
"""Bound on each value of the ``scaled`` observation."""
REST_PREVIEW = -0.425
"""The preview's reading of flat ground under a level chassis at rest, m."""
_ANGLE = math.radians(10.0)
_LINK = float(LINK_LIMIT)


@dataclass(frozen=True)
class Observation:
    """What a controller knows at one control step.

    ``pitch``/``roll`` and their rates come from the attitude estimator (the
    noisy IMU through a filter). ``distance`` and ``obstacle_height`` come from
    the terrain perception (``ideal``: the map, as in the paper); the link
    angles and rates from the joint encoders; ``dt`` is the control period the
    loop runs at, handed over so that no controller writes its own.
    :attr:`preview` is the terrain ahead per wheel track (:mod:`suspension.task.preview`).
    """

    t: float
    """Time since the episode started, s."""
    pitch: float
    """Estimated chassis pitch, rad, nose-up positive."""
    roll: float
    """Estimated chassis roll, rad, left-side-up positive."""
    pitch_rate: float
    """Estimated pitch rate, rad/s, nose-up positive."""
    roll_rate: float
    """Estimated roll rate, rad/s."""
    distance: float
    """Horizontal distance from the chassis centre to the next face, m (50 if none)."""
    obstacle_height: float
    """Height of the next face, m (0 if none)."""
    link_angles: Array = field(default_factory=lambda: np.zeros(4))
    """Measured control-link angles, rad, paper order."""
    link_rates: Array = field(default_factory=lambda: np.zeros(4))
    """Measured control-link rates, rad/s, paper order."""
    speed: float = 0.7
    """Commanded forward speed, m/s."""
    dt: float = 0.02
    """Control period, s: the time until the next observation (set by the closed loop)."""
    imu_age: float = 0.0
    """Time since the last IMU sample reached the estimator, s (0 while samples arrive; an IMU dropout ages it)."""
    scan_age: float = 0.0
    """Time since the last terrain scan that returned anything, s (0 under exact perception; a scan dropout ages
    it): the sensed preview beyond what the last scans saw is the map's fill, not a measurement."""
    preview_source: Array | Callable[[], Array] | None = field(default=None, repr=False, compare=False)
    """Where :attr:`preview` comes from: the sensed preview, or a callable computing the map's (read lazily,
    so that a controller that never reads the preview does not pay for it); ``None``: no preview (NaN)."""

    @functools.cached_property
    def preview(self) -> Array:
        """The terrain preview, shape ``(2, 28)``, m (read-only).

        Per wheel track (row 0 the left one, +y; row 1 the right one), at the look-ahead points
        ``-0.7, -0.6, ..., 2.0`` m ahead of the chassis centre along the path
        (:data:`suspension.task.preview.PREVIEW_X`): the mean ground height over each point's 0.1 m cell
        relative to the chassis centre's height (about -0.425 on flat ground at rest). Under ``ideal``
        perception the map's at the true pose, under ``lidar``/``stereo`` the sensed elevation map's
        (:mod:`suspension.task.preview`). NaN when the observation carries no preview. Not part of
        :func:`observation_vector`.
        """
        src = self.preview_source
        if src is None:
            from suspension.task.preview import PREVIEW_POINTS

            return np.full((2, PREVIEW_POINTS), np.nan)
        value = src() if callable(src) else src
        value.flags.writeable = False
        return value

    def paper_vector(self) -> NDArray[np.float32]:
        """The paper's observation ``[pitch deg, roll deg, distance m, height cm]``, clipped to +/-50."""
        v = np.array(
            [math.degrees(self.pitch), math.degrees(self.roll), self.distance, 100.0 * self.obstacle_height],
            dtype=np.float32,
        )
        return clip_in_place(v, -OBS_BOUND, OBS_BOUND)


def observation_size(mode: str) -> int:
    """Length of the policy's observation vector for ``mode`` (``paper`` or ``full``)."""
    try:
        return _SIZES[mode]
    except KeyError:
        from suspension.settings import SettingsError

        raise SettingsError(f"observation={mode!r} is not valid: choose one of {', '.join(OBSERVATIONS)}") from None


def observation_mode(size: int) -> str | None:
    """The observation mode whose vector has ``size`` values, or ``None``."""
    return next((m for m, n in _SIZES.items() if n == size), None)


def observation_vector(obs: Observation, mode: str = "paper", previous: Array | None = None) -> NDArray[np.float32]:
    """The policy's input for one :class:`Observation` (shared by the env and the SAC adapter).

    Args:
        obs: The observation.
        mode: ``paper``, ``full`` or ``scaled`` (module docstring).
        previous: ``scaled`` only: the link targets sent in the previous period, rad (default: the rest pose).
    """
    if mode == "scaled":
        return _scaled(obs, previous)
    paper = obs.paper_vector()
    if mode == "paper":
        return paper
    extra = np.concatenate([np.degrees(obs.link_angles), obs.link_rates]).astype(np.float32)
    return np.concatenate([paper, np.clip(extra, -OBS_BOUND, OBS_BOUND)]).astype(np.float32)


def _scaled(obs: Observation, previous: Array | None) -> NDArray[np.float32]:
    prev = np.zeros(4) if previous is None else np.asarray(previous, dtype=float)
    preview = (np.nan_to_num(obs.preview, nan=REST_PREVIEW).ravel() - REST_PREVIEW) / 0.3
    head = [
        obs.pitch / _ANGLE,
        obs.roll / _ANGLE,
        obs.pitch_rate,
        obs.roll_rate,
        min(max(obs.distance, -1.0), 3.0),
        obs.obstacle_height / 0.3,
    ]
    v = np.concatenate(
        [
            head,
            np.asarray(obs.link_angles) / _LINK,
            np.asarray(obs.link_rates) / 2.0,
            [obs.speed / 0.7],
            prev / _LINK,
            preview,
        ]
    ).astype(np.float32)
    return clip_in_place(v, -SCALED_BOUND, SCALED_BOUND)


def action_to_targets(action: NDArray[Any]) -> Array:
    """Link-angle targets (rad, paper order) for a normalised action in [-1, 1]."""
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(4), -1.0, 1.0)
    return a * LINK_LIMIT
