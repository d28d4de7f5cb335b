"""The committed regression table of peak pitch, and the check against it.

The baseline holds, per protocol, controller and step height (for a protocol
that draws terrain families, per family instead), the mean peak pitch over the
crossing seeds, its spread, the number of successful episodes
and the mean time to cross, for fixed seeds. Each row's tolerance comes from
its own seed spread: two standard errors of its mean (at least
:data:`MIN_TOLERANCE_DEG`). The check reruns every registered controller on the
same scenarios and fails when a row's peak pitch is worse than its baseline by
more than its tolerance, **or better by more than it** (the code changed: update
the baseline, so the table tracks the code), when its success count changes,
or when a registered controller has no row.

**Rounding.** Reruns are bit-identical on one machine, not across machines:
numpy's matrix products and solves go through OpenBLAS, whose kernel (chosen
for the CPU) fixes the order of the sums and whether they fuse multiply-adds.
The PID and the passive springs move by ~1e-6 deg across kernels; the MPC,
whose QP meets contact and joint limits, turns the same last-bit differences
into a different episode, up to 0.2 deg on one seed. So ``baseline update``
reruns the table under other kernels (:data:`ALT_KERNELS`, in subprocesses
with ``OPENBLAS_CORETYPE``), records each row's *rounding spread*, the largest
difference of its mean from this machine's, and the range of its success
counts, and widens the row's tolerance to at least
:data:`ROUNDING_SPREAD_FACTOR` times the spread; the check accepts any success
count in the range. A check on another machine then fails for a changed code
path, not for another CPU.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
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
ALT_KERNELS = ("Prescott", "Sandybridge")
"""OpenBLAS kernels ``baseline update`` reruns the table under (every x86-64 CPU with AVX runs both)."""
ROUNDING_SPREAD_FACTOR = 2.0
"""A row's tolerance is at least this many times its rounding spread (a third kernel may differ more)."""


FIELD_HEIGHTS = (0.32,)
"""Step height of a world-drawing protocol's table (its 20 worlds per row are the spread)."""
FIELD_EPISODES = 20
TERRAIN_EPISODES = 3
"""Worlds per family of a terrain-family protocol's table (seeds 0-2 of each family: 27 worlds in all for
nine families, about four minutes for four controllers on two cores' one)."""


def protocol_plan(protocol: Any) -> tuple[list[float], int, list[str]]:
    """(heights, episodes per row, families) of a protocol's table.

    The paper's three heights x 3 seeds; a world-drawing protocol's 0.32 m x 20 worlds; a terrain-family
    protocol's families x :data:`TERRAIN_EPISODES` worlds each (every family draws its own heights).
    """
    if protocol.terrains is not None:
        return [], TERRAIN_EPISODES, list(protocol.terrains)
    if protocol.randomised:
        return list(FIELD_HEIGHTS), FIELD_EPISODES, []
    return list(DEFAULT_HEIGHTS), DEFAULT_EPISODES, []


def default_path(protocol: str = "paper") -> Path:
    """The baseline file shipped with the package for ``protocol`` (``peak_pitch.json`` for the paper's)."""
    name = "peak_pitch.json" if protocol == "paper" else f"peak_pitch_{protocol}.json"
    return Path(str(resources.files("suspension.evaluation") / "baselines" / name))


@dataclass(frozen=True)
class Row:
    """One controller on one step height, or on one terrain family's worlds."""

    controller: str
    height: float
    """Step height, m (0 on a family's row: each of its worlds draws its own)."""
    peak_pitch_deg: float
    successes: int
    episodes: int
    time_to_cross_s: float
    peak_pitch_sd: float = math.nan
    """Standard deviation of peak pitch over the crossing seeds, deg (NaN in files made before it was kept)."""
    tolerance_deg: float | None = None
    """This row's tolerance, deg: from its own seed spread (``None``: the file's flat tolerance)."""
    rounding_spread_deg: float | None = None
    """Largest difference of this row's mean under another BLAS kernel from this one's, deg (``None``: not
    measured)."""
    successes_min: int | None = None
    """Fewest successes seen across the kernels (``None``: not measured; the count must then not change)."""
    successes_max: int | None = None
    """Most successes seen across the kernels."""
    family: str | None = None
    """The terrain family of a terrain-family protocol's row (``None``: a step height's row)."""

    @property
    def key(self) -> tuple[str, float, str]:
        """What identifies the row in its table: controller, height, family."""
        return (self.controller, self.height, self.family or "")

    def with_rounding(self, others: Sequence[Row]) -> Row:
        """This row with its rounding spread from the same row rerun under other kernels, tolerance widened."""
        spread = max((abs(o.peak_pitch_deg - self.peak_pitch_deg) for o in others), default=0.0)
        if not math.isfinite(spread):
            spread = 0.0  # a row with no crossing on some kernel: the success range says it
        counts = [self.successes, *(o.successes for o in others)]
        tol = max(self.tolerance_deg or MIN_TOLERANCE_DEG, ROUNDING_SPREAD_FACTOR * spread)
        return dataclasses.replace(
            self,
            rounding_spread_deg=round(spread, 4),
            successes_min=min(counts),
            successes_max=max(counts),
            tolerance_deg=round(tol, 4),
        )

    @classmethod
    def from_result(cls, result: ControllerResult, height: float, family: str | None = None) -> Row:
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
            family=family,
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
    families: Sequence[str] = (),
    protocol: Any = None,
) -> list[Row]:
    """Evaluate every controller on every height, or on every terrain family.

    A height's episodes run in ``world`` (the protocol's); a family's in ``protocol`` restricted to that
    family, so its seeds 0, 1, ... draw that family's worlds.
    """
    rows = []
    for name in controllers:
        for h in heights:
            scen = dataclasses.replace(base, step_height=h)
            res = evaluate(name, scen, episodes=episodes, on_episode=on_episode, world=world)
            rows.append(Row.from_result(res, h))
        for fam in families:
            res = evaluate(
                name, base, episodes=episodes, on_episode=on_episode, world=protocol.restricted((fam,)).world
            )
            rows.append(Row.from_result(res, 0.0, fam))
    return rows


def write(
    path: Path,
    rows: Sequence[Row],
    base: Scenario,
    heights: Sequence[float],
    episodes: int,
    tolerance: float,
    protocol: str = "paper",
    families: Sequence[str] = (),
) -> None:
    """Write the baseline file atomically."""
    doc: dict[str, Any] = {
        "description": "Regression table of peak pitch per controller and step height (see README).",
        "command": "suspension-eval baseline update" + ("" if protocol == "paper" else f" --protocol {protocol}"),
        "protocol": protocol,
        "tolerance_deg": tolerance,
        "episodes": episodes,
        "heights": list(heights),
        **({"families": list(families)} if families else {}),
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
    family: str = ""
    """The row's terrain family ("" on a step height's row)."""

    @property
    def failed(self) -> bool:
        """Whether this row fails the check."""
        return self.status != "ok"


def row_tolerance(row: Row, default: float) -> float:
    """A row's own tolerance, or the file's flat one for rows made before rows kept theirs."""
    return default if row.tolerance_deg is None else row.tolerance_deg


def _successes_ok(b: Row, successes: int) -> bool:
    """Whether a rerun's success count matches the baseline row's (its range across kernels, if measured)."""
    if b.successes_min is None or b.successes_max is None:
        return successes == b.successes
    return b.successes_min <= successes <= b.successes_max


def rerun_under_kernels(protocol: str, controllers: Sequence[str], progress: bool = False) -> dict[str, list[Row]]:
    """The table rerun under each of :data:`ALT_KERNELS` (``baseline update --no-rounding``, a subprocess each).

    Returns an empty mapping on a CPU other than x86-64 (its OpenBLAS has other kernels), so the rows
    keep their seed-spread tolerances there.

    Raises:
        RuntimeError: If a rerun fails.
    """
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return {}
    out: dict[str, list[Row]] = {}
    with tempfile.TemporaryDirectory(prefix="suspension-baseline-") as tmp:
        for kernel in ALT_KERNELS:
            path = Path(tmp) / f"{kernel}.json"
            cmd = [sys.executable, "-m", "suspension.evaluation.cli", "baseline", "update", "--protocol", protocol]
            cmd += ["--file", str(path), "--no-rounding", "--controller", ",".join(controllers)]
            cmd += [] if progress else ["--no-progress"]
            if progress:
                print(f"rerunning the table under OpenBLAS kernel {kernel}", file=sys.stderr, flush=True)
            env = {**os.environ, "OPENBLAS_CORETYPE": kernel}
            done = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=None if progress else subprocess.PIPE)
            if done.returncode != 0:
                err = (done.stderr or b"").decode(errors="replace").strip().splitlines()
                raise RuntimeError(f"the rerun under kernel {kernel} failed: {err[-1] if err else done.returncode}")
            out[kernel] = rows_from(load(path))
    return out


def with_rounding(rows: Sequence[Row], reruns: dict[str, list[Row]]) -> list[Row]:
    """Each row with its rounding spread and success range from ``reruns`` (rows unchanged if none)."""
    if not reruns:
        return list(rows)
    by_key = [{r.key: r for r in rr} for rr in reruns.values()]
    out = []
    for r in rows:
        out.append(r.with_rounding([k[r.key] for k in by_key if r.key in k]))
    return out


def compare(baseline: Sequence[Row], now: Sequence[Row], tolerance: float) -> list[Verdict]:
    """Verdicts for every (controller, height) in either table."""
    old = {r.key: r for r in baseline}
    new = {r.key: r for r in now}
    out = []
    for key in sorted(set(old) | set(new)):
        b, n = old.get(key), new.get(key)
        if b is None:
            status = "NO BASELINE"
        elif n is None:
            status = "MISSING"
        elif not _successes_ok(b, n.successes):
            status = "SUCCESS CHANGED"
        elif n.peak_pitch_deg > b.peak_pitch_deg + row_tolerance(b, tolerance):
            status = "WORSE"
        elif n.peak_pitch_deg < b.peak_pitch_deg - row_tolerance(b, tolerance):
            status = "BETTER: update the baseline"
        else:
            status = "ok"
        out.append(Verdict(key[0], key[1], b, n, status, key[2]))
    return out


def markdown(verdicts: Sequence[Verdict], tolerance: float) -> str:
    """The check's result as a markdown table."""

    def f(x: float | None) -> str:
        return "-" if x is None or not math.isfinite(x) else f"{x:.2f}"

    lines = [
        "Peak-pitch regression check (each row's tolerance from its seed spread and its rounding spread across BLAS "
        "kernels; success must stay within the counts seen across kernels)",
        "",
        "| controller | step m or family | peak pitch deg (baseline) | peak pitch deg (now) | change | tolerance deg "
        "| success (baseline) | success (now) | cross s (baseline) | cross s (now) | status |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for v in verdicts:
        b, n = v.baseline, v.now
        tol = f"{row_tolerance(b, tolerance):.2f}" if b else "-"
        succ = "-"
        if b:
            lo, hi = b.successes_min, b.successes_max
            succ = f"{b.successes}/{b.episodes}" + (f" ({lo}-{hi})" if lo is not None and lo != hi else "")
        change = f"{n.peak_pitch_deg - b.peak_pitch_deg:+.2f}" if b and n else "-"
        lines.append(
            f"| {v.controller} | {v.family or f'{v.height:.2f}'} | {f(b.peak_pitch_deg if b else None)} | "
            f"{f(n.peak_pitch_deg if n else None)} | {change} | {tol} | "
            f"{succ} | {f'{n.successes}/{n.episodes}' if n else '-'} | "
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


def families_of(doc: dict[str, Any]) -> list[str]:
    """The terrain families a loaded baseline's rows run over (none for a table of step heights)."""
    return list(doc.get("families", []))
