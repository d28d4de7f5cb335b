"""The package's imports run one way, down the control loop: a cycle or an upward import fails here."""

import ast
import itertools
from pathlib import Path

import suspension

ROOT = Path(suspension.__file__).parent
RANK = {
    "types": 0,
    "settings": 0,
    "outputs": 0,
    "palette": 0,
    "sim": 1,
    "estimation": 1,
    "analysis": 2,
    "task": 3,
    "controllers": 4,
    "envs": 5,
    "evaluation": 5,
    "training": 6,
}
"""Each top-level part of the package and its layer: a module may import only from lower layers or its own part."""

MODULES = {
    "suspension." + ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): p
    for p in ROOT.rglob("*.py")
}
"""Every module of the package (``suspension.task.scenario``, a package by its own name) and its file."""


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _nodes(tree: ast.AST, *, type_checking: bool):
    """Every node, or (``type_checking=False``) every node but those under ``if TYPE_CHECKING:`` (never run)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if (
            not type_checking
            and isinstance(node, ast.If)
            and isinstance(node.test, ast.Name)
            and node.test.id == "TYPE_CHECKING"
        ):
            stack.extend(node.orelse)
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


def imports(*, type_checking: bool = False) -> list[tuple[str, str, int]]:
    """(importing module, imported module, line) for every ``suspension.*`` import run, lazy ones included.

    ``from a.b import c`` imports the module ``a.b.c`` when there is one (else ``a.b``); with
    ``type_checking`` the imports under ``if TYPE_CHECKING:`` count too.
    """
    out = []
    for mod, path in MODULES.items():
        for node in _nodes(ast.parse(path.read_text()), type_checking=type_checking):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("suspension"):
                base = node.module
                out += [(mod, b if (b := f"{base}.{a.name}") in MODULES else base, node.lineno) for a in node.names]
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


def import_cycles() -> list[str]:
    """Every set of modules that import each other, directly or round a cycle, as one cycle through it.

    Imports inside functions and under ``if TYPE_CHECKING:`` count: a cycle through annotations still
    ties the modules together (neither can be read, moved or type-checked without the other).
    """
    graph: dict[str, dict[str, int]] = {}
    for src, dst, line in imports(type_checking=True):
        if src != dst:
            graph.setdefault(src, {}).setdefault(dst, line)
    # Tarjan's strongly connected components: a component of more than one module holds a cycle.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    components: list[set[str]] = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in sorted(graph.get(node, {})):
            if nxt not in index:
                connect(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = {stack.pop()}
            while node not in component:
                component.add(stack.pop())
            if len(component) > 1:
                components.append(component)

    for node in sorted(graph):
        if node not in index:
            connect(node)

    def cycle(start: str, within: set[str]) -> list[str]:
        """A shortest path from ``start`` back to itself inside the component (breadth first)."""
        paths = {start: [start]}
        frontier = [start]
        while frontier:
            nxt_frontier = []
            for node in frontier:
                for nxt in sorted(graph.get(node, {})):
                    if nxt == start:
                        return [*paths[node], start]
                    if nxt in within and nxt not in paths:
                        paths[nxt] = [*paths[node], nxt]
                        nxt_frontier.append(nxt)
            frontier = nxt_frontier
        raise AssertionError(f"no cycle through {start}")

    named = []
    for component in components:
        path = cycle(min(component), component)
        # Each step names the line that imports the next module: ``a:12 -> b:40 -> a``.
        steps = [f"{a}:{graph[a][b]}" for a, b in itertools.pairwise(path)]
        named.append(" -> ".join([*steps, path[-1]]))
    return sorted(named)


def test_no_import_cycle_between_modules():
    cycles = import_cycles()
    assert cycles == [], "import cycles:\n" + "\n".join(cycles)
