"""A recorded episode against its world's floor: is every grounded pose of the trace above the bound?

:func:`~suspension.analysis.world_floor.world_floor` bounds the grounded poses of a world from its map;
:func:`check_trace` holds an episode's trace to that bound (every sample with all six wheels down, at its
chassis position, and the peak where the floor binds), and :func:`track_offset` says which samples ran
off the tracks the floor's profiles follow. ``tests/test_world_floor.py`` and
``benchmarks/world_floor_bound.py`` run the check on the classical controllers' episodes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from suspension.analysis.world_floor import X_BIN, WorldFloor
from suspension.sim.kinematics import shipped_track_half
from suspension.types import Array

WHEEL_CONTACTS = ("fl", "ml", "rl", "fr", "mr", "rr")
"""The trace's wheel-contact columns (``contact_fl`` ...), every wheel of both sides."""


@dataclass(frozen=True)
class BoundCheck:
    """How an episode's trace sits against its world's floor (for the lower-bound checks)."""

    grounded_samples: int
    """Trace samples with all six wheels touching the terrain, inside the floor's profile."""
    worst_below_deg: float
    """Least ``|pitch| - pitch(X)`` over those samples, deg (negative: below the per-position bound; inf: none)."""
    grounded_at_binding: bool
    """Whether some grounded sample lies where the per-position bound is within ``tol`` of the floor."""
    peak_below_deg: float
    """Peak |pitch| minus the floor, deg (negative: below it)."""
    worst_roll_below_deg: float
    """Least ``|roll| - roll(X)`` over the grounded samples, deg (negative: below the per-position bound)."""
    off_track_samples: int = 0
    """Samples with six wheels down left out because a wheel strayed more than ``lateral_tol`` off its track."""


HALF_WHEELBASE = 0.71
"""The wheels' largest distance along the chassis from its centre, m (the rear axle's, 0.71 m at rest)."""


def track_offset(trace: Mapping[str, Array]) -> Array:
    """How far the wheel farthest off its track lies from it, m, per sample (chassis ``y`` and ``yaw_true``).

    A wheel ``a`` along and ``+/-t`` across the chassis sits at lateral ``y + a sin(yaw) +/- t cos(yaw)``,
    off its track ``+/-t`` by at most ``|y| + A |sin(yaw)| + t (1 - cos(yaw))`` (``A`` = :data:`HALF_WHEELBASE`).
    """
    y = np.abs(np.asarray(trace["y"], dtype=np.float64))
    yaw = np.asarray(trace["yaw_true"], dtype=np.float64)
    return np.asarray(y + HALF_WHEELBASE * np.abs(np.sin(yaw)) + shipped_track_half() * (1.0 - np.cos(yaw)))


def check_trace(floor: WorldFloor, trace: Mapping[str, Array], tol: float, lateral_tol: float = math.inf) -> BoundCheck:
    """Compare a recorded trace (chassis ``x``, ``pitch_true``, wheel contacts) with a world's floor.

    A sample with every wheel down is a grounded pose, so its ``|pitch|`` and ``|roll|`` may not lie
    below :attr:`WorldFloor.pitch_at_x` and :attr:`WorldFloor.roll_at_x` at its chassis position; the
    peak may not lie below the floor when the episode kept its wheels down somewhere the floor binds
    (``pitch(X) >= floor - tol``). A traversal with a wheel in the air there is not bound by a floor of
    grounded poses. Nor is one whose wheels left the tracks the floor's profiles run along: on terrain
    that changes across the path (rocks, a 2-D rough patch) samples with a wheel more than ``lateral_tol``
    off its track (:func:`track_offset`) are left out and counted (``off_track_samples``). The default,
    no limit, suits terrain uniform along each track's side (steps, yawed included; slopes; ISO roads).
    """
    pitch = np.degrees(np.abs(np.asarray(trace["pitch_true"], dtype=np.float64)))
    x = np.asarray(trace["x"], dtype=np.float64)
    down = np.all(np.stack([np.asarray(trace[f"contact_{w}"]) > 0.5 for w in WHEEL_CONTACTS]), axis=0)
    # The profile is over a chassis heading along x; a yawed chassis (the rover squares up to a yawed face)
    # has its wheels up to t sin(yaw) + (wheelbase / 2)(1 - cos(yaw)) away from where its x puts them, so
    # each sample is held to the least of the profile that far either side of its position.
    yaw = float(np.max(np.abs(np.asarray(trace["yaw_true"], dtype=np.float64))))
    slack = shipped_track_half() * math.sin(yaw) + 0.68 * (1.0 - math.cos(yaw)) + X_BIN
    least = _least_near(x, floor.chassis_x, floor.pitch_at_x, slack)
    on_track = track_offset(trace) <= lateral_tol
    inside = down & np.isfinite(least) & on_track
    worst = float(np.min(pitch[inside] - least[inside])) if inside.any() else math.inf
    roll = np.degrees(np.abs(np.asarray(trace["roll_true"], dtype=np.float64)))
    least_roll = _least_near(x, floor.chassis_x, floor.roll_at_x, slack)
    worst_roll = float(np.min(roll[inside] - least_roll[inside])) if inside.any() else math.inf
    binding = inside & (np.nan_to_num(least, nan=-math.inf) >= floor.pitch_deg - tol)
    return BoundCheck(
        grounded_samples=int(inside.sum()),
        worst_below_deg=worst,
        grounded_at_binding=bool(binding.any()),
        peak_below_deg=float(np.max(pitch)) - floor.pitch_deg,
        worst_roll_below_deg=worst_roll,
        off_track_samples=int((down & np.isfinite(least) & ~on_track).sum()),
    )


def _least_near(x: Array, xs: Array, values: Array, slack: float) -> Array:
    """The least of ``values`` (at ascending ``xs``) within ``slack`` of each ``x`` (NaN outside ``xs``)."""
    lo = np.searchsorted(xs, x - slack)
    hi = np.searchsorted(xs, x + slack, side="right")
    out = np.full(x.shape, np.nan)
    for i in np.flatnonzero((x >= xs[0]) & (x <= xs[-1]) & (hi > lo)) if len(xs) else ():
        out[i] = values[lo[i] : hi[i]].min()
    return out
