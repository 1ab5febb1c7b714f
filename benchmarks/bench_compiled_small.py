"""The compiled small-size routes against the general Python routes beside them: where each is
the faster one.

Run: ``python benchmarks/bench_compiled_small.py [--quick]`` (a few minutes; ``--quick``
fewer sizes, written into :func:`gaitsearch.provenance.output_dir`, ``results/``); prints the
tables and writes ``data/bench_compiled_small.csv`` (the Performance page's table).

Two pairs, each timed in process CPU time (best of 3 rounds of repeated calls, the two routes
alternating in one process, BLAS on one thread):

* the certified QCQP on the spectral forms of ``Basis(L, K)`` at lambda = 1 (C2 = 1/2,
  amplitude <= 1): the compiled solver (:mod:`gaitsearch.optimization.qcqp_kernels`, what
  ``solve_qcqp`` uses for n <= ``qcqp.SMALL_N``) against the Python dense solver
  (``qcqp._solve_dense``), with the difference of their optima and both certificate gaps;
* the search's ascent: ``random_search(Basis(L, K), 5.0, 4000)`` with the starts compiled
  (:mod:`gaitsearch.search.ascent_kernels`, bases up to ``strategies.COMPILED_ASCENT_MAX``
  coefficients) and by :class:`gaitsearch.search.strategies.Climber` (forced by
  ``COMPILED_ASCENT_MAX = 0``), with both best P2.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

import gaitsearch as gs
from gaitsearch.optimization import qcqp
from gaitsearch.provenance import output_dir, stamp
from gaitsearch.search import strategies
from gaitsearch.weak.forms import quadratic_forms

QCQP_BASES = [(1, 1), (2, 1), (3, 1), (4, 1), (6, 1), (8, 1), (6, 2), (8, 2), (12, 2), (15, 2)]
ASCENT_BASES = [(1, 1), (3, 1), (6, 2), (8, 4)]
DATA = Path(__file__).resolve().parents[1] / "data"


def cpu(fn, repeats, rounds=3):
    """Best CPU seconds per call of ``fn`` over ``rounds`` rounds of ``repeats`` calls."""
    best = np.inf
    for _ in range(rounds):
        t0 = time.process_time()
        for _ in range(repeats):
            fn()
        best = min(best, (time.process_time() - t0) / repeats)
    return best


def qcqp_rows(bases):
    rows = []
    saved, qcqp.SMALL_N = qcqp.SMALL_N, 10**9          # the compiled solver at every n
    try:
        for L, K in bases:
            F = quadratic_forms(gs.Basis(L=L, K=K), 1.0)
            P, C, A = (np.array(np.asarray(M), order="C") for M in (F.P, F.C, F.A))
            args = (P, C, A, 0.5, 1.0, qcqp.FEASIBILITY_TOL, 1e-15, 200)
            compiled, python = (lambda: qcqp._solve_small(*args)), (lambda: qcqp._solve_dense(*args))
            a, b = compiled(), python()
            repeats = max(1, 400 // P.shape[0])
            t_c, t_p = np.inf, np.inf
            for _ in range(2):                               # alternate the two routes
                t_c, t_p = min(t_c, cpu(compiled, repeats)), min(t_p, cpu(python, repeats))
            rows.append(dict(pair="qcqp", n=P.shape[0], compiled_ms=1e3 * t_c,
                             python_ms=1e3 * t_p, python_over_compiled=t_p / t_c,
                             value_difference=abs(a.value - b.value), gap_compiled=a.gap,
                             gap_python=b.gap))
            print(rows[-1], flush=True)
    finally:
        qcqp.SMALL_N = saved
    return rows


def ascent_rows(bases):
    rows = []
    saved = strategies.COMPILED_ASCENT_MAX
    for L, K in bases:
        basis = gs.Basis(L=L, K=K)

        def run():
            return gs.random_search(basis, 5.0, 4000, seed=1, recheck=False)

        try:
            run()
            t_c, best_c = cpu(run, 1), run()["P2"][0]
            strategies.COMPILED_ASCENT_MAX = 0
            run()
            t_p, best_p = cpu(run, 1), run()["P2"][0]
        finally:
            strategies.COMPILED_ASCENT_MAX = saved
        rows.append(dict(pair="ascent", n=basis.size, compiled_ms=1e3 * t_c,
                         python_ms=1e3 * t_p, python_over_compiled=t_p / t_c,
                         value_difference=abs(best_c - best_p)))
        print(rows[-1], flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer sizes")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0]
    qb, ab = (QCQP_BASES[::3], ASCENT_BASES[:2]) if args.quick else (QCQP_BASES, ASCENT_BASES)
    with threadpool_limits(limits=1, user_api="blas"):
        table = pd.DataFrame(qcqp_rows(qb) + ascent_rows(ab))
    table["load_1min"] = load
    out = output_dir() if args.quick else DATA
    out.mkdir(parents=True, exist_ok=True)
    stamp(table, out / "bench_compiled_small.csv", script=__file__,
          params=dict(quick=args.quick, cpu_count=os.cpu_count(), load_1min=load))
    with pd.option_context("display.width", 200):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return table


if __name__ == "__main__":
    main()
