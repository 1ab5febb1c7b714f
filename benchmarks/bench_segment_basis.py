"""SegmentBasis through the public calls: gs.optimize and gs.random_search.

At lambda = 1, 1e4, 1e8: gs.optimize(SegmentBasis(p)) for p = 5, 6, 7 (time with the error
estimate, i.e. the spaces p - 2 and p - 1 solved too, and without it; P2, certificate gap,
estimated and actual distance to a gs.continuum_optimum(tol=1e-7) reference, relative), then
gs.random_search(SegmentBasis(p=6), lam, 1000 samples) for the default strategy and "blind"
(time, best P2 against the certified optimum).  Forms are cached per (basis, lambda), so each
timing clears the cache first.  One core (BLAS single-threaded by the solvers).
Run: ``python benchmarks/bench_segment_basis.py`` (about 30 s); writes
``data/bench_segment_basis.csv`` (wall and CPU seconds of each call).
"""
import os
import time
from pathlib import Path

import pandas as pd

import gaitsearch as gs
from gaitsearch.optimization.continuum import NotConverged
from gaitsearch.provenance import stamp
from gaitsearch.weak.segment import basis as segment_basis

OUT = Path(__file__).resolve().parents[1] / "data" / "bench_segment_basis.csv"


def timed(fn):
    """``(fn(), wall seconds, CPU seconds)``, the forms cache cleared first."""
    segment_basis._CACHE.clear()
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def main():
    load = os.getloadavg()[0]
    print(f"load {load:.2f} (1-min average)")
    rows = []
    for lam in (1.0, 1e4, 1e8):
        try:
            ref = gs.continuum_optimum(lam, tol=1e-7).P2
        except NotConverged:
            ref = gs.continuum_optimum(lam, tol=1e-6).P2
        for p in (5, 6, 7):
            b = gs.SegmentBasis(p=p)
            g, t, c = timed(lambda: gs.optimize(b, lam))
            _, t_bare, c_bare = timed(lambda: gs.optimize(b, lam, estimate=False))
            rows.append(dict(lam=lam, p=p, call="optimize", size=g.forms.size, wall_s=t, cpu_s=c,
                             bare_wall_s=t_bare, bare_cpu_s=c_bare, P2=g.P2,
                             gap=g.gap / g.P2, estimate=g.error_estimate / g.P2,
                             actual=(ref - g.P2) / ref))
            print(f"lam={lam:g} p={p}: {t:.2f} s ({t_bare:.2f} s without estimate), "
                  f"dim {g.forms.size}, P2={g.P2:.10g}, gap {g.gap / g.P2:.1e}, "
                  f"estimate {g.error_estimate / g.P2:.1e}, actual {(ref - g.P2) / ref:.1e}")
        b = gs.SegmentBasis(p=6)
        best = gs.optimize(b, lam).P2
        for strategy in (None, "blind"):
            T, t, c = timed(lambda: gs.random_search(b, lam, n_samples=1000, seed=0,
                                                     strategy=strategy))
            rows.append(dict(lam=lam, p=6, call=f"random_search, {strategy or 'default'}",
                             wall_s=t, cpu_s=c,
                             P2=T.P2.iloc[0], actual=(best - T.P2.iloc[0]) / best))
            print(f"lam={lam:g} random_search p=6 strategy={strategy}: 1000 samples in {t:.2f} s "
                  f"(forms included), best P2 {T.P2.iloc[0]:.10g}, "
                  f"{(best - T.P2.iloc[0]) / best:.1e} below the optimum")
    stamp(pd.DataFrame(rows), OUT, script=__file__,
          params=dict(load_1min=load, cpu_count=os.cpu_count(), samples=1000))


if __name__ == "__main__":
    main()
