"""The generated blocks of README.md and docs/*.md: the page that holds each, the command that prints it.

A block is the text between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``,
pasted from its command's output; some are cut (the table without the captions
under it) or lightly reformatted (a benchmark's aligned table as markdown, its
headings one level down). :data:`BLOCKS` names each block's page and command,
and the lines its generating code writes that the block must still carry
(table headers, titles, row names), taken from that code, not copied: a
changed table format fails the check until the block is regenerated.
``tests/test_docs.py`` runs :func:`problems`.

    python benchmarks/docblocks.py                    # every block: name, page, command
    python benchmarks/docblocks.py check              # the checks; exit 1 on a problem
    CMD | python benchmarks/docblocks.py write NAME   # block NAME on its page := stdin (checked first)

``write`` takes the new text as it is (cut it to what the block shows first);
it refuses text that lacks the lines the block must carry, and writes nothing
then.
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import itertools
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
"""The repository: its README.md and docs/."""
SCRIPTS = Path(__file__).resolve().parent
"""The benchmark scripts whose output some blocks are."""
MARKER = re.compile(r"(?<!`)<!-- ([\w-]+):(start|end) -->")
"""A block's marker (not one quoted in backticks, as a page that explains them quotes it)."""


@dataclass(frozen=True)
class Expect:
    """What a block must carry: whole lines, line beginnings, and pieces of text anywhere in it."""

    lines: tuple[str, ...] = ()
    starts: tuple[str, ...] = ()
    contains: tuple[str, ...] = ()


@dataclass(frozen=True)
class Block:
    """One generated block."""

    name: str
    page: str
    """The file that holds it, relative to the repository."""
    command: str
    """The command whose output it is."""
    expect: Callable[[], Expect] = field(default=lambda: Expect(), repr=False)
    """What it must carry, from the generating code."""
    inline: bool = False
    """Inside a sentence (no line structure) rather than a block of lines."""


def _md(header: list[str]) -> tuple[str, str]:
    return "| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"


def _script(name: str) -> ModuleType:
    """A benchmark script as a module (its ``main`` not run)."""
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", SCRIPTS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = sys.modules.setdefault(spec.name, importlib.util.module_from_spec(spec))
    spec.loader.exec_module(module)
    return module


def _literals(name: str) -> list[str]:
    """The string constants of a benchmark script, stripped (what it prints verbatim)."""
    tree = ast.parse((SCRIPTS / f"{name}.py").read_text())
    return [n.value.strip() for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)]


def _controllers() -> list[str]:
    from suspension.controllers import available

    return list(available())


def _comparison() -> Expect:
    from suspension.evaluation.report import table_rows

    return Expect(lines=_md(table_rows([], 0.0)[0]))


def _pairs() -> Expect:
    names = _controllers()
    return Expect(starts=tuple(f"  {a} - {b}: " for a, b in itertools.combinations(names, 2)))


def _terrain() -> Expect:
    from suspension.evaluation.families import BY_FAMILY_TITLE
    from suspension.task import protocol

    families = protocol.load("terrain").terrains
    assert families is not None
    return Expect(lines=(*_comparison().lines, BY_FAMILY_TITLE, _md(["controller", *families])[0]))


def _terrain_bench() -> Expect:
    header = next(s for s in _literals("terrain") if s.startswith("| family | controller |"))
    return Expect(lines=(header,), starts=("| flat | passive | ",))


def _fault_estimate() -> Expect:
    fe = _script("fault_estimate")
    return Expect(
        lines=_md(["fault", "fired s", *(f"{dt:+g} s" for dt in fe.AFTER)]),
        starts=("Estimated minus true pitch (deg), passive rover, ", *(f"| {spec} | " for spec in fe.FAULTS)),
    )


def _estimation() -> Expect:
    # benchmarks/estimation.py prints an aligned text table; the block is its markdown digest.
    return Expect(
        lines=_md(["run", "preset", "estimator", "pitch RMS", "pitch peak", "roll RMS", "roll peak"]),
        starts=("Cost per IMU sample, pitch and roll together: ", "Targets with bmi088 "),
    )


def _mpc() -> Expect:
    # The script's headings (## ...) stand one level down (#### ...) under the page's own.
    text = _literals("mpc")
    headings = tuple("##" + s for s in text if s.startswith("## "))
    headers = tuple(s for s in text if s.startswith("| ") and s.endswith(" |"))
    return Expect(lines=(*headings, *headers), starts=("floor_deg (quasi-static, every wheel on its surface): ",))


def _rl() -> Expect:
    from suspension.task import splits
    from suspension.training import seeds

    targets = {"success": seeds.SUCCESS_TARGET, "floor_factor": seeds.FLOOR_FACTOR}
    summary = {
        "algo": "sac",
        "worlds": "",
        "split": splits.describe(),
        "seeds": {},
        "references": {},
        "aggregate": None,
        "targets": {**targets, "seeds_meeting": 0, "seeds": 0},
    }
    lines = seeds.summary_markdown(summary).split("\n")
    return Expect(
        lines=(lines[2], lines[3]),
        starts=("rliable over seeds x worlds: IQM peak pitch ", lines[-1].rsplit(": ", 1)[0] + ": "),
        contains=(f"({splits.describe()})",),
    )


def _rlcompare() -> Expect:
    from suspension.training import seeds

    lines = seeds.compare_markdown({}).split("\n")
    return Expect(lines=(lines[2], lines[3]), starts=(lines[0],))


def _suite() -> Expect:
    from suspension.evaluation import suite

    cells = [suite.SuiteCell("fivebar", "passive", n, 0.0, 0.0, 1, 0, 1) for n, _ in suite.SUITE]
    lines = suite.markdown(cells).split("\n")
    return Expect(lines=(lines[0], lines[2], lines[4], lines[5]))


def _sweep() -> Expect:
    from suspension.evaluation import sweep

    ctrls = _controllers()
    cells = [sweep.Cell(0.2, c, 1.0, 1.0, 1.0, 1, 1) for c in ctrls]
    lines = sweep.markdown(cells, sweep.Sweep("step_height", (0.2,)), "peak_pitch_deg").split("\n")
    return Expect(lines=(lines[0], lines[2], lines[3]))


def _faults() -> Expect:
    from suspension.evaluation import faults_suite as fs

    nan = float("nan")
    protocols = ("paper", "field")
    cells = [
        fs.FaultCell(p, f, c, 1, 1, "", 0.0, 0.0, 0, nan, nan, 0)
        for p in protocols
        for f in fs.FAULTS
        for c in _controllers()
    ]
    lines = [x for x in fs.markdown(cells).split("\n") if x.startswith(("Protocol ", "| fault |", "|---|"))]
    return Expect(lines=tuple(dict.fromkeys(lines)), starts=tuple(f"| {f} | " for f in fs.FAULTS))


BLOCKS: dict[str, Block] = {
    b.name: b
    for b in (
        Block("results", "README.md", "suspension-eval --format markdown (the table)", _comparison),
        Block("field", "README.md", "python benchmarks/field_eval.py (the table)", _comparison),
        Block("pairs", "README.md", "python benchmarks/field_eval.py (the paired differences)", _pairs),
        Block(
            "terrain",
            "docs/terrains.md",
            "suspension-eval run --protocol terrain --controller passive,pid,mpc --seed 40 --episodes 24 --jobs 2 "
            "--format markdown --out docs/results/terrain (the tables and the pairs)",
            _terrain,
        ),
        Block("terrainbench", "README.md", "python benchmarks/terrain.py (the table and the misses)", _terrain_bench),
        Block(
            "sim",
            "docs/rover.md",
            "python benchmarks/sim_speed.py (its first table, in words)",
            lambda: Expect(contains=("control steps/s", "closure")),
            inline=True,
        ),
        Block("suite", "docs/rover.md", "suspension-eval suite --jobs 2", _suite),
        Block("faultest", "docs/estimation.md", "python benchmarks/fault_estimate.py", _fault_estimate),
        Block("est", "docs/estimation.md", "python benchmarks/estimation.py --seeds 3 (as markdown)", _estimation),
        Block("mpc", "docs/controllers.md", "python benchmarks/mpc.py", _mpc),
        Block("rl", "docs/training.md", "suspension-train --compare ... (its first table)", _rl),
        Block("rlcompare", "docs/training.md", "suspension-train --compare ... (its last table)", _rlcompare),
        Block(
            "sweep",
            "docs/sweeps.md",
            "suspension-eval sweep step_height=0.20:0.32:0.04 --seeds 3 --jobs 2 --out docs/results/sweep",
            _sweep,
        ),
        Block(
            "speedup",
            "docs/sweeps.md",
            "python benchmarks/sweep.py (in words)",
            lambda: Expect(contains=("serial", "`--jobs 2`", "speed-up", "metrics identical")),
            inline=True,
        ),
        Block(
            "faults",
            "docs/faults.md",
            "suspension-eval suite --faults --protocol paper,field --jobs 2 --out docs/results/faults",
            _faults,
        ),
    )
}
"""Every generated block, by name."""


def pages() -> list[Path]:
    """The files that may hold blocks: README.md and docs/*.md."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def found() -> dict[str, list[tuple[Path, str]]]:
    """Each block name in the pages, with every (page, text between its markers) it stands in."""
    out: dict[str, list[tuple[Path, str]]] = {}
    for page in pages():
        text = page.read_text()
        for m in re.finditer(r"(?<!`)<!-- ([\w-]+):start -->(.*?)<!-- \1:end -->", text, re.DOTALL):
            out.setdefault(m.group(1), []).append((page, m.group(2)))
    return out


def missing(block: Block, text: str) -> list[str]:
    """What ``text`` lacks of what ``block`` must carry (empty: nothing)."""
    e = block.expect()
    lines = [x.rstrip() for x in text.split("\n")]
    out = [f"the line {x!r}" for x in e.lines if x not in lines]
    out += [f"a line starting {x!r}" for x in e.starts if not any(y.startswith(x) for y in lines)]
    out += [f"the text {x!r}" for x in e.contains if x not in text]
    return out


def problems() -> list[str]:
    """Everything wrong with the blocks of README.md and docs/*.md (empty: all is well)."""
    out = []
    for page in pages():
        counts: dict[tuple[str, str], int] = {}
        for m in MARKER.finditer(page.read_text()):
            counts[m.groups()] = counts.get(m.groups(), 0) + 1
        for (name, end), n in sorted(counts.items()):
            other = counts.get((name, "end" if end == "start" else "start"), 0)
            if end == "start" and n != other:
                out.append(f"{page.relative_to(ROOT)}: {n} start and {other} end markers of block {name!r}")
            if end == "end" and other == 0:
                out.append(f"{page.relative_to(ROOT)}: an end marker of block {name!r} without a start")
    blocks = found()
    for name in sorted(set(blocks) - set(BLOCKS)):
        out.append(f"block {name!r} is not in benchmarks/docblocks.py's BLOCKS (its page and command)")
    for name, block in BLOCKS.items():
        where = blocks.get(name, [])
        if len(where) != 1:
            out.append(f"block {name!r} stands {len(where)} times in README.md and docs/*.md, not once")
            continue
        page, text = where[0]
        if page != ROOT / block.page:
            out.append(f"block {name!r} is in {page.relative_to(ROOT)}, BLOCKS says {block.page}")
        if not text.strip():
            out.append(f"block {name!r} is empty")
            continue
        if block.inline == (text.startswith("\n") and text.endswith("\n")):
            out.append(f"block {name!r} should be {'inside a sentence' if block.inline else 'lines of its own'}")
        out += [f"block {name!r} lacks {x} ({block.command})" for x in missing(block, text)]
    return out


def write(name: str, text: str) -> Path:
    """Put ``text`` in block ``name`` on its page, after checking it; returns the page."""
    block = BLOCKS[name]
    lacks = missing(block, text)
    if lacks:
        raise ValueError(f"not block {name!r}'s output ({block.command}): it lacks " + "; ".join(lacks))
    page = ROOT / block.page
    old = page.read_text()
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    if old.count(start) != 1 or old.count(end) != 1:
        raise ValueError(f"{block.page} does not hold block {name!r} once")
    body = text.strip() if block.inline else "\n" + text.strip("\n") + "\n"
    head, rest = old.split(start)
    page.write_text(head + start + body + end + rest.split(end, 1)[1])
    return page


def main() -> int:
    """List, check or write the blocks."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what")
    sub.add_parser("check", help="check every block; exit 1 on a problem")
    w = sub.add_parser("write", help="replace a block on its page by stdin")
    w.add_argument("name", choices=sorted(BLOCKS))
    args = p.parse_args()
    if args.what == "check":
        found_problems = problems()
        print("\n".join(found_problems) or f"{len(BLOCKS)} blocks: all well")
        return 1 if found_problems else 0
    if args.what == "write":
        try:
            page = write(args.name, sys.stdin.read())
        except ValueError as e:
            print(e, file=sys.stderr)
            return 2
        print(f"wrote block {args.name!r} in {page.relative_to(ROOT)}")
        return 0
    print("| block | page | command |\n|---|---|---|")
    for b in BLOCKS.values():
        print(f"| {b.name} | {b.page} | `{b.command}` |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
