"""``suspension-eval floor``: the mechanism's limits on peak pitch, and where each controller loses to them.

Examples::

    suspension-eval floor                                   # 25, 32 and 35 cm on the shipped rover
    suspension-eval floor --sweep link_limit=37:90:5 --target 10.73 --out floor/
    suspension-eval floor --lifted --margin 0,0.02,0.05,0.1 --heights 0.32
    suspension-eval floor --results results/ --out floor/   # a results directory's traces against the floor
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from suspension.analysis.floor import (
    PAPER_FLOOR_HEIGHTS,
    FloorPoint,
    Mechanism,
    least_link_limit,
    mechanism_floor,
)
from suspension.evaluation.helpformat import HelpFormatter
from suspension.evaluation.sweep import parse_values
from suspension.outputs import check_writable, write_files
from suspension.settings import SettingsError, check_range

SWEEP_PARAMS = {
    "link_limit": "link_limit_deg",
    "link_scale": "link_scale",
    "bogie_scale": "bogie_scale",
    "wheel_radius": "wheel_radius",
    "step_height": "step_height",
}
"""``--sweep`` parameters and the :class:`Mechanism` field (or the step height) each sets."""
FORMATS = ("table", "markdown", "json")
JOBS_RANGE = (1, 64)
MAX_SWEEP = 200

# Units of the trace CSV headers (``<column>_<unit>``) and the factor back to the trace's own units.
_UNITS = {"deg": math.pi / 180.0, "dps": math.pi / 180.0, "mm": 1e-3, "us": 1e-6}
_NEEDED = ("t", "x", "z", "pitch_true", "link_fl", "link_rl")


def _floats(text: str, name: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SettingsError(f"--{name} {text!r}: expected numbers separated by commas") from None
    if not vals:
        raise SettingsError(f"--{name} {text!r}: no values")
    return vals


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """``PARAM=START:STOP:STEP`` (both ends included when on the step) or ``PARAM=a,b,c``."""
    if "=" not in text:
        raise SettingsError(f"--sweep {text!r}: expected PARAM=START:STOP:STEP or PARAM=a,b,c")
    param, spec = (s.strip() for s in text.split("=", 1))
    param = param.replace("-", "_")
    if param not in SWEEP_PARAMS:
        raise SettingsError(f"--sweep parameter {param!r} is not valid: choose one of {', '.join(SWEEP_PARAMS)}")
    return param, list(parse_values(spec, text, MAX_SWEEP))


@dataclasses.dataclass(frozen=True)
class _Cell:
    value: float | None
    height: float
    mechanism: Mechanism


def _compute(cell: _Cell) -> FloorPoint | None:
    return mechanism_floor(cell.height, cell.mechanism)


def _cells(args: argparse.Namespace) -> tuple[str | None, list[_Cell]]:
    """Every (sweep value, height) cell, each mechanism validated (geometry included) before any search."""
    heights = _floats(args.heights, "heights")
    for h in heights:
        check_range("step_height", h, 0.0, 0.8, unit="m")
    base = Mechanism(
        link_limit_deg=args.link_limit,
        link_scale=args.link_scale,
        bogie_scale=args.bogie_scale,
        wheel_radius=args.wheel_radius,
    )
    base.geometry()
    if not args.sweep:
        return None, [_Cell(None, h, base) for h in heights]
    param, values = parse_sweep(args.sweep)
    cells = []
    for v in values:
        if param == "step_height":
            check_range("step_height", v, 0.0, 0.8, unit="m")
            cells.append(_Cell(v, v, base))
            continue
        try:
            mech = dataclasses.replace(base, **{SWEEP_PARAMS[param]: v})
            mech.geometry()
        except SettingsError as exc:
            raise SettingsError(f"--sweep {param}={v:g}: {exc}") from None
        cells.extend(_Cell(v, h, mech) for h in heights)
    return param, cells


def read_trace_csv(path: Path) -> dict[str, np.ndarray]:
    """A trace CSV (headers ``<column>_<unit>`` or bare columns) in the trace's own units (rad, m, s).

    Raises:
        SettingsError: a column the phase table needs is missing, or a value is not a number.
    """
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise SettingsError(f"{path}: empty trace file")
    header = rows[0]
    out: dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        col, factor = name, 1.0
        if name not in _NEEDED and "_" in name:
            stem, unit = name.rsplit("_", 1)
            if stem in _NEEDED:
                col, factor = stem, _UNITS.get(unit, 1.0)
        if col in _NEEDED:
            try:
                out[col] = np.array([float(r[i]) for r in rows[1:]]) * factor
            except (ValueError, IndexError):
                raise SettingsError(f"{path}: column {name!r} has a value that is not a number") from None
    missing = [c for c in _NEEDED if c not in out]
    if missing:
        raise SettingsError(f"{path}: missing trace column(s) {', '.join(missing)}")
    return out


def read_results(directory: Path) -> tuple[float, float, dict[str, dict[str, np.ndarray]]]:
    """Step height, face x and the traces (label ``controller seed N``) of a results directory.

    Raises:
        SettingsError: no results.json, not a five-bar step scenario, or no traces.
    """
    from suspension.sim.scene import front_axle_x

    doc_path = directory / "results.json"
    if not doc_path.is_file():
        raise SettingsError(f"--results {directory}: no results.json there (write one with `run --out DIR`)")
    try:
        scenario = json.loads(doc_path.read_text())["scenario"]
        kind, rover = scenario.get("scenario", "step"), scenario.get("rover", "fivebar")
        height, approach = float(scenario["step_height"]), float(scenario["approach"])
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise SettingsError(f"{doc_path}: not a results document ({exc})") from None
    if kind != "step" or rover != "fivebar" or height <= 0.0:
        raise SettingsError(f"{doc_path}: the floor covers the five-bar on a step up, not {rover} on {kind}")
    traces = {}
    for p in sorted((directory / "traces").glob("*_seed*.csv")):
        name, seed = p.stem.rsplit("_seed", 1)
        traces[f"{name} seed {seed}"] = read_trace_csv(p)
    if not traces:
        raise SettingsError(f"--results {directory}: no traces/<controller>_seed<N>.csv files")
    return height, front_axle_x() + approach, traces


def _clean(x: Any) -> Any:
    """JSON-safe: non-finite floats become null."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def _fmt(x: float, digits: int = 2) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], markdown: bool) -> str:
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows, strict=False)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([fmt.format(*header), *(fmt.format(*r) for r in rows)])


def phases_table(
    traces: dict[str, dict[str, np.ndarray]],
    face_x: float,
    height: float,
    mechanism: Mechanism | None = None,
    *,
    markdown: bool = True,
) -> tuple[str, list[dict[str, Any]]]:
    """Each trace's peak pitch against the floor, phase by phase: the table and its rows as dicts."""
    from suspension.analysis.floor_phases import phase_table

    rows, doc = [], []
    for label, tr in traces.items():
        for r in phase_table(tr, face_x, height, mechanism):
            rows.append([label, r.phase, _fmt(r.peak_pitch_deg), _fmt(r.floor_deg), _fmt(r.gap_deg), _fmt(r.peak_x, 3)])
            doc.append({"trace": label, **dataclasses.asdict(r)})
    header = ["trace", "phase", "peak deg", "floor deg", "gap deg", "wheel x m at peak"]
    return _table(header, rows, markdown), doc


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``floor`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "floor",
        formatter_class=HelpFormatter,
        help="the mechanism's floor on peak pitch, and where each controller loses to it",
        description=(
            "The quasi-static floor on peak chassis pitch over a step: the least peak pitch any controller "
            "that keeps every wheel on its surface can reach, for the shipped five-bar or a changed one "
            "(link range, link and bogie lengths, wheel radius); the link range a target pitch needs; the "
            "floor when one wheel per side may lift (static stability with a margin); and, from a results "
            "directory, each controller's pitch against the floor phase by phase."
        ),
        epilog=(
            "examples:\n"
            "  suspension-eval floor --sweep link_limit=37:90:5 --target 10.73 --out floor/\n"
            "  suspension-eval floor --lifted --margin 0,0.02,0.05,0.1 --heights 0.32\n"
            "  suspension-eval floor --results results/ --out floor/\n"
            "  suspension-eval floor --terrain ditch --seed 4            # one terrain world's own floor profile"
        ),
    )
    p.add_argument("--heights", default=",".join(f"{h:g}" for h in PAPER_FLOOR_HEIGHTS), help="step heights, m")
    p.add_argument("--link-limit", type=float, default=37.0, metavar="DEG", help="control-link range, +/- deg")
    p.add_argument("--link-scale", type=float, default=1.0, metavar="K", help="control-link length factor")
    p.add_argument("--bogie-scale", type=float, default=1.0, metavar="K", help="bogie length factor")
    p.add_argument("--wheel-radius", type=float, default=0.15, metavar="M", help="wheel radius, m")
    p.add_argument(
        "--sweep",
        metavar="PARAM=START:STOP:STEP",
        help=f"sweep one of {', '.join(SWEEP_PARAMS)} (PARAM=a,b,c lists values)",
    )
    p.add_argument("--target", type=float, metavar="DEG", help="report the least link range reaching this floor")
    p.add_argument("--lifted", action="store_true", help="also the lifted-wheel floor (one wheel per side may lift)")
    p.add_argument("--margin", default="0,0.02,0.05,0.1", metavar="M,...", help="stability margins for --lifted, m")
    p.add_argument("--payload-kg", type=float, default=0.0, metavar="KG", help="payload for --lifted's centre of mass")
    p.add_argument(
        "--results", type=Path, metavar="DIR", help="a directory written by run --out: its traces against the floor"
    )
    p.add_argument("--format", default="table", help=f"stdout format: {', '.join(FORMATS)}")
    p.add_argument("--jobs", type=int, default=1, help="parallel processes for sweeps and margins")
    p.add_argument("--out", type=Path, metavar="DIR", help="write floor.md (and floor.png, phases.png) here")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (the bars go to stderr)")
    p.add_argument(
        "--terrain",
        metavar="FAMILY",
        help="instead: the floor profile of one terrain-protocol world of this family (its own floor, any terrain)",
    )
    p.add_argument("--seed", type=int, default=0, help="with --terrain: the world's episode seed")
    p.set_defaults(func=run)
    return p


def _bar(total: int, desc: str, progress: bool) -> Any:
    """A tqdm bar on stderr (stdout keeps only the tables); disabled for one item or ``--no-progress``."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False, disable=not progress or total <= 1)


def _map(fn: Any, items: list[Any], jobs: int, desc: str = "", progress: bool = False) -> list[Any]:
    """``[fn(i) for i in items]``, on ``jobs`` processes, in order, with a progress bar."""
    out: list[Any] = []
    with _bar(len(items), desc, progress) as bar:
        if jobs <= 1 or len(items) <= 1:
            for i in items:
                out.append(fn(i))
                bar.update()
            return out
        with ProcessPoolExecutor(max_workers=min(jobs, len(items))) as pool:
            for r in pool.map(fn, items):
                out.append(r)
                bar.update()
    return out


def _lifted(args: tuple[float, float, Mechanism, float]) -> Any:
    from suspension.analysis.floor_lifted import lifted_floor

    h, m, mech, payload = args
    return lifted_floor(h, m, mech, payload_kg=payload)


def world_profile(family: str, seed: int, step: float = 0.1) -> tuple[Any, Any, list[str]]:
    """One terrain-protocol world of ``family`` and its floor profile, as printable lines.

    The world is the terrain protocol restricted to ``family`` at ``seed``: for a seed whose turn is that
    family in the full cycle (``seed mod 9``), exactly the world ``run --protocol terrain`` drives.

    Args:
        family: A terrain family (:data:`suspension.task.terrains.FAMILIES`).
        seed: The episode seed.
        step: Spacing of the printed chassis positions, m.

    Returns:
        The world (a scenario), its :class:`~suspension.analysis.world_floor.WorldFloor` and the lines.
    """
    from suspension.analysis.world_floor import world_floor
    from suspension.sim.scene import front_axle_x
    from suspension.task.protocol import load
    from suspension.task.scenario import Scenario

    check_range("seed", seed, 0, 2**31 - 1)
    world = load("terrain").restricted((family,)).world(Scenario(), seed)
    terrain = world.build_terrain(seed)
    wf = world_floor(terrain)
    start = front_axle_x() + world.approach
    params = ", ".join(
        f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in world.terrain_params if k != "rocks"
    )
    lines = [
        f"world: {world.caption()} (seed {seed}{'; ' + params if params else ''}), "
        f"course start {start:.3f} m (the front axle {world.approach:.2f} m ahead at rest)",
        *wf.lines(),
        "",
        "least |pitch| and |roll| with every wheel on the terrain, by the chassis centre's position past the course "
        "start (m):",
        "",
        "| chassis x m | pitch deg | roll deg |",
        "|---|---|---|",
    ]
    shown = -math.inf
    for x, p, r in zip(wf.chassis_x, wf.pitch_at_x, wf.roll_at_x, strict=True):
        # From the front wheels a wheel radius before the course start: the level run-up before it says nothing.
        if x - start >= -(front_axle_x() + 0.15) and x - shown >= step - 1e-9:
            lines.append(f"| {x - start:+.2f} | {p:.2f} | {r:.2f} |")
            shown = x
    return world, wf, lines


def run(args: argparse.Namespace) -> int:
    """Run the ``floor`` subcommand (errors raise :class:`SettingsError`)."""
    from suspension.settings import check_choice

    if args.terrain is not None:
        from suspension.task.terrains import FAMILIES

        check_choice("terrain family", args.terrain, FAMILIES)
        _, _, lines = world_profile(args.terrain, args.seed)
        print("\n".join(lines))
        return 0
    check_choice("format", args.format, FORMATS)
    check_range("jobs", args.jobs, *JOBS_RANGE)
    if args.target is not None:
        check_range("target", args.target, 0.0, 90.0, unit="deg")
    margins = _floats(args.margin, "margin")
    for m in margins:
        check_range("margin", m, 0.0, 0.3, unit="m")
    check_range("payload", args.payload_kg, 0.0, 30.0, unit="kg")
    param, cells = _cells(args)
    results_in = read_results(args.results) if args.results else None
    if args.out is not None:
        check_writable(args.out, directory=True)  # before any computing; nothing is created yet

    # ---- compute everything before writing anything
    progress = not args.no_progress
    points = _map(_compute, cells, args.jobs, "floor", progress)
    md = args.format == "markdown" or args.out is not None
    doc: dict[str, Any] = {"floor": [], "target": [], "lifted": [], "phases": []}
    sections: list[tuple[str, str]] = []
    header = [*([param] if param else []), "height m", "floor deg", "binding wheel", "x m", "z m", "links deg"]
    rows = []
    for cell, fp in zip(cells, points, strict=True):
        row = [] if param is None else [f"{cell.value:g}"]
        if fp is None:
            row += [f"{cell.height:g}", "0.00", "-", "-", "-", "-"]
        elif not math.isfinite(fp.pitch_deg):
            row += [f"{cell.height:g}", "none fits", fp.wheel, _fmt(fp.x, 3), _fmt(fp.z, 3), "-"]
        else:
            links = f"{math.degrees(fp.theta_front):.1f}/{math.degrees(fp.theta_rear):.1f}"
            row += [f"{cell.height:g}", _fmt(fp.pitch_deg), fp.wheel, _fmt(fp.x, 3), _fmt(fp.z, 3), links]
        rows.append(row)
        doc["floor"].append(
            {
                "param": param,
                "value": cell.value,
                "height_m": cell.height,
                "mechanism": dataclasses.asdict(cell.mechanism),
                "floor_deg": fp.pitch_deg if fp else 0.0,
                "binding": dataclasses.asdict(fp) if fp else None,
            }
        )
    mech0 = cells[0].mechanism
    caption = (
        f"link limit +/-{mech0.link_limit_deg:g} deg, link scale {mech0.link_scale:g}, "
        f"bogie scale {mech0.bogie_scale:g}, wheel radius {mech0.wheel_radius:g} m"
        + (f" ({param} swept)" if param else "")
    )
    sections.append((f"Floor on peak pitch ({caption})", _table(header, rows, md)))

    heights = sorted({c.height for c in cells}) if param != "step_height" else [c.height for c in cells]
    if args.target is not None:
        trows = []
        bar = _bar(len(heights), "least link range", progress)
        for h in heights:
            need = least_link_limit(args.target, h, mech0)
            bar.update()
            doc["target"].append({"height_m": h, "target_deg": args.target, "least_link_limit_deg": need})
            trows.append([f"{h:g}", f"{args.target:g}", "beyond +/-90" if need is None else f"+/-{need:.1f}"])
        bar.close()
        sections.append(
            (
                f"Least link range for a floor of {args.target:g} deg (other settings as above, 0.25 deg bisection)",
                _table(["height m", "target deg", "least link limit deg"], trows, md),
            )
        )

    if args.lifted:
        jobs = [(h, m, mech0, args.payload_kg) for h in heights if h > 0 for m in margins]
        lifted = _map(_lifted, jobs, args.jobs, "lifted-wheel floor", progress)
        lrows = []
        for (h, m, _, _), lf in zip(jobs, lifted, strict=True):
            b = lf.binding
            verdict = "lifting lowers it" if lf.lifted_deg < lf.grounded_deg - 0.01 else "no lower"
            lrows.append(
                [
                    f"{h:g}",
                    f"{m * 100:g}",
                    _fmt(lf.grounded_deg),
                    _fmt(lf.lifted_deg),
                    verdict,
                    "-" if b is None else f"{b.wheel} {b.part} (x {b.x:.3f}, z {b.z:.3f}): {b.pose}",
                ]
            )
            doc["lifted"].append(dataclasses.asdict(lf))
        sections.append(
            (
                f"Lifted-wheel floor (one wheel per side may lift; payload {args.payload_kg:g} kg)",
                _table(
                    ["height m", "margin cm", "grounded+stable deg", "lifted deg", "verdict", "binds at"], lrows, md
                ),
            )
        )

    figures: dict[str, bytes] = {}
    if results_in is not None:
        height, face_x, traces = results_in
        table, phase_doc = phases_table(traces, face_x, height, mech0, markdown=md)
        doc["phases"] += phase_doc
        sections.append((f"Where each controller loses to the floor ({args.results}, {height * 100:g} cm step)", table))
        if args.out is not None:
            from suspension.analysis.floor_plots import phases_png

            figures["phases.png"] = phases_png(traces, face_x, height, mech0)
    if args.out is not None and param == "link_limit":
        from suspension.analysis.floor_plots import floor_vs_link_png

        curves: dict[float, list[tuple[float, float]]] = {}
        for cell, fp in zip(cells, points, strict=True):
            curves.setdefault(cell.height, []).append((float(cell.value or 0.0), fp.pitch_deg if fp else 0.0))
        figures["floor.png"] = floor_vs_link_png(curves, args.target)

    # ---- output
    if args.format == "json":
        print(json.dumps(_clean(doc), indent=2, allow_nan=False))
    else:
        for title, body in sections:
            print(f"## {title}\n\n{body}\n" if md else f"{title}\n{body}\n")
    if args.out is not None:
        text = "\n".join(f"## {t}\n\n{b}\n" for t, b in sections)
        write_files(args.out, {"floor.md": text, **figures})
    return 0
