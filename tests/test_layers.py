"""The package's imports run one way, down the control loop: a cycle or an upward import fails here."""

import ast
from pathlib import Path

import suspension

ROOT = Path(suspension.__file__).parent
RANK = {
    "types": 0,
    "settings": 0,
    "outputs": 0,
    "sim": 1,
    "estimation": 1,
    "task": 2,
    "controllers": 3,
    "envs": 4,
    "evaluation": 4,
    "training": 5,
}
"""Each top-level part of the package and its layer: a module may import only from lower layers or its own part."""


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _runtime_nodes(tree: ast.AST):
    """Every node but those under ``if TYPE_CHECKING:`` (annotations only, never executed)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            stack.extend(node.orelse)
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


def imports() -> list[tuple[str, str, int]]:
    """(importing module, imported module, line) for every ``suspension.*`` import run, lazy ones included."""
    out = []
    for path in ROOT.rglob("*.py"):
        mod = "suspension." + ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        for node in _runtime_nodes(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("suspension"):
                out.append((mod, node.module, node.lineno))
            elif isinstance(node, ast.Import):
                out += [(mod, a.name, node.lineno) for a in node.names if a.name.startswith("suspension")]
    return out


def test_every_part_has_a_layer():
    parts = {p.stem if p.is_file() else p.name for p in ROOT.iterdir() if not p.name.startswith(("_", "."))}
    parts.discard("py")
    assert {p for p in parts if not p.endswith((".typed",))} - set(RANK) == set()


def test_imports_only_go_down_the_layers():
    upward = []
    for src, dst, line in imports():
        a, b = _part(src), _part(dst)
        if not a or not b or a == b:
            continue
        if RANK[b] >= RANK[a]:
            upward.append(f"{src}:{line} imports {dst} ({a} is layer {RANK[a]}, {b} is layer {RANK[b]})")
    assert upward == []


def test_no_import_cycle_between_modules():
    graph: dict[str, set[str]] = {}
    for src, dst, _ in imports():
        graph.setdefault(src, set()).add(dst)
    seen: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(node: str, path: list[str]) -> list[str] | None:
        seen[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if seen.get(nxt) == 1:
                return [*path, node, nxt]
            if nxt not in seen:
                cycle = visit(nxt, [*path, node])
                if cycle:
                    return cycle
        seen[node] = 2
        return None

    for start in sorted(graph):
        if start not in seen:
            assert visit(start, []) is None
