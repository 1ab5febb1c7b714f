"""Files that carry their context, mode tables anyone can read, messages instead of tracebacks,
and the memory budget.

References: the lambda a gait was optimised at is the one passed to ``optimize`` (its P2 there
is the optimiser's own output, checked against an independent spectral evaluation); "distinct"
gaits are checked by the distance of their canonical coefficients, computed here.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import gaitsearch as gs
from gaitsearch import cli, memory
from gaitsearch.controls.modetable import ModeTableError
from gaitsearch.optimization.certified import canonical_phase
from gaitsearch.controls.symmetry import distinct_gaits

ROOT = Path(__file__).resolve().parents[1]
W = 4 * np.pi**2


def out_json(capsys):
    return json.loads(capsys.readouterr().out)


# --- saved gaits carry lambda, cost, amplitude, provenance ----------------------------------
def test_optimize_saves_its_context_and_evaluate_uses_the_saved_lambda(tmp_path, capsys):
    path = tmp_path / "opt.json"
    assert cli.main(["optimize", "--lam", "100", "--cost", "0.4", "--out", str(path)]) == 0
    opt = out_json(capsys)
    ctrl, meta = gs.Control.load_with_metadata(path)
    assert (meta["lam"], meta["cost"], meta["amplitude"]) == (100.0, 0.4, 1.0)
    assert meta["basis"] == gs.Basis().to_dict() and meta["provenance"]["code_version"]
    assert cli.main(["evaluate", str(path)]) == 0
    captured = capsys.readouterr()
    ev = json.loads(captured.out)
    assert ev["lam"] == 100.0 and ev["lam_source"] == f"saved in {path}"
    assert "lambda = 100 (saved in" in captured.err
    independent = gs.evaluate(ctrl, 100.0)
    assert abs(ev["P2"] - independent.P2) < 1e-15 and abs(ev["P2"] - opt["P2"]) < 1e-12
    assert cli.main(["evaluate", str(path), "--lam", "0"]) == 0
    assert out_json(capsys)["lam_source"] == "--lam"


def test_optimize_refuses_to_replace_another_gait(tmp_path, capsys):
    path = tmp_path / "opt.json"
    assert cli.main(["optimize", "--lam", "1", "--out", str(path)]) == 0
    assert cli.main(["optimize", "--lam", "1", "--out", str(path)]) == 0      # same request
    assert cli.main(["optimize", "--lam", "2", "--out", str(path)]) == cli.EXIT_USAGE
    assert "differs in lam" in capsys.readouterr().err


def test_search_writes_distinct_gaits_true_counts_and_guards_its_folder(tmp_path, capsys):
    out = tmp_path / "s"
    argv = ["search", "--lam", "1", "--n-samples", "400", "--seed", "3", "--keep", "4",
            "--out", str(out)]
    assert cli.main(argv) == 0
    summary = out_json(capsys)
    files = sorted(out.glob("gait_*.json"))
    assert summary["n_written"] == len(files) == len(summary["gaits"]) <= 4
    assert summary["n_distinct"] >= summary["n_written"]
    canon = [canonical_phase(gs.Control.load(f)).coeffs for f in files]
    for i in range(len(canon)):
        for j in range(i):
            assert np.linalg.norm(canon[i] - canon[j]) > 1e-3 * np.linalg.norm(canon[i])
    meta = gs.Control.load_with_metadata(files[0])[1]
    assert meta["lam"] == 1.0 and meta["cost"] == 0.5 and meta["amplitude"] == 1.0
    assert abs(gs.evaluate(gs.Control.load(files[0]), 1.0).P2 - meta["result"]["P2"]) < 1e-12
    assert cli.main(argv) == 0 and out_json(capsys)["folder"] == "same request"
    other_seed = [a if a != "3" else "5" for a in argv]
    assert cli.main(other_seed) == cli.EXIT_USAGE
    assert "holds another search (differs in seed)" in capsys.readouterr().err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert cli.main(argv[:-1] + [str(tmp_path / "other")]) == cli.EXIT_USAGE


def test_distinct_gaits_merges_time_shifts_of_one_gait():
    tw = gs.limits.travelling_wave()
    sw = gs.limits.standing_wave()
    controls = [tw, tw.time_shifted(0.1), sw, tw.time_shifted(0.3), sw.time_shifted(0.05)]
    assert distinct_gaits(controls) == [0, 2]


# --- mode tables -------------------------------------------------------------------------
def test_csv_mode_table_is_plain_pandas_and_json_is_compact(tmp_path):
    ctrl = gs.Control.from_modes([("s", 1, "sin", 2, "cos", 0.25), ("u", 2, "cos", 1, "sin", -1.5)],
                                 omega=W).in_basis(gs.Basis(L=3, K=2))
    csv_path = ctrl.save(tmp_path / "g.csv", metadata={"lam": 3.0})
    table = pd.read_csv(csv_path)
    assert list(table.columns) == ["field", "k", "time", "l", "space", "coef"]
    assert table["coef"].tolist() == [0.25, -1.5]
    back, meta = gs.Control.load_with_metadata(csv_path)
    assert back == ctrl and meta == {"lam": 3.0}
    json_path = ctrl.save(tmp_path / "g.json")
    text = json_path.read_text()
    assert '  ["s", 1, "sin", 2, "cos", 0.25],' in text.splitlines()
    assert len(text.splitlines()) < 30 and gs.Control.load(json_path) == ctrl


def test_minimal_hand_written_tables(tmp_path):
    (tmp_path / "m.json").write_text('{"modes": [["s", 1, "sin", 1, "cos", 0.2]]}')
    c = gs.Control.load(tmp_path / "m.json")
    assert c.basis == gs.Basis(L=1, K=1, omega=W, fields="s") and c.coeffs.tolist() == [0, 0, 0.2, 0]
    (tmp_path / "m.csv").write_text("field,k,time,l,space,coef\nu,2,cos,3,sin,0.5\n")
    c = gs.Control.load(tmp_path / "m.csv")
    assert c.basis.omega == W and c.to_modes() == [("u", 2, "cos", 3, "sin", 0.5)]
    (tmp_path / "o.json").write_text('{"omega": 2.0, "modes": [["s", 1, "sin", 1, "cos", 1]]}')
    assert gs.Control.load(tmp_path / "o.json").omega == 2.0


BAD_TABLES = [
    ("b.csv", "field,k,time,l,space,coef\ns,1,cos,1,cos,abc\n", "CSV row 1: coef must be a real number, got 'abc'"),
    ("b.csv", "field,k,time,l,space,cof\ns,1,cos,1,cos,1\n", "did you mean 'coef'"),
    ("b.csv", "field,k,time,l,space,coef\ns,1.5,cos,1,cos,1\n", "CSV row 1: k must be an integer >= 1"),
    ("b.json", '{"mods": []}', "unknown key 'mods' (did you mean 'modes'?)"),
    ("b.json", '{"modes": [["s", 1, "cos", 1, "cos"]]}', "mode row 1 must be"),
    ("b.json", '{"modes": [["x", 1, "cos", 1, "cos", 1]]}', "field must be 's' or 'u', got 'x'"),
    ("b.json", '{"basis": {"L": 1.7, "K": 1, "omega": 1}, "modes": []}', "L must be an integer, got 1.7"),
    ("b.json", '{"basis": {"L": 1, "K": 1, "omega": 1, "u_mean": "false"}, "modes": []}',
     "u_mean must be True or False, got 'false'"),
    ("b.json", '{"basis": {"K": 1, "omega": 1}, "modes": []}', "missing 'L'"),
    ("b.json", '{"format": "other", "modes": []}', "format is 'other'"),
    ("b.json", '{"modes": [', "not valid JSON"),
    ("b.json", '{"basis": {"L": 1, "K": 1, "omega": 1}, "modes": [["s", 2, "cos", 1, "cos", 1]]}',
     "mode row 1 ('s', 2, 'cos', 1, 'cos') is not in the table's basis"),
]


@pytest.mark.parametrize("name, text, words", BAD_TABLES, ids=[w[:30] for *_, w in BAD_TABLES])
def test_bad_mode_tables_name_the_field_or_row(tmp_path, name, text, words):
    (tmp_path / name).write_text(text)
    with pytest.raises(ModeTableError) as info:
        gs.Control.load(tmp_path / name)
    assert words in str(info.value) and name in str(info.value)


def test_complex_coefficients_are_refused():
    with pytest.raises(TypeError, match="must be real"):
        gs.Control(gs.Basis(), np.ones(8) * (1 + 1j))


# --- messages, not tracebacks ------------------------------------------------------------
def run(*argv, **kw):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "gaitsearch", *map(str, argv)],
                          capture_output=True, text=True, env=env, **kw)


def test_an_unwritable_out_is_refused_before_computing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(os, "access", lambda path, mode: False)   # as for a read-only folder
    assert cli.main(["optimize", "--lam", "1", "--out", str(tmp_path / "g.json")]) == 2
    assert "is not writable" in capsys.readouterr().err


def test_a_failed_write_after_computing_saves_the_result_elsewhere(tmp_path, monkeypatch, capsys):
    real_save = gs.Control.save

    def failing(self, path, metadata=None):
        if Path(path).parent == tmp_path:
            raise PermissionError(13, "Permission denied", str(path))
        return real_save(self, path, metadata)

    monkeypatch.setattr(gs.Control, "save", failing)
    assert cli.main(["optimize", "--lam", "1", "--out", str(tmp_path / "g.json")]) == 1
    out = out_json(capsys)
    saved = Path(out["out"])
    assert saved.parent != tmp_path and gs.Control.load_with_metadata(saved)[1]["lam"] == 1.0


def test_out_naming_a_file_or_folder_is_a_message(tmp_path):
    (tmp_path / "f").write_text("x")
    proc = run("search", "--lam", "1", "--n-samples", "5", "--out", tmp_path / "f")
    assert proc.returncode == 2 and "exists and is not a folder" in proc.stderr
    (tmp_path / "d.json").mkdir()
    proc = run("optimize", "--lam", "1", "--out", tmp_path / "d.json")
    assert proc.returncode == 2 and "is a folder" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_broken_pipe_is_quiet():
    spec = ROOT / "experiments" / "specs" / "example_sweep.toml"
    cmd = (f"{sys.executable} -m gaitsearch sweep {spec} --out /tmp/_gs_never --dry-run "
           "| head -n 1")
    proc = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr


def test_debug_shows_the_traceback(tmp_path):
    (tmp_path / "bad.json").write_text('{"mods": []}')
    assert "Traceback" not in run("evaluate", tmp_path / "bad.json").stderr
    assert "Traceback" in run("--debug", "evaluate", tmp_path / "bad.json").stderr


# --- memory ------------------------------------------------------------------------------
def test_large_bases_are_refused_with_the_estimate(monkeypatch):
    # a fixed budget, so that the test means the same on any machine: the estimates at
    # L = 2000 (16000 coefficients) are 3.0 GB (block forms and optimum: memory.forms_bytes)
    # and 47 GB (finite differences)
    monkeypatch.setenv(memory.BUDGET_ENV, "2G")
    big = gs.Basis(L=2000)
    for call in (lambda: gs.optimize(big, 1.0),
                 lambda: gs.random_search(big, 1.0, n_samples=10),
                 lambda: gs.evaluate(gs.Control(big, np.ones(big.size)), 1.0, method="fd",
                                     tol=1e-6)):
        with pytest.raises(memory.MemoryBudgetError, match=r"would need about [\d.]+ GB"):
            call()


def test_the_budget_variable(monkeypatch):
    monkeypatch.delenv(memory.BUDGET_ENV, raising=False)
    assert memory.budget() == int(memory.DEFAULT_FRACTION * memory.machine_memory())
    monkeypatch.setenv(memory.BUDGET_ENV, "1M")
    assert memory.budget() == 2**20
    with pytest.raises(memory.MemoryBudgetError, match="GAITSEARCH_MEMORY_BUDGET=1M"):
        gs.optimize(gs.Basis(L=40), 1.0)            # 320 coefficients: 77 MB of forms and optimum
    monkeypatch.setenv(memory.BUDGET_ENV, "0.25")
    assert memory.budget() == int(0.25 * memory.machine_memory())
    monkeypatch.setenv(memory.BUDGET_ENV, "lots")
    with pytest.raises(ValueError, match="got 'lots'"):
        memory.budget()


def test_cli_refuses_a_large_basis_with_a_message(capsys, monkeypatch):
    monkeypatch.setenv(memory.BUDGET_ENV, "2G")      # L = 2000: 3.0 GB of block forms
    assert cli.main(["optimize", "--lam", "1", "--L", "2000", "--out", "x.json"]) == 2
    err = capsys.readouterr().err
    assert "over the memory budget" in err and "Traceback" not in err
