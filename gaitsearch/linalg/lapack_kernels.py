"""LAPACK's LU and Cholesky factorisations called from compiled kernels.

Numba binds LAPACK through SciPy's ``scipy.linalg.cython_lapack`` for its own ``np.linalg``
(the routines are found when first called, so the kernels that use them are cached as any
other); :func:`getrf` and :func:`potrf` call the same bindings directly, so that a compiled
Newton iteration can factorise its matrix, keep the factors and solve with them
(:func:`lu_solve`) without returning to Python.

The matrices are C-contiguous and symmetric: LAPACK reads the buffer as the transpose, which
is the same matrix.  Factors are left in LAPACK's (column-major) layout, so the factor's entry
(i, j) is ``a[j, i]``.
"""
from __future__ import annotations

import numpy as np
from numba.core import types
from numba.np.linalg import ensure_lapack

from gaitsearch.kernel_cache import njit

__all__ = ["getrf", "lu_solve", "potrf"]

ensure_lapack()
_XGETRF = types.ExternalFunction("numba_xxgetrf", types.intc(
    types.char, types.intp, types.intp, types.CPointer(types.float64), types.intp,
    types.CPointer(types.intc)))
_XPOTRF = types.ExternalFunction("numba_xxpotrf", types.intc(
    types.char, types.char, types.intp, types.CPointer(types.float64), types.intp))
_DOUBLE = 100       # ord("d")
_UPPER = 85         # ord("U")


@njit(nogil=True)
def getrf(a, ipiv):
    """LU factorisation with partial pivoting of the symmetric C-contiguous float64 ``a`` in
    place (LAPACK dgetrf), pivots into ``ipiv`` (int32, 1-based); returns LAPACK's info
    (> 0: an exact zero pivot, the factors are complete but singular)."""
    n = a.shape[0]
    return _XGETRF(_DOUBLE, n, n, a.ctypes, n, ipiv.ctypes)


@njit(nogil=True)
def lu_solve(lu, ipiv, b):
    """Solve ``a x = b`` in place in b from :func:`getrf`'s factors of a (the row interchanges,
    then the unit lower and the upper triangle, each read along contiguous rows of ``lu``)."""
    n = lu.shape[0]
    for k in range(n):
        p = ipiv[k] - 1
        if p != k:
            b[k], b[p] = b[p], b[k]
    for j in range(n):
        bj = b[j]
        if bj != 0.0:
            for i in range(j + 1, n):
                b[i] -= lu[j, i] * bj
    for j in range(n - 1, -1, -1):
        b[j] /= lu[j, j]
        bj = b[j]
        if bj != 0.0:
            for i in range(j):
                b[i] -= lu[j, i] * bj


@njit(nogil=True)
def potrf(a):
    """Cholesky factorisation of the symmetric C-contiguous float64 ``a`` in place (LAPACK
    dpotrf); returns LAPACK's info (0: positive definite)."""
    n = a.shape[0]
    return _XPOTRF(_DOUBLE, _UPPER, n, a.ctypes, n)
