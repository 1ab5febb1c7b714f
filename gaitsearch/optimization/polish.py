"""Newton polishing of a QCQP optimum whose forms span many orders of magnitude.

The problem is that of :func:`gaitsearch.optimization.qcqp.solve_qcqp`,
``max x'Px  s.t.  x'Cx = cost, x'Ax <= amplitude``, at a point where the amplitude bound is
active.  Its dense eigen-solves carry the normwise backward error ``eps |P - mu C|``: harmless
for the Fourier bases, but the segment forms of the edge layer (eq. (26) through the seam
weight of eq. (27)) have a cost up to lam per unit amplitude (a u1 rough on the scale of the
layer: ``lam <u1 (s1 + u1 - w1)> ~ lam <u1^2>``), so at lam = 1e12 ``|P - mu C| ~ 2e14`` and the
top eigenvector, hence the optimum, is found only to ``~1e-2`` on P2 = 207 (measured: the
certified gap is 0.12 and the optima of nested spaces scatter by 5e-3), although the forms
themselves evaluate P2 of a given control to 1e-9 relative (float64 against long double).

The remedy is the classical iterative refinement of an eigenpair (Dongarra, Moler & Wilkinson
1983) applied to the KKT conditions of the problem,

    (P - mu C - nu A) x = 0,   x'Cx = cost,   x'Ax = amplitude,

Newton steps whose residuals are formed in extended precision (the float64 forms taken as
exact data: their products with the point in double-double arithmetic,
:mod:`gaitsearch.linalg.dd_kernels`, the rest in ``np.longdouble``) and whose linear systems
are solved in float64.  The Jacobian's
float64 error only slows the convergence (by ``eps |P - mu C| / gap ~ 3e-4`` per step at
lam = 1e12, gap the distance of the top eigenvalue to the next), it does not limit the accuracy,
which is that of the residuals.  The invariances of the forms (a phase rotation of each
harmonic's coefficients, given as the generators ``G x``) make the KKT point non-isolated; each
generator gets a bordering row (the step is orthogonal to it) and a slack column, so the
system is square and nonsingular.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from gaitsearch.kernel_cache import njit
from gaitsearch.linalg import dd_kernels as dd
from gaitsearch.linalg.threads import single_threaded_blas

__all__ = ["polish_kkt", "Polished"]

LD = np.longdouble

CONVERGED = 1e-12
"""A polished point counts as a KKT point when its residual (:func:`_residual`) is below this;
measured residuals once converged: 1e-19 (lam = 1e-2 ... 1e4) to 1e-14 (lam = 1e12)."""


class Polished(NamedTuple):
    """The result of :func:`polish_kkt`."""
    x: np.ndarray
    value: float
    mu: float
    nu: float
    steps: int
    residual: float

    @property
    def converged(self) -> bool:
        return self.residual <= CONVERGED


ROUNDED = np.finfo(float).eps / 8
"""Newton stops once the residual is below this: the point is returned in float64, whose
rounding alone leaves a residual of 3e-17 (lam = 1e2) to 3e-14 (lam = 1e12) and more, so
further steps would not change it."""


FREEZE = 1e-6
"""Below this residual the Newton matrix is no longer refactorised: the one of that point is
then exact to about the residual, so the steps that follow (each a pair of triangular solves)
still shrink the residual by orders of magnitude, as refactorised ones would."""


@single_threaded_blas
def polish_kkt(P, C, A, x, mu, nu, cost, amplitude, generators, max_iter=8):
    """Refine a KKT point ``(x, mu, nu)`` of the QCQP with the amplitude active (module
    docstring).

    Parameters
    ----------
    P, C, A : (n, n) float arrays, exactly symmetric (A positive definite), as the forms are.
    x : (n,) the starting point (e.g. :func:`solve_qcqp`'s), mu, nu its multipliers.
    cost, amplitude : the constraint values.
    generators : list of callables ``g(x) -> (n,)``, the infinitesimal invariances of the forms
        (each maps x to a direction along which every form is constant); those that vanish at
        x (a harmonic with no amplitude) are dropped.
    max_iter : most Newton steps.

    Returns
    -------
    Polished
        ``(x, value, mu, nu, steps, residual)``: the refined point (float64, scaled onto the cost
        exactly in extended precision), ``x'Px`` in extended precision, the multipliers, the
        number of steps taken and the relative KKT residual reached (``converged`` when below
        CONVERGED); the starting point (re-evaluated) when no step improved the residual.

    Notes
    -----
    The products with P, C and A are formed in double-double arithmetic
    (:mod:`gaitsearch.linalg.dd_kernels`: about 100 bits, the rest of the residual in long
    double); the Newton matrix is factorised (LU) while the residual is above FREEZE and
    reused below it; the steps stop when the residual no longer falls or is below ROUNDED.
    """
    forms = _Exact(P), _Exact(C), _Exact(A)
    xL, mu, nu = np.asarray(x, dtype=LD), LD(mu), LD(nu)
    best, steps = _residual(forms, xL, mu, nu, cost, amplitude), 0
    x = np.asarray(x, dtype=float)
    G0 = np.column_stack([g(x) for g in generators] or [np.zeros((x.size, 0))])
    norms = np.linalg.norm(G0, axis=0)
    keep = norms > 1e-8 * np.linalg.norm(x)
    G0 = G0[:, keep] / norms[keep]
    n, m = x.size, G0.shape[1]
    lu = None
    for _ in range(max_iter):
        r, Cx, Ax = best[1], best[2], best[3]
        if lu is None or best[0] > FREEZE:
            Cx64, Ax64 = Cx.astype(float), Ax.astype(float)
            J = np.empty((n + 2 + m, n + 2 + m))
            _stationarity_matrix(P, C, A, float(mu), float(nu), J[:n, :n])
            J[n:, n:] = 0.0
            J[:n, n], J[:n, n + 1], J[:n, n + 2:] = -Cx64, -Ax64, -G0
            J[n, :n], J[n + 1, :n], J[n + 2:, :n] = -Cx64, -Ax64, -G0.T     # symmetric
            # J is symmetric, so its transpose (a Fortran view, no copy) is factorised in place;
            # ill-conditioned by design (module docstring): an exact zero pivot gives a
            # nonfinite step, which ends the iteration
            lu = sla.lapack.dgetrf(J.T, overwrite_a=1)[:2]
        rhs = np.concatenate([-r[:n].astype(float), -0.5 * r[n:].astype(float), np.zeros(m)])
        step = sla.lapack.dgetrs(lu[0], lu[1], rhs)[0]
        if not np.all(np.isfinite(step)):
            break
        xn = xL + step[:n].astype(LD)
        mun, nun = mu + LD(step[n]), nu + LD(step[n + 1])
        trial = _residual(forms, xn, mun, nun, cost, amplitude)
        if not trial[0] < best[0]:
            break
        xL, mu, nu, best, steps = xn, mun, nun, trial, steps + 1
        if best[0] <= ROUNDED:
            break
    xL = xL * np.sqrt(LD(cost) / (xL @ (forms[1] @ xL)))
    x64 = xL.astype(float)
    xL = x64.astype(LD)
    return Polished(x64, float(xL @ (forms[0] @ xL)), float(mu), float(nu), steps, best[0])


@njit(nogil=True)
def _stationarity_matrix(P, C, A, mu, nu, out):
    """``out = P - mu C - nu A`` in one pass over the three matrices, rounded as numpy's
    ``(-mu C + P) - nu A``."""
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = (C[i, j] * -mu + P[i, j]) - nu * A[i, j]


class _Exact:
    """A float64 symmetric matrix taken as exact data: ``M @ xL`` for a long double vector xL
    in double-double arithmetic (:func:`gaitsearch.linalg.dd_kernels.matvec`), returned in
    long double."""

    def __init__(self, M):
        self.M = np.ascontiguousarray(M, dtype=float)

    def __matmul__(self, xL):
        x_hi = xL.astype(float)
        x_lo = (xL - x_hi.astype(LD)).astype(float)
        y_hi, y_lo = dd.matvec(self.M, x_hi, x_lo)
        return y_hi.astype(LD) + y_lo.astype(LD)


def _residual(forms, x, mu, nu, cost, amplitude):
    """``(size, r, Cx, Ax)``: the KKT residual r = (stationarity, cost, amplitude) in long
    double, its size relative to the terms it balances."""
    Px, Cx, Ax = (M @ x for M in forms)
    g = Px - mu * Cx - nu * Ax
    r = np.concatenate([g, [LD(cost) - x @ Cx, LD(amplitude) - x @ Ax]])
    scale = np.abs(Px).max() + abs(mu) * np.abs(Cx).max() + abs(nu) * np.abs(Ax).max()
    size = max(float(np.abs(g).max() / scale), abs(float(r[-2])) / cost,
               abs(float(r[-1])) / amplitude)
    return size, r, Cx, Ax
