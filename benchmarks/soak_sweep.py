"""Randomised soak of the sweep's fault handling (minutes): faults at random moments, each
followed by resumes until the sweep completes, then its table compared with an uninterrupted run.

Faults drawn per trial: SIGINT or SIGTERM at a random moment (serial or 2 workers; SIGTERM to
the driver alone or to its whole process group), kill -9 of
the driver or of a worker, SIGHUP under nohup (must be ignored), a damaged task file (edited,
truncated, garbage, wrong JSON shape), a deleted or edited gait file, a deleted manifest, and a
disk that fills up mid-run (``os.replace`` refusing with ENOSPC).  Counted per trial:

- *hang*: a stopped sweep that did not exit within 10 s of its signal;
- *bad exit*: an exit status other than 0, 128 + signal, 1 (tasks failed) or 4 (environment);
- *table differs*: the final ``results.csv`` is not byte-identical to the uninterrupted one;
- *data lost*: a task whose intact result existed before the fault and was not deliberately
  damaged, yet was computed again (its task file's run number changed);
- *check*: ``gaitsearch sweep --check`` does not say "nothing to rerun" at the end;
- *spurious failures*: workers ended by a SIGTERM to the process group recorded as failed tasks.

Usage::

    python benchmarks/soak_sweep.py [--trials 30] [--seed 0]

Prints one line per trial and a summary; exit status 1 if any count above is not zero.  A
developer's check, not a benchmark: it writes no table, and no page quotes its counts.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SPEC = """
[sweep]
name = "soak"
seed = 11

[params]
kind = "evaluate"

[[grid]]
control = ["travelling_wave", "standing_wave", "random"]
lam = [0.0, 0.01, 0.1, 1.0, 3.0, 10.0, 100.0, 1e4]

[[grid]]
kind = "optimize"
lam = [0.0, 1.0]
"""
N_TASKS = 3 * 8 + 2

# The CLI with each task slowed down, and os.replace failing with ENOSPC after a number of
# calls when GAITSEARCH_SOAK_ENOSPC_AFTER is set (a disk that fills up).
WRAPPER = """
import errno, importlib, os, sys, time
tasks = importlib.import_module("gaitsearch.sweep.tasks")
_run = tasks.run_task
def _slow(payload):
    time.sleep(float(os.environ.get("GAITSEARCH_SOAK_DELAY", "0.03")))
    return _run(payload)
tasks.run_task = _slow
if __name__ == "__main__":
    after = os.environ.get("GAITSEARCH_SOAK_ENOSPC_AFTER")
    if after:
        _replace, calls = os.replace, [0]
        def _full(src, dst):
            calls[0] += 1
            if calls[0] > int(after):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return _replace(src, dst)
        os.replace = _full
    from gaitsearch.cli import main
    sys.exit(main(sys.argv[1:]))
"""
FAULTS = ("SIGINT", "SIGTERM", "SIGTERM to group", "kill -9 driver", "kill -9 worker",
          "SIGHUP under nohup",
          "damaged task file", "gait file", "manifest deleted", "disk full")
HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
EXIT_WITHIN_S = 10


def preexec(ignored=()):
    """Default (or ignored) dispositions in the child, whatever this process inherited."""
    def fn():
        for sig in HANDLED:
            signal.signal(sig, signal.SIG_IGN if sig in ignored else signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, HANDLED)
    return fn


class Soak:
    def __init__(self, root, seed):
        self.root = root
        self.rng = random.Random(seed)
        self.spec = root / "spec.toml"
        self.spec.write_text(SPEC)
        self.wrapper = root / "soak_cli.py"
        self.wrapper.write_text(WRAPPER)
        ref = root / "reference"
        self.cli(["sweep", str(self.spec), "--out", str(ref), "--quiet"], delay=0).wait()
        self.reference = (ref / "results.csv").read_text()

    def cli(self, args, delay=0.03, ignored=(), env=None, new_group=False):
        env = {**os.environ, "GAITSEARCH_SOAK_DELAY": str(delay), **(env or {})}
        return subprocess.Popen([sys.executable, str(self.wrapper), *args], env=env,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True, preexec_fn=preexec(ignored),
                                start_new_session=new_group)

    @staticmethod
    def task_runs(out):
        """{task: run number} of the intact task files (checksum verified)."""
        from gaitsearch.sweep import store

        manifest = store.read_manifest(store.Folder(out, 1))
        if manifest is None:
            return {}
        state = store.scan(store.Folder(out, N_TASKS), manifest["tasks"])
        return {i: rec["run"] for i, rec in state["done"].items()}

    def wait_files(self, proc, out, k, timeout=120):
        """Wait until the sweep has started (its manifest exists: its handlers are in place)
        and ``k`` task files exist, or the process ended."""
        start = time.monotonic()
        while (not (out / "manifest.json").exists()
               or len(list((out / "tasks").glob("[0-9]*[0-9].json"))) < k):
            if proc.poll() is not None or time.monotonic() - start > timeout:
                return
            time.sleep(0.005)

    def trial(self, fault):
        """Run one trial; returns a dict of what went wrong (all zero when it held)."""
        rng = self.rng
        out = self.root / f"t{rng.getrandbits(32):08x}"
        workers = ["--workers", "2"] if rng.random() < 0.7 else []
        base = ["sweep", str(self.spec), "--out", str(out), "--quiet"]
        bad = collections.Counter()
        damaged = set()
        k = rng.randrange(0, N_TASKS + 1)
        if fault in ("SIGINT", "SIGTERM", "SIGTERM to group", "kill -9 driver", "kill -9 worker"):
            proc = self.cli(base + workers, new_group=fault == "SIGTERM to group")
            self.wait_files(proc, out, k)
            time.sleep(rng.random() * 0.03)
            before = self.task_runs(out) if out.exists() else {}
            if fault == "kill -9 worker":
                kids = _children(proc.pid)
                if kids:
                    os.kill(rng.choice(kids), signal.SIGKILL)
                rc = proc.wait(timeout=120)
                if rc not in (0, 1):
                    bad[f"bad exit {rc}"] += 1
            else:
                sig = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM,
                       "SIGTERM to group": signal.SIGTERM, "kill -9 driver": signal.SIGKILL}[fault]
                if fault == "SIGTERM to group":
                    os.killpg(proc.pid, sig)         # the driver and its workers at once
                else:
                    proc.send_signal(sig)
                try:
                    rc = proc.wait(timeout=EXIT_WITHIN_S)
                    if rc not in (0, 128 + sig, -signal.SIGKILL):
                        bad[f"bad exit {rc}"] += 1
                except subprocess.TimeoutExpired:
                    bad["hang"] += 1
                    proc.kill()
                    proc.wait()
                if fault == "SIGTERM to group":   # the workers' deaths are no task failures
                    bad["spurious failures"] += (out / "failures.jsonl").exists()
                time.sleep(1.5)   # orphaned workers notice their driver's death
        elif fault == "SIGHUP under nohup":
            proc = self.cli(base + workers, ignored=(signal.SIGHUP,))
            self.wait_files(proc, out, min(k, N_TASKS - 1))
            before = self.task_runs(out)
            proc.send_signal(signal.SIGHUP)
            rc = proc.wait(timeout=120)
            if rc != 0:                      # ignored: the sweep finished
                bad[f"bad exit {rc}"] += 1
        elif fault == "disk full":
            proc = self.cli(base + workers, env={"GAITSEARCH_SOAK_ENOSPC_AFTER": str(k + 1)})
            rc = proc.wait(timeout=120)
            before = self.task_runs(out) if out.exists() else {}
            if rc not in (0, 4):
                bad[f"bad exit {rc}"] += 1
        else:
            self.cli(base, delay=0).wait(timeout=120)
            before = self.task_runs(out)
            damaged = self.damage(out, fault)
        resumes = 0
        while resumes < 3:
            resumes += 1
            if self.cli(base, delay=0).wait(timeout=120) == 0:
                break
        after = self.task_runs(out)
        bad["table differs"] += (out / "results.csv").read_text() != self.reference
        bad["data lost"] += sum(1 for i, run in before.items()
                                if i not in damaged and after.get(i) != run)
        check = subprocess.run([sys.executable, "-m", "gaitsearch", "sweep", "--check", str(out)],
                               capture_output=True, text=True, stdin=subprocess.DEVNULL)
        bad["check"] += check.returncode != 0 or "nothing to rerun" not in check.stdout
        shutil.rmtree(out, ignore_errors=True)
        return bad, resumes

    def damage(self, out, fault):
        """Damage the folder as ``fault`` says; the tasks deliberately damaged."""
        rng = self.rng
        if fault == "manifest deleted":
            (out / "manifest.json").unlink()
            return set()
        if fault == "gait file":
            path = rng.choice(sorted((out / "gaits").glob("*.json")))
            if rng.random() < 0.5:
                path.unlink()
            else:
                path.write_text(path.read_text().replace("0.", "0.9", 1))
            return {int(path.name.split("_")[0])}
        i = rng.randrange(N_TASKS)
        path = out / "tasks" / f"{i:06d}.json"
        how = rng.choice(["edit", "truncate", "garbage", "list", "null"])
        if how == "edit":
            rec = json.loads(path.read_text())
            key = next(iter(rec["result"]))
            rec["result"][key] = 123.0
            path.write_text(json.dumps(rec))
        else:
            path.write_bytes({"truncate": path.read_bytes()[:50], "garbage": b"\x00\xffjunk",
                              "list": b"[]", "null": b"null"}[how])
        return {i}


def _children(pid):
    import psutil

    return [p.pid for p in psutil.Process(pid).children(recursive=True)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    totals, by_fault = collections.Counter(), collections.Counter()
    with tempfile.TemporaryDirectory(prefix="soak-sweep-") as tmp:
        soak = Soak(Path(tmp), args.seed)
        for t in range(args.trials):
            fault = FAULTS[t % len(FAULTS)] if t < len(FAULTS) else soak.rng.choice(FAULTS)
            bad, resumes = soak.trial(fault)
            by_fault[fault] += 1
            totals.update({("bad exit" if k.startswith("bad exit") else k): v
                           for k, v in bad.items()})
            problems = ", ".join(f"{k} {v}" for k, v in bad.items() if v) or "ok"
            print(f"trial {t:3d}  {fault:20s} resumes {resumes}  {problems}", flush=True)
    counts = ["hang", "bad exit", "table differs", "data lost", "check", "spurious failures"]
    print(f"\n{args.trials} trials in {time.perf_counter() - start:.0f} s; faults: "
          + ", ".join(f"{f} {n}" for f, n in by_fault.items()))
    print("hangs {hang}, bad exits {bad exit}, tables differing {table differs}, "
          "tasks of data lost {data lost}, failed checks {check}, spurious failures "
          "{spurious failures}".format(
              **{k: totals[k] for k in counts}))
    return 1 if any(totals[k] for k in counts) else 0


if __name__ == "__main__":
    sys.exit(main())
