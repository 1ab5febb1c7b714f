"""Matrix-vector products in double-double arithmetic, for the residuals of the Newton polish.

:mod:`gaitsearch.optimization.polish` needs ``M x`` with the float64 matrix M taken as exact
data and x held to more digits than float64 (its KKT residuals cancel terms up to
``|P - mu C| |x|``, 1e14 times the result at lam = 1e12).  numpy's long double product does it
without BLAS, at a few hundred megaflops; here every product ``M_ij x_j`` is formed exactly
(Dekker's splitting: ``a = a_hi + a_lo`` with 26-bit halves, so that ``a_hi b_hi`` and the
cross terms are exact in float64) and summed with Knuth's two-sum into a pair ``(hi, lo)``,
column by column so that the inner loop runs over contiguous rows.  The result carries about
100 bits (the error of the pair is that of summing ``n`` terms with unit round-off 2^-106,
against 2^-64 for long double).

Dekker, "A floating-point technique for extending the available precision", Numer. Math. 18
(1971); Knuth, TAOCP vol. 2, sec. 4.2.2.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.kernel_cache import njit

__all__ = ["matvec"]

SPLITTER = 134217729.0
"""2^27 + 1: ``c = SPLITTER a; a_hi = c - (c - a)`` keeps the upper 26 bits of a's mantissa."""


@njit(nogil=True)
def matvec(M, x_hi, x_lo):
    """``(y_hi, y_lo)`` with ``y_hi + y_lo = M (x_hi + x_lo)`` to about 2^-100 relative to
    ``|M| |x|``, for a symmetric M (read by rows as its columns, contiguous; |M| < 1e300)."""
    n = M.shape[0]
    y_hi = np.zeros(n)
    y_lo = np.zeros(n)
    for j in range(n):
        b = x_hi[j]
        bl = x_lo[j]
        c = SPLITTER * b
        b_hi = c - (c - b)
        b_lo = b - b_hi
        for i in range(n):
            a = M[j, i]
            c = SPLITTER * a
            a_hi = c - (c - a)
            a_lo = a - a_hi
            p = a * b
            e = ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
            s = y_hi[i] + p
            z = s - y_hi[i]
            y_lo[i] += ((y_hi[i] - (s - z)) + (p - z)) + (e + a * bl)
            y_hi[i] = s
    return y_hi, y_lo
