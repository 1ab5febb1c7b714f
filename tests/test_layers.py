"""The package's import graph: no cycle, and no import upwards across its layers.

The graph is read from the source (every ``import`` and ``from ... import`` of a gaitsearch
module, those inside functions included), so it holds for the lazy imports too.  A *unit* is a
top-level module or subpackage of ``gaitsearch``; :data:`LAYERS` orders them from the bottom:
a unit may import its own modules and the units of lower layers, and in the foundation layer
also its neighbours.  A new unit must be placed in :data:`LAYERS`.
"""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "gaitsearch"

LAYERS = [
    # foundation: input checks, memory budget, compiled-kernel cache, signals, provenance,
    # linear algebra
    {"_version", "_lazy", "checks", "diagnostics", "memory", "kernel_cache", "interrupts",
     "provenance", "units", "linalg"},
    {"controls"},                                    # bases, controls, samplers, symmetries
    {"weak", "limits"},                              # the weak-actuation solvers, closed forms
    {"optimization"},                                # certified optima
    {"search", "full_model", "asymptotics"},         # users of the optimisers
    {"sweep"},                                       # resumable sweeps of searches and optima
    {"plots"},                                       # figures and movies
    {"explore"},                                     # the explorer page (draws with plots)
    {"cli"},                                         # the command line (animate draws movies)
    {"__main__", ""},                                # the package's entry points
]
FOUNDATION = 0


def modules():
    """``{dotted name: (path, is_package)}`` of every module of the package."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


def import_graph():
    """``{module: set of gaitsearch modules it imports}``."""
    mods = modules()
    graph = {}
    for name, (path, is_package) in mods.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets.update(a.name for a in node.names if a.name.split(".")[0] == "gaitsearch")
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parent = name.split(".") if is_package else name.split(".")[:-1]
                    parent = parent[:len(parent) - node.level + 1]
                    base = ".".join(parent + ([node.module] if node.module else []))
                if base.split(".")[0] != "gaitsearch":
                    continue
                for a in node.names:
                    targets.add(f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base)
        graph[name] = {t for t in targets if t in mods and t != name}
    return graph


def unit(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def layer(u):
    for i, units in enumerate(LAYERS):
        if u in units:
            return i
    raise AssertionError(f"unit gaitsearch.{u} is in no layer: place it in LAYERS")


def cycles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_graph_is_read():
    """The reader sees what the package imports (absolute, relative and inside functions)."""
    graph = import_graph()
    assert "gaitsearch.weak.evaluation" in graph["gaitsearch"]
    assert "gaitsearch.controls.basis" in graph["gaitsearch.controls.control"]
    assert len(graph) >= 80


def test_cycles_are_found():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle():
    assert cycles(import_graph()) == []


def test_no_upward_import_across_layers():
    bad = []
    for module, targets in import_graph().items():
        for target in targets:
            a, b = unit(module), unit(target)
            if a == b:
                continue
            la, lb = layer(a), layer(b)
            if lb > la or (lb == la and la != FOUNDATION):
                bad.append(f"{module} -> {target}")
    assert bad == []
