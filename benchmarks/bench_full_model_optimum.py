"""How the full-model optimiser's cost scales with the number of coordinates and the amplitude.

Space (``study`` = "dimension"): for the SegmentBasis of degree p = 4, 6, 8, 10 on the default
graded mesh at lambda = 1e4 (n = 142 to 430 whitened coordinates; the space of p = 6 contains
the continuum optimum, the others start from its projection) and one lambda = 1e6 case, one
call of :func:`gaitsearch.full_model.optimize` at eps = 1.  Amplitude (``study`` =
"amplitude"): on the space of the finite-amplitude study
(:func:`gaitsearch.full_model.continuum_basis`) at lambda = 1e4 and 1e6, eps = 1, 2, 2.8, 4.
Each on the default grid, with the CPU time split into the full-model solves
(``periodic_state``: the trial points' and the Hessian products'), the adjoint gradients
(``solution_gradient``) and the rest (trust-constr's SQP steps, the coordinates' map, the
pull-back of the gradients, the start).  Per iteration the model's part does not grow with n
(the solve and the adjoint do not see n; the gradient's contraction with the synthesis is O(n
Ny)), and the rest is O(n^2) per CG iteration.

Writes ``bench_full_model_optimum.csv`` (one row per case: n, iterations, trial solves
(``evaluations``), Hessian products (``curvature_solves``), gradients, CPU seconds of each part,
per iteration, the KKT residual) to the output folder
(results/ by default, data/ with ``--write-data``).  Run: ``python
benchmarks/bench_full_model_optimum.py [--quick] [--write-data]``; CPU time (process time),
one process, single-threaded BLAS.
"""
import argparse
import os
import platform
import sys
import time
from pathlib import Path

import pandas as pd

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.provenance import output_dir, stamp

import gaitsearch.full_model.optimize  # noqa: F401  (the modules, for their timers)
import gaitsearch.full_model.sqp  # noqa: F401

#: the optimiser's modules: the result and its start (optimize), the iteration (sqp)
MODULES = [sys.modules["gaitsearch.full_model.optimize"], sys.modules["gaitsearch.full_model.sqp"]]
CASES = [(1e4, 4), (1e4, 6), (1e4, 8), (1e4, 10), (1e6, 6)]
AMPLITUDES = [(1e4, 1.0), (1e4, 2.0), (1e4, 2.8), (1e4, 4.0), (1e6, 1.0), (1e6, 2.0),
              (1e6, 2.8), (1e6, 4.0)]
QUICK = [(1e4, 4), (1e4, 6)]
EPS = 1.0


class Timer:
    """Wraps a function where the optimiser's modules call it, summing its CPU time and calls."""

    def __init__(self, name):
        self.name, self.seconds, self.calls = name, 0.0, 0
        self.modules = [m for m in MODULES if hasattr(m, name)]
        self.fn = getattr(self.modules[0], name)

        def wrapped(*args, **kwargs):
            t = time.process_time()
            try:
                return self.fn(*args, **kwargs)
            finally:
                self.seconds += time.process_time() - t
                self.calls += 1
        for m in self.modules:
            setattr(m, name, wrapped)

    def restore(self):
        for m in self.modules:
            setattr(m, self.name, self.fn)


def run(lam, basis, eps, study):
    fm.optimize(basis, lam, 0.05)                     # compile, caches of forms and mesh
    timers = [Timer("periodic_state"), Timer("solution_gradient")]
    t = time.process_time()
    try:
        g = fm.optimize(basis, lam, eps)
    finally:
        for tm in timers:
            tm.restore()
    total = time.process_time() - t
    solve, grad = timers
    rest = total - solve.seconds - grad.seconds
    it = max(g.iterations, 1)
    return dict(study=study, lam=lam, p=basis.p, n=g.dimension, eps=eps, success=g.success,
                kkt_residual=g.kkt_residual, iterations=g.iterations,
                evaluations=g.evaluations, curvature_solves=g.curvature_solves,
                solves=solve.calls,
                gradients=grad.calls, cpu_total_s=total, cpu_solves_s=solve.seconds,
                cpu_gradients_s=grad.seconds, cpu_rest_s=rest,
                per_iteration_model_s=(solve.seconds + grad.seconds) / it,
                per_iteration_rest_s=rest / it, gain=g.gain, V_eps2=g.mean_V / eps**2,
                degree=g.solution.mesh.p, Nt=g.solution.grid[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two cases only")
    ap.add_argument("--write-data", action="store_true", help="write into data/")
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    load_before = [round(v, 1) for v in os.getloadavg()]
    rows = []
    cases = [(lam, gs.SegmentBasis(p=p), EPS, "dimension")
             for lam, p in (QUICK if args.quick else CASES)]
    if not args.quick:
        cases += [(lam, fm.continuum_basis(lam), eps, "amplitude") for lam, eps in AMPLITUDES]
    for lam, basis, eps, study in cases:
        rows.append(run(lam, basis, eps, study))
        r = rows[-1]
        print(f"lambda = {lam:g}, eps = {eps:g}, p = {basis.p}, n = {r['n']}: "
              f"{r['iterations']} iterations, {r['evaluations']} + {r['curvature_solves']} "
              f"solves, KKT {r['kkt_residual']:.2g}, "
              f"{r['cpu_total_s']:.1f} s CPU (solves {r['cpu_solves_s']:.1f}, gradients "
              f"{r['cpu_gradients_s']:.1f}, rest {r['cpu_rest_s']:.1f}); per iteration "
              f"{r['per_iteration_model_s'] * 1e3:.0f} ms model, "
              f"{r['per_iteration_rest_s'] * 1e3:.0f} ms rest", flush=True)
    out = (Path(__file__).resolve().parents[1] / "data") if args.write_data else output_dir()
    out.mkdir(exist_ok=True)
    path = stamp(pd.DataFrame(rows), out / "bench_full_model_optimum.csv", script=__file__,
                 params=dict(cases=QUICK if args.quick else CASES, eps=EPS,
                             amplitudes=[] if args.quick else AMPLITUDES,
                             machine=f"{platform.processor() or platform.machine()}, "
                                     f"{os.cpu_count()} cores, shared",
                             timing="process time, one process, single-threaded BLAS",
                             load_average=dict(before=load_before, after=[
                                 round(v, 1) for v in os.getloadavg()])))
    print("wrote", path)


if __name__ == "__main__":
    main()
