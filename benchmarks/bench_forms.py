"""The block-diagonal forms against the machine: optimize against the dense-eigensolver floor,
and peak memory against the forms' necessary size.

Run: ``python benchmarks/bench_forms.py [--floor-L 64 256] [--memory-L 2000] [--forms-L 1000]
[--skip-memory]`` (about 10 minutes with the defaults on two busy cores); prints the rows and
writes ``data/bench_forms.csv`` (one row per case, ``case`` = floor, forms or memory).

* **floor**: in this process, ``gs.optimize(Basis(L), 1.0)`` (forms included, the forms cache
  cleared first) and its QCQP alone (:func:`gaitsearch.optimization.qcqp.solve_qcqp` on the
  forms), against one dense symmetric eigensolve ``scipy.linalg.eigh`` of an n x n real matrix
  (the whitened P), one BLAS thread for all; best of 3, interleaved, so the ratios share the
  load (the 1-minute load average is printed);
* **forms**: wall time of the spectral forms at ``--forms-L`` (one subprocess);
* **memory**: one subprocess per case (``optimize`` and a 10-sample ``random_search`` at
  ``--memory-L``, K = 1, lam = 1): peak resident memory (``ru_maxrss``, the interpreter
  included) against the forms' necessary size, dense P plus the blocks of C_mech, C_chem, A
  (``nbytes`` of the forms), and the same process's RSS after the imports.
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

import pandas as pd

import gaitsearch as gs
from gaitsearch.optimization.qcqp import solve_qcqp
from gaitsearch.provenance import stamp
from gaitsearch.weak import forms

OUT = Path(__file__).resolve().parents[1] / "data" / "bench_forms.csv"

CHILD = r"""
import json, resource, sys, time
import gaitsearch as gs
from gaitsearch.weak.forms import quadratic_forms
L, what = int(sys.argv[1]), sys.argv[2]
basis = gs.Basis(L=L)
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
if what == "optimize":
    F = gs.optimize(basis, 1.0).forms
elif what == "random_search":
    table = gs.random_search(basis, 1.0, 10, seed=0)
    F = quadratic_forms(basis, 1.0)
else:
    F = quadratic_forms(basis, 1.0)
seconds = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
need = sum(M.nbytes for M in (F.P, F.C_mech, F.C_chem, F.A))
print(json.dumps(dict(L=L, n=basis.size, what=what, seconds=seconds, peak_GB=peak / 2**20,
                      after_imports_GB=base / 2**20, necessary_GB=need / 2**30,
                      ratio=peak * 1024 / need)))
"""


def child(L, what):
    env = dict(os.environ, GAITSEARCH_MEMORY_BUDGET=os.environ.get("GAITSEARCH_MEMORY_BUDGET",
                                                                   ""))
    out = subprocess.run([sys.executable, "-c", CHILD, str(L), what], env=env,
                         capture_output=True, text=True)
    if out.returncode:
        return dict(L=L, what=what, error=out.stderr.strip().splitlines()[-1:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def best_of(fn, repeats=3):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def floor_rows(Ls):
    rows = []
    with threadpool_limits(limits=1, user_api="blas"):
        for L in Ls:
            basis = gs.Basis(L=L)
            F = forms.quadratic_forms(basis, 1.0)
            M = np.asarray(F.P)

            def optimize():
                forms._CACHE.clear()
                gs.optimize(basis, 1.0)

            times = dict(eigh=[], optimize=[], qcqp=[])
            for _ in range(3):                       # interleaved: the three share the load
                times["eigh"].append(best_of(lambda: sla.eigh(M), 1))
                times["optimize"].append(best_of(optimize, 1))
                times["qcqp"].append(best_of(lambda: solve_qcqp(F.P, F.C, F.A, 0.5, 1.0), 1))
            t = {k: min(v) for k, v in times.items()}
            rows.append(dict(case="floor", L=L, n=basis.size, eigh_s=t["eigh"],
                             optimize_s=t["optimize"], qcqp_s=t["qcqp"],
                             optimize_over_eigh=t["optimize"] / t["eigh"],
                             qcqp_over_eigh=t["qcqp"] / t["eigh"]))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--floor-L", type=int, nargs="*", default=[64, 256])
    ap.add_argument("--forms-L", type=int, nargs="*", default=[1000])
    ap.add_argument("--memory-L", type=int, nargs="*", default=[2000])
    ap.add_argument("--skip-memory", action="store_true")
    args = ap.parse_args(argv)
    load = os.getloadavg()
    print(f"load (1, 5, 15 min): {load}")
    rows = floor_rows(args.floor_L)
    for row in rows:
        print(json.dumps(row))
    for L in args.forms_L:
        rows.append(dict(case="forms", **child(L, "forms")))
        print(json.dumps(rows[-1]))
    if not args.skip_memory:
        for L in args.memory_L:
            for what in ("optimize", "random_search"):
                rows.append(dict(case="memory", **child(L, what)))
                print(json.dumps(rows[-1]))
    print(f"load at the end: {os.getloadavg()}")
    stamp(pd.DataFrame(rows), OUT, script=__file__,
          params=dict(vars(args), load=list(load), cpu_count=os.cpu_count()))


if __name__ == "__main__":
    main()
