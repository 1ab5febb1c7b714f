"""Time per evaluation of the exact spectral evaluator (no accuracy trade-off: it is exact).

Run: ``python benchmarks/bench_spectral.py [--baseline PATH/gaitsearch/weak/spectral/solver.py]``;
writes ``data/bench_spectral.csv``.  Measures ``gs.evaluate`` one control at a time and the
batched path (``spectral.batch_spectra`` + ``spectral.evaluate_spectra``) for several bases.
With ``--baseline`` (another checkout's spectral module, e.g. the code before a change) the
single call is also timed with that module swapped in, alternating the two in one process
(the machine is shared: ratios in one run mean more than absolute times), and the load is
printed beside the numbers.

``gs.evaluate`` of a small basis (``single.small``: here L = 1, 4 and 16 at their K) takes the
single-call path (:mod:`gaitsearch.weak.fd.single`), not this module's array route, so
``single_us`` is that path's time and swapping the module changes nothing there;
``python benchmarks/bench_single.py`` times the single-call path against the array route.
"""
import argparse
import importlib.util
import os
import timeit
from pathlib import Path

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch.weak import evaluation
from gaitsearch.weak.spectral import solver as spectral
from gaitsearch.provenance import stamp

OUT = Path(__file__).resolve().parents[1] / "data"


def best_time(fn, number, repeat=5):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def load_module(path):
    spec = importlib.util.spec_from_file_location("baseline_spectral", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def single_call(ctrl, number, baseline=None, rounds=5):
    """Best per-call time of gs.evaluate with this spectral module and (alternating, same
    process) with ``baseline``'s."""
    new, old = [], []
    for _ in range(rounds):
        new.append(best_time(lambda: gs.evaluate(ctrl, 37.0), number, repeat=1))
        if baseline is not None:
            evaluation.spectral = baseline
            try:
                old.append(best_time(lambda: gs.evaluate(ctrl, 37.0), number, repeat=1))
            finally:
                evaluation.spectral = spectral
    return min(new), (min(old) if old else np.nan)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline", default=None)
    args = ap.parse_args()
    baseline = load_module(args.baseline) if args.baseline else None
    rows = []
    rng = np.random.default_rng(0)
    for L, K in [(1, 1), (4, 2), (16, 3), (64, 2)]:
        basis = gs.Basis(L=L, K=K)
        ctrl = gs.Control(basis, rng.standard_normal(basis.size))
        X = rng.standard_normal((1000, basis.size))
        single, before = single_call(ctrl, max(20, 2000 // (L * K)), baseline)
        batch_n = 1000 if L <= 16 else 100
        batch = best_time(lambda: spectral.evaluate_spectra(
            *spectral.batch_spectra(basis, X[:batch_n]), basis.omega, 37.0), number=3, repeat=3) / batch_n
        rows.append(dict(L=L, K=K, size=basis.size, single_us=single * 1e6,
                         single_baseline_us=before * 1e6, batched_us=batch * 1e6,
                         load=os.getloadavg()[0]))
    table = pd.DataFrame(rows)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "bench_spectral.csv", script=__file__)


if __name__ == "__main__":
    main()
