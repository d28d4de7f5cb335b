"""Sweeps: one scenario field over a range, every controller, several seeds per cell.

``PARAM=START:STOP:STEP`` sweeps a numeric field (both ends included), and
``PARAM=a,b,c`` lists values (the only form for ``imu_noise``). Each cell (value,
controller) reports the mean of the metric over its seeds with a 95% interval
for the mean (Student's t: mean +/- t(0.975, n-1) s / sqrt(n)) and the number of
successful episodes. As everywhere, the metric is taken over the episodes that
crossed only; a cell where none crossed has no value (shown as ``-``, with its
failures counted and named).

Sweeps that survive. With ``out_dir``, every finished episode's metrics are
written at once, atomically (a temporary file and a rename), as
``out_dir/episodes/<key>.json``, where ``<key>`` is a SHA-256 of everything
that decides the episode (:func:`job_key`): the controller, its options and the
contents of every file it reads (its YAML settings; a policy's zip and metadata),
the contents of the package data the closed loop reads (the MJCF models, the
estimator's settings), the scenario's every field, the protocol's contents when
one drew the worlds, and the seed. A retuned YAML or a retrained policy therefore
reruns its episodes instead of reusing stale ones. (The code itself is not in the
key: resume a sweep with the code that started it.) With
``resume``, the episodes found there are read back instead of being run, so a
sweep killed part-way (even by SIGKILL: a file is either whole or absent)
resumes where it stopped and gives the same tables, bit for bit: JSON floats
round-trip exactly.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from suspension import palette
from suspension.controllers import fingerprint
from suspension.evaluation.harness import count_outcomes
from suspension.evaluation.parallel import Job, JobResult, run_jobs
from suspension.outputs import atomic_write
from suspension.settings import to_dict
from suspension.task.protocol import Protocol
from suspension.task.scenario import Scenario

SWEEPABLE = ("step_height", "speed", "friction", "payload_kg", "imu_noise", "spring_rate", "roughness")
MAX_CELLS = 10_000


class SweepError(ValueError):
    """A sweep specification that cannot be run."""


def parse_values(spec: str, text: str, max_values: int = MAX_CELLS) -> tuple[float, ...]:
    """Numbers from ``START:STOP:STEP`` (both ends included when on the step) or ``a,b,c``.

    Args:
        spec: The part after ``PARAM=``.
        text: The whole ``--sweep`` argument, for messages.
        max_values: Most values allowed.
    """
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise SweepError(f"--sweep {text!r}: a range is START:STOP:STEP")
        try:
            start, stop, step = (float(p) for p in parts)
        except ValueError:
            raise SweepError(f"--sweep {text!r}: START, STOP and STEP must be numbers") from None
        if not step > 0 or stop < start or not math.isfinite(stop):
            raise SweepError(f"--sweep {text!r}: need STEP > 0 and STOP >= START")
        n = math.floor((stop - start) / step + 1e-9) + 1
        if n > max_values:
            raise SweepError(f"--sweep {text!r}: {n} values is more than {max_values}")
        return tuple(round(start + i * step, 10) for i in range(n))
    try:
        values = tuple(float(v) for v in spec.split(",") if v.strip())
    except ValueError:
        raise SweepError(f"--sweep {text!r}: values must be numbers") from None
    if not values:
        raise SweepError(f"--sweep {text!r}: no values")
    return values


@dataclass(frozen=True)
class Sweep:
    """A parsed ``--sweep`` specification."""

    param: str
    values: tuple[Any, ...]

    @classmethod
    def parse(cls, text: str) -> Sweep:
        """Parse ``PARAM=START:STOP:STEP`` or ``PARAM=a,b,c``."""
        if "=" not in text:
            raise SweepError(f"--sweep {text!r}: expected PARAM=START:STOP:STEP or PARAM=a,b,c")
        param, spec = (s.strip() for s in text.split("=", 1))
        param = param.replace("-", "_")
        if param not in SWEEPABLE:
            raise SweepError(f"--sweep parameter {param!r} is not sweepable: choose one of {', '.join(SWEEPABLE)}")
        if param == "imu_noise":
            values: tuple[Any, ...] = tuple(v.strip() for v in spec.split(",") if v.strip())
            if not values:
                raise SweepError(f"--sweep {text!r}: no values")
        else:
            values = parse_values(spec, text)
        return cls(param, values)

    def scenarios(self, base: Scenario) -> list[Scenario]:
        """The base scenario with the swept field set to each value (validated here, before any run)."""
        out = []
        for v in self.values:
            try:
                out.append(dataclasses.replace(base, **{self.param: v}))
            except ValueError as exc:
                raise SweepError(f"--sweep {self.param}={v}: {exc}") from None
        return out


@dataclass(frozen=True)
class Cell:
    """One (value, controller) cell of a sweep."""

    value: Any
    controller: str
    mean: float
    low: float
    high: float
    successes: int
    episodes: int
    failures: str = ""
    """The failed episodes, counted by outcome (``2 stalled, 1 flipped``; ``""`` if none)."""


def interval95(x: Sequence[float]) -> tuple[float, float, float]:
    """Mean and the 95% Student-t interval of the mean (NaN-free input)."""
    from scipy import stats

    a = np.asarray(x, dtype=float)
    m = float(a.mean()) if len(a) else math.nan
    if len(a) < 2:
        return m, m, m
    half = float(stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a)))
    return m, m - half, m + half


def run_sweep(
    sweep: Sweep,
    base: Scenario,
    controllers: Sequence[str],
    seeds: int,
    *,
    metric: str = "peak_pitch_deg",
    jobs_n: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    controller_kwargs: dict[str, dict[str, Any]] | None = None,
    on_result: Callable[[JobResult], None] | None = None,
    out_dir: Path | None = None,
    resume: bool = False,
    protocol: Protocol | None = None,
) -> list[Cell]:
    """Run every cell and summarise it.

    Args:
        sweep: The parsed sweep.
        base: The scenario the swept field is set in.
        controllers: Controller names.
        seeds: Episodes per cell.
        metric: The metric summarised.
        jobs_n: Parallel workers.
        backend: ``local`` or ``ray``.
        ray_address: An existing Ray cluster, or ``None``.
        controller_kwargs: Factory options per controller name.
        on_result: Called as each episode's result arrives (read back or run).
        out_dir: Write each finished episode to ``out_dir/episodes/`` as it completes (see the module docstring).
        resume: Read the episodes already in ``out_dir/episodes/`` instead of running them again.
        protocol: The protocol the scenarios came from, if any (part of each episode's key).
    """
    scenarios = sweep.scenarios(base)
    kwargs = controller_kwargs or {}
    jobs = [
        Job(c, s, s.seed + k, tuple(sorted(kwargs.get(c, {}).items())))
        for s in scenarios
        for c in controllers
        for k in range(seeds)
    ]
    results = run_resumable(
        jobs,
        out_dir,
        resume,
        jobs_n=jobs_n,
        backend=backend,
        ray_address=ray_address,
        on_result=on_result,
        protocol=protocol,
    )
    cells = []
    for value, scen in zip(sweep.values, scenarios, strict=True):
        for c in controllers:
            rs = [r for r in results if r.job.controller == c and r.job.scenario == scen]
            # Failed episodes are counted, never averaged in.
            ok = [r for r in rs if r.metrics["success"]]
            vals = [float(r.metrics[metric]) for r in ok if math.isfinite(float(r.metrics[metric]))]
            m, lo, hi = interval95(vals)
            name = rs[0].label if rs and rs[0].label else c
            cells.append(Cell(value, name, m, lo, hi, len(ok), len(rs), failure_counts([r.metrics for r in rs])))
    return cells


LOOP_DATA = (("suspension.sim", "assets", "*.xml"), ("suspension.estimation", "configs", "*.yaml"))
"""Package data every closed loop reads: (package, folder, pattern), hashed into each episode's key."""


def loop_fingerprint() -> list[list[str]]:
    """``[[file, SHA-256], ...]`` of :data:`LOOP_DATA`: the rover models and the estimator's settings."""
    from importlib import resources

    out = []
    for package, folder, pattern in LOOP_DATA:
        root = Path(str(resources.files(package) / folder))
        for path in sorted(root.glob(pattern)):
            out.append([f"{folder}/{path.name}", hashlib.sha256(path.read_bytes()).hexdigest()])
    return out


def job_key(job: Job, protocol: Protocol | None = None) -> str:
    """A name for a job's result file: SHA-256 of everything that decides its episode.

    Args:
        job: The episode: controller, options, scenario, seed.
        protocol: The protocol that drew the job's world, if any (its every field, not only its name; the
            drawn world is in the scenario too).

    Returns:
        32 hex digits: the controller, its options and the contents of the files it reads
        (:func:`suspension.controllers.fingerprint`), the closed loop's package data
        (:func:`loop_fingerprint`), every scenario field, the protocol and the seed.
    """
    doc = {
        "controller": job.controller,
        "controller_kwargs": [[k, repr(v)] for k, v in job.controller_kwargs],
        "controller_files": fingerprint(job.controller, **dict(job.controller_kwargs)),
        "loop_files": loop_fingerprint(),
        "protocol": None if protocol is None else to_dict(protocol),
        "scenario": to_dict(job.scenario),
        "seed": job.seed,
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]


def _json_value(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"{type(v).__name__} is not JSON serialisable")


def save_result(directory: Path, result: JobResult, protocol: Protocol | None = None) -> Path:
    """Write one finished job's metrics atomically as ``directory/<job_key>.json``."""
    path = directory / f"{job_key(result.job, protocol)}.json"
    doc = {"key": path.stem, "label": result.label, "metrics": result.metrics}
    atomic_write(path, json.dumps(doc, default=_json_value, sort_keys=True) + "\n")
    return path


def load_result(directory: Path, job: Job, protocol: Protocol | None = None) -> JobResult | None:
    """The saved result of ``job`` in ``directory``, or ``None`` if there is none (or it is unreadable)."""
    path = directory / f"{job_key(job, protocol)}.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # absent, or not a finished write (atomic writes leave no partial file, but be safe)
    if not isinstance(doc, dict) or doc.get("key") != path.stem or not isinstance(doc.get("metrics"), dict):
        return None
    return JobResult(job=job, metrics=doc["metrics"], label=str(doc.get("label", "")))


def run_resumable(
    jobs: Sequence[Job],
    out_dir: Path | None,
    resume: bool,
    *,
    on_result: Callable[[JobResult], None] | None = None,
    protocol: Protocol | None = None,
    **kwargs: Any,
) -> list[JobResult]:
    """:func:`~suspension.evaluation.parallel.run_jobs`, saving each result under ``out_dir/episodes/``.

    Each result is written as it completes; with ``resume``, the saved ones are
    read back instead of being run (``out_dir=None``: no files, no resume).
    ``protocol``, if one drew the jobs' worlds, is part of each result's key.
    """
    if out_dir is None:
        if resume:
            raise SweepError("--resume needs --out DIR (the directory of the sweep to resume)")
        return run_jobs(jobs, on_result=on_result, **kwargs)
    episodes = Path(out_dir) / "episodes"
    episodes.mkdir(parents=True, exist_ok=True)
    done: dict[int, JobResult] = {}
    if resume:
        for i, job in enumerate(jobs):
            r = load_result(episodes, job, protocol)
            if r is not None:
                done[i] = r
                if on_result is not None:
                    on_result(r)
    todo = [j for i, j in enumerate(jobs) if i not in done]

    def finished(r: JobResult) -> None:
        save_result(episodes, r, protocol)
        if on_result is not None:
            on_result(r)

    fresh = iter(run_jobs(todo, on_result=finished, **kwargs))
    return [done[i] if i in done else next(fresh) for i in range(len(jobs))]


def failure_counts(episodes: Sequence[dict[str, Any]]) -> str:
    """``"2 stalled, 1 flipped"``: the failed episodes by outcome (``""`` if every one crossed)."""
    counts = count_outcomes(episodes)
    return ", ".join(f"{n} {k}" for k, n in counts.items() if n and k != "crossed")


def markdown(cells: Sequence[Cell], sweep: Sweep, metric: str) -> str:
    """A table: a row per swept value, a column per controller."""
    ctrls = list(dict.fromkeys(c.controller for c in cells))
    lines = [
        f"{metric}: mean [95% interval] over the episodes that crossed (crossed/episodes; failures named) "
        f"against {sweep.param}",
        "",
        f"| {sweep.param} | " + " | ".join(ctrls) + " |",
        "|---|" + "---|" * len(ctrls),
    ]
    for v in sweep.values:
        row = []
        for c in ctrls:
            cell = next(x for x in cells if x.value == v and x.controller == c)
            fails = f"; {cell.failures}" if cell.failures else ""
            if cell.successes == 0:
                row.append(f"- ({cell.successes}/{cell.episodes}{fails})")
            else:
                row.append(
                    f"{cell.mean:.2f} [{cell.low:.2f}, {cell.high:.2f}] ({cell.successes}/{cell.episodes}{fails})"
                )
        lines.append(f"| {v} | " + " | ".join(row) + " |")
    return "\n".join(lines)


AXIS_LABELS = {
    "step_height": "step height (m)",
    "speed": "commanded speed (m/s)",
    "friction": "wheel-terrain friction coefficient (-)",
    "payload_kg": "payload (kg)",
    "imu_noise": "IMU noise preset",
    "spring_rate": "passive spring rate (N m/rad)",
    "roughness": "RMS roughness (m)",
}
"""The x-axis label, with its unit, of each sweepable field (units as in :class:`Scenario`)."""


UNITS = {
    "deg": "deg",
    "dps": "deg/s",
    "ms": "m/s",
    "ms2": "m/s^2",
    "s": "s",
    "j": "J",
    "nm": "N m",
    "mm": "mm",
    "us": "us",
    "cm": "cm",
}
"""A metric name's unit suffix and how an axis says it."""


def metric_label(metric: str) -> str:
    """An axis label for a metric: ``peak_pitch_deg`` -> ``peak pitch, deg`` (a name without a unit: spaced)."""
    words = metric.split("_")
    unit = UNITS.get(words[-1]) if len(words) > 1 else None
    if unit is None:
        return " ".join(words)
    return f"{' '.join(words[:-1])}, {unit}"


def plot_figure(
    cells: Sequence[Cell],
    sweep: Sweep,
    metric: str,
    title: str,
    *,
    limit: float | None = None,
    limit_label: str | None = None,
) -> Any:
    """The metric against the swept value: per controller its mean, 95% band and failed cells.

    A cell in which any seed failed gets a red cross and its ``k/n crossed``;
    its mean still includes the failed seeds (a stall can score a small peak pitch).

    Args:
        cells: The sweep's cells.
        sweep: The sweep they came from.
        metric: The metric (its axis label: :func:`metric_label`).
        title: The figure title.
        limit: A horizontal limit to draw (e.g. the paper's 20 deg on peak pitch), or ``None``.
        limit_label: Its legend label (default ``"limit <value>"``).

    Returns:
        The matplotlib Figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    numeric = sweep.param != "imu_noise"
    xs_all = list(sweep.values)
    pos = xs_all if numeric else list(range(len(xs_all)))
    fig, ax = plt.subplots(figsize=(9.5, 4.6))
    seeds = sorted({x.episodes for x in cells})
    any_failed = False
    names = list(dict.fromkeys(x.controller for x in cells))
    drawn: dict[str, list[tuple[Any, ...]]] = {}
    for c, color in zip(names, palette.colors(names), strict=True):
        row = [next(x for x in cells if x.value == v and x.controller == c) for v in xs_all]
        ok = sum(r.successes for r in row)
        n = sum(r.episodes for r in row)
        # A controller whose every cell equals an earlier one's (pid and sac can) is dashed, so neither hides.
        summary = [(r.mean, r.low, r.high, r.successes, r.episodes) for r in row]
        twin = next((d for d, other in drawn.items() if other == summary), None)
        drawn[c] = summary
        note = "" if twin is None else f" (coincides with {twin}: dashed)"
        ax.plot(
            pos,
            [r.mean for r in row],
            marker="o",
            ls=(0, (5, 3)) if twin else "-",
            color=color,
            label=f"{c}: {ok}/{n} episodes crossed{note}",
        )
        ax.fill_between(pos, [r.low for r in row], [r.high for r in row], color=color, alpha=0.2, lw=0)
        for p, r in zip(pos, row, strict=True):
            if r.successes < r.episodes and math.isfinite(r.mean):
                any_failed = True
                ax.plot([p], [r.mean], ls="none", marker="x", ms=11, mew=2.2, color="red", zorder=5)
                ax.annotate(
                    f"{r.successes}/{r.episodes} crossed",
                    (p, r.mean),
                    xytext=(6, -12),
                    textcoords="offset points",
                    fontsize=8,
                    color="red",
                )
    if limit is not None:
        ax.axhline(limit, color="0.25", lw=1.0, ls=":", label=limit_label or f"limit {limit:g}")
    if not numeric:
        ax.set_xticks(pos, [str(v) for v in xs_all])
    ax.set(xlabel=AXIS_LABELS.get(sweep.param, sweep.param), ylabel=metric_label(metric), title=title)
    ax.grid(alpha=0.3)
    n_txt = "/".join(map(str, seeds))
    extra: list[Any] = [Patch(color="0.5", alpha=0.3, label=f"95% t interval of the mean over {n_txt} seeds")]
    if any_failed:
        extra.append(
            Line2D([], [], ls="none", marker="x", ms=9, mew=2.2, color="red", label="a seed failed in this cell")
        )
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(
        handles=handles + extra,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
        title=f"line: mean over {n_txt} seeds per cell",
        title_fontsize=8,
    )
    fig.tight_layout()
    return fig


def plot_png(
    cells: Sequence[Cell],
    sweep: Sweep,
    metric: str,
    title: str,
    *,
    limit: float | None = None,
    limit_label: str | None = None,
) -> bytes:
    """:func:`plot_figure` as PNG bytes."""
    import io

    import matplotlib.pyplot as plt

    fig = plot_figure(cells, sweep, metric, title, limit=limit, limit_label=limit_label)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()
