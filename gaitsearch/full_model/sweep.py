"""The large-amplitude preconditioner of the full model's Newton-Krylov solve: the periodic
implicit-Euler operator with the Jacobian of every time point, solved by two sweeps over the
period.

The time-averaged Jacobian (:mod:`~gaitsearch.full_model.precondition`) is exact where the
Jacobian hardly changes over the period (small eps); where the density varies by a large
factor over the period (``rho_max / rho_min`` of several at eps ~ 2 and beyond) GMRES needs
hundreds of iterations with it.  This one keeps every time point's Jacobian and replaces the
Fourier collocation derivative by the cyclic backward difference: with ``K_n`` the assembled
spatial Jacobian at t_n ((N + 1) square: the density rows and the seam row for V) and
``Q = diag(W, 0) / dt``, ``dt = T / Nt``,

    (P x)_n = (Q + K_n) x_n - Q x_{n-1}          (x_{-1} = x_{Nt-1}).

Both operators agree on the slow parts of the solution and on everything the reaction or the
diffusion damps within a time step; on the highest resolved frequencies the ratio of their
symbols is ``theta / (2 sin(theta/2)) e^{i theta/2}`` (theta = k omega dt up to pi): modulus
between 1 and pi/2, phase between 0 and 90 degrees, whatever eps, so GMRES on ``P^-1 J``
converges in a number of iterations that does not grow with the amplitude.

Solve: ``x_n = M_n^{-1} (r_n + Q x_{n-1})`` with ``M_n = Q + K_n`` (LU per time point); the
density part z of x_{-1} solves ``(I - Phi) z = a`` with ``Phi = prod_n M_n^{-1} Q`` (the
period's linear map on the density, N square) and a the end of a sweep from z = 0; a second
sweep from z gives every x_n.  The transpose runs the sweeps backwards with ``M_n^T`` and
``(I - Phi)^T``.  Factor: Nt LU factorisations and the product Phi, O(Nt N^3); solve: 2 Nt
triangular solves, O(Nt N^2).  :meth:`gaitsearch.full_model.newton.SpaceTime.factor` uses it
where the turnover is fast (lam T >= 1000: the implicit Euler symbol's error at the high
frequencies is damped there) and the density's log range is above 1.5; at lam = 0 the mass is
conserved and ``I - Phi`` is singular (the averaged preconditioner, bordered by the mass
condition, is used there).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from gaitsearch.kernel_cache import njit


@njit()
def assemble(A, b, c, d, index, K):
    """``K[n]`` (Nt, N + 1, N + 1): the matrix of :func:`~gaitsearch.full_model.galerkin.
    apply_blocks` at time point n (density rows ``-(A xv + b xV)``, seam row ``c . xv + d xV``)."""
    Nt, E, P1 = b.shape
    N = K.shape[1] - 1
    for n in range(Nt):
        for i in range(N + 1):
            for j in range(N + 1):
                K[n, i, j] = 0.0
        for e in range(E):
            for i in range(P1):
                gi = index[e, i]
                K[n, gi, N] -= b[n, e, i]
                for j in range(P1):
                    K[n, gi, index[e, j]] -= A[n, e, i, j]
        for j in range(P1):
            K[n, N, index[0, j]] += c[n, 0, j]
            K[n, N, index[E - 1, j]] += c[n, 1, j]
        K[n, N, N] += d[n]


class PeriodicSweep:
    """The factors of the cyclic implicit-Euler preconditioner (module docstring) at the
    blocks of one Newton iterate."""

    def __init__(self, A, b, c, d, index, W, dt):
        Nt = b.shape[0]
        N = W.size
        K = np.empty((Nt, N + 1, N + 1))
        assemble(A, b, c, d, index, K)
        self.q = W / dt
        self.N, self.Nt = N, Nt
        K[:, np.arange(N), np.arange(N)] += self.q[None, :]
        self.lus = [lu_factor(K[n], check_finite=False) for n in range(Nt)]
        H = np.zeros((N + 1, N))
        H[np.arange(N), np.arange(N)] = self.q
        for n in range(Nt):
            X = lu_solve(self.lus[n], H, check_finite=False)
            H[:N] = self.q[:, None] * X[:N]
        Phi = H[:N] / self.q[:, None]              # prod M_n^-1 Q on the density
        self.cyclic = lu_factor(np.eye(N) - Phi, check_finite=False)

    def solve(self, rv, rV, transposed=False):
        """``P^-1 r`` (or ``P^-T r``) for r given as density rows (Nt, N) and seam rows (Nt,):
        ``(xv, xV)``."""
        N, Nt = self.N, self.Nt
        R = np.concatenate([rv, rV[:, None]], axis=1)
        X = np.empty_like(R)
        if not transposed:
            z = self._forward(R, np.zeros(N), X)
            z = lu_solve(self.cyclic, z, check_finite=False)
            self._forward(R, z, X)
        else:
            w = self._backward(R, np.zeros(N), X)
            w = lu_solve(self.cyclic, w, trans=1, check_finite=False)
            self._backward(R, w, X)
        return X[:, :N], X[:, N]

    def _forward(self, R, z, X):
        prev = z
        for n in range(self.Nt):
            rhs = R[n].copy()
            rhs[:self.N] += self.q * prev
            X[n] = lu_solve(self.lus[n], rhs, check_finite=False)
            prev = X[n, :self.N]
        return prev.copy()

    def _backward(self, R, w, X):
        nxt = w
        for n in range(self.Nt - 1, -1, -1):
            rhs = R[n].copy()
            rhs[:self.N] += nxt
            X[n] = lu_solve(self.lus[n], rhs, trans=1, check_finite=False)
            nxt = self.q * X[n, :self.N]
        return nxt.copy()
