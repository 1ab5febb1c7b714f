"""The commands of the signal trials (tests/test_signals_commands.py, one per command, and
benchmarks/bench_fault_soak.py, many): each started as a terminal's foreground job in its own
session, the signal sent to its whole process group at a chosen moment.

A terminal's foreground job has SIGINT, SIGTERM and SIGHUP at their default, whatever the
process that starts it inherited (a background job of a non-interactive shell starts with
SIGINT ignored, and a command keeps a signal ignored, as under ``nohup``): :data:`FOREGROUND`
sets them before the command's interpreter starts.  Every command runs well past its latest
moment (:func:`latest_s`; on a quiet machine too), so a signal sent by then always finds it
working."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXIT_WITHIN_S = 60     # wall seconds: a guard against a hang, not the target
LATEST_S = 5.0         # the latest moment of a signal, seconds after the start
SHORT_S = {"explore": 2.0}   # commands whose whole run is shorter: about 3 s on a quiet machine

# Starts the command given after it with the dispositions of a terminal's foreground job.
FOREGROUND = """
import os, signal, sys
for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
    signal.signal(sig, signal.SIG_DFL)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
os.execv(sys.argv[1], sys.argv[1:])
"""

SPEC = """[sweep]
name = "soak"
[[grid]]
kind = "search"
lam = [1.0, 10.0, 100.0]
n_samples = 2000000
"""


def commands(tmp):
    """name: (argv, outputs to check)."""
    gs = [sys.executable, "-m", "gaitsearch"]
    spec = tmp / "spec.toml"
    spec.write_text(SPEC)
    return {
        "search": (gs + ["search", "--lam", "10", "--L", "8", "--K", "2", "--n-samples",
                         "100000000", "--out", str(tmp / "s")], [tmp / "s"]),
        "optimize": (gs + ["optimize", "--lam", "10", "--L", "1000", "--out",
                           str(tmp / "g.json")], [tmp / "g.json"]),
        "continuum": (gs + ["continuum", "--lam", "1e4", "--K", "6", "--tol", "1e-10",
                            "--out", str(tmp / "c.json")], [tmp / "c.json"]),
        "full model": (gs + ["animate", "travelling_wave", "--lam", "100", "--eps", "0.3",
                             "--periods", "30", "--out", str(tmp / "m.gif")], [tmp / "m.gif"]),
        "sweep": (gs + ["sweep", str(spec), "--out", str(tmp / "w"), "--quiet"], [tmp / "w"]),
        "sweep workers": (gs + ["sweep", str(spec), "--out", str(tmp / "w2"), "--workers",
                                "2", "--quiet"], [tmp / "w2"]),
        "reproduce": ([sys.executable, str(ROOT / "experiments" / "run_all.py"), "--only",
                       "study_continuum", "--out", str(tmp / "r")], []),
        "explore": (gs + ["explore", "--out", str(tmp / "e.html")], [tmp / "e.html"]),
    }


def latest_s(name):
    """The latest moment of a signal to command ``name``, seconds after its start."""
    return SHORT_S.get(name, LATEST_S)


def trial(argv, signum, delay, env, within=EXIT_WITHIN_S):
    """Start ``argv`` (as :data:`FOREGROUND` does), send ``signum`` to its process group after
    ``delay`` s, wait at most ``within`` s for it to end.  Returns a dict: ``rc`` (None if it
    did not end: then ``left`` lists its processes, and they are killed), ``stderr``,
    ``signalled`` (False if it had ended before), ``stop_s`` (seconds from the signal to the
    end).  Its stderr goes to a file, never a pipe that a long run could fill."""
    with tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen([sys.executable, "-c", FOREGROUND, *argv],
                                stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=ROOT,
                                start_new_session=True, text=True)
        rc, left, stop = None, "", float("nan")
        try:
            try:
                proc.wait(timeout=delay)
                signalled = False
            except subprocess.TimeoutExpired:
                signalled = True
                os.killpg(proc.pid, signum)
            sent = time.monotonic()
            try:
                rc = proc.wait(timeout=within)
                stop = time.monotonic() - sent
            except subprocess.TimeoutExpired:
                left = subprocess.run(["ps", "-o", "pid,stat,etime,wchan:20,args", "-g",
                                       str(proc.pid)], capture_output=True, text=True).stdout
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        err.seek(0)
        return {"rc": rc, "stderr": err.read(), "signalled": signalled, "stop_s": stop,
                "left": left}


def whole(paths):
    """No output is half-written: every JSON file among ``paths`` (and in the folders among
    them) parses, and a page or movie is either absent or whole."""
    for path in paths:
        files = [path] if path.is_file() else sorted(path.rglob("*.json")) if path.is_dir() else []
        for f in files:
            if f.name.startswith(".tmp-"):
                continue
            if f.suffix == ".json":
                json.loads(f.read_text())
            elif f.suffix == ".html":
                assert f.read_text().rstrip().endswith("</html>"), f
            elif f.suffix == ".gif":
                assert f.read_bytes().endswith(b";"), f       # a GIF's trailer


