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
