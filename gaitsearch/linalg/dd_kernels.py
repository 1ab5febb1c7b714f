"""Matrix-vector products in double-double arithmetic, for the residuals of the Newton polish.

:mod:`gaitsearch.optimization.polish` needs ``M x`` with the float64 matrix M taken as exact
data and x held to more digits than float64 (its KKT residuals cancel terms up to
``|P - mu C| |x|``, 1e14 times the result at lam = 1e12).  numpy's long double product does it
without BLAS, at a few hundred megaflops; here every product ``M_ij x_j`` is formed exactly
(``p = fl(a b)`` and its error ``a b - p``, which is a float64, by one fused multiply-add,
:func:`fma`) and summed with Knuth's two-sum into a pair ``(hi, lo)``,
column by column so that the inner loop runs over contiguous rows.  The result carries about
100 bits (the error of the pair is that of summing ``n`` terms with unit round-off 2^-106,
against 2^-64 for long double).  :func:`matvec3` forms the products with three matrices in one
pass; :func:`two_sum`, :func:`add` and :func:`mul` are the scalar operations on such pairs
(Dekker's add2 and mul2) that the compiled Newton iteration of the polish works with.

The error of a product by one fused multiply-add is the same float64 as by Dekker's splitting
(``a = a_hi + a_lo`` with 26-bit halves; both are exact), at half the operations (measured: a
matrix-vector product of n = 158 in 6.9 against 11.4 us, identical to the last bit;
tuned: see docs/tuning.md); the tests hold it against exact rational arithmetic.  Where the
processor has no fused multiply-add, LLVM calls the C library's ``fma``, exact as well.

Dekker, "A floating-point technique for extending the available precision", Numer. Math. 18
(1971); Knuth, TAOCP vol. 2, sec. 4.2.2.
"""
from __future__ import annotations

import numpy as np

from numba.core import types
from numba.extending import intrinsic

from gaitsearch.kernel_cache import njit

__all__ = ["matvec", "matvec3", "two_sum", "add", "mul", "fma"]


@intrinsic
def fma(typingctx, a, b, c):
    """``a b + c`` rounded once (LLVM's ``llvm.fma.f64``), for float64 a, b, c in compiled
    code: ``fma(a, b, -fl(a b))`` is the exact error of the product."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)
    return sig, codegen


@njit(nogil=True)
def matvec(M, x_hi, x_lo):
    """``(y_hi, y_lo)`` with ``y_hi + y_lo = M (x_hi + x_lo)`` to about 2^-100 relative to
    ``|M| |x|``, for a symmetric M (read by rows as its columns, contiguous)."""
    n = M.shape[0]
    y_hi = np.zeros(n)
    y_lo = np.zeros(n)
    for j in range(n):
        _add_column(M, j, x_hi[j], x_lo[j], y_hi, y_lo)
    return y_hi, y_lo


@njit(nogil=True)
def matvec3(P, C, A, x_hi, x_lo):
    """:func:`matvec` of the three symmetric matrices P, C, A with the same x, in one pass:
    ``(Px_hi, Px_lo, Cx_hi, Cx_lo, Ax_hi, Ax_lo)``."""
    n = P.shape[0]
    out = np.zeros((6, n))
    for j in range(n):
        _add_column(P, j, x_hi[j], x_lo[j], out[0], out[1])
        _add_column(C, j, x_hi[j], x_lo[j], out[2], out[3])
        _add_column(A, j, x_hi[j], x_lo[j], out[4], out[5])
    return out[0], out[1], out[2], out[3], out[4], out[5]


@njit(nogil=True)
def _add_column(M, j, b, bl, y_hi, y_lo):
    """``(y_hi, y_lo) += M[j] (b + bl)``: each product exact (:func:`fma`), summed by Knuth's
    two-sum into the pairs."""
    for i in range(M.shape[0]):
        a = M[j, i]
        p = a * b
        e = fma(a, b, -p)
        s = y_hi[i] + p
        z = s - y_hi[i]
        y_lo[i] += ((y_hi[i] - (s - z)) + (p - z)) + (e + a * bl)
        y_hi[i] = s


@njit(nogil=True)
def two_sum(a, b):
    """``(s, e)`` with ``s = fl(a + b)`` and ``s + e = a + b`` exactly (Knuth)."""
    s = a + b
    z = s - a
    return s, (a - (s - z)) + (b - z)


@njit(nogil=True)
def _two_prod(a, b):
    """``(p, e)`` with ``p = fl(a b)`` and ``p + e = a b`` exactly (:func:`fma`)."""
    p = a * b
    return p, fma(a, b, -p)


@njit(nogil=True)
def add(a_hi, a_lo, b_hi, b_lo):
    """The pair nearest to ``(a_hi + a_lo) + (b_hi + b_lo)`` (Dekker's add2)."""
    s, e = two_sum(a_hi, b_hi)
    e += a_lo + b_lo
    hi = s + e
    return hi, e - (hi - s)


@njit(nogil=True)
def mul(a_hi, a_lo, b_hi, b_lo):
    """The pair nearest to ``(a_hi + a_lo) (b_hi + b_lo)`` (Dekker's mul2)."""
    p, e = _two_prod(a_hi, b_hi)
    e += a_hi * b_lo + a_lo * b_hi
    hi = p + e
    return hi, e - (hi - p)
