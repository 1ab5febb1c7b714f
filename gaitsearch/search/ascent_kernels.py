"""One start of the search's subspace ascent (:func:`gaitsearch.search.strategies.ascent`),
compiled: the iterations on the forms, each a small certified QCQP solved by
:func:`gaitsearch.optimization.qcqp_kernels.solve`, in one call.

A start costs a few hundred microseconds in Python per iteration (numpy calls on 8 x 8
matrices and the QCQP's objects); compiled, the iterations cost their arithmetic.  The
iterates come back as rows, evaluated by the search's path once per start.  The same steps in
Python on block storage are :class:`gaitsearch.search.strategies.Climber`, for larger bases
(why both stay: :data:`gaitsearch.search.strategies.COMPILED_ASCENT_MAX`).
"""
from __future__ import annotations

import numpy as np

from gaitsearch.kernel_cache import njit
from gaitsearch.optimization import qcqp_kernels as QK

_jit = njit(nogil=True)


@_jit
def _a_orthonormal(V, A_cho, Lt_inv):
    """Columns of V orthonormalised in the A inner product (``A = L L'``, ``Lt_inv`` the
    inverse of L'); near-dependent ones dropped (``strategies._a_orthonormal``)."""
    Qw, R = np.linalg.qr(A_cho.T @ V)
    m = R.shape[0]
    d = np.abs(np.diag(R))
    keep = np.flatnonzero(d > 1e-12 * d.max())
    Qk = np.empty((Qw.shape[0], keep.size))
    for j in range(keep.size):
        Qk[:, j] = Qw[:, keep[j]]
    return Lt_inv @ Qk


@_jit
def _direction(P, C, A, A_inv, mu, nu, v):
    """``A^{-1} (P - mu C - nu A) v``: the preconditioned residual of the optimality
    condition."""
    return A_inv @ (P @ v - mu * (C @ v) - nu * (A @ v))


@_jit
def start(x, P, C, A, A_cho, Lt_inv, A_inv, cost, amplitude, left, krylov, max_iter, rtol,
          qcqp_args, consts):
    """The iterations of one start from x, as many as ``left`` evaluations allow (each
    costs ``krylov + 1``), until P2 stalls (two iterations without relative gain above rtol).

    ``qcqp_args``: (tol, rtol, max_iter) of the restricted solves.  Returns ``(status, X,
    Q'PQ, Q'CQ, Q'AQ)``: the iterates (rows of X), or a QCQP status other than OK with the
    restricted problem that gave it (the caller solves it again to raise its error)."""
    n = x.shape[0]
    X = np.empty((max_iter, n))
    count = 0
    prev = x
    has_prev = False
    mu, nu = (x @ (P @ x)) / cost, 0.0
    best, stall = -np.inf, 0
    tol, q_rtol, q_iter = qcqp_args
    for it in range(max_iter):
        if (krylov + 1) * (it + 1) > left:
            break
        m = 2 + krylov - 1 + (1 if has_prev else 0)
        V = np.empty((n, m))
        V[:, 0] = x
        d = _direction(P, C, A, A_inv, mu, nu, x)
        V[:, 1] = d
        j = 2
        if has_prev:
            V[:, 2] = x - prev
            j = 3
        for _ in range(krylov - 1):
            d = _direction(P, C, A, A_inv, mu, nu, d)
            d /= max(np.abs(d).max(), 1e-300)
            V[:, j] = d
            j += 1
        Q = _a_orthonormal(V, A_cho, Lt_inv)
        Pq, Cq, Aq = Q.T @ P @ Q, Q.T @ C @ Q, Q.T @ A @ Q
        out = QK.solve(Pq, Cq, Aq, cost, amplitude, tol, q_rtol, q_iter, consts)
        if out[0] != QK.OK:
            return out[0], X[:count], Pq, Cq, Aq
        prev, x = x, Q @ out[2]
        has_prev = True
        mu, nu = out[6], out[7]
        X[count] = x
        count += 1
        value = x @ (P @ x)     # the stall test uses the forms: solver noise would stop it
        stall = stall + 1 if value <= best + rtol * max(abs(best), 1e-300) else 0
        best = max(best, value)
        if stall >= 2:
            break
    e = np.empty((0, 0))
    return QK.OK, X[:count], e, e, e
