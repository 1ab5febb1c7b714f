"""Compiled ``x'Mx`` for many rows x and block-diagonal symmetric M (the forms path's arithmetic).

Two kernels, both one pass over the rows of X in tiles of TILE rows, each block's entries of a
tile gathered once and transposed, so that the innermost loops (SIMD) run over rows:

* :func:`quad_small`: many small blocks (the (k, l) blocks of C_mech, C_chem, A, at most 8 x 8,
  and P too where a harmonic is a single block, as for the paper's ansatz), up to four forms of
  one layout at once: per block the ``s (s + 1) / 2`` products ``x_i x_j`` (i <= j) are formed
  once and multiplied by the packed weights of all the forms (``(blocks, pairs, 4)``);
* :func:`quad_dense`: a few dense blocks (P per harmonic):
  ``x_i (M_ii x_i + 2 sum_{j>i} M_ij x_j)``.

Numba, one thread, ``fastmath`` for the reductions (sums reassociated: round-off only).
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["pack_small", "quad_small", "quad_dense", "LANES"]

LANES = 4          # forms per pass of quad_small (padded with zero weights)
TILE = 256         # rows per tile: the SIMD lanes run over rows


def pack_small(stacks):
    """Packed upper-triangle weights ``(blocks, pairs, LANES)`` of up to LANES stacks of
    ``(blocks, s, s)`` blocks (``M_ij + M_ji`` off the diagonal; None: a lane of zeros), and
    the pairs (i, j)."""
    b, s = next(d for d in stacks if d is not None).shape[:2]
    i, j = np.triu_indices(s)
    W = np.zeros((b, i.size, LANES))
    for q, d in enumerate(stacks):
        if d is not None:
            W[:, :, q] = np.where(i == j, d[:, i, j], d[:, i, j] + d[:, j, i])
    return W, i.astype(np.intp), j.astype(np.intp)


@nb.njit(cache=True, fastmath=True, nogil=True)
def _gather(X, r0, T, idx, xt):
    """``xt[u, t] = X[r0 + t, idx[u]]``: a tile of rows, transposed (SIMD runs over rows)."""
    for t in range(T):
        for u in range(idx.shape[0]):
            xt[u, t] = X[r0 + t, idx[u]]


@nb.njit(cache=True, fastmath=True, nogil=True)
def quad_small(X, index, W, pi, pj, out):
    """``out[q, r] += x_r' M_q x_r`` for the packed small blocks W of :func:`pack_small`, a
    tile of TILE rows at a time (the products ``x_i x_j`` of a tile once, for all forms)."""
    m = X.shape[0]
    nblk, s = index.shape
    xt = np.empty((s, TILE))
    acc = np.empty((LANES, TILE))
    for r0 in range(0, m, TILE):
        T = min(TILE, m - r0)
        acc[:, :] = 0.0
        for b in range(nblk):
            _gather(X, r0, T, index[b], xt)
            for p in range(pi.shape[0]):
                w0, w1, w2, w3 = W[b, p, 0], W[b, p, 1], W[b, p, 2], W[b, p, 3]
                xi, xj = xt[pi[p]], xt[pj[p]]
                for t in range(T):
                    z = xi[t] * xj[t]
                    acc[0, t] += w0 * z
                    acc[1, t] += w1 * z
                    acc[2, t] += w2 * z
                    acc[3, t] += w3 * z
        for q in range(LANES):
            for t in range(T):
                out[q, r0 + t] += acc[q, t]


@nb.njit(cache=True, fastmath=True, nogil=True)
def quad_dense(X, index, D, out):
    """``out[r] += x_r' M x_r`` for dense symmetric blocks ``D`` (b, s, s) at ``index``:
    ``x_i (M_ii x_i + 2 sum_{j>i} M_ij x_j)``, a tile of TILE rows at a time."""
    m = X.shape[0]
    nblk, s = index.shape
    xt = np.empty((s, TILE))
    acc = np.empty(TILE)
    for r0 in range(0, m, TILE):
        T = min(TILE, m - r0)
        for b in range(nblk):
            _gather(X, r0, T, index[b], xt)
            for i in range(s):
                acc[:T] = 0.0
                for j in range(i + 1, s):
                    w, xj = D[b, i, j], xt[j]
                    for t in range(T):
                        acc[t] += w * xj[t]
                d, xi = D[b, i, i], xt[i]
                for t in range(T):
                    out[r0 + t] += xi[t] * (d * xi[t] + 2.0 * acc[t])
