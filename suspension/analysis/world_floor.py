"""The quasi-static floor on peak chassis pitch and roll over any terrain, from its map alone.

:mod:`suspension.analysis.floor` solves one square step across the path. Here
the terrain is only its map ``ground_height(x, y)``
(:class:`~suspension.sim.terrain.Terrain`), so the same bound holds for every
terrain family, present or future (:mod:`~suspension.analysis.floor_check` holds an
episode's trace to it).

Profiles. Each side's wheels run on the profile ``z_s(x) = ground_height(x, y_s)``
with ``y_s = +t`` for the left wheels and ``-t`` for the right ones (``t`` the
track half-width, :func:`~suspension.sim.kinematics.shipped_track_half`),
sampled every :data:`PROFILE_DX`. A wheel of radius ``r`` is *on its surface*
when its centre lies on the envelope

    E_s(x) = max over |x' - x| <= r of  z_s(x') + sqrt(r^2 - (x' - x)^2),

the boundary of the terrain dilated by the wheel. Where ``z_s`` jumps (a vertical
face) ``E_s`` jumps too, by the face height minus ``r``: the wheel pressed against
the face may be anywhere on that vertical segment, so the centre curve ``C_s`` is
the graph of ``E_s`` joined across each jump by its vertical segment. It is kept
as a polyline with vertices at most :data:`PROFILE_DX` apart along its length
(the jumps subdivided), and the signed height ``z - E_s(x)`` of a point, which
changes sign exactly where a path crosses ``C_s``, vertical segments included.

Poses. One side is the planar five-bar (:class:`~suspension.sim.kinematics.FiveBar`)
with wheel centres ``p_k(theta_f, theta_r)`` in the chassis frame (front,
middle, rear), over the reachable link angles (+/-37 deg and the reachable set).
With the chassis origin at ``(X, Z_s)`` and pitch ``theta`` (nose up positive)
wheel ``k`` sits at

    x_k = X + p_kx cos(theta) - p_kz sin(theta),   z_k = Z_s + p_kx sin(theta) + p_kz cos(theta).

Both sides share ``X`` and ``theta``; each has its own link angles and its own
height ``Z_s`` (the chassis rolls by ``phi``, ``sin(phi) = (Z_left - Z_right) / (2 t)``:
the two hinge lines' heights over the track; each side's plane is kept vertical,
a ``1 - cos(phi)`` approximation, 1.4 % of a height at 10 deg of roll).

Pitch floor. As for the step, a traversal moves each wheel ``w`` of each side
continuously along ``C_s`` from its start to past the finish line, so for every
point ``P`` of that stretch it passes a pose with ``w`` at ``P`` and its side's two
other wheels on ``C_s``. Hence

    m_{s,w}(P) = min |theta|  over reachable (theta_f, theta_r), theta:  p_w -> P,
                 the other two wheels of side s on C_s,

and the pitch floor ``max_{s,w,P} m_{s,w}(P)`` bounds the peak |pitch| of every
quasi-static traversal that keeps its wheels on the terrain. On the grid of link
angles the farther other wheel (``ref``) fixes the pitch: it lies on ``C_s`` at its
chassis distance ``rho = |p_ref - p_w|`` from ``P``, found on the monotone runs of
the distance ``|C_s - P|`` (a ditch's far wall gives a second run: each is a
branch), so ``theta = angle(Q - P) - angle(p_ref - p_w)``. The remaining wheel's
signed height changes sign across the feasible curve, which is interpolated
between neighbouring reachable grid poses (marching squares, as
:class:`~suspension.sim.posture.FloorSolver` does on the step). The other side's
share of ``theta`` is relaxed here (dropping a constraint keeps a lower bound);
it enters the roll floor and the per-position profile.

Roll floor and profile. Every crossing found above is a grounded pose of side
``s`` at a chassis position ``X`` with a pitch ``theta`` and a height ``Z_s``. Binned
over ``X`` (:data:`X_BIN`; each bin read together with its two neighbours, so that
a bin between sampled ones is not taken for a gap), they give each side's least
``|theta|`` and its range of heights ``[Zlo_s(X), Zhi_s(X)]`` over its grounded
poses, and, where both sides have one,

    pitch(X) = max_s  min |theta_s|,
    roll(X)  = asin(gap / (2 t)),   gap = max(0, Zlo_L - Zhi_R, Zlo_R - Zhi_L):

the least |pitch| and |roll| of a chassis at ``X`` with both sides grounded. The
pitch is not required to be the same on both sides here (each side's heights are
over all of its pitches): that relaxation keeps both lower bounds and, unlike a
binning over ``(X, theta)`` too, does not hang on how densely the crossings fill
each bin. The roll floor is ``max_X roll(X)`` over the course (from the start
until the rear wheel passes the finish line); points up to :data:`CLOUD_EXTRA`
beyond each wheel's stretch are solved too so that the bins at the course's ends
are filled from both sides.

No grounded pose. Where some point ``P`` of a wheel's stretch has no reachable
pose with every wheel on its surface (a ditch too wide to bridge, a step too
tall for the links), every quasi-static traversal must lift a wheel there, and
the grounded bound says nothing about it: such points are left out of the max
(counted in :attr:`WorldFloor.ungrounded_points`) rather than making the floor
``inf``, so the floor stays the bound over the points where it is one. A
traversal that lifts a wheel where grounded poses exist (a stiff passive side
on an asymmetric step does) is not bound by the floor either: the floor is the
least peak pitch of traversals with every wheel down, like the step's.

Accuracy. Every pinned point is solved on a coarse link grid (:data:`COARSE_GRID`)
and those within :data:`REFINE_MARGIN_DEG` of the largest again on the step
floor's grid (:data:`WORLD_GRID`, 0.41 deg spacing), there only around the coarse
grid's grounded poses within :data:`WINDOW_MARGIN_DEG` of the point's least pitch
(:data:`WINDOW_CELLS` coarse cells about each: the fine grid's least lies on the same
curve of grounded poses, next to the coarse grid's; on the 40 terrain-protocol
worlds, the paper's and four field worlds, and one world of each other kind, every
point's least pitch came out the same to the last bit as over the whole fine grid,
and a test keeps them within 1e-9 deg on three, as another CPU may round a vector
trigonometry path otherwise); pinned points are
:data:`PATH_DS` apart along the curve (a 32 cm face gets 9, its corner arc 12).
On the square step the result agrees with :func:`~suspension.analysis.floor.floor_deg`
to 1e-4 deg (14.6139 at 32 cm, 10.9197 at 25 cm). Raising the coarse grid to 181
moves the pitch floors of a drop, a step sequence and 3 cm rough ground by under
0.001 deg; halving ``PATH_DS`` moves the first two by under 0.001 deg and rough
ground's by 0.023 deg (its floor binds on a bump between two pinned points: fewer
points can only lower a max, so the sampling errs low, on the bound's side), and
the roll floor of a 20 cm one-sided step by 0.003 deg. Level ground gives 0.004
deg (the coarse grid's interpolation; the exact value is 0): points whose coarse least is
under :data:`LEVEL_DEG` are level to the grids' accuracy and not refined, so a floor under
0.01 deg (level ground, an ISO class A road) reads as the coarse grid gives it, at most
0.005 deg above the fine grid's there.

The pitch is shared by the sides only through the chassis position here. A roll
floor with the pitch shared too (each side's grounded ``(theta, Z)`` points per
position replaced by their convex hull, the roll read at the pitches both hulls
span) was tried and dropped: it hangs on how densely the crossings sample the
hulls' pitch ends, and on 3 cm rough ground it gave 7.5 deg where no controller
rolled more than 2.2 deg.

Cost. Pinned points whose curve around them is the same up to a translation
(flat ground, a constant slope) give the same answer, so they are solved once
(keyed by the curve's samples relative to the point, across sides too); a world
costs 0.2-2 CPU s, the most on an ISO road, where every point differs and all lie
within the refinement's margin of a floor near 0 (``benchmarks/world_floor.py``),
and :func:`world_floor` is cached per terrain value in-process.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from numpy.typing import NDArray

from suspension.sim.kinematics import LINK_LIMIT, FiveBar, shipped_fivebar, shipped_track_half
from suspension.sim.posture import WHEEL_NAMES
from suspension.sim.scene import WHEEL_RADIUS, front_axle_x
from suspension.sim.terrain import SIDES, Terrain
from suspension.types import Array

PROFILE_DX = 0.001
"""Profile sampling step and the centre curve's largest vertex spacing, m (a face's x is known to this)."""
PATH_DS = 0.02
"""Arc length between the pinned points of a wheel's stretch of the centre curve, m."""
WORLD_GRID = 181
"""Link-angle grid points per axis of the refinement (the step floor's 0.41 deg spacing)."""
COARSE_GRID = 61
"""Link-angle grid points per axis of the first pass (1.2 deg spacing; its least pitches are within
0.4 deg of the fine grid's on the step, drop and rough ground measured)."""
REFINE_MARGIN_DEG = 1.0
LEVEL_DEG = 0.01
"""Pinned points whose coarse least pitch is below this are level to the grids' accuracy (level ground gives
0.003 deg on the fine grid where the exact value is 0) and are not refined, deg."""
"""Pinned points whose coarse least pitch is within this of the largest are solved again on the fine grid, deg."""
WINDOW_MARGIN_DEG = 0.1
"""The fine pass searches the link angles around every coarse grounded pose whose |pitch| is within this of the
point's coarse least, deg (each of the coarse grid's crossings, not only its least: two branches may compete)."""
WINDOW_CELLS = 1
"""Half-width of that window around each such coarse pose, in coarse grid cells (the fine grid's least lies within
one cell of the coarse grid's edge that holds it: one more is margin)."""
PITCH_LIMIT = math.radians(60.0)
"""Largest |pitch| a pose may have, rad (the flip limit: beyond it the episode has ended)."""
X_BIN = 0.01
"""Chassis-position bin of the roll floor and the per-position profile, m."""
MARGIN = 0.05
"""How far past the finish line the wheels' stretches run, m."""
CLOUD_EXTRA = 0.3
"""How far beyond each wheel's stretch pinned points are solved for the per-position clouds only, m: the
bins at the course's ends then see every pose that reaches them, not only those of points inside."""
RHO_TABLE = 1024
"""Entries of the table of the reference wheel's place against its distance (0.3 mm apart over its range)."""


@dataclass(frozen=True)
class WorldFloorPoint:
    """The least pitch with one wheel pinned at one point of its side's centre curve."""

    side: str
    """left or right."""
    wheel: str
    """front, middle or rear."""
    x: float
    """The pinned wheel centre's world x, m."""
    z: float
    """Its height, m."""
    pitch_deg: float
    """Least |pitch| with the side's other wheels on the curve, deg (inf: no grounded pose)."""
    chassis_x: float
    """Chassis origin's world x in that least-pitch pose, m (NaN without one)."""


@dataclass(frozen=True, eq=False)
class WorldFloor:
    """A terrain's quasi-static floors and their profiles (see the module docstring)."""

    pitch_deg: float
    """The pitch floor: the largest least |pitch| over every wheel's pinned points, deg."""
    roll_deg: float
    """The roll floor: the largest least |roll| over the chassis positions, deg."""
    points: tuple[WorldFloorPoint, ...]
    """Every pinned point's least pitch, per side and wheel in path order."""
    chassis_x: Array = field(repr=False)
    """Centres of the chassis-position bins with a grounded pose on both sides at a common pitch, m."""
    pitch_at_x: Array = field(repr=False)
    """Least |pitch| at each of those positions with both sides grounded, deg (to the pitch bin)."""
    roll_at_x: Array = field(repr=False)
    """Least |roll| at each of those positions, deg."""
    ungrounded_points: int = 0
    """Pinned points without any grounded pose (left out of the pitch floor)."""
    solved_points: int = 0
    """Pinned points actually solved (the others repeat a solved one's curve up to a translation)."""

    @property
    def binding(self) -> WorldFloorPoint | None:
        """The pinned point that sets the pitch floor (``None`` when every point is level or ungrounded)."""
        finite = [p for p in self.points if math.isfinite(p.pitch_deg)]
        return max(finite, key=lambda p: p.pitch_deg) if finite else None

    def lines(self) -> list[str]:
        """The floors and the binding point, as short lines for a print."""
        b = self.binding
        where = f" ({b.side} {b.wheel} wheel at x {b.x:.3f} m, z {b.z:.3f} m)" if b and b.pitch_deg > 0 else ""
        out = [f"pitch floor {self.pitch_deg:.2f} deg{where}", f"roll floor {self.roll_deg:.2f} deg"]
        if self.ungrounded_points:
            out.append(f"{self.ungrounded_points} pinned points without a grounded pose (a wheel must lift)")
        return out


@dataclass(frozen=True, eq=False)
class Curve:
    """A side's wheel-centre curve: its vertices, and the envelope on its uniform samples for fast look-ups."""

    cx: Array
    """Vertex x, m (strictly ascending)."""
    cz: Array
    """Vertex height, m."""
    x0: float
    """First uniform sample's x, m."""
    step: float
    """Uniform sample spacing, m."""
    env: Array
    """The envelope at the uniform samples, m (the vertices lie on its linear interpolation)."""
    denv: Array = field(init=False, repr=False)
    """``env``'s steps between neighbouring samples, m (kept: :meth:`height` reads them many times)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "denv", np.diff(self.env))

    def height(self, x: Array) -> Array:
        """``E(x)``, linear between the uniform samples (the same as between the vertices), held at the ends."""
        k = np.clip((x - self.x0) / self.step, 0.0, len(self.env) - 1.0)
        i = np.minimum(k.astype(np.intp), len(self.env) - 2)
        f = k - i
        return np.asarray(self.env[i] + f * self.denv[i])


def centre_curve(x: Array, z: Array, radius: float, dx: float = PROFILE_DX) -> Curve:
    """The wheel-centre curve over a profile sampled uniformly: the envelope with its jumps subdivided.

    Args:
        x: Uniform sample positions, m (ascending).
        z: Ground heights there, m.
        radius: Wheel radius, m.
        dx: Largest spacing of the returned vertices along the curve, m.

    Returns:
        The curve over the samples at least ``radius`` from the ends: vertices with ``cx`` strictly
        ascending (a vertical segment becomes a steep one within one sample step).
    """
    step = float(x[1] - x[0])
    m = round(radius / step)
    n = len(x)
    env = np.full(n - 2 * m, -np.inf)
    for k in range(-m, m + 1):
        lift = math.sqrt(max(radius * radius - (k * step) ** 2, 0.0))
        np.maximum(env, z[m + k : n - m + k] + lift, out=env)
    xs = x[m : n - m]
    # Subdivide every segment longer than dx so the curve's vertices are dense along it (the faces).
    seg = np.hypot(np.diff(xs), np.diff(env))
    pieces = np.maximum(1, np.ceil(seg / dx - 1e-6).astype(np.intp))  # not 2 for a sample step's rounding
    if np.all(pieces == 1):
        return Curve(xs, env, float(xs[0]), step, env)
    idx = np.repeat(np.arange(len(seg)), pieces)
    frac = _fractions(pieces)
    cx = np.append(xs[idx] + frac * np.diff(xs)[idx], xs[-1])
    cz = np.append(env[idx] + frac * np.diff(env)[idx], env[-1])
    return Curve(cx, cz, float(xs[0]), step, env)


def _fractions(pieces: NDArray[np.intp]) -> Array:
    """For segments cut into ``pieces[i]`` parts, the start fraction of every part, in order."""
    starts = np.repeat(np.cumsum(pieces) - pieces, pieces)
    return np.asarray((np.arange(int(pieces.sum())) - starts) / np.repeat(pieces, pieces), dtype=np.float64)


class _Side:
    """The reachable grid poses of one side's five-bar, flattened, and the per-wheel arrays the search reuses.

    ``pairs`` are the neighbouring reachable poses along either link-angle axis (the marching squares' edges).
    """

    def __init__(self, fivebar: FiveBar, grid: int, limit: float) -> None:
        ang = np.linspace(-limit, limit, grid)
        tf, tr = np.meshgrid(ang, ang, indexing="ij")
        wheels = fivebar.pose(tf, tr).wheels
        ok = fivebar.reachable(tf, tr, limit) & np.all(np.isfinite(wheels), axis=(-1, -2))
        flat = np.full(ok.shape, -1)
        flat[ok] = np.arange(int(ok.sum()))
        self.grid = grid
        self.ij = np.argwhere(ok)  # (n, 2): each pose's (front, rear) grid index, in the poses' order
        self.wheels = wheels[ok]  # (n, 3, 2)
        pa, pb = [], []
        for axis in (0, 1):
            sa = [slice(None), slice(None)]
            sb = [slice(None), slice(None)]
            sa[axis], sb[axis] = slice(None, -1), slice(1, None)
            both = ok[tuple(sa)] & ok[tuple(sb)]
            pa.append(flat[tuple(sa)][both])
            pb.append(flat[tuple(sb)][both])
        self.pair_a, self.pair_b = np.concatenate(pa), np.concatenate(pb)
        # Each pose's neighbour one grid step up along either axis (-1: none), for windowed searches.
        self.next = np.full((2, len(self.ij)), -1)
        for axis in (0, 1):
            self.next[axis][pa[axis]] = pb[axis]
        self.scratch = np.full(len(self.ij), -1)  # a pose -> window-index map, all -1 between searches
        self._blocks: dict[int, tuple[NDArray[np.intp], NDArray[np.intp]]] = {}
        self.rel: dict[int, tuple[int, Array, Array, Array, Array]] = {}
        self.cos_alpha: dict[int, Array] = {}
        self.rho_table: dict[int, tuple[Array, Array, Array]] = {}
        self.sin_alpha: dict[int, Array] = {}
        for w in range(3):
            others = [k for k in range(3) if k != w]
            ref, chk = sorted(others, key=lambda k: -abs(k - w))  # the farther wheel fixes the pitch
            v_ref = self.wheels[:, ref, :] - self.wheels[:, w, :]
            v_chk = self.wheels[:, chk, :] - self.wheels[:, w, :]
            rho = np.hypot(v_ref[:, 0], v_ref[:, 1])
            alpha = np.arctan2(v_ref[:, 1], v_ref[:, 0])
            # Coordinates as contiguous rows (x, z): the search reads them whole, many times.
            pin = np.ascontiguousarray(self.wheels[:, w, :].T)
            self.rel[w] = (ref, np.ascontiguousarray(v_chk.T), rho, alpha, pin)
            self.cos_alpha[w], self.sin_alpha[w] = np.cos(alpha), np.sin(alpha)
            # The middle wheel's reference is on its own rigid bogie, so its rho is one value: keep a span.
            grid_rho = np.linspace(float(rho.min()), max(float(rho.max()), float(rho.min()) + 1e-9), RHO_TABLE)
            k = (rho - grid_rho[0]) / (grid_rho[1] - grid_rho[0])
            k0 = np.minimum(k.astype(np.intp), RHO_TABLE - 2)
            self.rho_table[w] = (grid_rho, k0, k - k0)

    def blocks(self, r: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """The poses grouped by the cell of the grid ``r`` times coarser that holds them: (order, starts).

        The poses of cell ``c`` (``c = (i // r) g + j // r``, ``g = (grid - 1) // r + 1`` cells a side) are
        ``order[starts[c]:starts[c + 1]]``.
        """
        if r not in self._blocks:
            g = (self.grid - 1) // r + 1
            cell = (self.ij[:, 0] // r) * g + self.ij[:, 1] // r
            order = np.argsort(cell, kind="stable")
            starts = np.searchsorted(cell[order], np.arange(g * g + 1))
            self._blocks[r] = (order, starts)
        return self._blocks[r]


@dataclass
class _Crossings:
    """Grounded poses of one side with one wheel pinned: pitch, chassis x and height, relative to the point."""

    theta: Array
    dx: Array
    dz: Array
    pose: NDArray[np.intp]
    """The grid pose at one end of each crossing's edge (an index into the side's poses)."""


_EMPTY = _Crossings(np.empty(0), np.empty(0), np.empty(0), np.empty(0, dtype=np.intp))


def _solve_pinned(side: _Side, w: int, curve: Curve, i0: int, sel: NDArray[np.intp] | None = None) -> _Crossings:
    """Every grounded pose found on the grid with wheel ``w`` at the curve's vertex ``i0`` (the module docstring).

    ``sel`` restricts the search to those poses (and the grid edges between two of them).
    """
    cx, cz = curve.cx, curve.cz
    xp, zp = float(cx[i0]), float(cz[i0])
    ref, v_chk, rho, _, pw = side.rel[w]
    grid_rho, k0, kf = side.rho_table[w]
    ca, sa = side.cos_alpha[w], side.sin_alpha[w]
    ia, ib = side.pair_a, side.pair_b
    if sel is not None:
        # The window's edges: each selected pose to its neighbour up either axis when that one is selected too.
        local = side.scratch
        local[sel] = np.arange(len(sel))
        ea, eb = [], []
        for nxt in side.next:
            up = nxt[sel]
            lb = np.where(up >= 0, local[up], -1)
            keep = np.flatnonzero(lb >= 0)
            ea.append(keep)
            eb.append(lb[keep])
        local[sel] = -1
        ia, ib = np.concatenate(ea), np.concatenate(eb)
        rho, k0, kf, ca, sa = rho[sel], k0[sel], kf[sel], ca[sel], sa[sel]
        v_chk, pw = v_chk[:, sel], pw[:, sel]
    cos_limit = math.cos(PITCH_LIMIT)
    rmin, rmax = float(rho.min()), float(rho.max())
    # The curve away from P towards the reference wheel, as far as the reference wheel can reach.
    if ref < w:
        j1 = int(np.searchsorted(cx, xp + rmax + 0.01))
        idx = np.arange(i0, min(j1, len(cx)))
    else:
        j0 = int(np.searchsorted(cx, xp - rmax - 0.01))
        idx = np.arange(i0, max(j0, 0) - 1, -1)
    if len(idx) < 2:
        return _EMPTY
    px, pz = cx[idx], cz[idx]
    ex, ez = px - xp, pz - zp
    d = np.sqrt(ex * ex + ez * ez)  # not np.hypot: several times slower, and no overflow to guard against
    # Monotone runs of the distance: each is one branch where the reference wheel may sit.
    sgn = np.sign(np.diff(d))
    cuts = np.flatnonzero(sgn[1:] != sgn[:-1]) + 1
    bounds = [0, *cuts.tolist(), len(d) - 1]
    out: list[tuple[Array, Array, Array, NDArray[np.intp]]] = []
    for a, b in itertools.pairwise(bounds):
        dr = d[a : b + 1]
        lo, hi = float(min(dr[0], dr[-1])), float(max(dr[0], dr[-1]))
        if b <= a or hi < rmin or lo > rmax or hi - lo <= 0.0:
            continue
        rx, rz = px[a : b + 1], pz[a : b + 1]
        if dr[-1] < dr[0]:
            dr, rx, rz = dr[::-1], rx[::-1], rz[::-1]
        inside = (rho >= lo) & (rho <= hi)
        # Q at each pose's rho: tabulated on a fine uniform grid of rho, then read by each pose's fixed index.
        tx, tz = np.interp(grid_rho, dr, rx), np.interp(grid_rho, dr, rz)
        # The table's steps once per branch (the same subtractions as per pose, a quarter of the gathers).
        ux = tx[k0] + kf * np.diff(tx)[k0] - xp
        uz = tz[k0] + kf * np.diff(tz)[k0] - zp
        # cos and sin of theta = angle(Q - P) - alpha without trigonometry (it is most of the cost otherwise).
        n = np.sqrt(ux * ux + uz * uz)
        c = (ux * ca + uz * sa) / n
        s = (uz * ca - ux * sa) / n
        inside &= c >= cos_limit
        vx, vz = v_chk
        xc = xp + vx * c - vz * s
        zc = zp + vx * s + vz * c
        err = zc - curve.height(xc)
        pos = err > 0.0
        hit = np.flatnonzero(inside[ia] & inside[ib] & (pos[ia] != pos[ib]))
        if not hit.size:
            continue
        ha, hb = ia[hit], ib[hit]
        f = err[ha] / (err[ha] - err[hb])
        tha, thb = np.arctan2(s[ha], c[ha]), np.arctan2(s[hb], c[hb])
        th = tha + f * (thb - tha)
        # The chassis origin relative to P: P minus the pinned wheel's rotated chassis position.
        pwx = pw[0][ha] + f * (pw[0][hb] - pw[0][ha])
        pwz = pw[1][ha] + f * (pw[1][hb] - pw[1][ha])
        sh, ch = np.sin(th), np.cos(th)
        out.append((th, -(pwx * ch - pwz * sh), -(pwx * sh + pwz * ch), ha if sel is None else sel[ha]))
    if not out:
        return _EMPTY
    return _Crossings(*(np.concatenate([o[k] for o in out]) for k in range(4)))


def _window(coarse: _Side, fine: _Side, cr: _Crossings) -> NDArray[np.intp] | None:
    """The fine grid's poses around the coarse crossings near the least |pitch| (:data:`WINDOW_MARGIN_DEG`).

    Every coarse pose that ends such a crossing's edge marks its cell, the cells within
    :data:`WINDOW_CELLS` + 1 of a marked one (the edge's other end is a cell away) form the window,
    and its poses are the fine grid's poses in those cells. ``None`` (search the whole fine grid) when
    the coarse pass found nothing or the coarse grid's points are not the fine grid's.
    """
    r, rem = divmod(fine.grid - 1, coarse.grid - 1)
    if not cr.theta.size or rem:
        return None
    a = np.abs(cr.theta)
    near = coarse.ij[np.unique(cr.pose[a <= a.min() + math.radians(WINDOW_MARGIN_DEG)])]
    g, h = coarse.grid, WINDOW_CELLS + 1
    box = np.zeros((g + 1, g + 1), dtype=np.int32)  # a 2-D difference array of the boxes around each pose
    lo, hi = np.clip(near - h, 0, g), np.clip(near + h + 1, 0, g)
    np.add.at(box, (lo[:, 0], lo[:, 1]), 1)
    np.add.at(box, (lo[:, 0], hi[:, 1]), -1)
    np.add.at(box, (hi[:, 0], lo[:, 1]), -1)
    np.add.at(box, (hi[:, 0], hi[:, 1]), 1)
    cells = np.flatnonzero(box.cumsum(0).cumsum(1)[:g, :g].ravel() > 0)
    order, starts = fine.blocks(r)
    first, counts = starts[cells], starts[cells + 1] - starts[cells]
    offset = np.repeat(first - (np.cumsum(counts) - counts), counts)
    return np.asarray(order[offset + np.arange(int(counts.sum()))])


def _pinned_indices(cx: Array, cz: Array, lo: float, hi: float, ds: float) -> NDArray[np.intp]:
    """Vertices of the curve between world x ``lo`` and ``hi`` about ``ds`` apart along it."""
    seg = np.hypot(np.diff(cx), np.diff(cz))
    s = np.concatenate([[0.0], np.cumsum(seg)])
    inside = np.flatnonzero((cx >= lo) & (cx <= hi))
    if len(inside) == 0:
        return inside
    cell = np.floor(s[inside] / ds)
    keep = np.concatenate([[True], cell[1:] != cell[:-1]])
    return np.asarray(inside[keep])


def _window_key(cx: Array, cz: Array, i: int, back: float, ahead: float) -> bytes:
    """The curve around vertex ``i`` relative to it (rounded to 1e-7 m): equal keys, equal answers."""
    a = int(np.searchsorted(cx, cx[i] - back))
    b = int(np.searchsorted(cx, cx[i] + ahead))
    rel = np.stack([cx[a:b] - cx[i], cz[a:b] - cz[i]])
    return bytes(np.round(rel * 1e7).astype(np.int64).tobytes()) + bytes(str(i - a), "ascii")


def side_curve(terrain: Terrain, y: float, x_lo: float, x_hi: float, radius: float = WHEEL_RADIUS) -> Curve:
    """The centre curve of the wheels at lateral ``y`` over world x ``[x_lo, x_hi]`` (from the terrain's map)."""
    n = math.ceil((x_hi - x_lo + 2 * radius) / PROFILE_DX) + 1
    x = x_lo - radius + PROFILE_DX * np.arange(n)
    z = np.asarray(terrain.ground_height(x, y, front_axle_x()), dtype=np.float64)
    return centre_curve(np.asarray(x, dtype=np.float64), z, radius)


def solve(
    terrain: Terrain,
    *,
    grid: int = WORLD_GRID,
    coarse_grid: int = COARSE_GRID,
    ds: float = PATH_DS,
    fivebar: FiveBar | None = None,
    limit: float = LINK_LIMIT,
    radius: float = WHEEL_RADIUS,
    track_half: float | None = None,
    window: bool = True,
) -> WorldFloor:
    """The floors of one terrain (uncached; :func:`world_floor` caches the shipped rover's).

    Every pinned point is solved on the ``coarse_grid``; those within :data:`REFINE_MARGIN_DEG`
    of the largest coarse value (and those where it found no grounded pose) again on ``grid``,
    so the floor and the binding point come from the fine grid at a fraction of its cost.

    Args:
        terrain: Any terrain with a map (``ground_height``).
        grid: Link-angle grid points per axis of the refinement (sets the floor's accuracy).
        coarse_grid: Link-angle grid points per axis of the first pass (``grid`` to skip it).
        ds: Arc length between pinned points, m.
        fivebar: One side's kinematics (default: the shipped rover's; the right side mirrors the left).
        limit: Link-angle limit, rad.
        radius: Wheel radius, m.
        track_half: Lateral offset of the wheel centres, m (default: the shipped rover's).
        window: Refine each point on the fine grid around its coarse crossings only (:func:`_window`);
            False searches the whole fine grid (the reference the window is tested against).
    """
    fb = fivebar or shipped_fivebar()
    t = shipped_track_half() if track_half is None else track_half
    coarse, fine = _side(fb, min(coarse_grid, grid), limit), _side(fb, grid, limit)
    g = fb.geometry
    rest = (g.F[0], g.C[0], g.R[0])  # chassis-frame x of the wheels (the chassis starts at x = 0)
    fa = front_axle_x()
    start_x = [fa - g.F[0] + p for p in rest]  # each wheel's world x at the start
    finish = terrain.finish_x(fa) + MARGIN
    # The course ends when the rear wheel passes the finish: each wheel's stretch ends that far ahead of it.
    end_x = [finish + p - rest[2] for p in rest]
    reach = float(fine.rel[0][2].max()) + 0.05
    lo, hi = min(start_x) - CLOUD_EXTRA - reach - 0.2, max(end_x) + CLOUD_EXTRA + reach + 0.2
    clouds: dict[str, list[tuple[Array, Array, Array]]] = {s: [] for s in SIDES}
    memo: dict[tuple[int, int, bytes], _Crossings] = {}
    solved = 0

    def pinned(sd: _Side, curve: Curve, w: int, i: int, key: bytes, around: _Crossings | None = None) -> _Crossings:
        nonlocal solved
        k = (len(sd.pair_a), w, key)
        if k not in memo:
            solved += 1
            sel = None if around is None or not window else _window(coarse, sd, around)
            memo[k] = _solve_pinned(sd, w, curve, i, sel)
            if sel is not None and not memo[k].theta.size:
                memo[k] = _solve_pinned(sd, w, curve, i)  # nothing in the window: the whole grid
        return memo[k]

    # (side, wheel, vertex, window key, curve) of every pinned point, and its least pitch on the coarse grid.
    todo: list[tuple[str, int, int, bytes, Curve]] = []
    least: list[float] = []
    for name, y in zip(SIDES, (t, -t), strict=True):
        curve = side_curve(terrain, y, lo, hi, radius)
        for w in range(3):
            back, ahead = (reach, 0.01) if w == 0 else (0.01, reach) if w == 2 else (reach, reach)
            for i in _pinned_indices(curve.cx, curve.cz, start_x[w] - CLOUD_EXTRA, end_x[w] + CLOUD_EXTRA, ds):
                key = _window_key(curve.cx, curve.cz, int(i), back, ahead)
                cr = pinned(coarse, curve, w, int(i), key)
                xp, zp = float(curve.cx[i]), float(curve.cz[i])
                if cr.theta.size:
                    clouds[name].append((cr.theta, xp + cr.dx, zp + cr.dz))
                if not start_x[w] <= xp <= end_x[w]:
                    continue  # outside the wheel's stretch: its poses fill the clouds only
                todo.append((name, w, int(i), key, curve))
                least.append(math.degrees(float(np.min(np.abs(cr.theta)))) if cr.theta.size else math.inf)
    top = max((v for v in least if math.isfinite(v)), default=0.0)
    points: list[WorldFloorPoint] = []
    for (name, w, i, key, curve), v in zip(todo, least, strict=True):
        cr0 = memo[(len(coarse.pair_a), w, key)]
        refine = v >= top - REFINE_MARGIN_DEG and v >= LEVEL_DEG
        cr = pinned(fine, curve, w, i, key, cr0) if refine else cr0
        xp, zp = float(curve.cx[i]), float(curve.cz[i])
        if cr.theta.size:
            j = int(np.argmin(np.abs(cr.theta)))
            pitch, chx = math.degrees(abs(float(cr.theta[j]))), xp + float(cr.dx[j])
        else:
            pitch, chx = math.inf, math.nan
        points.append(WorldFloorPoint(name, WHEEL_NAMES[w], xp, zp, pitch, chx))
    finite = [p.pitch_deg for p in points if math.isfinite(p.pitch_deg)]
    xs, pitch_x, roll_x = _per_position(clouds, t, fa - g.F[0], end_x[2] - rest[2])
    return WorldFloor(
        pitch_deg=max(finite, default=0.0),
        roll_deg=float(np.max(roll_x)) if roll_x.size else 0.0,
        points=tuple(points),
        chassis_x=xs,
        pitch_at_x=pitch_x,
        roll_at_x=roll_x,
        ungrounded_points=len(points) - len(finite),
        solved_points=solved,
    )


@functools.lru_cache(maxsize=8)
def _side(fivebar: FiveBar, grid: int, limit: float) -> _Side:
    return _Side(fivebar, grid, limit)


def _per_position(
    clouds: dict[str, list[tuple[Array, Array, Array]]], track_half: float, x_start: float, x_end: float
) -> tuple[Array, Array, Array]:
    """Per chassis-position bin with both sides grounded: the least |pitch| and the least |roll| (deg).

    Each side's grounded poses in a bin (and its two neighbours, so that a bin between sampled ones is
    not read as a gap) give its least |pitch| and its range of heights ``[Zlo, Zhi]`` over every pitch.
    """
    nx = math.ceil((x_end - x_start) / X_BIN) + 1
    zlo, zhi, tmin = {}, {}, {}
    for s in SIDES:
        lo, hi, amin = np.full(nx, np.inf), np.full(nx, -np.inf), np.full(nx, np.inf)
        if clouds[s]:
            th = np.concatenate([c[0] for c in clouds[s]])
            x = np.concatenate([c[1] for c in clouds[s]])
            z = np.concatenate([c[2] for c in clouds[s]])
            ix = np.floor((x - x_start) / X_BIN).astype(np.intp)
            keep = (ix >= 0) & (ix < nx)
            np.minimum.at(lo, ix[keep], z[keep])
            np.maximum.at(hi, ix[keep], z[keep])
            np.minimum.at(amin, ix[keep], np.abs(th[keep]))
        zlo[s], zhi[s], tmin[s] = _spread(lo, np.minimum), _spread(hi, np.maximum), _spread(amin, np.minimum)
    rows = np.flatnonzero(np.isfinite(zlo["left"]) & np.isfinite(zlo["right"]))
    gap = np.maximum(0.0, np.maximum(zlo["left"] - zhi["right"], zlo["right"] - zhi["left"]))[rows]
    roll = np.degrees(np.arcsin(np.minimum(gap / (2.0 * track_half), 1.0)))
    pitch = np.degrees(np.maximum(tmin["left"], tmin["right"]))[rows]
    f64 = np.float64
    return np.asarray(x_start + (rows + 0.5) * X_BIN, f64), np.asarray(pitch, f64), np.asarray(roll, f64)


def _spread(a: Array, op: np.ufunc) -> Array:
    """``op`` of each bin with its two neighbours."""
    out = a.copy()
    op(out[1:], a[:-1], out=out[1:])
    op(out[:-1], a[1:], out=out[:-1])
    return out


def world_floor(terrain: Terrain) -> WorldFloor:
    """:func:`solve` for the shipped rover, cached in-process per terrain value.

    Terrains are frozen dataclasses, so equal parameters hash alike and a world's floor is solved once
    per process however many controllers and episodes run on it.
    """
    return _cached_floor(cast(Hashable, terrain))


@functools.lru_cache(maxsize=64)
def _cached_floor(terrain: Hashable) -> WorldFloor:
    return solve(cast(Terrain, terrain))
