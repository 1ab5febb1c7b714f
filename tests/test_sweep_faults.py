"""Fault injection on sweeps (bounded and fast): signals at random moments of a 2-worker sweep,
ignored signals (nohup), a scheduler that never answers, damaged or missing task files, gait
files and manifests, and writes refused by the environment.

Each fault is followed by a resume; the reference for the final table is an uninterrupted
serial run of the same spec (``reference``), so "resumable" means "ends in the same bytes".
The signal tests that send from outside at a moment chosen by the clock carry the marker
``timing`` (deterministic variants: test_sweep_signals.py and the final-write test here).
Signal tests give the child its own dispositions (``SLOW_CLI`` of test_sweep), so they pass
however the suite is launched (from a background job with SIGINT ignored, stdin closed).
"""
from __future__ import annotations

import errno
import importlib
import json
import os
import random
import signal
import socket
import subprocess
import threading
import time

import pandas as pd
import pytest

from gaitsearch import cli
from gaitsearch import sweep as sw
from gaitsearch.sweep.executors import import_distributed
from test_sweep import (N_TASKS, SPEC, _assert_all_exit, _children, _files, _spec_file,
                        _start_slow, _wait_for_files, reference)  # noqa: F401 - fixture

#: trials of the random-signal test (a few seconds each); benchmarks/soak_sweep.py runs more
SIGNAL_TRIALS = 4
#: a stopped sweep must exit within this many seconds of its signal (the issue's bound)
EXIT_WITHIN_S = 10


def _wait_for(predicate, proc, timeout=60):
    start = time.monotonic()
    while not predicate():
        if proc.poll() is not None or time.monotonic() - start > timeout:
            return False
        time.sleep(0.005)
    return True


def _resume_and_compare(out, tmp_path, text):
    res = sw.sweep(_spec_file(tmp_path), out, quiet=True)
    assert res.complete
    assert (out / "results.csv").read_text() == text
    return res


# --------------------------------------------------------------------------------------------
# signals
# --------------------------------------------------------------------------------------------
@pytest.mark.timing
@pytest.mark.parametrize("trial", range(SIGNAL_TRIALS))
def test_signal_at_a_random_moment_of_a_2_worker_sweep(reference, tmp_path, trial):
    """A signal at the start, mid-run, at the last task or during the final write: the sweep
    exits within 10 s with 128 + signal (or 0 if it had finished), leaves no worker behind,
    its bookkeeping matches its task files, and the resume gives the reference table."""
    _, text = reference
    rng = random.Random(1000 + trial)
    sig = rng.choice([signal.SIGINT, signal.SIGTERM])
    moment = ("start", "mid-run", "last task", "final write")[trial % 4]
    out = tmp_path / "out"
    proc = _start_slow(tmp_path, out, 0.02, "--workers", "2")
    if moment == "start":
        reached = _wait_for(lambda: (out / "manifest.json").exists(), proc)
    else:
        k = {"mid-run": rng.randrange(1, N_TASKS - 1), "last task": N_TASKS - 1,
             "final write": N_TASKS}[moment]
        reached = _wait_for(lambda: len(_files(out)) >= k, proc)
    time.sleep(rng.random() * 0.02)
    children = _children(proc.pid)
    sent = time.monotonic()
    proc.send_signal(sig)
    try:
        rc = proc.wait(timeout=EXIT_WITHIN_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError(f"hung after {sig.name} at {moment} (reached: {reached})")
    assert time.monotonic() - sent < EXIT_WITHIN_S
    assert rc in (0, 128 + sig), (rc, proc.stderr.read())
    _assert_all_exit(children, within=5)
    manifest = json.loads((out / "manifest.json").read_text())
    k = len(_files(out))
    if rc:
        assert manifest["runs"][-1]["interrupted"] == sig.name
        assert manifest["status"]["done"] == k and manifest["runs"][-1]["completed"] == k
        partial = pd.read_csv(out / "results.csv")
        assert (partial.status == "done").sum() == k
    res = _resume_and_compare(out, tmp_path, text)
    assert res.completed == N_TASKS - k


def test_a_signal_during_the_final_manifest_write_is_recorded_in_it(reference, tmp_path,
                                                                     monkeypatch):
    """The race at the test above's "final write" moment: a SIGTERM arriving while the last
    manifest is written (after its run record is composed) must not leave a manifest that says
    the run was not interrupted.  Here the signal is delivered to
    this process from inside that write (the sweep's handler records it, never raising during
    bookkeeping): the sweep raises, and the manifest on disk names the signal."""
    _, text = reference
    out = tmp_path / "out"
    real = sw.store.atomic_write_text
    state = {"results": False, "sent": False}

    def write(path, data):
        real(path, data)
        if path.name == "results.csv":
            state["results"] = True
        elif path.name == "manifest.json" and state["results"] and not state["sent"]:
            state["sent"] = True
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(sw.store, "atomic_write_text", write)
    with pytest.raises(sw.SweepInterrupted) as caught:
        sw.sweep(_spec_file(tmp_path), out, quiet=True)
    assert state["sent"] and caught.value.signum == signal.SIGTERM
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["runs"][-1]["interrupted"] == "SIGTERM"
    assert manifest["status"]["done"] == N_TASKS          # every task had finished
    monkeypatch.setattr(sw.store, "atomic_write_text", real)
    res = _resume_and_compare(out, tmp_path, text)
    assert res.completed == 0


@pytest.mark.timing
def test_sigterm_to_the_whole_process_group_records_no_failures(reference, tmp_path):
    """A service manager or ``kill -- -PGID`` ends the driver and its workers at once: the
    workers' deaths are not task failures, and the resume gives the reference table."""
    _, text = reference
    out = tmp_path / "out"
    proc = _start_slow(tmp_path, out, 0.05, "--workers", "2", new_group=True)
    _wait_for_files(proc, out, 4)
    os.killpg(proc.pid, signal.SIGTERM)
    assert proc.wait(timeout=EXIT_WITHIN_S) == 128 + signal.SIGTERM
    assert not (out / "failures.jsonl").exists() and not list(out.glob("tasks/*.failed.json"))
    _resume_and_compare(out, tmp_path, text)


@pytest.mark.timing
def test_ignored_sighup_and_sigint_stay_ignored(reference, tmp_path):
    """Under nohup (SIGHUP ignored) or in a background job (SIGINT ignored) those signals do
    not stop the sweep; SIGTERM still does."""
    _, text = reference
    out = tmp_path / "out"
    proc = _start_slow(tmp_path, out, 0.02, ignored=("SIGHUP", "SIGINT"))
    _wait_for_files(proc, out, 3)
    proc.send_signal(signal.SIGHUP)
    proc.send_signal(signal.SIGINT)
    _wait_for_files(proc, out, 6)            # still running
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=EXIT_WITHIN_S) == 128 + signal.SIGTERM
    _resume_and_compare(out, tmp_path, text)


# --------------------------------------------------------------------------------------------
# schedulers that do not answer
# --------------------------------------------------------------------------------------------
class _FakeServer:
    """A TCP server on 127.0.0.1 that accepts connections and then never answers (or answers
    ``reply``, which is not Dask's protocol)."""

    def __init__(self, reply=None):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.reply, self.conns = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            if self.reply:
                conn.sendall(self.reply)

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("reply, words", [
    (None, "did not answer a handshake within 1 s"),
    (b"HTTP/1.0 200 OK\r\nContent-Length: 2\r\n\r\nhi" * 3, "is not a Dask scheduler"),
], ids=["silent", "not-dask"])
def test_scheduler_that_does_not_answer_is_a_clear_error(tmp_path, capsys, reply, words):
    server = _FakeServer(reply)
    # the imports first: on a loaded machine they take seconds, and the bound below is on the
    # wait the code controls (the handshake's timeout), not on them
    import_distributed()
    importlib.import_module("gaitsearch.sweep.tasks")
    try:
        start = time.monotonic()
        with pytest.raises(sw.SchedulerError, match=words):
            sw.sweep(SPEC, tmp_path / "out", scheduler=server.address, scheduler_timeout=1,
                     quiet=True)
        assert time.monotonic() - start < 10
        assert cli.main(["sweep", str(_spec_file(tmp_path)), "--out", str(tmp_path / "cli"),
                         "--scheduler", server.address, "--scheduler-timeout", "1"]) == 2
        assert words in capsys.readouterr().err
    finally:
        server.close()
    assert not (tmp_path / "out").exists() and not (tmp_path / "cli").exists()


# --------------------------------------------------------------------------------------------
# damaged files
# --------------------------------------------------------------------------------------------
def _edited(path):
    rec = json.loads(path.read_text())
    rec["result"]["P2"] *= 1.5        # a hand-edited value: valid JSON, wrong checksum
    path.write_text(json.dumps(rec))


DAMAGE = {
    "edited": _edited,
    "list": lambda p: p.write_text("[]"),
    "null": lambda p: p.write_text("null"),
    "no-result": lambda p: p.write_text(json.dumps({"task": 4, "status": "done"})),
    "garbage": lambda p: p.write_bytes(b"\xff\xfe\x00garbage"),
    "truncated": lambda p: p.write_text(p.read_text()[:40]),
}


def test_damaged_task_files_are_reported_by_name_and_rerun(reference, tmp_path, capsys):
    _, text = reference
    out = tmp_path / "out"
    sw.sweep(SPEC, out, quiet=True)
    damaged = {}
    for i, (name, damage) in enumerate(DAMAGE.items()):
        path = out / "tasks" / f"{2 * i + 1:06d}.json"
        damage(path)
        damaged[2 * i + 1] = path
    assert cli.main(["sweep", "--check", str(out)]) == 1
    said = capsys.readouterr().out
    assert all(str(p) in said for p in damaged.values())
    assert f"would rerun {len(DAMAGE)} task(s): {sorted(damaged)}" in said
    res = sw.sweep(SPEC, out)
    err = capsys.readouterr().err
    assert all(err.count(str(p)) == 1 for p in damaged.values())      # reported once each
    assert "checksum mismatch" in err and "not a task record" in err
    assert res.completed == len(DAMAGE) and res.complete
    assert (out / "results.csv").read_text() == text
    assert cli.main(["sweep", "--check", str(out)]) == 0
    assert "nothing to rerun" in capsys.readouterr().out


def test_missing_or_edited_gait_files_are_rebuilt(tmp_path, capsys):
    spec = {"sweep": {"seed": 3}, "grid": [{"kind": "optimize", "lam": [0.0, 10.0]}]}
    out = tmp_path / "out"
    sw.sweep(spec, out, quiet=True)
    text = (out / "results.csv").read_text()
    gait0, gait1 = out / "gaits" / "000000_0.json", out / "gaits" / "000001_0.json"
    before = gait1.read_text()
    gait0.unlink()
    gait1.write_text(before.replace("0.", "0.1", 1))
    res = sw.sweep(spec, out)
    err = capsys.readouterr().err
    assert str(gait0) in err and "missing" in err and str(gait1) in err and "edited" in err
    assert res.completed == 2 and gait0.exists() and gait1.read_text() == before
    assert (out / "results.csv").read_text() == text


def test_lost_manifest_is_rebuilt_from_the_spec_and_the_task_files(reference, tmp_path, capsys):
    _, text = reference
    out = tmp_path / "out"
    spec_file = _spec_file(tmp_path)
    sw.sweep(spec_file, out, quiet=True)
    for i in range(N_TASKS // 2, N_TASKS):
        (out / "tasks" / f"{i:06d}.json").unlink()
    (out / "manifest.json").unlink()
    assert cli.main(["sweep", "--check", str(out)]) == 2      # cannot know the plan: says how
    err = capsys.readouterr().err
    assert f"gaitsearch sweep {str(spec_file.resolve())!r} --out {str(out)!r}" in err
    assert cli.main(["sweep", "--check", str(out), str(spec_file)]) == 1
    capsys.readouterr()
    res = sw.sweep(spec_file, out)
    assert "manifest.json' was missing: rebuilt" in capsys.readouterr().err
    assert res.completed == N_TASKS - N_TASKS // 2
    assert (out / "results.csv").read_text() == text
    runs = json.loads((out / "manifest.json").read_text())["runs"]
    assert [r["completed"] for r in runs] == [N_TASKS // 2, N_TASKS - N_TASKS // 2]
    # task files of another spec are refused, not mixed in
    (out / "manifest.json").unlink()
    other = json.loads(json.dumps(SPEC))
    other["grid"]["lam"][0] = 0.5
    with pytest.raises(sw.SpecMismatchError, match="holds a task of a different spec"):
        sw.sweep(other, out, quiet=True)


# --------------------------------------------------------------------------------------------
# the environment refuses
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS, errno.EACCES],
                         ids=["disk-full", "read-only", "permission"])
def test_refused_writes_are_one_line_errors_with_their_own_exit_code(reference, tmp_path,
                                                                     monkeypatch, capsys, code):
    _, text = reference
    out = tmp_path / "out"
    real_replace = os.replace
    calls = {"n": 0}

    def failing_replace(src, dst):
        calls["n"] += 1
        if calls["n"] > 8:        # the manifest and a few task files get through
            raise OSError(code, os.strerror(code))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    rc = cli.main(["sweep", str(_spec_file(tmp_path)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == cli.EXIT_ENVIRONMENT and rc not in (0, cli.EXIT_FAILED, cli.EXIT_USAGE)
    assert err.count("\n") == 1 and os.strerror(code) in err and str(out) in err, err
    assert "Traceback" not in err
    monkeypatch.setattr(os, "replace", real_replace)
    _resume_and_compare(out, tmp_path, text)
    assert not list(out.rglob(".tmp-*"))


def test_output_folder_that_cannot_be_made_is_an_environment_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    rc = cli.main(["sweep", str(_spec_file(tmp_path)), "--out", str(blocker / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == cli.EXIT_ENVIRONMENT and str(blocker / "out") in err and err.count("\n") == 1
