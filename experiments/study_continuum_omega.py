"""Frequency with the continuum forms: sup over omega of the continuum optimum.

For each lambda (full: 0.1 ... 1e6, 9 values; quick: 2): the continuum optimum
(:func:`gaitsearch.continuum_optimum`, K = 1, C2 = 1/2, amplitude <= 1, tol 1e-6) on a scan
omega = 4 pi^2 x 10^(-3 ... 1) (9 points) and the quasi-static limit, the same problem at
omega = :data:`gaitsearch.asymptotics.quasi_static.OMEGA_STATIC` (the omega -> 0 forms to
round-off, derived in that module).  When the limit is the largest value, the sup is stated as
"omega -> 0"; otherwise Brent's method (bounded, on log omega, xatol 1e-3) refines the interior
maximum between the neighbours of the best scan point.  K = 2 with free omega (full: lambda =
10, 100, 1e4) by the same procedure; ``gain_K2`` is its sup over the K = 1 sup, minus 1.

Writes data/continuum_omega.csv (lam, K, sup_P2, sup_error, argmax_omega ("omega -> 0" as 0),
argmax, limit_P2, P2_at_4pi2, gain_over_4pi2, seconds).
Run: ``GAITSEARCH_RESOLUTION=full python experiments/study_continuum_omega.py`` (quick default).
"""
import math
import time

import numpy as np
import pandas as pd
from scipy.optimize import minimize_scalar

import gaitsearch as gs
from gaitsearch.asymptotics.quasi_static import OMEGA_STATIC
from _resolution import resolution
from gaitsearch.controls.basis import OMEGA_PAPER
from gaitsearch.optimization.certified import Infeasible
from gaitsearch.provenance import output_dir, stamp

OUT = output_dir()
TOL = 1e-6


def optimum(lam, omega, K):
    """(P2, error estimate) of the continuum optimum; (nan, nan) where C2 = 1/2 is out of reach."""
    try:
        g = gs.continuum_optimum(lam, omega=omega, K=K, tol=TOL)
    except Infeasible:
        return math.nan, math.nan
    return g.P2, g.error_estimate


def sup_over_omega(lam, K=1):
    """The sup over omega > 0 of the continuum optimum, its argmax (0.0: omega -> 0)."""
    t0 = time.perf_counter()
    omegas = OMEGA_PAPER * np.logspace(-3, 1, 9)
    scan = [optimum(lam, w, K) for w in omegas]
    P = np.array([v[0] for v in scan])
    limit, limit_err = optimum(lam, OMEGA_STATIC, K)
    i = int(np.nanargmax(P))
    if math.isfinite(limit) and limit >= P[i]:
        best, err, w = limit, limit_err, 0.0
    else:
        lo, hi = math.log(omegas[max(i - 1, 0)]), math.log(omegas[min(i + 1, len(omegas) - 1)])
        res = minimize_scalar(lambda t: -np.nan_to_num(optimum(lam, math.exp(t), K)[0],
                                                       nan=-1e300),
                              bounds=(lo, hi), method="bounded", options=dict(xatol=1e-3))
        w = math.exp(res.x)
        best, err = optimum(lam, w, K)
        if not best >= P[i]:
            best, err, w = P[i], scan[i][1], omegas[i]
    at_paper = optimum(lam, OMEGA_PAPER, K)[0]
    return dict(lam=lam, K=K, sup_P2=best, sup_error=err, argmax_omega=w,
                argmax="omega -> 0" if w == 0.0 else f"{w / OMEGA_PAPER:.4g} x 4 pi^2",
                limit_P2=limit, P2_at_4pi2=at_paper, gain_over_4pi2=best / at_paper - 1,
                seconds=time.perf_counter() - t0)


def main():
    full = resolution() == "full"
    lams = [0.1, 1.0, 3.16, 10.0, 31.6, 100.0, 1e3, 1e4, 1e6] if full else [1.0, 100.0]
    rows = []
    for lam in lams:
        rows.append(sup_over_omega(lam))
        print({k: rows[-1][k] for k in ("lam", "sup_P2", "argmax", "gain_over_4pi2", "seconds")},
              flush=True)
    k1 = {r["lam"]: r["sup_P2"] for r in rows}
    for lam in ([10.0, 100.0, 1e4] if full else [100.0]):
        r = sup_over_omega(lam, K=2)
        r["gain_K2"] = r["sup_P2"] / k1[lam] - 1
        rows.append(r)
        print({k: r[k] for k in ("lam", "K", "sup_P2", "argmax", "gain_K2", "seconds")},
              flush=True)
    OUT.mkdir(exist_ok=True)
    stamp(pd.DataFrame(rows), OUT / "continuum_omega.csv", __file__, {"resolution": resolution()})


if __name__ == "__main__":
    main()
