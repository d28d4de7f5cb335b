"""The heightfield terrains: rough ground, a ramp, an ISO 8608 road and rocks, each sampled onto a MuJoCo heightfield.

Each is a :class:`~suspension.sim.terrain.Terrain` like the step family of
:mod:`suspension.sim.terrain` (which holds the protocol and the shared ranges):
it has no vertical faces (a heightfield is climbed along its surface), and its
map (``ground_height``) interpolates the same samples MuJoCo triangulates, so
the map and the simulated ground agree. Everything random is drawn from the
terrain's own seed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from suspension.settings import SettingsError, check_range
from suspension.sim.terrain import (
    APPROACH_RANGE,
    FINISH_MARGIN,
    ROUGHNESS_RANGE,
    WHEEL_TRACK_HALF,
    WHEELBASE,
    Face,
    _as_x,
    _FlatStart,
)
from suspension.types import Array


def _grid_height(z: Array, xs: tuple[float, float], ys: tuple[float, float], x: Array, y: float) -> Array:
    """Bilinear height in a heightfield's samples ``z``, 0 off the patch along x (m).

    Rows of ``z`` run along y over ``ys``, columns along x over ``xs``; ``y`` is held inside the patch.
    """
    ny, nx = z.shape
    fx = np.clip((x - xs[0]) / (xs[1] - xs[0]) * (nx - 1), 0.0, nx - 1.0)
    fy = min(max((y - ys[0]) / (ys[1] - ys[0]) * (ny - 1), 0.0), ny - 1.0)
    i0 = np.minimum(np.floor(fx).astype(int), nx - 2)
    j0 = min(int(fy), ny - 2)
    ax, ay = fx - i0, fy - j0
    row = (1.0 - ay) * z[j0] + ay * z[j0 + 1]
    out = (1.0 - ax) * row[i0] + ax * row[i0 + 1]
    return np.where((x >= xs[0]) & (x <= xs[1]), out, 0.0)


@dataclass(frozen=True)
class RoughTerrain(_FlatStart):
    """A seeded heightfield patch of given RMS roughness."""

    roughness: float = 0.03
    """RMS height of the ground, m."""

    correlation: float = 0.3
    """Correlation length of the bumps, m."""

    length: float = 6.0
    """Length of the rough patch, m."""

    approach: float = 1.0
    """Distance from the front wheel axle at rest to the start of the patch, m."""

    seed: int = 0
    """Seed of the ground."""

    name = "rough"

    def __post_init__(self) -> None:
        check_range("roughness", self.roughness, *ROUGHNESS_RANGE, unit="m")
        check_range("correlation length", self.correlation, 0.05, 2.0, unit="m")
        check_range("rough patch length", self.length, 1.0, 50.0, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_range("terrain seed", self.seed, 0, 2**31 - 1)

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """Rough ground has no faces: the observation reads 'no obstacle'."""
        return ()

    def finish_x(self, front_axle_x: float) -> float:
        """The end of the patch."""
        return front_axle_x + self.approach + self.length

    def elevation(self, resolution: float = 0.02) -> np.ndarray:
        """The heightfield, rows along y, columns along x, in m above the ground plane.

        White noise smoothed by a Gaussian of the correlation length, scaled to the
        RMS roughness, and faded in and out over the first and last 0.5 m so the
        patch has no edge to climb.
        """
        from scipy.ndimage import gaussian_filter

        rng = np.random.default_rng(self.seed)
        nx = round(self.length / resolution) + 1
        ny = round(3.0 / resolution) + 1
        z = gaussian_filter(rng.standard_normal((ny, nx)), sigma=self.correlation / resolution, mode="wrap")
        if self.roughness > 0:
            z *= self.roughness / max(float(np.std(z)), 1e-12)
        else:
            z[:] = 0.0
        x = np.linspace(0.0, self.length, nx)
        fade = np.clip(np.minimum(x, self.length - x) / 0.5, 0.0, 1.0)
        z = z * fade[None, :]
        return np.asarray(z - z.min() * fade[None, :])

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        """The heightfield's elevation, bilinear between its samples (MuJoCo's triangles differ by < 1 mm here), m."""
        u = _as_x(x) - (front_axle_x + self.approach)
        return _grid_height(_rough_elevation(self), (0.0, self.length), (-1.5, 1.5), u, y)

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """A heightfield asset and its geom."""
        z = self.elevation()
        top = max(float(z.max()), 1e-3)
        hf = spec.add_hfield()
        hf.name = "rough"
        hf.nrow, hf.ncol = z.shape
        hf.size = [self.length / 2, 1.5, top, 0.01]
        hf.userdata = (z / top).ravel().tolist()
        spec.worldbody.add_geom(
            default=spec.find_default("terrain"),
            name="rough",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname="rough",
            pos=[front_axle_x + self.approach + self.length / 2, 0.0, 0.0],
        )


@functools.lru_cache(maxsize=16)
def _rough_elevation(terrain: RoughTerrain) -> Array:
    """A rough terrain's heightfield, computed once per terrain value (the map lookups reuse it)."""
    return terrain.elevation()


HFIELD_HALF_WIDTH = 1.0
"""Half-width of a heightfield terrain across the path, m (the rover's wheels reach 0.34 + 0.065 m)."""


class _Heightfield(_FlatStart):
    """A terrain sampled from a surface ``z(x, y) >= 0`` onto a MuJoCo heightfield.

    The patch spans ``[x0 - lead, x0 + extent]`` (``x0`` = ``approach`` ahead of
    the front axle) and ``|y| <= HFIELD_HALF_WIDTH``, sampled every
    ``resolution`` m; MuJoCo's heightfield is the triangulation of the samples,
    so :meth:`ground_height` interpolates the same samples (bilinearly: within a
    few mm of the triangles where the surface curves, exact where it is planar)
    rather than reading the analytic surface. Outside the patch is the ground
    plane. Subclasses give the surface in course coordinates ``u = x - x0``.
    """

    approach: float
    name: str
    lead = 0.5
    """Flat ground sampled before the feature, m."""
    resolution = 0.04
    """Sample spacing along x and y, m (a wheel-sized feature spans several samples; prisms per contact stay few)."""

    def extent(self) -> float:
        """Length of the patch past ``x0``, m."""
        raise NotImplementedError

    def surface(self, u: Array, y: Array) -> Array:
        """The surface height at course coordinate ``u`` and lateral ``y`` (broadcast), m, at least 0."""
        raise NotImplementedError

    def grid(self) -> tuple[Array, Array, Array]:
        """The samples: course coordinates ``u`` (columns), ``y`` (rows) and heights ``z`` (rows x columns)."""
        return _hfield_grid(self)

    def faces(self, front_axle_x: float) -> tuple[Face, ...]:
        """No vertical faces: a heightfield is climbed along its surface (the observation reads 'no obstacle')."""
        return ()

    def add_to(self, spec: mujoco.MjSpec, front_axle_x: float) -> None:
        """A heightfield asset and its geom over the patch."""
        u, _, z = self.grid()
        top = max(float(z.max()), 1e-3)
        hf = spec.add_hfield()
        hf.name = self.name
        hf.nrow, hf.ncol = z.shape
        hf.size = [(u[-1] - u[0]) / 2, HFIELD_HALF_WIDTH, top, 0.01]
        hf.userdata = (z / top).ravel().tolist()
        spec.worldbody.add_geom(
            default=spec.find_default("terrain"),
            name=self.name,
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname=self.name,
            pos=[front_axle_x + self.approach + (u[0] + u[-1]) / 2, 0.0, 0.0],
        )

    def ground_height(self, x: ArrayLike, y: float, front_axle_x: float) -> Array:
        """The sampled surface, bilinear between samples, 0 off the patch (m)."""
        x = _as_x(x)
        if abs(y) > HFIELD_HALF_WIDTH:
            return np.zeros_like(x)
        u, _, z = self.grid()
        span = (-HFIELD_HALF_WIDTH, HFIELD_HALF_WIDTH)
        return _grid_height(z, (float(u[0]), float(u[-1])), span, x - (front_axle_x + self.approach), y)


@functools.lru_cache(maxsize=32)
def _hfield_grid(terrain: _Heightfield) -> tuple[Array, Array, Array]:
    res = terrain.resolution
    nx = round((terrain.lead + terrain.extent()) / res) + 1
    ny = round(2.0 * HFIELD_HALF_WIDTH / res) + 1
    u = np.linspace(-terrain.lead, terrain.extent(), nx)
    y = np.linspace(-HFIELD_HALF_WIDTH, HFIELD_HALF_WIDTH, ny)
    z = np.maximum(terrain.surface(u[None, :], y[:, None]), 0.0)
    for a in (u, y, z):
        a.setflags(write=False)
    return u, y, z


SLOPE_RANGE = (0.0, 25.0)
"""Allowed ramp angle, deg."""
CROSS_SLOPE_RANGE = (-15.0, 15.0)
"""Allowed cross-slope, deg (positive: the left side higher)."""


@dataclass(frozen=True)
class SlopeTerrain(_Heightfield):
    """A ramp up to a plateau, tilted across the path.

    With ``u`` the distance past the ramp's foot, ``a`` the ramp angle, ``c``
    the cross-slope and ``L`` the ramp's length,

        z(u, y) = tan(a) clamp(u, 0, L) + tan(c) (y + sgn(c) W) b(u),   b(u) = clamp(u / L, 0, 1),

    so the ramp rises ``L tan(a)`` and the plateau beyond it keeps the cross
    tilt; the tilt grows in along the ramp (a twisted surface, no step), about
    the patch's lower edge ``y = -sgn(c) W`` (``W`` = :data:`HFIELD_HALF_WIDTH`)
    so that no point lies below the ground plane. The rover's tracks then differ
    by ``2 * 0.34 tan(c)`` m in height on the plateau: 12 cm at 10 deg.
    """

    angle_deg: float = 10.0
    """Ramp angle, deg."""
    cross_deg: float = 0.0
    """Cross-slope, deg (positive: the left side higher)."""
    length: float = 2.0
    """Length of the ramp along the path, m."""
    approach: float = 3.0
    """Distance from the front wheel axle at rest to the ramp's foot, m."""

    name = "slope"

    def __post_init__(self) -> None:
        check_range("slope", self.angle_deg, *SLOPE_RANGE, unit="deg")
        check_range("cross-slope", self.cross_deg, *CROSS_SLOPE_RANGE, unit="deg")
        check_range("ramp length", self.length, 0.5, 10.0, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")

    def extent(self) -> float:
        """The ramp and a plateau long enough for the whole rover."""
        return self.length + WHEELBASE + 3.0

    def surface(self, u: Array, y: Array) -> Array:
        """The class docstring's ``z(u, y)``."""
        t = math.tan(math.radians(self.cross_deg))
        b = np.clip(u / self.length, 0.0, 1.0)
        low = -math.copysign(HFIELD_HALF_WIDTH, self.cross_deg) if self.cross_deg else 0.0
        return np.clip(u, 0.0, self.length) * math.tan(math.radians(self.angle_deg)) + t * (y - low) * b

    def finish_x(self, front_axle_x: float) -> float:
        """Every wheel on the plateau."""
        return front_axle_x + self.approach + self.length + FINISH_MARGIN


ISO_8608_CLASSES: dict[str, tuple[float, float]] = {
    "A": (0.0, 32e-6),
    "B": (32e-6, 128e-6),
    "C": (128e-6, 512e-6),
    "D": (512e-6, 2048e-6),
}
"""ISO 8608 road classes: the range of the displacement PSD at ``n0 = 0.1`` cycles/m, ``Gd(n0)``, m^3."""
ISO_N0 = 0.1
"""ISO 8608's reference spatial frequency, cycles/m."""
ISO_BAND = (0.05, 2.83)
"""Spatial frequencies the road profile is built from, cycles/m: 20 m waves (longer ones only tilt a course of a few
metres) up to ISO 8608's upper limit 2.83 (0.35 m waves, about the wheel's diameter: a wheel bridges shorter ones)."""


@dataclass(frozen=True)
class RoadTerrain(_Heightfield):
    """A random road profile by ISO 8608, one realisation per side.

    ISO 8608 gives a road's displacement power spectral density over spatial
    frequency ``n`` (cycles/m) as

        Gd(n) = Gd(n0) (n / n0)^-2,   n0 = 0.1 cycles/m,

    and classes it by ``Gd(n0)``: A below 32, B 32-128, C 128-512, D 512-2048
    (10^-6 m^3; :data:`ISO_8608_CLASSES`). Each side's profile is the harmonic
    superposition of ``K`` bands of width ``dn`` over :data:`ISO_BAND`,

        z(u) = sum_k sqrt(2 Gd(n_k) dn) cos(2 pi n_k u + phi_k),   phi_k ~ U[0, 2 pi),

    whose variance is ``sum Gd(n_k) dn`` (the PSD's integral over the band: an RMS of
    about 1.4 cm at the top of class D, 3.5 mm at the top of class A). The left
    and right tracks (y = +/-0.34 m) get independent phases; across the path
    the surface is linear between them and constant outside. The patch fades in
    and out over its first and last 0.5 m (no edge to climb) and is lifted by
    its lowest point so that it lies on or above the ground plane.
    """

    gd_n0: float = 64e-6
    """The PSD at n0, ``Gd(n0)``, m^3 (class B's geometric middle by default)."""
    length: float = 6.0
    """Length of the rough patch, m."""
    approach: float = 1.0
    """Distance from the front wheel axle at rest to the start of the patch, m."""
    seed: int = 0
    """Seed of the phases."""

    name = "rough"
    bands = 200
    """Harmonic bands ``K`` over the band of frequencies."""

    def __post_init__(self) -> None:
        check_range("Gd(n0)", self.gd_n0, 0.0, ISO_8608_CLASSES["D"][1], unit="m^3")
        check_range("rough patch length", self.length, 1.0, 50.0, unit="m")
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        check_range("terrain seed", self.seed, 0, 2**31 - 1)

    @property
    def iso_class(self) -> str:
        """The ISO 8608 class of ``gd_n0``."""
        return next(k for k, (lo, hi) in ISO_8608_CLASSES.items() if self.gd_n0 < hi or k == "D")

    def extent(self) -> float:
        """The patch."""
        return self.length

    def profiles(self, u: Array) -> tuple[Array, Array]:
        """The left and right tracks' profiles at ``u`` before fading and lifting, m."""
        rng = np.random.default_rng(self.seed)
        lo, hi = ISO_BAND
        dn = (hi - lo) / self.bands
        n = lo + dn * (np.arange(self.bands) + 0.5)
        amp = np.sqrt(2.0 * self.gd_n0 * (n / ISO_N0) ** -2.0 * dn)
        phases = rng.uniform(0.0, 2.0 * math.pi, size=(2, self.bands))
        arg = 2.0 * math.pi * n[:, None] * np.ravel(u)[None, :]
        left = amp @ np.cos(arg + phases[0][:, None])
        right = amp @ np.cos(arg + phases[1][:, None])
        return left.reshape(np.shape(u)), right.reshape(np.shape(u))

    def surface(self, u: Array, y: Array) -> Array:
        """The tracks' profiles, linear across between them, faded and lifted (class docstring)."""
        uu = np.ravel(u)
        left, right = self.profiles(uu)
        fade = np.clip(np.minimum(uu, self.length - uu) / 0.5, 0.0, 1.0)
        low = min(float(left.min()), float(right.min()))
        left, right = (left - low) * fade, (right - low) * fade
        w = np.clip((np.asarray(y) + WHEEL_TRACK_HALF) / (2.0 * WHEEL_TRACK_HALF), 0.0, 1.0)
        return np.asarray(w * left[None, :] + (1.0 - w) * right[None, :])

    def finish_x(self, front_axle_x: float) -> float:
        """The end of the patch."""
        return front_axle_x + self.approach + self.length


@dataclass(frozen=True)
class Rock:
    """One rock: a smooth dome ``h cos^2(pi rho / 2)`` over the ellipse ``rho < 1`` of its length and width."""

    u: float
    """Centre's distance past the course start, m."""
    y: float
    """Centre's lateral position, m (+ left)."""
    height: float
    """Height, m."""
    length: float
    """Extent along the path, m."""
    width: float
    """Extent across the path, m."""


ROCK_HEIGHT_RANGE = (0.0, 0.3)
"""Allowed rock height, m."""


@dataclass(frozen=True)
class RocksTerrain(_Heightfield):
    """Discrete rocks on flat ground, each under the left wheels, the right ones, or across both.

    A rock is the dome of :class:`Rock`; the surface is the highest rock at each
    point. Rocks are given explicitly (the terrain protocol draws them), in
    course coordinates.
    """

    rocks: tuple[Rock, ...] = (Rock(0.5, WHEEL_TRACK_HALF, 0.1, 0.35, 0.35),)
    """The rocks."""
    approach: float = 3.0
    """Distance from the front wheel axle at rest to the course start, m."""

    name = "rocks"
    resolution = 0.03

    def __post_init__(self) -> None:
        check_range("approach", self.approach, *APPROACH_RANGE, unit="m")
        if not self.rocks:
            raise SettingsError("rocks terrain needs at least one rock")
        for r in self.rocks:
            check_range("rock height", r.height, *ROCK_HEIGHT_RANGE, unit="m")
            check_range("rock length", r.length, 0.1, 1.5, unit="m")
            check_range("rock width", r.width, 0.1, 2.0, unit="m")
            check_range("rock position", r.u, 0.0, 30.0, unit="m")
            check_range("rock lateral position", r.y, -HFIELD_HALF_WIDTH, HFIELD_HALF_WIDTH, unit="m")

    def extent(self) -> float:
        """Past the last rock by a wheelbase and a margin."""
        return max(r.u + r.length / 2 for r in self.rocks) + WHEELBASE + 1.0

    def surface(self, u: Array, y: Array) -> Array:
        """The highest dome at each point."""
        z = np.zeros(np.broadcast_shapes(np.shape(u), np.shape(y)))
        for r in self.rocks:
            rho = np.hypot((u - r.u) / (r.length / 2), (y - r.y) / (r.width / 2))
            z = np.maximum(z, np.where(rho < 1.0, r.height * np.cos(0.5 * math.pi * np.minimum(rho, 1.0)) ** 2, 0.0))
        return z

    def finish_x(self, front_axle_x: float) -> float:
        """Every wheel past the last rock."""
        return front_axle_x + self.approach + max(r.u + r.length / 2 for r in self.rocks) + FINISH_MARGIN
