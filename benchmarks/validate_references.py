"""Measured errors of the weak-actuation routes against their independent references.

The tests assert that these errors stay below stated tolerances; this script records how large
they actually are, for the documentation's Validation page:

* the exact spectral evaluator (``gs.evaluate``) against the hand-derived closed form of one
  space-time mode (``tests/single_mode.py``) at lambda in {0, 1e-12, 1e-6, 1, 37, 1e4, 1e8,
  1e12}, omega in {1e-3, 1, 1e4} x 4 pi^2, (k, l) in {(1, 1), (2, 3), (3, 1), (1, 6)}: the
  largest absolute error in units of the natural scale (amplitude times 1 + 2 pi l), the case
  grid of ``tests/test_spectral.py::test_single_mode_formula``;
* every fast route against the naive references of ``tests/naive.py`` (Chebyshev collocation
  in the paper's own variables, literal time means), on the controls and lambdas of
  ``tests/test_routes.py``: the largest error in P2, C2_mech, C2_chem and the amplitude, in
  units of the amplitude, the tolerance the test allows (its largest over the cases) and the
  largest ratio of an error to the tolerance of its own case.

* the continuum optimum's error estimate (``gs.continuum_optimum(lam, tol=1e-4)``) against the
  distance to a space three spline degrees richer on the same mesh, solved afresh by the
  certified QCQP (``tests/test_continuum.py::test_error_estimate_is_conservative``), at lambda
  from 1 to 1e12.

Run: ``python benchmarks/validate_references.py`` (a few minutes); writes
``data/validation_references.csv`` and ``data/validation_continuum.csv``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import gaitsearch as gs                                    # noqa: E402
from gaitsearch.provenance import stamp                    # noqa: E402
from single_mode import single_mode                        # noqa: E402
import test_routes as routes                               # noqa: E402
import test_spectral as spectral_tests                     # noqa: E402

OUT = ROOT / "data" / "validation_references.csv"
OUT_CONTINUUM = ROOT / "data" / "validation_continuum.csv"
CONTINUUM_LAMS = (1.0, 1e2, 1e4, 1e6, 1e8, 1e10, 1e12)

ROUTE_TEXT = {
    "spectral": "gs.evaluate (spectral)",
    "spectral-batch": "batched spectral evaluation",
    "spectral-forms": "spectral quadratic forms",
    "fd-tol": "finite differences, tol = 1e-8",
    "fd-grid": "finite differences, one grid",
    "fd-batch": "finite-difference batches, tol = 1e-8",
    "fd-forms": "finite-difference quadratic forms (Richardson)",
    "fd-functions": "finite differences of sampled functions, tol = 1e-6",
}


TOLERANCE_TEXT = {
    "fd-grid": "its own halving estimate, case by case, + 1e-10",
}


def single_mode_row():
    worst, n = 0.0, 0
    for lam in spectral_tests.LAMS:
        for omega in spectral_tests.OMEGAS:
            for k, l in [(1, 1), (2, 3), (3, 1), (1, 6)]:
                rng = np.random.default_rng(1000 * k + l)
                s_block, u_block = rng.standard_normal(4), rng.standard_normal(4)
                ctrl = spectral_tests.one_mode_control(s_block, u_block, k, l, omega)
                ev = gs.evaluate(ctrl, lam)
                ref = single_mode(s_block, u_block, k, l, omega, lam)
                scale = ref[3] * (1 + 2 * np.pi * l)
                got = (ev.P2, ev.C2_mech, ev.C2_chem, ev.amplitude)
                worst = max(worst, max(abs(g - w) / max(scale, abs(w)) for g, w in zip(got, ref)))
                n += 1
    return dict(route=ROUTE_TEXT["spectral"], reference="closed form of one space-time mode",
                cases=n, worst_error=worst, tolerance=1e-13, tolerance_text="",
                test="tests/test_spectral.py::test_single_mode_formula")


def route_rows():
    rows = []
    for route, fn in routes.ROUTES.items():
        worst, ratio, allowed, n, t0 = 0.0, 0.0, 0.0, 0, time.process_time()
        for name in routes.CONTROLS:
            if route == "fd-forms" and name == "square-wave-truncated":
                continue
            ctrl = routes.control(name)
            for lam in routes.LAMS:
                ref = routes.reference(name, lam)
                got, tol = fn(ctrl, lam)
                err = float(np.max(np.abs(got - ref) / ref[3]))
                worst = max(worst, err)
                ratio = max(ratio, err / (float(tol) + routes.NAIVE_TOL))
                allowed = max(allowed, float(tol) + routes.NAIVE_TOL)
                n += 1
        rows.append(dict(route=ROUTE_TEXT[route], reference="naive Chebyshev reference "
                         "(tests/naive.py)", cases=n, worst_error=worst, tolerance=allowed,
                         tolerance_text=TOLERANCE_TEXT.get(route, ""), worst_over_tolerance=ratio,
                         test="tests/test_routes.py::test_route_against_naive_reference",
                         cpu_seconds=time.process_time() - t0))
        print(f"{route}: {n} cases, worst {worst:.2e} of the amplitude (allowed {allowed:.1e})")
    return rows


def continuum_rows():
    from gaitsearch.optimization.continuum import discrete_optimum

    rows = []
    for lam in CONTINUUM_LAMS:
        g = gs.continuum_optimum(lam, tol=1e-4)
        p = g.sequence[-1][0]
        finer, _, _ = discrete_optimum(lam, g.control.disc.dnodes, p + 3)
        distance = abs(g.P2 - finer.value)
        rows.append(dict(lam=lam, p=p, P2=g.P2, error_estimate=g.error_estimate,
                         P2_finer=finer.value, distance=distance,
                         estimate_over_distance=g.error_estimate / distance if distance else None))
        print(f"continuum lam = {lam:g}: p = {p}, estimate {g.error_estimate:.2e}, "
              f"distance to p + 3 {distance:.2e}")
    return rows


def main():
    rows = [single_mode_row()] + route_rows()
    continuum = continuum_rows()
    stamp(pd.DataFrame(rows), OUT, script=__file__,
          params={"lams": list(routes.LAMS), "controls": list(routes.CONTROLS)})
    stamp(pd.DataFrame(continuum), OUT_CONTINUUM, script=__file__,
          params={"lams": list(CONTINUUM_LAMS), "tol": 1e-4, "finer": "p + 3"})
    print(f"wrote {OUT} and {OUT_CONTINUUM}")


if __name__ == "__main__":
    main()
