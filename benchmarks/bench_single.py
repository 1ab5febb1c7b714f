"""Time of one ``gs.evaluate`` call after warm-up: the single-call path against the array routes.

Run: ``python benchmarks/bench_single.py`` (about 20 s; prints the table, writes nothing).

For random controls of small bases at lambda = 37, the best per-call time over repeats of

* ``gs.evaluate(ctrl, lam)`` (spectral) and ``gs.evaluate(ctrl, lam, method="fd", tol=1e-6)``:
  the compiled single-call path of :mod:`gaitsearch.weak.single` where the basis is small
  (``single.small``), else the array routes;
* the array routes they replace, in the same process, alternating with the new path
  (the machine is shared: the ratios mean more than the absolute times):
  :func:`gaitsearch.weak.evaluation._spectral_route` and :func:`gaitsearch.weak.fd.evaluate_fd`;
* the cost of building an :class:`Evaluation` by its dataclass constructor and by
  :func:`gaitsearch.weak.single.evaluation`.

The 1-minute load average is printed beside the numbers (the machine has 2 cores).
"""
from __future__ import annotations

import os
import timeit

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch.checks import finite_outputs
from gaitsearch.weak import evaluation, fd, single
from gaitsearch.weak.result import Evaluation

LAM = 37.0
BASES = [(1, 1), (2, 2), (4, 2), (8, 2), (16, 2)]


def best(fn, number, rounds=7):
    return min(timeit.repeat(fn, number=number, repeat=rounds)) / number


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
            t_new, t_old = np.inf, np.inf
            for _ in range(3):                             # alternate: same load for both
                t_new = min(t_new, best(new, n))
                t_old = min(t_old, best(old, max(n // 10, 20)))
            out.append(dict(L=L, K=K, size=basis.size, method=name,
                            single_call=single.small(basis), new_us=1e6 * t_new,
                            array_route_us=1e6 * t_old, speedup=t_old / t_new,
                            load_1min=os.getloadavg()[0]))
    return out


def construction_rows():
    kw = dict(P2=1.0, C2_mech=1.0, C2_chem=1.0, amplitude=1.0, lam=LAM, method="fd",
              grid=(8, 8), error_estimate=0.0, control=None, _fields=None)
    args = tuple(kw.values())
    return [dict(method="Evaluation(...)", new_us=1e6 * best(lambda: Evaluation(**kw), 20000)),
            dict(method="single.evaluation(...)",
                 new_us=1e6 * best(lambda: single.evaluation(*args), 20000))]


def main():
    load = os.getloadavg()[0]
    table = pd.DataFrame(rows())
    with pd.option_context("display.width", 160):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        print(pd.DataFrame(construction_rows()).to_string(index=False,
                                                           float_format=lambda v: f"{v:.3g}"))
    print(f"(1-minute load average: {load:.2f} at the start, {os.getloadavg()[0]:.2f} at the "
          f"end, on {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
