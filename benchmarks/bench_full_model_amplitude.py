"""The full model at large amplitude: what a solve costs along an eps ladder, with each
preconditioner.

Gait: the continuum optimum ``gs.continuum_optimum(lam).control`` at lambda = 1e4 (edge layers
of width 1e-2), driven at eps = 0.05 ... 6.4 (ratio 2^(1/2), the ladder of
``experiments/full_model_lambda.py`` at its quick resolution): the density's range grows from
0.97 .. 1.03 to 0.21 .. 460.  Each rung is started from the one below (``start=``), at
``tol`` = 1e-4 (the default) and 1e-5.

Preconditioners, alternated rung by rung in one process (CPU time, ``time.process_time``, best
of 2, BLAS single-threaded):

* **default**: what :meth:`gaitsearch.full_model.newton.SpaceTime.factor` picks, the periodic
  implicit-Euler sweep (:mod:`gaitsearch.full_model.sweep`) where the density's log range
  exceeds 1.5 (from eps ~ 1.6 here), else the time-averaged Jacobian;
* **default, factored every iteration**: the same preconditioner factored afresh at every
  Newton iteration (``newton.REUSE = False``), against the default's factorisation kept while
  it serves (:mod:`gaitsearch.full_model.newton`): what keeping it saves;
* **averaged only**: the time-averaged Jacobian (:mod:`gaitsearch.full_model.precondition`)
  at every rung, up to the first rung that takes over ``AVERAGED_LIMIT`` s (beyond, GMRES
  needs hundreds of iterations per Newton step and the higher rungs are left out).

Recorded per rung: CPU time, Newton and GMRES iterations and factorisations (all levels), the
levels solved, the elements and
the returned (Nt, degree), the error estimate, ``rho_min``, ``rho_max`` and ``<V>/eps^2``.

Run: ``python benchmarks/bench_full_model_amplitude.py`` (a few minutes on one core); writes
``data/bench_full_model_amplitude.csv`` with its ``.meta.json`` record.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import pandas as pd
from threadpoolctl import threadpool_limits

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model import newton
from gaitsearch.provenance import stamp

OUT = Path(__file__).resolve().parents[1] / "data" / "bench_full_model_amplitude.csv"
LAM = 1e4
EPS0, RATIO, EPS_TOP = 0.05, 2 ** 0.5, 6.4
TOLS = (1e-4, 1e-5)
REPEATS = 2
AVERAGED_LIMIT = 5.0


def ladder():
    n = int(round(math.log(EPS_TOP / EPS0) / math.log(RATIO)))
    return [EPS0 * RATIO**k for k in range(n + 1)]


def timed(ctrl, eps, tol, start):
    best, sol = math.inf, None
    for _ in range(REPEATS):
        t = time.process_time()
        sol = fm.periodic_state(ctrl, LAM, eps, tol=tol, start=start, rho_floor=1e-3,
                                rho_ceiling=1e3)
        best = min(best, time.process_time() - t)
    return best, sol


def main():
    ctrl = gs.continuum_optimum(LAM).control
    rows = []
    for tol in TOLS:
        prev = {"default": None, "default, factored every iteration": None,
                "averaged only": None}
        for eps in ladder():
            for method in prev:
                if method == "averaged only" and prev[method] == "gave up":
                    continue
                saved = newton.SWEEP_LOG_RANGE, newton.REUSE
                if method == "averaged only":
                    newton.SWEEP_LOG_RANGE = math.inf
                newton.REUSE = method != "default, factored every iteration"
                try:
                    cpu, sol = timed(ctrl, eps, tol, prev[method])
                except fm.FullModelError as exc:
                    print(f"tol {tol:g} eps {eps:6.3f} {method}: {type(exc).__name__}")
                    prev[method] = "gave up"
                    continue
                finally:
                    newton.SWEEP_LOG_RANGE, newton.REUSE = saved
                prev[method] = sol
                if method == "averaged only" and cpu > AVERAGED_LIMIT:
                    prev[method] = "gave up"
                rows.append(dict(lam=LAM, eps=eps, tol=tol, preconditioner=method, cpu_s=cpu,
                                 newton_iterations=sol.iterations,
                                 gmres_iterations=sol.gmres_iterations,
                                 factorizations=sol.factorizations,
                                 levels=len(sol.levels), Nt=sol.grid[0], degree=sol.mesh.p,
                                 elements=sol.mesh.E,
                                 error_estimate=sol.error_estimate, rho_min=sol.rho_min,
                                 rho_max=sol.rho_max, V_over_eps2=sol.P2_estimate))
                print(f"tol {tol:g} eps {eps:6.3f} {method:14s}: {cpu:7.3f} s, Newton "
                      f"{sol.iterations}, GMRES {sol.gmres_iterations}, factorisations "
                      f"{sol.factorizations}, {sol.grid[0]} x {sol.mesh.p} on {sol.mesh.E} "
                      f"elements, rho {sol.rho_min:.3g} .. {sol.rho_max:.3g}", flush=True)
    stamp(pd.DataFrame(rows), OUT, script=__file__,
          params=dict(lam=LAM, eps0=EPS0, ratio=RATIO, eps_top=EPS_TOP, tols=list(TOLS),
                      repeats=REPEATS, averaged_limit=AVERAGED_LIMIT,
                      timer="time.process_time, best of repeats, BLAS on one thread"))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    with threadpool_limits(1):
        main()
