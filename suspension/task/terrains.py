"""The terrain registry and the terrain families' ranges: one place for every terrain a scenario can name.

A registered terrain is a name -> a factory of :mod:`suspension.sim.terrain`
objects. Adding one is one class in :mod:`suspension.sim.terrain` (or anywhere)
and one :func:`register` call; the scenario, the CLI's choices and every table's
caption read the registry. A terrain built from a scenario reads the
scenario's ``step_height``, ``roughness`` and ``approach`` and, where a
protocol drew them, the family's parameters (``Scenario.terrain_params``).

>>> from suspension.task.terrains import available
>>> available()
['step', 'drop', 'asymmetric-step', 'steps', 'rough', 'flat', 'ditch', 'slope', 'rocks']

**Families and their ranges** (what ``--protocol terrain`` draws, per episode
seed, each parameter uniform on its range unless said; :data:`FAMILIES`):

* ``flat``: nothing (the zero case: every floor is 0, every pitch is noise).
* ``step``: up 20-35 cm (the paper's 32 cm and the mechanism's floor's range:
  above about 35 cm the floor passes 17 deg); the face's yaw and edge as the
  field protocol draws them (+/-10 deg, 0-50 mm).
* ``drop``: down 20-35 cm (the same heights the other way: the bogie-overturn case).
* ``asymmetric-step``: 10-25 cm under the left or the right wheels (either side
  with equal odds): a roll disturbance of up to 20 deg across the 0.68 m track,
  where no posture of a single side keeps the chassis level above about 25 cm.
* ``ditch``: a gap 0.2-0.6 m wide, 10-30 cm deep across the path. With 0.15 m
  wheels a ditch under 0.3 m is bridged (no wheel reaches its floor: the centre
  dips at most 15 cm); wider ones drop each wheel to the floor and it climbs
  out a step of the depth (:class:`~suspension.sim.terrain.DitchTerrain`).
  Under 0.6 m, no two wheels of one side are in it at once (they are 0.68 m apart).
* ``steps``: 2-4 faces, each up or down by up to 10-25 cm (the sequence seeded
  by the episode seed), 1.6-3 m apart (more than the wheelbase).
* ``slope``: a ramp of 5-20 deg over 1.5-3 m to a plateau, with a cross-slope
  of -10..10 deg (20 deg is about the steepest grade a six-wheeled rover of this
  class is driven up at walking pace; 10 deg across tilts the track by 12 cm).
* ``rough``: an ISO 8608 road profile per side, class A-D with equal odds and
  ``Gd(n0)`` log-uniform within the class (A from 8e-6 m^3), over 6 m
  (:class:`~suspension.sim.heightfields.RoadTerrain` states the PSD).
* ``rocks``: 2-5 rocks 5-20 cm high, 25-50 cm long, 1-2 m apart, each under the
  left wheels, the right ones, or across both (a ridge 1.0-1.4 m wide) with
  equal odds.

The draws come from their own generator (``SeedSequence([seed, TERRAIN_STREAM])``,
see :mod:`suspension.task.protocol`), so the field protocol's world draws are
untouched by them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from suspension.settings import check_choice
from suspension.sim.heightfields import ISO_8608_CLASSES, RoadTerrain, Rock, RocksTerrain, RoughTerrain, SlopeTerrain
from suspension.sim.terrain import (
    WHEEL_TRACK_HALF,
    AsymmetricStepTerrain,
    DitchTerrain,
    DropTerrain,
    FlatTerrain,
    StepsTerrain,
    StepTerrain,
    Terrain,
)


class TerrainFields(Protocol):
    """What a terrain's factory and caption read of a scenario (a :class:`~suspension.task.scenario.Scenario`).

    Named here rather than imported: the scenario looks its terrain up in this registry, so the registry
    taking the scenario's type would tie the two modules into a circle.
    """

    @property
    def step_height(self) -> float:
        """Step height (a drop's, a ditch's depth), m."""
        ...

    @property
    def roughness(self) -> float:
        """RMS height of rough ground, m."""
        ...

    @property
    def approach(self) -> float:
        """Distance from the front axle at rest to the terrain's feature, m."""
        ...

    @property
    def face_yaw_deg(self) -> float:
        """The step face's yaw to the path, deg."""
        ...

    @property
    def edge_radius(self) -> float:
        """Rounding radius of the step's top edge, m."""
        ...

    @property
    def terrain_params(self) -> tuple[tuple[str, Any], ...]:
        """A family's drawn parameters, ``(name, value)`` pairs."""
        ...


@dataclass(frozen=True)
class TerrainEntry:
    """A registered terrain."""

    name: str
    """Registry name (``Scenario.terrain``, ``--scenario``)."""
    build: Callable[[TerrainFields, int], Terrain]
    """Factory: the scenario and the episode seed -> the terrain (seeded kinds draw theirs from the seed)."""
    caption: Callable[[TerrainFields], str]
    """One phrase for a table's caption, e.g. ``step 0.320 m``."""
    description: str
    """One line for ``--help``."""
    uses_height: bool = True
    """Whether the scenario's ``step_height`` shapes this terrain (``rough`` uses ``roughness``)."""
    shapes_face: bool = False
    """Whether the scenario's ``face_yaw_deg`` and ``edge_radius`` shape this terrain's face (others refuse them)."""


_REGISTRY: dict[str, TerrainEntry] = {}


def register(entry: TerrainEntry) -> None:
    """Register a terrain (a name can be registered once)."""
    if entry.name in _REGISTRY:
        raise ValueError(f"terrain {entry.name!r} is already registered")
    _REGISTRY[entry.name] = entry


def available() -> list[str]:
    """Registered terrain names, in registration order."""
    return list(_REGISTRY)


def get(name: str) -> TerrainEntry:
    """The entry registered as ``name`` (a :class:`~suspension.settings.SettingsError` naming the choices if none)."""
    check_choice("terrain", name, _REGISTRY)
    return _REGISTRY[name]


def _p(s: TerrainFields) -> dict[str, Any]:
    """The scenario's drawn terrain parameters as a dict (empty when none were drawn)."""
    return dict(s.terrain_params)


register(
    TerrainEntry(
        "step",
        lambda s, seed: StepTerrain(
            height=s.step_height, approach=s.approach, yaw_deg=s.face_yaw_deg, edge_radius=s.edge_radius
        ),
        lambda s: f"step {s.step_height:.3f} m",
        "the paper's step up with a vertical face across the path",
        shapes_face=True,
    )
)
register(
    TerrainEntry(
        "drop",
        lambda s, seed: DropTerrain(height=s.step_height, approach=s.approach),
        lambda s: f"drop {s.step_height:.3f} m",
        "a step down off a platform (the bogie-overturn case)",
    )
)
register(
    TerrainEntry(
        "asymmetric-step",
        lambda s, seed: AsymmetricStepTerrain(
            height=s.step_height, approach=s.approach, side=_p(s).get("side", "left")
        ),
        lambda s: f"asymmetric step {s.step_height:.3f} m ({_p(s).get('side', 'left')} wheels)",
        "a step under the left (or the drawn side's) wheels only (rolls the chassis)",
    )
)
register(
    TerrainEntry(
        "steps",
        lambda s, seed: StepsTerrain(
            max_height=s.step_height, approach=s.approach, seed=seed, count=int(_p(s).get("count", 4))
        ),
        lambda s: f"steps up to {s.step_height:.3f} m",
        "a seeded sequence of steps up and down",
    )
)
register(
    TerrainEntry(
        "rough",
        lambda s, seed: (
            RoadTerrain(gd_n0=float(_p(s)["gd_n0"]), approach=s.approach, seed=seed)
            if "gd_n0" in _p(s)
            else RoughTerrain(roughness=s.roughness, approach=min(s.approach, 1.0), seed=seed)
        ),
        lambda s: (
            f"rough road ISO 8608 class {RoadTerrain(gd_n0=float(_p(s)['gd_n0'])).iso_class}"
            if "gd_n0" in _p(s)
            else f"rough ground {s.roughness:.3f} m RMS"
        ),
        "seeded rough ground: a heightfield of --roughness RMS, or (drawn by --protocol terrain) an ISO 8608 road",
        uses_height=False,
    )
)
register(
    TerrainEntry(
        "flat",
        lambda s, seed: FlatTerrain(approach=s.approach),
        lambda s: "flat ground",
        "flat ground (the zero case)",
        uses_height=False,
    )
)
register(
    TerrainEntry(
        "ditch",
        lambda s, seed: DitchTerrain(width=float(_p(s).get("width", 0.4)), depth=s.step_height, approach=s.approach),
        lambda s: f"ditch {float(_p(s).get('width', 0.4)):.2f} m wide, {s.step_height:.3f} m deep",
        "a ditch across the path (--step-height deep, 0.4 m wide unless drawn)",
    )
)
register(
    TerrainEntry(
        "slope",
        lambda s, seed: SlopeTerrain(
            angle_deg=float(_p(s).get("angle_deg", 15.0)),
            cross_deg=float(_p(s).get("cross_deg", 0.0)),
            length=float(_p(s).get("length", 2.0)),
            approach=s.approach,
        ),
        lambda s: (
            f"slope {float(_p(s).get('angle_deg', 15.0)):.1f} deg, cross {float(_p(s).get('cross_deg', 0.0)):+.1f} deg"
        ),
        "a ramp to a plateau with a cross-slope (15 deg, none across, unless drawn)",
        uses_height=False,
    )
)
register(
    TerrainEntry(
        "rocks",
        lambda s, seed: RocksTerrain(
            rocks=tuple(Rock(*r) for r in _p(s)["rocks"]) if "rocks" in _p(s) else _default_rocks(),
            approach=s.approach,
        ),
        lambda s: f"rocks ({len(_p(s).get('rocks', _default_rocks()))})",
        "discrete rocks under one side or both (three rocks of 8-15 cm unless drawn)",
        uses_height=False,
    )
)


def _default_rocks() -> tuple[Rock, ...]:
    """Three rocks: 15 cm under the left wheels, 10 cm under the right, an 8 cm ridge across both."""
    t = WHEEL_TRACK_HALF
    return (Rock(0.5, t, 0.15, 0.4, 0.35), Rock(2.0, -t, 0.10, 0.3, 0.3), Rock(3.5, 0.0, 0.08, 0.3, 1.2))


# ----------------------------------------------------------------------------- the families' draws
FamilyParams = dict[str, Any]
"""A family's drawn parameters: ``height`` (-> ``Scenario.step_height``) and the rest (-> ``terrain_params``)."""


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(lo + rng.random() * (hi - lo))


def _draw_flat(rng: np.random.Generator) -> FamilyParams:
    return {}


def _draw_step(rng: np.random.Generator) -> FamilyParams:
    return {"height": _u(rng, 0.20, 0.35)}


def _draw_asymmetric(rng: np.random.Generator) -> FamilyParams:
    height = _u(rng, 0.10, 0.25)
    return {"height": height, "side": "left" if rng.random() < 0.5 else "right"}


def _draw_ditch(rng: np.random.Generator) -> FamilyParams:
    width = _u(rng, 0.2, 0.6)
    return {"height": _u(rng, 0.10, 0.30), "width": width}


def _draw_steps(rng: np.random.Generator) -> FamilyParams:
    count = int(rng.integers(2, 5))
    return {"height": _u(rng, 0.10, 0.25), "count": count}


def _draw_slope(rng: np.random.Generator) -> FamilyParams:
    angle = _u(rng, 5.0, 20.0)
    cross = _u(rng, -10.0, 10.0)
    return {"angle_deg": angle, "cross_deg": cross, "length": _u(rng, 1.5, 3.0)}


def _draw_rough(rng: np.random.Generator) -> FamilyParams:
    name = "ABCD"[int(rng.integers(4))]
    lo, hi = ISO_8608_CLASSES[name]
    lo = max(lo, 8e-6)  # class A has no lower bound: a road smoother than 8e-6 m^3 is flat ground here
    return {"gd_n0": float(math.exp(_u(rng, math.log(lo), math.log(hi))))}


def _draw_rocks(rng: np.random.Generator) -> FamilyParams:
    rocks = []
    u = _u(rng, 0.2, 0.6)
    for _ in range(int(rng.integers(2, 6))):
        side = int(rng.integers(3))  # 0 left, 1 right, 2 across both tracks
        height, length = _u(rng, 0.05, 0.20), _u(rng, 0.25, 0.50)
        if side == 2:
            y, width = _u(rng, -0.1, 0.1), _u(rng, 1.0, 1.4)
        else:
            y, width = (1.0 if side == 0 else -1.0) * WHEEL_TRACK_HALF + _u(rng, -0.05, 0.05), _u(rng, 0.25, 0.45)
        rocks.append((u, y, height, length, width))
        u += _u(rng, 1.0, 2.0)
    return {"rocks": tuple(rocks)}


FAMILIES: dict[str, Callable[[np.random.Generator], FamilyParams]] = {
    "flat": _draw_flat,
    "step": _draw_step,
    "drop": _draw_step,
    "asymmetric-step": _draw_asymmetric,
    "ditch": _draw_ditch,
    "steps": _draw_steps,
    "slope": _draw_slope,
    "rough": _draw_rough,
    "rocks": _draw_rocks,
}
"""Each terrain family's draw from a generator (the module docstring's ranges), in the terrain protocol's order."""


def draw_family(name: str, rng: np.random.Generator) -> tuple[float, tuple[tuple[str, Any], ...]]:
    """One world of family ``name``: its step height (0 where the family has none) and its other parameters.

    Args:
        name: A family of :data:`FAMILIES`.
        rng: The generator the draws come from (the terrain protocol seeds it per episode).

    Returns:
        ``(step_height, terrain_params)``, the two scenario fields the family sets.
    """
    check_choice("terrain family", name, FAMILIES)
    params = FAMILIES[name](rng)
    height = float(params.pop("height", 0.0))
    return height, tuple(sorted(params.items()))
