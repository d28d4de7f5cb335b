"""The paper's training figures, drawn from a run's CSV files.

* ``sac_training.png`` (SAC runs): actor loss and entropy coefficient against timesteps;
* ``learning_curves.png``: mean episode reward and mean episode length against
  timesteps (a rolling mean over episodes), one line per run on shared axes,
  so :func:`plot_compare` puts all four algorithms on one figure; each run is
  labelled by its algorithm and its directory's name, e.g. ``SAC (sac_scratch)``.

A figure with nothing to draw is not written (a line through one point shows
as nothing): ``learning_curves.png`` needs a run with two finished episodes,
``sac_training.png`` two loss rows, the seed bands two evaluations; the
functions return None and :func:`plot_run` says why. Identical runs (SAC, TD3
and DDPG runs that never left their shared warm-up draw the same curves) are
drawn solid, dashed and dotted, each later one saying in the legend which run
it coincides with (:func:`suspension.palette.coinciding`).
"""

from __future__ import annotations

import csv
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from suspension import palette

ROLLING = 20
"""Episodes in the rolling mean of the learning curves."""
MIN_POINTS = 2
"""Points a curve needs to show: a line through one point draws nothing."""


def _read(path: Path) -> dict[str, list[str]]:
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {}
    return {k: [r[k] for r in rows] for k in rows[0]}


def _floats(values: list[str]) -> np.ndarray:
    return np.array([float(v) if v not in ("", None) else np.nan for v in values])


def _rolling(y: np.ndarray, n: int = ROLLING) -> np.ndarray:
    if y.size == 0:
        return y
    c = np.cumsum(np.insert(y, 0, 0.0))
    k = np.minimum(np.arange(1, y.size + 1), n)
    return (c[1:] - c[np.arange(1, y.size + 1) - k]) / k


def run_label(run: Path) -> str:
    """A run's legend label: its algorithm and its directory's name, e.g. ``SAC (sac_scratch)``."""
    name = run.resolve().name or str(run)
    cfg = run / "config.json"
    try:
        algo = str(json.loads(cfg.read_text())["config"]["algo_name"]).upper()
    except (OSError, ValueError, KeyError, TypeError):
        return name
    return f"{algo} ({name})"


def _curves(run: Path) -> dict[str, list[str]]:
    return _read(run / "curves.csv") if (run / "curves.csv").is_file() else {}


def episodes(run: Path) -> int:
    """Finished episodes in a run's ``curves.csv`` (0: none, or no file)."""
    return _points(_curves(run), "reward")


def _same(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> bool:
    return all(np.array_equal(u, v, equal_nan=True) for u, v in zip(a, b, strict=True))


def _draw_coinciding(ax: Any, curves: list[tuple[np.ndarray, np.ndarray]], labels: list[str]) -> bool:
    """One line per ``(x, y)``; a curve identical to an earlier one dashed or dotted, its label saying so.

    Returns:
        Whether any curve coincided with an earlier one.
    """
    twins = palette.coinciding(curves, _same)
    for (x, y), label, (first, rank), color in zip(
        curves, labels, twins, [f"C{k}" for k in range(len(curves))], strict=True
    ):
        note = "" if first is None else palette.coincident_note(labels[first], rank)
        ax.plot(x, y, color=color, ls=palette.coincident_style(rank), label=label + note)
    return any(first is not None for first, _ in twins)


def plot_compare(runs: list[Path], out: Path) -> Path | None:
    """Mean episode reward and length against timesteps for several runs on shared axes.

    A run with fewer than :data:`MIN_POINTS` finished episodes is left out (:func:`episodes` counts them);
    runs whose curves are identical are all visible (solid, dashed, dotted; the legend says which coincide).

    Returns:
        The figure's path, or None (nothing written) when no run has two finished episodes.
    """
    data_of = {run: _curves(run) for run in runs}
    drawn = [run for run in runs if _points(data_of[run], "reward") >= MIN_POINTS]
    if not drawn:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [run_label(run) for run in drawn]
    if len(set(labels)) < len(labels):
        # Two directories of the same name (runs/a/sac, runs/b/sac): the full path tells them apart.
        labels = [f"{lab.split(' (')[0]} ({run})" for lab, run in zip(labels, drawn, strict=True)]
    fig, (ax_r, ax_l) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    t = [_floats(data_of[run]["timesteps"]) for run in drawn]
    rewards = [(x, _rolling(_floats(data_of[run]["reward"]))) for x, run in zip(t, drawn, strict=True)]
    lengths = [(x, _rolling(_floats(data_of[run]["length"]))) for x, run in zip(t, drawn, strict=True)]
    _draw_coinciding(ax_r, rewards, labels)
    if _draw_coinciding(ax_l, lengths, labels):
        ax_l.legend(fontsize=8)  # its own legend: the lengths can coincide where the rewards do not
    ax_r.set_ylabel(f"episode reward (mean of {ROLLING})")
    ax_l.set_ylabel("episode length, steps")
    ax_l.set_xlabel("timesteps")
    ax_r.legend(fontsize=8)
    ax_r.grid(alpha=0.3)
    ax_l.grid(alpha=0.3)
    fig.suptitle("StepTraversal-v0 learning curves")
    fig.tight_layout()
    path = out / "learning_curves.png"
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_sac(run: Path) -> Path | None:
    """Actor loss and entropy coefficient against timesteps of a SAC run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = _read(run / "losses.csv") if (run / "losses.csv").is_file() else {}
    if _points(data, "actor_loss") < MIN_POINTS:
        return None
    t = _floats(data["timesteps"])
    fig, (ax_a, ax_e) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax_a.plot(t, _floats(data["actor_loss"]))
    ax_a.set_ylabel("actor loss")
    ax_e.plot(t, _floats(data["ent_coef"]))
    ax_e.set_ylabel("entropy coefficient")
    ax_e.set_yscale("log")
    ax_e.set_xlabel("timesteps")
    for ax in (ax_a, ax_e):
        ax.grid(alpha=0.3)
    fig.suptitle("SAC training")
    fig.tight_layout()
    path = run / "sac_training.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _points(data: dict[str, list[str]], key: str) -> int:
    return int(np.isfinite(_floats(data[key])).sum()) if data.get(key) else 0


def plot_run(run: Path, algo: str) -> tuple[list[Path], list[str]]:
    """The figures of one run.

    Returns:
        The figures written, and one line per figure not written saying why.
    """
    written: list[Path] = []
    skipped: list[str] = []
    p = plot_compare([run], run)
    if p is not None:
        written.append(p)
    else:
        n = episodes(run)
        skipped.append(f"learning_curves.png: curves.csv has {n} finished episode(s), a curve needs {MIN_POINTS}")
    if algo == "sac":
        p = plot_sac(run)
        if p is not None:
            written.append(p)
        else:
            n = _points(_read(run / "losses.csv") if (run / "losses.csv").is_file() else {}, "actor_loss")
            skipped.append(
                f"sac_training.png: losses.csv has {n} row(s) of actor loss, a curve needs {MIN_POINTS} "
                "(SAC logs its losses periodically once it trains, past learning_starts)"
            )
    return written, skipped


def _validation(run: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Timesteps, crossings and mean peak pitch over the crossings of a run's periodic (validation) evaluations."""
    path = run / "evaluations.csv"
    if not path.is_file():
        return None
    d = _read(path)
    if not d:
        return None
    n = _floats(d["n_crossed"])
    score = _floats(d["score"])
    # eval_score = 100 n - mean peak over the crossings (90 when none crossed).
    mean = np.where(n > 0, 100.0 * n - score, np.nan)
    return _floats(d["timesteps"]), n, mean


def plot_seed_curves(groups: dict[str, list[Path]] | list[Path], path: Path) -> Path | None:
    """Validation crossings and mean peak pitch against timesteps: median and range over seeds, a band per group.

    A group whose runs have fewer than :data:`MIN_POINTS` evaluations is left out; identical groups are all
    visible (solid, dashed, dotted; the legend says which coincide).

    Args:
        groups: Label -> the seed runs of one configuration (a list: one group labelled by its runs).
        path: The PNG to write.

    Returns:
        ``path``, or None (nothing written) when no group has two evaluations.
    """
    if isinstance(groups, list):
        groups = {run_label(groups[0]).split(" (")[0] if groups else "": groups}
    bands: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, int]] = {}
    for label, runs in groups.items():
        curves = [v for v in (_validation(r) for r in runs) if v is not None]
        k = min((len(c[0]) for c in curves), default=0)
        if k >= MIN_POINTS:  # one evaluation is a band of one point: nothing shows
            n = np.array([c[1][:k] for c in curves])
            p = np.array([c[2][:k] for c in curves])
            bands[label] = (curves[0][0][:k], n, p, len(curves))
    if not bands:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_n, ax_p) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    labels = list(bands)
    twins = palette.coinciding(
        [bands[label][:3] for label in labels],
        lambda a, b: all(np.array_equal(u, v, equal_nan=True) for u, v in zip(a, b, strict=True)),
    )
    for k, (label, (first, rank)) in enumerate(zip(labels, twins, strict=True)):
        t, n, p, seeds = bands[label]
        color, ls = f"C{k}", palette.coincident_style(rank)
        note = "" if first is None else palette.coincident_note(labels[first], rank)
        ax_n.plot(t, np.median(n, axis=0), color=color, ls=ls, label=f"{label} ({seeds} seeds){note}")
        ax_n.fill_between(t, n.min(axis=0), n.max(axis=0), color=color, alpha=0.2)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a step where no seed crossed
            med, lo, hi = np.nanmedian(p, axis=0), np.nanmin(p, axis=0), np.nanmax(p, axis=0)
        ax_p.plot(t, med, color=color, ls=ls)
        ax_p.fill_between(t, lo, hi, color=color, alpha=0.2)
    ax_n.set_ylabel("validation worlds crossed")
    ax_p.set_ylabel("mean peak pitch over crossings, deg")
    ax_p.set_xlabel("environment steps")
    ax_n.set_title("Periodic evaluation on validation worlds: median, band = range over seeds")
    ax_n.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
