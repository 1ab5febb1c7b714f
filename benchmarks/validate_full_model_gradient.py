"""Measured errors of the full model's adjoint gradients against independent references.

The tests assert that the adjoint gradients of ``<V>`` and of the full-model cost agree with
their references to stated tolerances; this script records how closely they actually agree,
for the documentation's Validation page:

* the finite-volume model (``gs.full_model.gradient``, the discrete adjoint of its ESDIRK4
  period map) against central differences of its periodic state (``fm.periodic_state`` at
  coefficients +- h, every coefficient, on the same grid) and against the tangent-linear
  route (``method="tangent"``: one tangent per coefficient), as
  ``tests/test_full_model_adjoint.py`` does;
* the spectral-element model (``gaitsearch.full_model.periodic_adjoint.gradient``: the
  adjoint of its space-time Newton system) against central differences of its periodic state,
  as ``tests/test_full_model_periodic.py`` does.

Controls: random ``Basis(L=2, K=1)`` and ``Basis(L=2, K=2)`` controls (seeds 5 and 1, scale
0.3 and 0.15, the tests' cases) at eps = 0.7, lambda in {0, 100, 1e4}.  The error is the
largest difference over the coefficients in units of the largest component of the reference.

Run: ``python benchmarks/validate_full_model_gradient.py`` (a few minutes); writes
``data/validation_full_model_gradient.csv``.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model import periodic as spectral_elements
from gaitsearch.full_model import periodic_adjoint
from gaitsearch.provenance import stamp

OUT = Path(__file__).resolve().parents[1] / "data" / "validation_full_model_gradient.csv"
EPS = 0.7
LAMS = (0.0, 100.0, 1e4)
H = 1e-6


def random_control(seed, L, K, scale):
    basis = gs.Basis(L=L, K=K)
    return gs.Control(basis, scale * np.random.default_rng(seed).standard_normal(basis.size))


def central_differences(state, ctrl, h=H):
    """``(d<V>, dcost)`` by central differences of ``state(control)`` in every coefficient."""
    n = ctrl.basis.size
    dV, dC = np.empty(n), np.empty(n)
    for p in range(n):
        e = np.zeros(n)
        e[p] = h
        plus, minus = (state(gs.Control(ctrl.basis, ctrl.coeffs + s * e)) for s in (1, -1))
        dV[p] = (plus.mean_V - minus.mean_V) / (2 * h)
        dC[p] = (plus.cost - minus.cost) / (2 * h)
    return dV, dC


def relative(a, ref):
    return float(np.abs(a - ref).max() / np.abs(ref).max())


def rows_for(model, test, lam, ctrl, adjoint, state, tangent=None):
    t = time.process_time()
    S = adjoint()
    adjoint_s = time.process_time() - t
    references = {f"central differences (h = {H:g})": central_differences(state, ctrl)}
    if tangent is not None:
        T = tangent()
        references["tangent-linear route"] = (T.grad_V, T.grad_cost)
    out = []
    for reference, (dV, dC) in references.items():
        out.append(dict(model=model, lam=lam, eps=EPS, coefficients=ctrl.basis.size,
                        reference=reference, error_V=relative(S.grad_V, dV),
                        error_cost=relative(S.grad_cost, dC), adjoint_cpu_s=adjoint_s,
                        test=test))
        print(f"{model:16s} lam = {lam:6g} vs {reference:30s}: <V> {out[-1]['error_V']:.2e}, "
              f"cost {out[-1]['error_cost']:.2e}", flush=True)
    return out


def finite_volume(lam):
    ctrl = random_control(5, 2, 1, 0.3)
    cells = 48 if lam == 0 else fm.graded(48, 0.15, 1 / 0.3)
    opts = dict(grid=(32, cells), tol=1e-13)
    return rows_for(
        "finite volumes", "test_full_model_adjoint.py", lam, ctrl,
        lambda: fm.gradient(ctrl, lam, EPS, adjoint_tol=1e-13, **opts),
        lambda c: fm.periodic_state(c, lam, EPS, **opts),
        lambda: fm.gradient(ctrl, lam, EPS, method="tangent", tangent_tol=1e-13, **opts))


def spectral_element(lam):
    ctrl = random_control(1, 2, 2, 0.15)
    grid = (15, 8)
    return rows_for(
        "spectral elements", "test_full_model_periodic.py", lam, ctrl,
        lambda: periodic_adjoint.gradient(ctrl, lam, EPS, grid=grid),
        lambda c: spectral_elements.periodic_state(c, lam, EPS, grid=grid))


def main():
    rows = []
    for lam in LAMS:
        rows += finite_volume(lam)
        rows += spectral_element(lam)
    stamp(pd.DataFrame(rows), OUT, script=__file__,
          params=dict(eps=EPS, lams=list(LAMS), h=H))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
