"""The linear constraints of the segment space (:mod:`gaitsearch.weak.segment.forms`, module
docstring) on the (W, U) spline coefficients of a
:class:`~gaitsearch.weak.segment.forms.SegmentDiscretisation`: W and W' periodic, the jump of
W'' across the seam tied to that of U (``W''(1/2) - W''(-1/2) = -lam (U(1/2) - U(-1/2))``),
zero means of U and W, and the halves matched at y = 0 (C^2 for W, C^0 for U).  The rows are
point values of B-spline derivatives and Gauss sums of the B-splines, formed in one compiled
pass.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.kernel_cache import njit
from gaitsearch.weak.segment.splines import _basis_derivatives

__all__ = ["constraint_rows"]


@njit(nogil=True)
def constraint_rows(tW, tU, p, smooth_W, smooth_U, lam, d, w):
    """The real constraint rows on (W, U) coefficients (module docstring) from the knots of one
    half of W and of U (degree p) and a Gauss rule (d, w) of one half: W's
    seam jumps of the derivatives 0, 1, 2 (the last with lam times U's), the integrals of U and
    of W, and the mismatches at y = 0 of W's derivatives up to ``smooth_W`` and U's up to
    ``smooth_U``; W's columns (left half, right half) first, then U's."""
    hW, hU = tW.size - p - 1, tU.size - p - 1
    nW = 2 * hW
    rows = np.zeros((7 + smooth_W + smooth_U, nW + 2 * hU))
    _jump_rows(rows, 0, 0, tW, p, 0.0, 2, hW, 1.0)
    _jump_rows(rows, 2, nW, tU, p, 0.0, 0, hU, lam)
    _integral_row(rows, 3, nW, tU, p, d, w, hU)
    _integral_row(rows, 4, 0, tW, p, d, w, hW)
    _jump_rows(rows, 5, 0, tW, p, 0.5, smooth_W, hW, 1.0)
    _jump_rows(rows, 6 + smooth_W, nW, tU, p, 0.5, smooth_U, hU, 1.0)
    return rows


@njit(nogil=True)
def _jump_rows(rows, row, col, t, p, d0, nu_max, h, scale):
    """Into ``rows[row + nu, col:col + 2 h]``, nu = 0 .. nu_max: ``scale`` times the y-derivative
    nu at distance d0 on the right half minus that on the left half (at d0 = 0 the seam jumps,
    at 1/2 the mismatch at y = 0); d/dy = -d/dd on the right."""
    first, ders = _basis_derivatives(t, p, np.array([d0]), nu_max)
    sign = 1.0
    for nu in range(nu_max + 1):
        for i in range(p + 1):
            v = ders[nu, 0, i]
            rows[row + nu, col + first[0] + i] = scale * -v
            rows[row + nu, col + h + first[0] + i] = scale * (sign * v)
        sign = -sign


@njit(nogil=True)
def _integral_row(rows, row, col, t, p, d, w, h):
    """Into ``rows[row, col:col + 2 h]``: the integral over the segment (both halves) of each
    basis function, from the half's rule (d, w)."""
    first, ders = _basis_derivatives(t, p, d, 0)
    r = np.zeros(h)
    for q in range(d.size):
        for i in range(p + 1):
            r[first[q] + i] += w[q] * ders[0, q, i]
    for j in range(h):
        rows[row, col + j] = r[j]
        rows[row, col + h + j] = r[j]
