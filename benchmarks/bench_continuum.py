"""Time against error: the continuum optimum (segment discretisation) beside the Fourier route.

At lambda = 1e2, 1e4, 1e8: gs.continuum_optimum at tol = 1e-3, 1e-4, 1e-6 (time, returned error
estimate, actual error against a tol = 1e-7 reference) and gs.optimize on Basis(L) for
L = 16, 32, 64 (time, error of P2*(L) and of the 1/L extrapolation 2 P2*(L) - P2*(L/2) against
the same reference).  One core (BLAS single-threaded by the solvers).
Run: ``python benchmarks/bench_continuum.py``.
"""
import time

import gaitsearch as gs
from gaitsearch.optimization.continuum import NotConverged


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def main():
    for lam in (1e2, 1e4, 1e8):
        try:
            ref = gs.continuum_optimum(lam, tol=1e-7)
        except NotConverged as exc:
            print(f"lam={lam:g}: continuum reference not converged ({str(exc)[:100]})")
            ref = None
        for tol in (1e-3, 1e-4, 1e-6):
            try:
                g, t = timed(lambda: gs.continuum_optimum(lam, tol=tol))
            except NotConverged as exc:
                print(f"lam={lam:g} continuum tol={tol:g}: not converged ({str(exc)[:80]})")
                continue
            err = abs(g.P2 - ref.P2) / ref.P2 if ref else float("nan")
            print(f"lam={lam:g} continuum tol={tol:g}: {t:.2f} s, P2={g.P2:.10g}, "
                  f"estimate {g.error_estimate / g.P2:.1e}, actual {err:.1e} (relative)")
        prev = None
        for L in (16, 32, 64):
            g, t = timed(lambda: gs.optimize(gs.Basis(L=L), lam))
            err = abs(g.P2 - ref.P2) / ref.P2 if ref else float("nan")
            rich = 2 * g.P2 - prev if prev is not None else float("nan")
            rerr = abs(rich - ref.P2) / ref.P2 if ref else float("nan")
            print(f"lam={lam:g} Fourier L={L}: {t:.2f} s, P2={g.P2:.10g}, error {err:.1e}, "
                  f"1/L-extrapolated error {rerr:.1e}")
            prev = g.P2


if __name__ == "__main__":
    main()
