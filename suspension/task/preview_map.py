"""The sensed terrain preview (``lidar``, ``stereo``): per-side rays, a per-side elevation map, its query.

:class:`PreviewMapper` estimates the preview ``P`` that :mod:`suspension.task.preview` defines (and
computes from the map under ``ideal``); :mod:`suspension.task.preview_fill` tells the returns on a
riser or past a drop's edge from the ground and fills the map's unseen cells.

**Rays.** :class:`PreviewMapper` is driven by the perception's update, which
owns the odometry, the wheels' kinematics and contacts, and the sensor's
per-episode errors. Every scan of the terrain
sensor (the face scan's beams, rate and latency) also casts, per side, one ray
per beam at the azimuth at which that beam meets the side's wheel track. A
spinning lidar fires every beam at every azimuth and a depth camera's row has
every column, so this selects returns of the real sensor rather than adding a
sensor. The first pass aims at flat ground at rest,

    rho_b = H / tan(-e_b),   sin(alpha_b) = w / rho_b    (beams with rho_b <= 1.02 w: none),

``H`` = :data:`AIM_HEIGHT`; a raised or rolled surface moves a return off its
track (the riser of a 32 cm step by a third of ``w``), so the second pass,
whose returns are kept, takes for each beam whose first return is nearer than
flat ground (a raised surface) the column at which that range ``r_b`` meets the
track in the level frame (a ray that passed over a drop's edge keeps its
column, so that where it passes the near level, the edge's bound, stays on the
track; re-aimed, it put the bound 5 cm long on average and the edge 2 cm):

    sin(alpha_b) = ((sigma_i w - s_y) / r_b + sin(phi) sin(e_b)) / (cos(phi) cos(e_b)),

``s_y`` the sensor's lateral position in the level frame and ``phi`` the
estimated roll. The rover's own wheels (their collision capsules) occlude the
rays: a hit on a rover body is no return. Each range carries the face scan's
noise model, ``r (1 + k) + b + sigma(r) n``, with that scan's per-episode
``k``, ``b`` and mount pitch, and per-ray noise ``n`` and dropout from the
preview's own random stream (seeded with the episode's scan seed and
:data:`PREVIEW_STREAM`: the face scan's draws are untouched). Returns are placed
along their nominal directions, their range less the estimated offset ``b^``,
and levelled by the estimated attitude, ``q = R_y(-p) R_x(phi) (s + (r - b^) u)``,
as the face scan's are.

*Range offset.* ``b`` (up to 2 cm for the lidar) would lift steep returns by up
to ``b`` and shift faces by ``b cos(e)``; the rover calibrates it against its own
wheels. When a side's three wheels stand on one level (every contact within
:data:`REGISTER_MAX_TILT_DEG` of level, heights within ``CALIBRATION_GATE``), the
returns :data:`CALIBRATION_BAND` ahead of its front contact lie on the line
``z = a + c x`` through the three contact points, so each return within the
gate off it gives a residual offset ``d / (u_z - c u_x)`` (``d`` its height off
the line); ``b^`` moves by the median of a scan's residuals with weight
``max(1 / n, CALIBRATION_GAIN)`` (``n`` the scans that calibrated).

*The map.* Per side, a 1-D elevation map along the odometry's distance ``s``
in cells of :data:`MAP_CELL` (2 cm). A ground return from a scan taken at
odometry ``s_k`` with the chassis at height ``zeta_k`` in the map's vertical
frame lands in the cell of ``s_k + q_x`` with height ``zeta_k + q_z``, applied
``latency_s`` after the scan (time-stamped, like the face scan). Each cell keeps
a recency-weighted mean, per scan ``m <- m + a (mean of the scan's ground returns
in it - m)``, ``a = max(1 / n, ALPHA)``, and counts of ground and riser returns
that halve every :data:`EVIDENCE_HALF_LIFE`; a cell whose riser count exceeds its
ground count has no height. A cell in the fan's view (beyond the latest scan's
nearest return) that no scan has hit for :data:`STALE_AGE` has expired: it lies
below the rays now (a drop's shadow, into which odometry drift has carried old
returns). Behind the view, under the rover, the map remembers. The wheels start
it: a wheel's first contact fills the still unknown cells within
:data:`SEED_HALF_WIDTH` of its contact point (the rover powers up on its wheels,
and the fan never sees the ground under the rear ones).

*The vertical frame.* ``zeta`` (the chassis centre's height in the map) is
re-registered every control period from the wheels on near-level ground: a
wheel's contact point ``c`` (its centre minus a wheel radius along the contact
normal: forward kinematics and contact sensing, levelled by the estimated
attitude) lies on the ground the map holds, so ``zeta_i = mean(scanned cells
within 4 cm of s + c_x) - c_z`` and ``zeta`` is their median. Registration
integrates no vertical motion, so it does not drift with time, and a constant
error of the scans' heights cancels between the cells under the wheels and those
ahead. At the first registration the seeds move with ``zeta``, so both halves
of the map agree.

*The query.* ``P[i, k]`` is the mean of the map at ``s + x_k + delta_j`` over
the cell's ``S`` samples, minus ``zeta``, the map's cells without a height filled
from the nearest ones with one (:mod:`suspension.task.preview_fill`). The fill looks
:data:`FILL_REACH` beyond the last point for a gap's far side (a drop's shadow is long).
It is computed when the map changes (a scan applied) and kept between scans;
each period reads it at the new ``s`` and subtracts the new ``zeta``.

**Error model** (to first order). An attitude error ``delta`` tilts the points
about the chassis by ``x delta`` (1.7 cm at 2 m for 0.5 deg); the wheels'
registration is tilted alike, so it acts about the wheels' mean x. The residual
range offset ``b - b^`` lifts a return by ``(b - b^) sin(-e)``; the range noise
``sigma(r)`` (1.6 cm at 2 m for the lidar, 2.7 cm for the stereo) places a
riser's returns ``sigma cos(e)`` off it, and the fan's spacing at 2 m (15-20 cm
along the ground for the lidar) bounds how well an unseen drop edge is placed.
Odometry scale error ``k`` misplaces a cell by ``k`` times the distance driven
since the scans that wrote it (1.5 cm for 1 % over 1.5 m). A face located ``e``
off moves its cell by ``h e / 0.1``: on the 32 cm step 1 cm of face error is
3.2 cm in one cell of 28, so the faces dominate the RMS. Measured figures: the
module docstring of :mod:`suspension.task.perception` and ``benchmarks/perception.py``.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from suspension.sim.scene import WHEEL_RADIUS, WHEELS
from suspension.task.preview import CELL_SAMPLES, PREVIEW_POINTS, PREVIEW_STEP, SAMPLE_X, track_half
from suspension.task.preview_fill import (
    RISER_MIN_DZ,
    _drop_intervals,
    _fill,
    _most_covered,
    _neighbours,
    _riser_returns,
)
from suspension.types import Array

if TYPE_CHECKING:
    from suspension.task.sensors import PerceptionSpec

MAP_CELL = PREVIEW_STEP / CELL_SAMPLES
"""Cell of the sensed elevation map along the odometry's distance, m (the truth's sample spacing)."""
AIM_HEIGHT = 0.53
"""The terrain sensor's height over flat ground at rest, m: the per-side rays are aimed with it."""
ALPHA = 0.1
"""Least weight of a new scan in a map cell's mean (a plain mean of its first ten scans, then about the last ten)."""
SEED_HALF_WIDTH = 0.1
"""At the first update the ground under each wheel fills the map this far either side of it, m."""
REGISTER_MAX_TILT_DEG = 25.0
"""A wheel contact registers the map's vertical frame when its normal is within this of vertical, deg."""
REGISTER_HALF_WIDTH = 2
"""Map cells either side of a wheel contact averaged for its registration (+/- 4 cm)."""
MAP_BEHIND = 5.0
"""The map starts this far behind the start (odometry can run backwards in a rebound), m."""
CALIBRATION_BAND = (0.2, 0.8)
"""Returns this far ahead of a side's front wheel contact (m) calibrate the range offset against its wheels."""
CALIBRATION_GATE = 0.03
"""Returns farther than this from the wheels' line are not ground near the wheels, m (and contacts spread
more than this are not one level)."""
CALIBRATION_GAIN = 0.05
"""Least weight of one scan's range-offset estimate (a running mean over the first 20 scans)."""
CACHE_MARGIN = 0.3
"""The filled map is kept this far behind and ahead of the look-ahead points for the next periods, m."""
FILL_REACH = 2.0
"""How far beyond the last look-ahead point the query looks for the far side of a gap, m (a drop's shadow
behind an edge 2 m ahead is 1.2 m long for the 32 cm drop)."""
EDGE_PAD = 0.02
"""Each drop-edge interval is widened by this either side (the returns' horizontal noise), m."""
EDGE_WINDOW = 1.0
"""Scans of the last this long narrow a drop edge's interval, s (older ones odometry drift has moved)."""
EDGE_WINDOW_M = 0.3
"""A drop edge located within this of a remembered one replaces it, m."""
EDGE_MEMORY = 2.0
"""A located drop edge no scan has seen for this long is forgotten, s."""
STALE_AGE = 0.5
"""A map cell in the fan's view that no scan has hit for this long has expired, s."""
EVIDENCE_HALF_LIFE = 0.2
"""Half-life of a map cell's ground and riser evidence, s: where a face stands is what the last few scans say."""
PREVIEW_STREAM = 0x5052
"""The preview's generator is seeded with ``[scan seed, PREVIEW_STREAM]``: its own stream, so its draws never come
from (or shift) the face scan's generator, seeded with the scan seed alone."""
_SIDE_OF_WHEEL = np.array([0 if w.endswith("left") else 1 for w in WHEELS], dtype=np.intp)
_SIDE_LIST: list[int] = _SIDE_OF_WHEEL.tolist()
_SIDE_WHEELS = np.stack([np.flatnonzero(_SIDE_OF_WHEEL == side) for side in (0, 1)])
_EPS_T = 1e-9
_RAY_GROUPS = np.array([1, 0, 0, 1, 0, 0], dtype=np.uint8)
Contacts = tuple[np.ndarray, Array, Array]
"""Wheel-terrain contacts: (wheel index, levelled normal's x, its z), as the face scan's perception has them."""


@dataclass
class _Filled:
    """The map around the rover, filled for the queries until it changes (see ``PreviewMapper._refill``)."""

    lo: int  # its first cell
    top: int  # the last cell a query may read
    heights: Array  # (2, cells) filled heights
    known: np.ndarray  # (2,) whether the side has any known cell
    reg_sum: Array  # (2, cells + 1) prefix sums of the heights of the cells that register zeta
    reg_count: Array  # (2, cells + 1) prefix counts of those cells


@dataclass
class _PendingScan:
    release_t: float
    t: float
    sensor: tuple[float, float]  # the sensor's (x, z) in the level frame of the chassis centre
    s: float
    zeta: float
    side: np.ndarray  # side index of each return
    qx: Array
    qz: Array


class PreviewMapper:
    """The sensed preview: per-side rays, a per-side elevation map in the odometry frame, and its query.

    Driven by :class:`~suspension.task.perception.TerrainPerception` (which owns the odometry, the wheel
    kinematics and contacts and the sensor's per-episode errors); see the module docstring.
    """

    def __init__(self) -> None:
        """An empty map (call :meth:`reset` with the episode's seed)."""
        self._dirs_key: tuple[int, float, float] | None = None
        self.reset(seed=0)

    def reset(self, *, seed: int | None = None) -> None:
        """Forget the map; the per-ray noise stream restarts from ``seed`` (its own stream)."""
        self._rng = np.random.default_rng(None if seed is None else [seed, PREVIEW_STREAM])
        n = 1024
        self._origin = -MAP_BEHIND
        self._h = np.zeros((2, n))
        self._n = np.zeros((2, n), dtype=np.int64)
        self._seed_cell = np.zeros((2, n), dtype=bool)
        self._ground_w = np.zeros((2, n))
        self._riser_w = np.zeros((2, n))
        self._riser_low = np.full((2, n), np.inf)  # the lowest riser return of the latest scan that hit the cell
        self._w_time = np.zeros((2, n))
        self._registered = False
        self._edges: list[list[list[float]]] = [[], []]  # per side, located drop edges [s, last seen]
        self._edge_obs: list[list[list[float]]] = [[], []]  # per side, recent drop-edge intervals [lo, hi, t]
        self._view_start = [math.inf, math.inf]  # odometry position of each side's nearest return, latest scan
        self._cache: _Filled | None = None  # the filled map around the rover
        self.zeta = 0.0
        """The chassis centre's height in the map's vertical frame, m."""
        self._pending: list[_PendingScan] = []
        self.range_offset = 0.0
        """The estimate of the range offset (its self-calibration against the wheels' contacts), m."""
        self._calibrations = 0
        self._seeded: set[int] = set()
        self.scans = 0
        """Preview scans taken since reset."""
        self.preview: Array = np.full((2, PREVIEW_POINTS), np.nan)
        """The latest preview (``P`` of :mod:`suspension.task.preview`), m."""
        self.returned_at = 0.0
        """Perception time at which the last scan with returns reached the map, s (0 until one has)."""

    # ------------------------------------------------------------------ the rays
    def _directions(self, elevations: Array) -> tuple[Array, np.ndarray]:
        """Nominal chassis-frame directions of the per-side rays (left block, then right) and their sides."""
        key = (len(elevations), float(elevations[0]), float(elevations[-1]))
        if self._dirs_key != key:
            w = track_half()
            rho = AIM_HEIGHT / np.tan(-elevations)
            use = rho > 1.02 * w
            e = elevations[use]
            alpha = np.arcsin(w / rho[use])
            ce = np.cos(e)
            left = np.stack([ce * np.cos(alpha), ce * np.sin(alpha), np.sin(e)], axis=1)
            right = left * np.array([1.0, -1.0, 1.0])
            self._dirs = np.concatenate([left, right])
            self._sides = np.repeat(np.array([0, 1], dtype=np.intp), len(e))
            self._dirs_key = key
        return self._dirs, self._sides

    def scan(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        spec: PerceptionSpec,
        errors: tuple[float, float, float],
        site: int,
        site_body: Array,
        chassis: int,
        level: Array,
        s: float,
        time: float,
        wheels: Array,
        contacts: Contacts | None,
    ) -> None:
        """Cast the per-side rays from the sensor's true pose and queue the levelled returns.

        Args:
            model: The rover's model.
            data: Its data (read, never changed: ``mj_multiRay`` only reads it).
            spec: The sensor's figures (the face scan's, as it is now: a blackout blacks this out too).
            errors: This episode's (range scale error, range offset m, mount pitch error rad), the face scan's.
            site: The sensor site's id.
            site_body: The site's position in the chassis frame, m.
            chassis: The chassis body's id (excluded from the cast).
            level: Chassis-to-level rotation by the estimated attitude.
            s: Odometry at the scan, m.
            time: Perception clock at the scan, s.
            wheels: Wheel centres relative to the chassis centre, levelled by the estimated attitude, (6, 3), m.
            contacts: The wheels' terrain contacts at the scan (for the range offset's calibration), or None.
        """
        nominal, sides = self._directions(spec.elevations())
        xmat = data.xmat[chassis].reshape(3, 3)
        cast = (model, data, spec, errors, xmat, data.site_xpos[site], chassis)
        # First pass: the columns that meet the tracks on flat ground. A raised or rolled surface moves a
        # return off its track (the riser of a 32 cm step by a third of the track's offset), so the second
        # pass takes, per beam, the column at which the first return's range meets the track in the level
        # frame (a spinning lidar has every column; a depth image every pixel of the row).
        ok, r = self._cast(nominal, *cast)
        site_level = level @ site_body
        cr, sr = float(level[1, 1]), float(-level[1, 2])
        sin_e = nominal[:, 2]
        cos_e = np.hypot(nominal[:, 0], nominal[:, 1])
        side_y = np.where(sides == 0, 1.0, -1.0) * track_half()
        rr = np.where(ok, r, 1.0)
        sin_a = ((side_y - site_level[1]) / rr + sr * sin_e) / (cr * cos_e)
        # Only returns nearer than flat ground (a raised surface) are re-aimed: a ray that passed over a drop's
        # edge keeps its column, so where it passes the near level stays on the track (the edge's bound).
        aim = ok & (np.abs(sin_a) < 0.99) & (rr < AIM_HEIGHT / np.maximum(-sin_e, 1e-6))
        aimed = nominal.copy()
        cos_a = np.sqrt(1.0 - np.minimum(sin_a[aim] ** 2, 1.0))
        aimed[aim] = np.stack([cos_e[aim] * cos_a, cos_e[aim] * sin_a[aim], sin_e[aim]], axis=1)
        ok, r = self._cast(aimed, *cast)
        u = aimed[ok] @ level.T
        pts = site_level + (r[ok] - self.range_offset)[:, None] * u
        if contacts is not None:
            self._calibrate(pts, u, sides[ok], wheels, contacts)
        self.scans += 1
        sensor = (float(site_level[0]), float(site_level[2]))
        self._pending.append(
            _PendingScan(time + spec.latency_s, time, sensor, s, self.zeta, sides[ok], pts[:, 0], pts[:, 2])
        )

    def _cast(
        self,
        nominal: Array,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        spec: PerceptionSpec,
        errors: tuple[float, float, float],
        xmat: Array,
        origin: Array,
        chassis: int,
    ) -> tuple[np.ndarray, Array]:
        """Cast rays along chassis-frame ``nominal`` directions (turned by the mount error): (returned, range).

        The range array has one entry per ray (0 where none returned).

        The ranges of the returned rays carry the face scan's noise model: ``r (1 + k) + b + sigma(r) n``,
        with this episode's ``k`` and ``b`` and per-ray noise and dropout from the preview's own stream.
        """
        n = len(nominal)
        range_scale, range_offset, mount_pitch = errors
        # The mount's pitch error turns every ray about the chassis's y axis (raising its elevation).
        cm, sm = math.cos(mount_pitch), math.sin(mount_pitch)
        cast = np.empty_like(nominal)
        cast[:, 0] = nominal[:, 0] * cm - nominal[:, 2] * sm
        cast[:, 1] = nominal[:, 1]
        cast[:, 2] = nominal[:, 0] * sm + nominal[:, 2] * cm
        vec = (cast @ xmat.T).ravel()
        geomid = np.empty(n, dtype=np.int32)
        dist = np.empty(n)
        # Terrain (group 0) and the wheels' collision capsules (group 3): the wheels occlude the tracks.
        mujoco.mj_multiRay(model, data, origin, vec, _RAY_GROUPS, 1, chassis, geomid, dist, None, n, spec.range_max)
        draws = self._rng.standard_normal(n)
        drops = self._rng.uniform(size=n)
        ok = (geomid >= 0) & (dist >= spec.range_min) & (dist <= spec.range_max) & (drops >= spec.dropout)
        ok &= model.geom_bodyid[np.maximum(geomid, 0)] == 0
        r_true = dist[ok]
        r = r_true * (1.0 + range_scale) + range_offset + np.asarray(spec.sigma(r_true)) * draws[ok]
        full = np.zeros(n)
        full[ok] = r
        return ok, full

    def _calibrate(self, pts: Array, u: Array, sides: np.ndarray, wheels: Array, contacts: Contacts) -> None:
        """Update the range offset's estimate from the returns just ahead of the front wheels (module docstring)."""
        lo, hi = CALIBRATION_BAND
        est: list[float] = []
        for side, line in enumerate(_side_contacts(wheels, contacts)):
            if line is None:
                continue
            # The line through the side's three contact points (least squares), in the level frame.
            x, z = line
            xm, zm = sum(x) / 3.0, sum(z) / 3.0
            slope = sum((a - xm) * (b - zm) for a, b in zip(x, z, strict=True)) / sum((a - xm) ** 2 for a in x)
            icpt = zm - slope * xm
            front = max(x)
            sel = (sides == side) & (pts[:, 0] > front + lo) & (pts[:, 0] < front + hi)
            if not sel.any():
                continue
            d = pts[sel, 2] - (icpt + slope * pts[sel, 0])
            gain = u[sel, 2] - slope * u[sel, 0]  # a range error dr moves a return off the line by dr * gain
            near = np.abs(d) < CALIBRATION_GATE
            est.extend((d[near] / gain[near]).tolist())
        if len(est) >= 3:
            self._calibrations += 1
            w = max(1.0 / self._calibrations, CALIBRATION_GAIN)
            # The returns were placed with the current estimate: what is left of the offset is the residual.
            self.range_offset += w * float(np.median(est))

    # ------------------------------------------------------------------ the map
    def _index(self, s: Array) -> np.ndarray:
        """Map cell of odometry positions ``s``, growing the map ahead when needed (dropping none behind)."""
        idx = np.floor((s - self._origin) / MAP_CELL).astype(np.intp)
        top = int(idx.max()) if len(idx) else 0
        if top >= self._h.shape[1]:
            grow = max(top + 1 - self._h.shape[1], self._h.shape[1])
            self._h = np.concatenate([self._h, np.zeros((2, grow))], axis=1)
            self._n = np.concatenate([self._n, np.zeros((2, grow), dtype=np.int64)], axis=1)
            self._seed_cell = np.concatenate([self._seed_cell, np.zeros((2, grow), dtype=bool)], axis=1)
            self._ground_w = np.concatenate([self._ground_w, np.zeros((2, grow))], axis=1)
            self._riser_w = np.concatenate([self._riser_w, np.zeros((2, grow))], axis=1)
            self._riser_low = np.concatenate([self._riser_low, np.full((2, grow), np.inf)], axis=1)
            self._w_time = np.concatenate([self._w_time, np.zeros((2, grow))], axis=1)
        return idx

    def _release(self, time: float) -> None:
        while self._pending and self._pending[0].release_t <= time + _EPS_T:
            p = self._pending.pop(0)
            self._cache = None
            if len(p.qx):
                self.returned_at = time
            idx = self._index(p.s + p.qx)
            z = p.zeta + p.qz
            for side in (0, 1):
                sel = np.flatnonzero((idx >= 0) & (p.side == side))
                if not len(sel):
                    continue
                qx, qz, c = p.qx[sel], p.qz[sel], idx[sel]
                riser = _riser_returns(qx, qz)
                lo_x, hi_x = _drop_intervals(qx, qz, p.sensor)
                self._track_edges(side, p.s + lo_x - EDGE_PAD, p.s + hi_x + EDGE_PAD, p.t)
                # Per cell sums by bincount over the cells' offsets (the returns in fan order, as np.unique's
                # inverse would add them, without its sort).
                base = int(c.min())
                off = c - base
                count = np.bincount(off)
                hit = np.flatnonzero(count)
                cells = hit + base
                # Every cell a return fell in: its ground and riser returns, counts that halve every
                # EVIDENCE_HALF_LIFE (old evidence, carried by drifting odometry, yields to new).
                decay = np.exp2((self._w_time[side, cells] - p.t) / EVIDENCE_HALF_LIFE)
                n_riser = np.bincount(off, weights=riser.astype(float), minlength=len(count))[hit]
                self._riser_w[side, cells] = self._riser_w[side, cells] * decay + n_riser
                if riser.any():
                    # The face's lowest return this scan saw, per cell (the latest scan reaches lowest: the rays
                    # steepen as the rover nears). Below both levels around it, the face is a hole's far wall.
                    low = np.full(len(count), np.inf)
                    np.minimum.at(low, off[riser], z[sel][riser])
                    rc = np.flatnonzero(np.isfinite(low))
                    self._riser_low[side, rc + base] = low[rc]
                self._ground_w[side, cells] = self._ground_w[side, cells] * decay + count[hit] - n_riser
                self._w_time[side, cells] = p.t
                self._view_start[side] = p.s + float(qx.min())
                # The ground returns only are heights (a riser return's height is not the ground's at its x).
                ground = ~riser
                if not ground.any():
                    continue
                off_g = off[ground]
                count_g = np.bincount(off_g, minlength=len(count))
                hit = np.flatnonzero(count_g)
                mean = np.bincount(off_g, weights=z[sel][ground], minlength=len(count))[hit] / count_g[hit]
                cells = hit + base
                self._seed_cell[side, cells] = False
                n = self._n[side, cells] + 1
                a = np.maximum(1.0 / n, ALPHA)
                h = self._h[side, cells]
                self._h[side, cells] = h + a * (mean - h)
                self._n[side, cells] = n

    def _track_edges(self, side: int, lo: Array, hi: Array, t: float) -> None:
        """Locate each side's drop edges from this scan's intervals and the last few scans'.

        The rule: *Risers and drop edges* in :mod:`suspension.task.preview_fill`.
        """
        recent = [e for e in self._edge_obs[side] if e[2] >= t - EDGE_WINDOW]
        found = []
        for a, b in zip(lo.tolist(), hi.tolist(), strict=True):
            # The edge lies in every interval that saw it (the recent ones: odometry drift moves older ones):
            # the middle of the stretch that most of them cover (a return placed past the edge by its noise
            # makes one interval miss it, so not their strict intersection).
            recent.append([a, b, t])
            found.append(_most_covered([(e[0], e[1]) for e in recent if e[0] < b and e[1] > a]))
        self._edge_obs[side] = recent
        # This scan's edges replace the remembered ones near them; the others are kept (out of view now).
        kept = [e for e in self._edges[side] if all(abs(e[0] - m) > EDGE_WINDOW_M for m in found)]
        self._edges[side] = [e for e in kept if e[1] >= t - EDGE_MEMORY] + [[m, t] for m in found]

    def _seed(self, s: float, wheels: Array, contacts: Contacts | None) -> None:
        """Start the map under the wheels: a wheel's first contact fills the still unknown cells around it.

        The rover powers up on its wheels: the contact point (the wheel centre minus a radius along the
        contact's normal) is on the ground, and nothing has been scanned under the rover yet.
        """
        if contacts is None:
            return
        half = round(SEED_HALF_WIDTH / MAP_CELL)
        wheel, nx, nz = contacts
        for i, ax, az in zip(wheel.tolist(), nx.tolist(), nz.tolist(), strict=True):
            if i in self._seeded:
                continue
            self._seeded.add(i)
            side = int(_SIDE_OF_WHEEL[i])
            cx = float(wheels[i, 0]) - WHEEL_RADIUS * ax
            cz = float(wheels[i, 2]) - WHEEL_RADIUS * az
            c = int(self._index(np.array([s + cx]))[0])
            lo, hi = max(c - half, 0), c + half + 1
            empty = self._n[side, lo:hi] == 0
            self._h[side, lo:hi][empty] = self.zeta + cz
            self._n[side, lo:hi][empty] = 1
            self._seed_cell[side, lo:hi][empty] = True
            self._cache = None

    def _register(self, s: float, time: float, wheels: Array, contacts: Contacts) -> None:
        """Re-register ``zeta`` from the wheels on near-level ground (module docstring)."""
        wheel, nx, nz = contacts
        # A dozen contacts at most: Python floats, cheaper here than numpy's per-call overhead.
        cos_max = math.cos(math.radians(REGISTER_MAX_TILT_DEG))
        half = REGISTER_HALF_WIDTH
        wl = wheels.tolist()
        points = []
        for i, ax, az in zip(wheel.tolist(), nx.tolist(), nz.tolist(), strict=True):
            if az >= cos_max:
                cx, cz = wl[i][0] - WHEEL_RADIUS * ax, wl[i][2] - WHEEL_RADIUS * az
                points.append((_SIDE_LIST[i], math.floor((s + cx - self._origin) / MAP_CELL), cz))
        if not points:
            return
        cells = [c for _, c, _ in points]
        cache = self._filled(s, time, min(cells) - half, max(cells) + half)
        last = cache.reg_sum.shape[1] - 1
        found = []
        for side, c, cz in points:
            # The mean height of the contact's registering cells within REGISTER_HALF_WIDTH, from prefix sums.
            a = min(max(c - half - cache.lo, 0), last)
            b = min(max(c + half + 1 - cache.lo, 0), last)
            count = cache.reg_count.item(side, b) - cache.reg_count.item(side, a)
            if count > 0:
                found.append((cache.reg_sum.item(side, b) - cache.reg_sum.item(side, a)) / count - cz)
        if not found:
            return
        zeta = statistics.median(found)
        if not self._registered:
            # The first registration against the scans puts the chassis at the scans' level (a range offset
            # lifts them all alike): the seeds under the rear wheels, in the contacts' frame until now, move
            # with it, so both halves of the map agree.
            self._h[self._seed_cell] += zeta - self.zeta
            self._registered = True
            self._cache = None
        self.zeta = zeta

    def _refill(self, s: float, time: float) -> None:
        """Fill the map's unknown cells around the rover now (module docstring's query), for the next queries.

        Computed when the map changes (a scan applied, the seeds written or moved) or the rover leaves the
        cached stretch: between scans the map stands still, so each period only reads it at its new position.
        """
        # Cells behind the map's start (MAP_BEHIND behind where the episode began) read as its first, unknown.
        lo = max(int(self._index(np.array([s + SAMPLE_X[0] - CACHE_MARGIN]))[0]), 0)
        top = int(self._index(np.array([s + SAMPLE_X[-1] + CACHE_MARGIN]))[0])
        # The fill looks past the last cached cell for the next known one (the far side of a gap there).
        hi = int(self._index(np.array([s + SAMPLE_X[-1] + CACHE_MARGIN + FILL_REACH]))[0]) + 1
        win = slice(lo, hi)
        h = self._h[:, win]
        rw = self._riser_w[:, win]
        low = self._riser_low[:, win]
        gw = self._ground_w[:, win]
        wt = self._w_time[:, win]
        known = (self._n[:, win] > 0) & (gw >= rw)
        # Within the fan's view a cell the scans have stopped hitting lies below their rays (a drop's shadow,
        # which odometry drift has moved old returns into): its height has expired. Behind the view, under
        # the rover, the map remembers.
        cell_s = self._origin + MAP_CELL * np.arange(lo, hi)
        in_view = cell_s[None, :] > np.array(self._view_start)[:, None]
        known &= ~in_view | (wt >= time - STALE_AGE)
        age = np.exp2((wt - time) / EVIDENCE_HALF_LIFE)
        riser = rw * age
        # A lone height between two known neighbours, off both by a riser's step, is a riser return the fan's
        # order did not flag (its neighbours along the fan were far): evidence of a face, not ground.
        prev_h, next_h, has_prev, has_next = _neighbours(h, known)
        lone = known & has_prev & has_next
        lone &= (np.abs(h - prev_h) > RISER_MIN_DZ) & (np.abs(h - next_h) > RISER_MIN_DZ)
        known &= ~lone
        riser = np.where(lone, riser + gw * age, np.where(known, 0.0, riser))
        edge = np.zeros(known.shape, dtype=bool)
        for side in (0, 1):
            for edge_s, _ in self._edges[side]:
                c = math.floor((edge_s - self._origin) / MAP_CELL) - lo
                if 0 <= c < hi - lo:
                    edge[side, c] = True  # known or not: a hole's near edge is often its last ground cell
                    if not known[side, c]:
                        riser[side, c] += 1.0
        # The cells that register zeta: scanned ground, not the seeds (the wheels' own contacts register nothing).
        reg = known & ~self._seed_cell[:, win]
        zero = np.zeros((2, 1))
        self._cache = _Filled(
            lo,
            top,
            _fill(h, known, riser, np.where(known, np.inf, low), edge),
            np.asarray(known.any(axis=1)),
            np.concatenate([zero, np.cumsum(np.where(reg, h, 0.0), axis=1)], axis=1),
            np.concatenate([zero, np.cumsum(reg, axis=1)], axis=1),
        )

    def _filled(self, s: float, time: float, first: int, last: int) -> _Filled:
        """The filled map, refilled if the map changed or cells ``first..last`` lie outside it."""
        if self._cache is None or first < self._cache.lo or last > self._cache.top:
            self._refill(s, time)
        assert self._cache is not None
        return self._cache

    def _query(self, s: float, time: float, wheels: Array) -> Array:
        idx = np.maximum(self._index(s + SAMPLE_X), 0)
        cache = self._filled(s, time, int(idx[0]), int(idx[-1]))
        lo, filled, known = cache.lo, cache.heights, cache.known
        out = filled[:, idx - lo].reshape(2, PREVIEW_POINTS, CELL_SAMPLES).mean(axis=2) - self.zeta
        for side in np.flatnonzero(~known).tolist():
            # Nothing known yet (no wheel has touched down since reset): the ground under the wheels, their
            # centres minus a radius, is all the rover knows.
            x, z = wheels[_SIDE_WHEELS[side], 0], wheels[_SIDE_WHEELS[side], 2] - WHEEL_RADIUS
            order = np.argsort(x)
            g = np.interp(SAMPLE_X, x[order], z[order])
            out[side] = g.reshape(PREVIEW_POINTS, CELL_SAMPLES).mean(axis=1)
        return out

    def update(self, s: float, time: float, wheels: Array, contacts: Contacts | None) -> Array:
        """Apply the scans due by ``time``, re-register the vertical frame and return the preview.

        Args:
            s: Odometry now, m.
            time: Perception clock now, s.
            wheels: Wheel centres relative to the chassis centre, levelled by the estimated attitude, (6, 3), m.
            contacts: The wheels' terrain contacts (wheel index, levelled normal's x and z), or None.
        """
        if len(self._seeded) < len(WHEELS):
            self._seed(s, wheels, contacts)
        self._release(time)
        if contacts is not None:
            self._register(s, time, wheels, contacts)
        self.preview = self._query(s, time, wheels)
        return self.preview


def _side_contacts(wheels: Array, contacts: Contacts) -> list[tuple[list[float], list[float]] | None]:
    """Per side, its three wheels' contact points (their x, their z), or None unless they stand on one level.

    One level: each of the three wheels touches, every contact's normal within :data:`REGISTER_MAX_TILT_DEG`
    of vertical, and their heights within ``CALIBRATION_GATE``; a wheel with several contacts gives their mean.
    """
    wheel, nx, nz = contacts
    cos_max = math.cos(math.radians(REGISTER_MAX_TILT_DEG))
    # A dozen contacts at most: Python floats, cheaper here than numpy's per-call overhead.
    sums = [[0, 0.0, 0.0, True] for _ in WHEELS]  # contacts, sum of nx, sum of nz, all near-level
    for i, ax, az in zip(wheel.tolist(), nx.tolist(), nz.tolist(), strict=True):
        acc = sums[i]
        acc[0] += 1
        acc[1] += ax
        acc[2] += az
        acc[3] = acc[3] and az >= cos_max
    wl = wheels.tolist()
    out: list[tuple[list[float], list[float]] | None] = []
    for members in _SIDE_WHEELS.tolist():
        if not all(sums[i][0] and sums[i][3] for i in members):
            out.append(None)
            continue
        xs = [wl[i][0] - WHEEL_RADIUS * sums[i][1] / sums[i][0] for i in members]
        zs = [wl[i][2] - WHEEL_RADIUS * sums[i][2] / sums[i][0] for i in members]
        out.append((xs, zs) if max(zs) - min(zs) < CALIBRATION_GATE else None)
    return out
