"""The spaces of several degrees on one mesh from one set of forms, in nested coordinates.

On a fixed mesh the constrained spaces of degree p nest, ``V_p0 in V_p0+1 in ... in V_p1``
(:mod:`gaitsearch.weak.segment.forms`: a C^2 spline of degree p is one of degree p + 1, a C^0
one too, and the constraints are conditions on the functions).  :func:`nested_spaces` writes
V_p1 in a basis whose leading columns span each V_p, whitens it in the amplitude inner product
by a QR factorisation whose pivoting stays inside the blocks ``V_p minus V_p-1`` (Householder
reflections of each block applied to the blocks after it), and forms P, C_mech, C_chem and A
once, on V_p1's quadrature rules, which are exact for every V_p.  The whitened coordinates then
nest as well: the first ``r_p`` of them span V_p, so the forms of V_p are the leading
``r_p x r_p`` blocks of V_p1's and the optimum of V_p is a start for V_p+1 with zeros
appended.  This replaces the Gram products of every degree below p1 (in exact arithmetic
the leading blocks are the forms that :func:`~gaitsearch.weak.segment.forms.harmonic_space`
gives at that degree, in other whitened coordinates of the same space).

The basis is built upwards: the basis of V_p-1 (spline coefficients of degree p - 1) is raised
to degree p (:func:`elevation`: the coefficients of each B-spline of degree p - 1 in those of
degree p on the same knots, fitted at p + 1 Gauss points a cell, where the fit is exact),
written in the orthonormal coordinates of V_p's constrained coefficients
(:func:`~gaitsearch.weak.segment.forms.reduction`; the orthogonal projection there also
removes the fit's round-off from the constraints), and completed by the orthogonal complement
of those coordinates.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.kernel_cache import njit
from gaitsearch.linalg.lapack_kernels import geqrf, gelsy, ormqr, zgeqp3, ztrcon, ztrtri, zunmqr
from gaitsearch.weak.segment.forms import (RCOND, HarmonicSpace, SegmentDiscretisation,
                                           amplitude_roots, field_coefficients, reduction,
                                           whitened_forms)
from gaitsearch.weak.segment.splines import _basis_derivatives, gauss_rule, half_rule

__all__ = ["nested_spaces", "elevation", "raised"]


def elevation(low: SegmentDiscretisation, top: SegmentDiscretisation, d=None):
    """``(X_W, X_U)``: per half, the real matrices with ``spline_top(X c) = spline_low(c)`` for the
    W and the U coefficients c of one half of ``low`` (same half-mesh, ``low.p <= top.p``): the
    least-squares fit of the low B-splines by the top ones at ``top.p + 1`` Gauss points a cell
    (exact: the low space lies in the top one; ``d``: those points, when the caller has them;
    LAPACK's dgelsy with rcond eps, in one compiled call).  The same on both halves;
    :func:`raised` applies them to (W, U) coefficients."""
    if not np.array_equal(low.dnodes, top.dnodes) or low.p > top.p:
        raise ValueError("elevation needs the same half-mesh and low.p <= top.p")
    if d is None:
        d, _ = gauss_rule(top.dnodes, top.p + 1)
    XW, XU, info = _elevation(top.W.half.knots, low.W.half.knots, top.U.half.knots,
                              low.U.half.knots, top.p, low.p, np.ascontiguousarray(d))
    if info != 0:
        raise np.linalg.LinAlgError(f"dgelsy failed (info {info})")
    return XW, XU


_EPS = float(np.finfo(float).eps)


@njit(nogil=True)
def _elevation(tW_top, tW_low, tU_top, tU_low, p_top, p_low, d):
    """:func:`elevation`'s ``(X_W, X_U, info)`` from the knots of one half of each space."""
    out = []
    info = 0
    for t_top, t_low in ((tW_top, tW_low), (tU_top, tU_low)):
        f_top, v_top = _basis_derivatives(t_top, p_top, d, 0)
        f_low, v_low = _basis_derivatives(t_low, p_low, d, 0)
        x, _, inf = gelsy(_dense(f_top, v_top[0], t_top.size - p_top - 1),
                          _dense(f_low, v_low[0], t_low.size - p_low - 1), _EPS)
        info = max(info, abs(inf))
        out.append(x)
    return out[0], out[1], info


def raised(low: SegmentDiscretisation, top: SegmentDiscretisation, C, d=None):
    """The (W, U) coefficients on ``top`` of the splines whose coefficients on ``low`` are the
    columns of C (:func:`elevation`, ``d`` its points or None; halves left then right, W then
    U, as the discretisations order them)."""
    XW, XU = elevation(low, top, d)
    hW, hU = low.W.half.size, low.U.half.size
    parts = [C[:hW], C[hW:2 * hW], C[2 * hW:2 * hW + hU], C[2 * hW + hU:]]
    return np.vstack([XW @ parts[0], XW @ parts[1], XU @ parts[2], XU @ parts[3]])


@njit(nogil=True)
def _dense(first, vals, size):
    """The (m, size) matrix whose row q holds ``vals[q]`` in columns ``first[q] ...``."""
    m, k1 = vals.shape
    out = np.zeros((m, size))
    for q in range(m):
        for i in range(k1):
            out[q, first[q] + i] = vals[q, i]
    return out


def nested_spaces(top: SegmentDiscretisation, lam, Omega, p_low, rcond=RCOND):
    """The :class:`~gaitsearch.weak.segment.forms.HarmonicSpace` of each degree p = p_low ..
    top.p on top's mesh for one harmonic (Omega), all in top's spline coefficients and nested
    whitened coordinates (module docstring); or None when the whitening of the blocks is not
    well conditioned (1-norm condition estimate of its triangle above ``1/rcond``: the caller
    then forms each degree on its own, where directions can be dropped)."""
    inv, lam_k, iom_k = field_coefficients(lam, Omega)
    rule = half_rule(top.dnodes, top.p + 1)
    H, sizes, below = None, [], None
    for p in range(p_low, top.p + 1):
        D = top if p == top.p else SegmentDiscretisation(top.dnodes, p)
        rule_p = rule if p == top.p else half_rule(D.dnodes, p + 1)
        d_rule = rule_p[1][:rule_p[1].size // 2]      # p + 1 Gauss points a cell, one half
        dsc, N = reduction(D, lam, rule_p, inv, lam_k, parts=True)
        if H is None:
            a = np.eye(N.shape[1])
        else:     # V_{p-1} in V_p's orthonormal coordinates, and their complement there
            low = N.T @ (raised(below, D, H, d_rule) / dsc[:, None])
            a = np.hstack([low, _complement(low)])
        H, below = dsc[:, None] * (N @ a), D
        sizes.append(H.shape[1])
    B = amplitude_roots(top, rule[1][:rule[1].size // 2], rule[2], H, inv, lam_k)
    whitened = _block_whitening(B, sizes, rcond)
    if whitened is None:
        return None
    perm, R, V = whitened
    Hp = H[:, perm]
    Q = (Hp @ V.real) + 1j * (Hp @ V.imag)
    M = whitened_forms(top, lam, Q, rule, inv, lam_k, iom_k)
    basis = B[:, perm]
    return [HarmonicSpace({k: v[:r, :r] for k, v in M.items()}, Q[:, :r],
                          (basis[:, :r], R[:r, :r]), rule) for r in sizes]


def _complement(X):
    """Orthonormal columns spanning the orthogonal complement of the range of X (m, k), k < m,
    of full column rank: the last m - k columns of the Q of its QR factorisation, from its
    Householder reflections (LAPACK geqrf, ormqr) without forming the first k, in one
    compiled call."""
    out, info = _complement_kernel(np.ascontiguousarray(X.T))
    if info != 0:
        raise np.linalg.LinAlgError("QR factorisation failed")
    return out.T


@njit(nogil=True)
def _complement_kernel(Xt):
    """:func:`_complement` of the Fortran (m, k) matrix held by the C array Xt (k, m):
    ``(E, info)``, E (m - k, m) holding the Fortran (m, m - k) complement."""
    k, m = Xt.shape
    tau, info = geqrf(Xt, max(1, k) * 64)
    E = np.zeros((m - k, m))
    for j in range(m - k):
        E[j, k + j] = 1.0
    info2 = ormqr("L", "N", Xt, tau, E, max(1, m - k) * 64 + 4160)
    return E, max(abs(info), abs(info2))


def _block_whitening(B, sizes, rcond):
    """``(perm, R, V)`` with ``B[:, perm] = Q_B R``, Q_B orthonormal, R upper triangular and
    ``V = R^-1``, the columns pivoted only within the blocks ``sizes[i - 1] .. sizes[i]`` (so
    the leading ``sizes[i]`` columns of ``B[:, perm]`` span those of B); None when R's 1-norm
    condition estimate exceeds ``1/rcond`` or a factorisation fails.  Each block is factorised
    by LAPACK's pivoted QR (zgeqp3) on the rows its predecessors left, and its reflections are
    applied to the blocks after it (zunmqr); the estimate is ztrcon's, the inverse ztrtri's,
    all in one compiled call."""
    perm, R, V, rc, info = _whitened_blocks(np.ascontiguousarray(B.T, dtype=complex),
                                            np.asarray(sizes, dtype=np.int64))
    return (perm, R, V) if info == 0 and rc > rcond else None


@njit(nogil=True)
def _whitened_blocks(Bt, sizes):
    """:func:`_block_whitening` of the Fortran (rows, m) matrix B held by the C array Bt:
    ``(perm, R, V, rcond, info)`` (info nonzero: a block with more columns than rows left, or
    LAPACK's)."""
    m, rows = Bt.shape
    work = Bt.copy()                       # work[j, i] is B's (i, j), reflected in place
    R = np.zeros((m, m), dtype=np.complex128)
    perm = np.arange(m)
    V = np.zeros((m, m), dtype=np.complex128)
    start = 0
    for end in sizes:
        k = end - start
        if k > rows - start:
            return perm, R, V, 0.0, -1
        qr = np.ascontiguousarray(work[start:end, start:])
        jpvt, tau, info = zgeqp3(qr, (k + 1) * 64)
        if info != 0:
            return perm, R, V, 0.0, info
        piv = jpvt - 1
        for i in range(k):
            for j in range(i, k):
                R[start + i, start + j] = qr[j, i]
        above = R[:start, start:end].copy()
        for j in range(k):
            R[:start, start + j] = above[:, piv[j]]
            perm[start + j] = start + piv[j]
        if end < m:
            c = np.ascontiguousarray(work[end:, start:])
            info = zunmqr("L", "C", qr, tau, c, (m - end) * 64 + 4160)
            if info != 0:
                return perm, R, V, 0.0, info
            for j in range(m - end):
                for i in range(k):
                    R[start + i, end + j] = c[j, i]
            work[end:, start:] = c
        start = end
    Rt = np.ascontiguousarray(R.T)                 # Fortran order of R
    rc, info = ztrcon(Rt)
    if info != 0:
        return perm, R, V, rc, info
    info = ztrtri(Rt)
    V[:, :] = Rt.T
    return perm, R, V, rc, info
