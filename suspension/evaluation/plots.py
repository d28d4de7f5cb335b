"""Plots in the paper's style: pitch, forward speed and link angles over a traversal.

Every episode of every controller is shown. Episodes are put on a common time
axis, the time since the front wheels reached the (first) face,

    tau = t - t_face,    t_face = first t with x_front_axle >= x_face - r_wheel,

so seeds whose run-up took a few control steps longer line up at the moment
that matters; on terrain without a face (rough ground), or when an episode
never reached it, ``tau`` is the time since the start. Time rather than axle
position, so that a stall shows as a long flat line instead of a point. Per
controller, over the span where all its episodes are still running, a bold
line is the mean over seeds and the shade their min-max range; beyond it
each episode continues as a thin line. Failed episodes are drawn in full as
thin lines, each ending in a red marker for its outcome.

The ``*_figure`` functions return the matplotlib Figure (for tests and
notebooks); the ``*_png`` functions encode it. matplotlib is imported here
only, with the non-interactive Agg backend.
"""

from __future__ import annotations

import io
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from suspension import palette
from suspension.controllers.base import LINK_LIMIT
from suspension.evaluation.harness import ControllerResult, Episode
from suspension.evaluation.metrics import PITCH_LIMIT_DEG
from suspension.sim.scene import WHEEL_RADIUS, front_axle_x
from suspension.task.scenario import Scenario

Array = np.ndarray

LINK_LIMIT_DEG = math.degrees(LINK_LIMIT)
"""The control links' joint range about the rest pose, deg (rover.xml: range -37 37)."""

FAIL_COLOR = "red"
FAIL_MARKERS = {"stalled": "x", "timeout": "x", "failed": "x", "flipped": "v", "overturned": "s"}
"""Marker at the end of a failed episode, by outcome."""

RUN_UP_SHOWN = 1.0
"""Seconds of the flat run-up shown before the face (the rest is level driving)."""

LEGEND_KEY = (
    "solid: mean of the crossed seeds, shade: their min-max,\n"
    "thin: a crossed seed beyond the shortest; dashed: a failed seed"
)
"""How to read the per-controller lines (the legend's title)."""

LINK_SIGN = (
    "Sign: + turns a link about +y (the rover's left), swinging its lower end rearward; "
    "with the other link at rest,\n+ on a front link lifts the front wheel towards the chassis, "
    "+ on a rear link lifts the middle wheel and lowers the front."
)
"""The link-angle sign convention (rover.xml hinge axes; checked against suspension.sim.kinematics in the tests)."""


def outcome(metrics: Mapping[str, Any]) -> str:
    """An episode's outcome: ``metrics["outcome"]`` when recorded, else derived from the flags."""
    got = metrics.get("outcome")
    if got is not None:
        return str(got)
    if metrics["success"]:
        return "crossed"
    if metrics.get("flipped"):
        return "flipped"
    if metrics.get("overturned"):
        return "overturned"
    return "failed"


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def _title(scenario: Scenario) -> str:
    rover = "" if scenario.rover == "fivebar" else f", {scenario.rover}"
    return (
        f"{scenario.caption()} at {scenario.speed:.2f} m/s, "
        f"friction {scenario.friction:g}, IMU {scenario.imu_noise}{rover}"
    )


def _seeds(results: Sequence[ControllerResult]) -> str:
    seeds = sorted({e.seed for r in results for e in r.episodes})
    if not seeds:
        return "no seeds"
    if seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 1:
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seed " + ", ".join(map(str, seeds)) if len(seeds) == 1 else "seeds " + ", ".join(map(str, seeds))


def face_index(ep: Episode, scenario: Scenario) -> int | None:
    """Trace index at which the front wheels reached the first face (``None``: no face, or never reached)."""
    faces = scenario.build_terrain(ep.seed).faces(front_axle_x())
    if not faces:
        return None
    hit = np.flatnonzero(ep.trace["front_axle_x"] >= faces[0].x - WHEEL_RADIUS)
    return int(hit[0]) if len(hit) else None


@dataclass(frozen=True)
class _Axis:
    """The common time axis of a figure."""

    origin: dict[int, int]
    """Per episode (``id``), the trace index taken as time zero."""
    label: str
    """The x-axis label."""
    face: bool
    """Whether zero is the face contact (else the start)."""

    def x(self, ep: Episode) -> Array:
        t = ep.trace["t"]
        return np.asarray(t - t[self.origin[id(ep)]])


def _axis(results: Sequence[ControllerResult], scenario: Scenario) -> _Axis:
    eps = [e for r in results for e in r.episodes]
    idx = {id(e): face_index(e, scenario) for e in eps}
    reached = {k: i for k, i in idx.items() if i is not None}
    if eps and len(reached) == len(idx):
        return _Axis(reached, "time since the front wheels reached the face (s)", True)
    return _Axis({id(e): 0 for e in eps}, "time since the start (s)", False)


def _controller_label(r: ControllerResult, metric: str, name: str, unit: str, fmt: str = ".1f") -> str:
    n = len(r.episodes)
    ok = sum(outcome(e.metrics) == "crossed" for e in r.episodes)
    vals = np.array([float(e.metrics[metric]) for e in r.episodes], dtype=float)
    vals = vals[np.isfinite(vals)]
    seeds = f"{n} seed" + ("s" if n != 1 else "")
    head = f"{r.controller}, {seeds}: {ok}/{n} crossed"
    if not len(vals):
        return head
    if len(vals) == 1 or vals.min() == vals.max():
        return f"{head}, {name} {vals.mean():{fmt}} {unit}"
    return f"{head}, {name} {vals.mean():{fmt}} {unit} (range {vals.min():{fmt}} to {vals.max():{fmt}})"


COINCIDENT_LS = palette.COINCIDENT_STYLES[0]
"""The mean line of a controller whose every episode draws the same curve as an earlier one's (dashed, so both
colours show)."""


def _coincides(results: Sequence[ControllerResult], y_of: Any) -> list[str | None]:
    """For each result, the earlier one whose every episode (seed, outcome, curve) is the same, or ``None``.

    pid and sac, for one, can drive identical episodes (the residual policy adds nothing on a world); drawn
    alike, the later line would hide the earlier one.
    """

    def same(a: ControllerResult, b: ControllerResult) -> bool:
        return len(a.episodes) == len(b.episodes) and all(
            ea.seed == eb.seed
            and outcome(ea.metrics) == outcome(eb.metrics)
            and np.array_equal(np.asarray(y_of(ea), float), np.asarray(y_of(eb), float), equal_nan=True)
            for ea, eb in zip(a.episodes, b.episodes, strict=True)
        )

    return [next((results[i].controller for i in range(j) if same(results[i], r)), None) for j, r in enumerate(results)]


def _draw_episodes(
    ax: Any, r: ControllerResult, axis: _Axis, y_of: Any, color: str, label: str, ls: Any = "-"
) -> list[Episode]:
    """One controller: mean and min-max shade of its crossed episodes, each failed one dashed.

    ``ls`` is the mean line's style (:data:`COINCIDENT_LS` for a curve an earlier controller already drew).
    Returns the failed episodes (their ends carry a red marker).
    """
    failed = [e for e in r.episodes if outcome(e.metrics) != "crossed"]
    good = [e for e in r.episodes if outcome(e.metrics) == "crossed"]
    labelled = False
    if good:
        ys = [np.asarray(y_of(e), dtype=float) for e in good]
        k = [axis.origin[id(e)] for e in good]
        lo_j = max(-ki for ki in k)
        hi_j = min(len(y) - 1 - ki for y, ki in zip(ys, k, strict=True))
        xc = axis.x(good[0])[k[0] + lo_j : k[0] + hi_j + 1]
        stack = np.stack([y[ki + lo_j : ki + hi_j + 1] for y, ki in zip(ys, k, strict=True)])
        ax.plot(xc, stack.mean(axis=0), color=color, lw=1.8, ls=ls, label=label)
        labelled = True
        if len(good) > 1:
            ax.fill_between(xc, stack.min(axis=0), stack.max(axis=0), color=color, alpha=0.22, lw=0)
        for e, y, ki in zip(good, ys, k, strict=True):
            if ki + hi_j < len(y) - 1:  # a seed that ran longer than the shortest
                ax.plot(axis.x(e)[ki + hi_j :], y[ki + hi_j :], color=color, lw=0.8, alpha=0.8)
    for e in failed:
        x, y = axis.x(e), np.asarray(y_of(e), dtype=float)
        ax.plot(x, y, color=color, lw=1.0, ls="--", label=None if labelled else label)
        labelled = True
        mk = FAIL_MARKERS.get(outcome(e.metrics), "x")
        ax.plot([x[-1]], [y[-1]], ls="none", marker=mk, ms=9, mew=2.2, color=FAIL_COLOR, mfc="none", zorder=5)
    return failed


def _failure_handles(failed: Sequence[Episode], what: str = "end of a failed episode (dashed)") -> list[Line2D]:
    counts = Counter(outcome(e.metrics) for e in failed)
    return [
        Line2D(
            [],
            [],
            ls="none",
            marker=FAIL_MARKERS.get(name, "x"),
            ms=9,
            mew=2.2,
            color=FAIL_COLOR,
            mfc="none",
            label=f"{what}: {name} x{n}",
        )
        for name, n in sorted(counts.items())
    ]


def _finish(fig: Figure, ax: Any, axis: _Axis, extra: list[Any], title: str) -> None:
    if axis.face:
        ax.axvline(0.0, color="0.4", lw=0.8, ls="-.", label="front wheels reach the face")
        ax.set_xlim(left=-RUN_UP_SHOWN)
    ax.grid(alpha=0.3)
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(
        handles=handles + extra,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
        title=LEGEND_KEY,
        title_fontsize=7.5,
        alignment="left",
    )
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(axis.label)
    fig.tight_layout()


def _twin_note(twin: str | None) -> str:
    return "" if twin is None else f" (coincides with {twin}: dashed)"


def _colors(results: Sequence[ControllerResult]) -> list[str]:
    return palette.colors([r.controller for r in results])  # the same controller, the same colour everywhere


def pitch_figure(results: Sequence[ControllerResult], scenario: Scenario, *, floor_deg: float | None = None) -> Figure:
    """Chassis pitch (ground truth) of every episode, with the paper's limit and the floor.

    Args:
        results: One result per controller, each with at least one episode.
        scenario: The scenario they ran.
        floor_deg: The quasi-static floor on peak |pitch|, deg, drawn at +/- when given.
    """
    fig, ax = plt.subplots(figsize=(11.5, 4.8))
    axis = _axis(results, scenario)
    failed: list[Episode] = []
    pitch = lambda e: np.degrees(e.trace["pitch_true"])  # noqa: E731
    for r, color, twin in zip(results, _colors(results), _coincides(results, pitch), strict=True):
        label = _controller_label(r, "peak_pitch_deg", "peak |pitch|", "deg") + _twin_note(twin)
        failed += _draw_episodes(ax, r, axis, pitch, color, label, COINCIDENT_LS if twin else "-")
    for sign in (1, -1):
        ax.axhline(
            sign * PITCH_LIMIT_DEG,
            color="0.25",
            lw=1.0,
            ls=":",
            label=f"paper's limit +/-{PITCH_LIMIT_DEG:g} deg" if sign > 0 else None,
        )
    if floor_deg is not None:
        for sign in (1, -1):
            ax.axhline(
                sign * floor_deg,
                color="purple",
                lw=1.0,
                ls=(0, (6, 3)),
                label=f"quasi-static floor +/-{floor_deg:.1f} deg" if sign > 0 else None,
            )
    ax.axhline(0.0, color="black", lw=0.5)
    ax.set_ylabel("chassis pitch (deg, nose up +)")
    _finish(fig, ax, axis, _failure_handles(failed), f"Chassis pitch, {_seeds(results)}: {_title(scenario)}")
    return fig


def pitch_png(results: Sequence[ControllerResult], scenario: Scenario, *, floor_deg: float | None = None) -> bytes:
    """:func:`pitch_figure` as PNG bytes."""
    return _png(pitch_figure(results, scenario, floor_deg=floor_deg))


def speed_figure(results: Sequence[ControllerResult], scenario: Scenario) -> Figure:
    """Forward chassis speed of every episode against the commanded speed."""
    fig, ax = plt.subplots(figsize=(11.5, 4.8))
    axis = _axis(results, scenario)
    failed: list[Episode] = []
    speed = lambda e: e.trace["speed"]  # noqa: E731
    for r, color, twin in zip(results, _colors(results), _coincides(results, speed), strict=True):
        label = _controller_label(r, "speed_min_ms", "min traversal speed", "m/s", ".2f") + _twin_note(twin)
        failed += _draw_episodes(ax, r, axis, speed, color, label, COINCIDENT_LS if twin else "-")
    ax.axhline(scenario.speed, color="0.25", lw=1.0, ls=":", label=f"commanded {scenario.speed:.2f} m/s")
    ax.axhline(0.0, color="black", lw=0.5)
    ax.set_ylabel("forward chassis speed (m/s)")
    _finish(fig, ax, axis, _failure_handles(failed), f"Forward speed, {_seeds(results)}: {_title(scenario)}")
    return fig


def speed_png(results: Sequence[ControllerResult], scenario: Scenario) -> bytes:
    """:func:`speed_figure` as PNG bytes."""
    return _png(speed_figure(results, scenario))


def worst_episode(r: ControllerResult) -> Episode:
    """The episode with the largest peak pitch (the first such seed)."""
    return max(r.episodes, key=lambda e: float(e.metrics["peak_pitch_deg"]))


def links_figure(results: Sequence[ControllerResult], scenario: Scenario) -> Figure:
    """Measured and commanded control-link angles: a row per controller, front and rear links apart.

    Each row shows the controller's episode with the largest peak pitch
    (named in the row label); left links solid, right links dashed, commands
    thin black.
    """
    n = max(1, len(results))
    fig, axes = plt.subplots(
        n, 2, figsize=(12, 2.4 * n + 1.6), sharex=True, sharey=True, squeeze=False, layout="constrained"
    )
    axis = _axis(results, scenario)
    pair = {"front": ("fl", "fr"), "rear": ("rl", "rr")}
    wheel = {"front": "+ lifts the front wheel", "rear": "+ lifts the middle wheel, lowers the front"}
    failed: list[Episode] = []
    for row, r in zip(axes, results, strict=False):
        ep = worst_episode(r)
        x = axis.x(ep)
        if scenario.rover != "fivebar":
            # The rocker-bogie has rockers and bogies but no control links: its link traces are placeholder zeros.
            for ax in row:
                ax.text(
                    0.5,
                    0.5,
                    f"the {scenario.rover} has no control links",
                    transform=ax.transAxes,
                    ha="center",
                    va="center",
                    fontsize=10,
                    color="0.3",
                )
                ax.set_yticks([])
            row[0].set_ylabel(f"{r.controller}, seed {ep.seed}", fontsize=8.5)
            continue
        end_mark = FAIL_MARKERS.get(outcome(ep.metrics), "x") if outcome(ep.metrics) != "crossed" else None
        for ax, (left, right) in zip(row, pair.values(), strict=True):
            for side, ls, color in ((left, "-", "tab:blue"), (right, "--", "tab:orange")):
                name = "left" if side == left else "right"
                y = np.degrees(ep.trace[f"link_{side}"])
                ax.plot(x, y, color=color, lw=1.5, ls=ls, label=f"measured, {name}")
                cmd = ep.trace[f"cmd_{side}"]
                if np.isfinite(cmd).any():
                    ax.plot(x, np.degrees(cmd), color="black", lw=0.7, ls=ls, alpha=0.8, label=f"commanded, {name}")
                if end_mark is not None:
                    ax.plot(
                        [x[-1]],
                        [y[-1]],
                        ls="none",
                        marker=end_mark,
                        ms=9,
                        mew=2.2,
                        color=FAIL_COLOR,
                        mfc="none",
                        zorder=5,
                    )
            for sign in (1, -1):
                lim_label = f"joint limit +/-{LINK_LIMIT_DEG:g} deg" if sign > 0 else None
                ax.axhline(sign * LINK_LIMIT_DEG, color="0.25", lw=1.0, ls=":", label=lim_label)
            if axis.face:
                ax.axvline(0.0, color="0.4", lw=0.8, ls="-.", label="front wheels reach the face")
            ax.set_ylim(-1.15 * LINK_LIMIT_DEG, 1.15 * LINK_LIMIT_DEG)
            ax.grid(alpha=0.3)
        if end_mark is not None:
            failed.append(ep)
        passive = bool(np.isnan(ep.trace["cmd_fl"]).all())
        row[0].set_ylabel(
            f"{r.controller}, seed {ep.seed}{' (no commands)' if passive else ''}\n"
            f"worst of {len(r.episodes)}: {outcome(ep.metrics)}\nangle (deg)",
            fontsize=8.5,
        )
    if axis.face:  # once, after every row is drawn: the axes share x
        axes[0, 0].set_xlim(-RUN_UP_SHOWN, max(float(axis.x(worst_episode(r))[-1]) for r in results) + 0.2)
    for ax, end in zip(axes[0], pair, strict=True):
        ax.set_title(f"{end} control links ({wheel[end]})", fontsize=10)
    for ax in axes[-1]:
        ax.set_xlabel(axis.label)
    handles: dict[str, Any] = {}
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    extra = _failure_handles(failed, "end of a failed episode")
    fig.suptitle(
        f"Control-link angles of each controller's worst seed: {_title(scenario)}\n{LINK_SIGN}",
        fontsize=9.5,
    )
    fig.legend(handles=list(handles.values()) + extra, loc="outside lower center", ncol=4, fontsize=8)
    return fig


def links_png(results: Sequence[ControllerResult], scenario: Scenario) -> bytes:
    """:func:`links_figure` as PNG bytes."""
    return _png(links_figure(results, scenario))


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


def families_figure(results: Sequence[ControllerResult], protocol: Any) -> Figure:
    """Per terrain family, each episode's peak pitch against its world's own floor (one point per world).

    The diagonal is the floor: a point on it is as level as the mechanism allows
    on that world; a point below it by more than tyre compliance would mean the
    floor is not a lower bound. A failed episode is a red marker of its outcome
    at its floor, on the top edge.
    """
    from suspension.evaluation.families import by_family

    groups = by_family(results, protocol)
    n = max(len(groups), 1)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.6 * rows), squeeze=False)
    colors = dict(zip((r.controller for r in results), _colors(results), strict=True))
    for ax, (family, per) in zip(axes.ravel(), groups.items(), strict=False):
        top = 1.0
        for name, eps in per.items():
            ok = [e for e in eps if e.metrics.get("success")]
            x = [float(e.metrics.get("floor_deg", math.nan)) for e in ok]
            y = [float(e.metrics["peak_pitch_deg"]) for e in ok]
            ax.scatter(x, y, s=18, color=colors[name], label=name, zorder=3)
            top = max(top, *(v for v in y if math.isfinite(v)), *(v for v in x if math.isfinite(v)))
            for e in eps:
                if not e.metrics.get("success"):
                    ax.scatter([float(e.metrics.get("floor_deg", 0.0))], [top * 1.05], marker=FAIL_MARKERS.get(
                        outcome(e.metrics), "x"), color=FAIL_COLOR, zorder=4)
        ax.plot([0, top * 1.1], [0, top * 1.1], color="0.3", lw=0.8, ls="--", label="floor")
        ax.set_xlim(0, top * 1.1)
        ax.set_ylim(0, top * 1.12)
        ax.set_title(family, fontsize=10)
        ax.set_xlabel("world's floor, deg")
        ax.set_ylabel("peak pitch, deg")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(groups) :]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Peak pitch against each world's own floor, by terrain family (red: failures, at the top)")
    fig.tight_layout()
    return fig


def families_png(results: Sequence[ControllerResult], protocol: Any) -> bytes:
    """:func:`families_figure` as PNG bytes."""
    return _png(families_figure(results, protocol))
