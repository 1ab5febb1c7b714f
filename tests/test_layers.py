"""The package's import graph (no cycle, no import upwards across its layers), the size of its
modules, and prose that describes the present.

The graph is read from the source (every ``import`` and ``from ... import`` of a gaitsearch
module, those inside functions included), so it holds for the lazy imports too.  A *unit* is a
top-level module or subpackage of ``gaitsearch``; :data:`LAYERS` orders them from the bottom:
a unit may import its own modules and the units of lower layers, and in the foundation layer
also its neighbours.  A new unit must be placed in :data:`LAYERS`; inside ``gaitsearch.weak``
:data:`WEAK_LAYERS` orders the solvers' modules the same way.
"""
from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "gaitsearch"

LAYERS = [
    # foundation: input checks, memory budget, compiled-kernel cache, signals, provenance,
    # linear algebra
    {"_version", "_lazy", "checks", "diagnostics", "memory", "kernel_cache", "interrupts",
     "progress", "provenance", "units", "linalg"},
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

#: the layers inside ``gaitsearch.weak``, bottom first: the two solvers of the first-order
#: problem (spectral, finite differences) share only the functionals and the result type, the
#: forms sit on both, the segment discretisation on the forms, and the evaluation on top
WEAK_LAYERS = [
    {"functionals", "result"},
    {"spectral", "fd"},
    {"forms"},
    {"segment", "coupled_forms"},
    {"evaluation"},
    {""},                                            # the subpackage's __init__
]


@functools.lru_cache(maxsize=None)
def modules():
    """``{dotted name: (path, is_package)}`` of every module of the package."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


@functools.lru_cache(maxsize=None)
def import_graph():
    """``{module: set of gaitsearch modules it imports}`` (read once; not to be changed)."""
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


def unit(module, depth=1):
    """The unit of ``module`` at ``depth`` (1: in the package, 2: in a subpackage)."""
    parts = module.split(".")
    return parts[depth] if len(parts) > depth else ""


def layer(u, layers=LAYERS):
    for i, units in enumerate(layers):
        if u in units:
            return i
    raise AssertionError(f"unit {u!r} is in no layer: place it in LAYERS (or WEAK_LAYERS)")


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


def test_no_upward_import_inside_weak():
    """Inside ``gaitsearch.weak`` no import runs up :data:`WEAK_LAYERS` or across one of its
    layers (the spectral and finite-difference solvers do not import each other)."""
    bad = []
    inside = {m: ts for m, ts in import_graph().items() if unit(m) == "weak"}
    for module, targets in inside.items():
        for target in targets:
            a, b = unit(module, 2), unit(target, 2)
            if unit(target) != "weak" or a == b:
                continue
            if layer(b, WEAK_LAYERS) >= layer(a, WEAK_LAYERS):
                bad.append(f"{module} -> {target}")
    assert bad == []
    assert {unit(m, 2) for m in inside} == set().union(*WEAK_LAYERS)


def test_every_unit_has_a_layer():
    """Every module and subpackage of the package is placed in :data:`LAYERS`, and every name
    there is a unit of the package."""
    units = {unit(m) for m in modules()}
    placed = set().union(*LAYERS)
    assert units - placed == set()
    assert placed - units == set()


#: most lines of a module of the package, and of a file of tests/, benchmarks/ or experiments/
PACKAGE_LINES, OTHER_LINES = 500, 600


def python_files(*folders):
    return sorted(p for folder in folders for p in (ROOT / folder).rglob("*.py"))


def test_modules_fit_in_a_head():
    long = []
    for path in python_files("gaitsearch", "tests", "benchmarks", "experiments"):
        name = path.relative_to(ROOT).as_posix()
        limit = PACKAGE_LINES if name.startswith("gaitsearch/") else OTHER_LINES
        n = len(path.read_text().splitlines())
        if n > limit:
            long.append(f"{name}: {n} lines (at most {limit}): split it along its topics")
    assert long == []


#: words of a history or a measurement log, not of a description of the present (docstrings,
#: comments and messages); a fitted constant names its benchmark instead of the measurement
HISTORY = re.compile("|".join([
    r"\bformer(ly)?\b", r"\bissue \d", r"\bused to (be|get|take|give|run|have|return)\b",
    r"\b(machine |a )?load (of |~)?\d", r"\bthis session\b", "(?-i:PAPER" + "-NOTES)", "API" + r"\.md",
]), re.IGNORECASE)
#: the tests that check documents for the same words, naming them
NAMES_THE_WORDS = {"tests/test_docs.py", "tests/test_layers.py"}


def test_history_words_are_found():
    for text in ("the former stepper", "(issue 12 item 3)", "1.7 s under a load of 6",
                 "rows used to get infinite estimates", "see API" + ".md", "PAPER" + "-NOTES.md"):
        assert HISTORY.search(text), text
    for text in ("the formula", "an issue with", "the load is balanced", "used to make time "
                 "nondimensional", "docs/paper-notes.md, note 9", "it was interrupted"):
        assert not HISTORY.search(text), text


def test_code_speaks_of_the_present():
    found = []
    for path in python_files("gaitsearch", "tests", "benchmarks", "experiments"):
        name = path.relative_to(ROOT).as_posix()
        if name in NAMES_THE_WORDS:
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if HISTORY.search(line):
                found.append(f"{name}:{i}: {line.strip()}")
    assert found == []
