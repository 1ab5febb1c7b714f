"""The ``gaitsearch`` command line: help, evaluate, optimize, search, sweep, errors.

Most commands are run in-process through :func:`gaitsearch.cli.main` (fast); a few go through
``python -m gaitsearch`` in a subprocess to check the module entry point and exit statuses.
"""
from __future__ import annotations

import importlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import gaitsearch as gs
from gaitsearch import cli

ROOT = Path(__file__).resolve().parents[1]


def run(*argv):
    """``python -m gaitsearch ARGV`` in a subprocess."""
    return subprocess.run([sys.executable, "-m", "gaitsearch", *map(str, argv)],
                          capture_output=True, text=True, cwd=ROOT)


def rand_control():
    x = np.random.default_rng(5).standard_normal(gs.Basis(L=2, K=2).size)
    return gs.Control(gs.Basis(L=2, K=2), x)


# --------------------------------------------------------------------------------------------
# help
# --------------------------------------------------------------------------------------------
def test_help_explains_every_command(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    top = capsys.readouterr().out
    for command in ("evaluate", "optimize", "search", "sweep"):
        assert command in top
    expected = {
        "evaluate": ["--lam", "--method", "--tol", "mode table", "travelling_wave"],
        "optimize": ["--lam", "--cost", "--amplitude", "--out", "--L", "--K", "--u-mean"],
        "search": ["--n-samples", "--seed", "--strategy", "--keep", "--out"],
        "sweep": ["--out", "--workers", "--scheduler", "--quiet", "kill -9", "NUMBA_NUM_THREADS"],
    }
    for command, words in expected.items():
        with pytest.raises(SystemExit) as info:
            cli.main([command, "--help"])
        assert info.value.code == 0
        text = " ".join(capsys.readouterr().out.split())
        for w in words:
            assert w in text, (command, w)


def test_python_dash_m_entry_point():
    proc = run("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"gaitsearch {gs.__version__}"
    proc = run()
    assert proc.returncode == 2 and "COMMAND" in proc.stderr   # a command is required


# --------------------------------------------------------------------------------------------
# evaluate
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_evaluate_mode_table_prints_the_metrics_as_json(tmp_path, suffix, capsys):
    ctrl = rand_control()
    path = ctrl.save(tmp_path / f"gait{suffix}")
    assert cli.main(["evaluate", str(path), "--lam", "3.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    ev = gs.evaluate(ctrl, 3.5)
    for key, value in ev.as_dict().items():
        assert out[key] == value, key          # JSON floats round-trip exactly
    assert out["basis"] == ctrl.basis.to_dict() and out["control"] == str(path)


def test_evaluate_named_protocol_through_python_dash_m():
    proc = run("evaluate", "travelling_wave")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert abs(out["P2"] - 1 / (4 * math.pi)) < 1e-15 and abs(out["C2"] - 0.5) < 1e-15


def test_evaluate_fd_passes_tol(capsys):
    assert cli.main(["evaluate", "travelling_wave", "--lam", "1", "--method", "fd",
                     "--tol", "1e-4"]) == 0
    out = json.loads(capsys.readouterr().out)
    exact = gs.evaluate(gs.limits.travelling_wave(), 1.0)
    assert out["method"] == "fd" and abs(out["P2"] - exact.P2) < 1e-3 * exact.amplitude


BAD_INPUT = [
    (["evaluate", "travelling_wave", "--lam", "-1"], "lam must be finite and >= 0, got '-1'"),
    (["evaluate", "travelling_wave", "--lam", "abc"], "got 'abc'"),
    (["evaluate", "travelling_wave", "--lam", "nan"], "got 'nan'"),
    (["evaluate", "no_such_file.json"], "'no_such_file.json' is neither a file nor"),
    (["evaluate", "travelling_wave", "--method", "rk4"], "'rk4'"),
    (["evaluate", "travelling_wave", "--tol", "1e-3"], "--tol 0.001 applies only to --method fd"),
    (["evaluate", "travelling_wave", "--method", "fd", "--tol", "-2"], "got '-2'"),
    (["optimize", "--lam", "1", "--L", "0", "--out", "g.json"], "L must be >= 1 (--L 0 is allowed only with --u-mean), got 0"),
    (["optimize", "--lam", "1", "--out", "g.txt"], "'g.txt' must end in .json or .csv"),
    (["optimize", "--lam", "1", "--out", "no/such/dir/g.json"], "does not exist"),
    (["search", "--lam", "1", "--n-samples", "0", "--out", "d"], "n-samples must be >= 1, got '0'"),
    (["sweep", "no_such_spec.toml", "--out", "d"], "'no_such_spec.toml' does not exist"),
    (["sweep", "s.toml", "--out", "d", "--workers", "0"], "workers must be >= 1, got '0'"),
    (["sweep", "s.toml", "--out", "d", "--workers", "2", "--scheduler", "tcp://x:1"],
     "not allowed with argument"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
]


@pytest.mark.parametrize("argv, words", BAD_INPUT, ids=[" ".join(a[:3]) for a, _ in BAD_INPUT])
def test_bad_input_names_the_value_and_exits_non_zero(argv, words, capsys, tmp_path,
                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = cli.main(argv)
    except SystemExit as e:    # argparse's own errors
        code = e.code
    assert code == 2
    err = " ".join(capsys.readouterr().err.split())
    assert words in err


def test_unreadable_mode_table_exit_status(tmp_path):
    junk = tmp_path / "junk.json"
    junk.write_text('{"format": "not-ours", "modes": []}')
    proc = run("evaluate", junk)
    assert proc.returncode == 2 and "is not a readable mode table" in proc.stderr
    assert "not-ours" in proc.stderr


# --------------------------------------------------------------------------------------------
# optimize and search: mode tables that evaluate reads back
# --------------------------------------------------------------------------------------------
def test_optimize_writes_a_mode_table_that_evaluate_reads_back(tmp_path, capsys):
    path = tmp_path / "opt.csv"
    assert cli.main(["optimize", "--lam", "10", "--L", "2", "--out", str(path)]) == 0
    opt = json.loads(capsys.readouterr().out)
    assert cli.main(["evaluate", str(path), "--lam", "10"]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert abs(ev["P2"] - opt["P2"]) < 1e-14 and abs(ev["C2"] - 0.5) < 1e-13
    assert abs(opt["upper_bound"] - opt["P2"]) < 1e-12 and ev["basis"]["L"] == 2


def test_search_writes_mode_tables_that_evaluate_reads_back(tmp_path, capsys):
    out = tmp_path / "search"
    assert cli.main(["search", "--lam", "1", "--n-samples", "300", "--strategy", "blind",
                     "--keep", "2", "--seed", "4", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert [Path(p).name for p in summary["gaits"]] == ["gait_000.json", "gait_001.json"]
    table = pd.read_csv(out / "search.csv")
    for rank in (0, 1):
        assert cli.main(["evaluate", str(out / f"gait_{rank:03d}.json"), "--lam", "1"]) == 0
        ev = json.loads(capsys.readouterr().out)
        assert abs(ev["P2"] - table["P2"].iloc[rank]) < 1e-12
    assert json.loads((out / "search.meta.json").read_text())["params"]["seed"] == 4


# --------------------------------------------------------------------------------------------
# sweep
# --------------------------------------------------------------------------------------------
SPEC = """
[sweep]
seed = 1
[params]
kind = "evaluate"
[grid]
control = ["travelling_wave", "random"]
lam = [0.0, 1.0, 10.0]
"""


def test_sweep_command_runs_resumes_and_refuses_changes(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(spec), "--out", str(out), "--dry-run"]) == 0
    assert "6 tasks, 0 already done" in capsys.readouterr().out
    assert not out.exists()                                # a dry run writes nothing
    assert cli.main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""
    table = pd.read_csv(out / "results.csv")
    assert len(table) == 6 and set(table.status) == {"done"}
    assert cli.main(["sweep", str(spec), "--out", str(out), "--dry-run"]) == 0
    assert "6 tasks, 6 already done" in capsys.readouterr().out
    spec.write_text(SPEC.replace("10.0", "20.0"))
    assert cli.main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "different spec" in err and "lam 10.0 -> 20.0" in err and "refused" in err


def test_sweep_command_bad_spec_value(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC.replace("lam = [0.0, 1.0, 10.0]", "lam = [0.0, -4.0]"))
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert "lam = -4.0" in capsys.readouterr().err


def test_sweep_command_with_failures_exits_1(tmp_path, capsys, monkeypatch):
    sw = importlib.import_module("gaitsearch.sweep.tasks")
    real = sw.run_task
    monkeypatch.setattr(sw, "run_task", lambda p: (_ for _ in ()).throw(ValueError("boom"))
                        if p["params"]["control"] == "random" else real(p))
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "3 of 6 tasks done, 3 failed" in err and "rerun the same command" in err


def test_sweep_command_on_the_example_spec_through_python_dash_m(tmp_path):
    spec = ROOT / "experiments" / "specs" / "example_sweep.toml"
    proc = run("sweep", spec, "--out", tmp_path / "ex", "--dry-run")
    assert proc.returncode == 0, proc.stderr
    assert "tasks, 0 already done" in proc.stdout


def test_a_signal_that_library_code_turns_into_another_error_is_reported_as_the_signal(
        monkeypatch, capsys):
    """pybind11 (matplotlib's transforms) turns a KeyboardInterrupt raised while it converts a
    call's arguments into a TypeError ("incompatible function arguments"); the command line must
    still stop as interrupted (exit 128 + the signal), not report an internal error."""
    def converting(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)                               # the handler raises here
        except KeyboardInterrupt:
            raise TypeError("affine_transform(): incompatible function arguments") from None
        return 0

    monkeypatch.setattr("gaitsearch.cli.parser._cmd_evaluate", converting)
    # Python's own SIGINT handler, as in an interactive shell (pytest may run with SIGINT
    # ignored, as a background job of a non-interactive shell does; the command keeps an
    # ignored signal ignored)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert cli.main(["evaluate", "gait.json"]) == 128 + signal.SIGINT
    finally:
        signal.signal(signal.SIGINT, previous)
    err = capsys.readouterr().err
    assert "interrupted" in err and "internal error" not in err

    def failing(args):
        raise TypeError("a real bug")

    monkeypatch.setattr("gaitsearch.cli.parser._cmd_evaluate", failing)
    assert cli.main(["evaluate", "gait.json"]) == 1         # without a signal: internal error
    assert "internal error: TypeError: a real bug" in capsys.readouterr().err
