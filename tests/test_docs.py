"""The documentation's code examples run: every ```python block of docs/**/*.md, in order, one
namespace per page, in a temporary folder (they must assert what they claim)."""
from __future__ import annotations

import re
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

DOCS = Path(__file__).resolve().parents[1] / "docs"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
PAGES = sorted(p for p in DOCS.rglob("*.md") if BLOCK.search(p.read_text()))


def test_the_docs_have_examples():
    names = {p.name for p in PAGES}
    assert {"getting-started.md", "evaluate.md", "optimise.md", "search.md", "sweeps.md",
            "full-model.md", "mode-tables.md", "plots.md"} <= names


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(DOCS)) for p in PAGES])
def test_page_examples_run(page, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__docs__"}
    for i, block in enumerate(BLOCK.findall(page.read_text())):
        exec(compile(block, f"{page.name}[block {i}]", "exec"), namespace)
    plt.close("all")


ROOT = DOCS.parent
NOTE_CITE = re.compile(r"paper-notes\.md,\s+notes?\s+(\d+)(?:\s+and\s+(\d+))?", re.S)


def _repo_texts():
    for folder in ("gaitsearch", "tests", "experiments", "benchmarks", "docs"):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.suffix in (".py", ".md", ".toml") and path.is_file():
                yield path, path.read_text()
    for name in ("README.md", "CHANGELOG.md", "mkdocs.yml"):
        yield ROOT / name, (ROOT / name).read_text()


def test_paper_note_citations_name_notes_of_the_docs_page():
    """Every citation of the notes on the paper names a note that docs/paper-notes.md has, and
    no file cites a notes file outside the repository."""
    notes = {int(n) for n in re.findall(r"^## (\d+)\. ", (DOCS / "paper-notes.md").read_text(),
                                          re.M)}
    assert notes == set(range(1, max(notes) + 1))
    cited = set()
    for path, text in _repo_texts():
        if path.name == "test_docs.py":
            continue
        assert "PAPER-NOTES" not in text, path
        for m in NOTE_CITE.finditer(text):
            cited |= {int(g) for g in m.groups() if g}
    assert cited and cited <= notes, sorted(cited - notes)


def test_the_version_is_stated_once_everywhere():
    """The package's version (gaitsearch/_version.py, which pyproject.toml reads), CITATION.cff
    and the changelog's latest release agree."""
    import tomllib

    import gaitsearch

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" in project["project"]["dynamic"]
    attr = project["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "gaitsearch._version.__version__"
    version = gaitsearch.__version__
    assert re.search(rf"^version: {re.escape(version)}$", (ROOT / "CITATION.cff").read_text(), re.M)
    releases = re.findall(r"^## \[([^\]]+)\]", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert releases[0] == version


def test_readme_example_runs(tmp_path, monkeypatch):
    """The README's ```python blocks run as written (one namespace, in a temporary folder)."""
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__readme__"}
    blocks = BLOCK.findall((ROOT / "README.md").read_text())
    assert blocks
    for i, block in enumerate(blocks):
        exec(compile(block, f"README.md[block {i}]", "exec"), namespace)
    plt.close("all")


def test_readme_is_a_front_door():
    """At most 200 lines, the two set-up commands, and no file outside the repository cited."""
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    assert "python -m pip install -e . && python experiments/run_all.py" in text
    assert "python -m pip install -e '.[test,dask]' && python -m pytest -q" in text
    for banned in ("PAPER-NOTES", "API.md", "issue ", "load average", "session"):
        assert banned not in text, banned


REFERENCE = DOCS / "reference"
DIRECTIVE = re.compile(r"^::: (\S+)\n((?:    .*\n)*)", re.M)


def _constants_with_docstrings():
    """``(name, repr(value))`` of the constants assigned at the top of a module of the package
    with a docstring right after them (what mkdocstrings shows of a constant)."""
    import ast
    import importlib

    found = set()
    for path in sorted((ROOT / "gaitsearch").rglob("*.py")):
        body = ast.parse(path.read_text()).body
        names = [node.targets[0].id for node, after in zip(body, body[1:])
                 if isinstance(node, ast.Assign) and len(node.targets) == 1
                 and isinstance(node.targets[0], ast.Name) and isinstance(after, ast.Expr)
                 and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)]
        if names:
            parts = path.relative_to(ROOT).with_suffix("").parts
            module = importlib.import_module(".".join(parts[:-1] if parts[-1] == "__init__"
                                                      else parts))
            found |= {(n, repr(getattr(module, n))) for n in names}
    return found


def _documented_module(name, options, with_docstrings):
    """What one ``::: name`` block of the API reference shows: the objects (classes, functions,
    modules) with a docstring, and the constants ``(name, value)`` with one, as mkdocstrings
    renders them (a ``members`` list filters them, ``members: false`` shows the module's
    docstring alone)."""
    import importlib
    import inspect

    module = importlib.import_module(name)
    shown = {id(module)}
    listed = re.search(r"members: (.*)", options)
    if listed and listed.group(1).strip() == "false":
        return shown, set()
    wanted = None if not listed else {m.strip() for m in listed.group(1).strip("[] ").split(",")}
    names = set(getattr(module, "__all__", ())) | {
        n for n, o in vars(module).items()
        if getattr(o, "__module__", None) == name and not n.startswith("_")} | {
        n for n, _ in with_docstrings if n in vars(module)}
    constants = set()
    for n in names if wanted is None else names & wanted:
        obj = getattr(module, n)
        if inspect.ismodule(obj) or inspect.isclass(obj) or callable(obj):
            if obj.__doc__:
                shown.add(id(obj))
        elif (n, repr(obj)) in with_docstrings:
            constants.add((n, repr(obj)))
    return shown, constants


def test_every_public_name_has_an_api_reference_entry():
    """Every name of ``gaitsearch.__all__``, ``gaitsearch.full_model.__all__`` and the closed-form
    limits is shown by a ``:::`` block of docs/reference/ (with its docstring: constants too)."""
    import inspect

    import gaitsearch
    import gaitsearch.full_model
    import gaitsearch.limits

    with_docstrings = _constants_with_docstrings()
    shown, constants = set(), set()
    for page in sorted(REFERENCE.glob("*.md")):
        for name, options in DIRECTIVE.findall(page.read_text()):
            objects, values = (_documented_module(name, options, with_docstrings)
                               if _is_module(name) else (_object_of(name), set()))
            shown |= objects
            constants |= values
    missing = []
    limits = ["P2_slow_turnover", "P2_fast_turnover", "travelling_wave", "standing_wave"]
    for package, public in ((gaitsearch, gaitsearch.__all__),
                            (gaitsearch.full_model, gaitsearch.full_model.__all__),
                            (gaitsearch.limits, limits)):
        for n in public:
            obj = getattr(package, n)
            if inspect.ismodule(obj) or inspect.isclass(obj) or callable(obj):
                ok = id(obj) in shown
            else:
                ok = (n, repr(obj)) in constants
            if not ok:
                missing.append(f"{package.__name__}.{n}")
    assert not missing, f"no API-reference entry (docs/reference/*.md) for {missing}"


def _is_module(name):
    import importlib

    try:
        importlib.import_module(name)
    except ImportError:
        return False
    return True


def _object_of(name):
    """The object a ``::: package.module.object`` block shows (itself, with its docstring)."""
    import importlib

    module, _, attr = name.rpartition(".")
    obj = getattr(importlib.import_module(module), attr)
    return {id(obj)} if obj.__doc__ else set()


HTML_TAGS = {"a", "b", "br", "code", "details", "div", "em", "figcaption", "figure", "hr", "i",
             "img", "li", "ol", "p", "pre", "small", "source", "span", "strong", "sub",
             "summary", "sup", "table", "td", "th", "tr", "ul", "video"}


def test_no_text_of_the_docs_reads_as_an_html_tag():
    """Outside code and math, ``<V>`` or ``<int dy/r>`` in a page is an unknown HTML tag to the
    browser, which shows nothing of it: the means are written $\\langle V\\rangle$."""
    found = []
    for path in sorted(DOCS.rglob("*.md")) + [ROOT / "README.md"]:
        text = re.sub(r"```.*?```|`[^`\n]*`|\$\$.*?\$\$|\$[^$\n]*\$|<!--.*?-->", "",
                      path.read_text(), flags=re.S)
        found += [f"{path.relative_to(ROOT)}: {m.group(0)}"
                  for m in re.finditer(r"</?([A-Za-z][^\s>/]*)[^>\n]*>", text)
                  if m.group(1).lower() not in HTML_TAGS]
    assert not found, found
