"""The faults suite: every controller against every named fault, per protocol.

Each (protocol, fault, controller) cell runs ``seeds`` episodes of the
protocol's scenario with that one fault injected (and a ``none`` row without
any, the reference) and reports how they ended (crossed, stalled, flipped,
overturned, timeout, or ``error`` when the episode raised), the peak pitch and
roll over the episodes that crossed, whether the controller detected anything
(and when, mean over the episodes), and how many commands were not finite
(every one must be). The suite fails (exit 1 from the CLI) on any error or
non-finite command.

Protocols are a registry (:data:`PROTOCOLS`, :func:`register_protocol`):
``paper`` is the 32 cm step as everywhere else. A field protocol registers
itself the same way (a name, a caption and a function from the base scenario
to the protocol's scenario) and is then a ``--protocol`` choice. The faults are
triggered by distance to the first face, so a protocol must have one.

``scan-dropout`` blacks out the loop's terrain scan; under the paper's exact
map (``--perception ideal``, the default) there is no scan, so it is listed but
not run there (:data:`NOT_APPLICABLE`); with ``--perception lidar`` or
``stereo`` it runs like every other fault.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from suspension.evaluation.parallel import Job, JobResult, run_job_episode, run_jobs
from suspension.evaluation.sweep import failure_counts
from suspension.task.faults import parse_fault
from suspension.task.protocol import load as load_protocol
from suspension.task.scenario import Scenario

FAULTS: tuple[str, ...] = (
    "none",
    "servo-limp:rear_left@-0.3",
    "servo-limp:front_left@-0.3",
    "servo-stuck:rear_left@-0.3",
    "servo-stuck:front_left@-0.3",
    "encoder-bias:rear_left@-0.3,bias=12",
    "imu-dropout@-0.3,for=1",
    "imu-spike@-0.3,for=0.02,gyro=300",
    "scan-dropout@-1.5,for=2",
)
"""The suite's faults (``none``: the fault-free reference), each from 0.3 m before the face unless stated."""
NOT_APPLICABLE = {"scan-dropout": "no scan under the exact map (--perception ideal)"}
"""Fault kinds that the exact map makes moot, and why (run with any other perception)."""


@dataclass(frozen=True)
class Protocol:
    """A named scenario the suite runs every fault on."""

    name: str
    """Registry name (``--protocol``)."""
    caption: str
    """A few words for the table."""
    scenario: Callable[[Scenario], Scenario]
    """The protocol's scenario from the base scenario (the CLI's speed, noise, seed...)."""
    world: Callable[[Scenario, int], Scenario] | None = None
    """Each episode's world from that scenario and its seed (a task protocol's ``world``; ``None``: the same)."""


PROTOCOLS: dict[str, Protocol] = {}
"""Registered protocols, by name."""


def register_protocol(protocol: Protocol) -> None:
    """Add a protocol to the suite (the hook a field protocol uses)."""
    if protocol.name in PROTOCOLS:
        raise ValueError(f"protocol {protocol.name!r} is already registered")
    PROTOCOLS[protocol.name] = protocol


def _step(base: Scenario) -> Scenario:
    return dataclasses.replace(base, terrain="step", step_height=0.32)


register_protocol(Protocol("paper", "32 cm step", _step))
register_protocol(
    Protocol(
        "field",
        "32 cm step, each seed's world drawn by the field protocol (lidar)",
        lambda base: dataclasses.replace(_step(base), perception=load_protocol("field").perception),
        lambda scen, seed: load_protocol("field").world(scen, seed),
    )
)


@dataclass(frozen=True)
class FaultCell:
    """One (protocol, fault, controller) cell."""

    protocol: str
    fault: str
    controller: str
    episodes: int
    crossed: int
    failures: str
    """Failed episodes by outcome (``2 stalled``; ``error`` counts episodes that raised)."""
    peak_pitch: float
    """Mean peak pitch over the episodes that crossed, deg (NaN if none did)."""
    peak_roll: float
    """Mean peak roll over the episodes that crossed, deg (NaN if none did)."""
    detected: int
    """Episodes in which the controller detected something."""
    detected_at: float
    """Mean time of the first detection over those episodes, s (NaN if none)."""
    fired_at: float
    """Mean time the fault fired, s (NaN for ``none`` or if it never fired)."""
    nonfinite: int
    """Commands that were not finite, over every episode (must be 0)."""
    errors: tuple[str, ...] = ()
    """The exceptions raised, if any."""


def fault_job(job: Job) -> JobResult:
    """Run one job, never raising: an exception becomes outcome ``error``; non-finite commands are counted."""
    try:
        ep, ctrl = run_job_episode(job)
        cmd = np.column_stack([ep.trace[f"cmd_{k}"] for k in ("rl", "rr", "fl", "fr")])
        nonfinite = int(np.sum(~np.all(np.isfinite(cmd), axis=1))) if ctrl.actuation == "servo" else 0
        first = ep.metrics.get("detected", "")
        metrics: dict[str, Any] = dict(ep.metrics, nonfinite_commands=nonfinite)
        metrics["detected_s"] = float(first.split(" at ")[1].split(" s")[0]) if first else math.nan
        return JobResult(job=job, metrics=metrics, label=job.controller)
    except Exception as exc:  # the suite names the failure instead of stopping
        text = f"{type(exc).__name__}: {exc}"
        return JobResult(
            job=job,
            metrics={"outcome": "error", "failure": text, "success": False, "nonfinite_commands": 0, "error": text},
            label=job.controller,
        )


def plan(base: Scenario, protocols: Sequence[str], faults: Sequence[str]) -> list[tuple[str, str, Scenario]]:
    """(protocol, fault spec, scenario) for every applicable fault; validated before anything runs."""
    out = []
    for p in protocols:
        proto = PROTOCOLS[p]
        scen = proto.scenario(base)
        exact = scen.perception == "ideal"
        for spec in faults:
            if spec != "none" and exact and parse_fault(spec).kind in NOT_APPLICABLE:
                continue
            fs = () if spec == "none" else (parse_fault(spec),)
            out.append((p, spec, dataclasses.replace(scen, faults=fs)))
    return out


def run_faults_suite(
    base: Scenario,
    controllers: Sequence[str],
    seeds: int,
    *,
    protocols: Sequence[str] = ("paper",),
    faults: Sequence[str] = FAULTS,
    jobs_n: int = 1,
    on_result: Callable[[JobResult], None] | None = None,
    monitor: bool = True,
) -> list[FaultCell]:
    """Run every controller against every fault on every protocol.

    ``monitor=False`` builds the active controllers without fault detection and safe behaviour
    (``--no-monitor``), to measure what those change.
    """
    cells_plan = [(p, f, s, c) for p, f, s in plan(base, protocols, faults) for c in controllers]
    opts = () if monitor else (("monitor", False),)

    def world(p: str, s: Scenario, seed: int) -> Scenario:
        w = PROTOCOLS[p].world
        return s if w is None else w(s, seed)

    jobs = [
        Job(c, world(p, s, s.seed + k), s.seed + k, opts if c != "passive" else ())
        for p, _, s, c in cells_plan
        for k in range(seeds)
    ]
    results = run_jobs(jobs, jobs_n=jobs_n, on_result=on_result, worker=fault_job)
    cells = []
    for n, (p, f, _, c) in enumerate(cells_plan):
        m = [r.metrics for r in results[n * seeds : (n + 1) * seeds]]
        ok = [e for e in m if e["success"]]
        errors = tuple(e["error"] for e in m if e["outcome"] == "error")
        normal = [e for e in m if e["outcome"] != "error"]
        fails = failure_counts(normal)
        if errors:
            fails = ", ".join(x for x in (fails, f"{len(errors)} error") if x)
        det = [e["detected_s"] for e in normal if math.isfinite(e.get("detected_s", math.nan))]
        fired = [float(e["fault_fired_s"]) for e in normal if e.get("fault_fired_s", "-") not in ("-", "")]
        cells.append(
            FaultCell(
                protocol=p,
                fault=f,
                controller=c,
                episodes=len(m),
                crossed=len(ok),
                failures=fails,
                peak_pitch=float(np.mean([e["peak_pitch_deg"] for e in ok])) if ok else math.nan,
                peak_roll=float(np.mean([e["peak_roll_deg"] for e in ok])) if ok else math.nan,
                detected=len(det),
                detected_at=float(np.mean(det)) if det else math.nan,
                fired_at=float(np.mean(fired)) if fired else math.nan,
                nonfinite=sum(int(e["nonfinite_commands"]) for e in m),
                errors=errors,
            )
        )
    return cells


def failed(cells: Sequence[FaultCell]) -> bool:
    """Whether any episode raised or any command was not finite."""
    return any(c.errors or c.nonfinite for c in cells)


def _cell_text(c: FaultCell) -> str:
    figures = f"{c.peak_pitch:.1f} / {c.peak_roll:.1f}" if c.crossed else "-"
    fails = f" ({c.failures})" if c.failures else ""
    det = f"; detected {c.detected}/{c.episodes} at {c.detected_at:.2f} s" if c.detected else ""
    bad = f"; {c.nonfinite} non-finite commands" if c.nonfinite else ""
    return f"{c.crossed}/{c.episodes} crossed{fails}, {figures}{det}{bad}"


def markdown(cells: Sequence[FaultCell], faults: Sequence[str] = FAULTS) -> str:
    """Per protocol a table: a row per fault, a column per controller."""
    lines: list[str] = []
    for p in dict.fromkeys(c.protocol for c in cells):
        ctrls = list(dict.fromkeys(c.controller for c in cells if c.protocol == p))
        lines += [
            f"Protocol {p} ({PROTOCOLS[p].caption}). Per cell: crossed/episodes (failures by outcome), peak pitch / "
            "peak roll deg over the episodes that crossed; when the controller detected a fault, in how many "
            "episodes and when (mean). Faults fire at the time in the `fired` column (mean).",
            "",
            "| fault | fired s | " + " | ".join(ctrls) + " |",
            "|---|---|" + "---|" * len(ctrls),
        ]
        for f in faults:
            row = [c for c in cells if c.protocol == p and c.fault == f]
            if not row:
                kind = parse_fault(f).kind
                lines.append(f"| {f} | - | " + " | ".join(f"not run: {NOT_APPLICABLE[kind]}" for _ in ctrls) + " |")
                continue
            fired = row[0].fired_at
            lines.append(
                f"| {f} | {'-' if not math.isfinite(fired) else f'{fired:.2f}'} | "
                + " | ".join(_cell_text(next(c for c in row if c.controller == k)) for k in ctrls)
                + " |"
            )
        lines.append("")
    errors = [(c, e) for c in cells for e in c.errors]
    if errors:
        lines += ["Errors:", *(f"- {c.controller}, {c.fault}: {e}" for c, e in errors)]
    return "\n".join(lines).rstrip()


def plot_png(cells: Sequence[FaultCell], faults: Sequence[str] = FAULTS) -> bytes:
    """Peak pitch per fault and controller (bars over crossing episodes); failed cells marked in red."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    protos = list(dict.fromkeys(c.protocol for c in cells))
    # Matplotlib's tab10 without its red: red marks failure.
    cycle = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]
    fig, axes = plt.subplots(len(protos), 1, figsize=(13, 5.2 * len(protos)), squeeze=False)
    for ax, p in zip(axes[:, 0], protos, strict=True):
        run = [f for f in faults if any(c.protocol == p and c.fault == f for c in cells)]
        ctrls = list(dict.fromkeys(c.controller for c in cells if c.protocol == p))
        width = 0.8 / max(1, len(ctrls))
        for j, k in enumerate(ctrls):
            xs = np.arange(len(run)) + (j - (len(ctrls) - 1) / 2) * width
            row = [next(c for c in cells if (c.protocol, c.fault, c.controller) == (p, f, k)) for f in run]
            heights = [c.peak_pitch if c.crossed else 0.0 for c in row]
            ax.bar(xs, heights, width, label=k, color=cycle[j % len(cycle)])
            for x, c in zip(xs, row, strict=True):
                if c.crossed < c.episodes:
                    ax.plot([x], [max(c.peak_pitch, 0.0) if c.crossed else 0.5], "x", color="red", ms=10, mew=2.2)
                    ax.annotate(
                        f"{c.crossed}/{c.episodes}", (x, 1.0), ha="center", fontsize=7, color="red", rotation=90
                    )
        ax.axhline(20.0, color="0.3", ls=":", lw=1.0, label="paper's 20 deg limit")
        labels = [f.replace(":", "\n", 1).replace("@", "\n@").replace(",", "\n") for f in run]
        ax.set_xticks(np.arange(len(run)), labels, fontsize=8)
        ax.set_ylabel("peak pitch over crossing episodes (deg)")
        ax.set_title(
            f"Controllers against faults: protocol {p} ({PROTOCOLS[p].caption}); red x: not every seed crossed"
        )
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


__all__ = [
    "FAULTS",
    "PROTOCOLS",
    "FaultCell",
    "Protocol",
    "failed",
    "fault_job",
    "markdown",
    "plot_png",
    "register_protocol",
    "run_faults_suite",
]
