"""The main job's CPU time: its first run on a machine, a fresh clone's first run, and warm.

Copies the tracked and untracked-but-not-ignored files of this checkout into a temporary
folder (as a fresh clone would have them: no ``results/``), and runs the README's main-job
command there (``python experiments/run_all.py`` at its default, quick, settings, ``--out`` a
temporary folder) three times, all with the kernel cache in one new, empty folder
(``GAITSEARCH_CACHE_DIR``; the package's per-machine cache, :mod:`gaitsearch.kernel_cache`):

* ``first on the machine``: the first copy, the cache empty (every kernel is compiled);
* ``fresh clone``: a second copy, the cache as the first run left it (a second clone of the
  same sources on the same machine: nothing should be compiled);
* ``warm``: the second copy again.

Each run's wall and CPU seconds (user + system of the job and every process it started,
``resource.RUSAGE_CHILDREN``) and the per-script CPU seconds of its ``reproduce.json`` are
recorded; ``over_warm`` is each run's CPU time over the warm run's.  The machine's load
average before and after each run goes in the table too.

Writes ``data/bench_main_job.csv``.  Run: ``python benchmarks/bench_main_job.py``.
"""
import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "data"


def copy_checkout(dest):
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard",
                            "-z"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    for rel in filter(None, files.split("\0")):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def run_main_job(copy, out, env):
    load0 = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "experiments/run_all.py", "--out", str(out)],
                          cwd=copy, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode:
        raise SystemExit(f"the main job failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    scripts = json.loads((out / "reproduce.json").read_text())["scripts"]
    return dict(wall_s=wall, cpu_s=cpu, load_before=load0, load_after=os.getloadavg()[0],
                **{f"cpu_{s['script'][:-3]}": s["cpu_seconds"] for s in scripts}), proc.stdout


RUNS = (("first on the machine", "copy-1"), ("fresh clone", "copy-2"), ("warm", "copy-2"))


def main():
    from gaitsearch.provenance import stamp
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = {k: v for k, v in os.environ.items()
               if k not in ("GAITSEARCH_OUTPUT", "GAITSEARCH_RESOLUTION", "NUMBA_CACHE_DIR")}
        env.update(MPLBACKEND="Agg", GAITSEARCH_CACHE_DIR=str(tmp / "kernel-cache"))
        for i, (run, name) in enumerate(RUNS):
            copy = tmp / name
            if not copy.exists():
                copy_checkout(copy)
            row, text = run_main_job(copy, tmp / f"out-{i}", {**env, "PYTHONPATH": str(copy)})
            print(f"{run}: {row['wall_s']:.1f} s wall, {row['cpu_s']:.1f} s CPU", flush=True)
            rows.append(dict(run=run, **row))
        print(text)
    table = pd.DataFrame(rows)
    table["over_warm"] = table.cpu_s / table.cpu_s.iloc[-1]
    print(table[["run", "wall_s", "cpu_s", "over_warm"]].to_string(index=False))
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "bench_main_job.csv", script=__file__,
          params=dict(cpu_count=os.cpu_count(), timer="RUSAGE_CHILDREN user+system",
                      cache="GAITSEARCH_CACHE_DIR: one new folder for the three runs"))


if __name__ == "__main__":
    main()
