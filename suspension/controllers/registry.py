"""Name-to-factory registry behind ``--controller``.

Factories import their heavy dependencies (torch, casadi, osqp) inside
themselves, so building ``pid`` never loads torch.

A controller may also register the files it reads (its YAML settings, a policy
and the policy's metadata): :func:`fingerprint` hashes their contents, so a
cache of finished episodes (``sweep --resume``) can tell a retuned controller
from the one that ran, without building it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from suspension.controllers.base import Controller


@dataclass(frozen=True)
class Entry:
    """A registered controller."""

    name: str
    factory: Callable[..., Controller]
    description: str
    sources: Callable[..., list[Path]] | None = None
    """The files the factory reads for the given options (``None``: it reads none)."""


_REGISTRY: dict[str, Entry] = {}


class UnknownControllerError(KeyError):
    """No controller is registered under that name."""

    def __str__(self) -> str:
        return str(self.args[0])


def register(
    name: str,
    factory: Callable[..., Controller],
    description: str,
    sources: Callable[..., list[Path]] | None = None,
) -> None:
    """Register ``factory`` under ``name`` (a name can be registered once).

    Args:
        name: The ``--controller`` name.
        factory: Builds the controller from keyword options.
        description: One line for ``--help``.
        sources: Called with the same options, the files the factory would read (settings, policy);
            ``None`` if it reads none. What :func:`fingerprint` hashes.
    """
    if name in _REGISTRY:
        raise ValueError(f"controller {name!r} is already registered")
    _REGISTRY[name] = Entry(name, factory, description, sources)


def available() -> list[str]:
    """Registered names, in registration order."""
    return list(_REGISTRY)


def describe() -> dict[str, str]:
    """Name to one-line description."""
    return {n: e.description for n, e in _REGISTRY.items()}


def _entry(name: str) -> Entry:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise UnknownControllerError(f"unknown controller {name!r}: choose one of {', '.join(available())}") from None


def sources(name: str, **kwargs: Any) -> list[Path]:
    """The files the controller ``name`` reads when built with ``kwargs`` (none if it registered none)."""
    entry = _entry(name)
    return [] if entry.sources is None else list(entry.sources(**kwargs))


def fingerprint(name: str, **kwargs: Any) -> list[list[str]]:
    """``[[file name, SHA-256 of its bytes], ...]`` of :func:`sources`: changes whenever a file it reads does.

    A file that cannot be read is recorded as ``"missing"`` (building the controller then fails with its own
    message). Names, not paths, are recorded, so the same files give the same fingerprint in any checkout.
    """
    out = []
    for path in sources(name, **kwargs):
        try:
            digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        except OSError:
            digest = "missing"
        out.append([Path(path).name, digest])
    return out


def make(name: str, **kwargs: Any) -> Controller:
    """Build the controller registered as ``name``."""
    return _entry(name).factory(**kwargs)
