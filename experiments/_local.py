"""A local optimiser like the paper's: interior-point ``trust-constr`` from random starts, on
the same QCQP as :func:`gaitsearch.optimization.certified.optimize`, so the two can be compared
(experiments/paper_local_vs_certified.py)."""
from __future__ import annotations

import json
import math
import time as _time
from typing import Optional

import numpy as np
import pandas as pd
import scipy.linalg as sla
from scipy.optimize import NonlinearConstraint, minimize

from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.checks import positive_number
from gaitsearch.controls.basis import Basis
from gaitsearch.optimization.certified import Gait
from gaitsearch.controls.samplers import local_starts
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.weak.forms import quadratic_forms

__all__ = ["optimize_local"]


@single_threaded_blas
def optimize_local(basis: Basis, lam, n_starts=20, seed=0, cost=0.5, amplitude=1.0,
                   solver="spectral", maxiter=1000, gtol=1e-10, xtol=1e-12, barrier_tol=1e-10,
                   reference: Optional[Gait] = None, rtol=1e-5,
                   **solver_options) -> pd.DataFrame:
    """Interior-point local optimisation (scipy ``trust-constr``) from random starts.

    Like the paper's Karush-Kuhn-Tucker solution of section VIII ("an interior-point method"),
    on the same QCQP as :func:`optimize`: maximise x'Px subject to x'Cx = cost (equality) and
    x'Ax <= amplitude, with exact gradients and Hessians of the quadratic forms.

    Starts: directions uniform on the amplitude ellipsoid (Gaussian in the coordinates where A is
    the identity), scaled onto the cost, ``x'Cx = cost``, or to the amplitude bound when the
    cost is out of reach along that direction.  Start i uses
    ``numpy.random.SeedSequence(seed).spawn(n_starts)[i]``, so a run does not depend on how many
    starts precede it.

    Parameters
    ----------
    basis, lam, cost, amplitude, solver, **solver_options
        As for :func:`optimize`.
    n_starts : int
    seed : int
    maxiter, gtol, xtol, barrier_tol
        Options of ``trust-constr`` (tighter than scipy's defaults, which stop with P2 a few
        1e-6 short of the optimum).
    reference : Gait, optional
        A certified optimum; adds the column ``hit`` (feasible and within ``rtol`` of its P2).
    rtol : float
        Relative tolerance for ``hit``.  The interior-point iterates end slightly inside the
        amplitude bound (by 1e-9 to 1e-6 of it), which costs P2 the same relative amount, so
        1e-5 separates "converged to the certified optimum" from "stopped elsewhere".

    Returns
    -------
    pandas.DataFrame
        One row per start: start, P2, C2, amplitude, violation (largest constraint violation,
        relative), feasible (violation <= 1e-6), success, status, nit, seconds, coeffs (the
        final coefficient vector as a JSON list, as in the tables of
        :func:`gaitsearch.random_search`), and ``hit`` when a reference is given.
    """
    if not isinstance(basis, Basis):
        raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    if isinstance(n_starts, bool) or int(n_starts) != n_starts or n_starts < 1:
        raise ValueError(f"n_starts must be a positive integer, got {n_starts!r}")
    lam = check_lam(lam)
    cost = positive_number("cost", cost)
    amplitude = positive_number("amplitude", amplitude)
    F = quadratic_forms(basis, lam, solver=solver, **solver_options)
    P, C, A = F.P, F.C, F.A
    Rinv = sla.solve_triangular(sla.cholesky(A), np.eye(basis.size))
    cons = [
        NonlinearConstraint(lambda x: x @ C @ x, cost, cost, jac=lambda x: 2 * C @ x,
                            hess=lambda x, v: 2 * v[0] * C),
        NonlinearConstraint(lambda x: x @ A @ x, -np.inf, amplitude, jac=lambda x: 2 * A @ x,
                            hess=lambda x, v: 2 * v[0] * A),
    ]
    rows = []
    for i, d in enumerate(local_starts(Rinv, int(n_starts), seed)):
        d /= math.sqrt(d @ A @ d)
        cd = d @ C @ d
        r = math.sqrt(cost / cd) if cd > 0 and cost / cd <= amplitude else math.sqrt(amplitude)
        t0 = _time.perf_counter()
        res = minimize(lambda x: -(x @ P @ x), r * d, jac=lambda x: -2 * P @ x,
                       hess=lambda x: -2 * P, method="trust-constr", constraints=cons,
                       options=dict(maxiter=maxiter, gtol=gtol, xtol=xtol,
                                    barrier_tol=barrier_tol, verbose=0))
        x = res.x
        c2, amp = float(x @ C @ x), float(x @ A @ x)
        viol = max(abs(c2 - cost) / cost, max(amp - amplitude, 0.0) / amplitude)
        rows.append(dict(start=i, P2=float(x @ P @ x), C2=c2, amplitude=amp, violation=viol,
                         feasible=viol <= 1e-6, success=bool(res.success), status=res.status,
                         nit=res.nit, seconds=_time.perf_counter() - t0,
                         coeffs=json.dumps([float(c) for c in x])))
    df = pd.DataFrame(rows)
    if reference is not None:
        df["hit"] = df["feasible"] & (np.abs(df["P2"] - reference.P2)
                                      <= rtol * max(abs(reference.P2), 1e-300))
    return df
