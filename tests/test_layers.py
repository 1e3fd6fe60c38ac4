"""The package's layers, read from its source: no import cycle and no import upwards.

Every ``import`` and ``from ... import`` of a kinodyn module counts, inside functions too (a
deferred import is still a dependency; deferring one to dodge a cycle would only hide it).
The layers, bottom to top (``docs/reference.md``, "The layers"):

    floor    kinodyn.errors, registry, _validation, _paths, _numba_cache
    model    kinodyn.model      (Pinocchio: the model of record, and its compiled chain)
    control  kinodyn.control    (the laws)          plants  kinodyn.plants   ik  kinodyn.ik
    loop     kinodyn.loop       (the closed loop, plan, trace)
    study    kinodyn.study      (configs, experiments, outputs, the command line)

A module imports its own package's modules and the layers below it only; control, plants and
ik, side by side, do not import each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

import kinodyn

PACKAGE = Path(kinodyn.__file__).resolve().parent

#: Layer of each top-level part of the package (``kinodyn`` itself, the lazy public API, and
#: ``kinodyn.__main__`` sit on top).
LAYER = {"floor": 0, "model": 1, "control": 2, "plants": 2, "ik": 2, "loop": 3, "study": 4}
FLOOR = {"errors", "registry", "_validation", "_paths", "_numba_cache", "_json", "_version"}
TOP = {"kinodyn", "kinodyn.__main__"}


def modules() -> dict[str, Path]:
    """Every module of the package by dotted name (packages by their own name)."""
    found = {}
    for f in PACKAGE.rglob("*.py"):
        parts = list(f.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = f
    return found


def import_graph() -> dict[str, set[str]]:
    """module -> the kinodyn modules it imports, anywhere in its source."""
    mods = modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, path in mods.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[: len(package) - node.level + 1]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                targets = [module] + [f"{module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            graph[name] |= {t for t in targets if t in mods and t != name}
    return graph


def part(module: str) -> str:
    """The layer part a module belongs to (``"floor"``, ``"model"``, ..., or ``"top"``)."""
    if module in TOP:
        return "top"
    second = module.split(".")[1]
    return "floor" if second in FLOOR else second


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """``"a -> b"`` for each import of a module from a higher or a sibling layer."""
    bad = []
    for a, targets in sorted(graph.items()):
        pa = part(a)
        if pa == "top":
            continue
        for b in sorted(targets):
            pb = part(b)
            if pb == pa:
                continue
            if pb == "top" or LAYER[pb] >= LAYER[pa]:
                bad.append(f"{a} -> {b}")
    return bad


def test_the_import_graph_has_no_cycle() -> None:
    found = cycles(import_graph())
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_module_imports_a_higher_or_sibling_layer() -> None:
    bad = upward_imports(import_graph())
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_every_module_belongs_to_a_layer() -> None:
    unknown = [m for m in modules() if part(m) not in LAYER and part(m) != "top"]
    assert not unknown, f"modules outside the layers: {unknown}"


def test_the_checks_see_a_cycle_and_an_upward_import() -> None:
    """The two checks on a small graph with a known cycle and a known upward import."""
    graph = {
        "kinodyn.model.a": {"kinodyn.control.b"},
        "kinodyn.control.b": {"kinodyn.model.a"},
        "kinodyn.loop.c": set(),
    }
    assert cycles(graph) == [["kinodyn.control.b", "kinodyn.model.a"]]
    assert upward_imports(graph) == ["kinodyn.model.a -> kinodyn.control.b"]
    # the real graph resolves relative and deferred imports: the runner imports the trace
    assert "kinodyn.loop.trace" in import_graph()["kinodyn.loop.runner"]
