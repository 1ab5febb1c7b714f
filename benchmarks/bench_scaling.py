"""Time and peak memory against L and K for evaluate, forms, optimize and random_search, with
fitted exponents beside the ideal ones.

Run: ``python benchmarks/bench_scaling.py [--quick]``; writes ``data/bench_scaling.csv`` (one row
per case) and ``data/bench_scaling_fit.csv`` (the exponents), and prints both with the load.

* time: best of ``--repeat`` calls (default 3) in this process; the forms cache is cleared
  before each forms, optimize and search call (they would otherwise reuse the forms);
* peak memory: one more call under ``tracemalloc`` (numpy reports its buffers to it), so it is
  the peak of the arrays the call allocates, interpreter and imports excluded;
* exponents: least squares of log(value) on log(L) (at K = 1) or log(K) (at L = 4) over the
  upper half of the sizes measured (small sizes measure call overhead, not scaling).  Ideal: the
  work and memory the problem needs with n = 8 K L coefficients: evaluate O(K L log L) time and
  O(K L) memory; forms O(n^2) (C and A block-diagonal, P dense per harmonic: K blocks of
  (n/K)^2, stored so: :mod:`gaitsearch.weak.blockdiag`); optimize and random_search O(n^3)
  time (one Cholesky factorisation certifies the optimum) and O(n^2) memory.
"""
import argparse
import os
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch.weak import forms
from gaitsearch.provenance import stamp

OUT = Path(__file__).resolve().parents[1] / "data"
LAM = 1.0

#: ideal exponents (time in L, time in K, memory in L, memory in K); module docstring
IDEAL = {"evaluate": (1, 1, 1, 1), "forms": (2, 1, 2, 2),
         "optimize": (3, 3, 2, 2), "random_search": (3, 3, 2, 2)}


def task(what, basis):
    rng = np.random.default_rng(0)
    if what == "evaluate":
        ctrl = gs.Control(basis, rng.standard_normal(basis.size))
        return lambda: gs.evaluate(ctrl, LAM)
    if what == "forms":
        return lambda: (forms._CACHE.clear(), forms.quadratic_forms(basis, LAM))
    if what == "optimize":
        return lambda: (forms._CACHE.clear(), gs.optimize(basis, LAM))
    return lambda: (forms._CACHE.clear(), gs.random_search(basis, LAM, n_samples=10))


def measure(what, basis, repeat):
    fn = task(what, basis)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return best, peak


def exponent(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = slice(len(x) // 2, None) if len(x) >= 4 else slice(None)
    return float(np.polyfit(np.log(x[keep]), np.log(y[keep]), 1)[0])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller sizes (about a minute)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if args.quick:
        Ls = {"evaluate": [1, 4, 16, 64, 256], "forms": [1, 4, 16, 64, 128],
              "optimize": [1, 4, 16, 32], "random_search": [1, 4, 16, 32]}
    else:
        Ls = {"evaluate": [1, 4, 16, 64, 256, 1000], "forms": [1, 4, 16, 64, 256, 512, 1000],
              "optimize": [1, 4, 16, 32, 64, 128], "random_search": [1, 4, 16, 32, 64, 128]}
    Ks = [1, 2, 4, 8]
    rows = []
    for what in IDEAL:
        cases = [(L, 1) for L in Ls[what]] + [(4, K) for K in Ks if K > 1]
        for L, K in cases:
            basis = gs.Basis(L=L, K=K)
            seconds, peak = measure(what, basis, args.repeat)
            rows.append(dict(what=what, L=L, K=K, n=basis.size, seconds=seconds,
                             peak_MB=peak / 2**20, load=os.getloadavg()[0]))
            print(rows[-1], flush=True)
    table = pd.DataFrame(rows)
    fits = []
    for what, (tL, tK, mL, mK) in IDEAL.items():
        byL = table[(table.what == what) & (table.K == 1)]
        byK = table[(table.what == what) & (table.L == 4)]
        fits.append(dict(what=what, time_L=exponent(byL.L, byL.seconds), ideal_time_L=tL,
                         time_K=exponent(byK.K, byK.seconds), ideal_time_K=tK,
                         memory_L=exponent(byL.L, byL.peak_MB), ideal_memory_L=mL,
                         memory_K=exponent(byK.K, byK.peak_MB), ideal_memory_K=mK,
                         largest_L=int(byL.L.max())))
    fit = pd.DataFrame(fits)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(fit.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "bench_scaling.csv", script=__file__)
    stamp(fit, OUT / "bench_scaling_fit.csv", script=__file__)


if __name__ == "__main__":
    main()
