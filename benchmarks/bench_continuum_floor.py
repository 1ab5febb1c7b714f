"""The continuum optimum against the eigen-solve floor of its final basis, and a 61-lambda table.

Part 1 (``data/bench_continuum_floor.csv``): at lambda = 1e2 ... 1e12, the CPU time of
``gs.continuum_optimum(lam)`` at its default settings against the floor, one dense eigen-solve
(eigenvalues and vectors) of the real symmetric n x n matrix ``P - mu C`` of the finest space it
used at its optimum's multiplier (n = its ``sequence[-1][1]``; the matrix whose top eigenvector
is that optimum): the faster of ``numpy.linalg.eigh`` (LAPACK's divide and conquer) and
``scipy.linalg.eigh`` (its default, the relatively robust representations, several times slower
on these matrices), ``ratio = optimum / floor``.  They are alternated in one process, each the
best of ``samples`` CPU times (time.process_time; the optimum called as a user calls it, the
eigen-solves on one BLAS thread as the optimum runs its own), so the ratio is measured side by
side under the same load: ``--repeat``, or more where the optima would take less than
``--min-seconds`` of CPU (on a loaded machine the best of more samples is closer to a quiet
machine's time, for both).

Part 2 (``data/bench_continuum_table.csv``): the 61 continuum optima of :func:`table_lambdas`
(lambda = 0 and 60 values from 1e-2 to 1e12, a third of them between 2 and 200, around the dip
and the mechanical-to-chemical crossover) at default settings on two worker processes, as a
table of all the optima would be made: the CPU seconds of each optimum (in its worker), the
wall time of the whole table (start-up and import of the workers included) and the CPU time of
the workers.

Run: ``python benchmarks/bench_continuum_floor.py [--repeat 7] [--min-seconds 1] [--no-table]``.
"""
import argparse
import os
import platform
import resource
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

OUT = Path(__file__).resolve().parents[1] / "data"
FLOOR_LAMBDAS = (1e2, 1e3, 1e4, 1e6, 1e8, 1e9, 1e10, 1e12)


def table_lambdas():
    """lambda = 0, 40 values log-spaced from 1e-2 to 1e12 and 20 from 2 to 200 (the dip at
    lambda ~ 14 and the crossover of the mechanical and chemical costs at ~ 25), sorted."""
    lams = np.r_[np.logspace(-2, 12, 40), np.logspace(np.log10(2), np.log10(200), 20)]
    return np.r_[0.0, np.sort(lams)]


def cpu_best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        c = time.process_time()
        fn()
        best = min(best, time.process_time() - c)
    return best


def floor_rows(repeat, min_seconds=0.0):
    import gaitsearch as gs
    from gaitsearch.optimization.segment_optimum import discrete_optimum
    from gaitsearch.weak.segment.forms import (SegmentDiscretisation, default_mesh, real_forms,
                                               segment_spaces)
    rows = []
    gs.continuum_optimum(1e2)                            # load the compiled kernels
    for lam in FLOOR_LAMBDAS:
        first = time.process_time()
        g = gs.continuum_optimum(lam)
        first = time.process_time() - first
        samples = max(repeat, int(np.ceil(min_seconds / max(first, 1e-6))))
        p, n = g.sequence[-1][0], g.sequence[-1][1]
        mesh = default_mesh(lam, g.omega)
        F, _ = real_forms(segment_spaces(SegmentDiscretisation(mesh, p), lam, g.omega))
        mu = discrete_optimum(lam, mesh, p, g.omega)[0].mu
        N = F["P"] - mu * (F["C_mech"] + F["C_chem"])
        t_opt = t_np = t_sp = np.inf
        for _ in range(samples):                     # alternated, best of each
            t_opt = min(t_opt, cpu_best(lambda: gs.continuum_optimum(lam), 1))
            with threadpool_limits(limits=1):
                t_np = min(t_np, cpu_best(lambda: np.linalg.eigh(N), 1))
                t_sp = min(t_sp, cpu_best(lambda: sla.eigh(N), 1))
        floor = min(t_np, t_sp)
        rows.append(dict(lam=lam, p=p, n=n, samples=samples, optimum_s=t_opt,
                         numpy_eigh_s=t_np, scipy_eigh_s=t_sp, floor_s=floor, ratio=t_opt / floor,
                         ratio_scipy_eigh=t_opt / t_sp, P2=g.P2,
                         error_estimate=g.error_estimate, load_1min=os.getloadavg()[0]))
        print(f"lam={lam:8.0e}  p={p}  n={n:4d}  optimum {t_opt * 1e3:7.1f} ms  "
              f"eigh: numpy {t_np * 1e3:6.2f} ms, scipy {t_sp * 1e3:6.2f} ms  "
              f"ratio {t_opt / floor:5.2f}", flush=True)
    return pd.DataFrame(rows)


def _optimum(lam):
    import gaitsearch as gs
    with threadpool_limits(limits=1):
        c = time.process_time()
        g = gs.continuum_optimum(lam)
        return dict(lam=lam, P2=g.P2, error_estimate=g.error_estimate, p=g.sequence[-1][0],
                    cpu_s=time.process_time() - c)


def table_rows(workers=2):
    lams = table_lambdas()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as ex:
        rows = list(ex.map(_optimum, lams, chunksize=1))
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    table = pd.DataFrame(rows).assign(workers=workers, table_wall_s=wall)
    print(f"{len(lams)} optima on {workers} workers: wall {wall:.2f} s, worker CPU {cpu:.2f} s "
          f"(optima alone {table.cpu_s.sum():.2f} s CPU; slowest {table.cpu_s.max():.3f} s at "
          f"lam = {table.lam[table.cpu_s.idxmax()]:.3g}); load {os.getloadavg()[0]:.1f}")
    return table, dict(workers=workers, wall_s=wall, worker_cpu_s=cpu,
                       optima_cpu_s=float(table.cpu_s.sum()))


def machine():
    try:
        with open("/proc/cpuinfo") as f:
            model = next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        model = platform.processor()
    return dict(cpu=model, cpu_count=os.cpu_count(), load_1min_start=os.getloadavg()[0])


def main():
    from gaitsearch.provenance import stamp
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--min-seconds", type=float, default=1.0)
    ap.add_argument("--no-table", action="store_true")
    args = ap.parse_args()
    info = machine()
    floor = floor_rows(args.repeat, args.min_seconds)
    OUT.mkdir(exist_ok=True)
    stamp(floor, OUT / "bench_continuum_floor.csv", script=__file__,
          params={**info, "repeat": args.repeat, "min_seconds": args.min_seconds,
                  "timer": "time.process_time, best of the samples (at least repeat, until "
                  "min_seconds of optimum CPU), alternated",
                  "floor": "min(numpy.linalg.eigh, scipy.linalg.eigh) of the finest space's "
                  "P - mu C (n x n)"})
    print(f"worst ratio {floor.ratio.max():.2f} (lam = {floor.lam[floor.ratio.idxmax()]:g})")
    if not args.no_table:
        table, summary = table_rows()
        stamp(table, OUT / "bench_continuum_table.csv", script=__file__,
              params={**info, **summary, "lambdas": "table_lambdas()"})


if __name__ == "__main__":
    main()
