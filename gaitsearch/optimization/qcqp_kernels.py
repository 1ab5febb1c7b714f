"""The certified QCQP solve of :mod:`gaitsearch.optimization.qcqp` for small n, compiled.

The same algorithm, step by step, as the Python solver there (whiten, dual, bracket,
candidates, refine, unwhiten; see that module's docstring for why the dual bound is tight),
written for n up to a few dozen, where the Python solver's cost is the per-call overhead of
numpy and its small objects rather than arithmetic; above that the Python solver, on LAPACK,
is the faster one (why both stay: :mod:`gaitsearch.optimization.qcqp`, "Two
implementations").  The multipliers tried
are kept as rows of a table (``m, lambda_max, v'Cv, v'Pv, D, s`` and the eigenvector v), in
place of the Python solver's ``_Point`` objects; ``-1`` marks an absent bracket end.

Returns status codes instead of raising; :func:`gaitsearch.optimization.qcqp._solve_small`
turns them into the Python solver's exceptions.
"""
from __future__ import annotations

import math

import numpy as np

from gaitsearch.kernel_cache import njit
from gaitsearch.linalg.small_eigh import eigh

OK, NOT_FINITE, ASYMMETRIC, NOT_PD, INFEASIBLE, UNBOUNDED, NO_BRACKET, NO_CANDIDATE = range(8)
M_, LAM, CV, PV, D_, S_ = range(6)          # columns of the table of multipliers tried

_jit = njit(nogil=True)


@_jit
def _symmetric(M):
    """(status, a copy of M or (M + M')/2): NOT_FINITE for a non-finite entry, ASYMMETRIC for an
    asymmetry above 1e-10 of the largest entry (as ``qcqp_problem._check_matrix`` decides)."""
    n = M.shape[0]
    scale = 2.2250738585072014e-308
    asym = 0.0
    for i in range(n):
        for j in range(n):
            if not math.isfinite(M[i, j]):
                return NOT_FINITE, M.copy()
            scale = max(scale, M[i, j], -M[i, j])
            asym = max(asym, abs(M[i, j] - M[j, i]))
    if asym > 1e-10 * scale:
        return ASYMMETRIC, M.copy()
    if asym == 0.0:
        return OK, M.copy()
    return OK, 0.5 * (M + M.T)


@_jit
def _upper_cholesky_inverse(A):
    """``R^{-1}`` for ``A = R'R`` (R upper triangular), or an empty array if A is not
    positive definite."""
    n = A.shape[0]
    R = np.zeros((n, n))
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= R[k, j] * R[k, j]
        if not d > 0.0:
            return np.empty((0, 0))
        R[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            s = A[j, i]
            for k in range(j):
                s -= R[k, j] * R[k, i]
            R[j, i] = s / R[j, j]
    Rinv = np.zeros((n, n))
    for j in range(n):                      # back substitution, column j of R^{-1}
        Rinv[j, j] = 1.0 / R[j, j]
        for i in range(j - 1, -1, -1):
            s = 0.0
            for k in range(i + 1, j + 1):
                s += R[i, k] * Rinv[k, j]
            Rinv[i, j] = -s / R[i, i]
    return Rinv


@_jit
def _quad(M, v):
    """``v' M v`` (loops: a BLAS call costs more than the arithmetic at this size)."""
    return _bilinear(M, v, v)


@_jit
def _bilinear(M, u, v):
    """``u' M v``."""
    n = M.shape[0]
    out = 0.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += M[i, j] * v[j]
        out += u[i] * s
    return out


@_jit
def _at(m, Ph, Ch, c, tab, V, count, best):
    """Row of the table for multiplier m (computed once per m): the top eigenpair of
    ``Ph - m Ch``, ``D(m) = m c + max(lambda_max, 0)`` and its subgradient; ``best[0]`` is the
    row of the smallest D so far (``qcqp_dense._Dual.at``)."""
    for i in range(count[0]):
        if tab[i, M_] == m:
            return i
    i = count[0]
    count[0] += 1
    w, U = eigh(Ph - m * Ch)
    n = Ph.shape[0]
    for r in range(n):
        V[i, r] = U[r, n - 1]
    v = V[i]
    lam = w[n - 1]
    tab[i, M_], tab[i, LAM], tab[i, CV], tab[i, PV] = m, lam, _quad(Ch, v), _quad(Ph, v)
    tab[i, D_] = m * c + max(lam, 0.0)
    tab[i, S_] = c - tab[i, CV] if lam > 0 else c
    if best[0] < 0 or tab[i, D_] < tab[best[0], D_]:
        best[0] = i
    return i


@_jit
def _bracket(Ph, Ch, c, boundary, tab, V, count, best, flat, max_step):
    """(status, lo, hi) with ``s(lo) < 0 <= s(hi)``, lo = -1 in the boundary case when D
    decreases to the left with a flat subgradient (``qcqp_dense._bracket``)."""
    hi = _at(0.0, Ph, Ch, c, tab, V, count, best)
    step = 1.0
    if tab[hi, S_] < 0:
        lo, hi = hi, -1
        while hi < 0:
            t = _at(tab[lo, M_] + step, Ph, Ch, c, tab, V, count, best)
            if tab[t, S_] >= 0:
                hi = t
            else:
                lo = t
            step *= 2.0
            if step > max_step:
                return UNBOUNDED, lo, hi
        return OK, lo, hi
    lo = -1
    while lo < 0:
        t = _at(tab[hi, M_] - step, Ph, Ch, c, tab, V, count, best)
        if tab[t, S_] < 0:
            lo = t
        else:
            hi = t
            if boundary and tab[t, LAM] > 0 and abs(tab[t, S_]) <= flat:
                break
            if step > max_step:
                return NO_BRACKET, lo, hi
        step *= 2.0
    return OK, lo, hi


@_jit
def _offer(y, val, cand, cval):
    if val > cval[0]:
        cval[0] = val
        cand[:] = y


@_jit
def _combine(u, v, Ch, Ph, c, cand, cval):
    """Offer the best unit vector of span(u, v) with ``y'Cy = c`` (``qcqp_dense._combine``)."""
    v = v - (u @ v) * u
    nv = math.sqrt(v @ v)
    if nv < 1e-8:
        return
    v = v / nv
    a, b, e = _quad(Ch, u), _quad(Ch, v), _bilinear(Ch, u, v)
    mid, amp = 0.5 * (a + b), math.hypot(0.5 * (a - b), e)
    if amp == 0 or abs(c - mid) > amp:
        return
    base = math.atan2(e, 0.5 * (a - b))
    best_val = -np.inf
    best_y = u
    for sgn in (1.0, -1.0):
        two_phi = base + sgn * math.acos(max(-1.0, min(1.0, (c - mid) / amp)))
        y = math.cos(0.5 * two_phi) * u + math.sin(0.5 * two_phi) * v
        y = y * math.sqrt(c / _quad(Ch, y))
        val = _quad(Ph, y)
        if val > best_val:
            best_val, best_y = val, y
    _offer(best_y, best_val, cand, cval)


@_jit
def _from_bracket(lo, hi, Ph, Ch, c, tab, V, cand, cval):
    """Feasible candidates of a bracket (``qcqp_dense._Candidates.from_bracket``)."""
    for side in (lo, hi):
        if side >= 0 and tab[side, LAM] > 0 and tab[side, CV] >= c:
            r = c / tab[side, CV]
            _offer(V[side] * math.sqrt(r), r * tab[side, PV], cand, cval)
    if lo >= 0 and hi >= 0 and tab[hi, LAM] > 0 and tab[hi, CV] < c < tab[lo, CV]:
        _combine(V[lo], V[hi], Ch, Ph, c, cand, cval)


@_jit
def _from_top_eigenspace_of_C(Ph, Ch, c, cluster, cand, cval):
    """The boundary case (``qcqp_dense._Candidates.from_top_eigenspace_of_C``)."""
    evC, VC = eigh(Ch)
    n = Ch.shape[0]
    top = np.flatnonzero(evC >= 1.0 - cluster)
    E = np.empty((n, top.size))
    for j in range(top.size):
        E[:, j] = VC[:, top[j]]
    _, UE = eigh(E.T @ Ph @ E)
    v = E @ np.ascontiguousarray(UE[:, -1])
    cv = _quad(Ch, v)
    _offer(v * math.sqrt(c / cv), c / cv * _quad(Ph, v), cand, cval)


@_jit
def _next_multiplier(lo, hi, f_lo, f_hi, tab, safeguard):
    """Newton towards the kink, else an Illinois secant step, else bisection
    (``qcqp_dense._next_multiplier``)."""
    width = tab[hi, M_] - tab[lo, M_]
    if tab[hi, LAM] <= 0:
        m = tab[lo, M_] + tab[lo, LAM] / tab[lo, CV]
    else:
        m = tab[lo, M_] - f_lo * width / (f_hi - f_lo)
    margin = safeguard * width
    if not (tab[lo, M_] + margin <= m <= tab[hi, M_] - margin) or not math.isfinite(m):
        m = 0.5 * (tab[lo, M_] + tab[hi, M_])
    return m


@_jit
def _refine(lo, hi, Ph, Ch, c, tab, V, count, best, cand, cval, rtol, max_iter, safeguard):
    """Shrink the bracket until primal and dual agree to round-off (``qcqp_dense._refine``)."""
    f_lo, f_hi, kept = tab[lo, S_], tab[hi, S_], 0
    for _ in range(max_iter):
        b = best[0]
        if tab[b, D_] - cval[0] <= rtol * (1.0 + abs(tab[b, M_])):
            break
        mid = 0.5 * (tab[lo, M_] + tab[hi, M_])
        if mid <= tab[lo, M_] or mid >= tab[hi, M_]:
            break
        t = _at(_next_multiplier(lo, hi, f_lo, f_hi, tab, safeguard), Ph, Ch, c, tab, V, count,
                best)
        if tab[t, S_] < 0:
            lo, f_lo = t, tab[t, S_]
            if kept == 1:
                f_hi *= 0.5
            kept = 1
        else:
            hi, f_hi = t, tab[t, S_]
            if kept == -1:
                f_lo *= 0.5
            kept = -1
        _from_bracket(lo, hi, Ph, Ch, c, tab, V, cand, cval)


@_jit
def solve(P, C, A, cost, amplitude, tol, rtol, max_iter, consts):
    """The certified solve (``qcqp.solve_qcqp``'s steps 1 to 6).

    ``consts``: BOUNDARY_TOL, CLUSTER_TOL, FLAT_SUBGRADIENT, SAFEGUARD, MAX_STEP of
    :mod:`gaitsearch.optimization.qcqp`.  Returns ``(status, which, x, y'y, value, upper
    bound, mu, nu, amplitude used, boundary, iterations, kappa)``; ``which`` names the
    matrix (0, 1, 2 for P, C, A) of a NOT_FINITE or ASYMMETRIC status."""
    boundary_tol, cluster, flat, safeguard, max_step = consts
    n = P.shape[0]
    x = np.zeros(n)
    sP_, P = _symmetric(P)
    sC_, C = _symmetric(C)
    sA_, A = _symmetric(A)
    for which, status in enumerate((sP_, sC_, sA_)):
        if status != OK:
            return status, which, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, 0, 0.0
    # step 1: whiten
    Rinv = _upper_cholesky_inverse(A)
    if Rinv.shape[0] == 0:
        return NOT_PD, 2, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, 0, 0.0
    Pw, Cw = Rinv.T @ P @ Rinv, Rinv.T @ C @ Rinv
    Pw, Cw = 0.5 * (Pw + Pw.T), 0.5 * (Cw + Cw.T)
    kappa = eigh(Cw)[0][n - 1]
    chat = cost / amplitude / kappa if kappa > 0 else np.inf
    if not chat <= 1.0 + tol:
        return INFEASIBLE, 0, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, 0, kappa
    a_eff = max(1.0, chat)
    c = chat / a_eff
    wP = eigh(Pw)[0]
    sP = max(abs(wP[0]), abs(wP[n - 1]))
    if sP == 0.0:
        sP = 1.0
    Ph, Ch = Pw / sP, Cw / kappa
    boundary = c >= 1.0 - boundary_tol
    # steps 2-5: the dual, its bracket, candidates, refinement
    cap = 1 + int(math.log2(max_step)) + 2 + max_iter + 2
    tab = np.empty((cap, 6))
    V = np.empty((cap, n))
    count = np.zeros(1, dtype=np.int64)
    best = -np.ones(1, dtype=np.int64)
    status, lo, hi = _bracket(Ph, Ch, c, boundary, tab, V, count, best, flat, max_step)
    if status != OK:
        return status, 0, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, 0, kappa
    cand = np.zeros(n)
    cval = np.full(1, -np.inf)
    if boundary:
        _from_top_eigenspace_of_C(Ph, Ch, c, cluster, cand, cval)
    _from_bracket(lo, hi, Ph, Ch, c, tab, V, cand, cval)
    if lo >= 0:
        _refine(lo, hi, Ph, Ch, c, tab, V, count, best, cand, cval, rtol, max_iter, safeguard)
    if cval[0] == -np.inf:
        return NO_CANDIDATE, 0, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, 0, kappa
    # step 6: unwhiten
    x = math.sqrt(amplitude * a_eff) * (Rinv @ cand)
    x = x * math.sqrt(cost / _quad(C, x))
    b = best[0]
    amp_used = amplitude * a_eff
    return (OK, 0, x, cand @ cand, _quad(P, x), amp_used * sP * tab[b, D_],
            tab[b, M_] * sP / kappa, max(tab[b, LAM], 0.0) * sP, amp_used, boundary,
            count[0], kappa)
