"""Time of one ``gs.evaluate`` call after warm-up: the single-call path against the array routes.

Run: ``python benchmarks/bench_single.py`` (about a minute); prints the tables and writes
``data/bench_single.csv`` (the evaluations) and ``data/bench_single_search.csv`` (the
constructor, the QCQP and the search).

For random controls of small bases at lambda = 37, the best per-call time over repeats of

* ``gs.evaluate(ctrl, lam)`` (spectral) and ``gs.evaluate(ctrl, lam, method="fd", tol=1e-6)``:
  the compiled single-call path of :mod:`gaitsearch.weak.fd.single` where the basis is small
  (``single.small``), else the array routes;
* the array routes (which serve large bases and give fields), in the same process, alternating
  with the single-call path
  (the machine is shared: the ratios mean more than the absolute times):
  :func:`gaitsearch.weak.evaluation._spectral_route` and :func:`gaitsearch.weak.fd.solver.evaluate_fd`;
* the cost of building an :class:`Evaluation` by its dataclass constructor and by
  :func:`gaitsearch.weak.fd.single.evaluation`;
* the search: the wall time of the default ``random_search(Basis(), lam, 10_000)`` (best of
  3, after a warm-up run at that lambda: forms cached, kernels loaded), and per solve the
  compiled small QCQP (:mod:`gaitsearch.optimization.qcqp_kernels`) against the Python solver
  (``qcqp.SMALL_N = 0``) on 6 x 6 problems like the search's (the ansatz' forms at lambda =
  37 restricted to random A-orthonormal 6-dimensional subspaces).

Wall and CPU time (``time.process_time``: close to the wall time of an idle machine, since
everything timed runs on one thread) are printed, and the 1-minute load average beside them
(the machine has 2 cores).
"""
from __future__ import annotations

import os
import time
import timeit
from pathlib import Path

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch.checks import finite_outputs
from gaitsearch.optimization import qcqp
from gaitsearch.optimization.qcqp import solve_qcqp
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.weak import evaluation
from gaitsearch.weak import fd
from gaitsearch.weak.fd import single
from gaitsearch.weak.forms import quadratic_forms
from gaitsearch.weak.result import Evaluation
from gaitsearch.provenance import stamp

DATA = Path(__file__).resolve().parents[1] / "data"
LAM = 37.0
BASES = [(1, 1), (2, 2), (4, 2), (8, 2), (16, 2)]


def best(fn, number, rounds=7):
    """Best wall time per call over ``rounds`` runs of ``number`` calls."""
    return min(timeit.repeat(fn, number=number, repeat=rounds)) / number


def best_cpu(fn, number, rounds=7):
    """Best (wall, CPU) time per call: the CPU time of this process (``time.process_time``)
    leaves out the waits for a core on a loaded machine (everything here runs on one thread),
    so it is close to the wall time on an idle one."""
    wall, cpu = np.inf, np.inf
    for _ in range(rounds):
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(number):
            fn()
        wall = min(wall, (time.perf_counter() - w0) / number)
        cpu = min(cpu, (time.process_time() - c0) / number)
    return wall, cpu


def old_spectral(ctrl, lam):
    return finite_outputs(evaluation._spectral_route(ctrl, lam), ctrl, lam)


def old_fd(ctrl, lam):
    return finite_outputs(fd.evaluate_fd(ctrl, lam, tol=1e-6), ctrl, lam)


def rows():
    rng = np.random.default_rng(0)
    out = []
    for L, K in BASES:
        basis = gs.Basis(L=L, K=K)
        ctrl = gs.Control(basis, rng.standard_normal(basis.size))
        cases = (("spectral", lambda: gs.evaluate(ctrl, LAM), lambda: old_spectral(ctrl, LAM)),
                 ("fd tol=1e-6", lambda: gs.evaluate(ctrl, LAM, method="fd", tol=1e-6),
                  lambda: old_fd(ctrl, LAM)))
        for name, new, old in cases:
            new(), old()                                   # warm-up (compiles or loads)
            n = 2000 if name == "spectral" else 400
            t_new, t_old = (np.inf, np.inf), (np.inf, np.inf)
            for _ in range(3):                             # alternate: same load for both
                t_new = np.minimum(t_new, best_cpu(new, n))
                t_old = np.minimum(t_old, best_cpu(old, max(n // 10, 20)))
            out.append(dict(L=L, K=K, size=basis.size, method=name,
                            single_call=single.small(basis), new_us=1e6 * t_new[0],
                            new_cpu_us=1e6 * t_new[1], array_route_us=1e6 * t_old[0],
                            array_route_cpu_us=1e6 * t_old[1], speedup=t_old[0] / t_new[0],
                            load_1min=os.getloadavg()[0]))
    return out


def construction_rows():
    kw = dict(P2=1.0, C2_mech=1.0, C2_chem=1.0, amplitude=1.0, lam=LAM, method="fd",
              grid=(8, 8), error_estimate=0.0, control=None, _fields=None)
    args = tuple(kw.values())
    return [dict(what="Evaluation(...) (dataclass constructor)",
                 seconds=best(lambda: Evaluation(**kw), 20000)),
            dict(what="single.evaluation(...)",
                 seconds=best(lambda: single.evaluation(*args), 20000))]


def search_rows():
    out = []
    for lam in (0.0, 1.0, 37.0, 1e4):
        gs.random_search(gs.Basis(), lam, 10_000)               # warm-up: forms, kernels
        wall, cpu = best_cpu(lambda: gs.random_search(gs.Basis(), lam, 10_000), 1, rounds=3)
        out.append(dict(what=f"random_search(Basis(), {lam:g}, 10_000)", seconds=wall,
                        cpu_seconds=cpu, load_1min=os.getloadavg()[0]))
    return out


def restricted_problems(n_problems=200, dim=6, seed=0):
    """The ansatz' forms at lambda = 37 on random A-orthonormal subspaces of dimension dim."""
    F = quadratic_forms(gs.Basis(), LAM)
    Lt_inv = np.linalg.inv(np.linalg.cholesky(F.A).T)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_problems):
        Q = Lt_inv @ np.linalg.qr(rng.standard_normal((F.A.shape[0], dim)))[0]
        out.append(tuple(Q.T @ M @ Q for M in (F.P, F.C, F.A)))
    return out


@single_threaded_blas
def qcqp_rows():
    problems = restricted_problems()
    small = lambda: [solve_qcqp(P, C, A, 0.5, 1.0) for P, C, A in problems]  # noqa: E731

    def dense():
        old, qcqp.SMALL_N = qcqp.SMALL_N, 0
        try:
            return small()
        finally:
            qcqp.SMALL_N = old
    small(), dense()
    t_small, t_dense = (np.inf, np.inf), (np.inf, np.inf)
    for _ in range(3):
        t_small = np.minimum(t_small, np.array(best_cpu(small, 1, rounds=3)) / len(problems))
        t_dense = np.minimum(t_dense, np.array(best_cpu(dense, 1, rounds=1)) / len(problems))
    load = os.getloadavg()[0]
    return [dict(what="solve_qcqp 6x6, compiled", seconds=t_small[0], cpu_seconds=t_small[1],
                 load_1min=load),
            dict(what="solve_qcqp 6x6, Python (SMALL_N = 0)", seconds=t_dense[0],
                 cpu_seconds=t_dense[1], load_1min=load)]


def main():
    load = os.getloadavg()[0]
    table = pd.DataFrame(rows())
    other = pd.DataFrame(construction_rows() + qcqp_rows() + search_rows())
    with pd.option_context("display.width", 160):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        print(other.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(f"(1-minute load average: {load:.2f} at the start, {os.getloadavg()[0]:.2f} at the "
          f"end, on {os.cpu_count()} cores)")
    params = dict(lam=LAM, load_1min=load, cpu_count=os.cpu_count())
    stamp(table, DATA / "bench_single.csv", script=__file__, params=params, seeds=0)
    stamp(other, DATA / "bench_single_search.csv", script=__file__, params=params, seeds=0)


if __name__ == "__main__":
    main()
