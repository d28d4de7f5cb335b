"""Quasi-static postures over a step: the least-pitch search (the floor's) and a posture plan from it.

Search. With the step's face at ``x = 0`` and one wheel (front, middle or rear)
at a point ``P`` of its climbing path (:func:`climb_path`: up the face, then
round the corner), the wheels ahead on top and those behind on the ground, the
feasible poses of one side's five-bar form a curve in the link-angle plane: on
a grid of link angles the pitch follows in closed form from the farthest other
wheel (``rho sin(theta + alpha) = dz``), and the remaining wheel's height error
changes sign across the curve (marching squares, linear interpolation between
neighbouring reachable grid poses). :meth:`FloorSolver.crossings` returns the
curve's points with their pitch; :meth:`FloorSolver.min_pitch` the least
``|pitch|`` among them. ``suspension.analysis.floor`` takes the floor as the
largest of these minima along every wheel's climb.

Plan. The floor's pointwise argmin jumps across the link range (the least
``|pitch|`` switches branches between neighbouring path points, by up to 74 deg
of link travel), which no rate-limited servo follows. :func:`posture_plan`
instead picks one pose per path point from the curve's points whose pitch stays
within the floor (``|theta| <= F + tol``, where ``F`` is the floor of this height
and ``tol`` a small allowance) and minimises, by dynamic programming over the
points of the three climbs in turn,

    sum_j |u_j - u_{j-1}|^2 + w_pitch sum_j theta_j^2,    u_0 = u_end = 0 (rest),

so consecutive poses move as little as the floor lets them. The plan is indexed
by the climb's progress ``s = wheel + (z - r) / h`` (``z`` the climbing wheel's
centre height, ``r`` the wheel radius, ``h`` the step height), from 0 (front
wheel at the foot of the face) to 3 (rear wheel on top).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from suspension.sim.kinematics import LINK_LIMIT, FiveBar, shipped_fivebar
from suspension.sim.scene import WHEEL_RADIUS
from suspension.types import Array

DEFAULT_GRID = 181
"""Link-angle grid points per axis (0.41 deg spacing over +/-37 deg)."""
DEFAULT_PATH_POINTS = 24
"""Samples of each wheel's climbing path."""
WHEEL_NAMES = ("front", "middle", "rear")


@dataclass(frozen=True)
class FloorPoint:
    """The least pitch at one point of one wheel's climb."""

    wheel: str
    """The climbing wheel: front, middle or rear."""
    x: float
    """Climbing wheel's centre x relative to the face, m."""
    z: float
    """Climbing wheel's centre height above the ground, m."""
    pitch_deg: float
    """Least |pitch| with every wheel on its surface, deg (inf if no reachable pose fits)."""
    theta_front: float
    """Front link angle of the minimiser, rad."""
    theta_rear: float
    """Rear link angle of the minimiser, rad."""


def climb_path(height: float, n: int = DEFAULT_PATH_POINTS, radius: float = WHEEL_RADIUS) -> Array:
    """Points ``(x, z)`` of a wheel centre climbing a step whose face is at ``x = 0``.

    Args:
        height: Step height, m (> 0).
        n: Number of points (split between the vertical segment and the arc).
        radius: Wheel radius, m.

    Returns:
        Array (n, 2) from the first contact with the face to the top of the corner.
    """
    r = radius
    # Arc about the corner (0, height): angle psi from the -x direction.
    psi0 = 0.0 if height >= r else math.asin((r - height) / r)
    n_vert = max(0, n // 3) if height > r else 0
    n_arc = n - n_vert
    pts = []
    if n_vert:
        for z in np.linspace(r, height, n_vert, endpoint=False):
            pts.append((-r, float(z)))
    for psi in np.linspace(psi0, math.pi / 2, n_arc):
        pts.append((-r * math.cos(psi), height + r * math.sin(psi)))
    return np.array(pts)


class FloorSolver:
    """Least-pitch search for one five-bar side over a grid of link angles."""

    def __init__(
        self,
        fivebar: FiveBar | None = None,
        *,
        grid: int = DEFAULT_GRID,
        limit: float = LINK_LIMIT,
        radius: float = WHEEL_RADIUS,
    ) -> None:
        """Precompute the grid poses.

        Args:
            fivebar: One side's kinematics (default: the shipped rover's).
            grid: Grid points per link-angle axis.
            limit: Link-angle limit, rad.
            radius: Wheel radius, m.
        """
        if grid < 5:
            raise ValueError(f"grid={grid} is out of range: allowed 5 or more points per axis")
        self.fivebar = fivebar or shipped_fivebar()
        self.radius = radius
        self.limit = limit
        ang = np.linspace(-limit, limit, grid)
        self.theta_f, self.theta_r = np.meshgrid(ang, ang, indexing="ij")
        pose = self.fivebar.pose(self.theta_f, self.theta_r)
        self.wheels = pose.wheels  # (grid, grid, 3, 2): front, middle, rear
        self.reachable = self.fivebar.reachable(self.theta_f, self.theta_r, limit) & np.all(
            np.isfinite(self.wheels), axis=(-1, -2)
        )
        # Here, not in the first search: a controller builds its plans inside its control loop.
        self._rel = [self._relative(wheel) for wheel in range(3)]

    def _relative(self, wheel: int) -> tuple[Array, ...]:
        """Per climbing wheel, the point-independent arrays (computed once, at construction: most of the cost).

        With ``alpha`` the direction of the farther wheel from the climbing one and ``rho`` its
        distance, the pitch solves ``rho sin(theta + alpha) = dz``: ``theta = b - alpha`` or
        ``pi - b - alpha`` with ``sin b = dz / rho``. Their cosines differ by ``2 cos b cos alpha``,
        so the branch nearer level is the first where ``cos alpha >= 0`` and the second elsewhere,
        fixed per grid pose; and with ``g = sign(cos alpha)``,

            sin theta = (dz/rho) cos alpha - g cos b sin alpha,  cos theta = g cos b cos alpha + (dz/rho) sin alpha,

        with no trigonometric function per point (``theta`` itself, ``atan2``, only where the curve is).
        """
        others = [k for k in range(3) if k != wheel]
        ref, chk = sorted(others, key=lambda k: -abs(k - wheel))
        v_ref = self.wheels[..., ref, :] - self.wheels[..., wheel, :]
        v_chk = self.wheels[..., chk, :] - self.wheels[..., wheel, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = np.hypot(v_ref[..., 0], v_ref[..., 1])
            inv_rho = np.where(self.reachable, 1.0 / rho, np.nan)  # NaN: never inside |dz/rho| <= 1
            alpha = np.arctan2(v_ref[..., 1], v_ref[..., 0])
        ca, sa = np.cos(alpha), np.sin(alpha)
        g = np.where(ca >= 0.0, 1.0, -1.0)
        arrays = (inv_rho, ca, g * sa, g * ca, sa, v_ref[..., 0], v_ref[..., 1], v_chk[..., 0], v_chk[..., 1])
        return tuple(np.ascontiguousarray(a) for a in arrays)

    def crossings(self, wheel: int, point: tuple[float, float], height: float) -> tuple[Array, Array, Array]:
        """Every pose of the feasible curve found on the grid with ``wheel`` at ``point``, the others on their surfaces.

        Args:
            wheel: 0 front, 1 middle, 2 rear.
            point: The climbing wheel's centre ``(x, z)``, face at ``x = 0``.
            height: Step height, m.

        Returns:
            ``(pitch, theta_front, theta_rear)``, rad, one entry per sign change of the
            remaining wheel's height error between neighbouring reachable grid poses
            (first along the front-angle axis, then the rear); empty when nothing fits.
        """
        r = self.radius
        xw, zw = point
        others = [k for k in range(3) if k != wheel]
        # The farther wheel fixes the pitch (best conditioned), the nearer one is checked.
        ref, chk = sorted(others, key=lambda k: -abs(k - wheel))
        target = {k: (height + r if k < wheel else r) for k in others}
        inv_rho, ca, gsa, gca, sa, rx, rz, kx, kz = self._rel[wheel]
        with np.errstate(invalid="ignore"):
            ratio = (target[ref] - zw) * inv_rho
            ok = np.abs(ratio) <= 1.0
            cb = np.sqrt(np.maximum(1.0 - ratio * ratio, 0.0))
        s = ratio * ca - cb * gsa
        c = cb * gca + ratio * sa
        err = kx * s + kz * c - (target[chk] - zw)
        # The others must be on their own side of the face: ahead on top, behind on the ground.
        for k, vx, vz in ((ref, rx, rz), (chk, kx, kz)):
            xk = xw + vx * c - vz * s
            ok &= xk >= 0.0 if k < wheel else xk <= -r
        positive = err > 0.0
        out_th: list[Array] = []
        out_f: list[Array] = []
        out_r: list[Array] = []
        for axis in (0, 1):
            sl_a = [slice(None), slice(None)]
            sl_b = [slice(None), slice(None)]
            sl_a[axis], sl_b[axis] = slice(None, -1), slice(1, None)
            a_, b_ = tuple(sl_a), tuple(sl_b)
            both = ok[a_] & ok[b_] & (positive[a_] != positive[b_])
            if not np.any(both):
                continue
            ea, eb = err[a_][both], err[b_][both]
            w = ea / (ea - eb)
            th_a = np.arctan2(s[a_][both], c[a_][both])
            th_b = np.arctan2(s[b_][both], c[b_][both])
            out_th.append(th_a + w * (th_b - th_a))
            for arr, out in ((self.theta_f, out_f), (self.theta_r, out_r)):
                va, vb = arr[a_][both], arr[b_][both]
                out.append(va + w * (vb - va))
        if not out_th:
            empty = np.empty(0)
            return empty, empty, empty
        return np.concatenate(out_th), np.concatenate(out_f), np.concatenate(out_r)

    def min_pitch(self, wheel: int, point: tuple[float, float], height: float) -> FloorPoint:
        """Least |pitch| with ``wheel`` at ``point`` and the others on their surfaces.

        Args:
            wheel: 0 front, 1 middle, 2 rear.
            point: The climbing wheel's centre ``(x, z)``, face at ``x = 0``.
            height: Step height, m.
        """
        th, tf, tr = self.crossings(wheel, point, height)
        best = (math.inf, math.nan, math.nan)
        if th.size:
            i = int(np.argmin(np.abs(th)))  # the first of equals: the front-angle axis before the rear
            best = (abs(float(th[i])), float(tf[i]), float(tr[i]))
        return FloorPoint(
            wheel=WHEEL_NAMES[wheel],
            x=float(point[0]),
            z=float(point[1]),
            pitch_deg=math.degrees(best[0]),
            theta_front=best[1],
            theta_rear=best[2],
        )

    def profile(self, height: float, *, path_points: int = DEFAULT_PATH_POINTS) -> list[FloorPoint]:
        """The least pitch along every wheel's climb of a step ``height`` m tall."""
        if height <= 0.0:
            return []
        path = climb_path(height, path_points, self.radius)
        return [self.min_pitch(w, (float(p[0]), float(p[1])), height) for w in range(3) for p in path]


PLAN_PATH_POINTS = 36
"""Samples of each wheel's climb in the posture plan."""
PLAN_TOLERANCE = math.radians(0.05)
"""How far above the floor (rad) a planned pose's pitch may be: the grid's interpolation error is about this."""
PLAN_PITCH_WEIGHT = 1.0
"""Weight on the squared pitch of each planned pose against the squared link travel between poses (rad^2/rad^2)."""
_PLAN_CANDIDATES = 160
"""Poses kept per path point (the feasible curve thinned evenly), to bound the dynamic programme's cost."""


@dataclass(frozen=True)
class PosturePlan:
    """Link angles (one side; both sides alike on a step across the path) along a step's climb."""

    height: float
    """Step height, m."""
    progress: Array
    """(n,) climb progress ``s`` of each planned pose: wheel index + its lift fraction (0..3)."""
    theta_front: Array
    """(n,) front link angle, rad."""
    theta_rear: Array
    """(n,) rear link angle, rad."""
    pitch: Array
    """(n,) signed quasi-static pitch of each pose, rad (nose up positive)."""
    floor: float
    """The least peak |pitch| any quasi-static traversal allows on this step, rad."""

    def at(self, progress: Array) -> tuple[Array, Array]:
        """Front and rear link angles (rad) at climb progress ``progress`` (any shape), interpolated linearly."""
        s = np.asarray(progress, float)
        return np.interp(s, self.progress, self.theta_front), np.interp(s, self.progress, self.theta_rear)


def _thin(th: Array, tf: Array, tr: Array, n: int) -> tuple[Array, Array, Array]:
    if th.size <= n:
        return th, tf, tr
    idx = np.unique(np.linspace(0, th.size - 1, n).round().astype(int))
    return th[idx], tf[idx], tr[idx]


def plan_postures(
    height: float,
    solver: FloorSolver | None = None,
    *,
    path_points: int = PLAN_PATH_POINTS,
    tol: float = PLAN_TOLERANCE,
    pitch_weight: float = PLAN_PITCH_WEIGHT,
) -> PosturePlan:
    """The smoothest poses along a step's climb whose pitch stays within its floor (see the module docstring).

    Args:
        height: Step height, m (> 0).
        solver: The least-pitch search (default: the shipped rover's, as the floor uses).
        path_points: Samples of each wheel's climb.
        tol: Allowance above the floor, rad.
        pitch_weight: Weight on squared pitch against squared link travel.

    Raises:
        ValueError: the height is not positive, or some point of the climb has no feasible pose.
    """
    points = list(_climb_points(height, solver or FloorSolver(), path_points))
    return _plan_from_points(height, points, tol=tol, pitch_weight=pitch_weight)


_ClimbPoint = tuple[float, Array, Array, Array]


def _climb_points(height: float, fs: FloorSolver, path_points: int) -> Iterator[_ClimbPoint]:
    """Each climb point's progress and feasible poses ``(s, pitch, front, rear)``, one search per item."""
    if not height > 0.0:
        raise ValueError(f"height={height!r} is out of range: the posture plan needs a step up (> 0 m)")
    r = fs.radius
    path = climb_path(height, path_points, r)
    for w in range(3):
        for p in path:
            th, tf, tr = fs.crossings(w, (float(p[0]), float(p[1])), height)
            if th.size == 0:
                raise ValueError(
                    f"no reachable pose keeps the wheels on a {height:g} m step with the {WHEEL_NAMES[w]} at {p}"
                )
            yield (w + (float(p[1]) - r) / height, th, tf, tr)


def _plan_from_points(height: float, points: list[_ClimbPoint], *, tol: float, pitch_weight: float) -> PosturePlan:
    """The dynamic programme of :func:`plan_postures` over the climb points' feasible poses."""
    steps = _plan_steps(height, points, tol=tol, pitch_weight=pitch_weight)
    while True:
        plan = next(steps)
        if plan is not None:
            return plan


_DP_POINTS_PER_PIECE = 4
"""Climb points of the dynamic programme per piece of a :class:`PlanBuild` (about 1 ms each)."""


def _plan_steps(
    height: float, points: list[_ClimbPoint], *, tol: float, pitch_weight: float
) -> Iterator[PosturePlan | None]:
    """:func:`_plan_from_points` in pieces: ``None`` after every few points of the programme, then the plan."""
    floor = max(float(np.min(np.abs(th))) for _, th, _, _ in points)
    # Dynamic programme: cost-to-come over each point's admissible poses.
    prev_u = np.zeros((1, 2))
    prev_cost = np.zeros(1)
    back: list[Array] = []
    kept: list[tuple[Array, Array, Array]] = []
    for i, (_, th, tf, tr) in enumerate(points):
        if i and i % _DP_POINTS_PER_PIECE == 0:
            yield None
        keep = np.abs(th) <= floor + tol
        th_k, tf_k, tr_k = _thin(th[keep], tf[keep], tr[keep], _PLAN_CANDIDATES)
        u = np.stack([tf_k, tr_k], axis=1)
        # |u_new - u_old|^2 (new, old), the two components summed by hand: the same sum as np.sum over the
        # last axis (a + b), without its (new, old, 2) temporary and reduction (most of a piece's time).
        d0 = u[:, 0, None] - prev_u[None, :, 0]
        d1 = u[:, 1, None] - prev_u[None, :, 1]
        step = d0 * d0 + d1 * d1
        total = prev_cost[None, :] + step
        arg = np.argmin(total, axis=1)
        prev_cost = total[np.arange(len(u)), arg] + pitch_weight * th_k**2
        prev_u = u
        back.append(arg)
        kept.append((th_k, tf_k, tr_k))
    j = int(np.argmin(prev_cost + np.sum(prev_u**2, axis=1)))  # and back to rest on top
    chosen = []
    for i in range(len(points) - 1, -1, -1):
        chosen.append(j)
        j = int(back[i][j])
    chosen.reverse()
    th_out = np.array([kept[i][0][c] for i, c in enumerate(chosen)])
    tf_out = np.array([kept[i][1][c] for i, c in enumerate(chosen)])
    tr_out = np.array([kept[i][2][c] for i, c in enumerate(chosen)])
    s = np.array([p[0] for p in points])
    # The end of one wheel's climb and the start of the next share a progress value: nudge so interp is defined.
    s = s + 1e-9 * np.arange(len(s))
    yield PosturePlan(
        height=float(height), progress=s, theta_front=tf_out, theta_rear=tr_out, pitch=th_out, floor=floor
    )


_PLANS: dict[int, PosturePlan] = {}
"""The shipped rover's posture plans built in this process, by step height in whole millimetres."""
_PLANS_KEPT = 64


def shipped_posture_plan(height_mm: int) -> PosturePlan:
    """:func:`plan_postures` for the shipped rover, cached per step height in whole millimetres."""
    plan = _PLANS.get(height_mm)
    if plan is None:
        plan = plan_postures(height_mm / 1000.0, _shipped_solver())
        _keep(height_mm, plan)
    return plan


def _keep(height_mm: int, plan: PosturePlan) -> None:
    if len(_PLANS) >= _PLANS_KEPT:
        del _PLANS[next(iter(_PLANS))]  # the oldest
    _PLANS[height_mm] = plan


class PlanBuild:
    """The shipped rover's posture plan of one height, built a climb point per :meth:`advance` call.

    A controller calls :meth:`advance` once per control period: each call runs at most one least-pitch
    search or a few points of the dynamic programme (about 0.7 ms median here, with the other core
    busy), so no period stalls on a whole plan (about 0.12 s of searches and programme). The
    plan is handed over on the :data:`CALLS`-th call whether or not this process had built it before
    (then the calls only count): when a plan becomes available depends on the episode alone, never on
    which episodes ran earlier in the process, so the same seed gives the same episode bit for bit.
    """

    CALLS = 3 * PLAN_PATH_POINTS + -(-3 * PLAN_PATH_POINTS // _DP_POINTS_PER_PIECE)
    """Calls until the plan is handed over: one per climb point's search, then the dynamic programme in
    pieces of a few points."""

    def __init__(self, height_mm: int) -> None:
        """Start the build for a step ``height_mm`` mm high (> 0)."""
        if height_mm <= 0:
            raise ValueError(f"height_mm={height_mm!r} is out of range: a posture plan needs a step up (> 0 mm)")
        self.height_mm = height_mm
        self.calls = 0
        self._points: list[_ClimbPoint] = []
        self._search: Iterator[_ClimbPoint] | None = None
        self._steps: Iterator[PosturePlan | None] | None = None
        self._plan: PosturePlan | None = None

    def advance(self) -> PosturePlan | None:
        """Do the next piece of the build; the plan from the :data:`CALLS`-th call on, else ``None``."""
        self.calls += 1
        if self._plan is None:
            self._plan = _PLANS.get(self.height_mm)
        if self._plan is None:
            if self._steps is None:
                if self._search is None:
                    self._search = _climb_points(self.height_mm / 1000.0, _shipped_solver(), PLAN_PATH_POINTS)
                point = next(self._search, None)
                if point is not None:
                    self._points.append(point)
                    return None  # the searches end well before CALLS: the programme's pieces follow
                self._steps = _plan_steps(
                    self.height_mm / 1000.0, self._points, tol=PLAN_TOLERANCE, pitch_weight=PLAN_PITCH_WEIGHT
                )
            plan = next(self._steps)
            if plan is not None:
                self._plan = plan
                _keep(self.height_mm, plan)
                self._points = []
        return self._plan if self.calls >= self.CALLS else None


def shipped_search_grid() -> FloorSolver:
    """The shipped rover's least-pitch search that posture plans are built on (made once per process)."""
    return _shipped_solver()


@functools.cache
def _shipped_solver() -> FloorSolver:
    return FloorSolver(shipped_fivebar(), limit=LINK_LIMIT, radius=WHEEL_RADIUS)
