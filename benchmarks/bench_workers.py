"""Wall time of ``gaitsearch sweep`` serial against ``--workers 2``, from the CLI as
a user runs it (a fresh driver process per run, workers included), and whether any process
outlives its sweep.

Two specs of default searches (``random_search`` of the paper's ansatz at lambda from 0.5 to
20, seeds from the spec): *long*, 96 tasks of 10,000 samples in Basis(L=8, K=2) (about 31 s of CPU
serially), for the target "2 workers >= 1.7x faster when both cores are free";
*short*, 6 tasks of 500 samples (about 2 s of CPU), for "short sweeps are not slowed".  Serial and 2-worker runs alternate, each
in a fresh output folder; the best of ``--repeats`` runs of each is kept and the ratio
serial / 2 workers printed with the load average (``/proc/loadavg``) before and after, since
on a shared machine a busy core caps the 2-worker gain (with ``sched_autogroup`` on, as here,
all processes of one session share one scheduling share: while other sessions keep the cores
busy, two workers get the CPU time of one and no wall-time gain can show).  The tables of the two modes must be
identical (the sweep does not depend on how it ran).  After each run every process whose
command line names that run's output folder (the driver and forked workers carry it) must be
gone: the count of those left is reported (``left``) and must be 0.  The CPU seconds of each run
(driver and workers) are printed too: under load the wall times mostly measure the scheduler,
while the CPU time shows what starting the workers costs (a spawned worker re-imports the
package; a forked one does not).

Run (quietly, both cores free, about 3 minutes)::

    python benchmarks/bench_workers.py --spawn    # --quick: the short spec only, 1 repeat

Prints one line per run and a summary, and writes ``data/bench_workers.csv`` (per spec run and
mode: the best wall time, the CPU time of that run, the ratio to serial, whether the tables
are identical and how many processes outlived the runs); the runs' output goes to a temporary
folder.
"""
from __future__ import annotations

import argparse
import io
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from gaitsearch.provenance import stamp

OUT = Path(__file__).resolve().parents[1] / "data" / "bench_workers.csv"

SPECS = {   # the searches got fast (a default ansatz search of 10,000 samples: 0.2 s), so the
            # long spec searches Basis(L=8, K=2): 0.32 s a task, 96 tasks, ~31 s serially
    "long": dict(n_samples=10000, lams=[0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 13.0, 20.0], seeds=12,
                 L=8, K=2),
    "short": dict(n_samples=500, lams=[1.0, 5.0, 20.0], seeds=2, L=1, K=1),
}


def spec_toml(n_samples, lams, seeds, L=1, K=1):
    return (f'[sweep]\nname = "bench_workers"\nseed = 3\n\n[params]\nkind = "search"\n'
            f'n_samples = {n_samples}\nL = {L}\nK = {K}\n\n[grid]\nlam = {lams!r}\n'
            f'seed = {list(range(seeds))!r}\n')


def load():
    return Path("/proc/loadavg").read_text().split()[0] if Path("/proc/loadavg").exists() else "?"


def leftovers(marker):
    """Processes whose command line contains ``marker`` (other than this one)."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (d / "stat").read_text().split(")")[-1].split()[0]
        except OSError:
            continue
        if marker in cmd and state != "Z":
            found.append(int(d.name))
    return found


def run(spec_path, out, workers, start=None):
    env = dict(os.environ)
    if start:
        env["GAITSEARCH_WORKER_START"] = start
    cmd = [sys.executable, "-m", "gaitsearch", "sweep", str(spec_path), "--out", str(out),
           "--quiet"] + (["--workers", str(workers)] if workers else [])
    t0 = time.perf_counter()
    cpu0 = _children_cpu()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    cpu = _children_cpu() - cpu0
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({res.returncode}): {res.stderr[-2000:]}")
    deadline = time.monotonic() + 5.0        # orphans get 5 s to notice their driver is gone
    left = leftovers(str(out))
    while left and time.monotonic() < deadline:
        time.sleep(0.1)
        left = leftovers(str(out))
    return wall, cpu, len(left), (out / "results.csv").read_text()


def _children_cpu():
    """User + system CPU seconds of this process's waited-for children (the driver and, reaped
    by it, its workers)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def strip_times(text):
    """results.csv without the columns that differ between runs (timings, pids)."""
    table = pd.read_csv(io.StringIO(text))
    drop = [c for c in table.columns if c.endswith("elapsed_s") or c in ("pid", "seconds")]
    return table.drop(columns=drop).to_csv(index=False)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the short spec only, one repeat")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--spawn", action="store_true",
                    help="also time 2 spawned workers (GAITSEARCH_WORKER_START=spawn: the "
                         "start method that re-imports the package in each worker)")
    args = ap.parse_args(argv)
    names = ["short"] if args.quick else ["short", "long"]
    repeats = 1 if args.quick else args.repeats
    tmp = Path(tempfile.mkdtemp(prefix="bench_workers-"))
    print(f"cpus {os.cpu_count()}, load before {load()}")
    summary = []
    try:
        for name in names:
            spec = tmp / f"{name}.toml"
            spec.write_text(spec_toml(**SPECS[name]))
            modes = [(None, None), (2, None)] + ([(2, "spawn")] if args.spawn else [])
            best = {m: float("inf") for m in modes}
            best_cpu = {}
            tables = {}
            for rep in range(repeats):
                for mode in modes:
                    workers, start = mode
                    label = f"workers={workers or 1}" + (f" ({start})" if start else "")
                    out = tmp / f"{name}-{workers or 1}-{start}-{rep}"
                    la = load()
                    wall, cpu, left, text = run(spec, out, workers, start)
                    if wall < best[mode]:
                        best[mode], best_cpu[mode] = wall, cpu
                    tables[mode] = strip_times(text)
                    print(f"{name:5s} {label:19s} run {rep}: {wall:6.2f} s wall, {cpu:6.2f} s "
                          f"CPU, left {left}, load {la} -> {load()}", flush=True)
                    if left:
                        raise SystemExit(f"{left} process(es) outlived the sweep in {out}")
                    shutil.rmtree(out, ignore_errors=True)
            same = all(t == tables[modes[0]] for t in tables.values())
            summary.append((name, best, best_cpu, same))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\nload after {load()}")
    rows = []
    for name, best, best_cpu, same in summary:
        for (workers, start), wall in best.items():
            rows.append(dict(spec=name, tasks=len(SPECS[name]["lams"]) * SPECS[name]["seeds"],
                             n_samples=SPECS[name]["n_samples"], workers=workers or 1,
                             start=start or "fork", wall_s=wall,
                             cpu_s=best_cpu[(workers, start)],
                             speedup=best[(None, None)] / wall, tables_identical=same, left=0))
        serial = best[(None, None)]
        parts = [f"serial {serial:.2f} s"] + [
            f"2 workers{' (' + m[1] + ')' if m[1] else ''} {t:.2f} s = {serial / t:.2f}x"
            for m, t in best.items() if m[0]]
        print(f"{name:5s}: " + ", ".join(parts) + f"; tables identical: {same}")
    if not all(s[-1] for s in summary):
        raise SystemExit("the tables of the modes differ")
    stamp(pd.DataFrame(rows), OUT, script=__file__,
          params=dict(specs=names, repeats=repeats, cpu_count=os.cpu_count(),
                      load_after=load()))

if __name__ == "__main__":
    main()
