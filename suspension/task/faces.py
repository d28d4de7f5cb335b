"""The step estimator: the faces in one scan's terrain profile (:func:`find_faces`).

The profile is the scan's returns in the level frame of the chassis centre
(:mod:`suspension.task.perception` places them): ``q_x`` the horizontal distance
ahead of the chassis centre, ``q_z`` the height relative to it, in fan order.

**Step estimator** (:func:`find_faces`). Along the fan (near to far), the
profile ``q_z`` is split by binary segmentation: the split minimising the two
sides' squared deviation from their means is a face candidate when the two
sides' medians differ by at least ``min_face_height``. With ground level ``g``
and top level ``t`` (those medians at first) and ``h = t - g``, the face's x
is the median x of the riser's own returns: the run of points, contiguous
along the fan around the split, between ``g + h/4`` and ``t - h/4`` (with
none, midway between the two points either side of the split; for a drop,
whose riser is hidden from above, the last point before the split on the
upper level). Then ``g`` and ``t`` are re-taken as the
medians of the points more than a margin ``3 sigma(r) + 2 cm`` before and
after the face and within ``LEVEL_WINDOW`` of it (at least the
``MIN_LEVEL_POINTS`` nearest ones, where the fan is sparse far away), and the
face is re-located; three passes. A riser spanning more than
``MAX_RISER_WIDTH`` in x beyond its margins is a slope, not a face. The
segmentation then recurses into each side without the riser's points (at most
``MAX_FACES_PER_SCAN`` levels deep). Because the two levels are medians of
point sets separated horizontally by ``Delta x = top_x - ground_x``, an
attitude error ``delta`` gives a height error of ``tan(delta) Delta x``; on
this rover's fan ``Delta x`` is 0.4-1.6 times the distance to the face (the
far level's points get sparser with range), so a 1 deg pitch error reads the
32 cm step 1-4 cm too high between 1 and 3.6 m. It also moves the face by a
few mm (the points lie below the chassis centre).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from suspension.types import Array

Mask = NDArray[np.bool_]

MAX_FACES_PER_SCAN = 3
"""Most faces one scan may report (binary-segmentation splits)."""
LEVEL_WINDOW = 0.6
"""Ground and top points are taken within this horizontal distance of the face, m."""
MIN_LEVEL_POINTS = 3
"""Fewest points taken for a level: where the fan is sparse (far away) the nearest ones beyond the window."""
MAX_RISER_WIDTH = 0.2
"""A riser spanning more than this in x (beyond its noise margin) is a slope, not a face, m."""


@dataclass(frozen=True)
class FaceDetection:
    """A face found in one scan, in the level frame of the chassis centre at the scan."""

    x: float
    """Horizontal distance from the chassis centre to the face, m."""
    height: float
    """Height change across the face, m (negative: a drop)."""
    ground_x: float
    """Median x of the points taken as the level before the face, m."""
    top_x: float
    """Median x of the points taken as the level after the face, m."""


def _median(a: Array) -> float:
    """Median of a short array (numpy's median costs ~10 us of overhead per call on a few dozen values)."""
    v = sorted(a.tolist())
    n = len(v)
    return float(v[n // 2]) if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2.0


def _best_split(z: Array, min_side: int) -> tuple[int, float] | None:
    """(k, |mean(z[k:]) - mean(z[:k])|) for the k minimising both sides' squared deviation from their means."""
    n = len(z)
    if n < 2 * min_side:
        return None
    c1 = np.cumsum(z)
    c2 = np.cumsum(z * z)
    k = np.arange(min_side, n - min_side + 1)
    left = c2[k - 1] - c1[k - 1] ** 2 / k
    right = (c2[-1] - c2[k - 1]) - (c1[-1] - c1[k - 1]) ** 2 / (n - k)
    i = int(np.argmin(left + right))
    kk = int(k[i])
    return kk, abs((c1[-1] - c1[kk - 1]) / (n - kk) - c1[kk - 1] / kk)


def _level(sel: Mask, dist: Array) -> Mask:
    """``sel``, or if it holds fewer than MIN_LEVEL_POINTS, the MIN_LEVEL_POINTS candidates nearest the face."""
    if sel.sum() >= MIN_LEVEL_POINTS:
        return sel
    cand = np.flatnonzero(np.isfinite(dist))
    out = np.zeros(len(sel), dtype=bool)
    out[cand[np.argsort(dist[cand])[:MIN_LEVEL_POINTS]]] = True
    return out


def _refine(
    x: Array, z: Array, m: Array, k: int, g: float, t: float, min_height: float
) -> tuple[FaceDetection | None, int, int]:
    """Locate the face between levels g and t in one segment; also the index range its riser occupies."""
    face = None
    gx = tx = math.nan
    near = np.zeros(len(x), dtype=bool)
    margin = _median(m)
    for _ in range(3):
        loc = _locate(x, z, k, g, t, margin)
        if loc is None or loc[1] > MAX_RISER_WIDTH:
            face = None
            break
        face = loc[0]
        before = x < face - m
        after = x > face + m
        # Within LEVEL_WINDOW of the face, or the few nearest points when the fan is sparse there (far away).
        near = _level(before & (x > face - LEVEL_WINDOW), np.where(before, face - x, np.inf))
        if t < g:
            # Beyond a drop's edge the riser is hidden: the lower level starts after the shadow.
            far = after
        else:
            far = _level(after & (x < face + LEVEL_WINDOW), np.where(after, x - face, np.inf))
        if not near.any() or not far.any():
            face = None
            break
        g, t = _median(z[near]), _median(z[far])
        gx, tx = _median(x[near]), _median(x[far])
    if face is None:
        return None, len(x), len(x)
    inside = np.flatnonzero((x >= face - m) & (x <= face + m))
    a = int(inside[0]) if len(inside) else int(np.flatnonzero(near)[-1]) + 1
    b = int(inside[-1]) + 1 if len(inside) else a
    if abs(t - g) < min_height:
        return None, a, b
    return FaceDetection(x=face, height=t - g, ground_x=gx, top_x=tx), a, b


def _segment(
    x: Array, z: Array, m: Array, lo: int, hi: int, min_height: float, depth: int, out: list[FaceDetection]
) -> None:
    """Binary segmentation of the profile [lo, hi): a face at the best split, then each side without its riser."""
    if depth <= 0:
        return
    best = _best_split(z[lo:hi], 2)
    # The means' difference is a cheap first test: a flat segment's is noise, far below half a face.
    if best is None or best[1] < min_height / 2:
        return
    k = best[0]
    split = lo + k
    g, t = _median(z[lo:split]), _median(z[split:hi])
    if abs(t - g) < min_height:
        return
    det, a, b = _refine(x[lo:hi], z[lo:hi], m[lo:hi], k, g, t, min_height)
    if det is None:
        a, b = k, k
    else:
        out.append(det)
    _segment(x, z, m, lo, lo + a, min_height, depth - 1, out)
    _segment(x, z, m, lo + b, hi, min_height, depth - 1, out)


def _locate(x: Array, z: Array, k: int, g: float, t: float, margin: float) -> tuple[float, float] | None:
    """(face x, riser width) at the split before index k between the levels g and t, or None."""
    h = t - g
    if h < 0.0:
        # A drop: the riser faces away, so the edge is the last point before the split still on the upper level.
        i = k - 1
        while i >= 0 and z[i] < g + h / 2:
            i -= 1
        return (float(x[i]), 0.0) if i >= 0 else None
    # The riser's own returns: the run of points between the levels around the split (contiguous along the
    # fan, so a far point that happens to lie between the levels is not taken for part of this riser).
    band = (z > g + h / 4) & (z < t - h / 4)
    a = b = k
    while a > 0 and band[a - 1]:
        a -= 1
    while b < len(z) and band[b]:
        b += 1
    if b > a:
        xr = x[a:b]
        return _median(xr), max(float(xr.max() - xr.min()) - 2 * margin, 0.0)
    if k <= 0 or k >= len(z):
        return None
    return (float(x[k - 1]) + float(x[k])) / 2, 0.0


def find_faces(x: Array, z: Array, min_height: float, margin: float | Array = 0.03) -> list[FaceDetection]:
    """Faces in a terrain profile, nearest first.

    Args:
        x: Horizontal distances of the returns ahead of the chassis centre, in fan order (near to far), m.
        z: Their heights relative to the chassis centre, m.
        min_height: Smallest height change reported, m.
        margin: How far from a face a point must be to count as level ground, m (a scalar, or one per
            point: the ranging noise makes risers look thick).

    Returns:
        The faces found. Each one's height is the median height of the points after it minus that of the
        points before it, both within :data:`LEVEL_WINDOW` of the face; under an attitude error ``delta``
        it is off by about ``tan(delta) * (top_x - ground_x)``.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    m = np.array(np.broadcast_to(np.asarray(margin, dtype=float), x.shape))
    faces: list[FaceDetection] = []
    _segment(x, z, m, 0, len(z), min_height, MAX_FACES_PER_SCAN, faces)
    return sorted(faces, key=lambda f: f.x)
