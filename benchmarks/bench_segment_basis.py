"""SegmentBasis through the public calls: gs.optimize and gs.random_search.

At lambda = 1, 1e4, 1e8: gs.optimize(SegmentBasis(p)) for p = 5, 6, 7 (time with the error
estimate, i.e. the spaces p - 2 and p - 1 solved too, and without it; P2, certificate gap,
estimated and actual distance to a gs.continuum_optimum(tol=1e-7) reference, relative), then
gs.random_search(SegmentBasis(p=6), lam, 1000 samples) for the default strategy and "blind"
(time, best P2 against the certified optimum).  Forms are cached per (basis, lambda), so each
timing clears the cache first.  One core (BLAS single-threaded by the solvers).
Run: ``python benchmarks/bench_segment_basis.py`` (about 30 s).
"""
import os
import time

import gaitsearch as gs
from gaitsearch.optimization.continuum import NotConverged
from gaitsearch.weak.segment import basis as segment_basis


def timed(fn):
    segment_basis._CACHE.clear()
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def main():
    print(f"load {os.getloadavg()[0]:.2f} (1-min average)")
    for lam in (1.0, 1e4, 1e8):
        try:
            ref = gs.continuum_optimum(lam, tol=1e-7).P2
        except NotConverged:
            ref = gs.continuum_optimum(lam, tol=1e-6).P2
        for p in (5, 6, 7):
            b = gs.SegmentBasis(p=p)
            g, t = timed(lambda: gs.optimize(b, lam))
            _, t_bare = timed(lambda: gs.optimize(b, lam, estimate=False))
            print(f"lam={lam:g} p={p}: {t:.2f} s ({t_bare:.2f} s without estimate), "
                  f"dim {g.forms.size}, P2={g.P2:.10g}, gap {g.gap / g.P2:.1e}, "
                  f"estimate {g.error_estimate / g.P2:.1e}, actual {(ref - g.P2) / ref:.1e}")
        b = gs.SegmentBasis(p=6)
        best = gs.optimize(b, lam).P2
        for strategy in (None, "blind"):
            T, t = timed(lambda: gs.random_search(b, lam, n_samples=1000, seed=0,
                                                  strategy=strategy))
            print(f"lam={lam:g} random_search p=6 strategy={strategy}: 1000 samples in {t:.2f} s "
                  f"(forms included), best P2 {T.P2.iloc[0]:.10g}, "
                  f"{(best - T.P2.iloc[0]) / best:.1e} below the optimum")


if __name__ == "__main__":
    main()
