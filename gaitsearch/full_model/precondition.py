"""The preconditioner of the full model's Newton-Krylov solve: the time-averaged Jacobian,
one complex system per frequency, solved by static condensation on the elements.

The space-time Jacobian of the periodic Galerkin equations (:mod:`~gaitsearch.full_model.
galerkin`) is ``W D_t - A_n`` on the density, with the V column ``-b_n`` and the seam row
``(c_n, d_n)`` at each time point n.  Replacing the blocks by their means over the period makes
it time-invariant, hence block diagonal in the frequencies of the discrete Fourier transform:
at frequency ``k omega``

    M_k = [[ i k omega W - Abar,  -bbar ],
           [ cbar,                 dbar ]]                (N + 1 square, complex)

(where the turnover is slow, ``lam T`` below :data:`~gaitsearch.full_model.newton.
BORDER_LAM_T`, bordered at k = 0 only by the mass or solvability row and its multiplier mu:
column W, row the period mean of that row's derivative, ``m``).  Each M_k is an element-structured sparse matrix: the p - 1 interior points of an
element couple only to its own points, V and mu.  They are eliminated element by element
(dense ``(p - 1)``-square inverses), leaving the Schur complement on the skeleton, the E element
ends plus V (and mu), a dense (E + 1 or E + 2)-square system.  Factor: O(nk E p^3); solve:
O(nk E p^2) (nk = (Nt + 1)/2 frequencies, Nt odd).  The factors also solve the conjugate
transposes (the adjoint's preconditioner: for a real time-invariant operator the transpose acts
at frequency k as ``M_k^H``).
"""
import numpy as np

from gaitsearch.kernel_cache import njit


@njit()
def _local(k, e, E, Abar, bbar, cbar, wts, mrow, omk, mass, M):
    """Element e's share of M_k on its points, V and mu: rows and columns (0..p, V, mu)."""
    P1 = Abar.shape[1]
    p = P1 - 1
    n = M.shape[0]
    for i in range(n):
        for j in range(n):
            M[i, j] = 0.0
    for i in range(P1):
        for j in range(P1):
            M[i, j] = -Abar[e, i, j]
        M[i, i] += 1j * omk * wts[e, i]
        M[i, P1] = -bbar[e, i]
    if e == 0:
        for j in range(P1):
            M[P1, j] += cbar[0, j]
    if e == E - 1:
        for j in range(P1):
            M[P1, j] += cbar[1, j]
    if mass and k == 0:
        for i in range(P1):
            M[i, P1 + 1] = wts[e, i]
            M[P1 + 1, i] = mrow[e, i]
    _ = p


@njit()
def factor(Abar, bbar, cbar, dbar, wts, mrow, omegas, mass, Minv, Z, C, Sinv):
    """Factors of M_k for the frequencies ``omegas`` (k omega, k = 0..nk-1): per frequency and
    element the inverse of the interior block (Minv (nk, E, p-1, p-1)), ``Z = Minv M_IB`` and
    ``C = M_BI`` (local skeleton: the element's two ends, V, mu), and the inverse of the
    skeleton's Schur complement (Sinv (nk, nS, nS), nS = E + 1 + mass).  Where ``mass`` the
    system is bordered at k = 0 by the column ``wts`` and the row ``mrow`` (E, p + 1, at the
    element points).  Returns False where a block is singular."""
    nk = omegas.size
    E, P1 = wts.shape
    p = P1 - 1
    nI = p - 1
    ng = 2 if mass else 1
    nS = E + ng
    nL = P1 + ng
    M = np.zeros((nL, nL), dtype=np.complex128)
    MII = np.empty((nI, nI), dtype=np.complex128)
    MIB = np.empty((nI, 2 + ng), dtype=np.complex128)
    S = np.zeros((nS, nS), dtype=np.complex128)
    bl = np.empty(2 + ng, dtype=np.int64)      # local rows/columns of the local skeleton
    bl[0], bl[1], bl[2] = 0, p, P1
    if mass:
        bl[3] = P1 + 1
    sk = np.empty(2 + ng, dtype=np.int64)      # and their skeleton indices
    for k in range(nk):
        for i in range(nS):
            for j in range(nS):
                S[i, j] = 0.0
        for e in range(E):
            _local(k, e, E, Abar, bbar, cbar, wts, mrow, omegas[k], mass, M)
            sk[0], sk[1], sk[2] = e, (e + 1) % E, E
            if mass:
                sk[3] = E + 1
            for i in range(nI):
                for j in range(nI):
                    MII[i, j] = M[1 + i, 1 + j]
                for j in range(2 + ng):
                    MIB[i, j] = M[1 + i, bl[j]]
            for i in range(2 + ng):
                for j in range(nI):
                    C[k, e, i, j] = M[bl[i], 1 + j]
            if nI > 0:
                inv = np.linalg.inv(MII)
                Minv[k, e] = inv
                Zk = inv @ MIB
                Z[k, e] = Zk
            for i in range(2 + ng):
                for j in range(2 + ng):
                    acc = M[bl[i], bl[j]]
                    for m in range(nI):
                        acc -= C[k, e, i, m] * Z[k, e, m, j]
                    S[sk[i], sk[j]] += acc
        S[E, E] += dbar
        if mass and k != 0:
            S[E + 1, E + 1] = 1.0                   # mu lives at k = 0 only
        Sinv[k] = np.linalg.inv(S)
    return True


@njit()
def solve(Minv, Z, C, Sinv, R, X, transposed):
    """``X[k] = M_k^{-1} R[k]`` (or ``M_k^{-H} R[k]``, transposed) for every frequency, with
    the factors of :func:`factor`.  R, X: (nk, N + 1 + mass) complex, the nodes in global order,
    then V, then mu."""
    nk, E, nI = Minv.shape[0], Minv.shape[1], Minv.shape[2]
    p = nI + 1
    N = E * p
    nb = C.shape[2]
    ng = nb - 2
    nS = E + ng
    t = np.empty((E, nI), dtype=np.complex128)
    rS = np.empty(nS, dtype=np.complex128)
    xS = np.empty(nS, dtype=np.complex128)
    sk = np.empty(nb, dtype=np.int64)
    for k in range(nk):
        for e in range(E):
            rS[e] = R[k, e * p]
        for j in range(ng):
            rS[E + j] = R[k, N + j]
        for e in range(E):
            sk[0], sk[1], sk[2] = e, (e + 1) % E, E
            if ng == 2:
                sk[3] = E + 1
            for i in range(nI):
                acc = 0.0j
                for j in range(nI):
                    if transposed:
                        acc += np.conj(Minv[k, e, j, i]) * R[k, e * p + 1 + j]
                    else:
                        acc += Minv[k, e, i, j] * R[k, e * p + 1 + j]
                t[e, i] = acc
            for b in range(nb):
                acc = 0.0j
                for i in range(nI):
                    if transposed:
                        acc += np.conj(Z[k, e, i, b]) * R[k, e * p + 1 + i]
                    else:
                        acc += C[k, e, b, i] * t[e, i]
                rS[sk[b]] -= acc
        for i in range(nS):
            acc = 0.0j
            for j in range(nS):
                if transposed:
                    acc += np.conj(Sinv[k, j, i]) * rS[j]
                else:
                    acc += Sinv[k, i, j] * rS[j]
            xS[i] = acc
        for e in range(E):
            X[k, e * p] = xS[e]
        for j in range(ng):
            X[k, N + j] = xS[E + j]
        for e in range(E):
            sk[0], sk[1], sk[2] = e, (e + 1) % E, E
            if ng == 2:
                sk[3] = E + 1
            if transposed:
                # x_I = Minv^H (r_I - C^H x_S)
                for i in range(nI):
                    acc = R[k, e * p + 1 + i]
                    for b in range(nb):
                        acc -= np.conj(C[k, e, b, i]) * xS[sk[b]]
                    rS_i = acc
                    t[e, i] = rS_i
                for i in range(nI):
                    acc = 0.0j
                    for j in range(nI):
                        acc += np.conj(Minv[k, e, j, i]) * t[e, j]
                    X[k, e * p + 1 + i] = acc
            else:
                for i in range(nI):
                    acc = t[e, i]
                    for b in range(nb):
                        acc -= Z[k, e, i, b] * xS[sk[b]]
                    X[k, e * p + 1 + i] = acc
