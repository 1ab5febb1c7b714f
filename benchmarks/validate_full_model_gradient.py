"""Measured errors of the full model's adjoint gradients against independent references.

The tests assert that the adjoint gradients of ``<V>`` and of the full-model cost agree with
their references to stated tolerances; this script records how closely they actually agree,
for the documentation's Validation page:

``gs.full_model.gradient`` (the adjoint of the spectral-element model's space-time Newton
system, :mod:`gaitsearch.full_model.periodic_adjoint`) against central differences of its
periodic state (``gs.full_model.periodic_state`` at coefficients +- h, every coefficient, on
the same grid), as ``tests/test_full_model_periodic.py`` does.

Control: a random ``Basis(L=2, K=2)`` control (seed 1, scale 0.15, the test's case) at
eps = 0.7, lambda in {0, 100, 1e4}.  The error is the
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


def rows_for(lam):
    ctrl = random_control(1, 2, 2, 0.15)
    grid = (15, 8)
    t = time.process_time()
    S = fm.gradient(ctrl, lam, EPS, grid=grid)
    adjoint_s = time.process_time() - t
    reference = f"central differences (h = {H:g})"
    dV, dC = central_differences(lambda c: fm.periodic_state(c, lam, EPS, grid=grid), ctrl)
    row = dict(model="spectral elements", lam=lam, eps=EPS, coefficients=ctrl.basis.size,
               reference=reference, error_V=relative(S.grad_V, dV),
               error_cost=relative(S.grad_cost, dC), adjoint_cpu_s=adjoint_s,
               test="test_full_model_periodic.py")
    print(f"lam = {lam:6g} vs {reference}: <V> {row['error_V']:.2e}, cost "
          f"{row['error_cost']:.2e}", flush=True)
    return [row]


def main():
    rows = []
    for lam in LAMS:
        rows += rows_for(lam)
    stamp(pd.DataFrame(rows), OUT, script=__file__,
          params=dict(eps=EPS, lams=list(LAMS), h=H))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
