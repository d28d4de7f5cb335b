"""Figures of the floor: against the link range, and an episode's pitch against it along the climb.

matplotlib is imported here only, with the non-interactive Agg backend.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from suspension import palette
from suspension.analysis.floor import Mechanism
from suspension.analysis.floor_phases import PHASES, floor_along

PAPER_SAC_DEG = 10.73
"""The seed paper's peak pitch for SAC on the 32 cm step, deg."""


def _png(fig: plt.Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def floor_vs_link_png(curves: Mapping[float, Sequence[tuple[float, float]]], target_deg: float | None = None) -> bytes:
    """The floor against the link limit, a line per step height.

    Args:
        curves: Step height (m) to ``(link limit deg, floor deg)`` points.
        target_deg: A pitch to mark (default: the paper's SAC result).
    """
    target = PAPER_SAC_DEG if target_deg is None else target_deg
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for h, pts in sorted(curves.items()):
        pts = sorted(pts)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", ms=3, label=f"{h * 100:.0f} cm step")
    ax.axhline(target, color="k", ls="--", lw=1)
    ax.text(ax.get_xlim()[0], target, f" {target:.2f} deg (paper, SAC, 32 cm)", va="bottom", fontsize=8)
    ax.axvline(37.0, color="0.5", ls=":", lw=1)
    ax.text(37.0, ax.get_ylim()[1], " shipped +/-37 deg", va="top", fontsize=8, color="0.4")
    ax.set_xlabel("control-link limit, +/- deg")
    ax.set_ylabel("floor on peak |pitch|, deg")
    ax.set_title("Quasi-static floor (every wheel on its surface) against link range")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def phases_png(
    traces: Mapping[str, Mapping[str, NDArray[np.float64]]],
    face_x: float,
    step_height: float,
    mechanism: Mechanism | None = None,
) -> bytes:
    """Each trace's |pitch| and the floor at the same moment, against the phase's wheel's x.

    One panel per wheel's climb (and the stretch before it), a line per
    controller; the floor at each controller's own wheel positions is dashed.

    Args:
        traces: Label (controller, seed) to trace (rad, m, s).
        face_x: World x of the face, m.
        step_height: Step height, m.
        mechanism: The rover's mechanism (default: the shipped one).
    """
    fig, axes = plt.subplots(1, 3, figsize=(12, 4), sharey=True)
    colours = palette.colors(list(traces))  # the controllers' colours of every other figure
    seen: dict[str, NDArray[np.float64]] = {}
    for col, (label, tr) in zip(colours, traces.items(), strict=True):
        phase, floor, xw = floor_along(dict(tr), face_x, step_height, mechanism)
        pitch = np.degrees(np.abs(np.asarray(tr["pitch_true"], float)))
        # A trace identical to an earlier one (pid and sac can be) is dotted, so neither hides the other.
        twin = next((k for k, v in seen.items() if np.array_equal(v, pitch, equal_nan=True)), None)
        seen[label] = pitch
        style = (0, (1.5, 1.5)) if twin else "-"
        if twin:
            label = f"{label} (coincides with {twin}: dotted)"
        labelled = False
        for w, ax in enumerate(axes):
            sel = (phase == 2 * w) | (phase == 2 * w + 1)
            if not np.any(sel):
                continue
            order = np.argsort(xw[sel])
            ax.plot(xw[sel][order], pitch[sel][order], color=col, lw=1.2, ls=style, label=None if labelled else label)
            labelled = True
            ax.plot(xw[sel][order], floor[sel][order], color=col, lw=0.9, ls="--")
    for w, ax in enumerate(axes):
        name = PHASES[2 * w + 1]
        ax.axvline(-0.15 if mechanism is None else -mechanism.wheel_radius, color="0.6", lw=0.8, ls=":")
        ax.set_title(f"{name} wheel: approach and climb")
        ax.set_xlabel(f"{name} wheel centre x from the face, m")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("|pitch| (solid) and floor (dashed), deg")
    fig.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.06, 0.84))
    fig.suptitle(f"Where each controller loses to the floor: {step_height * 100:.0f} cm step")
    fig.tight_layout()
    return _png(fig)
