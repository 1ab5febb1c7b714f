"""The constraint set of the gait problem and a map onto it.

Controls are compared at a fixed cost ``C2(x) = x'Cx = c`` (eq. (23)) with amplitude
``A(x) = x'Ax <= m`` (eq. (28)); A is positive definite, C is indefinite in general.
Because both are quadratic, a direction x with ``C(x) > 0`` is put on the cost sphere by the exact
rescaling ``x sqrt(c / C(x))``, and the result is feasible iff the Rayleigh ratio
``rho(x) = C(x)/A(x)`` is at least ``c/m``.

Blind rescaled samples are almost never feasible at small lambda: the largest ratio, the top
generalised eigenvalue mu_max of (C, A), tends to c/m as lambda -> 0 (at lambda = 0 the
mechanical-only ansatz has A = 2C identically; docs/paper-notes.md, note 9), so the feasible set
shrinks to its boundary.  :class:`FeasibleMap` then maps every direction onto the feasible set by
the flow

    x(tau) = V diag(exp(tau mu)) V^{-1} x,     (C V = A V diag(mu), V'AV = I)

which raises rho monotonically (d rho/d tau = 2 Var(mu) under the weights of x), stopping at the
smallest tau >= 0 with ``rho >= c/m`` and rescaling to the cost sphere.  A direction that is
already feasible is only rescaled.  When mu_max equals c/m to within ``tol`` the flow's limit,
the projection onto the top eigenspace, is used.  The flow commutes with every symmetry of (C, A)
(time shifts, sign), so it does not bias the gaits it produces.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.optimization.qcqp import Infeasible
from gaitsearch.linalg.blockdiag import as_blocks

__all__ = ["FeasibleMap", "Infeasible", "AMPLITUDE_TOL"]

#: relative tolerance on the amplitude bound of the mapped rows (as qcqp_problem.FEASIBILITY_TOL)
AMPLITUDE_TOL = 1e-10


class FeasibleMap:
    """Map directions onto ``{x'Cx = cost, x'Ax <= amplitude}``.

    Parameters
    ----------
    C, A : (n, n) symmetric, as arrays or :class:`~gaitsearch.linalg.blockdiag.BlockDiag` of one
        layout (the generalised eigenproblem is then solved block by block); A positive
        definite.
    cost, amplitude : float > 0
    tol : float
        Relative tolerance on the amplitude bound (``A(x) <= amplitude (1 + tol)``).
    """

    def __init__(self, C, A, cost=0.5, amplitude=1.0, tol=AMPLITUDE_TOL):
        self.C, self.A = as_blocks(C), as_blocks(A)
        if not self.C.same_layout(self.A):
            self.C, self.A = as_blocks(np.asarray(self.C)), as_blocks(np.asarray(self.A))
        self.cost, self.amplitude, self.tol = float(cost), float(amplitude), float(tol)
        mu, V = self.C.eigh_generalized(self.A)   # mu in block order, not sorted
        self.mu, self.V = mu, V
        self.mu_max, self.top_axis = float(mu.max()), int(np.argmax(mu))
        self.VtA = V.T @ self.A           # coordinates a = V'A x (since V'AV = I)
        self.ratio = self.cost / self.amplitude
        if self.mu_max < self.ratio * (1 - tol):
            raise Infeasible(
                f"the largest cost-to-amplitude ratio of this basis is {self.mu_max:.6g} < "
                f"cost/amplitude = {self.ratio:.6g}: no control has C2 = {self.cost} with "
                f"amplitude <= {self.amplitude}")

    def ratios(self, X):
        """rho = C(x)/A(x) for rows x of X."""
        X = np.atleast_2d(X)
        return self.C.quad(X) / self.A.quad(X)

    def rescale(self, X):
        """Rows rescaled to the cost sphere; rows with C(x) <= 0 come back as NaN."""
        X = np.atleast_2d(np.asarray(X, float))
        Cx = self.C.quad(X)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(Cx > 0, np.sqrt(self.cost / Cx), np.nan)
        return X * scale[:, None]

    def feasible(self, X):
        """Mask of rows with ``A(x) <= amplitude (1 + tol)`` (rows assumed on the cost sphere)."""
        X = np.atleast_2d(X)
        Ax = self.A.quad(X)
        return np.isfinite(Ax) & (Ax <= self.amplitude * (1 + self.tol))

    def __call__(self, X):
        """Feasible points on the cost sphere, one per row of X (see the module docstring)."""
        X = np.atleast_2d(np.asarray(X, float))
        a = self.VtA @ X.T                           # generalised-eigen coordinates
        a = a.T
        w = a**2
        mu = self.mu
        target = self.ratio
        rho = (w @ mu) / w.sum(axis=1)
        out = np.empty_like(a)
        ok = rho >= target
        out[ok] = a[ok]
        mu_max = self.mu_max
        top = mu >= mu_max - self.tol * max(abs(mu_max), 1.0)
        bad = np.flatnonzero(~ok)
        if bad.size:
            ab, wb = a[bad], w[bad]
            no_top = np.all(wb[:, top] == 0, axis=1)   # measure zero: take the top axis
            ab[no_top] = 0.0
            ab[no_top, self.top_axis] = 1.0
            wb = ab**2
            if mu_max <= target * (1 + self.tol):      # boundary: the flow's limit
                out[bad] = np.where(top, ab, 0.0)
            else:
                tau = self._flow_time(wb, target)
                out[bad] = ab * np.exp(tau[:, None] * (mu - mu_max))
        return self.rescale((self.V @ out.T).T)

    def _flow_time(self, w, target):
        """Smallest tau with rho(tau) >= target per row of weights w, by bisection on the
        monotone rho(tau); exponents shifted by mu_max so nothing overflows."""
        mu = self.mu
        shifted = mu - self.mu_max

        def rho(tau):
            e = w * np.exp(2 * tau[:, None] * shifted)
            return (e @ mu) / e.sum(axis=1)

        n = len(w)
        lo, hi = np.zeros(n), np.ones(n)
        for _ in range(1100):
            low = rho(hi) < target
            if not low.any():
                break
            hi[low] *= 2
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            up = rho(mid) >= target
            hi = np.where(up, mid, hi)
            lo = np.where(up, lo, mid)
            if np.all(hi - lo <= 1e-14 * hi):
                break
        return hi
