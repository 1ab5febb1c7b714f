"""The continuum optimum against the eigen-solve floor of its final basis, and a 61-lambda table.

Part 1 (``data/bench_continuum_floor.csv``): at lambda = 1e2 ... 1e12, the CPU time of
``gs.continuum_optimum(lam)`` at its defaults against the floor, one dense eigen-solve
(eigenvalues and vectors) of the real symmetric n x n matrix ``P - mu C`` of the finest space it
used at its optimum's multiplier (n = its ``sequence[-1][1]``; the matrix whose top eigenvector
is that optimum): the faster of ``numpy.linalg.eigh`` (LAPACK's divide and conquer) and
``scipy.linalg.eigh`` (its default, the relatively robust representations, several times slower
on these matrices).  Times are CPU times (time.process_time), the eigen-solves on one BLAS
thread as the optimum runs its own.  The measurement is made in ``--rounds`` rounds; a round
alternates the optimum and numpy's eigen-solve call by call, as many calls of each as fill
about ``--round-seconds`` of CPU, then calls scipy's once, and its ratio is the optimum's mean
CPU over the floor's.  The row's ``ratio`` is the median of the rounds' ratios (``ratio_q1``,
``ratio_q3`` their quartiles), ``ratio_best`` that of the fastest single calls; the 1-minute
load average at the start and end of each row is in the table.  Interleaving makes the two
share the machine's state (another process on the other core slows both), and the median of
many rounds is robust to the rounds that a burst of load hits.

Part 2 (``data/bench_continuum_table.csv``): the 61 continuum optima of :func:`table_lambdas`
(lambda = 0 and 60 values from 1e-2 to 1e12, a third of them between 2 and 200, around the dip
and the mechanical-to-chemical crossover) at default settings on two worker processes, as a
table of all the optima would be made: the CPU seconds of each optimum (in its worker), the
wall time of the whole table (start-up and import of the workers included) and the CPU time of
the workers.

Run: ``python benchmarks/bench_continuum_floor.py [--rounds 15] [--round-seconds 0.25] [--no-table]``.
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


def _cpu(fn):
    c = time.process_time()
    fn()
    return time.process_time() - c


def floor_rows(rounds, round_seconds=0.25):
    """One row per lambda of FLOOR_LAMBDAS: ``rounds`` rounds, each alternating the optimum
    and numpy's eigh ``calls`` times (as many as fill about ``round_seconds`` of CPU) and
    calling scipy's eigh once; a round's ratio is its optimum CPU over its floor CPU (the
    faster eigen-solve's, by their medians over the rounds), and the row holds the median of
    the rounds' ratios, their quartiles and the ratio of the best single calls."""
    import gaitsearch as gs
    from gaitsearch.optimization.segment_optimum import discrete_optimum
    from gaitsearch.weak.segment.forms import (SegmentDiscretisation, default_mesh, real_forms,
                                               segment_spaces)
    rows = []
    gs.continuum_optimum(1e2)                            # load the compiled kernels
    for lam in FLOOR_LAMBDAS:
        load_start = os.getloadavg()[0]
        g = gs.continuum_optimum(lam)
        p, n = g.sequence[-1][0], g.sequence[-1][1]
        mesh = default_mesh(lam, g.omega)
        F, _ = real_forms(segment_spaces(SegmentDiscretisation(mesh, p), lam, g.omega))
        mu = discrete_optimum(lam, mesh, p, g.omega)[0].mu
        N = F["P"] - mu * (F["C_mech"] + F["C_chem"])

        def optimum():
            gs.continuum_optimum(lam)

        def numpy_eigh():
            np.linalg.eigh(N)

        def scipy_eigh():
            sla.eigh(N)

        with threadpool_limits(limits=1):    # the eigen-solves' thread limit, set outside the
            first = _cpu(optimum) + _cpu(numpy_eigh)     # timings (the optimum sets its own)
            calls = max(1, int(np.ceil(round_seconds / max(first, 1e-6))))
            t_opt, t_np, t_sp = (np.empty((rounds, calls)) for _ in range(3))
            for i in range(rounds):                      # alternated call by call
                for j in range(calls):
                    t_opt[i, j] = _cpu(optimum)
                    t_np[i, j] = _cpu(numpy_eigh)
                t_sp[i] = _cpu(scipy_eigh)
        opt, np_round, sp_round = t_opt.mean(axis=1), t_np.mean(axis=1), t_sp[:, 0]
        floor_round = np_round if np.median(np_round) <= np.median(sp_round) else sp_round
        ratios = opt / floor_round
        q1, med, q3 = np.percentile(ratios, [25, 50, 75])
        best = t_opt.min() / min(t_np.min(), t_sp.min())
        rows.append(dict(lam=lam, p=p, n=n, rounds=rounds, calls_per_round=calls,
                         optimum_s=float(np.median(opt)), numpy_eigh_s=float(np.median(np_round)),
                         scipy_eigh_s=float(np.median(sp_round)),
                         floor_s=float(np.median(floor_round)), ratio=float(med),
                         ratio_q1=float(q1), ratio_q3=float(q3), ratio_best=float(best),
                         ratio_scipy_eigh=float(np.median(opt / sp_round)), P2=g.P2,
                         error_estimate=g.error_estimate, load_1min_start=load_start,
                         load_1min_end=os.getloadavg()[0]))
        print(f"lam={lam:8.0e}  p={p}  n={n:4d}  optimum {np.median(opt) * 1e3:7.2f} ms  "
              f"eigh: numpy {np.median(np_round) * 1e3:6.2f} ms, scipy "
              f"{np.median(sp_round) * 1e3:6.2f} ms  ratio {med:5.2f} (quartiles {q1:.2f} .. "
              f"{q3:.2f}, best calls {best:.2f}; {rounds} x {calls} calls, load "
              f"{load_start:.1f})", flush=True)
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
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--round-seconds", type=float, default=0.25)
    ap.add_argument("--no-table", action="store_true")
    args = ap.parse_args()
    info = machine()
    floor = floor_rows(args.rounds, args.round_seconds)
    OUT.mkdir(exist_ok=True)
    stamp(floor, OUT / "bench_continuum_floor.csv", script=__file__,
          params={**info, "rounds": args.rounds, "round_seconds": args.round_seconds,
                  "load_1min_end": os.getloadavg()[0],
                  "timer": "time.process_time; per round the mean CPU of calls alternated with "
                  "numpy's eigh (scipy's once a round)",
                  "statistic": "ratio = median over the rounds of the round's optimum / floor; "
                  "ratio_q1, ratio_q3 its quartiles; ratio_best = fastest optimum / fastest floor",
                  "floor": "min(numpy.linalg.eigh, scipy.linalg.eigh) of the finest space's "
                  "P - mu C (n x n), by their medians over the rounds"})
    print(f"worst median ratio {floor.ratio.max():.2f} (lam = {floor.lam[floor.ratio.idxmax()]:g})")
    if not args.no_table:
        table, summary = table_rows()
        stamp(table, OUT / "bench_continuum_table.csv", script=__file__,
              params={**info, **summary, "lambdas": "table_lambdas()"})


if __name__ == "__main__":
    main()
