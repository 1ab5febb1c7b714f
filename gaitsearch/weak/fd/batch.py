"""Many controls of one basis by finite differences: :func:`evaluate_batch`, one compiled
kernel call per grid (:func:`gaitsearch.weak.fd.rows.modal_rows`), each row refined on its own
grid ladder (:mod:`gaitsearch.weak.fd.ladder`), chunked within the memory budget."""
from __future__ import annotations

import numpy as np

from gaitsearch import memory
from gaitsearch.interrupts import interruptible
from gaitsearch.controls.basis import Basis
from gaitsearch.checks import integer
from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.weak.fd.grid import _check_grid, _run_modal
from gaitsearch.weak.fd.ladder import (_effective_KL, _finest_ny, _initial_grid,
                                       _row_initial_grids, _run_levels)
from gaitsearch.weak.fd.solver import MAX_POINTS, _NAMES, _grid_or_tol

__all__ = ["evaluate_batch", "row_bytes"]


@interruptible
def evaluate_batch(basis: Basis, X, lam, *, grid=None, tol=None, max_points=MAX_POINTS,
                   executor=None, chunk_size=4096) -> dict:
    """P2, C2_mech, C2_chem and amplitude of many controls of one basis (rows of X).

    One compiled kernel call per grid (:func:`gaitsearch.weak.fd.rows.modal_rows`), serial
    inside; with an ``executor`` (any :class:`concurrent.futures.Executor`, e.g. a
    ProcessPoolExecutor whose workers set NUMBA_NUM_THREADS=1) the rows are split into chunks of
    ``chunk_size`` evaluated in parallel.  Row by row the arithmetic is that of
    :func:`evaluate_fd` on the same grid.

    Parameters
    ----------
    basis : Basis
    X : array_like, shape (n, basis.size)
    lam : float >= 0
    grid : (Nt, Ny), optional
        One grid for all rows.
    tol : float, optional
        Tolerance mode (default 1e-6 when no grid): each row is refined on its own grid
        sequence (from its own highest harmonic and mode) until its own estimate meets tol,
        and then no further, so a row's result does not depend on the other rows of the batch
        (it equals :func:`evaluate_fd` of that row); ``error_estimate`` per row.  ValueError
        if a row needs more than ``max_points``.
    max_points, executor, chunk_size
        See above.  Without an executor the rows are evaluated in chunks that keep within the
        memory budget (:func:`gaitsearch.memory.rows_per_chunk`, :func:`row_bytes` per row
        beside the mode tables): rows are independent, so the chunks change nothing.

    Returns
    -------
    dict
        Arrays ``P2, C2_mech, C2_chem, amplitude, error_estimate`` of shape (n,), ``grids``
        of shape (n, 2) (each row's finest grid) and ``grid``, the finest of them.
    """
    if not isinstance(basis, Basis):
        raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    lam = check_lam(lam)
    X = np.asarray(X, dtype=float)
    if X.ndim == 1:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != basis.size:
        raise ValueError(f"X must have shape (n, {basis.size}) for {basis.describe()}, "
                         f"got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains NaN or infinite values")
    grid, tol = _grid_or_tol(grid, tol)
    chunk_size = integer("chunk_size", chunk_size, 1)
    if executor is not None and X.shape[0] > chunk_size:
        parts = [X[i:i + chunk_size] for i in range(0, X.shape[0], chunk_size)]
        futures = [executor.submit(evaluate_batch, basis, p, lam, grid=grid, tol=tol,
                                   max_points=max_points) for p in parts]
        return _joined([f.result() for f in futures])
    rows = memory.rows_per_chunk(f"finite differences of {basis.describe()}", row_bytes(basis),
                                 _batch_bytes(basis, X, grid, max_points))
    if X.shape[0] > rows:          # rows are independent: the chunks change nothing
        return _joined([evaluate_batch(basis, X[i:i + rows], lam, grid=grid, tol=tol,
                                       max_points=max_points)
                        for i in range(0, X.shape[0], rows)])
    n = X.shape[0]
    if grid is not None:
        Nt, Ny = _check_grid(grid, basis.K, basis.L)
        vals = _run_modal(basis, X, lam, Nt, Ny)
        est = np.full(n, np.nan)
        grids = np.tile(np.array([Nt, Ny], dtype=np.int64), (n, 1))
    else:
        max_points = integer("max_points", max_points, 16)
        vals = np.empty((n, 4))
        est = np.empty(n)
        grids = np.zeros((n, 2), dtype=np.int64)
        starts = _row_initial_grids(basis, X)
        # rows with the same first grid share the grid sequence; each row is refined until
        # its own estimate meets tol (rows that need no more are not evaluated further)
        for g0 in np.unique(starts, axis=0):
            sel = np.flatnonzero(np.all(starts == g0, axis=1))
            Xg = X[sel]
            b, e, gr, _ = _run_levels(lambda a, c, rows: _run_modal(basis, Xg[rows], lam, a, c),
                                      (int(g0[0]), int(g0[1])), tol, max_points, True,
                                      n=sel.size)
            vals[sel], est[sel], grids[sel] = b, e, gr
    out = {name: vals[:, i].copy() for i, name in enumerate(_NAMES)}
    out["error_estimate"] = est
    out["grids"] = grids
    out["grid"] = (_finest(grids) if n else
                   (grid if grid is not None else _initial_grid(*_effective_KL(basis, X))))
    return out


def row_bytes(basis: Basis, levels: int = 24) -> float:
    """Memory per row of :func:`evaluate_batch`: its contiguous copy, the masks of
    :func:`_row_initial_grids` (three (n, size) arrays) and the values of up to ``levels``
    grids of the tolerance mode."""
    return 8.0 * 4 * basis.size + 8.0 * 4 * 3 * levels


def _batch_bytes(basis, X, grid, max_points):
    """Fixed memory of :func:`evaluate_batch`: the mode tables of the finest grid
    (:func:`gaitsearch.memory.fd_bytes`)."""
    if grid is not None:
        return memory.fd_bytes(basis.size, _check_grid(grid, basis.K, basis.L)[1])
    max_points = integer("max_points", max_points, 16)
    return memory.fd_bytes(basis.size, _finest_ny(_initial_grid(*_effective_KL(basis, X)),
                                                  max_points))


def _joined(results):
    """One result of :func:`evaluate_batch` from those of consecutive chunks of rows."""
    out = {k: np.concatenate([r[k] for r in results]) for k in _NAMES + ("error_estimate", "grids")}
    out["grid"] = _finest(out["grids"])
    return out


def _finest(grids):
    """The largest (Nt, Ny) of the rows' grids (by Nt * Ny), as a tuple of ints."""
    if len(grids) == 0:
        return (0, 0)
    i = int(np.argmax(grids[:, 0] * grids[:, 1]))
    return int(grids[i, 0]), int(grids[i, 1])
