"""Time and peak memory against L and K for evaluate, forms, optimize and random_search, with
fitted exponents beside the ideal ones.

Run: ``python benchmarks/bench_scaling.py [--quick]`` (about 10 minutes on two quiet cores,
``--quick`` about a minute); writes ``data/bench_scaling.csv`` (one row per case) and
``data/bench_scaling_fit.csv`` (the exponents), and prints both with the load.

Cases.  Every call at ``lam = 1`` with the defaults (``random_search``: 10 samples, the ascent
on the spectral forms); the L series at K = 1 (L = 1 .. 2000, n = 8 K L coefficients), the K
series (K = 1, 2, 4, 8) at ``L = K_SERIES_L``: 1000 for evaluate, 256 for the others, where
K = 1 already takes over 10 times the call at L = K = 1 and, for evaluate, over 5 times the
array route's fixed ~60 us (the compiled single-call path serves only K (2L + 1)^2 <= 2048:
:mod:`gaitsearch.weak.fd.single`), so the work is measured, not the call overhead (at L = 64
forms and random_search at K = 1 take only 4 to 5 times their L = K = 1 call).

Measurement.  Cases run in child processes: those with n < ``OWN_PROCESS_N`` in one child per
function, in increasing size, each larger case its own child, so that a case's peak and what
the allocator keeps from it do not hide the next one.  Each child first calls every function
on a small basis (compiled kernels loaded, caches built), then per case:

* ``seconds``: best of up to ``--repeat`` calls (default 3), at least two, fewer than
  ``--repeat`` when the calls so far took over ``TIME_BUDGET`` s (the large cases): a process's
  first call of a large case runs up to 2x slower than its next one at the same number of
  guest page faults (forms at L = 1000: 1.72 s then 0.85 s; L = 2000: 6.58 s then 3.25 s, 6.6e3
  minor faults each: transparent huge pages), memory being backed below the guest on its first
  touch, so a single call would compare a cold large case with warm small ones; the forms cache
  is cleared before each forms, optimize and search call (they would otherwise reuse the forms);
* ``rss_MB``: the growth of the process's resident memory during those calls: the peak
  (``VmHWM``, reset through ``/proc/self/clear_refs`` before the case) minus the resident size
  before it.  Pages, not bytes: below a few MB it measures the allocator, not the problem;
* ``traced_MB``: the peak of the arrays one more call allocates, under ``tracemalloc`` (numpy
  reports its buffers to it), for cases whose calls take under ``TRACE_LIMIT`` s (NaN above:
  the call would be repeated only for this column);
* ``necessary_MB``: the forms' own size (``nbytes`` of P and of the blocks of C_mech, C_chem,
  A), the memory that forms, optimize and random_search cannot do without.

Exponents (``exponent``): least-squares slope of log(value) on log(L) (at K = 1) or log(K) (at
``K_SERIES_L``) over the sizes whose value is at least ``DOMINATES`` = 10 times the value of the
smallest problem, L = K = 1 (the fixed cost of a call: dispatch, checks, the interpreter's
allocations; for ``rss_MB`` at least 10 times 1 MB), so that the fixed cost is at most a tenth
of what is fitted; where fewer than three sizes qualify, the three largest.  Time from
``seconds``; memory from ``rss_MB`` where at least three sizes of the series qualify (over 10
MB), else from ``traced_MB`` (evaluate: its few MB are below the pages' resolution), the fit
table says which (``memory_from``).

Ideal exponents, from what each call must do, not from what the code does (``IDEAL``):

* the problem's structure: C_mech, C_chem and A (eqs. (23), (28)) couple only the vectors of
  one (k, l), blocks of at most 8 x 8, n * 8 entries; P2 (eq. (27)) is a time average of
  products of first-order fields, in which harmonics k != k' average to zero, so P couples only
  the 8 L vectors of one harmonic: K dense blocks of (8 L)^2, 64 K L^2 entries;
* ``evaluate`` (one control, spectral): the first-order fields mode by mode, O(K L), and the
  quadratic outputs as products of fields in y, by FFT, O(K L log L): time 1 in L (the log adds
  1/ln L, 0.13 at L = 2000) and 1 in K; memory O(K L): 1 and 1;
* ``forms``: every entry of the blocks above, each a sum over O(1) modes: time and memory
  O(K L^2): 2 in L, 1 in K;
* ``optimize`` (certified global optimum): the bound is proved by a Cholesky factorisation of
  nu A + mu C - P, block-diagonal like P: K factorisations of (8 L)^3 / 3 flops, plus the forms:
  time 3 in L, 1 in K; memory the forms (the factor fits in one harmonic's block): 2 in L, 1 in
  K;
* ``random_search`` (10 samples): the forms, then 10 evaluations and a bounded number of ascent
  steps, each a product with P, O(K L^2): time 2 in L, 1 in K; memory the forms: 2 and 1.

``agreement`` names, for each fitted exponent more than ``TOLERANCE`` from its ideal, the cause
where one is known (``CAUSES``, from profiles of these calls; README).
"""
import argparse
import gc
import json
import os
import re
import resource
import subprocess
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch.weak import forms
from gaitsearch.provenance import stamp

OUT = Path(__file__).resolve().parents[1] / "data"
LAM = 1.0
#: L of the K series (K = KS), per function: where K = 1 takes at least 10 times the call at
#: L = K = 1 and the array route's fixed cost (module docstring); smaller with --quick
K_SERIES_L = {"evaluate": 1000, "forms": 256, "optimize": 256, "random_search": 256}
QUICK_K_SERIES_L = {"evaluate": 256, "forms": 64, "optimize": 64, "random_search": 64}
KS = (1, 2, 4, 8)
OWN_PROCESS_N = 4096
TIME_BUDGET = 3.0
TRACE_LIMIT = 5.0
DOMINATES = 10.0
RSS_RESOLUTION_MB = 1.0
TOLERANCE = 0.25

#: ideal exponents (time in L, time in K, memory in L, memory in K); module docstring
IDEAL = {"evaluate": (1, 1, 1, 1), "forms": (2, 1, 2, 1),
         "optimize": (3, 1, 2, 1), "random_search": (2, 1, 2, 1)}
QUANTITIES = ("time_L", "time_K", "memory_L", "memory_K")

#: known causes of a fitted exponent away from the ideal one, (function, quantity, "above" or
#: "below") -> text (profiles of these calls, README)
CAUSES = {
    ("evaluate", "time_L", "below"):
        "the compiled single-call path serves K (2L+1)^2 <= 2048 (L <= 22) in 3-17 us; above "
        "it the array route's fixed ~60 us of numpy dispatch is part of every fitted size",
    ("evaluate", "time_K", "above"):
        "the array route's ~17 complex (K, Ny) temporaries (2.2 MB at K = 2, 8.8 MB at K = 8, "
        "L = 1000) leave the 4 MiB L2 cache from K = 4: its elementwise passes then run at "
        "memory bandwidth (the same jump from L = 2000 to 4000 at K = 1)",
    ("optimize", "time_L", "below"):
        "up to L ~ 256 the O(n^2) parts (the forms, the subspace search's products with P) "
        "outweigh the one O(n^3/3) Cholesky certificate; the cubic term leads from L ~ 512",
    ("forms", "time_L", "above"):
        "P's kernel (perf_kernel.perf_block) writes (8 L)^2 entries, each 9 ns at m = 8 L = "
        "4000 and 12.7 ns at 16000 (pre-touched: the mirrored writes' TLB misses), so from "
        "L = 500 the time per entry grows",
    ("optimize", "time_K", "above"):
        "the subspace search (optimization/qcqp_blocks.py) needs more products with P_w as K "
        "grows, 88, 104, 136, 152 columns at K = 1, 2, 4, 8 (K^0.27), each 1.8, 4.8, 10.1, 19.0 "
        "ms (K^1.12), so that its "
        "products take 0.16, 0.50, 1.37, 2.88 s of optimize's 0.47, 1.05, 2.73, 5.97 s (forms "
        "cached); the subspace's Gram-Schmidt and projections grow with n times its size alike",
    ("random_search", "time_K", "above"):
        "the distinct-gait polish runs to its step cap at K >= 2 (101 Climber steps, 2630 "
        "products with the forms at L = 256, K = 2 and 4) against 18-22 steps (472-576 "
        "products) at K = 1; the time per product is linear in K",
    ("random_search", "time_L", "above"):
        "~580 products with P per call (ascent, polish; as many at L = 512 as at 1000), "
        "memory-bound once P outgrows the caches",
}

FULL = {"evaluate": [1, 4, 16, 64, 256, 1000, 2000],
        "forms": [1, 4, 16, 64, 256, 512, 1000, 2000],
        "optimize": [1, 4, 16, 64, 256, 512, 1000, 2000],
        "random_search": [1, 4, 16, 64, 256, 512, 1000, 2000]}
QUICK = {"evaluate": [1, 4, 16, 64, 256, 1000], "forms": [1, 4, 16, 64, 256, 512],
         "optimize": [1, 4, 16, 64, 256], "random_search": [1, 4, 16, 64, 256]}


# --- the child: measure cases -------------------------------------------------------------

def task(what, basis):
    """A call of ``what`` on ``basis``; it returns the forms where the call has them, else None."""
    if what == "evaluate":
        ctrl = gs.Control(basis, np.random.default_rng(0).standard_normal(basis.size))

        def call():
            gs.evaluate(ctrl, LAM)
    elif what == "forms":
        def call():
            forms._CACHE.clear()
            return forms.quadratic_forms(basis, LAM)
    elif what == "optimize":
        def call():
            forms._CACHE.clear()
            return gs.optimize(basis, LAM).forms
    elif what == "random_search":
        def call():
            forms._CACHE.clear()
            gs.random_search(basis, LAM, n_samples=10)
    else:
        raise ValueError(f"unknown function {what!r}")
    return call


def _status_kB(field):
    with open("/proc/self/status") as f:
        return int(re.search(rf"^{field}:\s+(\d+)", f.read(), re.M).group(1))


def _reset_peak():
    """Reset the peak resident size (Linux >= 4.0); False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def measure(what, L, K, repeat):
    """One case: best time, resident growth, traced peak and the forms' size (module docstring)."""
    basis = gs.Basis(L=L, K=K)
    fn = task(what, basis)
    gc.collect()
    before_max = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    before = _status_kB("VmRSS")
    reset = _reset_peak()
    times, out = [], None
    start = time.perf_counter()
    while len(times) < repeat and (len(times) < 2 or time.perf_counter() - start < TIME_BUDGET):
        out = None                       # the last call's forms are not held during the next
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    if reset:
        rss = (_status_kB("VmHWM") - before) / 1024
    else:                          # ru_maxrss (kB): only a peak above every earlier one shows
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        rss = (peak - before) / 1024 if peak > before_max else float("nan")
    necessary = (sum(M.nbytes for M in (out.P, out.C_mech, out.C_chem, out.A)) / 2**20
                 if out is not None else float("nan"))
    del out
    traced = float("nan")
    if min(times) < TRACE_LIMIT:
        tracemalloc.start()
        fn()
        traced = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    return dict(what=what, L=L, K=K, n=basis.size, seconds=min(times), calls=len(times),
                rss_MB=max(rss, 0.0), traced_MB=traced, necessary_MB=necessary,
                load=os.getloadavg()[0])


def child(what, cases, repeat):
    """Warm up every function on a small basis, then measure ``cases`` (one JSON line each)."""
    warnings.simplefilter("ignore")         # random_search's "stopped early" at 10 samples
    for w in IDEAL:
        for K in (1, 2):
            task(w, gs.Basis(L=2, K=K))()
    for L, K in cases:
        print(json.dumps(measure(what, L, K, repeat)), flush=True)


# --- the parent: cases, children, fits -----------------------------------------------------

def cases_of(Ls, k_series_L):
    """(what, [(L, K), ...]) groups: one child per group, small cases of a function together."""
    groups = []
    for what, sizes in Ls.items():
        cases = sorted({(L, 1) for L in sizes} | {(k_series_L[what], K) for K in KS},
                       key=lambda c: c[0] * c[1])
        small = [c for c in cases if 8 * c[0] * c[1] < OWN_PROCESS_N]
        groups.append((what, small))
        groups.extend((what, [c]) for c in cases if 8 * c[0] * c[1] >= OWN_PROCESS_N)
    return groups


def run_child(what, cases, repeat):
    arg = ";".join(f"{L},{K}" for L, K in cases)
    out = subprocess.run([sys.executable, __file__, "--child", what, arg, "--repeat", str(repeat)],
                         capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(f"{what} {arg} failed:\n{out.stderr[-2000:]}")
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def exponent(x, y, floor):
    """Slope of log y on log x over the points with ``y >= DOMINATES * floor`` (at least the
    three largest x); NaN where y is not positive there."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    order = np.argsort(x)
    x, y = x[order], y[order]
    keep = y >= DOMINATES * floor
    if keep.sum() < 3:
        keep = np.arange(len(x)) >= len(x) - 3
    x, y = x[keep], y[keep]
    if len(x) < 2 or not np.all(y > 0):
        return float("nan")
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def agreement(what, fitted):
    """The quantities whose fit is off its ideal by more than TOLERANCE, with their causes."""
    notes = []
    for q, ideal in zip(QUANTITIES, IDEAL[what]):
        if abs(fitted[q] - ideal) > TOLERANCE:
            side = "above" if fitted[q] > ideal else "below"
            notes.append(f"{q} {side}: {CAUSES.get((what, q, side), 'cause not known')}")
    return "; ".join(notes) or "agrees"


def memory_exponent(x, rss, traced, rss_floor, traced_floor):
    """The memory exponent and its source: from the resident growth ``rss`` where at least
    three sizes are over ``DOMINATES * rss_floor`` (pages measure the problem there), else from
    the traced peaks."""
    rss = np.asarray(rss, float)
    if np.sum(rss >= DOMINATES * rss_floor) >= 3:
        return exponent(x, rss, rss_floor), "rss"
    x, traced = np.asarray(x, float), np.asarray(traced, float)
    ok = np.isfinite(traced)
    return exponent(x[ok], traced[ok], traced_floor), "traced"


def fit_table(table, k_series_L):
    """One row per function: fitted exponents (time from seconds, memory from rss_MB or
    traced_MB: :func:`memory_exponent`) and the ideal ones, the largest case, the agreement."""
    rows = []
    for what, ideal in IDEAL.items():
        t = table[table.what == what]
        base = t[(t.L == 1) & (t.K == 1)].iloc[0]
        byL, byK = t[t.K == 1], t[t.L == k_series_L[what]]
        # the resident growth of a child's first case holds one-off allocations (31 MB for
        # optimize at L = 1), so the L = K = 1 case sets no floor for it and is not fitted
        floors = (RSS_RESOLUTION_MB, base.traced_MB)
        memL = byL[byL.L > 1]
        memory_L, source_L = memory_exponent(memL.L, memL.rss_MB, memL.traced_MB, *floors)
        memory_K, source_K = memory_exponent(byK.K, byK.rss_MB, byK.traced_MB, *floors)
        fitted = dict(time_L=exponent(byL.L, byL.seconds, base.seconds),
                      time_K=exponent(byK.K, byK.seconds, base.seconds),
                      memory_L=memory_L, memory_K=memory_K)
        row = dict(what=what)
        for q, i in zip(QUANTITIES, ideal):
            row[q], row["ideal_" + q] = fitted[q], i
        top = byL.loc[byL.L.idxmax()]
        row.update(K_series_L=k_series_L[what], memory_from=f"L: {source_L}, K: {source_K}",
                   largest_L=int(top.L),
                   largest_seconds=top.seconds, largest_rss_MB=top.rss_MB,
                   largest_necessary_MB=top.necessary_MB,
                   largest_rss_over_necessary=top.rss_MB / top.necessary_MB,
                   agreement=agreement(what, fitted))
        rows.append(row)
    return pd.DataFrame(rows)


def write(table, params):
    """Fit ``table``, print both, write both (with their provenance)."""
    fit = fit_table(table, params["K_series_L"])
    pd.set_option("display.width", 250)
    pd.set_option("display.max_colwidth", 120)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(fit.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "bench_scaling.csv", script=__file__, params=params)
    stamp(fit, OUT / "bench_scaling_fit.csv", script=__file__, params=params)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (about a minute)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--refit", action="store_true",
                    help="refit data/bench_scaling.csv (rewrites the fit and the table's stamp)")
    ap.add_argument("--child", nargs=2, metavar=("WHAT", "CASES"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    if args.refit:
        meta = json.loads((OUT / "bench_scaling.meta.json").read_text())
        write(pd.read_csv(OUT / "bench_scaling.csv"), dict(meta["params"], refit=True))
        return
    if args.child:
        what, arg = args.child
        child(what, [tuple(map(int, c.split(","))) for c in arg.split(";")], args.repeat)
        return
    start, load0 = time.perf_counter(), os.getloadavg()
    rows = []
    k_series_L = QUICK_K_SERIES_L if args.quick else K_SERIES_L
    for what, cases in cases_of(QUICK if args.quick else FULL, k_series_L):
        for row in run_child(what, cases, args.repeat):
            rows.append(row)
            print(row, flush=True)
    table = pd.DataFrame(rows)
    size = table[table.what == "forms"].set_index(["L", "K"]).necessary_MB
    search = table.what == "random_search"        # the forms it assembles and drops
    table.loc[search, "necessary_MB"] = [size.get((L, K), np.nan)
                                         for L, K in zip(table.L[search], table.K[search])]
    params = dict(quick=args.quick, repeat=args.repeat, K_series_L=k_series_L,
                  load_start=load0, load_end=os.getloadavg(),
                  seconds=round(time.perf_counter() - start))
    write(table, params)
    print(f"load (1, 5, 15 min) at the start {load0}, at the end {params['load_end']}; "
          f"{params['seconds']} s in all")


if __name__ == "__main__":
    main()
