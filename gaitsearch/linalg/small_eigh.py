"""Eigen-decomposition of small symmetric matrices, compiled, without LAPACK's per-call cost.

For n of a few dozen at most (the small QCQP solver's whitened pencils), LAPACK's ``dsyevd``
through ``np.linalg.eigh`` spends most of its ~3 us at n = 6 on its workspace query, buffers
and parameter lookups.  Here the classical algorithm (EISPACK's tred2 and tql2, in the form of
Numerical Recipes' ``tred2``/``tqli``): Householder reduction to tridiagonal form with the
transformations accumulated, then the implicit QL iteration with Wilkinson shifts; both
backward stable, so the eigenvalues are exact for a matrix within a few ulps of the input
(norm-wise), like LAPACK's.  Should the QL iteration not converge (never seen),
``np.linalg.eigh`` is used.
"""
from __future__ import annotations

import math

import numpy as np

from gaitsearch.kernel_cache import njit

_jit = njit(nogil=True)

MAX_SWEEPS = 60
"""Implicit QL iterations allowed per eigenvalue before falling back to LAPACK (a cap: the
iteration converges in a few per eigenvalue; tests/test_qcqp_small.py holds the results against
LAPACK)."""


@_jit
def _tridiagonalise(a, d, e):
    """Householder reduction of the symmetric a (overwritten by the orthogonal Q of
    ``a = Q T Q'``) to the tridiagonal T: diagonal d, subdiagonal ``e[1:]`` (``e[0] = 0``)."""
    n = a.shape[0]
    for i in range(n - 1, 0, -1):
        l = i - 1
        h = 0.0
        if l > 0:
            scale = 0.0
            for k in range(l + 1):
                scale += abs(a[i, k])
            if scale == 0.0:
                e[i] = a[i, l]
            else:
                for k in range(l + 1):
                    a[i, k] /= scale
                    h += a[i, k] * a[i, k]
                f = a[i, l]
                g = -math.sqrt(h) if f >= 0.0 else math.sqrt(h)
                e[i] = scale * g
                h -= f * g
                a[i, l] = f - g
                f = 0.0
                for j in range(l + 1):
                    a[j, i] = a[i, j] / h
                    g = 0.0
                    for k in range(j + 1):
                        g += a[j, k] * a[i, k]
                    for k in range(j + 1, l + 1):
                        g += a[k, j] * a[i, k]
                    e[j] = g / h
                    f += e[j] * a[i, j]
                hh = f / (h + h)
                for j in range(l + 1):
                    f = a[i, j]
                    g = e[j] - hh * f
                    e[j] = g
                    for k in range(j + 1):
                        a[j, k] -= f * e[k] + g * a[i, k]
        else:
            e[i] = a[i, l]
        d[i] = h
    d[0] = 0.0
    e[0] = 0.0
    for i in range(n):                       # accumulate the transformations
        if d[i] != 0.0:
            for j in range(i):
                g = 0.0
                for k in range(i):
                    g += a[i, k] * a[k, j]
                for k in range(i):
                    a[k, j] -= g * a[k, i]
        d[i] = a[i, i]
        a[i, i] = 1.0
        for j in range(i):
            a[j, i] = 0.0
            a[i, j] = 0.0


@_jit
def _ql_implicit(d, e, z):
    """Eigenvalues (in d) and vectors (columns of z, which holds Q on entry) of the
    tridiagonal matrix (d, e[1:]); False if an eigenvalue needed more than MAX_SWEEPS."""
    n = d.shape[0]
    for i in range(1, n):
        e[i - 1] = e[i]
    e[n - 1] = 0.0
    for l in range(n):
        sweeps = 0
        while True:
            m = l
            while m < n - 1:
                dd = abs(d[m]) + abs(d[m + 1])
                if abs(e[m]) + dd == dd:
                    break
                m += 1
            if m == l:
                break
            sweeps += 1
            if sweeps > MAX_SWEEPS:
                return False
            g = (d[l + 1] - d[l]) / (2.0 * e[l])
            r = math.hypot(g, 1.0)
            g = d[m] - d[l] + e[l] / (g + math.copysign(r, g))
            s, c, p = 1.0, 1.0, 0.0
            underflow = False
            for i in range(m - 1, l - 1, -1):
                f = s * e[i]
                b = c * e[i]
                r = math.hypot(f, g)
                e[i + 1] = r
                if r == 0.0:                  # recover from underflow
                    d[i + 1] -= p
                    e[m] = 0.0
                    underflow = True
                    break
                s = f / r
                c = g / r
                g = d[i + 1] - p
                r = (d[i] - g) * s + 2.0 * c * b
                p = s * r
                d[i + 1] = g + p
                g = c * r - b
                for k in range(n):
                    f = z[k, i + 1]
                    z[k, i + 1] = s * z[k, i] + c * f
                    z[k, i] = c * z[k, i] - s * f
            if underflow:
                continue
            d[l] -= p
            e[l] = g
            e[m] = 0.0
    return True


@_jit
def eigh(M):
    """``(w, V)`` of the symmetric M, eigenvalues ascending, as ``np.linalg.eigh`` returns."""
    n = M.shape[0]
    z = M.copy()
    d = np.empty(n)
    e = np.empty(n)
    _tridiagonalise(z, d, e)
    if not _ql_implicit(d, e, z):           # pragma: no cover - not seen
        return np.linalg.eigh(M)
    order = np.argsort(d)
    w = np.empty(n)
    V = np.empty((n, n))
    for j in range(n):
        w[j] = d[order[j]]
        for i in range(n):
            V[i, j] = z[i, order[j]]
    return w, V
