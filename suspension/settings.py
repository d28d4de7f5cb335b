"""Frozen-dataclass settings and their YAML loader.

Every tunable in the project lives in a frozen dataclass whose fields carry a
docstring and whose ``__post_init__`` validates them. YAML files are loaded into
those dataclasses with :func:`from_mapping`: an unknown key is an error, values
are never evaluated, and nested dataclasses are built recursively.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class SettingsError(ValueError):
    """A setting is unknown, of the wrong type or out of its allowed range."""


def check_range(name: str, value: float, lo: float, hi: float, *, unit: str = "") -> None:
    """Raise :class:`SettingsError` unless ``lo <= value <= hi`` (and finite).

    Args:
        name: The setting's name, used in the message.
        value: The value to check.
        lo: Smallest allowed value.
        hi: Largest allowed value.
        unit: Unit appended to the numbers in the message.
    """
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not lo <= value <= hi:
        u = f" {unit}" if unit else ""
        raise SettingsError(f"{name}={value!r} is out of range: allowed {_bound(lo)} to {_bound(hi)}{u}")


def _bound(x: float) -> str:
    # A whole-number bound in full (a seed's 2147483647, not 2.14748e+09); others as %g.
    return str(x) if isinstance(x, int) else f"{x:g}"


def check_choice(name: str, value: object, choices: typing.Iterable[object]) -> None:
    """Raise :class:`SettingsError` unless ``value`` is one of ``choices``."""
    choices = list(choices)
    if value not in choices:
        listed = ", ".join(str(c) for c in choices)
        raise SettingsError(f"{name}={value!r} is not valid: choose one of {listed}")


def from_mapping(cls: type[T], data: Mapping[str, Any], *, where: str = "") -> T:
    """Build dataclass ``cls`` from a mapping, refusing unknown keys.

    Args:
        cls: A dataclass type.
        data: Field values; nested mappings become nested dataclasses.
        where: Prefix for error messages (the file or parent key).

    Returns:
        The constructed (and therefore validated) dataclass instance.
    """
    if not isinstance(data, Mapping):
        raise SettingsError(f"{where or cls.__name__}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise SettingsError(
            f"{where or cls.__name__}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(fields))}"
        )
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        hint = hints[key]
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            value = from_mapping(hint, value, where=f"{where}.{key}" if where else key)  # type: ignore[arg-type]
        elif typing.get_origin(hint) is tuple and isinstance(value, list):
            value = tuple(value)
        kwargs[key] = value
    return cls(**kwargs)


def load_yaml(cls: type[T], path: str | Path) -> T:
    """Load a YAML file into dataclass ``cls`` (safe loader, unknown keys refused)."""
    path = Path(path)
    with path.open() as fh:
        data = yaml.safe_load(fh) or {}
    return from_mapping(cls, data, where=str(path))


def to_dict(obj: object) -> dict[str, Any]:
    """A dataclass as a plain, JSON-friendly dict (tuples become lists)."""

    def conv(v: Any) -> Any:
        if isinstance(v, tuple):
            return [conv(x) for x in v]
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        return v

    return conv(dataclasses.asdict(obj))  # type: ignore[call-overload, no-any-return]
