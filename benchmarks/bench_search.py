"""Controls evaluated per second by each evaluation path of the search, and search wall times.

Run: ``GAITSEARCH_RESOLUTION=full python benchmarks/bench_search.py`` (about a minute; the
default ``quick`` resolution is a smoke run with fewer controls and 2,000-evaluation searches);
writes ``data/bench_search.csv`` (with
``bench_search.meta.json``) and prints the table.

Measured, for the paper's ansatz ``Basis()`` (8 coefficients) and ``Basis(L=6, K=2)`` (96), at
lambda = 37 on random controls mapped onto the constraint set (C2 = 1/2, amplitude <= 1):

* ``fd-grid``: the direct FD path, :func:`gaitsearch.weak.fd.batch.evaluate_batch` on one fixed grid
  ``(Nt, Ny) = (2**16, Ny)``, Ny the smallest power of two (from 256) whose largest error
  against the exact spectral evaluator over the measured controls, |FD - spectral| / amplitude
  for P2, C2_mech, C2_chem and the amplitude, is at most 1e-6 (the modal kernel's cost does not
  depend on Nt, so the time-step error is removed for free); the controls in 8 chunks on a
  ``ThreadPoolExecutor`` of 1 or 2 threads (the kernels release the GIL);
* ``fd-tol``: the same with ``tol=1e-6, max_points=2**26`` (grids doubled and
  Richardson-extrapolated until the estimate meets the tolerance: what
  ``random_search(path="fd")`` uses);
* ``forms``: the assembled spectral quadratic forms, ``x'Px``, ``x'C_mech x``, ``x'C_chem x`` and
  ``x'Ax`` for every row, through the evaluator of ``random_search(path="forms")`` (the
  compiled kernels of :mod:`gaitsearch.linalg.quad_kernels`: each block's entries of a row read
  once for all the forms of its layout), 1 thread, and 2 threads sharing the rows;
  the one-off assembly of the forms is timed separately (``setting="assembly"``);
* ``spectral``: one ``gs.evaluate`` per control, and the batched exact evaluator
  (``spectral.batch_spectra`` + ``spectral.evaluate_spectra``), per control;
* ``search``: wall time of ``random_search(Basis(), 37.0, 10_000, strategy=...)`` for each
  strategy (forms path, recheck included), and of the blind search through the FD path.

``python benchmarks/bench_search.py --forms`` prints only the forms path's throughput, as
``random_search(path="forms")`` evaluates (its evaluator: chunks of ``memory_plan`` written
into one output), for both bases against the targets of :data:`FORMS_TARGETS` (5e7 and 3e6
controls/s): on one thread in process CPU time (best of 7; the machine is shared, and CPU time
counts only this process's share), on the kernels the forms use and on the generic kernels of
:mod:`gaitsearch.linalg.blockdiag` that serve other layouts (the pair-loop small-block kernel
for the 8 x 8 blocks and the dense kernel for P's blocks, selected by setting the layout
thresholds out of reach), in one process; then in wall time on
one thread and on a ``ThreadPoolExecutor(2)`` (rows shared among the threads), interleaved,
with the load average (two threads pay only with both cores free).  Writes nothing.

Best of several repeats for each throughput.  The machine is shared: the 1-minute load average
at the start is recorded (``load_1min``); a second busy core halves the 2-thread speed-up.
"""
from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

import gaitsearch as gs
from gaitsearch.weak import fd
from gaitsearch.linalg import blockdiag
from gaitsearch.weak.spectral import solver as spectral
from gaitsearch.search.feasible import FeasibleMap
from gaitsearch.weak.forms import quadratic_forms
from gaitsearch.provenance import stamp

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
from _resolution import resolution  # noqa: E402  (the experiments' resolution switch)
from gaitsearch.search.driver import STRATEGIES, _Evaluator, memory_plan, random_search

OUT = Path(__file__).resolve().parents[1] / "data"
LAM = 37.0
TARGET = 1e-6
NT = 2**16
BASES = {"ansatz": (1, 1), "L6K2": (6, 2)}
# tol mode with a larger grid budget than the default 2**22: for a few random controls the FD
# error estimate of C2_mech stalls at round-off (reported as inf) on the default budget, and one
# such row makes the whole batch raise (see experiments/study_fd_search.py)
FD_TOL_OPTIONS = dict(tol=TARGET, max_points=2**26)


def settings(level):
    if level == "quick":
        return dict(n_fd=dict(ansatz=1000, L6K2=150), n_forms=dict(ansatz=50_000, L6K2=10_000),
                    n_single=200, repeats=2, repeats_short=3, search_n=2_000)
    # the forms and spectral rows take ~5-50 ms a call, where the shared machine's noise is
    # largest (2x between consecutive best-of-3 runs): best of 15
    return dict(n_fd=dict(ansatz=8000, L6K2=800), n_forms=dict(ansatz=400_000, L6K2=60_000),
                n_single=2000, repeats=3, repeats_short=15, search_n=10_000)


def best_of(fn, repeats):
    """(best wall time, result of the last call)."""
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def controls(basis, n, seed=0):
    """n random controls of the basis on the constraint set at LAM (feasible map)."""
    F = quadratic_forms(basis, LAM)
    fmap = FeasibleMap(F.C, F.A)
    return fmap(np.random.default_rng(seed).standard_normal((n, basis.size)))


def max_error(values, ref):
    amp = ref["amplitude"]
    return max(float(np.max(np.abs(np.asarray(values[k]) - ref[k]) / amp))
               for k in ("P2", "C2_mech", "C2_chem", "amplitude"))


def spectral_batch(basis, X):
    return spectral.evaluate_spectra(*spectral.batch_spectra(basis, X), basis.omega, LAM)


def choose_ny(basis, X, target=TARGET, ny_max=2**14):
    """Smallest power-of-two Ny (Nt = 2**16) with the largest error over X at most target."""
    ref = spectral_batch(basis, X)
    ny = 256
    while True:
        err = max_error(fd.evaluate_batch(basis, X, LAM, grid=(NT, ny)), ref)
        if err <= target or ny >= ny_max:
            return ny, err
        ny *= 2


def forms_values(basis, F, X, executor=None):
    """The forms path as ``random_search(path="forms")`` runs it: the four quadratic forms of
    every row, through the search's evaluator (chunks of :func:`memory_plan` written into one
    output; a ``ThreadPoolExecutor`` shares the rows of each chunk among its threads)."""
    _, _, chunk = memory_plan(basis, "forms", len(X), executor)
    return _Evaluator(basis, LAM, "forms", F, None, executor, chunk)(X)


def throughput_rows(cfg, executor, serial):
    rows = []
    for name, (L, K) in BASES.items():
        basis = gs.Basis(L=L, K=K)
        common = dict(measure="throughput", basis=name, size=basis.size, lam=LAM)
        # direct FD on a fixed grid adequate for ~1e-6, then tolerance mode
        X = controls(basis, cfg["n_fd"][name], seed=2)
        ny, err_sample = choose_ny(basis, X)
        ref = spectral_batch(basis, X)
        fd.evaluate_batch(basis, X[:4], LAM, grid=(NT, ny))          # compiled already; warm
        chunk = max(1, len(X) // 8)
        for method, opts in (("fd-grid", dict(grid=(NT, ny))), ("fd-tol", FD_TOL_OPTIONS)):
            for threads in (1, 2):
                # the same chunks either way (tol mode refines each chunk until all its rows
                # meet tol), on one or two worker threads
                ex = executor if threads == 2 else serial
                t, out = best_of(lambda: fd.evaluate_batch(basis, X, LAM, executor=ex,
                                                           chunk_size=chunk, **opts),
                                 cfg["repeats"])
                rows.append(dict(common, path="fd", method=method,
                                 setting=str(opts), threads=threads, n=len(X), seconds=t,
                                 controls_per_s=len(X) / t, us_per_control=1e6 * t / len(X),
                                 max_error=max_error(out, ref), grid=str(tuple(out["grid"]))))
        # forms: assembly once, then the four quadratic forms of many rows
        # a lambda not seen before (the spectral forms are cached per basis and lambda)
        t_asm, F = best_of(lambda: quadratic_forms(basis, LAM * (1 + 1e-9)), 1)
        rows.append(dict(common, path="forms", method="forms", setting="assembly", threads=1,
                         n=1, seconds=t_asm, controls_per_s=np.nan, us_per_control=np.nan,
                         max_error=np.nan, grid=str(F.grid)))
        F = quadratic_forms(basis, LAM)
        Xf = controls(basis, cfg["n_forms"][name], seed=3)
        ref_small = spectral_batch(basis, Xf[:500])
        with threadpool_limits(limits=1, user_api="blas"):
            for threads in (1, 2):
                ex = executor if threads == 2 else None
                t, out = best_of(lambda: forms_values(basis, F, Xf, ex), cfg["repeats_short"])
                rows.append(dict(common, path="forms", method="forms", setting="x'Mx, 4 forms",
                                 threads=threads, n=len(Xf), seconds=t,
                                 controls_per_s=len(Xf) / t, us_per_control=1e6 * t / len(Xf),
                                 max_error=max_error({k: v[:500] for k, v in out.items()},
                                                     ref_small), grid=str(F.grid)))
        # the exact spectral evaluator: one control at a time, and batched
        ctrl = gs.Control(basis, X[0])
        n1 = cfg["n_single"]
        t, _ = best_of(lambda: [gs.evaluate(ctrl, LAM) for _ in range(n1)], cfg["repeats_short"])
        rows.append(dict(common, path="spectral", method="gs.evaluate", setting="single",
                         threads=1, n=n1, seconds=t, controls_per_s=n1 / t,
                         us_per_control=1e6 * t / n1, max_error=0.0, grid=""))
        with threadpool_limits(limits=1, user_api="blas"):
            t, _ = best_of(lambda: spectral_batch(basis, X), cfg["repeats_short"])
        rows.append(dict(common, path="spectral", method="batch_spectra+evaluate_spectra",
                         setting="batched", threads=1, n=len(X), seconds=t,
                         controls_per_s=len(X) / t, us_per_control=1e6 * t / len(X),
                         max_error=0.0, grid=""))
        print(f"{name}: fixed grid (Nt, Ny) = ({NT}, {ny}), largest error {err_sample:.2e}",
              flush=True)
    return rows


def search_rows(cfg, executor):
    rows = []
    basis = gs.Basis()
    n = cfg["search_n"]
    runs = [(s, "forms", None) for s in (None, *STRATEGIES)]
    runs.append(("blind", "fd", FD_TOL_OPTIONS))
    for strategy, path, fd_options in runs:
        # a short run first, so that no compile or cache load is timed (a cold Numba cache
        # once put 27 s of compiling into the default strategy's row)
        random_search(basis, LAM, 200, seed=1, strategy=strategy, path=path,
                      fd_options=fd_options, executor=executor if path == "fd" else None)
        t0 = time.perf_counter()
        table = random_search(basis, LAM, n, seed=0, strategy=strategy, path=path,
                              fd_options=fd_options, executor=executor if path == "fd" else None)
        t = time.perf_counter() - t0
        rows.append(dict(measure="search", basis="ansatz", size=basis.size, lam=LAM, path=path,
                         method=f"random_search strategy={strategy}",
                         setting=str(fd_options or ""), threads=2 if path == "fd" else 1,
                         n=table.attrs["n_evaluations"], seconds=t,
                         controls_per_s=table.attrs["n_evaluations"] / t,
                         us_per_control=1e6 * t / table.attrs["n_evaluations"],
                         max_error=table.attrs.get("recheck_max_error", np.nan),
                         grid="", best_P2=float(table.P2.iloc[0])))
    return rows


FORMS_TARGETS = {"ansatz": 5e7, "L6K2": 3e6}


def cpu_rate(fn, n, repeats=7):
    """Best controls per CPU second of this process over ``repeats`` calls."""
    fn()
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return n / best


def wall_rates(fns, n, rounds=7):
    """Best controls per wall second of each of ``fns`` (a dict), calls interleaved."""
    for fn in fns.values():
        fn()
    best = dict.fromkeys(fns, np.inf)
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return {k: n / t for k, t in best.items()}


def forms_report():
    """The forms path's throughput (module docstring): current and generic kernels in CPU time
    on one thread, and the current one in wall time on one and two threads."""
    routes = {"current": {}, "generic": dict(UNROLLED=-1, GEMM_MIN=10**9, CROSS_MIN=10**9)}
    saved = {k: getattr(blockdiag, k) for k in routes["generic"]}
    rates = {}
    load = os.getloadavg()[0]
    with threadpool_limits(limits=1, user_api="blas"), ThreadPoolExecutor(2) as pool:
        for name, (L, K) in BASES.items():
            basis = gs.Basis(L=L, K=K)
            X = controls(basis, 200_000 if name == "ansatz" else 30_000, seed=3)
            F = quadratic_forms(basis, LAM)
            for route, patch in routes.items():
                F.P.__dict__.pop("_plans", None)            # plans are built per route
                for k, v in {**saved, **patch}.items():
                    setattr(blockdiag, k, v)
                rates[name, route] = cpu_rate(lambda: forms_values(basis, F, X), len(X))
                values = forms_values(basis, F, X[:500])
                err = max_error(values, spectral_batch(basis, X[:500]))
                print(f"forms {name:6s} ({basis.size:3d} coefficients) {route:8s}: "
                      f"{rates[name, route]:.3g} controls/CPU-s, 1 thread "
                      f"(target {FORMS_TARGETS[name]:.0e}), largest error vs spectral {err:.1e}",
                      flush=True)
            F.P.__dict__.pop("_plans", None)
            for k, v in saved.items():
                setattr(blockdiag, k, v)
            print(f"forms {name}: current / generic = "
                  f"{rates[name, 'current'] / rates[name, 'generic']:.2f}x")
            wall = wall_rates({1: lambda: forms_values(basis, F, X),
                               2: lambda: forms_values(basis, F, X, pool)}, len(X))
            print(f"forms {name}: {wall[1]:.3g} controls/s on 1 thread, {wall[2]:.3g} on 2 "
                  f"threads (wall time; {wall[2] / wall[1]:.2f}x)", flush=True)
    print(f"(1-minute load average: {load:.2f} at the start, {os.getloadavg()[0]:.2f} at the "
          f"end, on {os.cpu_count()} cores: the 2-thread rate needs both cores free)")


def main():
    if "--forms" in sys.argv[1:]:
        forms_report()
        return
    level = resolution()
    cfg = settings(level)
    load = os.getloadavg()[0]
    with ThreadPoolExecutor(max_workers=2) as executor, \
            ThreadPoolExecutor(max_workers=1) as serial:
        rows = throughput_rows(cfg, executor, serial) + search_rows(cfg, executor)
    table = pd.DataFrame(rows)
    table["load_1min"] = load
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "bench_search.csv", script=__file__,
          params=dict(level=level, lam=LAM, target=TARGET, Nt=NT, bases=BASES, **cfg,
                      cpu_count=os.cpu_count(), load_1min=load))
    show = table[["measure", "basis", "size", "path", "method", "threads", "n",
                  "controls_per_s", "us_per_control", "max_error", "grid", "seconds"]]
    with pd.option_context("display.width", 200, "display.max_colwidth", 40):
        print(show.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(f"(1-minute load average at the start: {load:.2f} on {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
