"""Compiled error estimation of the finite-difference ladder: Richardson extrapolation with
orders checked on the data (the rules: :func:`gaitsearch.weak.fd.ladder._extrapolate`), per
output (:func:`extrapolate`) and per row of a batch (:func:`estimate_rows`).  Compiled because
the tolerance-driven path calls it once per output and level, and in Python it cost more than
the solves themselves."""
from __future__ import annotations

import math

import numpy as np

from gaitsearch.kernel_cache import njit


SCHEME_ORDER = 2
"""Order of the discretisation in h and dt (both expansions are in even powers)."""


@njit(nogil=True)
def _order(c, n, noise, n_ratios):
    """(p, last difference, converged) for the first n entries of column c; p = -1 if no
    integer order is confirmed by the last n_ratios ratios (see gaitsearch.weak.fd.ladder._extrapolate)."""
    m = n_ratios + 1
    d = np.empty(m)
    for i in range(m):
        j = n - m + i
        d[i] = c[j] - c[j - 1]
    dJ = d[m - 1]
    if abs(d[m - 1]) <= noise and abs(d[m - 2]) <= 16.0 * noise:
        return -1, dJ, True
    pos = True
    neg = True
    for i in range(m):
        if d[i] == 0.0:
            return -1, dJ, False
        if d[i] < 0.0:
            pos = False
        if d[i] > 0.0:
            neg = False
    if not (pos or neg):
        return -1, dJ, False
    x = math.log2(abs(d[m - 2]) / abs(d[m - 1]))
    p = int(math.floor(x + 0.5))
    if p < 1:
        return -1, dJ, False
    for i in range(1, m):
        if abs(math.log2(abs(d[i - 1]) / abs(d[i])) - p) > 0.3:
            return -1, dJ, False
    return p, dJ, False


@njit(nogil=True)
def _confirmed(d0, d1, p):
    """Whether the last two differences d0, d1 of a column (same sign, nonzero) have the ratio
    ``|d0/d1|`` within a factor ``2**0.3`` of ``2**p``."""
    if d0 == 0.0 or d1 == 0.0 or (d0 > 0.0) != (d1 > 0.0):
        return False
    return abs(math.log2(abs(d0) / abs(d1)) - p) <= 0.3


@njit(nogil=True)
def _extrapolate_smooth(F, noise):
    """Romberg table with the fixed even orders 2, 4, 6, ... of a band-limited control (see
    :func:`gaitsearch.weak.fd.ladder._extrapolate`); (value, estimate, order)."""
    n = F.shape[0]
    col = F.copy()
    ncol = n
    m = 0
    have = False
    value = F[n - 1]
    est = np.inf
    last_p = 0
    while ncol >= 3:
        p = 2 * (m + 1)
        d1 = col[ncol - 1] - col[ncol - 2]
        d0 = col[ncol - 2] - col[ncol - 3]
        if abs(d1) <= noise and abs(d0) <= 16.0 * noise:
            # the column is converged to round-off
            return col[ncol - 1], noise, last_p
        ok = _confirmed(d0, d1, p)
        if have and not ok:
            dd = max(abs(d0), abs(d1))
            if 16.0 * dd <= est:
                # differences far below the estimate of the column before: what is left of
                # the error is round-off (or an expansion coefficient that vanishes), and the
                # column's own differences bound it, with a safety factor 2
                return col[ncol - 1], max(2.0 * dd, noise), last_p
            return value, est, last_p
        factor = 2.0**p - 1.0
        for i in range(1, ncol):             # in place: entry i-1 of the next column
            col[i - 1] = col[i] + (col[i] - col[i - 1]) / factor
        ncol -= 1
        if ok:
            have = True
            value = col[ncol - 1]
            est = max(abs(d1) / factor, noise)
            last_p = p
        m += 1
    if have:
        return value, est, last_p
    # no order confirmed on any column: the unextrapolated finest value, with a geometric tail
    # of the last differences (ratio at most 4, the asymptotic ratio of a second-order scheme)
    d0 = F[n - 1] - F[n - 2]
    d1 = F[n - 2] - F[n - 3]
    if abs(d0) <= noise:
        return F[n - 1], noise, 0
    if (d0 > 0.0) != (d1 > 0.0):
        return F[n - 1], 2.0 * max(abs(d0), 0.5 * abs(d1)), 0
    r = abs(d1) / abs(d0)
    return F[n - 1], (2.0 * abs(d0) / (min(r, 4.0) - 1.0) if r > 1.2 else np.inf), 0


@njit(nogil=True)
def extrapolate(F, noise, smooth):
    """(value, absolute error estimate, order) of one output from its values F on grids refined
    by 2; the rules are documented in :func:`gaitsearch.weak.fd.ladder._extrapolate`."""
    n = F.shape[0]
    n_ratios = 1 if smooth else 2
    if n < 2 + n_ratios:
        d = abs(F[n - 1] - F[n - 2]) if n >= 2 else np.inf
        return F[n - 1], (noise if d <= noise else np.inf), 0
    if smooth:
        return _extrapolate_smooth(F, noise)
    col = F.copy()
    ncol = n
    last_p = 0
    est = -1.0
    value = F[n - 1]
    while ncol >= 2 + n_ratios:
        p, dJ, conv = _order(col, ncol, noise, n_ratios)
        if conv:
            return col[ncol - 1], noise, last_p
        if p < 0 or p <= last_p:
            break
        factor = 2.0**p - 1.0
        for i in range(1, ncol):             # in place: entry i-1 of the next column
            col[i - 1] = col[i] + (col[i] - col[i - 1]) / factor
        ncol -= 1
        value = col[ncol - 1]
        est = max(abs(dJ) / factor, noise)
        last_p = p
        if p < SCHEME_ORDER:
            # non-smooth data: the leading term is removed once, nothing assumed beyond it
            if ncol >= 4:
                d0 = col[ncol - 3] - col[ncol - 4]
                d1 = col[ncol - 2] - col[ncol - 3]
                d2 = col[ncol - 1] - col[ncol - 2]
                if abs(d2) <= noise:
                    return value, noise, last_p
                same = (d0 > 0 and d1 > 0 and d2 > 0) or (d0 < 0 and d1 < 0 and d2 < 0)
                r = min(abs(d0) / abs(d1), abs(d1) / abs(d2)) if same else 0.0
                if r > 2.0**1.7:
                    est = min(est, max(2.0 * abs(d2) / (r - 1.0), noise))
            return value, est, last_p
    if est >= 0.0:
        return value, est, last_p
    d0 = F[n - 1] - F[n - 2]
    d1 = F[n - 2] - F[n - 3]
    if abs(d0) <= noise:
        return F[n - 1], noise, 0
    envelope = max(abs(d0), abs(d1) / 2.0)
    oldest = d1
    if n >= 4:
        d2 = F[n - 3] - F[n - 4]
        envelope = max(envelope, abs(d2) / 4.0)
        oldest = d2
    return F[n - 1], (2.0 * envelope if abs(d0) < abs(oldest) else np.inf), 0


NOISE_ULPS = 256.0
"""Round-off level of P2, C2_mech and C2_chem on a grid of spacing h, in units of
``eps max(|value|, amplitude) / h`` (measured: below 3 of those units up to Ny = 8192).
Tuned: see docs/tuning.md."""


@njit(nogil=True)
def estimate_rows(V, h, smooth, tol, best, est_rel, order, amp_ok):
    """Extrapolate every output of every row of V (levels, n, 4) (P2, C2_mech, C2_chem,
    amplitude on grids refined by 2); est_rel = max estimate of the first three / amplitude,
    amp_ok = the amplitude's own estimate meets tol (relative).  Round-off level per output:
    256 ulps of max(|value|, amplitude), times 1/h for P2, C2_mech and C2_chem (difference
    quotients: their round-off grows like eps/h).  Each row uses its own values only."""
    L, n, nq = V.shape
    eps = 2.220446049250313e-16
    for r in range(n):
        amp_last = abs(V[L - 1, r, 3])
        emax = 0.0
        e_amp = 0.0
        for q in range(nq):
            noise = NOISE_ULPS * eps * max(abs(V[L - 1, r, q]), amp_last)
            if q < 3:
                noise /= h
            val, e, p = extrapolate(np.ascontiguousarray(V[:, r, q]), noise, smooth)
            best[r, q] = val
            order[r, q] = p
            if q < 3:
                emax = max(emax, e)
            else:
                e_amp = e
        amp = best[r, 3]
        if emax == 0.0:
            est_rel[r] = 0.0
        elif amp > 0.0:
            est_rel[r] = emax / amp
        else:
            est_rel[r] = np.inf
        amp_ok[r] = e_amp <= tol * amp
