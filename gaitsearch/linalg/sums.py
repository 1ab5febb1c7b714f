"""Sums in compiled kernels added in numpy's order, so that a kernel that replaces numpy code
gives its results to the last bit (:func:`numpy_sum`: numpy's pairwise summation of a
contiguous float64 range, as ``np.sum``, ``np.add.reduce`` along a contiguous axis and the
row or column norms of ``np.linalg.norm`` use it)."""
from __future__ import annotations

import numpy as np

from gaitsearch.kernel_cache import njit

__all__ = ["numpy_sum"]


@njit(nogil=True)
def numpy_sum(a, lo, n):
    """``a[lo:lo + n].sum()`` added in numpy's order, so the same to the last bit: its pairwise
    summation (:func:`_block_sum` on blocks of up to 128, each longer range the sum of its two
    halves split at a multiple of 8), walked with a stack (a compiled kernel that calls itself
    does not load from Numba's cache)."""
    if n <= 128:
        return _block_sum(a, lo, n)
    los, ns = np.empty(64, dtype=np.int64), np.empty(64, dtype=np.int64)
    state, left = np.zeros(64, dtype=np.int64), np.empty(64)
    top = 0
    los[0], ns[0] = lo, n
    while True:
        m = ns[top]
        if m > 128:                                  # descend into the left half
            state[top] = 1
            half = m // 2
            half -= half % 8
            los[top + 1], ns[top + 1], state[top + 1] = los[top], half, 0
            top += 1
            continue
        v = _block_sum(a, los[top], m)
        top -= 1
        while True:                                  # hand v up to the waiting frames
            if top < 0:
                return v
            if state[top] == 1:                      # its left half: now the right one
                left[top], state[top] = v, 2
                half = ns[top] // 2
                half -= half % 8
                los[top + 1], ns[top + 1], state[top + 1] = los[top] + half, ns[top] - half, 0
                top += 1
                break
            v = left[top] + v                        # both halves: the frame's sum
            top -= 1


@njit(nogil=True)
def _block_sum(a, lo, n):
    """numpy's sum of at most 128 terms: in order below 8, else eight partial sums over blocks
    of 8, added as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)), then the rest in order."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r = np.empty(8)
    for k in range(8):
        r[k] = a[lo + k]
    i = 8
    while i < n - n % 8:
        for k in range(8):
            r[k] += a[lo + i + k]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res
