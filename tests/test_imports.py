"""The import graph of the package, its Hydra plugin and the benchmarks: no circle (counting the imports inside
functions too), the layers import downward only (``models`` ← ``sim`` ← ``workflow`` ← ``studies``), the package
never imports the benchmarks, which are not in the wheel, and only ``sim/engine/`` reaches torch's compilers and
private modules."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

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


@pytest.mark.parametrize("top", ["benchmarks", "hydra_plugins"])
def test_the_package_does_not_import_what_builds_on_it(top):
    """The benchmarks and the Hydra plugin import the package, never the other way round."""
    graph = _graph(_modules())
    bad = [
        f"{m} -> {d}"
        for m, deps in graph.items()
        if m.startswith("drcc_torch")
        for d in deps
        if d.startswith(top)
    ]
    assert not bad
    assert any(
        d.startswith("drcc_torch") for m, deps in graph.items() if m.startswith(top) for d in deps
    )


#: each layer of the package and the layers it may import (besides itself and the kit every layer uses:
#: ``drcc_torch.errors`` and ``drcc_torch.checks``)
LAYERS = {
    "drcc_torch.models": (),
    "drcc_torch.sim": ("drcc_torch.models",),
    "drcc_torch.workflow": ("drcc_torch.models", "drcc_torch.sim"),
    "drcc_torch.studies": ("drcc_torch.models", "drcc_torch.sim", "drcc_torch.workflow"),
}


def _layer(module: str) -> str | None:
    return next(
        (layer for layer in LAYERS if module == layer or module.startswith(layer + ".")), None
    )


def test_the_layers_import_downward_only():
    graph = _graph(_modules())
    against = []
    for module, deps in graph.items():
        layer = _layer(module)
        if layer is None:
            continue
        for dep in deps:
            other = _layer(dep)
            if other is not None and other != layer and other not in LAYERS[layer]:
                against.append(f"{module} -> {dep}")
    assert not against


#: torch's compilers and private modules: only the execution engines (``sim/engine/``) use them
PRIVATE_TORCH = (
    "torch._inductor",
    "torch._dynamo",
    "torch._C",
    "torch.jit",
    "torch._higher_order_ops",
    "torch.export",
    "torch.utils._pytree",
    "torch.utils._python_dispatch",
    "torch.fx",
)


def _dotted(node: ast.AST) -> str | None:
    """``a.b.c`` of an attribute chain on a name, else ``None``."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    return ".".join([node.id, *reversed(parts)]) if isinstance(node, ast.Name) else None


def _private_uses(path: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
        elif isinstance(node, ast.Attribute):
            names = [_dotted(node) or ""]
        out += [
            f"{path.name}:{node.lineno}: {n}"
            for n in names
            if any(n == p or n.startswith(p + ".") for p in PRIVATE_TORCH)
        ]
    return out


def test_only_the_engine_reaches_torch_s_compilers_and_private_modules():
    engine = ROOT / "drcc_torch" / "sim" / "engine"
    outside = [p for p in (ROOT / "drcc_torch").rglob("*.py") if engine not in p.parents]
    assert len(outside) > 40
    assert not [use for path in outside for use in _private_uses(path)]
    inside = [use for path in engine.rglob("*.py") for use in _private_uses(path)]
    assert any("torch._inductor" in use for use in inside) and any(
        "torch.jit" in use for use in inside
    )


def test_the_tests_import_public_names_only():
    """A test imports what a module offers (no ``_private`` name from the package, its plugin or the
    benchmarks); monkeypatching a private hook by attribute stays allowed."""
    private = []
    for path in (ROOT / "tests").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(TOPS):
                private += [f"{path.name}: {a.name}" for a in node.names if a.name.startswith("_")]
    assert not private
