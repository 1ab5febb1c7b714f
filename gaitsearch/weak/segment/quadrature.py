"""Gauss rules for a discrete measure: n points a cell that integrate the polynomials of degree
2n - 1 against the measure of many points as those points do (the rule of P2 with the seam
weight of eq. (27) in its weights, :func:`gaitsearch.weak.segment.forms._seam_rule`).
"""
from __future__ import annotations

import math

import numpy as np

from gaitsearch.kernel_cache import njit

__all__ = ["measure_gauss_rule"]


def measure_gauss_rule(nodes, n: int, x, w):
    """Gauss rule of ``n`` points on every cell between ``nodes`` for the discrete measure of
    the points x (sorted, inside the cells) with weights ``w >= 0``: a rule exact (to
    round-off) for the polynomials of degree ``2 n - 1`` against that measure, i.e. giving the
    same integrals of them as the rule (x, w), with n points a cell instead of len(x).

    The recurrence of the measure's orthogonal polynomials on each cell (mapped to [-1, 1]) by
    the Lanczos process on ``diag(x)`` from ``sqrt(w)``, reorthogonalised
    (:func:`_measure_recurrence`; the discretised Stieltjes procedure, Gautschi 1982), then
    the Golub-Welsch eigen-solve of its Jacobi matrix.  A cell with at most n points keeps
    them (the rule (x, w) itself); cells without points are left out.  Returns (points,
    weights), cell by cell."""
    nodes = np.ascontiguousarray(nodes, dtype=float)
    x, w = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(w, dtype=float)
    J, mass, cells, starts = _jacobi_matrices(nodes, x, w, n)
    ev, V = np.linalg.eigh(J)
    return _measure_points(nodes, x, w, cells, starts, ev, V, mass)


@njit(nogil=True)
def _jacobi_matrices(nodes, x, w, n):
    """``(J, mass, cells, starts)``: for each cell of :func:`measure_gauss_rule` with more
    than n points (``cells``, their indices; ``starts``, where each cell's points begin in x)
    the Jacobi matrix of its measure on [-1, 1] and its mass (:func:`_measure_recurrence`)."""
    starts = np.searchsorted(x, nodes, side="left")
    count = starts[1:] - starts[:-1]
    cells = np.flatnonzero(count > n)
    first = np.zeros(cells.size + 1, dtype=np.int64)
    for j in range(cells.size):
        first[j + 1] = first[j] + count[cells[j]]
    t, wt = np.empty(first[-1]), np.empty(first[-1])
    for j in range(cells.size):
        c = cells[j]
        a, b = nodes[c], nodes[c + 1]
        for i in range(count[c]):
            q = starts[c] + i
            t[first[j] + i] = (2 * x[q] - (a + b)) / (b - a)
            wt[first[j] + i] = w[q]
    alpha, beta, mass = _measure_recurrence(t, wt, first, n)
    J = np.zeros((cells.size, n, n))
    for j in range(cells.size):
        for i in range(n):
            J[j, i, i] = alpha[j, i]
        for i in range(n - 1):
            J[j, i, i + 1] = J[j, i + 1, i] = beta[j, i]
    return J, mass, cells, starts


@njit(nogil=True)
def _measure_points(nodes, x, w, cells, starts, ev, V, mass):
    """The points and weights of :func:`measure_gauss_rule`, cell by cell: the eigenvalues of
    a big cell's Jacobi matrix mapped onto it, its mass times the squared first components of
    the eigenvectors (Golub-Welsch); a small cell's own points."""
    n = ev.shape[1] if ev.ndim == 2 and ev.shape[0] > 0 else 0
    total = 0
    j = 0
    for c in range(nodes.size - 1):
        if j < cells.size and cells[j] == c:
            total += n
            j += 1
        else:
            total += starts[c + 1] - starts[c]
    pts, wts = np.empty(total), np.empty(total)
    k, j = 0, 0
    for c in range(nodes.size - 1):
        if j < cells.size and cells[j] == c:
            a, b = nodes[c], nodes[c + 1]
            for i in range(n):
                pts[k] = 0.5 * (a + b) + 0.5 * (b - a) * ev[j, i]
                wts[k] = mass[j] * (V[j, 0, i] * V[j, 0, i])
                k += 1
            j += 1
        else:
            for q in range(starts[c], starts[c + 1]):
                pts[k], wts[k] = x[q], w[q]
                k += 1
    return pts, wts


@njit(nogil=True)
def _measure_recurrence(t, w, first, n):
    """``(alpha, beta, mass)`` per cell c (points ``first[c] ... first[c + 1] - 1`` of t, w):
    the Jacobi matrix of the measure ``sum w delta(t)`` (diagonal alpha, off-diagonal
    ``beta[:, :n - 1]``) and its total mass, by Lanczos on ``diag(t)`` from ``sqrt(w)`` with
    full reorthogonalisation (twice)."""
    cells = first.size - 1
    alpha, beta, mass = np.zeros((cells, n)), np.zeros((cells, n)), np.zeros(cells)
    for c in range(cells):
        a, b = first[c], first[c + 1]
        k = b - a
        Q = np.zeros((n + 1, k))
        total = 0.0
        for i in range(k):
            total += w[a + i]
        mass[c] = total
        if total <= 0.0:
            continue
        for i in range(k):
            Q[0, i] = math.sqrt(w[a + i] / total)
        for j in range(n):
            z = t[a:b] * Q[j]
            al = 0.0
            for i in range(k):
                al += Q[j, i] * z[i]
            alpha[c, j] = al
            for i in range(k):
                z[i] -= al * Q[j, i]
                if j > 0:
                    z[i] -= beta[c, j - 1] * Q[j - 1, i]
            for _ in range(2):
                for l in range(j + 1):
                    h = 0.0
                    for i in range(k):
                        h += Q[l, i] * z[i]
                    for i in range(k):
                        z[i] -= h * Q[l, i]
            nz = 0.0
            for i in range(k):
                nz += z[i] * z[i]
            nz = math.sqrt(nz)
            beta[c, j] = nz
            if nz > 0.0:
                for i in range(k):
                    Q[j + 1, i] = z[i] / nz
    return alpha, beta, mass
