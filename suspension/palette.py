"""One colour per controller in every figure (run's plots, the sweep, the floor's phases).

The four shipped controllers keep the colours matplotlib's default cycle gave
them in the order ``passive, pid, mpc, sac`` (red, the cycle's fourth, marks
failures: never a controller's colour), whatever order or subset a figure draws; any other label (a
policy file, a renamed run) takes the next unused colour of the rest.

A curve identical to an earlier one (pid and sac where the residual adds nothing; SAC, TD3 and DDPG runs
that never left their shared warm-up) would hide it: :func:`coinciding` finds such curves and
:func:`coincident_style` draws the second dashed and the third dotted in the dashes' gaps, over the first's
solid line, so every colour shows.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

T = TypeVar("T")

CONTROLLER_COLORS = {"passive": "#1f77b4", "pid": "#ff7f0e", "mpc": "#2ca02c", "sac": "#9467bd"}
"""The shipped controllers' colours (tab10 blue, orange, green, purple)."""
OTHER_COLORS = ("#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
"""For any other label, in turn (tab10's rest, red left out)."""


def controller_name(label: str) -> str:
    """The controller a label names: its first word (``"pid, seed 0"`` and ``"sac: runs/x.zip"`` give pid, sac)."""
    return re.split(r"[\s,:(]", label.strip(), maxsplit=1)[0]


def colors(labels: Sequence[str]) -> list[str]:
    """A colour per label: a shipped controller's own, else (or when taken already) the next of the rest."""
    out: list[str] = []
    k = 0
    for label in labels:
        color = CONTROLLER_COLORS.get(controller_name(label))
        if color is None or color in out:
            color = OTHER_COLORS[k % len(OTHER_COLORS)]
            k += 1
        out.append(color)
    return out


COINCIDENT_STYLES: tuple[tuple[float, tuple[float, float]], ...] = ((0, (5, 3)), (3, (1.5, 6.5)))
"""The line styles of the second and third of identical curves: dashed, then dotted in the dashes' gaps.

Both patterns repeat every 8 points: the dashes cover 0-5 of each period, the dots 5-6.5, and the first
curve's solid line shows at 6.5-8 (at the same line width: matplotlib scales dashes by it)."""


def coincident_style(rank: int) -> Any:
    """The line style of the ``rank``-th of identical curves: 0 (the first) solid, then :data:`COINCIDENT_STYLES`.

    Past the third the styles repeat (the legend's "coincides with" still says which curves are one).
    """
    if rank < 0:
        raise ValueError(f"rank={rank} is out of range: at least 0")
    return "-" if rank == 0 else COINCIDENT_STYLES[(rank - 1) % len(COINCIDENT_STYLES)]


def coincident_note(twin: str, rank: int) -> str:
    """The legend's note on the ``rank``-th (at least 1) of identical curves, e.g. `` (coincides with pid: dashed)``."""
    if rank < 1:
        raise ValueError(f"rank={rank} is out of range: at least 1 (the first curve has no note)")
    return f" (coincides with {twin}: {'dashed' if rank % 2 else 'dotted'})"


def coinciding(curves: Sequence[T], same: Callable[[T, T], bool]) -> list[tuple[int | None, int]]:
    """For each curve, the first earlier one it equals (None: none) and its rank among those equal to it.

    Args:
        curves: The curves, in drawing order.
        same: Whether two curves draw the same line.

    Returns:
        ``(first, rank)`` per curve: ``first`` the index of the first equal curve, ``rank`` 0 for that first
        one and 1, 2, ... for each later copy (the argument of :func:`coincident_style`).
    """
    out: list[tuple[int | None, int]] = []
    for j, curve in enumerate(curves):
        first = next((i for i in range(j) if out[i][0] is None and same(curves[i], curve)), None)
        out.append((first, 0 if first is None else sum(1 for f, _ in out if f == first) + 1))
    return out
