"""Interrupted sweeps at a deterministic moment: the signal is sent from inside the task that
starts after a given number of others, which then waits for the end, so the outcome does not
depend on timing (the deterministic
variants of the signal tests marked ``timing`` in test_sweep.py and test_sweep_faults.py,
which signal a running sweep from outside and bound how fast it stops).

Cases: kill -9 of the driver (serial, and from a worker of a 2-worker sweep), SIGTERM (serial),
SIGINT (2 workers), SIGTERM to the whole process group (2 workers), and SIGHUP and SIGINT
ignored (nohup, a background job) before the SIGTERM that stops the sweep.  Each is followed by
a resume, which must give the bytes of an uninterrupted run.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pandas as pd
import pytest

from gaitsearch import sweep as sw
from test_sweep import N_TASKS, _files, _spec_file, reference  # noqa: F401 - fixture

#: the task that sends the signal: the one started after AT others
AT = 5

# The CLI with a task that, started after AT others (each start takes the next free name of
# START-i), sends GAITSEARCH_TEST_SIGNALS to the driver (or its process group) and then waits,
# so that the sweep cannot finish first; dispositions as in test_sweep.SLOW_CLI.
SIGNAL_CLI = """
import importlib, os, signal, sys, time
from pathlib import Path
IGNORED = os.environ.get("GAITSEARCH_TEST_IGNORE", "").split(",")
for name in ("SIGINT", "SIGTERM", "SIGHUP"):
    sig = getattr(signal, name)
    signal.signal(sig, signal.SIG_IGN if name in IGNORED else
                  signal.default_int_handler if name == "SIGINT" else signal.SIG_DFL)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
os.environ.setdefault("GAITSEARCH_TEST_DRIVER", str(os.getpid()))
tasks = importlib.import_module("gaitsearch.sweep.tasks")
_run = tasks.run_task
def _start_index():
    i = 0
    while True:
        try:
            os.close(os.open(os.environ["GAITSEARCH_TEST_STARTS"] + f"-{i}",
                             os.O_CREAT | os.O_EXCL))
            return i
        except FileExistsError:
            i += 1
def _signalling(payload):
    if _start_index() != int(os.environ["GAITSEARCH_TEST_AT"]):
        return _run(payload)
    driver = int(os.environ["GAITSEARCH_TEST_DRIVER"])
    for name in os.environ["GAITSEARCH_TEST_SIGNALS"].split(","):
        if os.environ.get("GAITSEARCH_TEST_GROUP"):
            os.killpg(os.getpgid(driver), getattr(signal, name))
        else:
            os.kill(driver, getattr(signal, name))
    time.sleep(300)                  # ended with the sweep (or interrupted in a serial one)
    return _run(payload)
tasks.run_task = _signalling
if __name__ == "__main__":
    from gaitsearch.cli import main
    sys.exit(main(sys.argv[1:]))
"""

CASES = {
    "SIGKILL-serial": dict(signals=("SIGKILL",), workers=None),
    "SIGKILL-2-workers": dict(signals=("SIGKILL",), workers=2),
    "SIGTERM-serial": dict(signals=("SIGTERM",), workers=None),
    "SIGINT-2-workers": dict(signals=("SIGINT",), workers=2),
    "SIGTERM-group-2-workers": dict(signals=("SIGTERM",), workers=2, group=True),
    "ignored-SIGHUP-SIGINT-then-SIGTERM": dict(signals=("SIGHUP", "SIGINT", "SIGTERM"),
                                               workers=None, ignored=("SIGHUP", "SIGINT")),
}


def _run_signalled(tmp_path, out, signals, workers, group=False, ignored=()):
    script = tmp_path / "signal_cli.py"
    script.write_text(SIGNAL_CLI)
    env = {**os.environ, "GAITSEARCH_TEST_OUT": str(out), "GAITSEARCH_TEST_AT": str(AT),
           "GAITSEARCH_TEST_STARTS": str(tmp_path / "start"),
           "GAITSEARCH_TEST_SIGNALS": ",".join(signals),
           "GAITSEARCH_TEST_IGNORE": ",".join(ignored),
           "GAITSEARCH_TEST_GROUP": "1" if group else ""}
    env.pop("GAITSEARCH_TEST_DRIVER", None)
    extra = ["--workers", str(workers)] if workers else []
    return subprocess.run([sys.executable, str(script), "sweep", str(_spec_file(tmp_path)),
                           "--out", str(out), "--quiet", *extra], env=env,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          start_new_session=group, timeout=600)


@pytest.mark.parametrize("case", list(CASES))
def test_resume_after_a_signal_from_inside_a_task(reference, tmp_path, case):
    _, text = reference
    spec = CASES[case]
    out = tmp_path / "out"
    proc = _run_signalled(tmp_path, out, **spec)
    last = getattr(signal, spec["signals"][-1])
    assert (tmp_path / f"start-{AT}").exists()
    k = len(_files(out))
    if spec["workers"] is None:
        assert k == AT                             # the tasks before the signalling one
    else:
        # The other worker keeps taking tasks until the driver acts on the signal, so any
        # number of tasks may finish before the stop, but never the signalling one, which
        # waits for the end of the sweep.
        assert 0 <= k < N_TASKS, k
    assert not (out / "failures.jsonl").exists() and not list(out.glob("tasks/*.failed.json"))
    manifest = json.loads((out / "manifest.json").read_text())
    if last == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
        assert not (out / "results.csv").exists()   # killed before any table was written
    else:
        assert proc.returncode == 128 + last, proc.stderr
        assert manifest["runs"][-1]["interrupted"] == last.name
        assert manifest["status"]["done"] == k and manifest["status"]["pending"] == N_TASKS - k
        partial = pd.read_csv(out / "results.csv")
        assert (partial.status == "done").sum() == k
    res = sw.sweep(_spec_file(tmp_path), out, quiet=True)
    assert res.complete and res.completed == N_TASKS - k
    assert (out / "results.csv").read_text() == text      # identical to uninterrupted
    runs = json.loads((out / "manifest.json").read_text())["runs"]
    assert [r["completed"] for r in runs] == [k, N_TASKS - k]   # recounted from the task files
    if last == signal.SIGKILL:
        assert runs[0]["interrupted"] == "killed"
    assert runs[1]["interrupted"] is None
    written_by = [json.loads(p.read_text())["run"] for p in _files(out)]
    assert written_by.count(0) == k and written_by.count(1) == N_TASKS - k   # none twice
    assert not list(out.rglob(".tmp-*"))
