"""The terrain registry: a scenario's ``terrain`` name -> a factory of :mod:`suspension.sim.terrain` objects.

Adding a terrain is one class in :mod:`suspension.sim.terrain` (or anywhere) and
one :func:`register` call; the scenario, the CLI's choices and every table's
caption read the registry.

>>> from suspension.task.terrains import available
>>> available()
['step', 'drop', 'asymmetric-step', 'steps', 'rough']
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from suspension.settings import check_choice
from suspension.sim.terrain import (
    AsymmetricStepTerrain,
    DropTerrain,
    RoughTerrain,
    StepsTerrain,
    StepTerrain,
    Terrain,
)

if TYPE_CHECKING:
    from suspension.task.scenario import Scenario


@dataclass(frozen=True)
class TerrainEntry:
    """A registered terrain."""

    name: str
    """Registry name (``Scenario.terrain``, ``--scenario``)."""
    build: Callable[[Scenario, int], Terrain]
    """Factory: the scenario and the episode seed -> the terrain (seeded kinds draw theirs from the seed)."""
    caption: Callable[[Scenario], str]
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
        lambda s, seed: AsymmetricStepTerrain(height=s.step_height, approach=s.approach),
        lambda s: f"asymmetric step {s.step_height:.3f} m (left wheels)",
        "a step under the left wheels only (rolls the chassis)",
    )
)
register(
    TerrainEntry(
        "steps",
        lambda s, seed: StepsTerrain(max_height=s.step_height, approach=s.approach, seed=seed),
        lambda s: f"steps up to {s.step_height:.3f} m",
        "a seeded sequence of steps up and down",
    )
)
register(
    TerrainEntry(
        "rough",
        lambda s, seed: RoughTerrain(roughness=s.roughness, approach=min(s.approach, 1.0), seed=seed),
        lambda s: f"rough ground {s.roughness:.3f} m RMS",
        "a seeded heightfield of the given RMS roughness",
        uses_height=False,
    )
)
