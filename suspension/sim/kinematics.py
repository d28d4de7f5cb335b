"""Planar kinematics of one side's five-bar, and its reachable set.

Each side is the closed chain chassis-A-B-C-D-E (points in the chassis x-z
plane, x forward, z up). The two control-link angles ``theta_f`` (hinge A) and
``theta_r`` (hinge E) fix the chain: with the links' lower hinges

    B = A + R(theta_f) (B0 - A),    D = E + R(theta_r) (D0 - E),

the middle axle C is the intersection of the circles |C - B| = L_f and
|C - D| = L_r on the same side of BD as in the rest pose, and the outer wheels
follow the bogies' rotations. ``R(theta)`` is a rotation about +y (a positive
angle swings a link's lower end backwards, as in the MJCF).

A pair of angles is *reachable* when the circles meet with the bogies bent by
at least ``min_knee`` (C at least that far from the line BD): near full
extension the chain is singular and the joint limits would fight the loop
constraint. Commands are clipped into this set by shrinking them towards the
rest pose (0, 0), which is always reachable.

Everything is vectorised over numpy arrays of angles, so grids of poses cost
one call.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from suspension.types import Array

LINK_LIMIT = math.radians(37.0)
"""Control-link range about the rest pose, rad (the paper's +/-37 deg; the one definition)."""
DEFAULT_MIN_KNEE = 0.06
"""Smallest distance (m) of the middle axle from the line BD that counts as reachable."""


def rot_y(theta: ArrayLike, v: ArrayLike) -> Array:
    """Rotate x-z vectors ``v`` (last axis: x, z) about +y by ``theta``."""
    th = np.asarray(theta, dtype=float)
    v = np.asarray(v, dtype=float)
    c, s = np.cos(th), np.sin(th)
    x, z = v[..., 0], v[..., 1]
    return np.stack([c * x + s * z, -s * x + c * z], axis=-1)


def _knee_of(d: Array, len_front: float, len_rear: float) -> Array:
    """Distance of the middle axle from the line BD for |BD| = ``d`` (NaN where the circles miss)."""
    a = (len_front**2 - len_rear**2 + d**2) / (2 * d)
    with np.errstate(invalid="ignore"):
        return np.asarray(np.sqrt(len_front**2 - a**2))


@functools.lru_cache(maxsize=32)
def _reachable_bd(len_front: float, len_rear: float, min_knee: float) -> tuple[float, float]:
    """The interval of |BD| whose knee is at least ``min_knee`` (cached: every sim build asks again)."""
    d = np.linspace(abs(len_front - len_rear), len_front + len_rear, 200001)[1:-1]
    ok = np.flatnonzero(_knee_of(d, len_front, len_rear) >= min_knee)
    return float(d[ok[0]]), float(d[ok[-1]])


@dataclass(frozen=True)
class FiveBarGeometry:
    """Rest-pose points of one side in the chassis x-z plane (m)."""

    A: tuple[float, float]
    """Front control-link hinge on the chassis."""
    B: tuple[float, float]
    """Front control link's lower hinge (front bogie pivot)."""
    C: tuple[float, float]
    """Middle-wheel axle, where the bogies meet."""
    D: tuple[float, float]
    """Rear control link's lower hinge (rear bogie pivot)."""
    E: tuple[float, float]
    """Rear control-link hinge on the chassis."""
    F: tuple[float, float]
    """Front wheel centre."""
    R: tuple[float, float]
    """Rear wheel centre."""

    @classmethod
    def from_model(cls, model: mujoco.MjModel, side: str = "left") -> FiveBarGeometry:
        """Read the rest pose of one side from a compiled rover model.

        Args:
            model: A model containing the rover (``home`` keyframe with zero joints).
            side: ``"left"`` or ``"right"``.
        """
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
        mujoco.mj_kinematics(model, data)
        return cls.from_data(data, side)

    @classmethod
    def from_data(cls, data: mujoco.MjData, side: str = "left") -> FiveBarGeometry:
        """Read one side from a rover's data posed at the ``home`` keyframe, kinematics computed.

        Args:
            data: The rover's data after ``mj_resetDataKeyframe`` (home) and ``mj_kinematics``.
            side: ``"left"`` or ``"right"``.
        """
        origin = data.body("chassis").xpos.copy()
        rot = data.body("chassis").xmat.reshape(3, 3).copy()

        def local(p: Array) -> tuple[float, float]:
            q = rot.T @ (p - origin)
            return (float(q[0]), float(q[2]))

        return cls(
            A=local(data.body(f"front_link_{side}").xpos),
            B=local(data.body(f"front_bogie_{side}").xpos),
            C=local(data.site(f"closure_front_{side}").xpos),
            D=local(data.body(f"rear_bogie_{side}").xpos),
            E=local(data.body(f"rear_link_{side}").xpos),
            F=local(data.body(f"wheel_front_{side}").xpos),
            R=local(data.body(f"wheel_rear_{side}").xpos),
        )


@dataclass(frozen=True)
class Pose:
    """Points of one side for given link angles (arrays broadcast like the angles)."""

    B: Array
    C: Array
    D: Array
    F: Array
    R: Array
    front_bogie: Array
    """Absolute rotation of the front bogie about +y from rest, rad."""
    rear_bogie: Array
    """Absolute rotation of the rear bogie about +y from rest, rad."""
    knee: Array
    """Distance of C from the line BD, m (NaN where the circles do not meet)."""

    @property
    def wheels(self) -> Array:
        """Wheel centres front, middle, rear: shape (..., 3, 2)."""
        return np.stack([self.F, self.C, self.R], axis=-2)


class FiveBar:
    """Forward kinematics and reachable set of one side's five-bar."""

    def __init__(self, geometry: FiveBarGeometry, *, min_knee: float = DEFAULT_MIN_KNEE) -> None:
        g = geometry
        self.geometry = g
        self.min_knee = min_knee
        self._A, self._B0, self._C0 = np.array(g.A), np.array(g.B), np.array(g.C)
        self._D0, self._E, self._F0, self._R0 = np.array(g.D), np.array(g.E), np.array(g.F), np.array(g.R)
        self.len_front = float(np.linalg.norm(self._C0 - self._B0))
        self.len_rear = float(np.linalg.norm(self._C0 - self._D0))
        bd = self._D0 - self._B0
        perp = np.array([-bd[1], bd[0]])
        # Which side of BD the middle axle sits on at rest (the assembly mode kept).
        self._branch = float(np.sign(np.dot(self._C0 - self._B0, perp)))
        self._ang_bc0 = float(np.arctan2(*(self._C0 - self._B0)[::-1]))
        self._ang_dc0 = float(np.arctan2(*(self._C0 - self._D0)[::-1]))
        # The knee height depends on |BD| alone, so the reachable set is an
        # interval of |BD|: found once per geometry, then each check is a few flops.
        self.bd_min, self.bd_max = _reachable_bd(self.len_front, self.len_rear, min_knee)
        self._ba = (self._B0 - self._A).tolist()
        self._de = (self._D0 - self._E).tolist()
        # The scalars _bd reads, unpacked once (it runs up to 30 times per control step while clipping).
        self._bd_consts = (*g.A, *self._ba, *g.E, *self._de)

    def _bd(self, tf: float, tr: float) -> float:
        """|BD| for scalar angles, with math rather than numpy (it runs every control step)."""
        ax, az, ba0, ba1, ex, ez, de0, de1 = self._bd_consts
        c, s = math.cos(tf), math.sin(tf)
        bx, bz = ax + c * ba0 + s * ba1, az - s * ba0 + c * ba1
        c, s = math.cos(tr), math.sin(tr)
        dx, dz = ex + c * de0 + s * de1, ez - s * de0 + c * de1
        return math.hypot(dx - bx, dz - bz)

    def _reachable_scalar(self, tf: float, tr: float, limit: float) -> bool:
        if abs(tf) > limit + 1e-12 or abs(tr) > limit + 1e-12:
            return False
        return self.bd_min <= self._bd(tf, tr) <= self.bd_max

    def pose(self, theta_f: ArrayLike, theta_r: ArrayLike) -> Pose:
        """Forward kinematics for front and rear link angles (rad)."""
        tf, tr = np.broadcast_arrays(np.asarray(theta_f, float), np.asarray(theta_r, float))
        B = self._A + rot_y(tf, self._B0 - self._A)
        D = self._E + rot_y(tr, self._D0 - self._E)
        bd = D - B
        d = np.linalg.norm(bd, axis=-1)
        a = (self.len_front**2 - self.len_rear**2 + d**2) / (2 * d)
        h2 = self.len_front**2 - a**2
        with np.errstate(invalid="ignore"):
            h = np.sqrt(h2)
        u = bd / d[..., None]
        perp = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        C = B + a[..., None] * u + (self._branch * h)[..., None] * perp
        ang_bc = np.arctan2(C[..., 1] - B[..., 1], C[..., 0] - B[..., 0])
        ang_dc = np.arctan2(C[..., 1] - D[..., 1], C[..., 0] - D[..., 0])
        # A rotation about +y by phi lowers a vector's x-z angle by phi.
        phi_f = self._ang_bc0 - ang_bc
        phi_r = self._ang_dc0 - ang_dc
        F = B + rot_y(phi_f, self._F0 - self._B0)
        R = D + rot_y(phi_r, self._R0 - self._D0)
        return Pose(B=B, C=C, D=D, F=F, R=R, front_bogie=phi_f, rear_bogie=phi_r, knee=h)

    def reachable(self, theta_f: ArrayLike, theta_r: ArrayLike, limit: float = LINK_LIMIT) -> NDArray[np.bool_]:
        """Whether link angles are inside the joint limits and the chain's reachable set."""
        tf, tr = np.broadcast_arrays(np.asarray(theta_f, float), np.asarray(theta_r, float))
        pose = self.pose(tf, tr)
        bd = np.linalg.norm(pose.D - pose.B, axis=-1)
        inside = (np.abs(tf) <= limit + 1e-12) & (np.abs(tr) <= limit + 1e-12)
        return np.asarray(inside & (bd >= self.bd_min) & (bd <= self.bd_max))

    def clip(self, theta_f: float, theta_r: float, limit: float = LINK_LIMIT) -> tuple[float, float]:
        """Clip a command into the reachable set.

        The command is first clipped to the joint limits, then, if still
        unreachable, shrunk towards the rest pose along the line joining them
        (bisection to 1e-4 of the way).
        """
        # min/max rather than np.clip: this runs twice per control step and np.clip on scalars is slow.
        tf = min(max(float(theta_f), -limit), limit)
        tr = min(max(float(theta_r), -limit), limit)
        if self._reachable_scalar(tf, tr, limit):
            return tf, tr
        lo, hi = 0.0, 1.0
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            if self._reachable_scalar(mid * tf, mid * tr, limit):
                lo = mid
            else:
                hi = mid
        return lo * tf, lo * tr


@functools.cache
def shipped_fivebar() -> FiveBar:
    """One side's five-bar of the shipped rover (``assets/rover.xml``, left side; the right mirrors it).

    Parsed once per process and shared by everyone who needs the geometry (the
    controllers' models, the floor), so there is one reading of the MJCF.
    """
    from suspension.sim.scene import asset_path  # the scene module does not import this one

    model = mujoco.MjModel.from_xml_path(str(asset_path("rover.xml")))
    return FiveBar(FiveBarGeometry.from_model(model, "left"))


@functools.cache
def shipped_track_half() -> float:
    """Lateral offset of the shipped rover's wheel centres from the chassis centre line, m."""
    from suspension.sim.scene import asset_path

    model = mujoco.MjModel.from_xml_path(str(asset_path("rover.xml")))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return float(data.body("wheel_front_left").xpos[1] - data.body("chassis").xpos[1])


def casadi_pose(fivebar: FiveBar, theta_f: Any, theta_r: Any) -> tuple[Any, Any]:
    """:meth:`FiveBar.pose` in CasADi symbols: the wheel centres ``(3, 2)`` (front, middle, rear; x, z) and |BD|.

    The same closed-form chain as the numpy version (rotate the links, intersect
    the bogie circles on the rest pose's side of BD, rotate the bogies), written
    with CasADi's operators so that its Jacobians come from automatic
    differentiation (``tests/test_kinematics.py`` checks both against the numpy
    kinematics and finite differences).

    Args:
        fivebar: One side's five-bar.
        theta_f: Front link angle (CasADi SX/MX scalar), rad.
        theta_r: Rear link angle, rad.
    """
    import casadi as ca

    def rot(th: Any, v: Any) -> Any:
        c, s = ca.cos(th), ca.sin(th)
        return ca.vertcat(c * v[0] + s * v[1], -s * v[0] + c * v[1])

    A, E = ca.DM(fivebar._A.tolist()), ca.DM(fivebar._E.tolist())
    B = A + rot(theta_f, ca.DM((fivebar._B0 - fivebar._A).tolist()))
    D = E + rot(theta_r, ca.DM((fivebar._D0 - fivebar._E).tolist()))
    bd = D - B
    d = ca.sqrt(ca.sumsqr(bd))
    lf, lr = fivebar.len_front, fivebar.len_rear
    a = (lf**2 - lr**2 + d**2) / (2 * d)
    h = ca.sqrt(lf**2 - a**2)
    u = bd / d
    perp = ca.vertcat(-u[1], u[0])
    C = B + a * u + fivebar._branch * h * perp
    phi_f = fivebar._ang_bc0 - ca.atan2(C[1] - B[1], C[0] - B[0])
    phi_r = fivebar._ang_dc0 - ca.atan2(C[1] - D[1], C[0] - D[0])
    F = B + rot(phi_f, ca.DM((fivebar._F0 - fivebar._B0).tolist()))
    R = D + rot(phi_r, ca.DM((fivebar._R0 - fivebar._D0).tolist()))
    return ca.horzcat(F, C, R).T, d
