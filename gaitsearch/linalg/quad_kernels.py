"""Compiled ``x'Mx`` for many rows x and block-diagonal symmetric M (the forms path's arithmetic).

Three kernels, each one pass over the rows of X in tiles of rows, each block's entries of a tile
gathered once and transposed, so that the innermost loops (SIMD) run over rows:

* :func:`quad_small`: many small blocks (the (k, l) blocks of C_mech, C_chem, A, at most 8 x 8,
  and P too where a harmonic is a single block, as for the paper's ansatz), up to four forms of
  one layout at once: per block the ``s (s + 1) / 2`` products ``x_i x_j`` (i <= j) are formed
  once and multiplied by the packed weights of all the forms (``(blocks, pairs, 4)``);
* :func:`quad_dense`: a few dense blocks (P per harmonic):
  ``x_i (M_ii x_i + 2 sum_{j>i} M_ij x_j)``;
* :func:`quad_cross`: blocks that couple only two disjoint sets of their positions (P2's
  harmonic blocks, eq. (27): cosine with sine coefficients), ``x_e' C x_o``, 4 x 4 pieces of C
  at a time held in registers (C's sides padded to multiples of 4 by :func:`pack_cross`).

The forms written into ``out`` are addressed by ``rows`` (the form of each lane, -1 for an empty
lane): the kernels add into ``out``'s rows, which may be a view of a larger array (disjoint row
ranges of one output from several threads: the kernels release the GIL).  Numba, one thread
each, ``fastmath`` for the reductions (sums reassociated: round-off only).
"""
from __future__ import annotations

import numpy as np

from gaitsearch.kernel_cache import njit

__all__ = ["pack_small", "pack_cross", "quad_small", "quad_dense", "quad_cross", "LANES"]

LANES = 4          # forms per pass of quad_small (padded with zero weights)
#: TILE and CROSS_TILE: tuned, see docs/tuning.md
TILE = 256         # rows per tile: the SIMD lanes run over rows
CROSS_TILE = 64    # rows per tile of quad_cross (its two gathered tiles stay in the L1 cache)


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


@njit(fastmath=True, nogil=True)
def _gather(X, r0, T, idx, xt):
    """``xt[u, t] = X[r0 + t, idx[u]]``: a tile of rows, transposed (SIMD runs over rows), read
    along X's contiguous axis (columns of a column-major X, as the search draws them)."""
    if X.strides[0] < X.strides[1]:
        for u in range(idx.shape[0]):
            c = idx[u]
            for t in range(T):
                xt[u, t] = X[r0 + t, c]
    else:
        for t in range(T):
            for u in range(idx.shape[0]):
                xt[u, t] = X[r0 + t, idx[u]]


@njit(fastmath=True, nogil=True)
def quad_small(X, index, W, pi, pj, rows, out):
    """``out[rows[q], r] += x_r' M_q x_r`` for the packed small blocks W of :func:`pack_small`
    (lanes with ``rows[q] < 0`` dropped), a tile of TILE rows at a time (the products
    ``x_i x_j`` of a tile once, for all forms)."""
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
            o = rows[q]
            if o >= 0:
                for t in range(T):
                    out[o, r0 + t] += acc[q, t]


@njit(fastmath=True, nogil=True)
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


def pack_cross(even, odd, C):
    """``(even, odd, C)`` padded for :func:`quad_cross`: C's sides to multiples of 4 with zero
    weights (at the positions of the first entry, which the zeros leave out), as float64."""
    h = even.shape[1]
    pad = -h % 4
    C = np.asarray(C, dtype=float)
    if pad:
        even = np.concatenate([even, np.repeat(even[:, :1], pad, axis=1)], axis=1)
        odd = np.concatenate([odd, np.repeat(odd[:, :1], pad, axis=1)], axis=1)
        C = np.pad(C, ((0, 0), (0, pad), (0, pad)))
    return (np.ascontiguousarray(even, dtype=np.intp), np.ascontiguousarray(odd, dtype=np.intp),
            np.ascontiguousarray(C))


@njit(fastmath=True, nogil=True)
def quad_cross(X, even, odd, C, out):
    """``out[r] += x_e' C x_o`` for blocks C (b, h, h) between the positions ``even`` and
    ``odd`` (b, h) of :func:`pack_cross` (h a multiple of 4): per 4 x 4 piece of C, its 16
    weights in registers, ``sum_i x_e,i sum_j C_ij x_o,j`` over a tile of CROSS_TILE rows."""
    m = X.shape[0]
    nblk, h = even.shape
    xe = np.empty((h, CROSS_TILE))
    xo = np.empty((h, CROSS_TILE))
    acc = np.empty(CROSS_TILE)
    for r0 in range(0, m, CROSS_TILE):
        T = min(CROSS_TILE, m - r0)
        acc[:T] = 0.0
        for b in range(nblk):
            _gather(X, r0, T, even[b], xe)
            _gather(X, r0, T, odd[b], xo)
            for i in range(0, h, 4):
                e0, e1, e2, e3 = xe[i], xe[i + 1], xe[i + 2], xe[i + 3]
                for j in range(0, h, 4):
                    o0, o1, o2, o3 = xo[j], xo[j + 1], xo[j + 2], xo[j + 3]
                    w00, w01, w02, w03 = C[b, i, j], C[b, i, j + 1], C[b, i, j + 2], C[b, i, j + 3]
                    w10, w11, w12, w13 = (C[b, i + 1, j], C[b, i + 1, j + 1], C[b, i + 1, j + 2],
                                          C[b, i + 1, j + 3])
                    w20, w21, w22, w23 = (C[b, i + 2, j], C[b, i + 2, j + 1], C[b, i + 2, j + 2],
                                          C[b, i + 2, j + 3])
                    w30, w31, w32, w33 = (C[b, i + 3, j], C[b, i + 3, j + 1], C[b, i + 3, j + 2],
                                          C[b, i + 3, j + 3])
                    for t in range(T):
                        v0, v1, v2, v3 = o0[t], o1[t], o2[t], o3[t]
                        acc[t] += (e0[t] * (w00 * v0 + w01 * v1 + w02 * v2 + w03 * v3)
                                   + e1[t] * (w10 * v0 + w11 * v1 + w12 * v2 + w13 * v3)
                                   + e2[t] * (w20 * v0 + w21 * v1 + w22 * v2 + w23 * v3)
                                   + e3[t] * (w30 * v0 + w31 * v1 + w32 * v2 + w33 * v3))
        for t in range(T):
            out[r0 + t] += acc[t]
