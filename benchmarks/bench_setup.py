"""Time the README's two set-up commands in a fresh clone: the main job and the test suite.

Clones this repository's HEAD into a temporary folder (a clean tree) with the package's kernel
cache in a new, empty folder (``GAITSEARCH_CACHE_DIR``: a machine that has never compiled the
kernels), then runs there, with the clone on ``PYTHONPATH`` (the package is not installed
again: the time of ``pip install`` is not counted):

* the main job, ``python experiments/run_all.py --out OUT`` (its default, quick, settings);
* the test suite, ``python -m pytest -q``.

Each is timed in wall-clock seconds and in CPU seconds of its processes (children's user and
system time), with the machine's load average before and after; the test count is read from
pytest's summary line.  A second run of the main job in the same clone measures it with the
compiled kernels cached.  The commit measured (the clone's, which the code's commit at the end of
the run need not be) is ``measured_commit`` in the table's metadata.  Run: ``python
benchmarks/bench_setup.py [--skip-tests]``; writes ``data/bench_setup.csv``.
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gaitsearch.provenance import stamp  # noqa: E402

OUT = ROOT / "data" / "bench_setup.csv"


def timed(what, cmd, cwd, env):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        sys.exit(f"{what} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    summary = re.findall(r"(\d+) passed", proc.stdout)
    row = dict(what=what, command=" ".join(cmd[1:]) if cmd[0] == sys.executable else " ".join(cmd),
               wall_seconds=wall, cpu_seconds=cpu, tests=int(summary[-1]) if summary else None,
               load_before=load0, load_after=os.getloadavg()[0])
    print(f"{what}: {wall:.0f} s wall, {cpu:.0f} s CPU")
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-tests", action="store_true", help="time the main job only")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory(prefix="gaitsearch-setup-") as tmp:
        clone = Path(tmp) / "clone"
        subprocess.run(["git", "clone", "-q", "--local", str(ROOT), str(clone)], check=True)
        measured = subprocess.run(["git", "rev-parse", "HEAD"], cwd=clone, check=True,
                                  capture_output=True, text=True).stdout.strip()
        env = {k: v for k, v in os.environ.items()
               if not k.startswith("GAITSEARCH_") and k != "NUMBA_CACHE_DIR"}
        env.update(PYTHONPATH=str(clone), MPLBACKEND="Agg",
                   GAITSEARCH_CACHE_DIR=str(Path(tmp) / "kernel-cache"))
        job = [sys.executable, "experiments/run_all.py", "--out", str(Path(tmp) / "out")]
        rows.append(timed("main job, first run (kernels compiled)", job, clone, env))
        rows.append(timed("main job, second run (kernels cached)", job, clone, env))
        if not args.skip_tests:
            rows.append(timed("test suite", [sys.executable, "-m", "pytest", "-q", "-p",
                                             "no:cacheprovider"], clone, env))
    stamp(pd.DataFrame(rows), OUT, script=__file__,
          params={"cpu_count": os.cpu_count(), "skip_tests": args.skip_tests,
                  "measured_commit": measured,
                  "load_1min_start": load, "load_1min_end": os.getloadavg()[0],
                  "cache": "GAITSEARCH_CACHE_DIR: a new folder"})
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
