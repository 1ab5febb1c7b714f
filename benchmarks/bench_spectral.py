"""Time per evaluation of the exact spectral evaluator (no accuracy trade-off: it is exact).

Run: ``python benchmarks/bench_spectral.py``; writes ``data/bench_spectral.csv``.
Measures ``gs.evaluate`` one control at a time and the batched path
(``spectral.batch_spectra`` + ``spectral.evaluate_spectra``) for several bases.
"""
import timeit
from pathlib import Path

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch.weak import spectral
from gaitsearch.provenance import stamp

OUT = Path(__file__).resolve().parents[1] / "data"


def best_time(fn, number, repeat=5):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main():
    rows = []
    rng = np.random.default_rng(0)
    for L, K in [(1, 1), (4, 2), (16, 3), (64, 2)]:
        basis = gs.Basis(L=L, K=K)
        ctrl = gs.Control(basis, rng.standard_normal(basis.size))
        X = rng.standard_normal((1000, basis.size))
        single = best_time(lambda: gs.evaluate(ctrl, 37.0), number=max(20, 2000 // (L * K)))
        batch_n = 1000 if L <= 16 else 100
        batch = best_time(lambda: spectral.evaluate_spectra(
            *spectral.batch_spectra(basis, X[:batch_n]), basis.omega, 37.0), number=3, repeat=3) / batch_n
        rows.append(dict(L=L, K=K, size=basis.size, single_us=single * 1e6, batched_us=batch * 1e6))
    table = pd.DataFrame(rows)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "bench_spectral.csv", script=__file__)


if __name__ == "__main__":
    main()
