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

Other mechanisms. :class:`Mechanism` changes the shipped geometry: the link
limit, the control links scaled about their chassis hinges (``B' = A + k_l (B - A)``),
the bogies scaled about their pivots (lengths ``k_b |BC|``, ``k_b |DC|``, wheels
kept at their places on the rigid bogie), and the wheel radius. The middle axle
is re-closed as the intersection of the circles ``|C - B'| = k_b |BC|`` and
``|C - D'| = k_b |DC|`` on the rest pose's side of ``B'D'``; a geometry whose
loop cannot close (the links put the bogie hinges beyond the bogies' reach, or
the rest pose is singular) or whose wheels overlap is refused with the reason.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from suspension.settings import SettingsError, check_range
from suspension.sim.kinematics import DEFAULT_MIN_KNEE, LINK_LIMIT, FiveBar, FiveBarGeometry, shipped_fivebar
from suspension.sim.posture import (  # the search lives in sim/ so the controllers can use it too
    DEFAULT_GRID as DEFAULT_GRID,
)
from suspension.sim.posture import DEFAULT_PATH_POINTS as DEFAULT_PATH_POINTS
from suspension.sim.posture import WHEEL_NAMES as WHEEL_NAMES
from suspension.sim.posture import FloorPoint as FloorPoint
from suspension.sim.posture import FloorSolver as FloorSolver
from suspension.sim.posture import climb_path as climb_path
from suspension.sim.scene import WHEEL_RADIUS
from suspension.types import Array

PAPER_FLOOR_HEIGHTS = (0.25, 0.32, 0.35)
"""Step heights the floor is shown for by default: the paper's range and a little beyond, m."""
GRID_SPACING = 2.0 * LINK_LIMIT / (DEFAULT_GRID - 1)
"""Link-angle grid spacing, rad: a wider link range gets more grid points, not coarser ones."""
LINK_LIMIT_RANGE_DEG = (5.0, 90.0)
LINK_SCALE_RANGE = (0.25, 3.0)
BOGIE_SCALE_RANGE = (0.5, 2.0)
WHEEL_RADIUS_RANGE = (0.05, 0.4)
STEP_HEIGHT_RANGE = (0.0, 0.8)


def _rot(v: Array, angle: float) -> Array:
    """Rotate x-z vector ``v`` by ``angle`` counter-clockwise in the (x, z) plane."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


@dataclass(frozen=True)
class Mechanism:
    """The five-bar's limits and proportions the floor is computed for (defaults: the shipped rover)."""

    link_limit_deg: float = 37.0
    """Control-link range, +/- deg from the rest pose."""
    link_scale: float = 1.0
    """Control-link length (chassis hinge to bogie hinge) as a multiple of the shipped 0.15 m."""
    bogie_scale: float = 1.0
    """Bogie lengths (pivot to middle axle and to the outer wheel) as a multiple of the shipped ones."""
    wheel_radius: float = WHEEL_RADIUS
    """Wheel radius, m."""

    def __post_init__(self) -> None:
        check_range("link_limit", self.link_limit_deg, *LINK_LIMIT_RANGE_DEG, unit="deg")
        check_range("link_scale", self.link_scale, *LINK_SCALE_RANGE)
        check_range("bogie_scale", self.bogie_scale, *BOGIE_SCALE_RANGE)
        check_range("wheel_radius", self.wheel_radius, *WHEEL_RADIUS_RANGE, unit="m")

    @property
    def limit(self) -> float:
        """The link limit, rad."""
        return math.radians(self.link_limit_deg)

    @property
    def shipped(self) -> bool:
        """Whether this is the shipped rover's geometry and link range."""
        return self == Mechanism()

    def geometry(self) -> FiveBarGeometry:
        """One side's rest-pose geometry with the links and bogies scaled (see the module docstring).

        Raises:
            SettingsError: the loop cannot close or the wheels overlap.
        """
        return scaled_geometry(default_fivebar().geometry, self.link_scale, self.bogie_scale, self.wheel_radius)

    def fivebar(self) -> FiveBar:
        """The five-bar of :meth:`geometry` (the shipped one when nothing is scaled)."""
        if self.link_scale == 1.0 and self.bogie_scale == 1.0:
            return default_fivebar()
        return FiveBar(self.geometry())

    def grid_points(self) -> int:
        """Link-angle grid points per axis at :data:`GRID_SPACING` (the shipped 181 at +/-37 deg)."""
        return max(DEFAULT_GRID, math.ceil(2.0 * self.limit / GRID_SPACING - 1e-9) + 1)


def scaled_geometry(base: FiveBarGeometry, link_scale: float, bogie_scale: float, radius: float) -> FiveBarGeometry:
    """``base`` with its control links and bogies scaled, the middle axle re-closed.

    Args:
        base: The shipped rest pose.
        link_scale: Control-link length factor.
        bogie_scale: Bogie length factor.
        radius: Wheel radius, m (for the overlap and ground checks).

    Raises:
        SettingsError: the geometry is not a working five-bar (the message says why).
    """
    A, B, C, D, E = (np.array(p) for p in (base.A, base.B, base.C, base.D, base.E))
    F, R = np.array(base.F), np.array(base.R)
    B2, D2 = A + link_scale * (B - A), E + link_scale * (D - E)
    lf, lr = bogie_scale * float(np.linalg.norm(C - B)), bogie_scale * float(np.linalg.norm(C - D))
    bd = D2 - B2
    d = float(np.linalg.norm(bd))
    what = f"link_scale={link_scale:g}, bogie_scale={bogie_scale:g}"
    if not abs(lf - lr) < d < lf + lr:
        raise SettingsError(
            f"{what}: the five-bar cannot close: the links put the bogie hinges {d:.3f} m apart, beyond the "
            f"bogies' reach ({lf:.3f} m and {lr:.3f} m meet only between {abs(lf - lr):.3f} and {lf + lr:.3f} m)"
        )
    a = (lf**2 - lr**2 + d**2) / (2 * d)
    knee = math.sqrt(max(lf**2 - a**2, 0.0))
    if knee < DEFAULT_MIN_KNEE:
        raise SettingsError(
            f"{what}: the five-bar's rest pose is singular: the middle axle is {knee:.3f} m from the line "
            f"between the bogie hinges, less than the {DEFAULT_MIN_KNEE:g} m the reachable set needs"
        )
    u = bd / d
    perp = np.array([-u[1], u[0]])
    branch = math.copysign(1.0, float(np.dot(C - B, np.array([-(D - B)[1], (D - B)[0]]))))
    C2 = B2 + a * u + branch * knee * perp
    ang = lambda v: math.atan2(v[1], v[0])  # noqa: E731
    F2 = B2 + bogie_scale * _rot(F - B, ang(C2 - B2) - ang(C - B))
    R2 = D2 + bogie_scale * _rot(R - D, ang(C2 - D2) - ang(C - D))
    for (n1, p1), (n2, p2) in (((0, F2), (1, C2)), ((1, C2), (2, R2))):
        gap = float(np.linalg.norm(p1 - p2))
        if gap < 2.0 * radius:
            raise SettingsError(
                f"{what}, wheel_radius={radius:g}: the {WHEEL_NAMES[n1]} and {WHEEL_NAMES[n2]} wheels overlap: "
                f"their centres are {gap:.3f} m apart, less than a diameter ({2 * radius:.3f} m)"
            )
    t = lambda p: (float(p[0]), float(p[1]))  # noqa: E731
    return FiveBarGeometry(A=base.A, B=t(B2), C=t(C2), D=t(D2), E=base.E, F=t(F2), R=t(R2))


def default_fivebar() -> FiveBar:
    """The left side's five-bar of the shipped rover model (the right side mirrors it)."""
    return shipped_fivebar()


@functools.lru_cache(maxsize=8)
def _solver(mechanism: Mechanism, grid: int) -> FloorSolver:
    return FloorSolver(mechanism.fivebar(), grid=grid, limit=mechanism.limit, radius=mechanism.wheel_radius)


def floor_profile(
    height: float, mechanism: Mechanism | None = None, *, path_points: int = DEFAULT_PATH_POINTS
) -> list[FloorPoint]:
    """The least pitch along every wheel's climb, for a step height and a mechanism.

    Args:
        height: Step height, m.
        mechanism: The geometry and link range (default: the shipped rover).
        path_points: Samples along each wheel's climbing path.

    Raises:
        SettingsError: the height is out of range or the mechanism is not a working five-bar.
    """
    mech = mechanism or Mechanism()
    check_range("step_height", height, *STEP_HEIGHT_RANGE, unit="m")
    solver = _solver(mech, mech.grid_points())
    return solver.profile(height, path_points=path_points)


def mechanism_floor(height: float, mechanism: Mechanism | None = None) -> FloorPoint | None:
    """The binding point of :func:`floor_profile` (its largest least pitch; ``None`` on flat ground)."""
    prof = floor_profile(height, mechanism)
    return max(prof, key=lambda p: p.pitch_deg) if prof else None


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


def least_link_limit(
    target_deg: float,
    height: float,
    mechanism: Mechanism | None = None,
    *,
    tol_deg: float = 0.25,
    bounds: tuple[float, float] = LINK_LIMIT_RANGE_DEG,
) -> float | None:
    """The smallest link limit (deg) at which the floor is at most ``target_deg``, or ``None``.

    The floor falls weakly as the link range grows (a wider range only adds
    poses), so a bisection over the limit finds the threshold; ``None`` when
    even the widest range (:data:`LINK_LIMIT_RANGE_DEG`) leaves the floor above
    the target.

    Args:
        target_deg: The peak pitch to reach, deg.
        height: Step height, m.
        mechanism: Geometry (its link limit is the search's lower end if the target is met there).
        tol_deg: Bisection tolerance on the limit, deg.
        bounds: The link limits searched, deg (``None`` if the floor at the upper one is above the target).
    """
    check_range("target", target_deg, 0.0, 90.0, unit="deg")
    mech = mechanism or Mechanism()

    def at(limit: float) -> float:
        fp = mechanism_floor(height, dataclasses.replace(mech, link_limit_deg=limit))
        return fp.pitch_deg if fp else 0.0

    lo, hi = bounds
    if at(hi) > target_deg:
        return None
    if at(lo) <= target_deg:
        return lo
    while hi - lo > tol_deg:
        mid = 0.5 * (lo + hi)
        if at(mid) <= target_deg:
            hi = mid
        else:
            lo = mid
    return hi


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
    radius: float = WHEEL_RADIUS,
) -> float:
    """Least |pitch| (deg) by plain search over link angles and pitch (for tests).

    Every (theta_f, theta_r, theta) of a grid is placed with ``wheel`` at
    ``point``; it counts when both other wheels are within ``tol`` of their
    surfaces and on their side of the face.
    """
    fb = fivebar or default_fivebar()
    r = radius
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
