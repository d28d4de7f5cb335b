"""Render evaluation results: text and markdown tables, JSON, CSV, and their safe writing.

Every table carries the scenario and the plant settings it was run on, so a
number is never shown without the physics that produced it. Success comes
first: the ``crossed`` column counts every episode and ``failures`` names how
the others ended; every other figure is over the episodes that crossed only
(``-`` when none did), and the failed episodes are listed under the table.
The default table fits 120 columns; ``wide`` adds every other metric.

Files are written with :func:`suspension.outputs.write_files`: everything is
rendered first, then written to temporary names and renamed, and a failure or
an interrupt removes what the batch wrote and the directories it created.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

from suspension.evaluation.harness import ControllerResult
from suspension.evaluation.metrics import BOOL_METRICS, METRICS, TRACE_COLUMNS, TRACE_UNITS, csv_header
from suspension.evaluation.sweep import failure_counts
from suspension.task.protocol import Protocol
from suspension.task.scenario import Scenario

SCHEMA_VERSION = 2

# (header, metric, format) of the default comparison table's columns (fits 120 columns).
TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("crossed", "success", "rate"),
    ("failures", "failures", "failures"),
    ("peak pitch deg", "peak_pitch_deg", "range"),
    ("rms deg", "rms_pitch_deg", "mean"),
    ("roll deg", "peak_roll_deg", "mean"),
    ("cross s", "time_to_cross_s", "mean"),
    ("energy J", "link_energy_j", "mean"),
    ("ctrl us", "ctrl", "ctrl"),
)
# ``--wide``: every metric of the table.
WIDE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("crossed", "success", "rate"),
    ("failures", "failures", "failures"),
    ("peak pitch deg", "peak_pitch_deg", "range"),
    ("rms pitch deg", "rms_pitch_deg", "mean"),
    ("peak roll deg", "peak_roll_deg", "mean"),
    ("speed mean/min m/s", "speed", "speed"),
    ("backwards s", "time_backwards_s", "mean"),
    ("cross s", "time_to_cross_s", "mean"),
    ("link energy J", "link_energy_j", "mean"),
    ("peak torque N m", "peak_link_torque_nm", "mean"),
    (">20 deg", "exceeded_20deg", "rate"),
    ("est err deg", "est_pitch_rms_err_deg", "mean"),
    ("terrain err cm", "perc", "perc"),
    ("ctrl us p50/p99", "ctrl", "ctrl"),
)


def _fmt(x: float, digits: int = 2) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.{digits}f}"


def _cell(res: ControllerResult, summary: Mapping[str, Mapping[str, float]], metric: str, kind: str) -> str:
    n = len(res.episodes)
    if kind == "failures":
        return failure_counts([e.metrics for e in res.episodes]) or "-"
    if kind == "rate":
        hits = round(summary[metric]["mean"] * n)
        return f"{hits}/{n}"
    if not any(e.metrics["success"] for e in res.episodes):
        return "-"  # no episode crossed: no figures, never those of the failed runs
    if kind == "range":
        s = summary[metric]
        if sum(bool(e.metrics["success"]) for e in res.episodes) == 1:
            return _fmt(s["mean"])
        return f"{_fmt(s['mean'])} [{_fmt(s['min'])}-{_fmt(s['max'])}]"
    if kind == "speed":
        return f"{_fmt(summary['speed_mean_ms']['mean'])}/{_fmt(summary['speed_min_ms']['mean'])}"
    if kind == "perc":  # approach RMS / RMS at the wheels' arrivals
        approach, arrival = summary["perc_distance_rms_err_cm"]["mean"], summary["perc_distance_arrival_err_cm"]["mean"]
        return f"{_fmt(approach, 1)}/{_fmt(arrival, 1)}"
    if kind == "ctrl":
        return f"{_fmt(summary['ctrl_time_median_us']['mean'], 0)}/{_fmt(summary['ctrl_time_p99_us']['mean'], 0)}"
    return _fmt(summary[metric]["mean"])


def table_rows(
    results: Sequence[ControllerResult], floor_deg: float | None, *, wide: bool = False
) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the comparison table (``wide``: every metric)."""
    columns = WIDE_COLUMNS if wide else TABLE_COLUMNS
    header = ["controller", *(h for h, _, _ in columns)]
    if floor_deg is not None:
        header.insert(4, "floor deg")
    rows = []
    for res in results:
        summ = res.summary
        row = [res.controller, *(_cell(res, summ, m, k) for _, m, k in columns)]
        if floor_deg is not None:
            row.insert(4, _fmt(floor_deg))
        rows.append(row)
    return header, rows


def failure_lines(results: Sequence[ControllerResult]) -> list[str]:
    """One line per failed episode: controller, seed and how it failed (empty when every episode crossed)."""
    return [
        f"failed: {r.controller} seed {e.seed}: {e.metrics['failure']}"
        for r in results
        for e in r.episodes
        if not e.metrics["success"]
    ]


def statistics(results: Sequence[ControllerResult], metric: str = "peak_pitch_deg") -> dict[str, Any]:
    """Per controller the success rate (Wilson) and the metric's mean (bootstrap), and every paired difference."""
    from suspension.evaluation import stats

    per: dict[str, Any] = {}
    for r in results:
        ok = [e for e in r.episodes if e.metrics["success"]]
        rate = stats.wilson(len(ok), len(r.episodes))
        mean = stats.mean_interval([float(e.metrics[metric]) for e in ok])
        per[r.controller] = {
            "success": {"rate": rate.mean, "low": rate.low, "high": rate.high, "n": rate.n},
            metric: {"mean": mean.mean, "low": mean.low, "high": mean.high, "n": mean.n},
        }
    by_seed = {r.controller: {e.seed: e.metrics for e in r.episodes} for r in results}
    pairs = [
        {
            "a": p.a,
            "b": p.b,
            "metric": p.metric,
            "mean": p.difference.mean,
            "low": p.difference.low,
            "high": p.difference.high,
            "n": p.difference.n,
            "excluded": p.excluded,
            "verdict": p.verdict,
        }
        for p in stats.all_pairs(by_seed, metric)
    ]
    return {"confidence": stats.CONFIDENCE, "metric": metric, "controllers": per, "paired": pairs}


def statistics_lines(
    results: Sequence[ControllerResult], *, markdown: bool = False, protocol: Protocol | None = None
) -> list[str]:
    """The statistics as text: success and mean with 95% intervals, then the paired differences."""
    if not results or max(len(r.episodes) for r in results) < 2:
        return []
    doc = statistics(results)
    bar = "- " if markdown else ""
    spread = (
        "the seeds draw worlds (the protocol below)"
        if protocol is not None and protocol.randomised
        else "the seeds change only the IMU noise, so this is sensor-noise spread, not the world's"
    )
    lines = [
        f"{bar}95% intervals ({spread}): crossed (Wilson), peak pitch mean over crossing episodes (bootstrap, BCa):",
    ]
    for name, s in doc["controllers"].items():
        rate, pk = s["success"], s["peak_pitch_deg"]
        mean = f"{pk['mean']:.2f} [{pk['low']:.2f}, {pk['high']:.2f}] deg" if pk["n"] else "-"
        lines.append(
            f"{bar}  {name}: crossed {rate['rate'] * 100:.0f}% [{rate['low'] * 100:.0f}, {rate['high'] * 100:.0f}], "
            f"peak pitch {mean}"
        )
    if doc["paired"]:
        lines.append(f"{bar}paired peak-pitch differences on the same seeds (a - b, deg, seeds both crossed):")
        for p in doc["paired"]:
            diff = f"{p['mean']:+.2f} [{p['low']:+.2f}, {p['high']:+.2f}]" if p["n"] else "-"
            dropped = f", {p['excluded']} seeds dropped (a failure)" if p["excluded"] else ""
            lines.append(f"{bar}  {p['a']} - {p['b']}: {diff} over {p['n']}{dropped}: {p['verdict']}")
    return lines


def floor_note(floor_deg: float | None, protocol: Protocol | None) -> list[str]:
    """What the floor column means when the worlds are drawn (a reference, not each world's bound)."""
    if floor_deg is None or protocol is None or not protocol.randomised:
        return []
    if protocol.terrains is not None:
        return [
            "floor deg: of the base scenario's square, sharp step, a reference only: the worlds are other terrains "
            "(each world's own floor is behind the by-family table's gap)"
        ]
    return [
        "floor deg: of the base scenario's square, sharp step (the reference of this run; each world's face is "
        "yawed or rounded, which the floor does not model)"
    ]


def figures_note() -> str:
    """What the figures are taken over (printed under every table)."""
    return "figures over the episodes that crossed; crossed and failures count every episode"


def settings_lines(scenario: Scenario, episodes: int, protocol: Protocol | None = None) -> list[str]:
    """The scenario and plant settings, as short lines for a table's caption (and the protocol's draws)."""
    p = scenario.plant()
    drawn = protocol is not None and bool(protocol.randomised)
    head = "base scenario (the protocol below draws each seed's world from it)" if drawn else "scenario"
    return [
        f"{head}: {scenario.caption()}, rover {scenario.rover}, approach {scenario.approach:.2f} m, "
        f"speed {scenario.speed:.2f} m/s, payload {scenario.payload_kg:.1f} kg, imu {scenario.imu_noise} "
        f"({scenario.estimator}), terrain perception {scenario.perception}, "
        f"seeds {scenario.seed}..{scenario.seed + episodes - 1}, time limit {scenario.limit():.1f} s",
        f"plant: timestep {p.timestep * 1e3:.2f} ms {p.integrator}, {p.cone} cone, friction {p.friction:g} "
        f"(torsional {p.torsional_friction:g}, rolling {p.rolling_friction:g}), contact solref "
        f"({p.contact_timeconst:g}, {p.contact_dampratio:g}) solimp {list(p.contact_solimp)}",
        f"actuation: servo P/I/D {p.servo_kp:g}/{p.servo_ki:g}/{p.servo_kd:g} limit {p.servo_torque_limit:g} N m; "
        f"passive spring {p.spring_rate:g} N m/rad damping {p.spring_damping:g} N m s/rad; wheels kv {p.wheel_kv:g} "
        f"limit {p.wheel_torque_limit:g} N m; control {p.control_hz:g} Hz, IMU {p.imu_hz:g} Hz",
        *scenario.world_lines(),
        *(protocol.lines() if drawn and protocol is not None else []),
        *([f"faults: {'; '.join(f.spec() for f in scenario.faults)}"] if scenario.faults else []),
    ]


def format_table(
    results: Sequence[ControllerResult],
    scenario: Scenario,
    floor_deg: float | None,
    *,
    wide: bool = False,
    protocol: Protocol | None = None,
) -> str:
    """Aligned plain-text comparison table with its failures and settings."""
    header, rows = table_rows(results, floor_deg, wide=wide)
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(header, widths, strict=True)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines += _family_block(results, protocol, markdown=False)
    return "\n".join([*lines, "", *_captions(results, scenario, floor_deg, protocol, markdown=False)])


def format_markdown(
    results: Sequence[ControllerResult],
    scenario: Scenario,
    floor_deg: float | None,
    *,
    wide: bool = False,
    protocol: Protocol | None = None,
) -> str:
    """Markdown comparison table with its failures and settings."""
    header, rows = table_rows(results, floor_deg, wide=wide)
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += _family_block(results, protocol, markdown=True)
    return "\n".join([*lines, "", *_captions(results, scenario, floor_deg, protocol, markdown=True)])


def _family_block(results: Sequence[ControllerResult], protocol: Protocol | None, *, markdown: bool) -> list[str]:
    """The by-family table under a protocol that draws terrain families (nothing otherwise)."""
    if protocol is None or protocol.terrains is None:
        return []
    from suspension.evaluation.families import family_lines

    return family_lines(results, protocol, markdown=markdown)


def _captions(
    results: Sequence[ControllerResult],
    scenario: Scenario,
    floor_deg: float | None,
    protocol: Protocol | None,
    *,
    markdown: bool,
) -> list[str]:
    """What a table's figures are over, its failures, statistics and settings (markdown: as a list)."""
    n = len(results[0].episodes) if results else 0
    bullet = "- " if markdown else ""
    notes = [figures_note(), *floor_note(floor_deg, protocol), *failure_lines(results)]
    settings = settings_lines(scenario, n, protocol)
    stats = statistics_lines(results, markdown=markdown, protocol=protocol)
    return [*(bullet + x for x in notes), *stats, *(bullet + x for x in settings)]


def _clean(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def to_json_document(
    results: Sequence[ControllerResult], scenario: Scenario, floor_deg: float | None, protocol: Protocol | None = None
) -> dict[str, Any]:
    """The JSON document (schema documented in docs/cli.md; NaN becomes null).

    With a protocol that draws worlds, every episode carries its world's drawn values (``world``),
    recomputed from the protocol and the seed, so each number can be rerun on its own world.
    """
    drawn = protocol.randomised if protocol is not None else ()

    def episode(e: Any) -> dict[str, Any]:
        out: dict[str, Any] = {"seed": e.seed, "metrics": e.metrics}
        if protocol is not None and drawn:
            w = protocol.world(scenario, e.seed)
            out["world"] = {k: getattr(w, k) for k in (*drawn, "perception")}
            if protocol.terrains is not None:
                out["world"]["step_height"] = w.step_height
                out["world"]["terrain_params"] = dict(w.terrain_params)
        return out

    doc = {
        "schema_version": SCHEMA_VERSION,
        "protocol": protocol.as_dict() if protocol is not None else None,
        "scenario": scenario.as_dict(),
        "floor_deg": floor_deg,
        "metrics": METRICS,
        "summary_over": "summary: outcome rates over every episode, every other metric over crossing episodes only",
        "statistics": statistics(results),
        **({"families": _families_json(results, protocol)} if protocol is not None and protocol.terrains else {}),
        "controllers": {
            r.controller: {
                "outcomes": r.outcomes,
                "summary": r.summary,
                "episodes": [episode(e) for e in r.episodes],
            }
            for r in results
        },
    }
    return dict(_clean(doc))


def _families_json(results: Sequence[ControllerResult], protocol: Protocol) -> dict[str, Any]:
    from suspension.evaluation.families import family_summary

    return family_summary(results, protocol)


def format_json(
    results: Sequence[ControllerResult],
    scenario: Scenario,
    floor_deg: float | None,
    *,
    wide: bool = False,
    protocol: Protocol | None = None,
) -> str:
    """:func:`to_json_document` as text (``wide`` is accepted for a common signature; JSON has every metric)."""
    del wide
    return json.dumps(to_json_document(results, scenario, floor_deg, protocol), indent=2, allow_nan=False)


def format_csv(
    results: Sequence[ControllerResult],
    scenario: Scenario,
    floor_deg: float | None,
    *,
    wide: bool = False,
    protocol: Protocol | None = None,
) -> str:
    """One row per episode: controller, seed, floor and every metric.

    The third column, ``floor_deg``, is the run's reference floor (the base scenario's step, as in the
    tables); the episode's own ``floor_deg`` metric (its world's floor) is headed ``world_floor_deg``
    so that no two columns share a name.
    """
    del scenario, wide, protocol
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["controller", "seed", "floor_deg", *(("world_" + k) if k == "floor_deg" else k for k in METRICS)])
    for r in results:
        for e in r.episodes:
            vals = [int(e.metrics[k]) if k in BOOL_METRICS else e.metrics[k] for k in METRICS]
            writer.writerow([r.controller, e.seed, "" if floor_deg is None else floor_deg, *vals])
    return buf.getvalue()


def trace_csv(trace: Mapping[str, Any]) -> str:
    """A trace as CSV text: columns of :data:`TRACE_COLUMNS` in the reports' units, named in each header."""
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow([csv_header(c) for c in TRACE_COLUMNS])
    scaled = [trace[c] * TRACE_UNITS[c][1] for c in TRACE_COLUMNS]
    for i in range(len(trace["t"])):
        writer.writerow([f"{float(col[i]):.6g}" for col in scaled])
    return buf.getvalue()
