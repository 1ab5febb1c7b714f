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

Solve: ``x_n = M_n^{-1} (r_n + Q x_{n-1})`` with ``M_n = Q + K_n``; the density part z of
x_{-1} solves ``(I - Phi) z = a`` with ``Phi = prod_n M_n^{-1} Q`` (the period's linear map on
the density, N square) and a the end of a sweep from z = 0; a second sweep from z gives every
x_n.  The transpose runs the sweeps backwards with ``M_n^T`` and ``(I - Phi)^T``.

Each ``M_n`` has the elements' structure (the p - 1 interior points of an element couple only
to its own points and V), so it is factored by static condensation as the averaged
preconditioner is: per element the inverse of its interior block, then the dense Schur
complement on the skeleton (the E element ends and V).  Factor: O(Nt E p^3 + Nt E^3), and
Phi's N columns through the same factors; a solve with ``M_n``: O(E p^2 + E^2) instead of the
O(N^2) of a dense factorisation.  :meth:`gaitsearch.full_model.newton.SpaceTime.factor` uses it
where the turnover is fast and the density's log range large (:func:`~gaitsearch.full_model.
newton.uses_sweep`: where the reaction is fast the implicit Euler symbol's error at the high
frequencies is damped); where the turnover is slow the mass relaxes slowly and ``I - Phi`` is
near-singular (singular at lam = 0: the averaged preconditioner, bordered by the mass or
solvability condition, is used there).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from gaitsearch.kernel_cache import njit


@njit()
def factor(A, b, c, d, weights, dt, Minv, Z, C, Sinv):
    """Static condensation of ``M_n = Q + K_n`` at every time point n (module docstring):
    ``Minv[n, e]`` the inverse of element e's interior block, ``Z[n, e] = Minv M_IB`` and
    ``C[n, e] = M_BI`` on its local skeleton (its two ends and V), ``Sinv[n]`` the inverse of
    the skeleton's Schur complement ((E + 1) square: the ends in order, then V)."""
    Nt, E, P1 = b.shape
    p = P1 - 1
    nI = p - 1
    M = np.empty((P1 + 1, P1 + 1))
    MII = np.empty((nI, nI))
    S = np.empty((E + 1, E + 1))
    bl = np.array([0, p, P1])
    sk = np.empty(3, dtype=np.int64)
    for n in range(Nt):
        S[:, :] = 0.0
        for e in range(E):
            M[:, :] = 0.0
            for i in range(P1):
                for j in range(P1):
                    M[i, j] = -A[n, e, i, j]
                M[i, i] += weights[e, i] / dt
                M[i, P1] = -b[n, e, i]
            if e == 0:
                for j in range(P1):
                    M[P1, j] += c[n, 0, j]
            if e == E - 1:
                for j in range(P1):
                    M[P1, j] += c[n, 1, j]
            sk[0], sk[1], sk[2] = e, (e + 1) % E, E
            for i in range(nI):
                for j in range(nI):
                    MII[i, j] = M[1 + i, 1 + j]
            if nI > 0:
                Minv[n, e] = np.linalg.inv(MII)
            for i in range(nI):
                for k in range(3):
                    acc = 0.0
                    for j in range(nI):
                        acc += Minv[n, e, i, j] * M[1 + j, bl[k]]
                    Z[n, e, i, k] = acc
            for k in range(3):
                for j in range(nI):
                    C[n, e, k, j] = M[bl[k], 1 + j]
            for k in range(3):
                for m in range(3):
                    acc = M[bl[k], bl[m]]
                    for j in range(nI):
                        acc -= C[n, e, k, j] * Z[n, e, j, m]
                    S[sk[k], sk[m]] += acc
        S[E, E] += d[n]
        Sinv[n] = np.linalg.inv(S)


@njit()
def _solve_point(n, Minv, Z, C, Sinv, r, x, t, rS, transposed):
    """``x = M_n^{-1} r`` (or ``M_n^{-T} r``) for one right-hand side r (N + 1: the nodes in
    global order, then V); t (E, p - 1) and rS (E + 1) are work arrays."""
    E, nI = Minv.shape[1], Minv.shape[2]
    p = nI + 1
    N = E * p
    for e in range(E):
        rS[e] = r[e * p]
    rS[E] = r[N]
    for e in range(E):
        o = e * p + 1
        e1 = (e + 1) % E
        if transposed:
            for k in range(3):
                acc = 0.0
                for i in range(nI):
                    acc += Z[n, e, i, k] * r[o + i]
                if k == 0:
                    rS[e] -= acc
                elif k == 1:
                    rS[e1] -= acc
                else:
                    rS[E] -= acc
        else:
            for i in range(nI):
                acc = 0.0
                for j in range(nI):
                    acc += Minv[n, e, i, j] * r[o + j]
                t[e, i] = acc
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            for i in range(nI):
                a0 += C[n, e, 0, i] * t[e, i]
                a1 += C[n, e, 1, i] * t[e, i]
                a2 += C[n, e, 2, i] * t[e, i]
            rS[e] -= a0
            rS[e1] -= a1
            rS[E] -= a2
    for i in range(E + 1):
        acc = 0.0
        if transposed:
            for j in range(E + 1):
                acc += Sinv[n, j, i] * rS[j]
        else:
            for j in range(E + 1):
                acc += Sinv[n, i, j] * rS[j]
        x[i * p if i < E else N] = acc
    for e in range(E):
        o = e * p + 1
        s0, s1, s2 = x[e * p], x[((e + 1) % E) * p], x[N]
        if transposed:
            for i in range(nI):
                t[e, i] = r[o + i] - C[n, e, 0, i] * s0 - C[n, e, 1, i] * s1 - C[n, e, 2, i] * s2
            for i in range(nI):
                acc = 0.0
                for j in range(nI):
                    acc += Minv[n, e, j, i] * t[e, j]
                x[o + i] = acc
        else:
            for i in range(nI):
                x[o + i] = t[e, i] - Z[n, e, i, 0] * s0 - Z[n, e, i, 1] * s1 - Z[n, e, i, 2] * s2


@njit()
def sweep(Minv, Z, C, Sinv, q, R, z, X, transposed):
    """One sweep over the period from the density z: forward ``X[n] = M_n^{-1} (R[n] + Q
    X[n - 1])`` with ``X[-1] = z``, or (transposed) backward ``X[n] = M_n^{-T} (R[n] + Q
    X[n + 1])`` with ``Q X[Nt] = z``.  Returns the density at the sweep's end (``X[Nt - 1]``
    forward, ``Q X[0]`` backward)."""
    Nt, E, nI = Minv.shape[0], Minv.shape[1], Minv.shape[2]
    N = q.size
    t = np.empty((E, nI))
    rS = np.empty(E + 1)
    rhs = np.empty(N + 1)
    prev = z.copy()
    for m in range(Nt):
        n = Nt - 1 - m if transposed else m
        for i in range(N):
            rhs[i] = R[n, i] + (prev[i] if transposed else q[i] * prev[i])
        rhs[N] = R[n, N]
        _solve_point(n, Minv, Z, C, Sinv, rhs, X[n], t, rS, transposed)
        for i in range(N):
            prev[i] = q[i] * X[n, i] if transposed else X[n, i]
    return prev


@njit()
def period_map(Minv, Z, C, Sinv, q, Phi):
    """``Phi = prod_n M_n^{-1} Q`` on the density (N square), column by column."""
    Nt, E, nI = Minv.shape[0], Minv.shape[1], Minv.shape[2]
    N = q.size
    t = np.empty((E, nI))
    rS = np.empty(E + 1)
    rhs = np.empty(N + 1)
    x = np.empty(N + 1)
    for col in range(N):
        for i in range(N + 1):
            x[i] = 0.0
        x[col] = 1.0
        for n in range(Nt):
            for i in range(N):
                rhs[i] = q[i] * x[i]
            rhs[N] = 0.0
            _solve_point(n, Minv, Z, C, Sinv, rhs, x, t, rS, False)
        for i in range(N):
            Phi[i, col] = x[i]


class PeriodicSweep:
    """The factors of the cyclic implicit-Euler preconditioner (module docstring) at the
    blocks of one Newton iterate; ``weights`` (E, p + 1) the element points' quadrature
    weights (summed at each node: the lumped mass W)."""

    def __init__(self, A, b, c, d, index, weights, dt):
        Nt, E, P1 = b.shape
        nI = P1 - 2
        N = E * (P1 - 1)
        W = np.zeros(N)
        np.add.at(W, index, weights)
        self.q = W / dt
        self.N, self.Nt = N, Nt
        self.Minv = np.empty((Nt, E, nI, nI))
        self.Z = np.empty((Nt, E, nI, 3))
        self.C = np.empty((Nt, E, 3, nI))
        self.Sinv = np.empty((Nt, E + 1, E + 1))
        factor(A, b, c, d, np.ascontiguousarray(weights), float(dt), self.Minv, self.Z, self.C,
               self.Sinv)
        Phi = np.empty((N, N))
        period_map(self.Minv, self.Z, self.C, self.Sinv, self.q, Phi)
        self.cyclic = lu_factor(np.eye(N) - Phi, check_finite=False)

    def solve(self, rv, rV, transposed=False):
        """``P^-1 r`` (or ``P^-T r``) for r given as density rows (Nt, N) and seam rows (Nt,):
        ``(xv, xV)``."""
        N = self.N
        R = np.ascontiguousarray(np.concatenate([rv, rV[:, None]], axis=1))
        X = np.empty_like(R)
        f = (self.Minv, self.Z, self.C, self.Sinv, self.q)
        z = sweep(*f, R, np.zeros(N), X, transposed)
        z = lu_solve(self.cyclic, z, trans=1 if transposed else 0, check_finite=False)
        sweep(*f, R, z, X, transposed)
        return X[:, :N], X[:, N]
