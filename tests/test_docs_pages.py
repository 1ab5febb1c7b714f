"""The generated documentation pages are up to date with data/, and every benchmark table of
data/ has its table on the Performance page (docs/generate.py, docs/sources/)."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _generate():
    spec = importlib.util.spec_from_file_location("docs_generate", ROOT / "docs" / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["docs_generate"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def generate():
    return _generate()


def test_generated_pages_are_current(generate):
    """Fails when data/ or a page source changed and `python docs/generate.py` was not run."""
    assert generate.stale() == [], "run: python docs/generate.py"


def test_every_benchmark_table_has_its_performance_table(generate):
    perf = generate.module("performance")
    shown = {b.table for b in perf.BENCHMARKS}
    tables = {p.stem for p in (ROOT / "data").glob("bench_*.csv")}
    assert tables <= shown, f"add a Benchmark entry in docs/sources/performance.py for {sorted(tables - shown)}"
    assert shown <= tables


def test_a_changed_table_makes_its_page_stale(generate, tmp_path):
    """The check sees data/: a copy of data/ with one value changed makes the continuum page
    (and the pages that quote it) stale."""
    import shutil

    import pandas as pd

    data = tmp_path / "data"
    shutil.copytree(ROOT / "data", data)
    table = pd.read_csv(data / "continuum_summary.csv")
    table.loc[table.quantity == "dip_lam", "value"] = 14.5
    table.to_csv(data / "continuum_summary.csv", index=False)
    stale = generate.stale(data)
    assert "docs/results/continuum.md" in stale and "README.md" in stale


def test_generated_pages_are_in_the_navigation(generate):
    nav = (ROOT / "mkdocs.yml").read_text()
    for path in generate.pages():
        rel = path.relative_to(ROOT)
        if rel.parts[0] == "docs":
            assert str(Path(*rel.parts[1:])) in nav, rel


def test_the_readme_set_up_times_are_read_from_the_set_up_table(generate, tmp_path):
    """Both README blocks (the answer and the set-up times) are written into one file: a
    changed set-up table makes the README (and the Performance page) stale, and the README's text
    then says the new time."""
    import shutil

    import pandas as pd

    data = tmp_path / "data"
    shutil.copytree(ROOT / "data", data)
    table = pd.read_csv(data / "bench_setup.csv")
    table.loc[table.what.str.startswith("main job, first run"), "cpu_seconds"] = 600.4
    table.to_csv(data / "bench_setup.csv", index=False)
    assert sorted(generate.stale(data)) == ["README.md", "docs/performance.md"]
    readme = generate.pages(data)[ROOT / "README.md"]
    assert "takes 600 s of CPU time the first time" in readme
    assert readme.count("<!-- BEGIN generated: answer -->") == 1
    assert readme.count("<!-- BEGIN generated: setup -->") == 1
