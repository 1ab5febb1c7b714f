"""A signal at a random moment of each command: one line, exit 128 + the signal (or the
command's own status when it had already finished), no traceback, nothing half-written.

Each command runs in its own session and gets the signal on its whole process group, as a
Ctrl-C in a terminal delivers it (sweep workers and the scripts of run_all.py included).  The
moments are drawn from a seeded generator, between the start of the interpreter (imports
included) and a few seconds into the work; one trial per command here (bounded: at most
EXIT_WITHIN_S to stop, generous because a shared machine's load stretches the last compiled
call before the stop), many in benchmarks/bench_fault_soak.py, which records the stop times."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXIT_WITHIN_S = 60     # wall seconds: a bound, not the target (2 s unloaded; bench_fault_soak)
RNG = np.random.default_rng(20261224)

SPEC = """[sweep]
name = "soak"
[[grid]]
kind = "search"
lam = [1.0, 10.0, 100.0]
n_samples = 200000
"""


def commands(tmp):
    """name: (argv, outputs to check)."""
    gs = [sys.executable, "-m", "gaitsearch"]
    spec = tmp / "spec.toml"
    spec.write_text(SPEC)
    return {
        "search": (gs + ["search", "--lam", "10", "--L", "8", "--K", "2", "--n-samples",
                         "100000000", "--out", str(tmp / "s")], [tmp / "s"]),
        "optimize": (gs + ["optimize", "--lam", "10", "--L", "300", "--out",
                           str(tmp / "g.json")], [tmp / "g.json"]),
        "continuum": (gs + ["continuum", "--lam", "1e4", "--K", "3", "--tol", "1e-10",
                            "--out", str(tmp / "c.json")], [tmp / "c.json"]),
        "full model": (gs + ["animate", "travelling_wave", "--lam", "100", "--eps", "0.3",
                             "--periods", "2", "--out", str(tmp / "m.gif")], []),
        "sweep": (gs + ["sweep", str(spec), "--out", str(tmp / "w"), "--quiet"], [tmp / "w"]),
        "sweep workers": (gs + ["sweep", str(spec), "--out", str(tmp / "w2"), "--workers",
                                "2", "--quiet"], [tmp / "w2"]),
        "reproduce": ([sys.executable, str(ROOT / "experiments" / "run_all.py"), "--only",
                       "study_continuum", "--out", str(tmp / "r")], []),
    }


def trial(argv, signum, delay, env):
    """Start ``argv``, send ``signum`` to its group after ``delay`` s; ``(rc, stderr,
    signalled, seconds to stop)``."""
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env=env, cwd=ROOT, start_new_session=True, text=True)
    try:
        try:
            proc.wait(timeout=delay)
            signalled = False
        except subprocess.TimeoutExpired:
            signalled = True
            os.killpg(proc.pid, signum)
        sent = time.monotonic()
        rc = proc.wait(timeout=EXIT_WITHIN_S)
        return rc, proc.stderr.read(), signalled, time.monotonic() - sent
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stderr.close()


def whole(paths):
    """Every JSON file among ``paths`` (and in the folders among them) parses."""
    for path in paths:
        files = [path] if path.is_file() else sorted(path.rglob("*.json")) if path.is_dir() else []
        for f in files:
            if f.name.startswith(".tmp-"):
                continue
            json.loads(f.read_text())


@pytest.mark.parametrize("name", ["search", "optimize", "continuum", "full model", "sweep",
                                  "sweep workers", "reproduce"])
def test_a_signal_at_a_random_moment(name, tmp_path):
    argv, outputs = commands(tmp_path)[name]
    signum = [signal.SIGINT, signal.SIGTERM][int(RNG.integers(2))]
    delay = float(RNG.uniform(0.5, 6.0))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    rc, err, signalled, seconds = trial(argv, signum, delay, env)
    note = f"{name}: signal {signum} after {delay:.2f} s, rc {rc}, stopped in {seconds:.2f} s"
    print(note)
    assert "Traceback" not in err, f"{note}\n{err}"
    if signalled and rc == 128 + signum:
        lines = [line for line in err.splitlines() if "interrupted" in line]
        assert len(lines) == 1, f"{note}\n{err}"
    else:                                  # it had finished, or finished while stopping
        assert rc in (0, 5), f"{note}\n{err}"
    whole(outputs)
    failures = [p for p in tmp_path.rglob("failures.jsonl")]
    for f in failures:                     # a sweep records no failure that did not happen
        assert "KeyboardInterrupt" not in f.read_text() and "SystemError" not in f.read_text()
