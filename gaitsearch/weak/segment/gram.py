"""Gram products of field matrices: the quadratic forms of the segment functionals.

A form of :mod:`gaitsearch.weak.segment.forms` is a sum of weighted pairs of fields, each field a
(points, directions) complex matrix; its matrix is ``G = b^H diag(w) a`` summed over the pairs,
and its Hermitian part is what the optima use.  :func:`_gram` forms ``G`` itself;
:func:`_hermitian_pair` forms only the upper triangle of the Hermitian part (BLAS her2k and
herk, half the products), which :func:`_hermitian_from_upper` completes.  Parts far below
round-off are dropped (:data:`SUBNORMAL_GUARD`, :func:`_flush`): they change nothing, but
arithmetic on the subnormal numbers their products make is about a hundred times slower.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from gaitsearch.kernel_cache import njit


SUBNORMAL_GUARD = 1e-100
"""Parts below this fraction of the largest are dropped: of a form's entries (:func:`_flush`),
of the terms of a field (:func:`gaitsearch.weak.segment.forms._combination`), of the seam
weight at the points of P2's rule (:func:`gaitsearch.weak.segment.forms.harmonic_space`), of the
fields' complex coefficients (:func:`gaitsearch.weak.segment.forms._guarded`)."""


def _flush(a, rel=SUBNORMAL_GUARD):
    """``a`` with real and imaginary parts below ``rel * max |a|`` set to zero.

    Far below round-off, so the forms do not change; but products of such parts are subnormal
    numbers, on which arithmetic is about a hundred times slower: at the quasi-static limit
    omega = 1e-150 (:data:`gaitsearch.asymptotics.quasi_static.OMEGA_STATIC`) the imaginary parts
    ``Omega/kappa ~ 1e-156`` would make the Gram products and SVDs of lam = 1e6 take 18 s
    instead of 1.5 s."""
    a = np.asarray(a)
    t = rel * float(np.abs(a).max(initial=0.0))
    if np.iscomplexobj(a):
        return np.where(np.abs(a.real) < t, 0.0, a.real) + 1j * np.where(np.abs(a.imag) < t, 0.0,
                                                                       a.imag)
    return np.where(np.abs(a) < t, 0.0, a)


def _gram(a, b, w):
    """``G = b^H diag(w) a`` for dense field matrices (points x directions): the value of the
    weighted pair of the two fields is ``Re(c^H G c)/2``.  For ``a is b`` with w >= 0 (the
    amplitude's terms) one Hermitian rank-k update (BLAS herk) of ``sqrt(w) a``."""
    if a is b and np.iscomplexobj(a) and a.ndim == 2 and np.all(w >= 0):
        G = sla.blas.zherk(1.0, a * np.sqrt(w)[:, None], trans=2)
        iu = np.triu_indices(G.shape[0], 1)
        G[iu[::-1]] = G[iu].conj()
        return G
    return b.conj().T @ (a * w[:, None])


def _hermitian_pair(w):
    """The Gram ``pair`` of :func:`gaitsearch.weak.segment.forms.whitened_forms` for the weights w: the Hermitian part
    ``(G + G^H) / 4`` of ``G = b^H diag(w) a`` (:func:`_gram`), as the complex conjugate of its
    upper triangle only (:func:`_hermitian_from_upper` completes it).  One rank-2k update (BLAS
    her2k, half the products of ``G``) or, for ``a is b`` with w >= 0, one rank-k update (herk),
    each on the transposed views (``(points, r)`` C arrays are Fortran ``(r, points)`` ones, so
    no copy is made): ``A A^H`` of ``A = a^T`` is ``conj(a^H a)``.  Sums and real multiples of
    such triangles (the densities of :mod:`gaitsearch.weak.functionals`) stay such triangles."""
    nonneg = bool(np.all(w >= 0))
    root = np.sqrt(w) if nonneg else None

    def pair(a, b):
        if a is b and nonneg:
            return sla.blas.zherk(0.5, (a * root[:, None]).T, trans=0)
        return sla.blas.zher2k(0.25, np.asarray(b, dtype=complex).T,
                               (a * w[:, None]).astype(complex, copy=False).T, trans=0)
    return pair


@njit(nogil=True)
def _hermitian_from_upper(Y, rel):
    """The Hermitian matrix X with ``X[i, j] = conj(Y[i, j])`` for ``i <= j`` (Y's upper
    triangle holds conj(X)'s, as :func:`_hermitian_pair` makes it), C-contiguous, with real
    and imaginary parts below ``rel`` times its largest part set to zero (:func:`_flush` does
    so below ``rel * max |X|``, at most 2^1/2 times more: the same for the parts far below
    round-off it is for; the largest part costs no square root, a tenth of the time at
    r = 279) and a real diagonal."""
    n = Y.shape[0]
    top = 0.0
    for j in range(n):
        for i in range(j + 1):
            z = Y[i, j]
            a = max(abs(z.real), abs(z.imag))
            if a > top:
                top = a
    t = rel * top
    X = np.empty((n, n), dtype=np.complex128)
    for j in range(n):
        for i in range(j + 1):
            z = Y[i, j]
            re, im = z.real, z.imag
            if abs(re) < t:
                re = 0.0
            if abs(im) < t or i == j:
                im = 0.0
            X[i, j] = complex(re, -im)
            X[j, i] = complex(re, im)
    return X
