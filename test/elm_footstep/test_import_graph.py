"""The package's import graph: no cycles, and the layering of ARCHITECTURE.md.

Every ``import`` in every module counts, at module level or inside a function (a lazy import still ties
two modules together). A package's ``__init__`` counts as the package: ``from elm_footstep.opelm import X``
depends on ``elm_footstep.opelm``, which depends on whatever its ``__init__`` imports.
"""
from __future__ import annotations

import ast
from pathlib import Path

from repo_paths import REPO

ROOT = REPO
PACKAGES = ("sim_bridge", "elm_footstep")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules ``name`` imports (anywhere in the file)."""
    is_package = path.name == "__init__.py"
    found: set[str] = set()

    def resolve(target: str) -> str | None:  # the longest module prefix of a dotted name
        while target:
            if target in modules:
                return target
            target = target.rpartition(".")[0]
        return None

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                hit = resolve(alias.name)
                if hit:
                    found.add(hit)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:  # `from pkg import submodule` imports the submodule, else pkg's name
                hit = f"{target}.{alias.name}" if f"{target}.{alias.name}" in modules else resolve(target)
                if hit:
                    found.add(hit)
    # a module's own packages are imported before it anyway (and import it back): not an edge
    ancestors = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
    return found - ancestors - {name}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _package_edges(graph: dict[str, set[str]]) -> set[tuple[str, str]]:
    return {(a, b) for a, deps in graph.items() for b in deps if a.split(".")[0] != b.split(".")[0]}


def test_the_walker_sees_known_imports():
    graph = _graph()
    assert "sim_bridge.simulation" in graph["sim_bridge.live"]  # from .simulation import ...
    assert "elm_footstep.policies" in graph["elm_footstep.evaluation"]
    assert "elm_footstep.opelm.modelfile" in graph["elm_footstep.opelm"]  # a package imports its modules
    assert ("elm_footstep.evaluation", "sim_bridge") in _package_edges(graph)


def test_there_is_no_import_cycle():
    cycles = _cycles(_graph())
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_cycle_finder_finds_one():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_sim_bridge_never_imports_elm_footstep_or_rclpy():
    graph = _graph()
    assert not [(a, b) for a, b in _package_edges(graph) if a.startswith("sim_bridge")]
    for name, path in _modules().items():
        if name.startswith("sim_bridge"):
            assert "rclpy" not in path.read_text(), f"{path} mentions rclpy"
