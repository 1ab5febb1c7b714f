"""The main job's CPU time, cold (a fresh copy of the repository) and warm (the same copy again).

Copies the tracked and untracked-but-not-ignored files of this checkout into a temporary
folder (as a fresh clone would have them: no ``results/``, no in-tree Numba cache), runs the
README's main-job command there twice (``python experiments/run_all.py`` at its default, quick,
settings, ``--out`` a temporary folder), and records each run's wall and CPU seconds (user +
system of the job and every process it started, ``resource.RUSAGE_CHILDREN``) with the per
script CPU seconds from its ``reproduce.json``.  The first run compiles what no cache outside
the copy holds; the second finds its own cache.  ``cold_over_warm`` is the ratio of their CPU
times.

``NUMBA_CACHE_DIR`` is passed on as it is set here (unset: the package's own choice of cache
folder); ``--fresh-cache`` sets it to an empty folder for the cold run (the run of a machine
that has never compiled the kernels).

Writes ``data/bench_main_job.csv``.  Run: ``python benchmarks/bench_main_job.py
[--fresh-cache]``.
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
    return wall, cpu, {s["script"]: s["cpu_seconds"] for s in scripts}, proc.stdout


def main():
    from gaitsearch.provenance import stamp
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fresh-cache", action="store_true")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        copy = tmp / "repo"
        copy_checkout(copy)
        env = {k: v for k, v in os.environ.items()
               if k not in ("GAITSEARCH_OUTPUT", "GAITSEARCH_RESOLUTION")}
        env.update(PYTHONPATH=str(copy), MPLBACKEND="Agg")
        if args.fresh_cache:
            env["NUMBA_CACHE_DIR"] = str(tmp / "numba-cache")
        for run in ("cold", "warm"):
            wall, cpu, per_script, text = run_main_job(copy, tmp / f"out-{run}", env)
            print(f"{run}: {wall:.1f} s wall, {cpu:.1f} s CPU", flush=True)
            rows.append(dict(run=run, wall_s=wall, cpu_s=cpu, load_1min=os.getloadavg()[0],
                             **{f"cpu_{k[:-3]}": v for k, v in per_script.items()}))
        print(text)
    table = pd.DataFrame(rows)
    table["cold_over_warm"] = table.cpu_s / table.cpu_s.iloc[-1]
    print(table[["run", "wall_s", "cpu_s", "cold_over_warm"]].to_string(index=False))
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "bench_main_job.csv", script=__file__,
          params=dict(fresh_cache=args.fresh_cache, cpu_count=os.cpu_count(),
                      numba_cache_dir=env.get("NUMBA_CACHE_DIR"),
                      timer="RUSAGE_CHILDREN user+system"))


if __name__ == "__main__":
    main()
