"""README.md and docs/*.md: links that resolve, a short front page, every page reachable, generated blocks in place."""

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
README_MAX_LINES = 300

QUICK_START = (
    "python3 -m venv .venv && . .venv/bin/activate && pip install -c constraints.txt . && suspension-eval",
    'python3 -m venv .venv && . .venv/bin/activate && pip install -c constraints.txt -e ".[test]" && pytest',
)
"""README's two Quick start commands: install and run, install and test (the second is what CI runs)."""


def _docblocks():
    spec = importlib.util.spec_from_file_location("docblocks", ROOT / "benchmarks" / "docblocks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("docblocks", module)  # its dataclasses look their module up there
    spec.loader.exec_module(sys.modules["docblocks"])
    return sys.modules["docblocks"]


def _prose(text: str) -> str:
    """The text without fenced code blocks and inline code (where brackets are not links)."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.DOTALL | re.MULTILINE)
    return re.sub(r"`[^`\n]*`", "", text)


def links(page: Path) -> list[str]:
    """Every link and image target on a page, in order."""
    return [m.group(1).split()[0] for m in re.finditer(r"!?\[[^\]]*\]\(([^)]+)\)", _prose(page.read_text()))]


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).replace("`", "").strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every heading anchor of a page (a repeated heading's second anchor gets ``-1``, as on GitHub)."""
    text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.DOTALL | re.MULTILINE)
    seen: dict[str, int] = {}
    out = set()
    for m in re.finditer(r"^#{1,6} +(.+?) *#*$", text, flags=re.MULTILINE):
        s = slug(m.group(1))
        out.add(s if s not in seen else f"{s}-{seen[s]}")
        seen[s] = seen.get(s, 0) + 1
    return out


def broken(page: Path) -> list[str]:
    """The relative links of a page whose file or heading does not exist."""
    out = []
    for target in links(page):
        if re.match(r"[a-z]+:", target):
            continue  # https:, mailto:
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            out.append(f"{target}: no file {file}")
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            out.append(f"{target}: no heading #{anchor} in {file}")
    return out


def test_the_slugs_are_githubs():
    assert slug("Why not 10.73 deg? The mechanism's floor") == "why-not-1073-deg-the-mechanisms-floor"
    assert slug("`--format json`") == "--format-json"
    assert slug("Every world's own floor") == "every-worlds-own-floor"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_image_resolves(page):
    assert not broken(page), broken(page)


def test_a_broken_link_or_anchor_is_caught(tmp_path):
    (tmp_path / "a.md").write_text("# Top\n\n## The part\n\nSee [it](#the-part), [b](b.md), [b's](a.md#nowhere).\n")
    assert [x.split(":")[0] for x in broken(tmp_path / "a.md")] == ["b.md", "a.md#nowhere"]


def test_readme_is_a_front_page():
    lines = README.read_text().split("\n")
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines (at most {README_MAX_LINES})"


def test_every_docs_page_is_reachable_from_readme():
    reached, todo = {README}, [README]
    while todo:
        page = todo.pop()
        for target in links(page):
            path = target.partition("#")[0]
            file = (page.parent / path).resolve() if path and not re.match(r"[a-z]+:", path) else None
            if file is not None and file.suffix == ".md" and file.exists() and file not in reached:
                reached.add(file)
                todo.append(file)
    unreached = sorted(str(p.relative_to(ROOT)) for p in set(PAGES) - reached)
    assert not unreached, f"not linked from README.md or a page it links: {unreached}"


def test_quick_start_has_the_two_commands_and_ci_runs_the_second():
    text = README.read_text()
    section = text.split("## Quick start\n", 1)[1].split("\n## ", 1)[0]
    fence = re.search(r"```bash\n(.*?)```", section, re.DOTALL)
    assert fence is not None and tuple(fence.group(1).strip().split("\n")) == QUICK_START
    assert QUICK_START[1] in (ROOT / ".ci" / "run").read_text().split("\n")


def test_no_page_cites_files_outside_the_repository():
    for page in PAGES:
        text = page.read_text()
        assert "../shared" not in text and "shared/reference" not in text, page.name


def test_every_generated_block_stands_once_on_its_page_in_its_commands_format():
    docblocks = _docblocks()
    assert not docblocks.problems(), docblocks.problems()
    # The headline tables stay on the front page.
    assert {n for n, b in docblocks.BLOCKS.items() if b.page == "README.md"} >= {"results", "field", "terrainbench"}


def test_the_block_check_catches_a_stale_emptied_moved_or_doubled_block(tmp_path, monkeypatch):
    docblocks = _docblocks()
    monkeypatch.setattr(docblocks, "ROOT", tmp_path)
    (tmp_path / "docs").mkdir()
    readme, cli = README.read_text(), (ROOT / "docs" / "cli.md").read_text()
    for page in PAGES[1:]:
        (tmp_path / "docs" / page.name).write_text(page.read_text())

    def problems(readme_text: str, cli_text: str = cli) -> list[str]:
        (tmp_path / "README.md").write_text(readme_text)
        (tmp_path / "docs" / "cli.md").write_text(cli_text)
        return docblocks.problems()

    assert problems(readme) == []
    start, end = readme.index("<!-- results:start -->"), readme.index("<!-- results:end -->")
    block = readme[start : end + len("<!-- results:end -->")]
    stale = readme.replace("| controller | crossed | failures |", "| controller | crossed | failed |", 1)
    assert any(p.startswith("block 'results' lacks the line '| controller | crossed |") for p in problems(stale))
    emptied = readme.replace(block, "<!-- results:start -->\n\n<!-- results:end -->")
    assert problems(emptied) == ["block 'results' is empty"]
    moved = problems(readme.replace(block, ""), cli + "\n" + block + "\n")
    assert moved == ["block 'results' is in docs/cli.md, BLOCKS says README.md"]
    doubled = problems(readme + "\n" + block + "\n")
    assert doubled == ["block 'results' stands 2 times in README.md and docs/*.md, not once"]
    unknown = problems(readme + "\n<!-- mystery:start -->\nx\n<!-- mystery:end -->\n")
    assert unknown == ["block 'mystery' is not in benchmarks/docblocks.py's BLOCKS (its page and command)"]
    unpaired = problems(readme.replace("<!-- field:end -->", ""))
    assert "README.md: 1 start and 0 end markers of block 'field'" in unpaired


def test_write_puts_a_block_on_its_page_and_refuses_text_of_another_format(tmp_path, monkeypatch):
    docblocks = _docblocks()
    monkeypatch.setattr(docblocks, "ROOT", tmp_path)
    (tmp_path / "docs").mkdir()
    page = ROOT / docblocks.BLOCKS["sweep"].page
    (tmp_path / "docs" / page.name).write_text(page.read_text())
    old = re.search(r"<!-- sweep:start -->\n(.*?)<!-- sweep:end -->", page.read_text(), re.DOTALL)
    assert old is not None
    new = old.group(1).replace("(3/3)", "(2/3)")
    docblocks.write("sweep", new)
    assert (tmp_path / "docs" / page.name).read_text() == page.read_text().replace(old.group(1), new)
    with pytest.raises(ValueError, match="lacks the line"):
        docblocks.write("sweep", "| step_height | passive |\n|---|---|\n")
