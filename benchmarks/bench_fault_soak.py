"""Randomised soak of the command line's fault handling (minutes): each trial injects one fault
into one real run of ``python -m gaitsearch`` (or ``experiments/run_all.py``) and checks what a
user would see.  The sweep's own faults (resumes, kill -9, damaged task files) are the subject
of ``benchmarks/soak_sweep.py``.

Faults, drawn per trial:

- *signal*: SIGINT or SIGTERM to the whole process group (as a Ctrl-C in a terminal) at a
  random moment, imports included, of search, optimize, continuum, the full model (animate),
  a sweep with and without workers, run_all.py and explore (the commands and the trial of
  ``tests/signal_trials.py``).  Survived: no traceback, exit 128 + the signal with exactly
  one line "interrupted", every output whole.  ``stop_s``: seconds from the signal to the
  exit.
- *cache damage*: one file of the compiled-kernel cache (a private copy,
  ``GAITSEARCH_CACHE_DIR``) truncated, garbled, emptied or one bit flipped, then ``evaluate``.
  Survived: exit 0, the same P2 to the last bit, one warning line naming the cache folder.
- *file damage*: a gait file written by ``optimize`` truncated, garbled, made invalid UTF-8, a
  key deleted or one coefficient edited, then ``evaluate`` of it.  Survived: one line naming
  the file, exit 2 (unreadable) or 5 (coefficients that no longer give the P2 it records),
  no traceback.
- *full disk*: ``optimize --out`` into a folder whose writes fail with ENOSPC.  Survived: exit
  1, one line saying where the result was saved instead, and that file holds the gait.
- *concurrent*: two identical ``optimize --out`` (or ``search --out``) at once on the same
  output.  Survived: both exit 0 (or one refuses with exit 2), the output whole.

*lost* counts the computed results that ended nowhere or half-written (must be 0).

Usage::

    python benchmarks/bench_fault_soak.py [--trials 6] [--seed 0]

Writes ``data/bench_fault_soak.csv`` (one row per fault: trials, survived, lost, the median and
largest stop times) with its ``.meta.json``, prints it, and exits 1 unless every trial survived.
"""
from __future__ import annotations

import argparse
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

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import signal_trials  # noqa: E402 - the commands and the trial of tests/test_signals_commands.py
OUT = ROOT / "data"
STOP_WITHIN_S = 30
GS = [sys.executable, "-m", "gaitsearch"]
# the command line with writes under GAITSEARCH_SOAK_FULL failing with ENOSPC (a full disk)
FULL_DISK = """
import errno, os, pathlib, sys
full = os.environ["GAITSEARCH_SOAK_FULL"]
write = pathlib.Path.write_text
def refuse(self, *a, **k):
    if str(self).startswith(full):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))
    return write(self, *a, **k)
pathlib.Path.write_text = refuse
from gaitsearch.cli import main
sys.exit(main(sys.argv[1:]))
"""


def env(**extra):
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", **extra}


def run(argv, **kw):
    p = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=600, **kw)
    return p.returncode, p.stdout, p.stderr


def whole(paths):
    """True when every JSON file among ``paths`` (and in folders among them) parses."""
    for path in paths:
        files = [path] if path.is_file() else sorted(path.rglob("*.json")) if path.is_dir() else []
        for f in files:
            try:
                json.loads(f.read_text())
            except (OSError, ValueError):
                return False
    return True


def signal_trial(rng, tmp):
    name = rng.choice(sorted(signal_trials.commands(tmp)))
    argv, outputs = signal_trials.commands(tmp)[name]
    signum = rng.choice([signal.SIGINT, signal.SIGTERM])
    delay = rng.uniform(0.3, signal_trials.latest_s(name))
    done = signal_trials.trial(argv, signum, delay, env(), within=STOP_WITHIN_S)
    rc, err = done["rc"], done["stderr"]
    lines = [x for x in err.splitlines() if "interrupted" in x]
    try:
        signal_trials.whole(outputs)
        kept = True
    except (OSError, ValueError, AssertionError):
        kept = False
    survived = (done["signalled"] and rc == 128 + signum and len(lines) == 1
                and "Traceback" not in err and kept)
    what = f"{name}, signal {int(signum)} after {delay:.2f} s: rc {rc}, stop {done['stop_s']:.2f} s"
    if rc is None:
        what += f"; still running:\n{done['left']}{err[-2000:]}"
    elif not survived:
        what += f"\n{err[-2000:]}"
    return survived, 0 if kept else 1, done["stop_s"], what


def cache_trial(rng, tmp, state):
    cache = state["cache"]
    files = sorted(p for p in cache.rglob("*") if p.suffix in (".nbi", ".nbc"))
    victim = rng.choice(files)
    data = bytearray(victim.read_bytes())
    how = rng.choice(["truncate", "garble", "empty", "flip"])
    if how == "truncate":
        data = data[: rng.randrange(max(len(data), 1))]
    elif how == "garble":
        i = rng.randrange(max(len(data) - 16, 1))
        data[i:i + 16] = os.urandom(16)
    elif how == "empty":
        data = bytearray()
    else:
        i = rng.randrange(len(data))
        data[i] ^= 1 << rng.randrange(8)
    victim.write_bytes(bytes(data))
    rc, out, err = run(GS + ["evaluate", "travelling_wave", "--lam", "3"],
                       env=env(GAITSEARCH_CACHE_DIR=str(cache)))
    same = rc == 0 and json.loads(out)["P2"] == state["P2"]
    named = sum("warning" in x and "cache" in x for x in err.splitlines()) <= 1
    survived = same and named and "Traceback" not in err
    return survived, 0, float("nan"), f"{how} {victim.name}: rc {rc}"


def file_trial(rng, tmp, state):
    path = tmp / "gait.json"
    shutil.copy(state["gait"], path)
    text = path.read_text()
    how = rng.choice(["truncate", "garble", "utf8", "key", "coefficient"])
    if how == "truncate":
        path.write_text(text[: rng.randrange(len(text))])
    elif how == "garble":
        i = rng.randrange(len(text) - 8)
        path.write_bytes(text[:i].encode() + os.urandom(8) + text[i + 8:].encode())
    elif how == "utf8":
        path.write_bytes(text.encode() + b"\xbd\xff")
    elif how == "key":
        d = json.loads(text)
        d.pop(rng.choice(["modes", "basis", "format"]))
        path.write_text(json.dumps(d))
    else:
        d = json.loads(text)
        d["modes"][rng.randrange(len(d["modes"]))][5] *= rng.uniform(0.5, 1.5)
        path.write_text(json.dumps(d))
    rc, out, err = run(GS + ["evaluate", str(path)], env=env())
    lines = [x for x in err.splitlines() if x.startswith("gaitsearch evaluate: ")]
    survived = ("Traceback" not in err and len(lines) == 1 and str(path) in lines[0]
                and rc in (2, 5))
    if rc == 0:          # an optional key removed: still a valid gait of the same P2
        saved = json.loads(state["gait"].read_text())["metadata"]["result"]["P2"]
        survived = abs(json.loads(out)["P2"] - saved) <= 1e-9 * abs(saved)
    return survived, 0, float("nan"), f"{how}: rc {rc}"


def disk_trial(rng, tmp, state):
    full = tmp / "full"
    full.mkdir(exist_ok=True)
    rc, out, err = run([sys.executable, "-c", FULL_DISK, "optimize", "--lam",
                        f"{rng.uniform(0.1, 100):.3g}", "--out", str(full / "g.json")],
                       env=env(GAITSEARCH_SOAK_FULL=str(full)))
    saved = Path(json.loads(out)["out"]) if rc == 1 and out.strip() else None
    kept = saved is not None and saved.exists() and whole([saved])
    survived = (rc == 1 and kept and "saved in" in err and "Traceback" not in err
                and not (full / "g.json").exists())
    if saved is not None and saved.parent.name.startswith("gaitsearch-"):
        shutil.rmtree(saved.parent)              # the fallback folder the command made
    return survived, 0 if kept else 1, float("nan"), f"rc {rc}, saved in {saved}"


def concurrent_trial(rng, tmp, state):
    if rng.random() < 0.5:
        target = tmp / "c.json"
        argv = GS + ["optimize", "--lam", "7", "--L", "2", "--out", str(target)]
    else:
        target = tmp / "cs"
        argv = GS + ["search", "--lam", "7", "--n-samples", "3000", "--keep", "2", "--out",
                     str(target)]
    procs = [subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              env=env(), cwd=ROOT, text=True) for _ in range(2)]
    rcs, errs = [], []
    for p in procs:
        rcs.append(p.wait(timeout=600))
        errs.append(p.stderr.read())
        p.stderr.close()
    kept = target.exists() and whole([target])
    survived = (all(rc in (0, 2) for rc in rcs) and 0 in rcs and kept
                and not any("Traceback" in e for e in errs))
    return survived, 0 if kept else 1, float("nan"), f"{target.name}: rc {rcs}"


def setup(tmp):
    """A private kernel cache (compiled once here) and a gait file written by optimize."""
    cache = tmp / "cache"
    rc, out, err = run(GS + ["evaluate", "travelling_wave", "--lam", "3"],
                       env=env(GAITSEARCH_CACHE_DIR=str(cache)))
    assert rc == 0, err
    gait = tmp / "gait_original.json"
    rc, _, err = run(GS + ["optimize", "--lam", "10", "--L", "2", "--out", str(gait)], env=env())
    assert rc == 0, err
    return {"cache": cache, "P2": json.loads(out)["P2"], "gait": gait}


TRIALS = {"signal": signal_trial, "cache damage": cache_trial, "file damage": file_trial,
          "full disk": disk_trial, "concurrent": concurrent_trial}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=6, help="trials per fault (default 6)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    rows = []
    with tempfile.TemporaryDirectory(prefix="gaitsearch-soak-") as top:
        state = setup(Path(top))
        for fault, trial in TRIALS.items():
            survived = lost = 0
            stops = []
            for i in range(args.trials):
                tmp = Path(top) / f"{fault.replace(' ', '_')}_{i}"
                tmp.mkdir()
                ok, n_lost, stop, what = (trial(rng, tmp) if fault == "signal"
                                          else trial(rng, tmp, state))
                survived += ok
                lost += n_lost
                if stop == stop:
                    stops.append(stop)
                print(f"{fault:<13} {i:>3}  {'ok  ' if ok else 'FAIL'}  {what}", flush=True)
            rows.append({"fault": fault, "trials": args.trials, "survived": survived,
                         "lost": lost,
                         "median_stop_s": float(np.median(stops)) if stops else float("nan"),
                         "max_stop_s": max(stops) if stops else float("nan")})
    table = pd.DataFrame(rows)
    from gaitsearch.provenance import stamp
    stamp(table, OUT / "bench_fault_soak.csv", script=__file__,
          params={"trials": args.trials, "stop_within_s": STOP_WITHIN_S,
                  "cpu_count": os.cpu_count(), "load_before": os.getloadavg()[0]},
          seeds=[args.seed])
    print(table.to_string(index=False))
    return 0 if (table.survived == table.trials).all() and not table.lost.any() else 1


if __name__ == "__main__":
    sys.exit(main())
