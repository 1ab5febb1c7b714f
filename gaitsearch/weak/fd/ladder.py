"""The refinement ladder of the finite-difference route: grids doubled in t and y together
(dt proportional to h) until each control's own error estimate meets the tolerance, with
Richardson extrapolation on orders checked on the data (:func:`_extrapolate`; the rules are
those of the module docstring of :mod:`gaitsearch.weak.fd.solver`, "Resolution")."""
from __future__ import annotations

import math

import numpy as np

from gaitsearch.weak.fd import ladder_kernels as K_


def _extrapolate(F, noise, smooth):
    """Best value, absolute error estimate and order reached for one output, from its values
    ``F[0..J]`` on grids refined by 2 in t and y (dt proportional to h).

    Richardson extrapolation: a column ``c_j`` with differences ``D_j = c_j - c_{j-1}`` has
    order p *confirmed* when its last ratio(s) ``|D_{j-1}| / |D_j|`` are within a factor
    ``2**0.3`` of ``2**p`` (differences of one sign); ``c_j + D_j / (2**p - 1)`` is the next
    column.  A column whose last two differences are below the round-off level ``noise``
    (``|D_J| <= noise``, ``|D_{J-1}| <= 16 noise``) is converged: its finest entry, estimate
    ``noise``.

    * ``smooth=True`` (a modal, band-limited control): the discrete solution is an analytic
      function of h^2 and dt^2 once the grid resolves the control, so the orders are known,
      p = 2, 4, 6, ... for columns 0, 1, 2, ... (a Romberg table), and each column's order is
      checked on its last ratio.  A column whose check fails (its leading coefficient is small
      next to the following ones and changes sign between the grids, or it is round-off) is
      still eliminated when no column below it was confirmed: the elimination of a known
      power is exact whatever the size of its coefficient, and a confirmed column higher up
      shows that the expansion holds on these grids.  After the first confirmed column the
      table stops at the first column that fails, with the value of the last confirmed
      column's extrapolant and the estimate ``|D_J| / (2**p - 1)`` of that column (the error
      of its finest entry, which bounds that of the extrapolant for any ratio in the accepted
      band).  If the failing column's last two differences are far below that estimate (by
      16: round-off, or a vanishing coefficient), the error is at that level: its finest
      entry, estimate twice its largest last difference.  With no confirmed column at all,
      the value is ``F[J]`` and the estimate a geometric tail ``2 |D_J| / (min(r, 4) - 1)``
      (r the last ratio, above 1.2), or ``2 max(|D_J|, |D_{J-1}|/2)`` when the last two
      differences change sign, or infinity.
    * ``smooth=False`` (sampled data, possibly with jumps): orders are read off the data and
      checked on the last two ratios, column by column from the first.  A confirmed order
      p >= 2 is treated as above (the table stops at the first failure); p = 1 (the energy of
      point-sampled jumps) is removed once and nothing is assumed beyond it, because past its
      leading term the expansion of sampled jumps depends on where they sit on the grid: the
      estimate is the geometric tail ``2 |D'_J| / (r' - 1)`` of the extrapolated column when
      two of its ratios agree (r' the smaller, above 2**1.7), else ``|D_J|``.  Without any
      confirmed order (jumps off the grid points give an oscillating first-order error) the
      value is ``F[J]`` and the estimate ``2 max(|D_J|, |D_{J-1}|/2, |D_{J-2}|/4)``: a
      first-order envelope with a safety factor 2, or infinity when the differences do not
      decrease.
    """
    return K_.extrapolate(np.ascontiguousarray(F, dtype=np.float64), float(noise), bool(smooth))


def _run_levels(level_fn, grid0, tol, max_points, smooth, n=1):
    """Refine (Nt, Ny) by 2, row by row, until each row's estimate meets tol * amplitude.

    ``level_fn(Nt, Ny, rows)`` -> array (len(rows), 4) of (P2, C2_mech, C2_chem, amplitude) of
    the rows ``rows`` (indices into 0..n-1) on grid (Nt, Ny).  A row that meets tol (and whose
    amplitude meets it too) is done: it is not evaluated on finer grids, and its result depends
    on its own values only (not on the other rows).  ValueError when the next grid would exceed
    max_points with rows left.  Returns (best (n, 4), est_rel (n,), grids (n, 2) (each row's
    finest grid), order (n, 4)).  ``smooth`` selects the extrapolation rules of
    :func:`_extrapolate` (and 3 or 4 grids at least)."""
    Nt, Ny = grid0
    need = 3 if smooth else 4
    best = np.full((n, 4), np.nan)
    est = np.full(n, np.nan)
    grids = np.zeros((n, 2), dtype=np.int64)
    order = np.zeros((n, 4), dtype=np.int64)
    active = np.arange(n)
    hist = []                         # one (len(active at that level), 4) array per level
    last = ""
    while True:
        if Nt * Ny > max_points:
            if len(hist) < need:
                last = (f"; only {len(hist)} grid(s) from {grid0} fit, and the estimate needs "
                        f"{need}")
            rows = "" if n == 1 else f" for {active.size} of {n} rows"
            raise ValueError(f"tol={tol:g} is not reachable within the grid budget "
                             f"max_points={max_points} (Nt*Ny){rows}{last}; the convergence "
                             "may be only algebraic (non-smooth control) or the control may "
                             "need more resolution: raise max_points or relax tol")
        hist.append(np.asarray(level_fn(Nt, Ny, active), dtype=float).reshape(active.size, 4))
        if len(hist) >= need:
            b, e, o, amp_ok = _estimate_rows(hist, 1.0 / Ny, smooth, tol)
            # the amplitude normalises the tolerance: it must be converged to tol as well
            done = (e <= tol) & amp_ok
            rows = active[done]
            best[rows], est[rows], order[rows] = b[done], e[done], o[done]
            grids[rows] = (Nt, Ny)
            keep = ~done
            if not keep.any():
                return best, est, grids, order
            active = active[keep]
            hist = [v[keep] for v in hist]
            last = (f"; the finest affordable grid {(Nt, Ny)} gives an error estimate of "
                    f"{float(np.max(e[keep])):.2e} of the amplitude")
        Nt, Ny = 2 * Nt, 2 * Ny


def _estimate_rows(vals, h, smooth, tol=np.inf):
    """Per row (control): extrapolated values (:func:`_extrapolate` on each output), est_rel =
    the largest absolute estimate of P2, C2_mech, C2_chem divided by the (extrapolated)
    amplitude, the orders reached per output, and whether the amplitude's own estimate meets
    tol (relative).  The round-off level of each output on the finest grid is 256 ulps of
    max(|value|, amplitude), times 1/h for P2, C2_mech and C2_chem (difference quotients and
    sums of their products: the measured round-off grows like eps/h, about 3 eps/h of the
    amplitude at most).  Compiled: :func:`gaitsearch.weak.fd.ladder_kernels.estimate_rows`."""
    V = np.ascontiguousarray(np.stack(vals), dtype=np.float64)      # (levels, n, 4)
    n = V.shape[1]
    best = np.empty((n, 4))
    est_rel = np.empty(n)
    order = np.empty((n, 4), dtype=np.int64)
    amp_ok = np.empty(n, dtype=np.bool_)
    K_.estimate_rows(V, float(h), bool(smooth), float(tol), best, est_rel, order, amp_ok)
    return best, est_rel, order, amp_ok


def _initial_grid(K, L):
    """First grid of the tol-driven sequence: Nt > 2K (temporal DFT without aliasing) and
    Ny > 4L (quadratic products without aliasing), powers of two, at least (8, 8)."""
    Nt = max(8, 1 << int(math.ceil(math.log2(2 * K + 1))))
    Ny = max(8, 1 << int(math.ceil(math.log2(4 * L + 1))))
    return Nt, Ny


def _finest_ny(grid0, max_points):
    """Largest Ny of the doubling sequence from ``grid0`` within ``max_points`` (memory bound)."""
    Nt, Ny = grid0
    while 4 * Nt * Ny <= max_points:
        Nt, Ny = 2 * Nt, 2 * Ny
    return Ny


def _effective_KL(basis, X):
    """Highest harmonic and spatial mode carrying a nonzero coefficient in any row of X."""
    f, k, tm, l, sp = basis.index_arrays
    used = np.any(np.asarray(X) != 0, axis=0)
    if not used.any():
        return 1, 1
    return int(k[used].max()), max(int(l[used].max()), 1)


def _row_initial_grids(basis, X):
    """(n, 2) first grid of each row's tol-driven sequence, from the row's own highest
    harmonic and spatial mode (so a row's result does not depend on the batch it is in)."""
    f, k, tm, l, sp = basis.index_arrays
    used = np.asarray(X) != 0
    Kr = np.maximum(np.max(np.where(used, k[None, :], 0), axis=1, initial=0), 1)
    Lr = np.maximum(np.max(np.where(used, l[None, :], 0), axis=1, initial=0), 1)
    cache = {}
    out = np.empty((used.shape[0], 2), dtype=np.int64)
    for i, KL in enumerate(zip(Kr.tolist(), Lr.tolist())):
        if KL not in cache:
            cache[KL] = _initial_grid(*KL)
        out[i] = cache[KL]
    return out
