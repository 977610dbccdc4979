"""The import graph of the package, its Hydra plugin and the benchmarks: no circle (counting the imports inside
functions too), and the package never imports the benchmarks, which are not in the wheel."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TOPS = ("drcc_torch", "hydra_plugins", "benchmarks")


def _modules() -> dict[str, Path]:
    out = {}
    for top in TOPS:
        for path in (ROOT / top).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the modules of ours it imports (``from a.b import c`` is ``a.b.c`` where that is a module)."""

    def ours(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for name, path in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps |= {ours(a.name) for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                deps |= {
                    ours(f"{node.module}.{a.name}")
                    if f"{node.module}.{a.name}" in modules
                    else ours(node.module)
                    for a in node.names
                }
        graph[name] = {d for d in deps if d and d != name and not name.startswith(d + ".")}
    return graph


def _circle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph``, or ``None``."""
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        path.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                return path[path.index(w) :] + [w]
            if w not in state and (found := visit(w)):
                return found
        path.pop()
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state and (found := visit(v)):
            return found
    return None


def test_no_import_circle():
    modules = _modules()
    assert {"drcc_torch.sim.field", "benchmarks.benchmark", "benchmarks.timing"} <= modules.keys()
    assert _circle(_graph(modules)) is None, " -> ".join(_circle(_graph(modules)))


def test_the_circle_finder_finds_one():
    assert _circle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _circle({"a": {"b"}, "b": set()}) is None


def test_the_package_does_not_import_the_benchmarks():
    graph = _graph(_modules())
    bad = [
        f"{m} -> {d}"
        for m, deps in graph.items()
        if not m.startswith("benchmarks")
        for d in deps
        if d.startswith("benchmarks")
    ]
    assert not bad
