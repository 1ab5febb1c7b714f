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
exact data, the point and the multipliers double-double pairs, every product and sum in
double-double arithmetic, :mod:`gaitsearch.linalg.dd_kernels`) and whose linear systems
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

from gaitsearch.kernel_cache import njit
from gaitsearch.linalg import dd_kernels as dd
from gaitsearch.linalg.lapack_kernels import getrf, lu_solve
from gaitsearch.linalg.sums import numpy_sum
from gaitsearch.linalg.threads import single_threaded_blas

__all__ = ["polish_kkt", "Polished"]

CONVERGED = 1e-12
"""A polished point counts as a KKT point when its residual (:func:`_residual`) is below this;
measured residuals once converged: 1e-19 (lam = 1e-2 ... 1e4) to 1e-14 (lam = 1e12).
Tuned: see docs/tuning.md."""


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
still shrink the residual by orders of magnitude, as refactorised ones would.
Tuned: see docs/tuning.md."""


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
    The whole iteration is one compiled kernel (:func:`_newton`).  The point and the
    multipliers are double-double pairs, the products with P, C and A are formed in
    double-double arithmetic (:mod:`gaitsearch.linalg.dd_kernels`: about 100 bits), and so
    is the rest of the residual; the Newton matrix is factorised (LAPACK's LU,
    :mod:`gaitsearch.linalg.lapack_kernels`) while the residual is above FREEZE and reused
    below it; the steps stop when the residual no longer falls or is below ROUNDED.
    """
    x = np.asarray(x, dtype=float)
    if len(generators) == 1:         # one harmonic: its column normalised in one compiled call
        G0 = _unit_column(np.ascontiguousarray(generators[0](x), dtype=float), x)
    else:
        G0 = np.column_stack([g(x) for g in generators] or [np.zeros((x.size, 0))])
        norms = np.linalg.norm(G0, axis=0)
        keep = norms > 1e-8 * np.linalg.norm(x)
        G0 = np.ascontiguousarray(G0[:, keep] / norms[keep])
    forms = [np.ascontiguousarray(M, dtype=float) for M in (P, C, A)]
    x64, value, mu, nu, steps, residual = _newton(*forms, G0, x.copy(), float(mu), float(nu),
                                                  float(cost), float(amplitude), int(max_iter),
                                                  FREEZE, ROUNDED)
    return Polished(x64, value, mu, nu, steps, residual)


@njit(nogil=True)
def _unit_column(g, x):
    """The generator g(x) as a unit (n, 1) column (its norm summed in numpy's order, so the
    column numpy's ``g / norm(g)`` is), or (n, 0) when it is below 1e-8 of |x|."""
    sq = np.empty(g.size)
    for i in range(g.size):
        sq[i] = g[i] * g[i]
    norm = np.sqrt(numpy_sum(sq, 0, sq.size))
    for i in range(x.size):
        sq[i] = x[i] * x[i]
    if not norm > 1e-8 * np.sqrt(numpy_sum(sq, 0, sq.size)):
        return np.zeros((g.size, 0))
    out = np.empty((g.size, 1))
    for i in range(g.size):
        out[i, 0] = g[i] / norm
    return out


@njit(nogil=True)
def _newton(P, C, A, G, x, mu, nu, cost, amplitude, max_iter, freeze, rounded):
    """The Newton iteration of :func:`polish_kkt` on the bordered KKT system

        [[P - mu C - nu A, -Cx, -Ax, -G], [-Cx', 0, 0, 0], [-Ax', 0, 0, 0], [-G', 0, 0, 0]]

    (symmetric; G the unit generators), its right-hand side ``-(g, r_cost / 2, r_amp / 2, 0)``
    from :func:`_residual`; returns ``(x, value, mu, nu, steps, residual)``."""
    n, m = x.size, G.shape[1]
    size_n = n + 2 + m
    xh, xl = x, np.zeros(n)
    muh, mul = mu, 0.0
    nuh, nul = nu, 0.0
    best, g, rc, ra, Cx, Ax, qh, ql = _residual(P, C, A, xh, xl, muh, mul, nuh, nul, cost,
                                                amplitude)
    J = np.empty((size_n, size_n))
    ipiv = np.empty(size_n, dtype=np.intc)
    rhs = np.empty(size_n)
    factored = False
    steps = 0
    for _ in range(max_iter):
        if not factored or best > freeze:
            for i in range(n):          # P - mu C - nu A, rounded as numpy's (-mu C + P) - nu A
                for j in range(n):
                    J[i, j] = (C[i, j] * -muh + P[i, j]) - nuh * A[i, j]
            J[n:, n:] = 0.0
            for i in range(n):
                J[i, n], J[n, i] = -Cx[i], -Cx[i]
                J[i, n + 1], J[n + 1, i] = -Ax[i], -Ax[i]
                for k in range(m):
                    J[i, n + 2 + k], J[n + 2 + k, i] = -G[i, k], -G[i, k]
            # an exact zero pivot (the system is ill-conditioned by design, module docstring)
            # gives a nonfinite step, which ends the iteration
            getrf(J, ipiv)
            factored = True
        rhs[:n] = -g
        rhs[n], rhs[n + 1] = -0.5 * rc, -0.5 * ra
        rhs[n + 2:] = 0.0
        lu_solve(J, ipiv, rhs)
        if not np.all(np.isfinite(rhs)):
            break
        yh, yl = np.empty(n), np.empty(n)
        for i in range(n):
            yh[i], yl[i] = dd.add(xh[i], xl[i], rhs[i], 0.0)
        mh, ml = dd.add(muh, mul, rhs[n], 0.0)
        vh, vl = dd.add(nuh, nul, rhs[n + 1], 0.0)
        trial = _residual(P, C, A, yh, yl, mh, ml, vh, vl, cost, amplitude)
        if not trial[0] < best:
            break
        xh, xl, muh, mul, nuh, nul = yh, yl, mh, ml, vh, vl
        best, g, rc, ra, Cx, Ax, qh, ql = trial
        steps += 1
        if best <= rounded:
            break
    # onto the cost: x (1 + c), 1 + c = (cost / x'Cx)^(1/2), c formed without cancellation
    dh, dl = dd.add(qh, ql, -cost, 0.0)
    delta = (dh + dl) / cost
    root = np.sqrt(1.0 + delta)
    c = -delta / (root * (1.0 + root))
    out = np.empty(n)
    for i in range(n):
        ph, pl = dd.mul(xh[i], xl[i], c, 0.0)
        sh, sl = dd.add(xh[i], xl[i], ph, pl)
        out[i] = sh + sl
    Ph, Pl = dd.matvec(P, out, np.zeros(n))
    vh, vl = 0.0, 0.0
    for i in range(n):
        ph, pl = dd.mul(out[i], 0.0, Ph[i], Pl[i])
        vh, vl = dd.add(vh, vl, ph, pl)
    return out, vh + vl, muh + mul, nuh + nul, steps, best


@njit(nogil=True)
def _residual(P, C, A, xh, xl, muh, mul, nuh, nul, cost, amplitude):
    """``(size, g, r_cost, r_amp, Cx, Ax, x'Cx hi, lo)`` at the double-double point ``x = xh + xl``
    and multipliers: the stationarity ``g = Px - mu Cx - nu Ax`` and the constraint residuals
    ``cost - x'Cx``, ``amplitude - x'Ax``, all formed in double-double and returned rounded
    (Cx, Ax to float64), and the residual's size relative to the terms it balances."""
    n = xh.size
    Ph, Pl, Ch, Cl, Ah, Al = dd.matvec3(P, C, A, xh, xl)
    g = np.empty(n)
    qh, ql, ah, al = 0.0, 0.0, 0.0, 0.0
    gmax, pmax, cmax, amax = 0.0, 0.0, 0.0, 0.0
    for i in range(n):
        th, tl = dd.mul(muh, mul, Ch[i], Cl[i])
        sh, sl = dd.add(Ph[i], Pl[i], -th, -tl)
        th, tl = dd.mul(nuh, nul, Ah[i], Al[i])
        sh, sl = dd.add(sh, sl, -th, -tl)
        g[i] = sh + sl
        th, tl = dd.mul(xh[i], xl[i], Ch[i], Cl[i])
        qh, ql = dd.add(qh, ql, th, tl)
        th, tl = dd.mul(xh[i], xl[i], Ah[i], Al[i])
        ah, al = dd.add(ah, al, th, tl)
        gmax = max(gmax, abs(g[i]))
        pmax = max(pmax, abs(Ph[i] + Pl[i]))
        cmax = max(cmax, abs(Ch[i] + Cl[i]))
        amax = max(amax, abs(Ah[i] + Al[i]))
    th, tl = dd.add(cost, 0.0, -qh, -ql)
    rc = th + tl
    th, tl = dd.add(amplitude, 0.0, -ah, -al)
    ra = th + tl
    scale = pmax + abs(muh + mul) * cmax + abs(nuh + nul) * amax
    size = max(gmax / scale if scale > 0 else np.inf, abs(rc) / cost, abs(ra) / amplitude)
    Cx, Ax = np.empty(n), np.empty(n)
    for i in range(n):
        Cx[i] = Ch[i] + Cl[i]
        Ax[i] = Ah[i] + Al[i]
    return size, g, rc, ra, Cx, Ax, qh, ql
