"""Sweeps: one scenario field over a range, every controller, several seeds per cell.

``PARAM=START:STOP:STEP`` sweeps a numeric field (both ends included), and
``PARAM=a,b,c`` lists values (the only form for ``imu_noise``). Each cell (value,
controller) reports the mean of the metric over its seeds with a 95% interval
for the mean (Student's t: mean +/- t(0.975, n-1) s / sqrt(n)) and the number of
successful episodes. As everywhere, the metric is taken over the episodes that
crossed only; a cell where none crossed has no value (shown as ``-``, with its
failures counted and named).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from suspension.evaluation.harness import count_outcomes
from suspension.evaluation.parallel import Job, JobResult, run_jobs
from suspension.task.scenario import Scenario

SWEEPABLE = ("step_height", "speed", "friction", "payload_kg", "imu_noise", "spring_rate", "roughness")
MAX_CELLS = 10_000


class SweepError(ValueError):
    """A sweep specification that cannot be run."""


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
        elif ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise SweepError(f"--sweep {text!r}: a range is START:STOP:STEP")
            try:
                start, stop, step = (float(p) for p in parts)
            except ValueError:
                raise SweepError(f"--sweep {text!r}: START, STOP and STEP must be numbers") from None
            if not step > 0 or stop < start:
                raise SweepError(f"--sweep {text!r}: need STEP > 0 and STOP >= START")
            n = math.floor((stop - start) / step + 1e-9) + 1
            if n > MAX_CELLS:
                raise SweepError(f"--sweep {text!r}: {n} values is more than {MAX_CELLS}")
            values = tuple(round(start + i * step, 10) for i in range(n))
        else:
            try:
                values = tuple(float(v) for v in spec.split(",") if v.strip())
            except ValueError:
                raise SweepError(f"--sweep {text!r}: values must be numbers") from None
        if not values:
            raise SweepError(f"--sweep {text!r}: no values")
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
) -> list[Cell]:
    """Run every cell and summarise it."""
    scenarios = sweep.scenarios(base)
    kwargs = controller_kwargs or {}
    jobs = [
        Job(c, s, s.seed + k, tuple(sorted(kwargs.get(c, {}).items())))
        for s in scenarios
        for c in controllers
        for k in range(seeds)
    ]
    results = run_jobs(jobs, jobs_n=jobs_n, backend=backend, ray_address=ray_address, on_result=on_result)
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


def plot_png(cells: Sequence[Cell], sweep: Sweep, metric: str, title: str) -> bytes:
    """The metric against the swept value, a line and 95% band per controller; hollow markers where any failed."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    numeric = sweep.param != "imu_noise"
    xs_all = list(sweep.values)
    pos = xs_all if numeric else list(range(len(xs_all)))
    fig, ax = plt.subplots(figsize=(7, 4))
    for c in dict.fromkeys(x.controller for x in cells):
        row = [next(x for x in cells if x.value == v and x.controller == c) for v in xs_all]
        (line,) = ax.plot(pos, [r.mean for r in row], label=c)
        ax.fill_between(pos, [r.low for r in row], [r.high for r in row], color=line.get_color(), alpha=0.2)
        for p, r in zip(pos, row, strict=True):
            full = r.successes == r.episodes
            ax.plot([p], [r.mean], "o", color=line.get_color(), mfc=line.get_color() if full else "white")
    if not numeric:
        ax.set_xticks(pos, [str(v) for v in xs_all])
    ax.set(xlabel=sweep.param, ylabel=metric, title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, title="filled: every seed succeeded", title_fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()
