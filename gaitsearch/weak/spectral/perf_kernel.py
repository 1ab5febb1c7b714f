"""Compiled assembly of the performance form P of one harmonic (:mod:`gaitsearch.weak.spectral.blocks`).

Each entry is a short sum over the modes of the two basis vectors,

    f(i, j) = -(gamma(l_i - l_j) Im X_ij + gamma(l_i + l_j) Im Y_ij + Im(V1_i conj v_j) / 2),
    Im X_ij = sum_q Im(A_iq conj BX_jq),   Im Y_ij = sum_q Im(A_iq conj BY_jq)   (q = 0..3),

(the derivation is in :func:`gaitsearch.weak.spectral.blocks._perf_block`), and the form is its
symmetric part ``P_ij = P_ji = (f(i, j) + f(j, i)) / 2``.  One pass over the upper triangle in
square tiles (the mirrored writes stay in cache), no temporaries: O(m**2) work and the m x m
result only.  Numba, one thread; the caller passes bands of tile rows (:data:`WORK_PER_ENTRY`
sizes them).
"""
from __future__ import annotations

import numpy as np

from gaitsearch.kernel_cache import njit

__all__ = ["perf_block", "TILE", "WORK_PER_ENTRY"]

#: rows and columns of a square tile (two tiles stay in cache; tuned: see docs/tuning.md)
TILE = 64
WORK_PER_ENTRY = 40
"""Elementary operations per entry (two sums of four complex products, and the mirror)."""


@njit(fastmath=False, nogil=True, inline="always")
def _entry(i, j, Ar, Ai, BXr, BXi, BYr, BYi, li, gamma, L2, V1r, V1i, vr, vi):
    imx = 0.0
    imy = 0.0
    for q in range(4):
        imx += Ai[i, q] * BXr[j, q] - Ar[i, q] * BXi[j, q]
        imy += Ai[i, q] * BYr[j, q] - Ar[i, q] * BYi[j, q]
    return -(gamma[li[i] - li[j] + L2] * imx + gamma[li[i] + li[j] + L2] * imy
             + 0.5 * (V1i[i] * vr[j] - V1r[i] * vi[j]))


@njit(nogil=True)
def perf_block(Ar, Ai, BXr, BXi, BYr, BYi, li, gamma, L2, V1r, V1i, vr, vi, out, r0, r1):
    """Fill the rows ``r0:r1`` (multiples of TILE) of the upper triangle of ``out`` (m, m)
    and their mirror with the symmetric P of one harmonic (module docstring): rows of tiles
    at a time, so that a long assembly is called in pieces (:mod:`gaitsearch.interrupts`)."""
    m = out.shape[0]
    for i0 in range(r0, min(r1, m), TILE):
        for j0 in range(i0, m, TILE):
            for i in range(i0, min(i0 + TILE, m)):
                for j in range(max(j0, i), min(j0 + TILE, m)):
                    a = _entry(i, j, Ar, Ai, BXr, BXi, BYr, BYi, li, gamma, L2, V1r, V1i, vr, vi)
                    b = _entry(j, i, Ar, Ai, BXr, BXi, BYr, BYi, li, gamma, L2, V1r, V1i, vr, vi)
                    val = 0.5 * (a + b)
                    out[i, j] = val
                    out[j, i] = val
