"""Local sweep workers: started once per sweep (forked on Linux, so that they cost
milliseconds rather than the imports of a spawned process), fed the largest tasks first, and
gone when the sweep returns, also after a SIGINT."""
from __future__ import annotations

import importlib
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
import psutil
import pytest

sw = importlib.import_module("gaitsearch.sweep")
tasks = importlib.import_module("gaitsearch.sweep.tasks")
executors = importlib.import_module("gaitsearch.sweep.executors")
driver = importlib.import_module("gaitsearch.sweep.driver")

SPEC = {"sweep": {"name": "workers", "seed": 5}, "params": {"kind": "evaluate"},
        "grid": {"control": ["travelling_wave", "random"], "lam": [0.0, 0.5, 1.0, 4.0, 16.0]}}


def _children():
    return {p.pid for p in psutil.Process().children(recursive=True)
            if p.status() != psutil.STATUS_ZOMBIE}


def _wait_gone(pids, within=5.0):
    """The pids still alive after ``within`` seconds (zombies count as gone)."""
    deadline = time.monotonic() + within
    alive = set(pids)
    while alive and time.monotonic() < deadline:
        alive = {p for p in alive if psutil.pid_exists(p)
                 and psutil.Process(p).status() != psutil.STATUS_ZOMBIE}
        time.sleep(0.05)
    return alive


@pytest.fixture
def forked(monkeypatch):
    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork start method here")
    monkeypatch.setenv(executors.START_ENV, "fork")


def test_two_worker_sweep_leaves_no_process(forked, tmp_path):
    before = _children()
    res = sw.sweep(SPEC, tmp_path / "out", workers=2, quiet=True)
    assert res.complete
    pids = {json.loads(p.read_text())["pid"] for p in (tmp_path / "out" / "tasks").glob("*.json")}
    assert pids and os.getpid() not in pids      # the tasks ran in the workers
    assert not _wait_gone(_children() - before)


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the test: the sweep leaves an ignored SIGINT alone, and
    pytest started as a background job of a non-interactive shell inherits SIGINT ignored."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.timing
def test_sigint_mid_sweep_leaves_no_process_and_no_lock_in_workers(forked, python_sigint,
                                                                   tmp_path, monkeypatch):
    original = tasks.run_task

    def slow(payload):                       # forked workers inherit the patch
        time.sleep(0.3)                      # 10 tasks: ~1.5 s, far longer than the probe
        return original(payload)

    monkeypatch.setattr(tasks, "run_task", slow)
    out = tmp_path / "out"
    before = _children()
    seen = {}

    def interrupt():
        deadline = time.monotonic() + 30
        while len(list((out / "tasks").glob("*.json"))) < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        workers = _children() - before
        seen["workers"] = workers
        seen["lock_held"] = [p for p in workers
                             for f in psutil.Process(p).open_files() if f.path.endswith(".lock")]
        os.kill(os.getpid(), signal.SIGINT)

    t = threading.Thread(target=interrupt)
    t.start()
    start = time.monotonic()
    with pytest.raises(sw.SweepInterrupted):
        sw.sweep(SPEC, out, workers=2, quiet=True)
    t.join(30)
    assert time.monotonic() - start < 30
    assert len(seen["workers"]) == 2
    assert seen["lock_held"] == []            # forked before the folder's lock was taken
    assert not _wait_gone(seen["workers"] | (_children() - before))
    res = sw.sweep(SPEC, out, quiet=True)     # and the folder resumes
    assert res.complete


def test_sigint_from_a_worker_leaves_no_process_and_no_lock_in_workers(forked, python_sigint,
                                                                      tmp_path, monkeypatch):
    """The deterministic variant of the test above: the worker that starts the fourth task
    looks at its own open files, sends SIGINT to the driver (this process) and waits to be
    ended, so the sweep cannot finish first."""
    original = tasks.run_task
    out = tmp_path / "out"
    driver_pid = os.getpid()

    def start_index():                       # 0, 1, 2, ... in the order tasks start
        i = 0
        while True:
            try:
                os.close(os.open(tmp_path / f"start-{i}", os.O_CREAT | os.O_EXCL))
                return i
            except FileExistsError:
                i += 1

    def interrupting(payload):               # forked workers inherit the patch
        if os.getpid() == driver_pid or start_index() != 3:
            return original(payload)
        locks = [f.path for f in psutil.Process().open_files() if f.path.endswith(".lock")]
        (tmp_path / "locks.json").write_text(json.dumps(locks))
        os.kill(driver_pid, signal.SIGINT)
        time.sleep(300)                      # ended by the driver
        return original(payload)

    monkeypatch.setattr(tasks, "run_task", interrupting)
    before = _children()
    with pytest.raises(sw.SweepInterrupted):
        sw.sweep(SPEC, out, workers=2, quiet=True)
    assert (tmp_path / "locks.json").exists()
    assert json.loads((tmp_path / "locks.json").read_text()) == []   # forked before the lock
    assert not _wait_gone(_children() - before, within=30)
    res = sw.sweep(SPEC, out, quiet=True)     # and the folder resumes
    assert res.complete


def test_start_method_choice(monkeypatch):
    monkeypatch.delenv(executors.START_ENV, raising=False)
    if sys.platform.startswith("linux"):
        # fork unless Numba's thread pool runs here (an earlier in-process parallel sweep
        # capped Numba's threads, which launches the pool): a forked copy of it is unsafe
        expected = "spawn" if executors._numba_threads_launched() else "fork"
        assert executors.start_method() == expected
    monkeypatch.setenv(executors.START_ENV, "spawn")
    assert executors.start_method() == "spawn"
    monkeypatch.setenv(executors.START_ENV, "teleport")
    with pytest.raises(ValueError, match="GAITSEARCH_WORKER_START='teleport'"):
        executors.start_method()


def test_spawned_workers_still_work(monkeypatch, tmp_path):
    monkeypatch.setenv(executors.START_ENV, "spawn")
    before = _children()
    small = {**SPEC, "grid": {"control": ["travelling_wave"], "lam": [0.0, 1.0]}}
    res = sw.sweep(small, tmp_path / "spawned", workers=2, quiet=True)
    assert res.complete
    # every spawned worker is gone; multiprocessing's resource tracker, Python's own helper of
    # this interpreter, is stopped by Engine.close through a private API that can lose a race
    # with the pool's semaphore finalizers, so it is not counted here (it ends with the
    # interpreter: a CLI sweep leaves nothing behind)
    left = _wait_gone(_children() - before, within=10)
    assert not {p for p in left if "resource_tracker" not in _cmdline(p)}


def _cmdline(pid):
    try:
        return " ".join(psutil.Process(pid).cmdline())
    except psutil.Error:                   # gone meanwhile
        return "resource_tracker"


def test_largest_tasks_go_first():
    entries = [{"task": 0, "params": {"kind": "evaluate", "L": 1, "K": 1}},
               {"task": 1, "params": {"kind": "optimize", "L": 4, "K": 1}},
               {"task": 2, "params": {"kind": "search", "L": 1, "K": 1, "n_samples": 10}},
               {"task": 3, "params": {"kind": "evaluate", "L": 1, "K": 1, "method": "fd"}},
               {"task": 4, "params": {"kind": "evaluate", "L": "x"}}]
    order = [e["task"] for e in driver.by_size(entries)]
    # optimize 32^3, search 8 * 10, fd 80 (ties keep their order), spectral 8, unusable 1
    assert order == [1, 2, 3, 0, 4]

