"""Episode metrics, computed from a recorded trace and ground truth only.

A trace is a mapping of equal-length arrays sampled at the control rate (see
:data:`TRACE_COLUMNS`). The traversal window, over which RMS pitch and the
speed figures are taken, runs from the moment the front wheels reach the face
(front axle within a wheel radius of it) to the moment the rover has crossed;
without a face it is the whole episode.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from suspension.settings import check_choice
from suspension.sim.scene import WHEEL_RADIUS
from suspension.task.rules import OUTCOMES, PITCH_LIMIT_DEG
from suspension.types import Array

TRACE_COLUMNS = (
    "t",
    "x",
    "y",
    "z",
    "speed",
    "pitch_true",
    "roll_true",
    "yaw_true",
    "pitch_est",
    "roll_est",
    "pitch_rate_true",
    "vertical_accel",
    "link_rl",
    "link_rr",
    "link_fl",
    "link_fr",
    "cmd_rl",
    "cmd_rr",
    "cmd_fl",
    "cmd_fr",
    "torque_rl",
    "torque_rr",
    "torque_fl",
    "torque_fr",
    "rate_rl",
    "rate_rr",
    "rate_fl",
    "rate_fr",
    "contact_fl",
    "contact_ml",
    "contact_rl",
    "contact_fr",
    "contact_mr",
    "contact_rr",
    "closure_violation",
    "ctrl_time",
    "front_axle_x",
    "middle_axle_x",
    "rear_axle_x",
    "distance_est",
    "distance_true",
    "height_est",
    "height_true",
    "profile_err",
)
"""Columns of a trace in memory; angles in rad, lengths in m, torques in N m, times in s.

``profile_err`` is the terrain preview's error at that step: the RMS over both sides' look-ahead points of
the observation's preview minus the map's (:func:`suspension.task.preview.map_preview`) at the true pose
(0 under exact perception, whose preview is the map's)."""

_ANGLES = ("pitch_true", "roll_true", "yaw_true", "pitch_est", "roll_est")
TRACE_UNITS: dict[str, tuple[str, float]] = {
    "t": ("s", 1.0),
    "x": ("m", 1.0),
    "y": ("m", 1.0),
    "z": ("m", 1.0),
    "speed": ("mps", 1.0),
    **{k: ("deg", math.degrees(1.0)) for k in _ANGLES},
    "pitch_rate_true": ("dps", math.degrees(1.0)),
    "vertical_accel": ("mps2", 1.0),
    **{f"{p}_{s}": ("deg", math.degrees(1.0)) for p in ("link", "cmd") for s in ("rl", "rr", "fl", "fr")},
    **{f"torque_{s}": ("nm", 1.0) for s in ("rl", "rr", "fl", "fr")},
    **{f"rate_{s}": ("dps", math.degrees(1.0)) for s in ("rl", "rr", "fl", "fr")},
    **{f"contact_{w}": ("bool", 1.0) for w in ("fl", "ml", "rl", "fr", "mr", "rr")},
    "closure_violation": ("mm", 1e3),
    "ctrl_time": ("us", 1e6),
    "front_axle_x": ("m", 1.0),
    "middle_axle_x": ("m", 1.0),
    "rear_axle_x": ("m", 1.0),
    "distance_est": ("m", 1.0),
    "distance_true": ("m", 1.0),
    "height_est": ("m", 1.0),
    "height_true": ("m", 1.0),
    "profile_err": ("m", 1.0),
}
"""Unit written into each trace CSV header (``pitch_true_deg``) and the factor from the in-memory value.

The CSV speaks the reports' units (degrees, mm, microseconds) and names them, so a
column is never read in the wrong unit; ``mps`` is m/s, ``dps`` deg/s, ``nm`` N m."""


def csv_header(column: str) -> str:
    """The CSV header of a trace column, with its unit: ``pitch_true`` -> ``pitch_true_deg``."""
    return f"{column}_{TRACE_UNITS[column][0]}"


METRICS = {
    "success": "crossed without flipping or overturning a bogie within the time limit",
    "crossed": "all six wheels past the terrain's finish line (for a step: on top, past the face)",
    "flipped": "|pitch| or |roll| passed 60 deg",
    "overturned": "a bogie rotated past 90 deg relative to its parent link (bogie overturn)",
    "time_to_cross_s": "time from the start to crossing, s (NaN if not crossed)",
    "peak_pitch_deg": "peak |pitch|, deg (the headline)",
    "rms_pitch_deg": "RMS pitch over the traversal window, deg",
    "peak_roll_deg": "peak |roll|, deg",
    "peak_yaw_deg": "peak |yaw| drift, deg",
    "peak_pitch_rate_dps": "peak |pitch rate|, deg/s",
    "peak_vertical_accel_ms2": "peak |chassis vertical acceleration|, m/s^2",
    "speed_mean_ms": "mean forward speed over the traversal window, m/s",
    "speed_min_ms": "minimum forward speed over the traversal window, m/s",
    "speed_std_ms": "standard deviation of forward speed over the traversal window, m/s",
    "time_backwards_s": "time spent moving backwards (the paper's rebound), s",
    "link_energy_j": "control-link mechanical energy, sum of |torque x rate| dt, J",
    "peak_link_torque_nm": "peak |control-link torque|, N m",
    "exceeded_20deg": "whether |pitch| ever exceeded the paper's 20 deg limit",
    "max_closure_violation_mm": "largest five-bar closure violation, mm",
    "ctrl_time_median_us": "controller call time, median, us",
    "ctrl_time_p99_us": "controller call time, 99th percentile, us",
    "est_pitch_rms_err_deg": "estimator pitch RMS error, deg",
    "est_roll_rms_err_deg": "estimator roll RMS error, deg",
    "est_pitch_peak_err_deg": "estimator pitch peak error, deg",
    "est_roll_peak_err_deg": "estimator roll peak error, deg",
    "perc_distance_rms_err_cm": "terrain perception: distance-to-face RMS error over the last 2.5 m of "
    "the approach (to the front wheels' arrival), cm",
    "perc_height_rms_err_cm": "terrain perception: face-height RMS error over the approach, cm",
    "perc_distance_arrival_err_cm": "terrain perception: distance RMS error at the moments the front, middle "
    "and rear wheels reach the face, cm",
    "perc_height_arrival_err_cm": "terrain perception: largest |height error| at those moments, cm",
    "perc_profile_rms_err_cm": "terrain preview: RMS error of the per-side look-ahead heights against the map, "
    "over both sides' points and the approach's steps (as the distance's; without a face every step), cm",
    "floor_deg": "this world's quasi-static floor on peak |pitch|: the least peak any traversal keeping every "
    "wheel on the terrain allows the five-bar (suspension.analysis.world_floor), deg (NaN: not computed)",
    "roll_floor_deg": "this world's quasi-static floor on peak |roll| with every wheel on the terrain, deg",
    "gap_to_floor_deg": "peak |pitch| minus this world's floor, deg (how far above the mechanism's bound; "
    "below 0 only by tyre compliance or a lifted wheel)",
    "outcome": "how the episode ended: crossed, stalled (held at a face), flipped, overturned or timeout",
    "failure": "a failed episode's outcome and the wheels held, e.g. 'stalled (rear wheels at the face)'",
}
"""Every metric an episode reports, with its meaning (the JSON schema)."""

BOOL_METRICS = ("success", "crossed", "flipped", "overturned", "exceeded_20deg")
TEXT_METRICS = ("outcome", "failure")
"""Metrics that are words, not numbers (never aggregated)."""
NUMERIC_METRICS = tuple(k for k in METRICS if k not in TEXT_METRICS)


def _rms(x: Array) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


PERCEPTION_WINDOW = 2.5
"""Distance to the face, m, from which the approach's perception error is counted."""


def _arrivals(trace: Mapping[str, Array], face_x: float) -> list[int]:
    """Trace indices at which the front, middle and rear axles first come within a wheel radius of the face."""
    out = []
    for col in ("front_axle_x", "middle_axle_x", "rear_axle_x"):
        reached = np.flatnonzero(trace[col] >= face_x - WHEEL_RADIUS)
        if len(reached):
            out.append(int(reached[0]))
    return out


def perception_errors(trace: Mapping[str, Array], face_x: float | None) -> dict[str, float]:
    """The terrain perception's errors (estimate minus truth, cm): RMS over the approach, and at the wheels' arrivals.

    The approach runs from the chassis centre coming within :data:`PERCEPTION_WINDOW`
    of the face (beyond it a controller acts on nothing; the scan may not reach it yet)
    to the front wheels' arrival; an arrival is an axle coming within a wheel radius of
    the face. Without a face
    every figure is NaN (nothing to perceive) but the preview's.

    ``profile_rms`` is the terrain preview's: with ``e_n`` the trace's ``profile_err`` (step ``n``'s RMS over
    the ``2 x 28`` look-ahead points of preview minus map), ``sqrt(mean_n e_n^2)`` over the approach's steps
    (without a face, over every step), i.e. the RMS over every point of every one of those steps.
    """
    nan = {k: math.nan for k in ("distance_rms", "height_rms", "distance_arrival", "height_arrival")}
    profile = trace.get("profile_err")
    if face_x is None:
        # No face to approach: the preview still has the whole terrain to see.
        return nan | {"profile_rms": _rms(profile) * 100.0 if profile is not None else math.nan}
    d_err = (trace["distance_est"] - trace["distance_true"]) * 100.0
    h_err = (trace["height_est"] - trace["height_true"]) * 100.0
    arrivals = _arrivals(trace, face_x)
    end = arrivals[0] + 1 if arrivals else len(d_err)
    near = np.flatnonzero(trace["distance_true"][:end] <= PERCEPTION_WINDOW)
    approach = slice(int(near[0]) if len(near) else end, end)
    at = np.array(arrivals, dtype=int)
    return {
        "distance_rms": _rms(d_err[approach]),
        "height_rms": _rms(h_err[approach]),
        "distance_arrival": _rms(d_err[at]) if len(at) else math.nan,
        "height_arrival": float(np.max(np.abs(h_err[at]))) if len(at) else math.nan,
        # Each step's value is already the RMS over the points: the RMS of those is the RMS over all of them.
        "profile_rms": _rms(profile[approach]) * 100.0 if profile is not None else math.nan,
    }


def traversal_window(trace: Mapping[str, Array], face_x: float | None, cross_index: int | None) -> slice:
    """Indices from the front wheels reaching the face to crossing."""
    n = len(trace["t"])
    if face_x is None:
        return slice(0, n)
    reached = np.flatnonzero(trace["front_axle_x"] >= face_x - WHEEL_RADIUS)
    start = int(reached[0]) if len(reached) else n
    stop = cross_index + 1 if cross_index is not None else n
    return slice(start, max(start, stop))


def episode_metrics(
    trace: Mapping[str, Array],
    *,
    face_x: float | None,
    cross_index: int | None,
    outcome: str,
    failure: str = "",
    floor_deg: float = math.nan,
    roll_floor_deg: float = math.nan,
) -> dict[str, Any]:
    """All of :data:`METRICS` for one episode.

    Args:
        trace: The recorded trace (:data:`TRACE_COLUMNS`).
        face_x: World x of the face, or ``None`` on flat ground.
        cross_index: Trace index at which the rover crossed, or ``None``.
        outcome: How the episode ended (:data:`~suspension.task.rules.OUTCOMES`).
        failure: A failed episode's outcome with its detail (``stalled (rear wheels at the face)``).
        floor_deg: The world's pitch floor, deg (:func:`~suspension.analysis.world_floor.world_floor`;
            NaN when the caller has none, e.g. a rover other than the five-bar).
        roll_floor_deg: The world's roll floor, deg.
    """
    check_choice("outcome", outcome, OUTCOMES)
    flipped, overturned = outcome == "flipped", outcome == "overturned"
    t = trace["t"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    deg = math.degrees
    pitch = trace["pitch_true"]
    win = traversal_window(trace, face_x, cross_index)
    speed_win = trace["speed"][win]
    crossed = cross_index is not None
    torques = np.stack([trace[f"torque_{k}"] for k in ("rl", "rr", "fl", "fr")], axis=1)
    rates = np.stack([trace[f"rate_{k}"] for k in ("rl", "rr", "fl", "fr")], axis=1)
    ctrl_us = trace["ctrl_time"] * 1e6
    pitch_err = trace["pitch_est"] - pitch
    roll_err = trace["roll_est"] - trace["roll_true"]
    perc = perception_errors(trace, face_x)
    return {
        "success": bool(crossed and not flipped and not overturned),
        "crossed": bool(crossed),
        "flipped": bool(flipped),
        "overturned": bool(overturned),
        "time_to_cross_s": float(t[cross_index]) if cross_index is not None else math.nan,
        "peak_pitch_deg": deg(float(np.max(np.abs(pitch)))),
        "rms_pitch_deg": deg(_rms(pitch[win])),
        "peak_roll_deg": deg(float(np.max(np.abs(trace["roll_true"])))),
        "peak_yaw_deg": deg(float(np.max(np.abs(trace["yaw_true"])))),
        "peak_pitch_rate_dps": deg(float(np.max(np.abs(trace["pitch_rate_true"])))),
        "peak_vertical_accel_ms2": float(np.max(np.abs(trace["vertical_accel"]))),
        "speed_mean_ms": float(np.mean(speed_win)) if len(speed_win) else math.nan,
        "speed_min_ms": float(np.min(speed_win)) if len(speed_win) else math.nan,
        "speed_std_ms": float(np.std(speed_win)) if len(speed_win) else math.nan,
        "time_backwards_s": float(np.count_nonzero(trace["speed"] < 0.0) * dt),
        "link_energy_j": float(np.sum(np.abs(torques * rates)) * dt),
        "peak_link_torque_nm": float(np.max(np.abs(torques))),
        "exceeded_20deg": bool(np.any(np.abs(pitch) > math.radians(PITCH_LIMIT_DEG))),
        "max_closure_violation_mm": float(np.max(trace["closure_violation"]) * 1e3),
        "ctrl_time_median_us": float(np.median(ctrl_us)),
        "ctrl_time_p99_us": float(np.percentile(ctrl_us, 99)),
        "est_pitch_rms_err_deg": deg(_rms(pitch_err)),
        "est_roll_rms_err_deg": deg(_rms(roll_err)),
        "est_pitch_peak_err_deg": deg(float(np.max(np.abs(pitch_err)))),
        "est_roll_peak_err_deg": deg(float(np.max(np.abs(roll_err)))),
        "perc_distance_rms_err_cm": perc["distance_rms"],
        "perc_height_rms_err_cm": perc["height_rms"],
        "perc_distance_arrival_err_cm": perc["distance_arrival"],
        "perc_height_arrival_err_cm": perc["height_arrival"],
        "perc_profile_rms_err_cm": perc["profile_rms"],
        "floor_deg": float(floor_deg),
        "roll_floor_deg": float(roll_floor_deg),
        "gap_to_floor_deg": deg(float(np.max(np.abs(pitch)))) - float(floor_deg),
        "outcome": outcome,
        "failure": "" if outcome == "crossed" else (failure or outcome),
    }


def aggregate(
    episodes: Sequence[Mapping[str, Any]], performance: Sequence[Mapping[str, Any]] | None = None
) -> dict[str, dict[str, float]]:
    """Mean, min and max of each numeric metric (booleans as rates).

    Args:
        episodes: Every episode: the boolean (outcome) metrics are rates over these.
        performance: The episodes the other metrics are taken over (default: all of them);
            the harness passes the crossing episodes, so a failed run never enters a headline figure.
    """
    out: dict[str, dict[str, float]] = {}
    perf = episodes if performance is None else performance
    for key in NUMERIC_METRICS:
        pool = episodes if key in BOOL_METRICS else perf
        vals = np.array([float(e[key]) for e in pool], dtype=float)
        finite = vals[np.isfinite(vals)]
        if len(finite) == 0:
            out[key] = {"mean": math.nan, "min": math.nan, "max": math.nan}
        else:
            out[key] = {"mean": float(finite.mean()), "min": float(finite.min()), "max": float(finite.max())}
    return out
