"""Sweeps: spec validation, per-task seeds, atomic checkpoints, resume after SIGINT, SIGTERM and
kill -9, independence of worker count and order, Dask, failures, progress.  The interruption
tests here signal a running sweep from outside and bound how fast it stops (marker
``timing``); their deterministic variants are in test_sweep_signals.py.

The machinery is exercised on cheap tasks (spectral evaluations of the closed-form protocols
and of random controls, about a millisecond each); the interruption tests slow each task down
inside a subprocess so that a signal lands mid-sweep.
"""
from __future__ import annotations

import concurrent.futures as cf
import importlib
import json
import math
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import gaitsearch as gs

sw = importlib.import_module("gaitsearch.sweep")  # robust to a gs.sweep function

LAMS = [0.0, 1e-3, 0.01, 0.1, 1.0, 3.0, 10.0, 100.0, 1e4, 1e8]
SPEC = {
    "sweep": {"name": "test", "seed": 7},
    "params": {"kind": "evaluate"},
    "grid": {"control": ["travelling_wave", "standing_wave", "random"], "lam": LAMS},
}
N_TASKS = 3 * len(LAMS)
SPEC_TOML = f"""
[sweep]
name = "test"
seed = 7

[params]
kind = "evaluate"

[grid]
control = ["travelling_wave", "standing_wave", "random"]
lam = {json.dumps(LAMS)}
"""

# Runs the CLI with every task slowed down by GAITSEARCH_TEST_DELAY seconds.  The patch sits
# at module level, so spawned worker processes (which import this file as __mp_main__) get it.
SLOW_CLI = """
import importlib, os, signal, sys, time
# the test's own signal dispositions, whatever this process inherited (a background job of a
# non-interactive shell starts with SIGINT ignored): GAITSEARCH_TEST_IGNORE names those ignored
IGNORED = os.environ.get("GAITSEARCH_TEST_IGNORE", "").split(",")
for name in ("SIGINT", "SIGTERM", "SIGHUP"):
    sig = getattr(signal, name)
    signal.signal(sig, signal.SIG_IGN if name in IGNORED else
                  signal.default_int_handler if name == "SIGINT" else signal.SIG_DFL)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
tasks = importlib.import_module("gaitsearch.sweep.tasks")
_run = tasks.run_task
def _slow(payload):
    time.sleep(float(os.environ["GAITSEARCH_TEST_DELAY"]))
    return _run(payload)
tasks.run_task = _slow
if __name__ == "__main__":
    from gaitsearch.cli import main
    sys.exit(main(sys.argv[1:]))
"""


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted serial run of SPEC: its folder and results.csv text."""
    out = tmp_path_factory.mktemp("reference") / "run"
    res = sw.sweep(SPEC, out, quiet=True)
    assert res.complete and res.completed == N_TASKS
    return out, (out / "results.csv").read_text()


def _files(out):
    return sorted(p for p in (Path(out) / "tasks").glob("*.json") if ".failed" not in p.name)


def _spec_file(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC_TOML)
    return path


def _start_slow(tmp_path, out, delay, *extra, ignored=(), new_group=False):
    """The CLI sweep of SPEC in a child with tasks slowed down by ``delay`` seconds, default
    dispositions of SIGINT, SIGTERM and SIGHUP (``ignored``: signal names left ignored), stdin
    closed; ``new_group``: in a process group of its own (with its workers)."""
    script = tmp_path / "slow_cli.py"
    script.write_text(SLOW_CLI)
    env = {**os.environ, "GAITSEARCH_TEST_DELAY": str(delay),
           "GAITSEARCH_TEST_IGNORE": ",".join(ignored)}
    return subprocess.Popen([sys.executable, str(script), "sweep", str(_spec_file(tmp_path)),
                             "--out", str(out), "--quiet", *extra], env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=new_group)


def _wait_for_files(proc, out, n, timeout=60):
    start = time.monotonic()
    while len(_files(out)) < n:
        if proc.poll() is not None:
            raise AssertionError(f"sweep ended (rc {proc.returncode}) before {n} tasks: "
                                 f"{proc.stderr.read()}")
        if time.monotonic() - start > timeout:
            proc.kill()
            raise AssertionError(f"fewer than {n} tasks done after {timeout} s")
        time.sleep(0.02)


def _children(pid):
    try:
        import psutil

        return [p.pid for p in psutil.Process(pid).children(recursive=True)]
    except ImportError:  # pragma: no cover - psutil comes with distributed
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
        return [int(x) for x in text.split()]


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (dead, not yet reaped) counts as gone
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _assert_all_exit(pids, within):
    deadline = time.monotonic() + within
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [p for p in pids if _alive(p)]


# --------------------------------------------------------------------------------------------
# spec
# --------------------------------------------------------------------------------------------
def test_grid_expands_in_order_with_defaults_and_per_task_seeds():
    spec = sw.load_spec({
        "sweep": {"seed": 11},
        "params": {"kind": "evaluate", "control": "travelling_wave"},
        "grid": [{"lam": [0, 1], "L": [1, 2]},
                 {"kind": "optimize", "lam": 2.5, "seed": 5}],
    })
    tasks = spec.tasks
    assert [(t["kind"], t["lam"], t["L"]) for t in tasks] == [
        ("evaluate", 0.0, 1), ("evaluate", 0.0, 2), ("evaluate", 1.0, 1), ("evaluate", 1.0, 2),
        ("optimize", 2.5, 1)]                       # last key fastest, blocks concatenated
    assert tasks[0] == {"kind": "evaluate", "lam": 0.0, "L": 1, "K": 1,
                        "omega": gs.OMEGA_PAPER, "u_mean": False, "fields": "su",
                        "control": "travelling_wave", "method": "spectral"}
    assert tasks[4]["cost"] == 0.5 and tasks[4]["amplitude"] == 1.0
    entries = spec.entries()
    children = np.random.SeedSequence(11).spawn(5)
    for i in range(4):  # derived: SeedSequence(root).spawn(n)[i], recorded with its spawn key
        assert entries[i]["seed"] == int(children[i].generate_state(1, np.uint64)[0] >> 1)
        assert entries[i]["spawn_key"] == [i]
    assert entries[4]["seed"] == 5 and entries[4]["spawn_key"] is None   # explicit seed kept
    assert len({e["seed"] for e in entries}) == 5
    # a task's seed does not depend on how many tasks follow it
    longer = sw.load_spec({"sweep": {"seed": 11}, "params": {"kind": "evaluate",
                           "control": "travelling_wave"}, "grid": {"lam": [0, 1, 2, 3, 4, 5]}})
    assert longer.entries()[1]["seed"] == entries[1]["seed"]


def test_toml_and_dict_specs_agree(tmp_path):
    a = sw.load_spec(_spec_file(tmp_path))
    b = sw.load_spec(SPEC)
    assert a.identity() == b.identity() and len(a) == N_TASKS


def test_example_spec_is_valid():
    path = Path(__file__).resolve().parents[1] / "experiments" / "specs" / "example_sweep.toml"
    spec = sw.load_spec(path)
    kinds = {t["kind"] for t in spec.tasks}
    assert "evaluate" in kinds and spec.name == "example"


BAD_SPECS = [
    ({"grid": {"lam": [0.0, -1.0]}}, "lam = -1.0"),
    ({"grid": {"lam": ["abc"]}}, "lam = 'abc'"),
    ({"grid": {"lam": [0.0]}, "params": {"kind": "evalute"}}, "kind = 'evalute'"),
    ({"grid": {"lam": [0.0], "lamda": [1.0]}}, "lamda"),
    ({"grid": {"lam": [0.0], "L": [1, 0]}}, "L = 0"),
    ({"grid": {"lam": [0.0], "L": [1.5]}}, "L = 1.5"),
    ({"grid": {"lam": [0.0], "omega": [-2.0]}}, "omega = -2.0"),
    ({"grid": {"lam": [0.0], "fields": ["x"]}}, "fields = 'x'"),
    ({"grid": {"lam": [0.0], "u_mean": ["yes"]}}, "u_mean = 'yes'"),
    ({"grid": {"lam": [0.0], "control": ["no_such_wave"]}}, "control = 'no_such_wave'"),
    ({"grid": {"lam": [0.0], "method": ["rk4"]}}, "method = 'rk4'"),
    ({"grid": {"lam": [0.0], "tol": [1e-3]}}, "tol = 0.001"),
    ({"grid": {"lam": [], "L": [1]}}, "lam is an empty list"),
    ({"grid": {"lam": [0.0], "seed": [-3]}}, "seed = -3"),
    ({"grid": {"lam": [0.0], "control": ["standing_wave"], "omega": [1.0]}}, "omega = 1.0"),
    ({"grid": {"lam": [0.0], "n_samples": [10]}}, "n_samples"),
    ({"grid": {"lam": [1.0], "seed": [1, 1]}}, "identical"),
    ({"grid": {"lam": [0.0]}, "params": {"kind": "evaluate", "L": [1, 2]}}, "is a list"),
    ({"grid": {"lam": [0.0]}, "sweep": {"seed": -1}}, "seed must be an integer >= 0, got -1"),
    ({"grid": {"lam": [0.0]}, "sweeps": {}}, "unknown spec section(s) ['sweeps']"),
    ({"grid": {"lam": [1.0], "kind": ["search"], "n_samples": [0]}}, "n_samples = 0"),
]


@pytest.mark.parametrize("change, words", BAD_SPECS, ids=[w for _, w in BAD_SPECS])
def test_bad_values_are_refused_naming_the_value(change, words, tmp_path):
    spec = {"params": {"kind": "evaluate", "control": "travelling_wave"}}
    for key, value in change.items():
        spec[key] = {**spec.get(key, {}), **value} if isinstance(value, dict) else value
    with pytest.raises(sw.SpecError) as info:
        sw.sweep(spec, tmp_path / "out", quiet=True)
    assert words in str(info.value)
    assert not (tmp_path / "out").exists()   # nothing written for a bad spec


def test_bad_spec_files(tmp_path):
    with pytest.raises(sw.SpecError, match="does not exist"):
        sw.load_spec(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[grid\nlam = 1")
    with pytest.raises(sw.SpecError, match="not valid TOML"):
        sw.load_spec(broken)
    table = tmp_path / "junk.json"
    table.write_text('{"format": "something else"}')
    with pytest.raises(sw.SpecError, match="not a readable mode table"):
        sw.load_spec({"params": {"kind": "evaluate", "control": str(table)},
                      "grid": {"lam": [0.0]}})


# --------------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------------
def test_results_are_the_direct_evaluations(reference, tmp_path):
    out, text = reference
    table = pd.read_csv(out / "results.csv")
    assert list(table["task"]) == list(range(N_TASKS)) and set(table["status"]) == {"done"}
    manifest = json.loads((out / "manifest.json").read_text())
    for row, entry in zip(table.itertuples(), manifest["tasks"]):
        if row.control == "random":
            x = np.random.default_rng(entry["seed"]).standard_normal(gs.Basis().size)
            ctrl = gs.Control(gs.Basis(), x)
            ctrl = ctrl.scaled(1 / math.sqrt(gs.evaluate(ctrl, 0.0).amplitude))
        else:
            ctrl = getattr(gs.limits, row.control)()
        ev = gs.evaluate(ctrl, row.lam)
        assert (row.P2, row.C2_mech, row.C2_chem, row.amplitude) == (
            ev.P2, ev.C2_mech, ev.C2_chem, ev.amplitude)   # exact: same code, same inputs
    tw0 = table[(table.control == "travelling_wave") & (table.lam == 0)].iloc[0]
    assert abs(tw0.P2 - 1 / (4 * math.pi)) < 1e-15
    assert np.allclose(table[table.control == "random"].amplitude, 1.0, rtol=1e-14)
    # the table read back equals what sweep returned and read_results rebuilds
    pd.testing.assert_frame_equal(sw.read_results(out), table)
    assert manifest["status"]["complete"] and manifest["code_version"] == gs.provenance.code_version()
    assert manifest["n_tasks"] == N_TASKS and len(manifest["runs"]) == 1


def test_rerun_of_a_finished_sweep_runs_nothing(reference, tmp_path):
    _, text = reference
    out = tmp_path / "out"
    sw.sweep(SPEC, out, quiet=True)
    again = sw.sweep(SPEC, out, quiet=True)
    assert again.completed == 0 and again.complete
    assert (out / "results.csv").read_text() == text


class ShuffledExecutor(cf.Executor):
    """Runs the submitted calls in a random order, on two threads, after a short delay."""

    def __init__(self, seed):
        self._rng = random.Random(seed)
        self._pool = cf.ThreadPoolExecutor(2)

    def submit(self, fn, *args):
        delay = self._rng.random() * 0.01
        return self._pool.submit(lambda: (time.sleep(delay), fn(*args))[1])

    def shutdown(self, wait=True, **kw):
        self._pool.shutdown(wait)


def test_table_does_not_depend_on_worker_count_or_order(reference, tmp_path):
    _, text = reference
    res = sw.sweep(SPEC, tmp_path / "procs", workers=2, quiet=True)
    assert res.complete
    assert (tmp_path / "procs" / "results.csv").read_text() == text
    pids = {json.loads(p.read_text())["pid"] for p in _files(tmp_path / "procs")}
    assert os.getpid() not in pids and len(pids) >= 1          # ran in worker processes
    with cf.ThreadPoolExecutor(2) as ex:
        sw.sweep(SPEC, tmp_path / "threads", executor=ex, quiet=True)
    assert (tmp_path / "threads" / "results.csv").read_text() == text
    ex = ShuffledExecutor(3)
    sw.sweep(SPEC, tmp_path / "shuffled", executor=ex, quiet=True)
    ex.shutdown()
    assert (tmp_path / "shuffled" / "results.csv").read_text() == text


def test_local_workers_run_single_threaded(tmp_path):
    before = {k: os.environ.get(k) for k in sw.SINGLE_THREAD_ENV}
    engine = sw.Engine(workers=2)
    try:
        got = [engine.executor.submit(os.getenv, k).result(timeout=60)
               for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")]
    finally:
        engine.close()
    assert got == ["1", "1", "1"]
    assert {k: os.environ.get(k) for k in sw.SINGLE_THREAD_ENV} == before   # parent restored


def test_dask_local_cluster_gives_the_serial_table(reference, tmp_path):
    import distributed  # not skipped: CI installs the dask extra, so a failure here is real

    _, text = reference
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        sw.sweep(SPEC, tmp_path / "client", executor=client, quiet=True)
        sw.sweep(SPEC, tmp_path / "executor", executor=client.get_executor(), quiet=True)
        res = sw.sweep(SPEC, tmp_path / "address", scheduler=cluster.scheduler_address,
                       quiet=True)
        from gaitsearch.cli import main

        assert main(["sweep", str(_spec_file(tmp_path)), "--out", str(tmp_path / "cli"),
                     "--scheduler", cluster.scheduler_address, "--quiet"]) == 0
    assert res.complete
    for name in ("client", "executor", "address", "cli"):
        assert (tmp_path / name / "results.csv").read_text() == text, name
    runs = json.loads((tmp_path / "address" / "manifest.json").read_text())["runs"]
    assert runs[0]["executor"].startswith("dask scheduler")


def test_dask_is_imported_only_when_asked_for(tmp_path):
    code = textwrap.dedent(f"""
        import importlib, sys
        import gaitsearch.cli
        sw = importlib.import_module("gaitsearch.sweep")
        sw.sweep({SPEC!r}, {str(tmp_path / 'out')!r}, quiet=True)
        bad = [m for m in ("dask", "distributed") if m in sys.modules]
        assert not bad, bad
        print("ok")
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr


# --------------------------------------------------------------------------------------------
# resume
# --------------------------------------------------------------------------------------------
@pytest.mark.timing
@pytest.mark.parametrize("workers", [None, 2], ids=["serial", "2-workers"])
def test_resume_after_kill_9(reference, tmp_path, workers):
    _, text = reference
    out = tmp_path / "out"
    proc = _start_slow(tmp_path, out, 0.1, *(["--workers", str(workers)] if workers else []))
    _wait_for_files(proc, out, 5)
    children = _children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(timeout=30) == -signal.SIGKILL
    k = len(_files(out))
    assert 5 <= k < N_TASKS
    if workers:  # orphaned workers notice their driver died and exit within a second or so
        assert len(children) >= 2
        _assert_all_exit(children, within=10)
    assert not (out / "results.csv").exists()   # killed before any table was written
    res = subprocess.run([sys.executable, "-m", "gaitsearch", "sweep", str(_spec_file(tmp_path)),
                          "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert (out / "results.csv").read_text() == text          # identical to uninterrupted
    runs = json.loads((out / "manifest.json").read_text())["runs"]
    assert [r["completed"] for r in runs] == [k, N_TASKS - k]  # recounted from the task files
    assert runs[0]["interrupted"] == "killed" and runs[1]["interrupted"] is None
    written_by = [json.loads(p.read_text())["run"] for p in _files(out)]
    assert written_by.count(0) == k and written_by.count(1) == N_TASKS - k   # none twice
    assert not list(out.rglob(".tmp-*"))


@pytest.mark.timing
@pytest.mark.parametrize("signame, workers", [("SIGTERM", None), ("SIGINT", 2)],
                         ids=["SIGTERM-serial", "SIGINT-2-workers"])
def test_resume_after_sigterm_and_sigint(reference, tmp_path, signame, workers):
    _, text = reference
    out = tmp_path / "out"
    sig = getattr(signal, signame)
    proc = _start_slow(tmp_path, out, 0.1, *(["--workers", str(workers)] if workers else []))
    _wait_for_files(proc, out, 4)
    children = _children(proc.pid)
    start = time.monotonic()
    proc.send_signal(sig)
    rc = proc.wait(timeout=30)
    assert rc == 128 + sig, proc.stderr.read()
    assert time.monotonic() - start < 10           # stops promptly
    if workers:
        assert len(children) >= 2
        _assert_all_exit(children, within=5)   # the driver ended its workers
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["runs"][-1]["interrupted"] == signame
    k = len(_files(out))
    assert manifest["status"]["done"] == k and manifest["status"]["pending"] == N_TASKS - k
    partial = pd.read_csv(out / "results.csv")
    assert (partial.status == "done").sum() == k and (partial.status == "pending").sum() == N_TASKS - k
    res = sw.sweep(_spec_file(tmp_path), out, quiet=True)
    assert res.completed == N_TASKS - k
    assert (out / "results.csv").read_text() == text


# --------------------------------------------------------------------------------------------
# refusals, failures, files
# --------------------------------------------------------------------------------------------
def test_changed_spec_is_refused(reference, tmp_path):
    out = tmp_path / "out"
    sw.sweep(SPEC, out, quiet=True)
    before = (out / "results.csv").read_text()
    changed = json.loads(json.dumps(SPEC))
    changed["grid"]["lam"][3] = 0.2
    with pytest.raises(sw.SpecMismatchError, match=r"task 3: lam 0.1 -> 0.2"):
        sw.sweep(changed, out, quiet=True)
    reseeded = {**SPEC, "sweep": {"seed": 8}}
    with pytest.raises(sw.SpecMismatchError, match="seed 7 -> 8"):
        sw.sweep(reseeded, out, quiet=True)
    longer = json.loads(json.dumps(SPEC))
    longer["grid"]["lam"].append(5.0)
    with pytest.raises(sw.SpecMismatchError, match=f"number of tasks {N_TASKS} -> {N_TASKS + 3}"):
        sw.sweep(longer, out, quiet=True)
    assert (out / "results.csv").read_text() == before
    # a control file whose content changed is a changed spec too
    ctrl_path = tmp_path / "gait.json"
    gs.limits.travelling_wave().save(ctrl_path)
    spec = {"params": {"kind": "evaluate", "control": str(ctrl_path)}, "grid": {"lam": [1.0]}}
    sw.sweep(spec, tmp_path / "file", quiet=True)
    gs.limits.travelling_wave().scaled(2.0).save(ctrl_path)
    with pytest.raises(sw.SpecMismatchError, match="content of control file"):
        sw.sweep(spec, tmp_path / "file", quiet=True)


def test_folder_that_is_not_a_sweep_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(sw.SweepFolderError, match="not empty and holds no sweep"):
        sw.sweep(SPEC, tmp_path, quiet=True)


def test_a_second_concurrent_sweep_is_refused(tmp_path):
    import fcntl

    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".lock", "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        with pytest.raises(sw.SweepBusyError, match="another sweep is running"):
            sw.sweep(SPEC, out, quiet=True)


def test_failed_tasks_are_logged_marked_and_retried(reference, tmp_path, monkeypatch, capsys):
    _, text = reference
    out = tmp_path / "out"
    real = sw.tasks.run_task

    def flaky(payload):
        if payload["params"]["lam"] == 1.0:
            raise RuntimeError("solver blew up")
        return real(payload)

    monkeypatch.setattr(sw.tasks, "run_task", flaky)
    res = sw.sweep(SPEC, out)
    failed = [i for i, t in enumerate(sw.load_spec(SPEC).tasks) if t["lam"] == 1.0]
    assert res.failed == failed and res.failed_now == 3 and not res.complete
    assert res.completed == N_TASKS - 3                      # the sweep went on
    err = capsys.readouterr().err
    assert "solver blew up" in err and "control='standing_wave'" in err
    log = [json.loads(line) for line in (out / "failures.jsonl").read_text().splitlines()]
    assert [r["task"] for r in log] == failed
    assert all(r["params"]["lam"] == 1.0 and "RuntimeError: solver blew up" in r["error"]
               and "Traceback" in r["traceback"] and isinstance(r["seed"], int) for r in log)
    table = pd.read_csv(out / "results.csv")
    assert list(table.loc[table.status == "failed", "task"]) == failed
    assert table.loc[table.status == "failed", "P2"].isna().all()
    for i in failed:
        assert (out / "tasks" / f"{i:06d}.failed.json").exists()
    monkeypatch.setattr(sw.tasks, "run_task", real)
    again = sw.sweep(SPEC, out, quiet=True)
    assert again.completed == 3 and again.complete           # only the failed ones reran
    assert not list((out / "tasks").glob("*.failed.json"))
    assert (out / "results.csv").read_text() == text


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "x.json"
    sw.atomic_write_text(path, "old")
    assert path.read_text() == "old" and oct(path.stat().st_mode & 0o777) != oct(0o600)

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        sw.atomic_write_text(path, "new")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]   # no temporary left


def test_stale_temporaries_and_corrupt_task_files_are_handled(reference, tmp_path):
    _, text = reference
    out = tmp_path / "out"
    sw.sweep(SPEC, out, quiet=True)
    (out / "tasks" / ".tmp-000003.json.abc").write_text("{half")
    (out / "tasks" / "000004.json").write_text("{half a reco")   # as after a power loss
    (out / "tasks" / "000005.json").unlink()
    res = sw.sweep(SPEC, out, quiet=True)
    assert res.completed == 2                # the corrupt and the missing task rerun
    assert not list(out.rglob(".tmp-*"))
    assert (out / "results.csv").read_text() == text


def test_progress_bar_and_quiet(tmp_path, capsys):
    sw.sweep(SPEC, tmp_path / "a", quiet=True)
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""
    sw.sweep(SPEC, tmp_path / "b")
    err = capsys.readouterr().err
    assert f"{N_TASKS}/{N_TASKS}" in err and "task/s" in err   # done/total and rate
    assert "00:00" in err                                       # elapsed<remaining


def test_bad_executor_arguments(tmp_path):
    with pytest.raises(ValueError, match="workers must be an integer >= 1, got 0"):
        sw.sweep(SPEC, tmp_path / "a", workers=0, quiet=True)
    with pytest.raises(ValueError, match="only one of"):
        with cf.ThreadPoolExecutor(1) as ex:
            sw.sweep(SPEC, tmp_path / "b", executor=ex, workers=2, quiet=True)
    with pytest.raises(TypeError, match="concurrent.futures.Executor"):
        sw.sweep(SPEC, tmp_path / "c", executor=object(), quiet=True)


# --------------------------------------------------------------------------------------------
# optimize and search tasks (need gaitsearch.optimize / gaitsearch.search)
# --------------------------------------------------------------------------------------------
def test_optimize_and_search_tasks_write_mode_tables(tmp_path):
    spec = {"sweep": {"seed": 3},
            "grid": [{"kind": "optimize", "lam": [0.0, 10.0]},
                     {"kind": "search", "lam": 10.0, "n_samples": 400, "strategy": "blind",
                      "keep": 2}]}
    res = sw.sweep(spec, tmp_path / "out", quiet=True)
    assert res.complete
    t = res.table
    assert abs(t.loc[0, "P2"] - 1 / (4 * math.pi)) < 1e-14      # the lambda -> 0 optimum
    assert (t.loc[:1, "upper_bound"] - t.loc[:1, "P2"]).abs().max() < 1e-12
    for i in (0, 1):
        ctrl = gs.Control.load(tmp_path / "out" / "gaits" / f"{i:06d}_0.json")
        assert abs(gs.evaluate(ctrl, t.loc[i, "lam"]).P2 - t.loc[i, "P2"]) < 1e-12
    best = gs.Control.load(tmp_path / "out" / "gaits" / "000002_0.json")
    assert (tmp_path / "out" / "gaits" / "000002_1.json").exists()
    assert abs(gs.evaluate(best, 10.0).P2 - t.loc[2, "P2"]) < 1e-12
    assert t.loc[2, "P2"] <= t.loc[1, "upper_bound"] + 1e-12     # search below the certified bound
    search_table = pd.read_csv(tmp_path / "out" / "gaits" / "000002.csv")
    assert search_table["P2"].iloc[0] == t.loc[2, "P2"]
