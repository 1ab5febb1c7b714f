"""Time against error: the continuum optimum (segment discretisation) beside the Fourier route.

At lambda = 1e2, 1e4, 1e8 and 1e12: gs.continuum_optimum at tol = 1e-3, 1e-4, 1e-6 (time,
returned error estimate, actual error against a tol = 1e-8 reference, or the round-off floor
where that stops first), and at 1e2 ... 1e8 gs.optimize on Basis(L) for L = 16, 32, 64 (time,
error of P2*(L) and of the 1/L extrapolation 2 P2*(L) - P2*(L/2) against the same reference).
Then every lambda of the study grid (experiments/study_continuum.py, full: 0 and 40 values
log-spaced from 1e-2 to 1e12) at tol = 1e-4: time, estimate, and the maximum time (the issue's
budget is 5 s per lambda on one core).  One core: BLAS limited to one thread throughout.
Wall and CPU seconds of the process are printed, with the load of the machine (on a shared
machine the CPU seconds are the better measure of one core's work).

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_continuum.py`` (``--no-grid`` skips the grid);
writes the time-against-error rows into ``data/bench_continuum.csv`` (the grid is printed).
"""
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

import gaitsearch as gs
from gaitsearch.optimization.continuum import NotConverged
from gaitsearch.provenance import stamp

OUT = Path(__file__).resolve().parents[1] / "data" / "bench_continuum.csv"


def timed(fn):
    """``(result, wall seconds)``; the CPU seconds of this process go to ``timed.cpu``."""
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    timed.cpu = time.process_time() - c
    return out, time.perf_counter() - t


def load():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def time_against_error():
    rows = []
    for lam in (1e2, 1e4, 1e8, 1e12):
        ref, t = timed(lambda: gs.continuum_optimum(lam, tol=1e-8))
        print(f"lam={lam:g}: reference P2={ref.P2:.12g} +- {ref.error_estimate:.1e} "
              f"(p={ref.sequence[-1][0]}, at_floor={ref.at_floor}, {t:.2f} s; load {load()})")
        for tol in (1e-3, 1e-4, 1e-6):
            try:
                g, t = timed(lambda: gs.continuum_optimum(lam, tol=tol))
            except NotConverged as exc:
                print(f"lam={lam:g} continuum tol={tol:g}: not converged ({str(exc)[:80]})")
                rows.append(dict(lam=lam, method="continuum_optimum", setting=f"tol={tol:g}",
                                 converged=False))
                continue
            err = abs(g.P2 - ref.P2) / ref.P2
            rows.append(dict(lam=lam, method="continuum_optimum", setting=f"tol={tol:g}",
                             converged=True, wall_s=t, cpu_s=timed.cpu, P2=g.P2,
                             p=g.sequence[-1][0], estimate=g.error_estimate / g.P2, error=err,
                             reference_P2=ref.P2))
            print(f"lam={lam:g} continuum tol={tol:g}: {t:.2f} s ({timed.cpu:.2f} s CPU), "
                  f"P2={g.P2:.10g}, p={g.sequence[-1][0]}, "
                  f"estimate {g.error_estimate / g.P2:.1e}, actual {err:.1e} (relative)")
        if lam > 1e8:
            continue
        prev = None
        for L in (16, 32, 64):
            g, t = timed(lambda: gs.optimize(gs.Basis(L=L), lam))
            err = abs(g.P2 - ref.P2) / ref.P2
            rich = 2 * g.P2 - prev if prev is not None else float("nan")
            rows.append(dict(lam=lam, method="optimize, Fourier", setting=f"L={L}",
                             converged=True, wall_s=t, cpu_s=timed.cpu, P2=g.P2, error=err,
                             extrapolated_error=abs(rich - ref.P2) / ref.P2,
                             reference_P2=ref.P2))
            print(f"lam={lam:g} Fourier L={L}: {t:.2f} s ({timed.cpu:.2f} s CPU), P2={g.P2:.10g}, "
                  f"error {err:.1e}, "
                  f"1/L-extrapolated error {abs(rich - ref.P2) / ref.P2:.1e}")
            prev = g.P2
    return rows


def study_grid():
    worst, worst_cpu, worst_est = (0.0, None), (0.0, None), (0.0, None)
    for lam in [0.0] + list(np.logspace(-2, 12, 40)):
        g, t = timed(lambda: gs.continuum_optimum(lam, tol=1e-4))
        rel = g.error_estimate / g.P2
        print(f"grid lam={lam:.4g}: {t:.2f} s ({timed.cpu:.2f} s CPU), P2={g.P2:.10g}, "
              f"estimate {rel:.1e}, "
              f"p={g.sequence[-1][0]}, at_floor={g.at_floor}", flush=True)
        worst = max(worst, (t, lam), key=lambda a: a[0])
        worst_cpu = max(worst_cpu, (timed.cpu, lam), key=lambda a: a[0])
        worst_est = max(worst_est, (rel, lam), key=lambda a: a[0])
    print(f"grid: max time {worst[0]:.2f} s (lam = {worst[1]:.4g}), max CPU time "
          f"{worst_cpu[0]:.2f} s (lam = {worst_cpu[1]:.4g}); max relative estimate "
          f"{worst_est[0]:.2e} (lam = {worst_est[1]:.4g}); load {load()}")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    with threadpool_limits(limits=1):
        gs.continuum_optimum(1.0)                       # compile / load the Numba kernels
        load_1min = os.getloadavg()[0]
        stamp(pd.DataFrame(time_against_error()), OUT, script=__file__,
              params=dict(threads=1, load_1min=load_1min, cpu_count=os.cpu_count()))
        if "--no-grid" not in argv:
            study_grid()


if __name__ == "__main__":
    main()
