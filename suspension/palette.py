"""One colour per controller in every figure (run's plots, the sweep, the floor's phases).

The four shipped controllers keep the colours matplotlib's default cycle gave
them in the order ``passive, pid, mpc, sac`` (red, the cycle's fourth, marks
failures: never a controller's colour), whatever order or subset a figure draws; any other label (a
policy file, a renamed run) takes the next unused colour of the rest.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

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
