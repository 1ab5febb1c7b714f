"""Where the experiments write: never the committed data/ unless asked; honest provenance.

The fresh-clone test copies the working tree's files into a new git repository (so it checks
the code as it is now, committed or not), runs the README's main job on one quick script there
and asserts that ``git status`` stays clean and that the provenance names the clone's commit.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gaitsearch import cli, provenance

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = """
import os, pathlib
out = pathlib.Path(os.environ["GAITSEARCH_OUTPUT"])
(out / "{name}.txt").write_text(os.environ["GAITSEARCH_RESOLUTION"])
"""


def git(*args, cwd):
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True,
                          check=True).stdout


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    """A git repository holding the current working tree's files, one commit."""
    dest = tmp_path_factory.mktemp("clone") / "gaitsearch"
    files = git("ls-files", "--cached", "--others", "--exclude-standard", "-z", cwd=ROOT)
    for rel in filter(None, files.split("\0")):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    git("init", "-q", cwd=dest)
    git("add", "-A", cwd=dest)
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "snapshot", cwd=dest)
    return dest


def run_main_job(clone, *args, env=None):
    environ = {k: v for k, v in os.environ.items()
               if k not in (provenance.OUTPUT_ENV, cli.RESOLUTION_ENV)}
    environ.update(PYTHONPATH=str(clone), MPLBACKEND="Agg", **(env or {}))
    return subprocess.run([sys.executable, "experiments/run_all.py", "--quiet", *args],
                          cwd=clone, env=environ, capture_output=True, text=True)


def test_main_job_in_a_fresh_clone_leaves_git_status_clean(clone):
    proc = run_main_job(clone, "--only", "limits_table")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert git("status", "--porcelain", cwd=clone) == ""
    meta = json.loads((clone / "results" / "limits_table.meta.json").read_text())
    assert meta["commit"] == git("rev-parse", "HEAD", cwd=clone).strip()
    assert meta["dirty"] is False and not meta["code_version"].endswith("-dirty")
    record = json.loads((clone / "results" / "reproduce.json").read_text())["scripts"]
    assert [r["script"] for r in record] == ["limits_table.py"]
    assert record[0]["resolution"] == "quick"


def test_provenance_says_dirty_only_when_a_tracked_file_differs(clone):
    readme = clone / "README.md"
    text = readme.read_text()
    try:
        readme.write_text(text + "\nlocal edit\n")
        proc = run_main_job(clone, "--only", "limits_table")
        assert proc.returncode == 0, proc.stderr
        meta = json.loads((clone / "results" / "limits_table.meta.json").read_text())
        assert meta["dirty"] is True and meta["code_version"].endswith("-dirty")
    finally:
        readme.write_text(text)


def test_write_data_needs_full_and_refuses_out(tmp_path):
    folder = tmp_path / "repo" / "experiments"
    folder.mkdir(parents=True)
    (folder / "a.py").write_text(SCRIPT.format(name="a"))
    with pytest.raises(cli.UsageError, match="needs the full resolution"):
        cli.reproduce(full=False, experiments=folder, write_data=True, quiet=True)
    with pytest.raises(cli.UsageError, match="cannot be combined with --out"):
        cli.reproduce(full=True, experiments=folder, write_data=True, out=tmp_path / "o")
    cli.reproduce(full=True, experiments=folder, write_data=True, quiet=True)
    assert (tmp_path / "repo" / "data" / "a.txt").read_text() == "full"
    assert not (tmp_path / "repo" / "results").exists()


def test_only_keeps_the_records_of_other_scripts_and_the_resolution_variable_rules(
        tmp_path, monkeypatch):
    folder = tmp_path / "repo" / "experiments"
    folder.mkdir(parents=True)
    for name in ("a", "b"):
        (folder / f"{name}.py").write_text(SCRIPT.format(name=name))
    out = tmp_path / "out"
    monkeypatch.setenv(cli.RESOLUTION_ENV, "full")
    cli.reproduce(experiments=folder, out=out, quiet=True)
    assert (out / "a.txt").read_text() == "full"          # the variable is not overridden
    monkeypatch.setenv(cli.RESOLUTION_ENV, "quick")
    cli.reproduce(experiments=folder, out=out, only=["b"], quiet=True)
    records = {r["script"]: r for r in json.loads((out / "reproduce.json").read_text())["scripts"]}
    assert sorted(records) == ["a.py", "b.py"]
    assert (records["a.py"]["resolution"], records["b.py"]["resolution"]) == ("full", "quick")


def test_out_naming_a_file_is_refused(tmp_path):
    folder = tmp_path / "repo" / "experiments"
    folder.mkdir(parents=True)
    (folder / "a.py").write_text(SCRIPT.format(name="a"))
    (tmp_path / "file").write_text("x")
    assert cli.main(["reproduce", "--experiments", str(folder), "--out",
                     str(tmp_path / "file")]) == cli.EXIT_USAGE


def test_output_dir_reads_the_variable(monkeypatch, tmp_path):
    monkeypatch.setenv(provenance.OUTPUT_ENV, str(tmp_path))
    assert provenance.output_dir() == tmp_path.resolve()
    monkeypatch.delenv(provenance.OUTPUT_ENV)
    assert provenance.output_dir() == ROOT / "results"
