"""Time the developer's quick suite, ``python -m pytest -q -m "not slow"``, with warm kernels.

Runs the quick suite of this checkout (``PYTHONPATH`` set to it) ``--repeats`` times after one
warm-up run, which loads or compiles every kernel the suite uses into the per-machine kernel
cache; each run is timed in wall-clock seconds and in CPU seconds of its processes (children's
user and system time).  pytest runs the tests in one process, so on idle cores the wall time
is about the CPU time; on a shared machine the CPU time is the figure that does not depend on
the other jobs (the load average before and after each run is recorded beside it).  The tests
left out by ``-m "not slow"`` are those of ``tests/conftest.py``'s ``SLOW`` list and the
``timing`` ones.

Run: ``python benchmarks/bench_suite.py [--repeats N]``; writes ``data/bench_suite.csv``.
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gaitsearch.provenance import stamp  # noqa: E402

OUT = ROOT / "data" / "bench_suite.csv"
COMMAND = ["-m", "pytest", "-q", "-m", "not slow", "-p", "no:cacheprovider"]


def counts(stdout):
    """``{outcome: count}`` from pytest's summary line."""
    return {word: int(n) for n, word in re.findall(r"(\d+) (passed|failed|deselected|error)",
                                                   stdout.splitlines()[-1] if stdout else "")}


def run_once(env):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *COMMAND], cwd=ROOT, env=env, capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    n = counts(proc.stdout)
    if proc.returncode != 0 or n.get("failed") or n.get("error"):
        sys.exit(f"the quick suite failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n"
                 f"{proc.stderr[-3000:]}")
    return dict(wall_seconds=wall, cpu_seconds=cpu, tests=n.get("passed"),
                deselected=n.get("deselected"), load_before=load0,
                load_after=os.getloadavg()[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2, help="timed runs after the warm-up")
    args = ap.parse_args(argv)
    env = {k: v for k, v in os.environ.items() if not k.startswith("GAITSEARCH_")}
    env.update(PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    warm_up = run_once(env)
    print(f"warm-up: {warm_up['wall_seconds']:.0f} s wall, {warm_up['cpu_seconds']:.0f} s CPU")
    rows = []
    for i in range(args.repeats):
        row = {"run": i + 1, **run_once(env)}
        print(f"run {i + 1}: {row['wall_seconds']:.0f} s wall, {row['cpu_seconds']:.1f} s CPU, "
              f"{row['tests']} tests (load {row['load_before']:.1f} -> {row['load_after']:.1f})")
        rows.append(row)
    stamp(pd.DataFrame(rows), OUT, script=__file__,
          params={"command": "python " + " ".join(COMMAND), "cpu_count": os.cpu_count(),
                  "repeats": args.repeats, "warm_up_cpu_seconds": warm_up["cpu_seconds"]})
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
