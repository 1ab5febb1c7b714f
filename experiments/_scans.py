"""Scans of the certified optimum over lambda: the tables behind the paper's section VIII.

The experiment scripts ``experiments/paper_*.py`` call these functions and write the tables and
figures themselves (``data/``, with provenance); a helper of those scripts, not one of them.

* :func:`optimal_table` -- the certified optimum (:func:`gaitsearch.optimization.certified.optimize`) on a
  lambda grid, one row per lambda, infeasible problems kept as rows with ``feasible = False``;
* :func:`log_crossing`, :func:`log_minimum` -- where a quantity crosses a level, where it is
  smallest, located to ~1e-10 in log10(lambda) from the certified optimum at any lambda;
* :func:`feasibility_threshold` -- the lambda below which ``C2 = cost`` is out of reach within
  the amplitude bound (the chemical-only ansatz: about 1/2, docs/paper-notes.md, note 9).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import scipy.linalg as sla
import scipy.optimize as so

from gaitsearch.controls.basis import Basis
from gaitsearch.weak.forms import quadratic_forms
from gaitsearch.optimization.certified import optimize
from gaitsearch.optimization.qcqp import Infeasible

__all__ = ["lam_grid", "coefficient_names", "optimal_table", "log_crossing", "log_minimum",
           "max_cost", "feasibility_threshold", "PAPER_GRID"]

PAPER_GRID = (1e-3, 1e6, 91)
"""lambda from 1e-3 to 1e6, 10 points per decade (the issue asks for >= 60)."""


def lam_grid(lo=PAPER_GRID[0], hi=PAPER_GRID[1], n=PAPER_GRID[2]) -> np.ndarray:
    """``n`` log-spaced values of lambda from ``lo`` to ``hi``."""
    return np.logspace(math.log10(lo), math.log10(hi), int(n))


def coefficient_names(basis: Basis):
    """Column names of the coefficients: the paper's ``s_cc, s_cs, ...`` (first letter time,
    second space, eq. (48)) for one (k, l), else ``s_cs_k1l2`` and so on."""
    single = basis.K == 1 and basis.L == 1 and not basis.u_mean
    names = []
    for f, k, tm, l, sp in basis._table:
        base = f"{f}_{tm[0]}{sp[0]}"
        names.append(base if single else f"{base}_k{k}l{l}")
    return names


def optimal_table(basis: Basis, lams, cost=0.5, amplitude=1.0) -> pd.DataFrame:
    """Certified optimum at each lambda: P2, its bound and gap, costs, amplitude, theta,
    multipliers and the coefficients (canonical phase).  Infeasible lambdas give a row with
    ``feasible = False``, NaN values and ``max_cost`` (the largest reachable C2)."""
    names = coefficient_names(basis)
    rows = []
    for lam in np.asarray(lams, dtype=float):
        try:
            g = optimize(basis, lam, cost=cost, amplitude=amplitude)
        except Infeasible as exc:
            row = dict(lam=lam, feasible=False, max_cost=exc.max_cost)
            row.update({k: np.nan for k in ("P2", "upper_bound", "gap", "C2", "C2_mech",
                                            "C2_chem", "amplitude", "theta", "mu", "nu")})
            row.update({k: "infeasible" if k == "case" else np.nan for k in ["case", *names]})
            rows.append(row)
            continue
        row = dict(lam=lam, feasible=True, max_cost=max_cost(basis, lam, amplitude))
        row.update(g.as_dict())
        row.update(dict(zip(names, g.control.coeffs)))
        row["seconds"] = g.seconds
        rows.append(row)
    return pd.DataFrame(rows)


def max_cost(basis: Basis, lam, amplitude=1.0) -> float:
    """The largest C2 of any control of ``basis`` with amplitude ``amplitude``:
    ``amplitude * lambda_max(C, A)``."""
    F = quadratic_forms(basis, lam)
    return float(amplitude * sla.eigh(F.C, F.A, eigvals_only=True)[-1])


def feasibility_threshold(basis: Basis, lo, hi, cost=0.5, amplitude=1.0) -> float:
    """The lambda in [lo, hi] at which ``max_cost(basis, lambda) = cost`` (brentq on
    log10 lambda, to 1e-12 in it); ValueError if it does not change sign there."""
    f = lambda s: max_cost(basis, 10.0**s, amplitude) - cost  # noqa: E731
    return 10.0 ** so.brentq(f, math.log10(lo), math.log10(hi), xtol=1e-12)


def _quantity(basis, name, cost, amplitude):
    def value(s):
        g = optimize(basis, 10.0**s, cost=cost, amplitude=amplitude)
        return g.theta if name == "theta" else getattr(g, name)
    return value


def log_crossing(basis: Basis, name, level, lo, hi, cost=0.5, amplitude=1.0) -> float:
    """The lambda in [lo, hi] where the optimum's ``name`` (a Gait attribute, e.g. "C2_mech",
    or "theta") equals ``level`` (brentq on log10 lambda, xtol 1e-10)."""
    f = _quantity(basis, name, cost, amplitude)
    return 10.0 ** so.brentq(lambda s: f(s) - level, math.log10(lo), math.log10(hi), xtol=1e-10)


def log_minimum(basis: Basis, name, lo, hi, cost=0.5, amplitude=1.0):
    """``(lambda, value)`` at the minimum of the optimum's ``name`` over lambda in [lo, hi]
    (bounded Brent on log10 lambda, xatol 1e-10)."""
    f = _quantity(basis, name, cost, amplitude)
    res = so.minimize_scalar(f, bounds=(math.log10(lo), math.log10(hi)), method="bounded",
                             options=dict(xatol=1e-10))
    return 10.0**res.x, float(res.fun)
