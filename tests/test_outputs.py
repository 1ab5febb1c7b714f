"""The main job (experiments/run_all.py) and where the experiments write: never the committed
data/ unless asked; honest provenance.

The fresh-clone test copies the working tree's files into a new git repository (so it checks
the code as it is now, committed or not), runs the README's main job on one quick script there
and asserts that ``git status`` stays clean and that the provenance names the clone's commit.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import run_all
from _resolution import resolution
from gaitsearch import provenance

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
               if k not in (provenance.OUTPUT_ENV, run_all.RESOLUTION_ENV)}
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
    with pytest.raises(run_all.UsageError, match="needs the full resolution"):
        run_all.reproduce(full=False, experiments=folder, write_data=True, quiet=True)
    with pytest.raises(run_all.UsageError, match="cannot be combined with --out"):
        run_all.reproduce(full=True, experiments=folder, write_data=True, out=tmp_path / "o")
    run_all.reproduce(full=True, experiments=folder, write_data=True, quiet=True)
    assert (tmp_path / "repo" / "data" / "a.txt").read_text() == "full"
    assert not (tmp_path / "repo" / "results").exists()


def test_only_keeps_the_records_of_other_scripts_and_the_resolution_variable_rules(
        tmp_path, monkeypatch):
    folder = tmp_path / "repo" / "experiments"
    folder.mkdir(parents=True)
    for name in ("a", "b"):
        (folder / f"{name}.py").write_text(SCRIPT.format(name=name))
    out = tmp_path / "out"
    monkeypatch.setenv(run_all.RESOLUTION_ENV, "full")
    run_all.reproduce(experiments=folder, out=out, quiet=True)
    assert (out / "a.txt").read_text() == "full"          # the variable is not overridden
    monkeypatch.setenv(run_all.RESOLUTION_ENV, "quick")
    run_all.reproduce(experiments=folder, out=out, only=["b"], quiet=True)
    records = {r["script"]: r for r in json.loads((out / "reproduce.json").read_text())["scripts"]}
    assert sorted(records) == ["a.py", "b.py"]
    assert (records["a.py"]["resolution"], records["b.py"]["resolution"]) == ("full", "quick")


BESIDE_SCRIPT = """
import json, os, pathlib
out = pathlib.Path(os.environ["GAITSEARCH_OUTPUT"])
for name, script in (("mine", "a.py"), ("other", "elsewhere.py")):
    # "other" stands for a table that a run of another script beside this one rewrote
    (out / f"{name}.csv").write_text("x\\n1\\n")
    (out / f"{name}.meta.json").write_text(json.dumps({"script": script}))
(out / "figure.png").write_bytes(b"png")
"""


def test_wrote_lists_only_the_scripts_own_outputs(tmp_path):
    folder = tmp_path / "repo" / "experiments"
    folder.mkdir(parents=True)
    (folder / "a.py").write_text(BESIDE_SCRIPT)
    out = tmp_path / "out"
    run_all.reproduce(experiments=folder, out=out, quiet=True, everything=True)
    record, = json.loads((out / "reproduce.json").read_text())["scripts"]
    assert record["wrote"] == ["figure.png", "mine.csv"]


def test_out_naming_a_file_is_refused(tmp_path):
    folder = tmp_path / "repo" / "experiments"
    folder.mkdir(parents=True)
    (folder / "a.py").write_text(SCRIPT.format(name="a"))
    (tmp_path / "file").write_text("x")
    assert run_all.main(["--experiments", str(folder), "--out",
                         str(tmp_path / "file")]) == run_all.EXIT_USAGE


def test_output_dir_reads_the_variable(monkeypatch, tmp_path):
    monkeypatch.setenv(provenance.OUTPUT_ENV, str(tmp_path))
    assert provenance.output_dir() == tmp_path.resolve()
    monkeypatch.delenv(provenance.OUTPUT_ENV)
    assert provenance.output_dir() == ROOT / "results"


# --------------------------------------------------------------------------------------------
# the main job (experiments/run_all.py)
# --------------------------------------------------------------------------------------------
REPRODUCE_SCRIPT = """
import os, pathlib, sys
data = pathlib.Path(os.environ["GAITSEARCH_OUTPUT"])
(data / "{name}.txt").write_text(os.environ["GAITSEARCH_RESOLUTION"])
print("{name} ran")
sys.exit({rc})
"""


def _experiments(tmp_path, failing=()):
    folder = tmp_path / "repo" / "experiments"
    folder.mkdir(parents=True)
    for name in ("limits_table", "b_second", "a_first", "run_all", "_helper"):
        (folder / f"{name}.py").write_text(REPRODUCE_SCRIPT.format(name=name,
                                                         rc=1 if name in failing else 0))
    return folder


@pytest.mark.parametrize("flags", [["--all"], ["--full"]], ids=["quick --all", "full"])
def test_reproduce_runs_every_script_at_the_resolution(tmp_path, flags, capsys, monkeypatch):
    monkeypatch.delenv(run_all.RESOLUTION_ENV, raising=False)
    folder = _experiments(tmp_path)
    argv = ["--experiments", str(folder), "--quiet"] + flags
    assert run_all.main(argv) == 0
    data = folder.parent / "results"
    assert not (folder.parent / "data").exists()
    level = "full" if "--full" in flags else "quick"
    ran = sorted(p.stem for p in data.glob("*.txt"))
    assert ran == ["a_first", "b_second", "limits_table"]      # not run_all, not _helper
    assert {(data / f"{n}.txt").read_text() for n in ran} == {level}
    summary = json.loads((data / "reproduce.json").read_text())
    assert summary["resolution"] == level
    assert [s["script"] for s in summary["scripts"]] == ["limits_table.py", "a_first.py",
                                                         "b_second.py"]
    assert all(s["returncode"] == 0 and s["seconds"] >= 0 and s["cpu_seconds"] >= 0
               for s in summary["scripts"])
    assert "3 of 3 scripts succeeded" in capsys.readouterr().out


def test_the_default_quick_run_is_the_main_job_with_logs_and_a_short_summary(
        tmp_path, capsys, monkeypatch):
    """At quick resolution only the MAIN_JOB scripts run (here limits_table of the three); each
    script's printed output lands in OUT/logs/NAME.log, not on the terminal, which gets one line
    per script (with the files it wrote) and the summary."""
    monkeypatch.delenv(run_all.RESOLUTION_ENV, raising=False)
    folder = _experiments(tmp_path)
    assert run_all.main(["--experiments", str(folder)]) == 0
    out = capsys.readouterr().out
    data = folder.parent / "results"
    assert sorted(p.stem for p in data.glob("*.txt")) == ["limits_table"]
    assert (data / "logs" / "limits_table.log").read_text() == "limits_table ran\n"
    assert "limits_table ran" not in out
    assert "limits_table.txt" in out and "1 of 1 scripts succeeded" in out
    assert len(out.splitlines()) <= 4
    record = json.loads((data / "reproduce.json").read_text())["scripts"][0]
    assert record["wrote"] == ["limits_table.txt"] and record["log"] == "logs/limits_table.log"


def test_headline_reads_the_answer_from_the_tables(tmp_path):
    """The closing summary's numbers are the tables' (the continuum optimum, its dip)."""
    pd.DataFrame(dict(lam=[0.0, 1e12], P2=[1 / (4 * math.pi), 207.4], P2_error=[1e-15, 0.008])
                 ).to_csv(tmp_path / "continuum.csv", index=False)
    pd.DataFrame(dict(quantity=["dip_lam", "dip_P2", "dip_relative_depth"],
                      value=[13.6, 0.069, 0.1324])).to_csv(tmp_path / "continuum_summary.csv",
                                                           index=False)
    text = "\n".join(run_all.headline(tmp_path))
    assert "P2*(0) = 0.079577" in text and "P2*(1e+12) = 207.4" in text
    assert "P2*/lambda^(1/4) = 0.2074" in text and "13.24% below" in text
    assert run_all.headline(tmp_path / "empty") == []


def test_reproduce_goes_on_after_a_failing_script_and_exits_1(tmp_path, capsys):
    folder = _experiments(tmp_path, failing=("a_first",))
    assert run_all.main(["--experiments", str(folder), "--quiet", "--all"]) == 1
    captured = capsys.readouterr()
    assert "a_first.py FAILED (exit 1)" in captured.out and "a_first ran" in captured.out
    assert (folder.parent / "results" / "b_second.txt").exists()
    assert run_all.main(["--experiments", str(folder), "--only", "b_second",
                     "--quiet"]) == 0
    assert run_all.main(["--experiments", str(folder), "--list"]) == 0
    assert capsys.readouterr().out.split()[-3:] == ["limits_table.py", "a_first.py", "b_second.py"]


def test_run_all_lists_the_scripts_as_a_script():
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "run_all.py"), "--list"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    names = proc.stdout.split()
    assert names[0] == "limits_table.py" and "run_all.py" not in names


def test_resolution_reads_the_environment(monkeypatch):
    monkeypatch.delenv(run_all.RESOLUTION_ENV, raising=False)
    assert resolution() == "quick"
    monkeypatch.setenv(run_all.RESOLUTION_ENV, "FULL")
    assert resolution() == "full"
    monkeypatch.setenv(run_all.RESOLUTION_ENV, "medium")
    with pytest.raises(ValueError, match="got 'medium'"):
        resolution()


def test_help_explains_the_options(capsys):
    with pytest.raises(SystemExit) as info:
        run_all.main(["--help"])
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for w in ["--full", "GAITSEARCH_RESOLUTION", "--only", "data/", "--out", "--write-data",
              "results/"]:
        assert w in text, w


def test_unknown_script_names_it_and_exits_2(capsys):
    assert run_all.main(["--only", "no_such_experiment"]) == run_all.EXIT_USAGE
    err = " ".join(capsys.readouterr().err.split())
    assert "unknown experiment(s) ['no_such_experiment.py']" in err
