"""A signal at a random moment of each command: one line, exit 128 + the signal, no traceback,
nothing half-written, no failure recorded that did not happen.

Each command runs in its own session and gets the signal on its whole process group, as a
Ctrl-C in a terminal delivers it (sweep workers and the scripts of run_all.py included), with
the dispositions of a terminal's foreground job: SIGINT, SIGTERM and SIGHUP at their default
whatever this test process inherited (a background job of a non-interactive shell starts with
SIGINT ignored, and a command keeps a signal ignored, as under ``nohup``).  The moments are
drawn from a seeded generator, between the start of the interpreter (imports included) and a
few seconds into the work; every command runs well past the latest moment, so the signal always
finds it working.  One trial per command here, bounded: at most EXIT_WITHIN_S to stop (a guard
against a hang; the stop times themselves are measured by benchmarks/bench_fault_soak.py)."""
from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from signal_trials import ROOT, commands, latest_s, trial, whole

RNG = np.random.default_rng(20261224)

NAMES = ["search", "optimize", "continuum", "full model", "sweep", "sweep workers",
         "reproduce", "explore"]


@pytest.mark.parametrize("name", NAMES)
def test_a_signal_at_a_random_moment(name, tmp_path):
    argv, outputs = commands(tmp_path)[name]
    signum = [signal.SIGINT, signal.SIGTERM][int(RNG.integers(2))]
    delay = float(RNG.uniform(0.5, latest_s(name)))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    done = trial(argv, signum, delay, env)
    rc, err = done["rc"], done["stderr"]
    note = (f"{name}: signal {signum} after {delay:.2f} s, rc {rc}, stopped in "
            f"{done['stop_s']:.2f} s")
    print(note)
    assert rc is not None, f"{note}: did not stop; left running:\n{done['left']}\n{err}"
    assert done["signalled"], f"{note}: finished before the signal (make the command longer)\n{err}"
    assert rc != 0, f"{note}: its work was done before the signal (make the command longer)\n{err}"
    assert rc == 128 + signum, f"{note}\n{err}"
    assert "Traceback" not in err, f"{note}\n{err}"
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1, f"{note}\n{err}"
    whole(outputs)
    for f in tmp_path.rglob("failures.jsonl"):    # a sweep records no failure that did not happen
        text = f.read_text()
        assert "KeyboardInterrupt" not in text and "SystemError" not in text, text
