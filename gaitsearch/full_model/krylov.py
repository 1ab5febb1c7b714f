"""Restarted GMRES with right preconditioning (Saad, Iterative Methods for Sparse Linear
Systems, 2nd ed., algorithms 6.9 and 9.5): what the full model's Newton steps and its adjoint
solve with."""
from __future__ import annotations

import numpy as np


def gmres(matvec, precondition, rhs, rtol, restart=60, max_restarts=10):
    """``x`` with ``||rhs - A x|| <= rtol ||rhs||`` for ``A = matvec``, preconditioned on the
    right (``x = precondition(z)``, GMRES on ``A precondition``), from x = 0.

    Returns ``(x, iterations, relative residual)``; the residual is the recurrence's (exact in
    exact arithmetic) and is checked against a true residual at each restart.
    """
    beta0 = float(np.linalg.norm(rhs))
    n = rhs.size
    x = np.zeros(n)
    if beta0 == 0.0:
        return x, 0, 0.0
    r = rhs.copy()
    total = 0
    rel = 1.0
    for _ in range(max_restarts):
        beta = float(np.linalg.norm(r))
        rel = beta / beta0
        if rel <= rtol:
            break
        m = restart
        Q = np.empty((m + 1, n))
        H = np.zeros((m + 1, m))
        cs, sn = np.zeros(m), np.zeros(m)
        gvec = np.zeros(m + 1)
        gvec[0] = beta
        Q[0] = r / beta
        Zs = []
        j = 0
        for j in range(m):
            z = precondition(Q[j])
            Zs.append(z)
            w = matvec(z)
            for _ in range(2):                           # classical Gram-Schmidt, twice
                hj = Q[:j + 1] @ w
                H[:j + 1, j] += hj
                w -= hj @ Q[:j + 1]
            hnext = float(np.linalg.norm(w))
            H[j + 1, j] = hnext
            if hnext > 0.0:
                Q[j + 1] = w / hnext
            for i in range(j):                           # apply the earlier rotations
                a, b = H[i, j], H[i + 1, j]
                H[i, j], H[i + 1, j] = cs[i] * a + sn[i] * b, -sn[i] * a + cs[i] * b
            rho = np.hypot(H[j, j], H[j + 1, j])
            cs[j], sn[j] = (1.0, 0.0) if rho == 0.0 else (H[j, j] / rho, H[j + 1, j] / rho)
            H[j, j], H[j + 1, j] = rho, 0.0
            gvec[j], gvec[j + 1] = cs[j] * gvec[j], -sn[j] * gvec[j]
            total += 1
            if abs(gvec[j + 1]) <= rtol * beta0 or hnext == 0.0:
                break
        k = j + 1
        yk = np.linalg.solve(np.triu(H[:k, :k]), gvec[:k]) if k else np.zeros(0)
        for i in range(k):
            x += yk[i] * Zs[i]
        r = rhs - matvec(x)
        rel = float(np.linalg.norm(r)) / beta0
        if rel <= rtol:
            break
    return x, total, rel
