"""The paper's training figures, drawn from a run's CSV files.

* ``sac_training.png`` (SAC runs): actor loss and entropy coefficient against timesteps;
* ``learning_curves.png``: mean episode reward and mean episode length against
  timesteps (a rolling mean over episodes), one line per run on shared axes,
  so :func:`plot_compare` puts all four algorithms on one figure; each run is
  labelled by its algorithm and its directory's name, e.g. ``SAC (sac_scratch)``.

A figure with nothing to draw (no finished episode; fewer than two loss rows,
which a line plot shows as nothing) is not written: the functions return None
and :func:`plot_run` says why.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

ROLLING = 20
"""Episodes in the rolling mean of the learning curves."""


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


def plot_compare(runs: list[Path], out: Path) -> Path | None:
    """Mean episode reward and length against timesteps for several runs on shared axes.

    Returns:
        The figure's path, or None (nothing written) when no run has a finished episode.
    """
    data_of = {run: _curves(run) for run in runs}
    if not any(data_of.values()):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [run_label(run) for run in runs]
    if len(set(labels)) < len(labels):
        # Two directories of the same name (runs/a/sac, runs/b/sac): the full path tells them apart.
        labels = [f"{lab.split(' (')[0]} ({run})" for lab, run in zip(labels, runs, strict=True)]
    fig, (ax_r, ax_l) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for run, label in zip(runs, labels, strict=True):
        data = data_of[run]
        if not data:
            continue
        t = _floats(data["timesteps"])
        ax_r.plot(t, _rolling(_floats(data["reward"])), label=label)
        ax_l.plot(t, _rolling(_floats(data["length"])), label=label)
    ax_r.set_ylabel(f"episode reward (mean of {ROLLING})")
    ax_l.set_ylabel("episode length, steps")
    ax_l.set_xlabel("timesteps")
    ax_r.legend()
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
    if _points(data, "actor_loss") < 2:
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
        skipped.append("learning_curves.png: curves.csv has no finished episode to draw")
    if algo == "sac":
        p = plot_sac(run)
        if p is not None:
            written.append(p)
        else:
            n = _points(_read(run / "losses.csv") if (run / "losses.csv").is_file() else {}, "actor_loss")
            skipped.append(
                f"sac_training.png: losses.csv has {n} row(s) of actor loss, a curve needs 2 "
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

    Args:
        groups: Label -> the seed runs of one configuration (a list: one group labelled by its runs).
        path: The PNG to write.

    Returns:
        ``path``, or None (nothing written) when no run has an evaluation.
    """
    if isinstance(groups, list):
        groups = {run_label(groups[0]).split(" (")[0] if groups else "": groups}
    data = {label: [v for v in (_validation(r) for r in runs) if v is not None] for label, runs in groups.items()}
    if not any(data.values()):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_n, ax_p) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for label, curves in data.items():
        if not curves:
            continue
        k = min(len(c[0]) for c in curves)
        t = curves[0][0][:k]
        n = np.array([c[1][:k] for c in curves])
        p = np.array([c[2][:k] for c in curves])
        line = ax_n.plot(t, np.median(n, axis=0), label=f"{label} ({len(curves)} seeds)")[0]
        ax_n.fill_between(t, n.min(axis=0), n.max(axis=0), color=line.get_color(), alpha=0.2)
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # a step where no seed crossed
                med, lo, hi = np.nanmedian(p, axis=0), np.nanmin(p, axis=0), np.nanmax(p, axis=0)
        ax_p.plot(t, med, color=line.get_color())
        ax_p.fill_between(t, lo, hi, color=line.get_color(), alpha=0.2)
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
