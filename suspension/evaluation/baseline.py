"""The committed regression table of peak pitch, and the check against it.

The baseline holds, per controller and step height, the mean peak pitch, the
number of successful episodes and the mean time to cross, for fixed seeds.
:func:`check` reruns every registered controller on the same scenarios and
fails when a controller's peak pitch is worse than its baseline by more than
the file's tolerance, when its success count changes, or when a registered
controller has no baseline row.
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

from suspension.evaluation.harness import ControllerResult, evaluate
from suspension.outputs import write_files
from suspension.settings import from_mapping
from suspension.task.scenario import Scenario

DEFAULT_HEIGHTS = (0.25, 0.28, 0.32)
DEFAULT_EPISODES = 3
DEFAULT_TOLERANCE_DEG = 0.5


def default_path() -> Path:
    """The baseline file shipped with the package."""
    return Path(str(resources.files("suspension.evaluation") / "baselines" / "peak_pitch.json"))


@dataclass(frozen=True)
class Row:
    """One controller on one step height."""

    controller: str
    height: float
    peak_pitch_deg: float
    successes: int
    episodes: int
    time_to_cross_s: float

    @classmethod
    def from_result(cls, result: ControllerResult, height: float) -> Row:
        """Summarise a harness result."""
        s = result.summary
        n = len(result.episodes)
        return cls(
            controller=result.controller,
            height=height,
            peak_pitch_deg=s["peak_pitch_deg"]["mean"],
            successes=round(s["success"]["mean"] * n),
            episodes=n,
            time_to_cross_s=s["time_to_cross_s"]["mean"],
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
) -> list[Row]:
    """Evaluate every controller on every height."""
    rows = []
    for name in controllers:
        for h in heights:
            scen = dataclasses.replace(base, step_height=h)
            rows.append(Row.from_result(evaluate(name, scen, episodes=episodes, on_episode=on_episode), h))
    return rows


def write(
    path: Path, rows: Sequence[Row], base: Scenario, heights: Sequence[float], episodes: int, tolerance: float
) -> None:
    """Write the baseline file atomically."""
    doc = {
        "description": "Regression table of peak pitch per controller and step height (see README).",
        "command": "suspension-eval baseline update",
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
        return self.status in ("WORSE", "SUCCESS CHANGED", "NO BASELINE", "MISSING")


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
        elif n.peak_pitch_deg > b.peak_pitch_deg + tolerance:
            status = "WORSE"
        elif n.peak_pitch_deg < b.peak_pitch_deg - tolerance:
            status = "better"
        else:
            status = "ok"
        out.append(Verdict(key[0], key[1], b, n, status))
    return out


def markdown(verdicts: Sequence[Verdict], tolerance: float) -> str:
    """The check's result as a markdown table."""

    def f(x: float | None) -> str:
        return "-" if x is None or not math.isfinite(x) else f"{x:.2f}"

    lines = [
        f"Peak-pitch regression check (tolerance {tolerance:g} deg; success must not change)",
        "",
        "| controller | step m | peak pitch deg (baseline) | peak pitch deg (now) | change | success (baseline) "
        "| success (now) | cross s (baseline) | cross s (now) | status |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for v in verdicts:
        b, n = v.baseline, v.now
        change = f"{n.peak_pitch_deg - b.peak_pitch_deg:+.2f}" if b and n else "-"
        lines.append(
            f"| {v.controller} | {v.height:.2f} | {f(b.peak_pitch_deg if b else None)} | "
            f"{f(n.peak_pitch_deg if n else None)} | {change} | "
            f"{f'{b.successes}/{b.episodes}' if b else '-'} | {f'{n.successes}/{n.episodes}' if n else '-'} | "
            f"{f(b.time_to_cross_s if b else None)} | {f(n.time_to_cross_s if n else None)} | {v.status} |"
        )
    failed = [v for v in verdicts if v.failed]
    lines += ["", f"**{len(failed)} of {len(verdicts)} rows failed.**" if failed else f"All {len(verdicts)} rows pass."]
    return "\n".join(lines)


def rows_from(doc: dict[str, Any]) -> list[Row]:
    """The rows of a loaded baseline."""
    return [
        Row(**{**r, "time_to_cross_s": math.nan if r["time_to_cross_s"] is None else r["time_to_cross_s"]})
        for r in doc["rows"]
    ]
