"""Where each controller loses to the floor: an episode's pitch against it, phase by phase.

:func:`phase_table` rebuilds the wheel centres of an episode from its trace
(chassis position and pitch, the left links' angles, the five-bar), splits the
climb into phases by the wheel in the face region (``-r - 0.02 <= x_w <= 0``)
or, between two wheels' climbs, the next wheel to climb, and reads the floor at
that moment: during a climb the grounded floor of
:mod:`suspension.analysis.floor` interpolated along the wheel's path at its
projected position; between climbs the least pitch with the next wheel on the
ground where it is and the ones ahead on top (the grounded class of
:mod:`suspension.analysis.floor_lifted`, whose interpolated side constraints
hold where the grid search of the grounded floor loses the pose near the
corner). The gap between the chassis pitch and the floor at the same moment
says where, and by how much, a controller sits above the mechanism's limit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from suspension.analysis.floor import (
    DEFAULT_PATH_POINTS,
    Mechanism,
    climb_path,
    default_fivebar,
    floor_profile,
)
from suspension.analysis.floor_lifted import Cut, grounded_least
from suspension.sim.kinematics import FiveBar
from suspension.sim.scene import WHEEL_RADIUS

Array = NDArray[np.float64]

PHASES = ("approach", "front", "front-middle", "middle", "middle-rear", "rear", "on top")
"""Phases of a climb: the wheel in the face region, or the stretch between two wheels' climbs."""
PHASE_TOLERANCE = 0.02
"""How far behind the face's wheel-radius line a wheel counts as climbing, m."""


@dataclass(frozen=True)
class PhaseRow:
    """One phase of an episode against the floor."""

    phase: str
    """One of :data:`PHASES`."""
    t_start: float
    """First sample's time, s."""
    t_end: float
    """Last sample's time, s."""
    peak_pitch_deg: float
    """The episode's peak |pitch| in the phase, deg."""
    floor_deg: float
    """The floor's largest value over the part of the climb visited in the phase, deg."""
    gap_deg: float
    """``peak_pitch_deg - floor_deg``: how far above the mechanism's limit the phase peaked, deg."""
    peak_x: float
    """The phase's wheel's centre x relative to the face at the peak pitch, m (NaN with every wheel on top)."""
    floor_at_peak_deg: float
    """The floor at the moment of the phase's peak pitch, deg."""


def trace_wheels(trace: dict[str, Array], face_x: float, fivebar: FiveBar | None = None) -> Array:
    """Wheel centres (front, middle, rear of the left side) relative to the face: shape (n, 3, 2).

    Args:
        trace: Columns ``x``, ``z`` (chassis, m), ``pitch_true``, ``link_fl``, ``link_rl`` (rad).
        face_x: World x of the face, m.
        fivebar: The side's kinematics (default: the shipped rover's).
    """
    fb = fivebar or default_fivebar()
    local = fb.pose(np.asarray(trace["link_fl"], float), np.asarray(trace["link_rl"], float)).wheels
    th = np.asarray(trace["pitch_true"], float)[:, None]
    s, c = np.sin(th), np.cos(th)
    x = np.asarray(trace["x"], float)[:, None] + local[..., 0] * c - local[..., 1] * s - face_x
    z = np.asarray(trace["z"], float)[:, None] + local[..., 0] * s + local[..., 1] * c
    return np.stack([x, z], axis=-1)


def _path_parameter(path: Array, pts: Array) -> Array:
    """Arc length along polyline ``path`` of each point's nearest point on it."""
    seg = np.diff(path, axis=0)
    length = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    rel = pts[:, None, :] - path[None, :-1, :]
    u = np.clip(np.einsum("nkd,kd->nk", rel, seg) / np.maximum(length**2, 1e-12), 0.0, 1.0)
    near = path[None, :-1, :] + u[..., None] * seg[None]
    dist = np.linalg.norm(pts[:, None, :] - near, axis=-1)
    k = np.argmin(dist, axis=1)
    return np.asarray(cum[k] + u[np.arange(len(pts)), k] * length[k])


def classify_phases(wheels: Array, radius: float = WHEEL_RADIUS) -> NDArray[np.int_]:
    """Index into :data:`PHASES` of every sample, from the wheel centres of :func:`trace_wheels`."""
    x = wheels[..., 0]
    climbing = (x >= -radius - PHASE_TOLERANCE) & (x <= 0.0)
    on_top = x > 0.0
    out = np.empty(len(x), dtype=int)
    for i in range(len(x)):
        if climbing[i, 0]:
            out[i] = 1
        elif climbing[i, 1]:
            out[i] = 3
        elif climbing[i, 2]:
            out[i] = 5
        elif not on_top[i, 0]:
            out[i] = 0
        elif not on_top[i, 1]:
            out[i] = 2
        elif not on_top[i, 2]:
            out[i] = 4
        else:
            out[i] = 6
    return out


APPROACH_SPAN = 0.75
"""How far behind its face-contact point the next wheel's approach floor is tabulated, m."""


@functools.lru_cache(maxsize=16)
def _approach_floor(height: float, mechanism: Mechanism, wheel: int, points: int = 16) -> tuple[Array, Array]:
    """The least pitch with ``wheel`` on the ground before the face (x, deg; NaN where no pose fits)."""
    r = mechanism.wheel_radius
    xs = np.linspace(-r - APPROACH_SPAN, -r, points)
    vals = grounded_least(height, mechanism, [Cut(wheel, float(x), r, 0.0, 1.0, "approach") for x in xs])
    return xs, np.where(np.isfinite(vals), vals, np.nan)


def floor_along(
    trace: dict[str, Array], face_x: float, step_height: float, mechanism: Mechanism | None = None
) -> tuple[NDArray[np.int_], Array, Array]:
    """Phase, floor (deg) and the phase's wheel's centre x (m, face at 0) at every sample of a trace.

    In a wheel's climb the floor is interpolated along that wheel's path at its
    projected position; between climbs it is the least pitch with the next
    wheel on the ground where it is (the previous ones on top); with every wheel
    on top it is 0.
    """
    mech = mechanism or Mechanism()
    r = mech.wheel_radius
    wheels = trace_wheels(trace, face_x, mech.fivebar())
    phase = classify_phases(wheels, r)
    n = len(phase)
    floor, xw = np.zeros(n), np.full(n, math.nan)
    if step_height <= 0.0:
        return phase, floor, xw
    prof = floor_profile(step_height, mech)
    path = climb_path(step_height, DEFAULT_PATH_POINTS, r)
    s_path = _path_parameter(path, path)
    for w in range(3):
        sel = phase == 2 * w + 1
        if np.any(sel):
            pitch = np.array([p.pitch_deg for p in prof[w * len(path) : (w + 1) * len(path)]])
            xw[sel] = wheels[sel, w, 0]
            floor[sel] = np.interp(_path_parameter(path, wheels[sel, w, :]), s_path, pitch)
        sel = phase == 2 * w  # waiting for wheel w: it is on the ground, behind the face
        if np.any(sel):
            xs, vals = _approach_floor(round(step_height, 6), mech, w)
            xw[sel] = wheels[sel, w, 0]
            floor[sel] = np.interp(wheels[sel, w, 0], xs, vals, left=math.nan, right=vals[-1])
    return phase, floor, xw


def phase_table(
    trace: dict[str, Array], face_x: float, step_height: float, mechanism: Mechanism | None = None
) -> list[PhaseRow]:
    """The chassis pitch against the floor, phase by phase (see the module docstring).

    Args:
        trace: An episode trace (``t``, ``x``, ``z``, ``pitch_true``, ``link_fl``, ``link_rl``; rad, m, s).
        face_x: World x of the step's face, m.
        step_height: Step height, m.
        mechanism: The rover's mechanism (default: the shipped one).

    Returns:
        A row per phase the episode visited, in climb order.
    """
    phase, floor, xw = floor_along(trace, face_x, step_height, mechanism)
    t = np.asarray(trace["t"], float)
    pitch = np.degrees(np.abs(np.asarray(trace["pitch_true"], float)))
    rows = []
    for k, name in enumerate(PHASES):
        idx = np.flatnonzero(phase == k)
        if len(idx) == 0:
            continue
        i = int(idx[np.argmax(pitch[idx])])
        fl = floor[idx]
        fmax = float(np.nanmax(fl)) if np.any(np.isfinite(fl)) else math.nan
        rows.append(
            PhaseRow(
                phase=name,
                t_start=float(t[idx[0]]),
                t_end=float(t[idx[-1]]),
                peak_pitch_deg=float(pitch[i]),
                floor_deg=fmax,
                gap_deg=float(pitch[i] - fmax),
                peak_x=float(xw[i]),
                floor_at_peak_deg=float(floor[i]),
            )
        )
    return rows
