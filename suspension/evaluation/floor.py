"""The quasi-static floor on peak chassis pitch that the mechanism allows over a step.

Problem. A step of height ``h`` with its face at ``x = 0`` is a polygon; a wheel
of radius ``r`` is *on its surface* when its centre lies on the curve at
distance ``r`` from the terrain: ``z = r`` on the ground, the vertical segment
``x = -r, r <= z <= h`` while it climbs the face (when ``h > r``), the arc of
radius ``r`` about the corner, and ``z = h + r`` on top. On a step across the
path both sides are alike and the roll is zero, so one side's planar five-bar
(:class:`~suspension.sim.kinematics.FiveBar`) decides the pitch.

Any traversal moves each wheel, in turn, along its climbing path ``P_w(s)``
(vertical segment, then corner arc), while the wheels ahead of it ride on top
and those behind ride on the ground (the wheels are about 0.68 m apart, so one
wheel at a time is in the face region). At the moment wheel ``w`` is at point
``P`` the chassis pitch is at least

    m_w(P) = min |theta|  over reachable (theta_f, theta_r) and theta such that
             every other wheel k sits on its surface:
             z_k(theta_f, theta_r, theta) = H_k,  x_k on its side of the face,

with the world height of wheel ``k`` relative to ``P``

    z_k - z_P = v_x sin(theta) + v_z cos(theta),    v = p_k - p_w (chassis frame),

so the floor is ``max_w max_s m_w(P_w(s))``: no quasi-static traversal that
keeps every wheel on its surface can have a smaller peak pitch.

Computation. For each pose on a grid of link angles the pitch is solved in
closed form from the farthest other wheel (``rho sin(theta + alpha) = dz``);
the remaining wheel's height error then changes sign across the feasible set,
a curve in the link-angle plane, and the pitch is interpolated linearly at each
sign change between neighbouring reachable grid poses (marching squares). The
grid's spacing sets the accuracy; :func:`brute_force_min_pitch` checks it with
a plain search over link angles and pitch.
"""

from __future__ import annotations

import functools
import math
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


def default_fivebar() -> FiveBar:
    """The left side's five-bar of the shipped rover model (the right side mirrors it)."""
    return shipped_fivebar()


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

    def __init__(self, fivebar: FiveBar | None = None, *, grid: int = DEFAULT_GRID, limit: float = LINK_LIMIT) -> None:
        """Precompute the grid poses.

        Args:
            fivebar: One side's kinematics (default: the shipped rover's).
            grid: Grid points per link-angle axis.
            limit: Link-angle limit, rad.
        """
        if grid < 5:
            raise ValueError(f"grid={grid} is out of range: allowed 5 or more points per axis")
        self.fivebar = fivebar or default_fivebar()
        ang = np.linspace(-limit, limit, grid)
        self.theta_f, self.theta_r = np.meshgrid(ang, ang, indexing="ij")
        pose = self.fivebar.pose(self.theta_f, self.theta_r)
        self.wheels = pose.wheels  # (grid, grid, 3, 2): front, middle, rear
        self.reachable = self.fivebar.reachable(self.theta_f, self.theta_r, limit) & np.all(
            np.isfinite(self.wheels), axis=(-1, -2)
        )

    def min_pitch(self, wheel: int, point: tuple[float, float], height: float) -> FloorPoint:
        """Least |pitch| with ``wheel`` at ``point`` and the others on their surfaces.

        Args:
            wheel: 0 front, 1 middle, 2 rear.
            point: The climbing wheel's centre ``(x, z)``, face at ``x = 0``.
            height: Step height, m.
        """
        r = WHEEL_RADIUS
        xw, zw = point
        others = [k for k in range(3) if k != wheel]
        # The farther wheel fixes the pitch (best conditioned), the nearer one is checked.
        ref, chk = sorted(others, key=lambda k: -abs(k - wheel))
        target = {k: (height + r if k < wheel else r) for k in others}
        v_ref = self.wheels[..., ref, :] - self.wheels[..., wheel, :]
        v_chk = self.wheels[..., chk, :] - self.wheels[..., wheel, :]
        rho = np.hypot(v_ref[..., 0], v_ref[..., 1])
        alpha = np.arctan2(v_ref[..., 1], v_ref[..., 0])
        ratio = (target[ref] - zw) / rho
        ok = self.reachable & (np.abs(ratio) <= 1.0)
        base = np.arcsin(np.clip(ratio, -1.0, 1.0))
        # Two branches of sin(theta + alpha) = ratio; keep the one nearer level.
        cands = np.stack([base - alpha, math.pi - base - alpha])
        cands = (cands + math.pi) % (2 * math.pi) - math.pi
        pick = np.argmin(np.abs(cands), axis=0)
        theta = np.take_along_axis(cands, pick[None], axis=0)[0]
        s, c = np.sin(theta), np.cos(theta)
        err = v_chk[..., 0] * s + v_chk[..., 1] * c - (target[chk] - zw)
        # The others must be on their own side of the face: ahead on top, behind on the ground.
        for k, v in ((ref, v_ref), (chk, v_chk)):
            xk = xw + v[..., 0] * c - v[..., 1] * s
            ok &= xk >= 0.0 if k < wheel else xk <= -r
        best = (math.inf, math.nan, math.nan)
        for axis in (0, 1):
            sl_a = [slice(None), slice(None)]
            sl_b = [slice(None), slice(None)]
            sl_a[axis], sl_b[axis] = slice(None, -1), slice(1, None)
            ea, eb = err[tuple(sl_a)], err[tuple(sl_b)]
            both = ok[tuple(sl_a)] & ok[tuple(sl_b)] & (np.sign(ea) != np.sign(eb))
            if not np.any(both):
                continue
            ta, tb = theta[tuple(sl_a)][both], theta[tuple(sl_b)][both]
            w = ea[both] / (ea[both] - eb[both])
            th = ta + w * (tb - ta)
            i = int(np.argmin(np.abs(th)))
            if abs(th[i]) < best[0]:
                tfa, tfb = self.theta_f[tuple(sl_a)][both][i], self.theta_f[tuple(sl_b)][both][i]
                tra, trb = self.theta_r[tuple(sl_a)][both][i], self.theta_r[tuple(sl_b)][both][i]
                best = (abs(float(th[i])), float(tfa + w[i] * (tfb - tfa)), float(tra + w[i] * (trb - tra)))
        return FloorPoint(
            wheel=WHEEL_NAMES[wheel],
            x=float(xw),
            z=float(zw),
            pitch_deg=math.degrees(best[0]),
            theta_front=best[1],
            theta_rear=best[2],
        )

    def profile(self, height: float, *, path_points: int = DEFAULT_PATH_POINTS) -> list[FloorPoint]:
        """The least pitch along every wheel's climb of a step ``height`` m tall."""
        if height <= 0.0:
            return []
        path = climb_path(height, path_points)
        return [self.min_pitch(w, (float(p[0]), float(p[1])), height) for w in range(3) for p in path]


@functools.lru_cache(maxsize=64)
def _floor_for_height(height: float, grid: int, path_points: int) -> float:
    solver = FloorSolver(grid=grid)
    prof = solver.profile(height, path_points=path_points)
    return max((p.pitch_deg for p in prof), default=0.0)


def floor_deg(scenario: object, *, grid: int = DEFAULT_GRID, path_points: int = DEFAULT_PATH_POINTS) -> float:
    """The quasi-static floor on peak |pitch| for a scenario's step, in degrees.

    The smallest peak chassis pitch that any reachable control-link angles
    (+/-37 deg and the five-bar's reachable set) allow over the whole climb
    while every wheel stays on its surface (see the module docstring). It
    depends on the step height and the rover's geometry only: speed, friction,
    springs and payload do not enter a quasi-static bound. Flat ground gives 0
    (a level stance is reachable). ``inf`` means that at some point of the climb
    no reachable pose keeps all six wheels on the terrain.

    Args:
        scenario: A :class:`~suspension.task.scenario.Scenario` (anything
            with a ``step_height`` attribute in metres) or a height in metres.
        grid: Link-angle grid points per axis (accuracy about a tenth of the
            spacing, 74/(grid-1) deg).
        path_points: Samples along each wheel's climbing path.

    Returns:
        The floor, deg.
    """
    height = float(scenario) if isinstance(scenario, (int, float)) else float(scenario.step_height)  # type: ignore[attr-defined]
    if not math.isfinite(height) or height < 0.0:
        raise ValueError(f"step_height={height!r} is out of range: allowed 0 m or more")
    if height == 0.0:
        return 0.0
    return _floor_for_height(round(height, 6), grid, path_points)


def brute_force_min_pitch(
    wheel: int,
    point: tuple[float, float],
    height: float,
    *,
    fivebar: FiveBar | None = None,
    grid: int = 61,
    pitch_grid: int = 801,
    tol: float = 0.004,
    limit: float = LINK_LIMIT,
) -> float:
    """Least |pitch| (deg) by plain search over link angles and pitch (for tests).

    Every (theta_f, theta_r, theta) of a grid is placed with ``wheel`` at
    ``point``; it counts when both other wheels are within ``tol`` of their
    surfaces and on their side of the face.
    """
    fb = fivebar or default_fivebar()
    r = WHEEL_RADIUS
    ang = np.linspace(-limit, limit, grid)
    tf, tr = np.meshgrid(ang, ang, indexing="ij")
    wheels = fb.pose(tf, tr).wheels
    reach = fb.reachable(tf, tr, limit)
    th = np.linspace(-math.radians(40.0), math.radians(40.0), pitch_grid)[:, None, None]
    s, c = np.sin(th), np.cos(th)
    ok = np.broadcast_to(reach, (pitch_grid, grid, grid)).copy()
    for k in range(3):
        if k == wheel:
            continue
        v = wheels[..., k, :] - wheels[..., wheel, :]
        zk = point[1] + v[..., 0] * s + v[..., 1] * c
        xk = point[0] + v[..., 0] * c - v[..., 1] * s
        target = height + r if k < wheel else r
        ok &= np.abs(zk - target) <= tol
        ok &= xk >= 0.0 if k < wheel else xk <= -r
    if not np.any(ok):
        return math.inf
    return math.degrees(float(np.min(np.abs(np.broadcast_to(th, ok.shape)[ok]))))
