"""Results by terrain family: the terrain protocol's table, its paired differences and its JSON block.

Under a protocol that cycles through terrain families
(:attr:`suspension.task.protocol.Protocol.terrains`), each episode seed has
its family (:meth:`~suspension.task.protocol.Protocol.family`). The table has
one row per controller and one column per family, each cell holding:

* ``crossed``: crossings over that family's episodes (failures are counted
  here and never averaged into the figures);
* ``pitch`` / ``roll``: mean peak pitch and peak roll, deg, over the
  episodes that crossed;
* ``gap``: mean of peak pitch minus the world's own floor
  (``gap_to_floor_deg``), deg, where the episodes carry it.

Paired differences are against the passive springs, per family: controller
minus passive on the seeds both crossed, with the 95 % bootstrap interval of
:mod:`suspension.evaluation.stats` (an interval whose top is at or below 0
means no worse than the springs).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from suspension.evaluation.harness import ControllerResult
from suspension.evaluation.stats import PairedDifference, paired
from suspension.task.protocol import Protocol

GROUP = (("crossed", ""), ("pitch", "peak_pitch_deg"), ("roll", "peak_roll_deg"), ("gap", "gap_to_floor_deg"))
"""Each family's columns: (heading, metric averaged over crossing episodes; none for the crossing count)."""
BY_FAMILY_TITLE = (
    "By terrain family, per cell: crossed, then over the crossings mean peak pitch / peak roll / gap to the "
    "world's floor, deg:"
)
BASELINE = "passive"
"""The controller every other is paired against."""


def by_family(results: Sequence[ControllerResult], protocol: Protocol) -> dict[str, dict[str, list[Any]]]:
    """Episodes grouped as ``{family: {controller: [episode, ...]}}``, families in the protocol's order."""
    assert protocol.terrains is not None
    out: dict[str, dict[str, list[Any]]] = {f: {} for f in protocol.terrains}
    for r in results:
        for e in r.episodes:
            family = protocol.family(e.seed)
            assert family is not None
            out[family].setdefault(r.controller, []).append(e)
    return {f: v for f, v in out.items() if v}


def _mean(episodes: Sequence[Any], metric: str) -> float:
    vals = [float(e.metrics[metric]) for e in episodes if e.metrics.get("success") and metric in e.metrics]
    vals = [v for v in vals if math.isfinite(v)]
    return sum(vals) / len(vals) if vals else math.nan


def _crossed(episodes: Sequence[Any]) -> str:
    return f"{sum(bool(e.metrics.get('success')) for e in episodes)}/{len(episodes)}"


def family_summary(results: Sequence[ControllerResult], protocol: Protocol) -> dict[str, Any]:
    """The JSON block: per family and controller, the crossing count and each group metric's mean."""
    out: dict[str, Any] = {}
    for family, per in by_family(results, protocol).items():
        out[family] = {
            name: {
                "episodes": len(eps),
                "crossed": sum(bool(e.metrics.get("success")) for e in eps),
                **{metric: _mean(eps, metric) for _, metric in GROUP if metric},
            }
            for name, eps in per.items()
        }
        out[family]["pairs_against_passive"] = [
            {"a": p.a, "b": p.b, "metric": p.metric, "mean": p.difference.mean, "low": p.difference.low,
             "high": p.difference.high, "n": p.difference.n, "excluded": p.excluded}
            for p in family_pairs(per)
        ]
    return out


def family_pairs(per: Mapping[str, Sequence[Any]], metric: str = "peak_pitch_deg") -> list[PairedDifference]:
    """Each controller minus passive on one family's seeds (none without a passive row)."""
    if BASELINE not in per:
        return []
    base = {e.seed: e.metrics for e in per[BASELINE]}
    return [
        paired(name, BASELINE, {e.seed: e.metrics for e in eps}, base, metric)
        for name, eps in per.items()
        if name != BASELINE
    ]


def _fmt(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.2f}"


def family_rows(results: Sequence[ControllerResult], protocol: Protocol) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the by-family table (columns ``family crossed``, ``family pitch``, ...)."""
    groups = by_family(results, protocol)
    header = ["controller", *groups]
    rows = []
    for r in results:
        row = [r.controller]
        for per in groups.values():
            eps = per.get(r.controller, [])
            row.append(f"{_crossed(eps)} " + " / ".join(_fmt(_mean(eps, m)) for _, m in GROUP[1:]))
        rows.append(row)
    return header, rows


def family_lines(results: Sequence[ControllerResult], protocol: Protocol, *, markdown: bool) -> list[str]:
    """The by-family table (markdown or aligned text), each family's world count, and the pairs against passive."""
    groups = by_family(results, protocol)
    if not groups:
        return []
    header, rows = family_rows(results, protocol)
    if markdown:
        table = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
        table += ["| " + " | ".join(r) + " |" for r in rows]
    else:
        widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
        table = ["  ".join(c.ljust(w) for c, w in zip(header, widths, strict=True)).rstrip()]
        table.append("  ".join("-" * w for w in widths))
        table += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines = ["", BY_FAMILY_TITLE]
    lines += ["", *table, ""]
    lines.append("Peak pitch against passive per family (controller - passive, deg, 95% bootstrap, shared crossings):")
    for family, per in groups.items():
        for p in family_pairs(per):
            lines.append(f"  {family}: {p.a} - {p.b}: {p.difference} over {p.difference.n} ({p.excluded} dropped): "
                         f"{p.verdict}")
    return lines

