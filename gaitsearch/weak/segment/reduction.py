"""The constrained coefficients of a segment discretisation: an orthonormal basis of the (W, U)
spline coefficients that satisfy the linear constraints of the admissible controls
(:mod:`gaitsearch.weak.segment.constraints`), in coefficients scaled by the amplitude of each
B-spline (:mod:`gaitsearch.weak.segment.forms`, module docstring).
"""
from __future__ import annotations

import math

import numpy as np

from gaitsearch.kernel_cache import njit
from gaitsearch.linalg.lapack_kernels import gesdd
from gaitsearch.linalg.sums import numpy_sum
from gaitsearch.weak.segment.constraints import constraint_rows
from gaitsearch.weak.segment.splines import _basis_derivatives

__all__ = ["reduction"]


def reduction(D, lam, rule, inv, lam_k, parts=False):
    """Real (n, m) matrix T whose columns span the constrained space, columns scaled by the
    amplitude of each basis function on the rule (side, d, w) (both halves, the same d on
    each); ``inv`` = 1/kappa, ``lam_k`` = lam/kappa.  With ``parts``: ``(dsc, N)``, N with
    orthonormal columns and ``T = dsc[:, None] * N`` (the orthogonal projection onto the
    constrained space in the scaled coefficients ``c / dsc`` is ``N N'``)."""
    w = rule[2][:rule[2].size // 2]
    d = rule[1][:w.size]
    p = D.p
    d = np.ascontiguousarray(d)
    fW, vW = _basis_derivatives(D.W.half.knots, p, d, 3)
    fU, vU = _basis_derivatives(D.U.half.knots, p, d, 1)
    tW, tU = D.W.half.knots, D.U.half.knots
    dsc, Vh, rank, rows, info = _constrained(
        fW, np.abs(vW[1] - inv * vW[3]), fU, np.abs(lam_k * vU[1]), vU[0],
        np.ascontiguousarray(w), d, tW, tU, p, D.W.smooth, D.U.smooth, float(lam))
    if info != 0:
        raise np.linalg.LinAlgError(f"the SVD of the constraints failed (info {info})")
    if rank != rows:
        raise RuntimeError(f"constraints are degenerate (rank {rank} of {rows})")
    N = Vh[rank:].T
    return (dsc, N) if parts else dsc[:, None] * N


@njit(nogil=True)
def _constrained(fW, aW, fU, aU, u, w, d, tW, tU, p, smooth_W, smooth_U, lam):
    """``(dsc, Vh, rank, rows, info)`` of :func:`reduction`: the column scales
    (:func:`_amplitude_scales`), the constraint rows (:mod:`~gaitsearch.weak.segment.constraints`)
    times them, each row normalised (its norm summed as numpy sums, :func:`~gaitsearch.linalg.sums.numpy_sum`), their
    SVD's full Vh (LAPACK dgesdd) and numerical rank (singular values above 1e-12 of the
    largest), the number of rows and LAPACK's info."""
    dsc = _amplitude_scales(fW, aW, fU, aU, u, w, tW.size - p - 1, tU.size - p - 1)
    Cs = constraint_rows(tW, tU, p, smooth_W, smooth_U, lam, d, w)
    sq = np.empty(Cs.shape[1])
    for i in range(Cs.shape[0]):
        for j in range(Cs.shape[1]):
            Cs[i, j] *= dsc[j]
            sq[j] = Cs[i, j] * Cs[i, j]
        norm = math.sqrt(numpy_sum(sq, 0, sq.size))
        for j in range(Cs.shape[1]):
            Cs[i, j] /= norm
    s, Vh, info = gesdd(Cs)     # LAPACK's dgesdd, optimal workspace, as scipy.linalg.svd calls it
    rank = 0
    for v in s:
        if v > 1e-12 * s[0]:
            rank += 1
    return dsc, Vh, rank, Cs.shape[0], info


@njit(nogil=True)
def _amplitude_scales(fW, aW, fU, aU, u, w, hW, hU):
    """The column scales of :func:`reduction`, ``1 / sqrt(amplitude)`` of each basis function
    of (W left, W right, U left, U right) on the half's rule (weights w at the points of the
    values, B-splines from fW, fU): ``aW^2 = |W' - W^(3) / kappa|^2`` of each W B-spline and
    ``aU^2 + u^2 = |lam/kappa U'|^2 + U^2`` of each U one, summed point by point (as
    ``np.bincount`` of ``w |.|^2`` sums them; the moduli are numpy's, whose complex absolute
    value is not the C library's hypot to the last bit)."""
    dW, dU = np.zeros(hW), np.zeros(hU)
    for q in range(w.size):
        for i in range(aW.shape[1]):
            a = aW[q, i]
            dW[fW[q] + i] += w[q] * (a * a)
        for i in range(aU.shape[1]):
            a, b = aU[q, i], u[q, i]
            dU[fU[q] + i] += w[q] * (a * a + b * b)
    out = np.empty(2 * hW + 2 * hU)
    for j in range(hW):
        s = 1.0 / math.sqrt(max(dW[j] / 2, 1e-300))
        out[j], out[hW + j] = s, s            # the same on both halves (|sign| = 1)
    for j in range(hU):
        s = 1.0 / math.sqrt(max(dU[j] / 2, 1e-300))
        out[2 * hW + j], out[2 * hW + hU + j] = s, s
    return out
