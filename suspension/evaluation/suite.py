"""The scenario suite: five-bar controllers against the rocker-bogie on four terrains.

Each (rover, controller) pair runs on the 32 cm step, the 32 cm drop, a 20 cm
step under the left wheels only (a 32 cm one would roll the chassis past 25
deg before any suspension could help) and rough ground of 3 cm RMS, for the
same seeds, and the table reports peak pitch and peak roll over the episodes
that crossed, how many crossed, and how the others failed (stalled at a face,
flipped, a bogie overturned). The rocker-bogie is passive, so only ``passive``
drives it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from suspension.controllers import make
from suspension.evaluation.parallel import Job, JobResult, run_jobs
from suspension.evaluation.sweep import failure_counts
from suspension.task.scenario import Scenario

SUITE: tuple[tuple[str, dict[str, Any]], ...] = (
    ("step", {"terrain": "step", "step_height": 0.32}),
    ("drop", {"terrain": "drop", "step_height": 0.32}),
    ("asymmetric-step", {"terrain": "asymmetric-step", "step_height": 0.2}),
    ("rough", {"terrain": "rough", "roughness": 0.03}),
)
"""The suite's default terrains."""
EXTRA: tuple[tuple[str, dict[str, Any]], ...] = (
    ("flat", {"terrain": "flat", "step_height": 0.0}),
    ("ditch", {"terrain": "ditch", "step_height": 0.2}),
    ("steps", {"terrain": "steps", "step_height": 0.25}),
    ("slope", {"terrain": "slope", "step_height": 0.0}),
    ("rocks", {"terrain": "rocks", "step_height": 0.0}),
)
"""The other registered terrains, each at its default parameters (``suite --terrain`` picks any of them)."""
CATALOGUE: dict[str, dict[str, Any]] = dict((*SUITE, *EXTRA))
"""Every terrain the suite can run, by name."""
CAPTIONS = {
    "step": "step 0.32 m",
    "drop": "drop 0.32 m",
    "asymmetric-step": "asymmetric step 0.20 m (left wheels)",
    "rough": "rough ground 0.03 m RMS",
    "flat": "flat ground",
    "ditch": "ditch 0.40 m wide, 0.20 m deep",
    "steps": "steps up to 0.25 m (seeded)",
    "slope": "slope 15 deg, no cross-slope",
    "rocks": "three rocks of 8-15 cm (left, right, across)",
}


def select(names: Sequence[str] | None) -> tuple[tuple[str, dict[str, Any]], ...]:
    """The suite's cells for ``names`` (default: :data:`SUITE`), refusing an unknown name with the choices."""
    if names is None:
        return SUITE
    from suspension.settings import check_choice

    for n in names:
        check_choice("suite terrain", n, CATALOGUE)
    return tuple((n, CATALOGUE[n]) for n in names)


@dataclass(frozen=True)
class SuiteCell:
    """One (rover, controller, scenario) cell."""

    rover: str
    controller: str
    scenario: str
    peak_pitch: float
    """Mean peak pitch over the episodes that crossed, deg (NaN if none did)."""
    peak_roll: float
    """Mean peak roll over the episodes that crossed, deg (NaN if none did)."""
    successes: int
    overturns: int
    episodes: int
    failures: str = ""
    """The failed episodes by outcome (``3 stalled``; ``""`` if every one crossed)."""


def pairs(controllers: Sequence[str]) -> list[tuple[str, str]]:
    """(rover, controller) pairs: every controller on the five-bar, the passive ones on the rocker-bogie."""
    out = [("fivebar", c) for c in controllers]
    out += [("rocker-bogie", c) for c in controllers if make(c).actuation == "passive"]
    return out


def run_suite(
    base: Scenario,
    controllers: Sequence[str],
    seeds: int,
    *,
    jobs_n: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    on_result: Callable[[JobResult], None] | None = None,
    terrains: Sequence[tuple[str, dict[str, Any]]] = SUITE,
) -> list[SuiteCell]:
    """Run the suite (on ``terrains``: default the four of :data:`SUITE`)."""
    plan = []
    for rover, ctrl in pairs(controllers):
        for name, fields in terrains:
            scen = dataclasses.replace(base, rover=rover, **fields)
            plan.append((rover, ctrl, name, [Job(ctrl, scen, scen.seed + k) for k in range(seeds)]))
    jobs = [j for *_, js in plan for j in js]
    results = run_jobs(jobs, jobs_n=jobs_n, backend=backend, ray_address=ray_address, on_result=on_result)
    cells = []
    i = 0
    for rover, ctrl, name, js in plan:
        rs = results[i : i + len(js)]
        i += len(js)
        m = [r.metrics for r in rs]
        ok = [e for e in m if e["success"]]  # failures are counted, never averaged in
        cells.append(
            SuiteCell(
                rover,
                rs[0].label or ctrl if rs else ctrl,
                name,
                float(np.mean([e["peak_pitch_deg"] for e in ok])) if ok else math.nan,
                float(np.mean([e["peak_roll_deg"] for e in ok])) if ok else math.nan,
                len(ok),
                sum(bool(e["overturned"]) for e in m),
                len(m),
                failure_counts(m),
            )
        )
    return cells


def markdown(cells: Sequence[SuiteCell]) -> str:
    """Rows (rover, controller); per scenario: peak pitch / peak roll (deg), successes, overturns."""
    names = list(dict.fromkeys(c.scenario for c in cells))
    lines = [
        "Suite terrains: " + ", ".join(CAPTIONS[n] for n in names) + ".",
        "",
        "Peak pitch / peak roll (deg) over the episodes that crossed; crossed/episodes; failures by outcome.",
        "",
        "| rover | controller | " + " | ".join(f"{n}: pitch / roll deg, crossed" for n in names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    for rover, ctrl in dict.fromkeys((c.rover, c.controller) for c in cells):
        row = []
        for n in names:
            c = next(x for x in cells if (x.rover, x.controller, x.scenario) == (rover, ctrl, n))
            figures = f"{c.peak_pitch:.1f} / {c.peak_roll:.1f}" if c.successes else "-"
            fails = f" ({c.failures})" if c.failures else ""
            row.append(f"{figures}, {c.successes}/{c.episodes}{fails}")
        lines.append(f"| {rover} | {ctrl} | " + " | ".join(row) + " |")
    return "\n".join(lines)
