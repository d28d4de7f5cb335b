"""The sensed preview's map: the faces among a scan's returns, and its unseen cells filled.

:class:`~suspension.task.preview_map.PreviewMapper` keeps per side a map of ground heights along
the odometry's distance (:mod:`suspension.task.preview_map`); the functions here tell the returns on
a riser or past a drop's edge from the ground's, and fill the cells the map has no height for.

*Risers and drop edges.* Along one side's fan (near to far) a return whose
height differs from a neighbour's by more than :data:`RISER_MIN_DZ` and more than
their horizontal separation is on a riser: its height is not the ground's at its
x, so it is kept as evidence of a face, not as a height. A return more than
:data:`RISER_MIN_DZ` below the one before it means the ray to it passed over an
edge: the edge lies between the last near return ``x_i`` and ``x_c``, where that
ray descends to the near level (the median of the last three near returns). The
intervals of the scans of the last :data:`~suspension.task.preview_map.EDGE_WINDOW`
that overlap are combined: the edge is the middle of the stretch most of them
cover (:func:`_most_covered`).

*The fill.* A cell without a height is filled from the nearest cells with one,
``h_b`` before and ``h_a`` after: with riser or
drop-edge evidence between them, the face stands at the evidence-weighted mean
cell (``h_b`` up to it, ``h_a`` after, the cell holding it split in proportion);
without, a gap whose far side is no lower rose somewhere between two sparse
returns (interpolated), and one whose far side is lower is a shadow, below the
ray that passed over it (``h_a`` back to the edge). A hole, a located drop edge
and then face returns more than :data:`RISER_MIN_DZ` below both sides' levels (a
ditch's far wall), reads its wall's lowest return from the edge to the wall
(:func:`_fill_holes`).
"""

from __future__ import annotations

import numpy as np

from suspension.types import Array

RISER_MIN_DZ = 0.03
"""Least height change between neighbouring returns along a fan for them to be a riser's, m (3 sigma of the
lidar's vertical noise between two returns)."""


def _riser_returns(x: Array, z: Array) -> np.ndarray:
    """Which returns of one side's fan (in fan order, near to far) lie on a riser, not on the ground.

    A return is on a riser when the next one along the fan is higher by more than :data:`RISER_MIN_DZ` and
    by more than their horizontal separation (a surface steeper than 45 deg, facing the sensor), or the one
    before it lower by as much.
    """
    out = np.zeros(len(x), dtype=bool)
    if len(x) < 2:
        return out
    # Climbing only: a riser facing the sensor rises along the fan; one facing away (a drop's) is never seen,
    # and the jump down past a drop's edge is a shadow, not a riser.
    dz = np.diff(z)
    steep = (dz > RISER_MIN_DZ) & (dz > np.abs(np.diff(x)))
    out[:-1] |= steep
    out[1:] |= steep
    return out


def _most_covered(intervals: list[tuple[float, float]]) -> float:
    """The middle of the stretch covered by the most of ``intervals`` (the first such stretch)."""
    ends = sorted([(a, 1) for a, _ in intervals] + [(b, -1) for _, b in intervals])
    best, depth, start, mid = 0, 0, 0.0, (intervals[0][0] + intervals[0][1]) / 2.0
    for x, step in ends:
        if step < 0 and depth == best:
            mid = (start + x) / 2.0
        depth += step
        if depth > best:
            best, start = depth, x
    return mid


def _drop_intervals(x: Array, z: Array, sensor: tuple[float, float]) -> tuple[Array, Array]:
    """Where the edges of drops may stand along one side's fan (returns in fan order, near to far), x ahead, m.

    Where a return lies more than :data:`RISER_MIN_DZ` below the one before it along the fan, the ray to it
    passed over the nearer level beyond that return: the edge lies between that return, ``x_i``, and where
    the ray descends to the nearer level, ``x_c``. Returns the intervals' (lower, upper) ends.
    """
    none = (np.zeros(0), np.zeros(0))
    if len(x) < 2:
        return none
    drop = np.flatnonzero((np.diff(z) < -RISER_MIN_DZ) & (np.diff(x) > 0.0))
    if not len(drop):
        return none
    xs, zs = sensor
    x1, z1 = x[drop + 1], z[drop + 1]
    # The ray from the sensor to the far return crosses the near level at x_c; the level is the median of the
    # last three returns on it (one return's noise, along a ray this shallow, moves x_c by several times it).
    level = np.median(np.stack([z[np.maximum(drop - k, 0)] for k in range(3)]), axis=0)
    x_cross = xs + (level - zs) * (x1 - xs) / np.where(z1 - zs < 0.0, z1 - zs, -1e-9)
    return x[drop], np.clip(x_cross, x[drop], x1)


def _neighbours(h: Array, known: np.ndarray) -> tuple[Array, Array, np.ndarray, np.ndarray]:
    """Per row, each cell's nearest known cell strictly before and strictly after it: (their heights, whether)."""
    n = h.shape[1]
    i = np.broadcast_to(np.arange(n), h.shape)
    upto = np.maximum.accumulate(np.where(known, i, -1), axis=1)
    fromon = np.minimum.accumulate(np.where(known, i, n)[:, ::-1], axis=1)[:, ::-1]
    before = np.concatenate([np.full((h.shape[0], 1), -1), upto[:, :-1]], axis=1)
    after = np.concatenate([fromon[:, 1:], np.full((h.shape[0], 1), n)], axis=1)
    hb = np.take_along_axis(h, np.maximum(before, 0), axis=1)
    ha = np.take_along_axis(h, np.minimum(after, n - 1), axis=1)
    return hb, ha, before >= 0, after < n


def _fill(h: Array, known: np.ndarray, riser: Array, low: Array | None = None, edge: np.ndarray | None = None) -> Array:
    """``h`` (one row per side) with its unknown cells filled (module docstring's fill).

    Args:
        h: Cell heights (meaningful where ``known``).
        known: Cells with a ground height.
        riser: Riser evidence of each unknown cell (its riser and drop-edge evidence; 0 where known).
        low: The lowest riser return seen in each unknown cell (inf: none), m; None: no holes filled.
        edge: The cells holding a located drop edge (with ``low``).
    """
    rows, n = h.shape
    i = np.broadcast_to(np.arange(n), h.shape)
    before = np.maximum.accumulate(np.where(known, i, -1), axis=1)
    after = np.minimum.accumulate(np.where(known, i, n)[:, ::-1], axis=1)[:, ::-1]
    hb = np.take_along_axis(h, np.maximum(before, 0), axis=1)
    ha = np.take_along_axis(h, np.minimum(after, n - 1), axis=1)
    # A gap with riser (or drop-edge) evidence: the face stands at the evidence-weighted mean cell, the near
    # level up to it, the far level after, the cell holding it split in proportion. Without evidence, a gap
    # whose far side is no lower rose somewhere between two sparse returns: interpolate; one whose far side
    # is lower is a shadow, below the ray that passed over it: the lower level reaches back to the edge.
    zero = np.zeros((rows, 1))
    cw = np.concatenate([zero, np.cumsum(riser, axis=1)], axis=1)
    cx = np.concatenate([zero, np.cumsum(riser * i, axis=1)], axis=1)
    b0, a0 = np.maximum(before + 1, 0), np.minimum(after, n)
    w = np.take_along_axis(cw, a0, axis=1) - np.take_along_axis(cw, b0, axis=1)
    wx = np.take_along_axis(cx, a0, axis=1) - np.take_along_axis(cx, b0, axis=1)
    face = np.where(w > 0, wx / np.where(w > 0, w, 1.0), 0.0)  # cell index of the face
    beyond = np.clip(i + 0.5 - face, 0.0, 1.0)  # the share of the cell past the face
    stepped = hb + (ha - hb) * beyond
    ramp = hb + (ha - hb) * (i - before) / np.maximum(after - before, 1)
    inner = np.where(w > 0, stepped, np.where(ha >= hb, ramp, ha))
    fill = np.where(before < 0, ha, np.where(after >= n, hb, inner))
    if low is not None:
        _fill_holes(fill, before, after, low, np.zeros(h.shape, dtype=bool) if edge is None else edge, hb, ha)
    return np.where(known, h, fill)


def _fill_holes(fill: Array, before: Array, after: Array, low: Array, edge: np.ndarray, hb: Array, ha: Array) -> None:
    """Lower, in place, the unseen floor of every hole: a gap whose face returns lie below both its sides.

    A ditch's floor is hidden from a sensor this low until the rover is close (the rays that pass its near
    edge meet the far wall), and both sides of the gap stand at about one level, so the step-or-ramp fill
    reads it as level ground. The far wall's returns tell otherwise: the floor lies below the lowest of
    them, ``z_w``. When the gap holds a located drop edge before its wall returns and ``z_w`` is more than
    :data:`RISER_MIN_DZ` below both sides' levels, the gap's cells from that edge to its last wall return
    read ``z_w``: the highest floor the rays allow, so the estimate errs shallow, never deeper than seen.
    (Without the edge, low face returns are a riser's, scattered along the path by the range noise.)
    """
    n = fill.shape[1]
    gap = np.isfinite(low) & (before >= 0) & (after < n)
    gaps = {(int(r), int(before[r, c]), int(after[r, c])) for r, c in zip(*np.nonzero(gap), strict=True)}
    for r, b, a in sorted(gaps):
        zw = float(low[r, b + 1 : a].min())
        depth = min(hb[r, b + 1], ha[r, b + 1]) - zw
        ev = np.flatnonzero(edge[r, b:a]) - 1  # from the gap's last ground cell on (-1: that cell)
        walls = np.flatnonzero(np.isfinite(low[r, b + 1 : a]))
        # A hole has a near edge the rays passed over: a located drop edge before the wall. Without one, low
        # face returns are a riser's scattered along the path by range noise (a step's, onto its own top).
        if not len(ev) or ev[0] >= walls[0] or depth <= RISER_MIN_DZ:
            continue
        first = b + 1 + max(int(ev[0]), 0)
        last = b + 1 + int(walls[-1])
        fill[r, first : last + 1] = np.minimum(fill[r, first : last + 1], zw)
