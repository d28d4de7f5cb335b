"""The floor when a wheel may leave its surface for a while: a gait that lifts a wheel.

Problem. As in :mod:`suspension.analysis.floor`, both sides are alike on a step
across the path, so one side's planar five-bar and the chassis pitch
``theta`` describe a pose; lifting one wheel per side means lifting the same
wheel on both sides (lifting it on one side only leaves the other side's three
wheels to fix the same pitch). A pose is *admissible* when

* every wheel in contact sits on its surface (ground behind the face, top ahead
  of it, or the climbing wheel on its path ``P_w(s)``), on its side of the face;
* a lifted wheel is clear of the terrain: its centre at least ``r + eps`` from
  the ground, the face and the corner (``eps`` = :data:`LIFT_CLEARANCE`);
* it is statically stable: the centre of mass's ``x`` (MuJoCo's subtree centre
  of mass of the posed rover, payload included) lies inside the support
  polygon of the wheels in contact, at least ``margin`` from its edges:

      x_min + margin <= x_com <= x_max - margin,   x_* over the contact points

  (the sides are alike, so the polygon's fore-aft extent decides; a wheel on
  the face or the corner touches at ``x = 0``).

Cuts. Wheel ``w``'s centre must cross, for every point ``Q`` of its extended
path (approach on the ground, the face, the corner arc, and for the rear wheel
the top), the ray from ``Q`` along the terrain's outward normal ``n``: in
contact it passes through ``Q``, lifted it passes ``Q + d n`` with
``d >= eps``. The cuts, ordered along the climb (front, middle, rear; one wheel
at a time in the face region, as for the grounded floor), each allow seven
classes of pose with least pitches

    G      every wheel in contact,
    O_l    every wheel in contact and stable with wheel l unloaded (a lift-off
           or set-down pose for l),
    L_l    wheel l lifted, the other two in contact and stable on them alone.

Getting there. A wheel leaves its surface only from an ``O_l`` pose and comes
back only to one: the lifted-wheel floor is the least, over sequences of
classes along the cuts with the transitions ``G <-> O_l``, ``O_l -> L_l``,
``L_l -> L_l`` and ``L_l -> O_l``, of the largest least pitch on the way
(a bottleneck path over a layered graph, solved by dynamic programming). It
starts and ends with every wheel down. Approach and departure cuts where no
class fits are outside the one-wheel-at-a-time regime and are left out.

Computation. Each class fixes the pitch in closed form from two wheels of known
height (``rho sin(theta + alpha) = dz``); classes with one more wheel in
contact keep a residual whose sign change is interpolated on the link-angle
grid (as in the grounded floor); the inequalities' boundaries are interpolated
the same way. The best few candidates are then refined on two finer local grids
(each a quarter of the previous spacing), so the result does not hang on the
coarse grid.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from suspension.analysis.floor import (
    DEFAULT_PATH_POINTS,
    WHEEL_NAMES,
    Mechanism,
    climb_path,
)
from suspension.settings import check_range
from suspension.sim.kinematics import FiveBar, rot_y
from suspension.sim.scene import PAYLOAD_RANGE, build_spec

Array = NDArray[np.float64]

LIFT_CLEARANCE = 0.01
"""How far a lifted wheel's tyre must be from the terrain, m."""
MARGIN_RANGE = (0.0, 0.3)
"""Allowed stability margins, m."""
APPROACH = 0.3
"""Length of the approach (on the ground, before the face) and departure (on top) cuts, m."""
APPROACH_POINTS = 6
"""Cuts on each approach."""
CLASSES = ("G", "O0", "O1", "O2", "L0", "L1", "L2")
"""Pose classes of a cut: grounded, lift-off pose for wheel l, wheel l lifted."""
_REFINE_LEVELS = 2
_REFINE_POINTS = 13
_CANDIDATES = 4


@dataclass(frozen=True)
class Cut:
    """A point of a wheel's extended path and the outward normal there (face at ``x = 0``)."""

    wheel: int
    """0 front, 1 middle, 2 rear."""
    x: float
    """Wheel centre x, m."""
    z: float
    """Wheel centre height above the ground, m."""
    nx: float
    """Outward normal, x."""
    nz: float
    """Outward normal, z."""
    part: str
    """``approach``, ``face``, ``corner`` or ``top``."""


def cuts(height: float, radius: float, path_points: int = DEFAULT_PATH_POINTS) -> list[Cut]:
    """The ordered cuts of a climb (see the module docstring)."""
    r = radius
    out: list[Cut] = []
    path = climb_path(height, path_points, r)
    for w in range(3):
        for x in np.linspace(-r - APPROACH, -r, APPROACH_POINTS, endpoint=False):
            out.append(Cut(w, float(x), r, 0.0, 1.0, "approach"))
        for x, z in path:
            if x <= -r + 1e-12 and z < height:
                out.append(Cut(w, float(x), float(z), -1.0, 0.0, "face"))
            else:
                nx, nz = x / r, (z - height) / r
                out.append(Cut(w, float(x), float(z), float(nx), float(nz), "corner"))
    for x in np.linspace(0.0, APPROACH, APPROACH_POINTS + 1)[1:]:
        out.append(Cut(2, float(x), height + r, 0.0, 1.0, "top"))
    return out


# ---------------------------------------------------------------- mass model


@dataclass(frozen=True)
class MassModel:
    """Masses of the rover in one side's chassis-frame x-z plane, from MuJoCo (both sides summed)."""

    total: float
    """Total mass, kg."""
    static_mass: float
    """Mass fixed to the chassis (chassis, payload), kg."""
    static_com: tuple[float, float]
    """Its centre of mass in the chassis frame (x, z), m."""
    groups: tuple[tuple[str, float, tuple[float, float]], ...]
    """Moving groups (kind, mass both sides, rest centre of mass): front_link, front_bogie, rear_link, rear_bogie."""


@functools.lru_cache(maxsize=8)
def mass_model(payload_kg: float = 0.0) -> MassModel:
    """The shipped rover's masses posed at rest, read from MuJoCo (subtree centres of mass).

    Args:
        payload_kg: Payload on the chassis, kg (as the scene builder adds it).
    """
    check_range("payload", payload_kg, *PAYLOAD_RANGE, unit="kg")
    model = build_spec(None, payload_kg=payload_kg).compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    chassis = model.body("chassis").id
    origin, rot = data.xpos[chassis].copy(), data.xmat[chassis].reshape(3, 3).copy()

    def local(p: Array) -> Array:
        q = rot.T @ (p - origin)
        return np.array([q[0], q[2]])

    total = float(model.body_subtreemass[chassis])
    com_total = local(data.subtree_com[chassis])
    groups = []
    moving = 0.0
    moving_moment = np.zeros(2)
    for kind, body, subtree in (
        ("front_link", "front_link", False),
        ("front_bogie", "front_bogie", True),
        ("rear_link", "rear_link", False),
        ("rear_bogie", "rear_bogie", True),
    ):
        mass, moment = 0.0, np.zeros(2)
        for side in ("left", "right"):
            bid = model.body(f"{body}_{side}").id
            m = float(model.body_subtreemass[bid] if subtree else model.body_mass[bid])
            c = local(data.subtree_com[bid] if subtree else data.xipos[bid])
            mass += m
            moment += m * c
        groups.append((kind, mass, (float(moment[0] / mass), float(moment[1] / mass))))
        moving += mass
        moving_moment += moment
    static = total - moving
    c_static = (total * com_total - moving_moment) / static
    return MassModel(total, static, (float(c_static[0]), float(c_static[1])), tuple(groups))


def _scaled_group_rest(mm: MassModel, mech: Mechanism, fb: FiveBar) -> dict[str, Array]:
    """Rest centres of mass of the moving groups, carried along with the scaled links and bogies."""
    base = Mechanism().fivebar().geometry
    g = fb.geometry
    out = {}
    for kind, _, c0 in mm.groups:
        c = np.array(c0)
        if kind == "front_link":
            out[kind] = np.array(base.A) + mech.link_scale * (c - np.array(base.A))
        elif kind == "rear_link":
            out[kind] = np.array(base.E) + mech.link_scale * (c - np.array(base.E))
        else:
            piv0, piv = (base.B, g.B) if kind == "front_bogie" else (base.D, g.D)
            c_old = np.array(base.C) - np.array(piv0)
            c_new = np.array(g.C) - np.array(piv)
            turn = math.atan2(c_new[1], c_new[0]) - math.atan2(c_old[1], c_old[0])
            v = c - np.array(piv0)
            cs, sn = math.cos(turn), math.sin(turn)
            out[kind] = np.array(piv) + mech.bogie_scale * np.array([cs * v[0] - sn * v[1], sn * v[0] + cs * v[1]])
    return out


def centre_of_mass(mm: MassModel, mech: Mechanism, fb: FiveBar, tf: Array, tr: Array) -> Array:
    """The rover's centre of mass in the chassis frame (x, z) for link angles ``tf``, ``tr``: shape (..., 2)."""
    pose = fb.pose(tf, tr)
    g = fb.geometry
    rest = _scaled_group_rest(mm, mech, fb)
    moment = mm.static_mass * np.broadcast_to(np.array(mm.static_com), pose.C.shape)
    for kind, mass, _ in mm.groups:
        c0 = rest[kind]
        if kind == "front_link":
            c = np.array(g.A) + rot_y(tf, c0 - np.array(g.A))
        elif kind == "rear_link":
            c = np.array(g.E) + rot_y(tr, c0 - np.array(g.E))
        elif kind == "front_bogie":
            c = pose.B + rot_y(pose.front_bogie, c0 - np.array(g.B))
        else:
            c = pose.D + rot_y(pose.rear_bogie, c0 - np.array(g.D))
        moment = moment + mass * c
    return np.asarray(moment / mm.total)


# ---------------------------------------------------------------- one cut, one class


def _terrain_clearance(x: Array, z: Array, height: float) -> Array:
    """Distance of a point from the step's surface (negative inside the step); face at x = 0."""
    with np.errstate(invalid="ignore"):
        face = np.hypot(x, np.maximum(z - height, 0.0))
        behind = np.minimum(z, np.where(z <= height, -x, face))
        return np.where(x < 0.0, behind, z - height)


def _pitch_from(va: Array, dz: float | Array) -> tuple[Array, Array]:
    """Pitch placing a chassis-frame vector ``va`` (from a wheel at known height) ``dz`` higher.

    Returns the branch of ``rho sin(theta + alpha) = dz`` nearer level, and a
    slack (``1 - |dz / rho|``) that is negative where no pitch does it.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.hypot(va[..., 0], va[..., 1])
        alpha = np.arctan2(va[..., 1], va[..., 0])
        ratio = dz / rho
    base = np.arcsin(np.clip(ratio, -1.0, 1.0))
    c1 = (base - alpha + math.pi) % (2 * math.pi) - math.pi
    c2 = (-base - alpha) % (2 * math.pi) - math.pi
    return np.where(np.abs(c2) < np.abs(c1), c2, c1), 1.0 - np.abs(ratio)


def _world(v: Array, s: Array, c: Array) -> tuple[Array, Array]:
    """Chassis-frame vectors ``v`` (..., 2) in the world for pitch sin ``s``, cos ``c``."""
    return v[..., 0] * c - v[..., 1] * s, v[..., 0] * s + v[..., 1] * c


class _Problem:
    """A climb for one mechanism, payload and margin: the cuts' classes on link-angle grids."""

    def __init__(
        self, height: float, mech: Mechanism, payload_kg: float, margin: float | None, grid: int | None
    ) -> None:
        """Precompute the grid's poses and centres of mass (``margin=None``: no stability check)."""
        self.h = height
        self.mech = mech
        self.r = mech.wheel_radius
        self.fb = mech.fivebar()
        self.mm = mass_model(payload_kg)
        self.margin = margin
        n = grid or mech.grid_points()
        ang = np.linspace(-mech.limit, mech.limit, n)
        self.spacing = float(ang[1] - ang[0])
        self.grid = self._fields(*np.meshgrid(ang, ang, indexing="ij"))

    def _fields(self, tf: Array, tr: Array) -> dict[str, Array]:
        pose = self.fb.pose(tf, tr)
        bd = np.linalg.norm(pose.D - pose.B, axis=-1)
        with np.errstate(invalid="ignore"):
            reach = np.minimum(bd - self.fb.bd_min, self.fb.bd_max - bd)
        reach = np.where(np.isfinite(reach) & np.all(np.isfinite(pose.wheels), axis=(-1, -2)), reach, -1.0)
        com = centre_of_mass(self.mm, self.mech, self.fb, tf, tr)
        return {"tf": tf, "tr": tr, "W": np.nan_to_num(pose.wheels), "com": com, "reach": reach}

    def _target(self, k: int, w: int) -> float:
        return self.h + self.r if k < w else self.r

    def _side(self, k: int, w: int, xk: Array) -> Array:
        return xk if k < w else -self.r - xk

    def evaluate(self, f: dict[str, Array], cut: Cut, cls: str) -> tuple[Array, Array | None, Array]:
        """Pitch, equality residual (or ``None``) and the least inequality slack of a class on fields ``f``."""
        w, r, h, eps, m = cut.wheel, self.r, self.h, LIFT_CLEARANCE, self.margin
        W, com = f["W"], f["com"]
        others = [k for k in range(3) if k != w]
        kind, lifted = cls[0], (int(cls[1]) if len(cls) > 1 else -1)
        slacks = [f["reach"]]
        eq = None
        if kind in "GO" or lifted != w:
            xcom = np.zeros(())
            # The climbing wheel is in contact at the cut's point: it anchors the chassis.
            in_contact = [k for k in others if k != lifted] if kind == "L" else others
            ref = max(in_contact, key=lambda k: abs(k - w))
            theta, ok = _pitch_from(W[..., ref, :] - W[..., w, :], self._target(ref, w) - cut.z)
            slacks.append(ok)
            s, c = np.sin(theta), np.cos(theta)

            def at(p: Array) -> tuple[Array, Array]:
                dx, dz = _world(p - W[..., w, :], s, c)
                return cut.x + dx, cut.z + dz

            xs = {}
            for k in others:
                xk, zk = at(W[..., k, :])
                xs[k] = xk
                if k in in_contact:
                    slacks.append(self._side(k, w, xk))
                    if k != ref:
                        eq = zk - self._target(k, w)
                else:
                    slacks.append(_terrain_clearance(xk, zk, h) - r - eps)
            contact_x = [xs[k] for k in others if k != lifted]
            if lifted != w:
                contact_x.append(np.full(theta.shape, cut.x - r * cut.nx))
            xcom, _ = at(com)
        else:
            # The climbing wheel is lifted: the other two, on flat surfaces, fix the pitch.
            j, k = others
            theta, ok = _pitch_from(W[..., k, :] - W[..., j, :], self._target(k, w) - self._target(j, w))
            slacks.append(ok)
            s, c = np.sin(theta), np.cos(theta)
            # Positions relative to wheel j (at height H_j, x = t free along the flat surface).
            rel = {q: _world(W[..., q, :] - W[..., j, :], s, c) for q in range(3)}
            ax_com, _ = _world(com - W[..., j, :], s, c)
            zw = self._target(j, w) + rel[w][1]
            lower = [np.full(theta.shape, -np.inf)]  # bounds on t
            upper = [np.full(theta.shape, np.inf)]
            for q in (j, k):
                if q < w:
                    lower.append(-rel[q][0])
                else:
                    upper.append(-r - rel[q][0])
            # Stability does not depend on where along the surface the rover stands.
            xs_rel = (rel[j][0], rel[k][0])
            if m is not None:
                slacks.append(np.minimum(ax_com - np.minimum(*xs_rel) - m, np.maximum(*xs_rel) - m - ax_com))
            if cut.nz <= 0.0:
                eq = zw - cut.z
                upper.append(cut.x - eps - rel[w][0])
                slacks.append(np.full(theta.shape, cut.z - r - eps))
                slacks.append(np.minimum.reduce(upper) - np.maximum.reduce(lower))
            else:
                d = (zw - cut.z) / cut.nz
                slacks.append(d - eps)
                t = cut.x + d * cut.nx - rel[w][0]
                slacks.append(np.minimum(np.minimum.reduce(upper) - t, t - np.maximum.reduce(lower)))
                slacks.append(_terrain_clearance(t + rel[w][0], zw, h) - r - eps)
            contact_x = []
        if contact_x and m is not None:
            lo, hi = np.minimum.reduce(contact_x), np.maximum.reduce(contact_x)
            slacks.append(np.minimum(xcom - lo - m, hi - m - xcom))
        slack = np.minimum.reduce([np.nan_to_num(sl, nan=-1.0) for sl in slacks])
        return theta, eq, slack

    def _extract(self, f: dict[str, Array], theta: Array, eq: Array | None, slack: Array) -> Array:
        """Candidates (|pitch|, tf, tr), best first, from a grid's sign changes and feasible points."""
        tf, tr = f["tf"], f["tr"]
        parts: list[Array] = []
        if eq is None:
            ok = slack >= 0.0
            parts.append(np.stack([np.abs(theta[ok]), tf[ok], tr[ok]], axis=-1))
        for axis in (0, 1):
            a = [slice(None)] * 2
            b = [slice(None)] * 2
            a[axis], b[axis] = slice(None, -1), slice(1, None)
            ia, ib = tuple(a), tuple(b)
            sa, sb = slack[ia], slack[ib]
            if eq is not None:
                ea, eb = eq[ia], eq[ib]
                cross = np.sign(ea) != np.sign(eb)
                with np.errstate(invalid="ignore", divide="ignore"):
                    wgt = np.where(cross, ea / (ea - eb), 0.0)
                hit = cross & (sa + wgt * (sb - sa) >= 0.0)
                vals = [hit, wgt]
                sets = [vals]
            else:
                cross = (sa >= 0.0) != (sb >= 0.0)
                with np.errstate(invalid="ignore", divide="ignore"):
                    wgt = np.where(cross, sa / (sa - sb), 0.0)
                ta, tb = theta[ia], theta[ib]
                zero = (sa >= 0.0) & (sb >= 0.0) & (np.sign(ta) != np.sign(tb))
                with np.errstate(invalid="ignore", divide="ignore"):
                    wz = np.where(zero, ta / (ta - tb), 0.0)
                sets = [[cross, wgt], [zero, wz]]
            for hit, wgt in sets:
                if not np.any(hit):
                    continue
                wv = wgt[hit]
                th = theta[ia][hit] + wv * (theta[ib][hit] - theta[ia][hit])
                pf = tf[ia][hit] + wv * (tf[ib][hit] - tf[ia][hit])
                pr = tr[ia][hit] + wv * (tr[ib][hit] - tr[ia][hit])
                parts.append(np.stack([np.abs(th), pf, pr], axis=-1))
        allc = np.concatenate(parts) if parts else np.zeros((0, 3))
        allc = allc[np.isfinite(allc[:, 0])]
        return allc[np.argsort(allc[:, 0], kind="stable")]

    def least(self, cut: Cut, cls: str) -> tuple[float, float, float]:
        """Least |pitch| (rad) of a class at a cut, and its link angles (inf, nan, nan if none fits)."""
        best = self._extract(self.grid, *self.evaluate(self.grid, cut, cls))
        if len(best) == 0:
            return math.inf, math.nan, math.nan
        result = tuple(float(v) for v in best[0])
        step = self.spacing
        lim = self.mech.limit
        seeds = best[:_CANDIDATES]
        for _ in range(_REFINE_LEVELS):
            found = []
            for _, cf, cr in seeds:
                lf = np.clip(np.linspace(cf - 1.5 * step, cf + 1.5 * step, _REFINE_POINTS), -lim, lim)
                lr = np.clip(np.linspace(cr - 1.5 * step, cr + 1.5 * step, _REFINE_POINTS), -lim, lim)
                f = self._fields(*np.meshgrid(lf, lr, indexing="ij"))
                cand = self._extract(f, *self.evaluate(f, cut, cls))
                if len(cand):
                    found.append(cand[0])
            if not found:
                break
            found_arr = np.array(found)
            seeds = found_arr[np.argsort(found_arr[:, 0])][:_CANDIDATES]
            if seeds[0, 0] < result[0]:
                result = tuple(float(v) for v in seeds[0])
            step *= 3.0 / (_REFINE_POINTS - 1)
        return result  # type: ignore[return-value]


# ---------------------------------------------------------------- the gait


@dataclass(frozen=True)
class Binding:
    """Where a floor binds: the cut and the class of pose there."""

    wheel: str
    """The wheel whose path the cut is on."""
    part: str
    """``approach``, ``face``, ``corner`` or ``top``."""
    x: float
    """That wheel's centre x at the cut, relative to the face, m."""
    z: float
    """Its height above the ground, m."""
    pose: str
    """``all wheels down``, ``lift-off of the X wheel`` or ``X wheel lifted``."""
    pitch_deg: float
    """The least pitch there, deg."""
    theta_front: float
    """Front link angle there, rad."""
    theta_rear: float
    """Rear link angle there, rad."""


@dataclass(frozen=True)
class LiftedFloor:
    """The lifted-wheel floor and the grounded one on the same cuts, with stability."""

    height: float
    """Step height, m."""
    margin: float
    """Stability margin, m."""
    grounded_deg: float
    """Least peak pitch with every wheel down and stable, deg (inf if none)."""
    lifted_deg: float
    """Least peak pitch when one wheel per side may lift (getting there included), deg."""
    binding: Binding | None
    """Where the lifted floor binds (None if no gait exists)."""


def _describe(cls: str) -> str:
    if cls == "G":
        return "all wheels down"
    name = WHEEL_NAMES[int(cls[1])]
    return f"lift-off of the {name} wheel" if cls[0] == "O" else f"{name} wheel lifted"


_RANK = {"G": 0, "O": 1, "L": 2}


def _allowed(prev: str, nxt: str) -> bool:
    if prev[0] in "GO" and nxt[0] in "GO":
        return True
    if nxt[0] == "L":
        return prev in (nxt, "O" + nxt[1])
    # A lifted wheel comes down only to its own lift-off (set-down) pose.
    return nxt[0] == "O" and prev == "L" + nxt[1]


def lifted_floor(
    height: float,
    margin: float = 0.0,
    mechanism: Mechanism | None = None,
    *,
    payload_kg: float = 0.0,
    path_points: int = DEFAULT_PATH_POINTS,
    grid: int | None = None,
) -> LiftedFloor:
    """The lifted-wheel floor on a step (see the module docstring).

    Args:
        height: Step height, m (above 0).
        margin: Stability margin, m.
        mechanism: Geometry and link range (default: the shipped rover).
        payload_kg: Payload on the chassis, kg.
        path_points: Samples of each climbing path.
        grid: Link-angle grid points per axis (default: the mechanism's, at the grounded floor's spacing).
    """
    check_range("step_height", height, 0.01, 0.8, unit="m")
    check_range("margin", margin, *MARGIN_RANGE, unit="m")
    mech = mechanism or Mechanism()
    prob = _Problem(height, mech, payload_kg, margin, grid)
    table = []
    for cut in cuts(height, mech.wheel_radius, path_points):
        row = {cls: prob.least(cut, cls) for cls in CLASSES}
        if cut.part in ("approach", "top") and all(math.isinf(v[0]) for v in row.values()):
            continue
        table.append((cut, row))
    # Bottleneck path: value[cls] = least peak so far ending in cls at this cut.
    inf = math.inf
    value = {cls: (table[0][1][cls][0] if cls[0] in "GO" else inf) for cls in CLASSES}
    back: list[dict[str, str]] = []
    for _, row in table[1:]:
        new, arg = {}, {}
        for cls in CLASSES:
            # Ties go to the gait that keeps more wheels down (G, then O, then L).
            preds = [(value[p], _RANK[p[0]], p) for p in CLASSES if _allowed(p, cls)]
            v, _, p = min(preds)
            new[cls], arg[cls] = max(v, row[cls][0]), p
        value = new
        back.append(arg)
    end_val, _, end_cls = min((value[c], _RANK[c[0]], c) for c in CLASSES if c[0] in "GO")
    grounded = max(row["G"][0] for _, row in table)
    if math.isinf(end_val):
        return LiftedFloor(height, margin, math.degrees(grounded), inf, None)
    seq = [end_cls]
    for arg in reversed(back):
        seq.append(arg[seq[-1]])
    seq.reverse()
    i = max(range(len(table)), key=lambda n: table[n][1][seq[n]][0])
    cut, row = table[i]
    v, tf, tr = row[seq[i]]
    binding = Binding(WHEEL_NAMES[cut.wheel], cut.part, cut.x, cut.z, _describe(seq[i]), math.degrees(v), tf, tr)
    return LiftedFloor(height, margin, math.degrees(grounded), math.degrees(end_val), binding)


def grounded_least(height: float, mechanism: Mechanism, at: list[Cut]) -> Array:
    """Least |pitch| (deg) with every wheel down at each cut, no stability check (inf where none fits)."""
    prob = _Problem(height, mechanism, 0.0, None, None)
    return np.array([math.degrees(prob.least(cut, "G")[0]) for cut in at])
