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
from gaitsearch.weak.segment.constraints import constraints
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
    dsc = _amplitude_scales(fW, np.abs(vW[1] - inv * vW[3]), fU, np.abs(lam_k * vU[1]), vU[0],
                            np.ascontiguousarray(w), D.W.half.size, D.U.half.size)
    Cs = constraints(D, lam, rule) * dsc
    Cs /= np.linalg.norm(Cs, axis=1, keepdims=True)
    s, Vh, info = gesdd(Cs)     # LAPACK's dgesdd, optimal workspace, as scipy.linalg.svd calls it
    if info != 0:
        raise np.linalg.LinAlgError(f"the SVD of the constraints failed (info {info})")
    rank = int(np.sum(s > 1e-12 * s[0]))
    if rank != Cs.shape[0]:
        raise RuntimeError(f"constraints are degenerate (rank {rank} of {Cs.shape[0]})")
    N = Vh[rank:].T
    return (dsc, N) if parts else dsc[:, None] * N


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
