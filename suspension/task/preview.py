"""Terrain preview: per side, the ground's height relative to the chassis at fixed look-ahead points.

**Definition.** The preview is an array of shape ``(2, N)`` (:data:`PREVIEW_POINTS`
``N = 28``): row 0 the left wheel track, row 1 the right one, column ``k`` the
look-ahead point ``x_k`` = :data:`PREVIEW_X` ``[k] = -0.7 + 0.1 k`` m (from under
the rear wheels, whose centres sit 0.71 m behind the chassis centre at rest, to
2.0 m ahead of the chassis centre). Each value is the mean ground height over the
point's cell, the ``0.1`` m along the track centred on it, relative to the chassis
centre's height, m (negative: below the chassis; about -0.425 on flat ground at rest):

    P[i, k] = (1/S) sum_j g(x_c + x_k + delta_j, y_c + sigma_i w) - z_c,
    delta_j = (j + 1/2) 0.1 / S - 0.05,  j = 0..S-1,   sigma = (+1, -1),

with ``g`` the terrain's map (``ground_height``), ``(x_c, y_c, z_c)`` the
chassis centre in the world, ``w`` the wheel centres' lateral offset
(:func:`~suspension.sim.kinematics.shipped_track_half`, 0.34 m) and ``S`` =
:data:`CELL_SAMPLES` (5: every 2 cm). The frame is the one the observation's
``distance`` already uses: level (heights along world z, so independent of the
chassis's pitch and roll) and along the path (world x; the rover's yaw drift is
ignored, as the scan ignores it). The cell mean rather than a point sample
because a wheel 0.3 m across feels the ground averaged over its footprint, and
because a point sample on a vertical face is a step function of where the face
falls: a face located ``e`` off moves a cell mean by ``h e / 0.1``, a point sample
by ``h`` or nothing.

**Ideal** (``perception ideal``): ``P`` from the map at the true pose, computed
only when a controller reads it (:class:`MapPreview`).

**Sensed** (``lidar``, ``stereo``): :class:`~suspension.task.preview_map.PreviewMapper`
casts per-side rays with every scan of the terrain sensor, keeps a per-side
elevation map in the odometry frame and reads ``P`` from it
(:mod:`suspension.task.preview_map`, with its equations and error model);
:mod:`suspension.task.preview_fill` finds the faces among its returns and fills
the map's unseen cells.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from suspension.sim.scene import front_axle_x
from suspension.sim.terrain import Terrain
from suspension.types import Array

PREVIEW_START = -0.7
"""First look-ahead point, m ahead of the chassis centre (under the rear wheels, at -0.71 m at rest)."""
PREVIEW_STEP = 0.1
"""Spacing of the look-ahead points, m (and the length of the cell each one averages)."""
PREVIEW_POINTS = 28
"""Look-ahead points per side: -0.7 to 2.0 m."""
PREVIEW_X: Array = PREVIEW_START + PREVIEW_STEP * np.arange(PREVIEW_POINTS, dtype=float)
"""The look-ahead points, m ahead of the chassis centre along the path."""
PREVIEW_SIDES = ("left", "right")
"""Row order of the preview: the left wheel track (+y), then the right one."""
CELL_SAMPLES = 5
"""Samples of the map per preview cell (every 2 cm)."""

_SUB = PREVIEW_STEP * ((np.arange(CELL_SAMPLES) + 0.5) / CELL_SAMPLES - 0.5)
SAMPLE_X: Array = (PREVIEW_X[:, None] + _SUB[None, :]).ravel()
"""Every sample's x ahead of the chassis centre, point-major (``CELL_SAMPLES`` per look-ahead point), m."""


@functools.cache
def track_half() -> float:
    """Lateral offset of the wheel tracks from the centre line, m (the shipped rover's, read once)."""
    from suspension.sim.kinematics import shipped_track_half

    return shipped_track_half()


def map_preview(terrain: Terrain, position: Array | Sequence[float]) -> Array:
    """The preview from the map: ``P`` of the module docstring for the chassis centre at ``position``.

    Args:
        terrain: The terrain (its ``ground_height`` is the map).
        position: The chassis centre's world (x, y, z), m.

    Returns:
        Shape ``(2, PREVIEW_POINTS)``: left row, right row, m relative to the chassis centre's height.
    """
    x, y, z = float(position[0]), float(position[1]), float(position[2])
    xs = x + SAMPLE_X
    fa = front_axle_x()
    w = track_half()
    out = np.empty((2, PREVIEW_POINTS))
    for i, side in enumerate((1.0, -1.0)):
        g = np.asarray(terrain.ground_height(xs, y + side * w, fa), dtype=float)
        out[i] = g.reshape(PREVIEW_POINTS, CELL_SAMPLES).mean(axis=1) - z
    return out


class MapPreview:
    """The ideal preview of one moment, computed when called (the pose is copied; the map is the terrain's).

    A plain class with slots, not a dataclass: the closed loop makes one every control period under ideal
    perception, where the preview is rarely read, so its construction must cost next to nothing.
    """

    __slots__ = ("position", "terrain")

    def __init__(self, terrain: Terrain, x: float, y: float, z: float) -> None:
        """Keep the terrain and the chassis centre's world position ``(x, y, z)``, m."""
        self.terrain = terrain
        self.position = (x, y, z)

    def __call__(self) -> Array:
        """:func:`map_preview` at the stored pose."""
        return map_preview(self.terrain, self.position)
