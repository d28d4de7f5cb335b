"""Plots in the paper's style: pitch, forward speed and link angles against time.

Each figure shows the first episode of every controller on one set of axes,
so passive and active runs compare at a glance. matplotlib is imported here
only, with the non-interactive Agg backend.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from suspension.evaluation.harness import ControllerResult
from suspension.evaluation.metrics import PITCH_LIMIT_DEG
from suspension.task.scenario import Scenario


def _png(fig: plt.Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def _title(scenario: Scenario) -> str:
    return f"{scenario.step_height * 100:.0f} cm step at {scenario.speed:.2f} m/s, IMU {scenario.imu_noise}"


def pitch_png(results: Sequence[ControllerResult], scenario: Scenario) -> bytes:
    """Chassis pitch (truth) against time, a line per controller."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for r in results:
        tr = r.episodes[0].trace
        peak = r.episodes[0].metrics["peak_pitch_deg"]
        ax.plot(tr["t"], np.degrees(tr["pitch_true"]), label=f"{r.controller} (peak {peak:.1f} deg)")
    for lim in (PITCH_LIMIT_DEG, -PITCH_LIMIT_DEG):
        ax.axhline(lim, color="grey", lw=0.8, ls=":")
    ax.set(xlabel="time (s)", ylabel="pitch (deg, nose up +)", title=f"Chassis pitch: {_title(scenario)}")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    return _png(fig)


def speed_png(results: Sequence[ControllerResult], scenario: Scenario) -> bytes:
    """Forward speed against time, a line per controller."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for r in results:
        tr = r.episodes[0].trace
        ax.plot(tr["t"], tr["speed"], label=r.controller)
    ax.axhline(scenario.speed, color="grey", lw=0.8, ls=":", label="commanded")
    ax.axhline(0.0, color="black", lw=0.5)
    ax.set(xlabel="time (s)", ylabel="forward speed (m/s)", title=f"Travel velocity: {_title(scenario)}")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return _png(fig)


def links_png(results: Sequence[ControllerResult], scenario: Scenario) -> bytes:
    """Measured control-link angles against time, a panel per controller."""
    n = max(1, len(results))
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.2 * n + 0.6), sharex=True, squeeze=False)
    names = (("link_rl", "rear left"), ("link_rr", "rear right"), ("link_fl", "front left"), ("link_fr", "front right"))
    for ax, r in zip(axes[:, 0], results, strict=False):
        tr = r.episodes[0].trace
        for key, label in names:
            ax.plot(tr["t"], np.degrees(tr[key]), label=label)
        ax.set_ylim(-40, 40)
        ax.set_ylabel(f"{r.controller}\nangle (deg)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper left", fontsize=7, ncol=4)
    axes[0, 0].set_title(f"Control-link angles: {_title(scenario)}")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return _png(fig)


def sweep_png(xs: Sequence[float], series: dict[str, Sequence[float]], xlabel: str, ylabel: str, title: str) -> bytes:
    """A generic line plot (used by benchmarks): one line per series."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, ys in series.items():
        ax.plot(xs, [y if math.isfinite(y) else np.nan for y in ys], marker="o", label=name)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)
