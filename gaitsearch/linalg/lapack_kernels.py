"""LAPACK called from compiled kernels: LU and Cholesky factorisations, QR factorisations and
the products with their Q, the SVD and least squares.

Numba binds LAPACK through SciPy's ``scipy.linalg.cython_lapack`` for its own ``np.linalg``
(the routines are found when first called, so the kernels that use them are cached as any
other); :func:`getrf` and :func:`potrf` call the same bindings directly, so that a compiled
Newton iteration can factorise its matrix, keep the factors and solve with them
(:func:`lu_solve`) without returning to Python.  :func:`geqrf`, :func:`ormqr`, :func:`gelsy`
and :func:`gesdd`, :func:`top_eigenpair`, :func:`zgeqp3`, :func:`zunmqr`, :func:`ztrcon`,
:func:`ztrtri` call the Fortran routines of ``scipy.linalg.cython_lapack`` themselves (the
library behind ``scipy.linalg.lapack``, so the same results as its wrappers give with the
same arguments): their addresses are registered with LLVM under names of their own at
import, which the cached kernels resolve when they are loaded.  Their matrices are
Fortran-ordered, i.e. C-contiguous arrays holding the transpose.

The matrices are C-contiguous and symmetric: LAPACK reads the buffer as the transpose, which
is the same matrix.  Factors are left in LAPACK's (column-major) layout, so the factor's entry
(i, j) is ``a[j, i]``.
"""
from __future__ import annotations

import numpy as np
import llvmlite.binding as llvm
from numba.core import types
from numba.extending import get_cython_function_address
from numba.np.linalg import ensure_lapack

from gaitsearch.kernel_cache import njit

__all__ = ["getrf", "lu_solve", "potrf", "geqrf", "ormqr", "gelsy", "gesdd", "top_eigenpair",
           "zgeqp3", "zunmqr", "ztrcon", "ztrtri"]

ensure_lapack()
_XGETRF = types.ExternalFunction("numba_xxgetrf", types.intc(
    types.char, types.intp, types.intp, types.CPointer(types.float64), types.intp,
    types.CPointer(types.intc)))
_XPOTRF = types.ExternalFunction("numba_xxpotrf", types.intc(
    types.char, types.char, types.intp, types.CPointer(types.float64), types.intp))
_DOUBLE = 100       # ord("d")
_UPPER = 85         # ord("U")

_I, _D, _C, _Z = (types.CPointer(t) for t in (types.int32, types.float64, types.uint8,
                                                types.complex128))


def _fortran(name, *args):
    """The Fortran routine ``name`` of scipy.linalg.cython_lapack as a compiled external
    function (every argument a pointer), registered with LLVM as ``gaitsearch_<name>``."""
    symbol = f"gaitsearch_{name}"
    llvm.add_symbol(symbol, get_cython_function_address("scipy.linalg.cython_lapack", name))
    return types.ExternalFunction(symbol, types.void(*args))


_DGEQRF = _fortran("dgeqrf", _I, _I, _D, _I, _D, _D, _I, _I)
_DORMQR = _fortran("dormqr", _C, _C, _I, _I, _I, _D, _I, _D, _D, _I, _D, _I, _I)
_DGELSY = _fortran("dgelsy", _I, _I, _I, _D, _I, _D, _I, _I, _D, _I, _D, _I, _I)
_DGESDD = _fortran("dgesdd", _C, _I, _I, _D, _I, _D, _D, _I, _D, _I, _D, _I, _I, _I)
_ZGEQP3 = _fortran("zgeqp3", _I, _I, _Z, _I, _I, _Z, _Z, _I, _D, _I)
_ZUNMQR = _fortran("zunmqr", _C, _C, _I, _I, _I, _Z, _I, _Z, _Z, _I, _Z, _I, _I)
_ZTRCON = _fortran("ztrcon", _C, _C, _C, _I, _Z, _I, _D, _Z, _D, _I)
_ZTRTRI = _fortran("ztrtri", _C, _C, _I, _Z, _I, _I)
_ZHEEVR = _fortran("zheevr", _C, _C, _C, _I, _Z, _I, _D, _D, _I, _I, _D, _I, _D, _Z, _I, _I, _Z,
                   _I, _D, _I, _I, _I, _I)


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


@njit(nogil=True)
def _ints(*values):
    out = np.empty(len(values), dtype=np.int32)
    for i, v in enumerate(values):
        out[i] = v
    return out


@njit(nogil=True)
def geqrf(a, lwork):
    """QR factorisation (LAPACK dgeqrf) in place of the Fortran (m, n) matrix held by the C
    array ``a`` of shape (n, m), with the workspace ``lwork``; returns ``(tau, info)``."""
    n, m = a.shape
    tau = np.empty(min(m, n))
    work = np.empty(max(1, lwork))
    iv = _ints(m, n, max(1, m), lwork, 0)
    _DGEQRF(iv[0:].ctypes, iv[1:].ctypes, a.ctypes, iv[2:].ctypes, tau.ctypes, work.ctypes,
            iv[3:].ctypes, iv[4:].ctypes)
    return tau, iv[4]


@njit(nogil=True)
def ormqr(side, trans, qr, tau, c, lwork):
    """``c <- op(Q) c`` (side ``"L"``) or ``c op(Q)`` (``"R"``), Q the orthogonal factor of
    :func:`geqrf`'s ``(qr, tau)``, op given by trans (``"N"``, ``"T"``), in place of the Fortran
    matrix held by the C array c (LAPACK dormqr, workspace lwork); returns info."""
    n, m = c.shape
    k = tau.size
    work = np.empty(max(1, lwork))
    flags = np.empty(2, dtype=np.uint8)
    flags[0], flags[1] = ord(side), ord(trans)
    iv = _ints(m, n, k, max(1, qr.shape[1]), max(1, m), lwork, 0)
    _DORMQR(flags[0:].ctypes, flags[1:].ctypes, iv[0:].ctypes, iv[1:].ctypes, iv[2:].ctypes,
            qr.ctypes, iv[3:].ctypes, tau.ctypes, c.ctypes, iv[4:].ctypes, work.ctypes,
            iv[5:].ctypes, iv[6:].ctypes)
    return iv[6]


@njit(nogil=True)
def gelsy(a, b, rcond):
    """The least-squares solution of ``a x = b`` by LAPACK's dgelsy (complete orthogonal
    factorisation with column pivoting, rank by ``rcond``, the optimal workspace), as
    ``scipy.linalg.lapack.dgelsy`` computes it: a (m, n) and b (m, nrhs) float arrays, m >= n;
    returns ``(x, rank, info)``, x of shape (n, nrhs)."""
    m, n = a.shape
    nrhs = b.shape[1]
    af = np.ascontiguousarray(a.T)                  # Fortran (m, n)
    bf = np.ascontiguousarray(b.T)                  # Fortran (m, nrhs)
    jpvt = np.zeros(n, dtype=np.int32)
    rc = np.array([rcond])
    iv = _ints(m, n, nrhs, max(1, m), max(1, m), -1, 0, 0)
    query = np.empty(1)
    _DGELSY(iv[0:].ctypes, iv[1:].ctypes, iv[2:].ctypes, af.ctypes, iv[3:].ctypes, bf.ctypes,
            iv[4:].ctypes, jpvt.ctypes, rc.ctypes, iv[6:].ctypes, query.ctypes, iv[5:].ctypes,
            iv[7:].ctypes)
    iv[5] = int(query[0])
    work = np.empty(max(1, iv[5]))
    _DGELSY(iv[0:].ctypes, iv[1:].ctypes, iv[2:].ctypes, af.ctypes, iv[3:].ctypes, bf.ctypes,
            iv[4:].ctypes, jpvt.ctypes, rc.ctypes, iv[6:].ctypes, work.ctypes, iv[5:].ctypes,
            iv[7:].ctypes)
    return np.ascontiguousarray(bf[:, :n].T), iv[6], iv[7]


@njit(nogil=True)
def gesdd(a):
    """The singular value decomposition ``a = U diag(s) Vh`` of the (m, n) float array a with
    the full U and Vh (LAPACK dgesdd, jobz "A", the optimal workspace), as
    ``scipy.linalg.lapack.dgesdd(a, compute_uv=1, full_matrices=1)`` computes it; returns
    ``(s, Vh, info)`` (U is computed and dropped)."""
    m, n = a.shape
    af = np.ascontiguousarray(a.T)
    s = np.empty(min(m, n))
    u = np.empty((m, m))
    vt = np.empty((n, n))                           # Fortran (n, n): vt.T is Vh
    iwork = np.empty(8 * min(m, n), dtype=np.int32)
    job = np.empty(1, dtype=np.uint8)
    job[0] = ord("A")
    iv = _ints(m, n, max(1, m), max(1, m), max(1, n), -1, 0)
    query = np.empty(1)
    _DGESDD(job.ctypes, iv[0:].ctypes, iv[1:].ctypes, af.ctypes, iv[2:].ctypes, s.ctypes,
            u.ctypes, iv[3:].ctypes, vt.ctypes, iv[4:].ctypes, query.ctypes, iv[5:].ctypes,
            iwork.ctypes, iv[6:].ctypes)
    iv[5] = int(query[0])
    work = np.empty(max(1, iv[5]))
    _DGESDD(job.ctypes, iv[0:].ctypes, iv[1:].ctypes, af.ctypes, iv[2:].ctypes, s.ctypes,
            u.ctypes, iv[3:].ctypes, vt.ctypes, iv[4:].ctypes, work.ctypes, iv[5:].ctypes,
            iwork.ctypes, iv[6:].ctypes)
    return s, np.ascontiguousarray(vt.T), iv[6]


@njit(nogil=True)
def top_eigenpair(a):
    """``(w, v, m, info)``: the largest eigenvalue of the Hermitian (n, n) complex array a and
    its unit eigenvector by LAPACK's zheevr for that one index (lower triangle, abstol 0,
    the optimal workspaces), as ``scipy.linalg.eigh(a, subset_by_index=[n - 1, n - 1])``
    computes it; a is overwritten; m is the number of eigenvalues found (1)."""
    n = a.shape[0]
    af = np.ascontiguousarray(a.T)                  # Fortran order of a
    flags = np.empty(3, dtype=np.uint8)
    flags[0], flags[1], flags[2] = ord("V"), ord("I"), ord("L")
    bounds = np.array([0.0, 1.0, 0.0])              # vl, vu, abstol
    iv = _ints(n, max(1, n), n, n, 0, max(1, n), -1, -1, -1, 0)
    w = np.empty(n)
    z = np.empty(n, dtype=np.complex128)
    isuppz = np.empty(2 * max(1, n), dtype=np.int32)
    qw, qr, qi = np.empty(1, dtype=np.complex128), np.empty(1), np.empty(1, dtype=np.int32)
    for query in (True, False):
        if query:
            work, rwork, iwork = qw, qr, qi
        else:
            iv[6], iv[7], iv[8] = int(qw[0].real), int(qr[0]), qi[0]
            work = np.empty(max(1, iv[6]), dtype=np.complex128)
            rwork, iwork = np.empty(max(1, iv[7])), np.empty(max(1, iv[8]), dtype=np.int32)
        _ZHEEVR(flags[0:].ctypes, flags[1:].ctypes, flags[2:].ctypes, iv[0:].ctypes, af.ctypes,
                iv[1:].ctypes, bounds[0:].ctypes, bounds[1:].ctypes, iv[2:].ctypes,
                iv[3:].ctypes, bounds[2:].ctypes, iv[4:].ctypes, w.ctypes, z.ctypes,
                iv[5:].ctypes, isuppz.ctypes, work.ctypes, iv[6:].ctypes, rwork.ctypes,
                iv[7:].ctypes, iwork.ctypes, iv[8:].ctypes, iv[9:].ctypes)
    return w[0], z, iv[4], iv[9]


@njit(nogil=True)
def zgeqp3(a, lwork):
    """QR factorisation with column pivoting (LAPACK zgeqp3, every column free) in place of
    the Fortran (m, n) complex matrix held by the C array a of shape (n, m); returns
    ``(jpvt, tau, info)``, jpvt 1-based."""
    n, m = a.shape
    jpvt = np.zeros(n, dtype=np.int32)
    tau = np.empty(min(m, n), dtype=np.complex128)
    work = np.empty(max(lwork, 1), dtype=np.complex128)
    rwork = np.empty(2 * n)
    iv = _ints(m, n, max(1, m), lwork, 0)
    _ZGEQP3(iv[0:].ctypes, iv[1:].ctypes, a.ctypes, iv[2:].ctypes, jpvt.ctypes, tau.ctypes,
            work.ctypes, iv[3:].ctypes, rwork.ctypes, iv[4:].ctypes)
    return jpvt, tau, iv[4]


@njit(nogil=True)
def zunmqr(side, trans, qr, tau, c, lwork):
    """``c <- op(Q) c`` or ``c op(Q)`` (LAPACK zunmqr) for the complex Q of :func:`zgeqp3`'s or a
    QR's ``(qr, tau)``, in place of the Fortran matrix held by the C array c; returns info."""
    n, m = c.shape
    work = np.empty(max(lwork, 1), dtype=np.complex128)
    flags = np.empty(2, dtype=np.uint8)
    flags[0], flags[1] = ord(side), ord(trans)
    iv = _ints(m, n, tau.size, max(1, qr.shape[1]), max(1, m), lwork, 0)
    _ZUNMQR(flags[0:].ctypes, flags[1:].ctypes, iv[0:].ctypes, iv[1:].ctypes, iv[2:].ctypes,
            qr.ctypes, iv[3:].ctypes, tau.ctypes, c.ctypes, iv[4:].ctypes, work.ctypes,
            iv[5:].ctypes, iv[6:].ctypes)
    return iv[6]


@njit(nogil=True)
def ztrcon(a):
    """The reciprocal 1-norm condition estimate of the upper triangular, non-unit Fortran
    (n, n) complex matrix held by the C array a (LAPACK ztrcon); returns ``(rcond, info)``."""
    n = a.shape[0]
    flags = np.empty(3, dtype=np.uint8)
    flags[0], flags[1], flags[2] = ord("1"), ord("U"), ord("N")
    rc = np.empty(1)
    work, rwork = np.empty(2 * n, dtype=np.complex128), np.empty(n)
    iv = _ints(n, max(1, n), 0)
    _ZTRCON(flags[0:].ctypes, flags[1:].ctypes, flags[2:].ctypes, iv[0:].ctypes, a.ctypes,
            iv[1:].ctypes, rc.ctypes, work.ctypes, rwork.ctypes, iv[2:].ctypes)
    return rc[0], iv[2]


@njit(nogil=True)
def ztrtri(a):
    """The inverse, in place, of the upper triangular, non-unit Fortran (n, n) complex matrix
    held by the C array a (LAPACK ztrtri); returns info."""
    n = a.shape[0]
    flags = np.empty(2, dtype=np.uint8)
    flags[0], flags[1] = ord("U"), ord("N")
    iv = _ints(n, max(1, n), 0)
    _ZTRTRI(flags[0:].ctypes, flags[1:].ctypes, iv[0:].ctypes, a.ctypes, iv[1:].ctypes,
            iv[2:].ctypes)
    return iv[2]
