"""The committed regression table of peak pitch, and the check against it.

The baseline holds, per protocol, controller and step height, the mean peak
pitch over the crossing seeds, its spread, the number of successful episodes
and the mean time to cross, for fixed seeds. Each row's tolerance comes from
its own seed spread: two standard errors of its mean (at least
:data:`MIN_TOLERANCE_DEG`). The check reruns every registered controller on the
same scenarios and fails when a row's peak pitch is worse than its baseline by
more than its tolerance, **or better by more than it** (the code changed: update
the baseline, so the table tracks the code), when its success count changes,
or when a registered controller has no row.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from suspension.evaluation.harness import ControllerResult, evaluate
from suspension.outputs import write_files
from suspension.settings import from_mapping
from suspension.task.scenario import Scenario

DEFAULT_HEIGHTS = (0.25, 0.28, 0.32)
DEFAULT_EPISODES = 3
DEFAULT_TOLERANCE_DEG = 0.5
"""The flat tolerance of files made before rows kept their own."""
MIN_TOLERANCE_DEG = 0.05
"""The least row tolerance, deg: reruns are bit-identical on one machine, but torch's CPU arithmetic
moves the learned policy's figures by ~1e-5 deg between machines."""
TOLERANCE_SE = 2.0
"""A row's tolerance in standard errors of its mean over the seeds (about a 95% interval)."""


def default_path(protocol: str = "paper") -> Path:
    """The baseline file shipped with the package for ``protocol`` (``peak_pitch.json`` for the paper's)."""
    name = "peak_pitch.json" if protocol == "paper" else f"peak_pitch_{protocol}.json"
    return Path(str(resources.files("suspension.evaluation") / "baselines" / name))


@dataclass(frozen=True)
class Row:
    """One controller on one step height."""

    controller: str
    height: float
    peak_pitch_deg: float
    successes: int
    episodes: int
    time_to_cross_s: float
    peak_pitch_sd: float = math.nan
    """Standard deviation of peak pitch over the crossing seeds, deg (NaN in files made before it was kept)."""
    tolerance_deg: float | None = None
    """This row's tolerance, deg: from its own seed spread (``None``: the file's flat tolerance)."""

    @classmethod
    def from_result(cls, result: ControllerResult, height: float) -> Row:
        """Summarise a harness result; the tolerance is two standard errors of its mean, at least the floor."""
        s = result.summary
        n = len(result.episodes)
        peaks = [float(e.metrics["peak_pitch_deg"]) for e in result.episodes if e.metrics["success"]]
        sd = float(np.std(peaks, ddof=1)) if len(peaks) > 1 else 0.0
        tol = max(MIN_TOLERANCE_DEG, TOLERANCE_SE * sd / math.sqrt(len(peaks))) if peaks else MIN_TOLERANCE_DEG
        return cls(
            controller=result.controller,
            height=height,
            peak_pitch_deg=s["peak_pitch_deg"]["mean"],
            successes=round(s["success"]["mean"] * n),
            episodes=n,
            time_to_cross_s=s["time_to_cross_s"]["mean"],
            peak_pitch_sd=sd,
            tolerance_deg=round(tol, 4),
        )


def _scenario_fields(scenario: Scenario) -> dict[str, Any]:
    d = {f.name: getattr(scenario, f.name) for f in dataclasses.fields(scenario)}
    for key in ("step_height", "physics", "time_limit"):
        d.pop(key)
    return d


def run(
    controllers: Sequence[str],
    base: Scenario,
    heights: Sequence[float],
    episodes: int,
    on_episode: Callable[[Any], None] | None = None,
    world: Callable[[Scenario, int], Scenario] | None = None,
) -> list[Row]:
    """Evaluate every controller on every height (each episode in its protocol's ``world``)."""
    rows = []
    for name in controllers:
        for h in heights:
            scen = dataclasses.replace(base, step_height=h)
            res = evaluate(name, scen, episodes=episodes, on_episode=on_episode, world=world)
            rows.append(Row.from_result(res, h))
    return rows


def write(
    path: Path,
    rows: Sequence[Row],
    base: Scenario,
    heights: Sequence[float],
    episodes: int,
    tolerance: float,
    protocol: str = "paper",
) -> None:
    """Write the baseline file atomically."""
    doc = {
        "description": "Regression table of peak pitch per controller and step height (see README).",
        "command": "suspension-eval baseline update" + ("" if protocol == "paper" else f" --protocol {protocol}"),
        "protocol": protocol,
        "tolerance_deg": tolerance,
        "episodes": episodes,
        "heights": list(heights),
        "scenario": _scenario_fields(base),
        "rows": [
            {
                k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in dataclasses.asdict(r).items()
            }
            for r in rows
        ],
    }
    write_files(path.parent, {path.name: json.dumps(doc, indent=2) + "\n"})


def load(path: Path) -> dict[str, Any]:
    """Read a baseline file."""
    with path.open() as fh:
        doc: dict[str, Any] = json.load(fh)
    for key in ("tolerance_deg", "episodes", "heights", "scenario", "rows"):
        if key not in doc:
            raise ValueError(f"{path}: not a baseline file (missing {key!r})")
    return doc


def base_scenario(doc: dict[str, Any]) -> Scenario:
    """The scenario a baseline was made on (step height aside)."""
    return from_mapping(Scenario, doc["scenario"], where="baseline scenario")


@dataclass(frozen=True)
class Verdict:
    """How one row compares with its baseline."""

    controller: str
    height: float
    baseline: Row | None
    now: Row | None
    status: str

    @property
    def failed(self) -> bool:
        """Whether this row fails the check."""
        return self.status != "ok"


def row_tolerance(row: Row, default: float) -> float:
    """A row's own tolerance, or the file's flat one for rows made before rows kept theirs."""
    return default if row.tolerance_deg is None else row.tolerance_deg


def compare(baseline: Sequence[Row], now: Sequence[Row], tolerance: float) -> list[Verdict]:
    """Verdicts for every (controller, height) in either table."""
    old = {(r.controller, r.height): r for r in baseline}
    new = {(r.controller, r.height): r for r in now}
    out = []
    for key in sorted(set(old) | set(new), key=lambda k: (k[0], k[1])):
        b, n = old.get(key), new.get(key)
        if b is None:
            status = "NO BASELINE"
        elif n is None:
            status = "MISSING"
        elif n.successes != b.successes:
            status = "SUCCESS CHANGED"
        elif n.peak_pitch_deg > b.peak_pitch_deg + row_tolerance(b, tolerance):
            status = "WORSE"
        elif n.peak_pitch_deg < b.peak_pitch_deg - row_tolerance(b, tolerance):
            status = "BETTER: update the baseline"
        else:
            status = "ok"
        out.append(Verdict(key[0], key[1], b, n, status))
    return out


def markdown(verdicts: Sequence[Verdict], tolerance: float) -> str:
    """The check's result as a markdown table."""

    def f(x: float | None) -> str:
        return "-" if x is None or not math.isfinite(x) else f"{x:.2f}"

    lines = [
        "Peak-pitch regression check (each row's tolerance from its seed spread; success must not change)",
        "",
        "| controller | step m | peak pitch deg (baseline) | peak pitch deg (now) | change | tolerance deg "
        "| success (baseline) | success (now) | cross s (baseline) | cross s (now) | status |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for v in verdicts:
        b, n = v.baseline, v.now
        tol = f"{row_tolerance(b, tolerance):.2f}" if b else "-"
        change = f"{n.peak_pitch_deg - b.peak_pitch_deg:+.2f}" if b and n else "-"
        lines.append(
            f"| {v.controller} | {v.height:.2f} | {f(b.peak_pitch_deg if b else None)} | "
            f"{f(n.peak_pitch_deg if n else None)} | {change} | {tol} | "
            f"{f'{b.successes}/{b.episodes}' if b else '-'} | {f'{n.successes}/{n.episodes}' if n else '-'} | "
            f"{f(b.time_to_cross_s if b else None)} | {f(n.time_to_cross_s if n else None)} | {v.status} |"
        )
    failed = [v for v in verdicts if v.failed]
    lines += ["", f"**{len(failed)} of {len(verdicts)} rows failed.**" if failed else f"All {len(verdicts)} rows pass."]
    return "\n".join(lines)


def rows_from(doc: dict[str, Any]) -> list[Row]:
    """The rows of a loaded baseline (null numbers read back as NaN)."""

    def num(x: Any) -> float:
        return math.nan if x is None else float(x)

    rows = []
    for r in doc["rows"]:
        fields = {**r, "time_to_cross_s": num(r["time_to_cross_s"])}
        if "peak_pitch_sd" in r:
            fields["peak_pitch_sd"] = num(r["peak_pitch_sd"])
        rows.append(Row(**fields))
    return rows
