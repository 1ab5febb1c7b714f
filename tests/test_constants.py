"""Every numeric module constant of the package says what it is, and docs/tuning.md names only
constants that exist.

A numeric module constant is a module-level assignment of an UPPER_CASE name (or a tuple of
them) to a number, an arithmetic expression of numbers, or a tuple of numbers.  It says what
it is when one of these holds:

* a comment on one of its lines, or on the line just above it;
* a docstring (a string statement) right after it;
* its name in a comment of the block of lines it belongs to (the non-blank lines above it up to
  the first blank one: one comment may describe a group of constants by name);
* its name in the module's docstring.

A tuned constant's description points to the benchmark that fits it or to docs/tuning.md; the
second test checks that page against the package.
"""
from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "gaitsearch"
UPPER = re.compile(r"_?[A-Z][A-Z0-9_]*")


def _numeric(node) -> bool:
    if isinstance(node, ast.Constant):
        return isinstance(node.value, (int, float)) and not isinstance(node.value, bool)
    if isinstance(node, ast.UnaryOp):
        return _numeric(node.operand)
    if isinstance(node, ast.BinOp):
        return _numeric(node.left) and _numeric(node.right)
    if isinstance(node, ast.Tuple):
        return bool(node.elts) and all(_numeric(e) for e in node.elts)
    return False


def _names(statement) -> list[str]:
    targets = statement.targets if isinstance(statement, ast.Assign) else [statement.target]
    names = []
    for t in targets:
        for n in (t.elts if isinstance(t, ast.Tuple) else [t]):
            if isinstance(n, ast.Name) and UPPER.fullmatch(n.id):
                names.append(n.id)
    return names


def numeric_constants(source: str):
    """``(names, line, described)`` for each numeric module constant of a module's source."""
    lines = source.splitlines()
    tree = ast.parse(source)
    module_doc = ast.get_docstring(tree) or ""
    body = tree.body
    for i, st in enumerate(body):
        if not isinstance(st, (ast.Assign, ast.AnnAssign)) or st.value is None:
            continue
        names = _names(st)
        if not names or not _numeric(st.value):
            continue
        first = st.lineno - 1
        own = any("#" in line for line in lines[first:st.end_lineno])
        above = first > 0 and lines[first - 1].lstrip().startswith("#")
        after = (i + 1 < len(body) and isinstance(body[i + 1], ast.Expr)
                 and isinstance(body[i + 1].value, ast.Constant)
                 and isinstance(body[i + 1].value.value, str))
        block, j = [], first - 1
        while j >= 0 and lines[j].strip():
            if lines[j].lstrip().startswith("#"):
                block.append(lines[j])
            j -= 1
        text = "\n".join(block) + "\n" + module_doc
        named = all(re.search(rf"\b{n}\b", text) for n in names)
        yield names, st.lineno, own or above or after or named


def undescribed(root: Path = PACKAGE) -> list[str]:
    bad = []
    for path in sorted(root.rglob("*.py")):
        for names, line, described in numeric_constants(path.read_text()):
            if not described:
                bad.append(f"{path.relative_to(root.parent)}:{line} {', '.join(names)}")
    return bad


def test_constants_are_found():
    source = ('"""Doc naming C."""\nA = 1\n\nB = 2.0  # two\n\n# three\nC3 = (1, -2)\nC = 4\n'
              'D = 2**3\n"""eight"""\nx = 5\nE = "text"\nF, G = 1, 2\n')
    found = {tuple(n): ok for n, _, ok in numeric_constants(source)}
    assert found == {("A",): False, ("B",): True, ("C3",): True, ("C",): True,
                     ("D",): True, ("F", "G"): False}


def test_every_numeric_constant_says_what_it_is():
    bad = undescribed()
    assert not bad, ("numeric module constants with no comment, docstring or mention in the "
                     "module docstring (a tuned one points to its benchmark or docs/tuning.md):\n"
                     + "\n".join(bad))


def test_the_tuning_page_names_what_exists():
    page = (ROOT / "docs" / "tuning.md").read_text()
    rows = re.findall(r"^\| \*?`([a-z_.0-9]+\.[A-Za-z_0-9]+)`", page, flags=re.M)
    assert len(rows) >= 30
    for row in rows:
        module, name = row.rsplit(".", 1)
        assert hasattr(importlib.import_module(f"gaitsearch.{module}"), name), row
    pointing = {p.relative_to(PACKAGE).with_suffix("").as_posix().replace("/", ".")
                for p in PACKAGE.rglob("*.py") if "docs/tuning.md" in p.read_text()}
    listed = {row.rsplit(".", 1)[0] for row in rows}
    assert pointing - {"linalg.quad_unrolled_source"} <= listed, pointing - listed
