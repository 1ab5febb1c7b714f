"""Finite-difference solvers of the first- and second-order weak-actuation problems.

The time-periodic solution is computed directly on the periodic space-time grid
``t_n = n T/Nt``, ``y_j = -1/2 + j/Ny``, with node ``j = 0`` at the seam.

First order (eq. (21), with eq. (22))
    The unknown is ``z = w1 - s1 - u1`` (the large-lambda balance of section VIII;
    docs/paper-notes.md, note 3), which solves
    ``d_t z - d_yy z + lam z = -d_t u1 + d_yy (s1 + u1)``: it is small when lam is large, so
    ``lam (s1 + u1 - w1) = -lam z`` is formed without cancellation.  Space: the 3-point
    Laplacian ``(z[j-1] - 2 z[j] + z[j+1]) / h^2``.  Time: the periodic trapezoidal rule
    (Crank-Nicolson on a circle),
    ``(z_n - z_{n-1})/dt + A (z_n + z_{n-1})/2 = ...`` for every term, including
    ``-d_t u1 -> -(u_n - u_{n-1})/dt``.  The system is circulant in time, so the temporal DFT
    diagonalises it exactly: frequency k of the grid sees the exact resolvent of the spatial
    operator at the warped frequency ``Om_k = (2/dt) tan(pi k/Nt)`` (the bilinear map),

        (i Om_k + lam - D2) z_k = -i Om_k u_k + D2 (s_k + u_k),

    one complex periodic tridiagonal system per frequency, solved in a Numba kernel
    (:func:`gaitsearch.weak.fd.kernels.solve_periodic`).  Because ``Re(i Om_k + lam - D2) >= 0`` for
    every k, the discrete response never exceeds ``|forcing| / max(lam, |Om_k|)``: there is no
    amplification or oscillation however large ``dt lam`` or ``dt/h^2`` are, and at the Nyquist
    frequency of an even Nt the rule gives ``w1 = s1`` (z = -u1), the limit ``Om -> infinity``.
    Errors are ``O(dt^2 + h^2)`` with expansions in even powers of dt and h.

Functionals
    The combinations of first-order fields are those of :mod:`gaitsearch.weak.functionals` (the
    one definition), evaluated by the kernels through their compiled twins and by
    :func:`functionals_of` in numpy; this solver supplies the discretisation: the forward
    difference D for d_y at the half points, the staggering of R below, grid means, and the
    discrete seam weight :func:`seam_weights` of eq. (27).

Cost and amplitude (eqs. (23), (28))
    ``C2_mech = <mean(D w1 D s1)>`` with the forward difference D at the half points (the form
    that sums by parts to the 3-point Laplacian), ``C2_chem = -lam <mean(u1 z)>``,
    ``amplitude = <mean((D s1)^2 + u1^2)>``.  Time means of products are exact grid means,
    computed by the discrete Parseval identity from the temporal DFT.

Second order (eqs. (26), (27))
    ``R = <(D w1 + V1) D(z + u1)> + (lam/2) <(z + u1)(u1 + 3 z)>`` (the right-hand side in terms
    of z, see :mod:`gaitsearch.spectral`); the first product is formed at the half points and
    averaged to the nodes, ``V1 = -(w1[1] - w1[-1])/(2h)`` is the central difference across the
    seam.  ``<w2>`` is the periodic solution of ``-(W[j-1] - 2W[j] + W[j+1])/h^2 + lam W = R``
    and ``P2 = -(W[1] - W[-1])/(2h)``, the second-order central difference at the seam.  With
    the half-point form, the discrete solvability condition at lam = 0 holds to round-off
    (``sum_j R_j = 0``, the discrete image of ``<d_t (z + u1)^2> = 0``); P2 never depends on the
    mean of R nor on the gauge of ``<w2>``: it is computed from the Dirichlet problem with
    ``W(seam) = 0``, whose seam difference equals the periodic one because the homogeneous
    solution is symmetric about the seam.  The matrix ``tridiag(-1, 2 + lam h^2, -1)`` is an
    M-matrix, so for lam up to 1e12 (a layer of width lam**-0.5 at the seam when R is not
    smooth across it) the discrete solution obeys the maximum principle: no spurious
    oscillation, ``min(R)/lam <= W <= max(R)/lam``.

Resolution
    ``grid=(Nt, Ny)`` evaluates on one grid (``error_estimate`` from the grid halved in both
    directions).  ``tol=...`` chooses the first grid from the control's modes (Nt > 2K for the
    temporal DFT, Ny > 4L so that the quadratic products do not alias; lambda and omega need no
    extra resolution for band-limited controls, whose discrete solution has no layers), doubles
    Nt and Ny together (dt proportional to h) and extrapolates, Richardson with orders checked
    on the data (:func:`_extrapolate`), until its own estimate of the error of P2, C2_mech and
    C2_chem, divided by the amplitude, meets tol (and the amplitude's own estimate too).  For a
    modal control the expansion is in even powers (the discrete solution is analytic in h^2 and
    dt^2): a Romberg table with the orders 2, 4, 6, ..., each column checked on its observed
    ratio, a column at the round-off floor (``eps/h`` of the amplitude: every output is a
    difference quotient) counting as converged; for sampled functions every order must be
    confirmed by two ratios, a leading first-order term (point-sampled jumps) is removed once
    and nothing assumed beyond it, and without a confirmed order the estimate is a first-order
    envelope of the last differences.  In a batch every row is refined on its own until its
    own estimate meets tol, and no further.  A tol the budget ``max_points`` (Nt * Ny) cannot
    reach raises ValueError.  The fields ``V1``, ``w1``, ``<w2>`` of the result are those of
    the finest grid (not extrapolated).

For a modal :class:`~gaitsearch.controls.control.Control` the temporal DFT of its samples on a grid with
``Nt > 2K`` is known in closed form (nonzero at frequencies 1..K only), so only those K systems
are solved: the result is the exact solution of the (Nt, Ny) space-time difference equations at
a cost independent of Nt.  Each of those systems is circulant in space, so it is solved in
closed form in the control's spatial modes (:mod:`gaitsearch.weak.fd.rows`, the kernel of
:func:`evaluate_fd` and :func:`evaluate_batch`).  Sampled arrays (any function, smooth or not) go through an FFT in t
and every frequency is solved.

Public functions: :func:`evaluate_fd` (what ``gs.evaluate(ctrl, lam, method="fd")`` calls),
:func:`evaluate_sampled` (arrays s1, u1 on a grid), :func:`evaluate_functions` (callables,
sampled on the grids the tolerance needs), :func:`evaluate_batch` (rows of a coefficient
matrix, one kernel call), :func:`functionals_of` (the FD route in numpy, with any bilinear
``pair``: the FD quadratic forms of :mod:`gaitsearch.weak.forms` use it) and
:func:`seam_weights` (the discrete seam weight of eq. (27)).
"""
from __future__ import annotations

import math

import numpy as np

from gaitsearch import memory
from gaitsearch.controls.control import Control, grid as std_grid
from gaitsearch.checks import integer, positive_number
from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.weak.fd.grid import (SCHEME_ORDER, _check_grid, _fields_from_hat, _modal_hat,
                                     _run_modal, _sampled_hat, _solve_hat)
from gaitsearch.weak.fd.ladder import _effective_KL, _finest_ny, _initial_grid, _run_levels
from gaitsearch.weak.result import Evaluation

__all__ = ["evaluate_fd", "evaluate_sampled", "evaluate_functions", "DEFAULT_TOL", "MAX_POINTS",
           "SCHEME_ORDER"]

DEFAULT_TOL = 1e-6
"""Tolerance used when neither ``grid`` nor ``tol`` is given."""

MAX_POINTS = 2**22
"""Default grid budget: the largest ``Nt * Ny`` a tolerance-driven evaluation may use."""

_NAMES = ("P2", "C2_mech", "C2_chem", "amplitude")


def _grid_or_tol(grid, tol):
    if grid is not None and tol is not None:
        raise ValueError("give either grid=(Nt, Ny) or tol=..., not both")
    if grid is None and tol is None:
        tol = DEFAULT_TOL
    return grid, (None if tol is None else positive_number("tol", tol))


def evaluate_fd(ctrl: Control, lam, *, grid=None, tol=None, max_points=MAX_POINTS,
                estimate=True) -> Evaluation:
    """Finite-difference evaluation of a control: eqs. (21), (23), (26),
    perf_2 on the periodic space-time grid (see the module docstring).

    Parameters
    ----------
    ctrl : Control
    lam : float >= 0
    grid : (Nt, Ny), optional
        One explicit grid (``Nt > 2K``, ``Ny > 2L``).  ``error_estimate`` is then the largest
        difference of P2, C2_mech, C2_chem to the grid (Nt/2, Ny/2), divided by the amplitude
        (NaN when that grid is too coarse or ``estimate=False``).
    tol : float, optional
        Target for the absolute error of P2, C2_mech and C2_chem divided by the amplitude
        (default 1e-6 when no grid is given).  The grid is refined by 2 in t and y and the
        results extrapolated until the estimate meets tol; ValueError if that needs more than
        ``max_points`` grid points.
    max_points : int
        Budget ``Nt * Ny`` of the finest grid in tol mode.
    estimate : bool
        In grid mode, whether to spend the (cheaper) half grid on an error estimate.

    Returns
    -------
    Evaluation
        ``method="fd"``, ``grid=(Nt, Ny)`` (the finest grid used), ``error_estimate`` as above.

    Examples
    --------
    >>> import gaitsearch as gs
    >>> ev = gs.evaluate(gs.limits.travelling_wave(), 0.0, method="fd", tol=1e-8)
    >>> abs(ev.P2 - gs.limits.P2_slow_turnover) < 1e-8
    True
    """
    if not isinstance(ctrl, Control):
        raise TypeError(f"ctrl must be a gaitsearch.Control, got {type(ctrl).__name__}")
    lam = check_lam(lam)
    grid, tol = _grid_or_tol(grid, tol)
    basis = ctrl.basis
    x = ctrl.coeffs[None, :]
    if grid is not None:
        Nt, Ny = _check_grid(grid, basis.K, basis.L)
        vals = _run_modal(basis, x, lam, Nt, Ny)[0]
        err = _grid_estimate(vals, lambda a, b: _run_modal(basis, x, lam, a, b)[0], Nt, Ny,
                             basis.K, basis.L, estimate)
    else:
        max_points = integer("max_points", max_points, 16)
        Kx, Lx = _effective_KL(basis, x)
        memory.require(f"finite differences of {basis.describe()} to tol={tol:g}",
                       memory.fd_bytes(basis.size, _finest_ny(_initial_grid(Kx, Lx), max_points)))
        best, est, grids, _ = _run_levels(lambda a, b, rows: _run_modal(basis, x, lam, a, b),
                                          _initial_grid(Kx, Lx), tol, max_points, True)
        vals, err = best[0], float(est[0])
        Nt, Ny = (int(v) for v in grids[0])

    def fields(what, **_):
        Sh, Uh, ks, Om = _modal_hat(basis, ctrl.coeffs, Nt, Ny)
        _, Z, R = _solve_hat(Sh, Uh, ks, Om, Nt, Ny, lam)
        return _fields_from_hat(Sh, Uh, ks, Nt, Ny, basis.omega, lam, Z, R, what)

    return _evaluation(vals, lam, (Nt, Ny), err, ctrl, fields)


def _evaluation(vals, lam, grid, err, ctrl, fields):
    return Evaluation(P2=float(vals[0]), C2_mech=float(vals[1]), C2_chem=float(vals[2]),
                      amplitude=float(vals[3]), lam=lam, method="fd", grid=tuple(grid),
                      error_estimate=float(err), control=ctrl, _fields=fields)


def _grid_estimate(vals, coarse_fn, Nt, Ny, K, L, estimate):
    """max |fine - coarse| / amplitude for P2, C2_mech, C2_chem with the grid halved."""
    if not estimate or Nt % 2 or Ny % 2 or Nt // 2 <= 2 * K or Ny // 2 <= 2 * L or Ny // 2 < 4:
        return float("nan")
    coarse = coarse_fn(Nt // 2, Ny // 2)
    d = float(np.max(np.abs(vals[:3] - coarse[:3])))
    return 0.0 if d == 0 else (d / vals[3] if vals[3] > 0 else float("inf"))


def _check_fields(s, u):
    if s is None and u is None:
        raise ValueError("give at least one of s and u")
    arrs = []
    for name, a in (("s", s), ("u", u)):
        if a is None:
            arrs.append(None)
            continue
        a = np.asarray(a, dtype=float)
        if a.ndim != 2:
            raise ValueError(f"{name} must be a 2-D array of shape (Nt, Ny), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or infinite samples")
        arrs.append(a)
    shape = next(a.shape for a in arrs if a is not None)
    for name, a in zip("su", arrs):
        if a is not None and a.shape != shape:
            raise ValueError(f"s and u must have the same shape, got {arrs[0].shape} and "
                             f"{arrs[1].shape}")
    s, u = (np.zeros(shape) if a is None else a for a in arrs)
    _check_grid(shape)
    return s, u


def _sampled_values(s, u, omega, lam):
    Nt, Ny = s.shape
    Sh, Uh, ks, Om = _sampled_hat(s, u, Nt, Ny, omega)
    vals, Z, R = _solve_hat(Sh, Uh, ks, Om, Nt, Ny, lam)
    return vals, (Sh, Uh, ks, Z, R)


def evaluate_sampled(s, u, omega, lam, *, estimate=True) -> Evaluation:
    """Finite-difference evaluation of sampled controls (no band limit needed).

    Parameters
    ----------
    s, u : array_like, shape (Nt, Ny), or None (a zero field)
        s1 and u1 on ``t_n = n T/Nt``, ``y_j = -1/2 + j/Ny``, ``T = 2 pi/omega``; zero time mean.
    omega : float > 0
    lam : float >= 0
    estimate : bool
        Spend the subsampled grid ``[::2, ::2]`` (both sizes even) on an error estimate:
        ``error_estimate`` = max difference of P2, C2_mech, C2_chem / amplitude (NaN otherwise).

    Returns
    -------
    Evaluation with ``control=None``.
    """
    omega = positive_number("omega", omega)
    lam = check_lam(lam)
    s, u = _check_fields(s, u)
    Nt, Ny = s.shape
    vals, (Sh, Uh, ks, Z, R) = _sampled_values(s, u, omega, lam)
    err = _grid_estimate(vals, lambda a, b: _sampled_values(s[::2, ::2], u[::2, ::2], omega,
                                                            lam)[0], Nt, Ny, 1, 1, estimate)

    def fields(what, **_):
        return _fields_from_hat(Sh, Uh, ks, Nt, Ny, omega, lam, Z, R, what)

    return _evaluation(vals, lam, (Nt, Ny), err, None, fields)


def _sample_functions(s_fn, u_fn, omega, Nt, Ny):
    """Samples on the standard grid; the functions get the broadcastable arrays t (Nt, 1) and
    y (1, Ny), so separable functions cost O(Nt + Ny) before the product."""
    t, y = std_grid(Nt, Ny, 2 * math.pi / omega)
    t, y = t[:, None], y[None, :]
    out = []
    for fn in (s_fn, u_fn):
        if fn is None:
            out.append(np.zeros((Nt, Ny)))
            continue
        a = np.asarray(fn(t, y), dtype=float)
        if a.shape != (Nt, Ny):
            try:
                a = np.array(np.broadcast_to(a, (Nt, Ny)))
            except ValueError:
                raise ValueError(f"the function returned shape {a.shape}, which does not "
                                 f"broadcast to the grid {(Nt, Ny)}") from None
        out.append(a)
    return out


def evaluate_functions(s_fn, u_fn, omega, lam, *, grid=None, tol=None, start=(16, 16),
                       max_points=MAX_POINTS, estimate=True) -> Evaluation:
    """Finite-difference evaluation of controls given as functions ``s_fn(t, y)``,
    ``u_fn(t, y)`` (numpy-vectorised; None for a zero field), sampled on the FD grids.

    The functions are called with broadcastable arrays ``t`` of shape (Nt, 1) and ``y`` of
    shape (1, Ny) and must return an array that broadcasts to (Nt, Ny).  At a jump, sample the
    mean of the one-sided limits (as ``np.sign(0) = 0`` does, and as the Fourier series
    converges): the sampled energies then have an error expansion in integer powers of h.

    Unlike :meth:`Control.from_function` nothing is band-limited: a discontinuous function is
    sampled as it is, and the (then algebraic) convergence is what the estimate sees.

    Parameters
    ----------
    s_fn, u_fn : callable or None
    omega : float > 0
    lam : float >= 0
    grid : (Nt, Ny), optional
        One explicit grid; the estimate compares with the subsampled grid.
    tol : float, optional
        As in :func:`evaluate_fd`; the sequence starts at ``start`` and doubles both sizes.
    start : (Nt, Ny)
        First grid of the tol-driven sequence.
    max_points : int
        Budget ``Nt * Ny`` of the finest grid.
    estimate : bool
        In grid mode, whether to spend the subsampled grid on an error estimate.
    """
    omega = positive_number("omega", omega)
    lam = check_lam(lam)
    if s_fn is None and u_fn is None:
        raise ValueError("give at least one of s_fn and u_fn")
    for name, fn in (("s_fn", s_fn), ("u_fn", u_fn)):
        if fn is not None and not callable(fn):
            raise TypeError(f"{name} must be callable or None, got {type(fn).__name__}")
    grid, tol = _grid_or_tol(grid, tol)
    if grid is not None:
        Nt, Ny = _check_grid(grid)
        return evaluate_sampled(*_sample_functions(s_fn, u_fn, omega, Nt, Ny), omega, lam,
                                estimate=estimate)
    max_points = integer("max_points", max_points, 16)
    Nt0, Ny0 = _check_grid(start)
    best, est, grids, _ = _run_levels(
        lambda a, b, rows: _sampled_values(*_check_fields(*_sample_functions(s_fn, u_fn, omega,
                                                                             a, b)),
                                           omega, lam)[0][None, :],
        (Nt0, Ny0), tol, max_points, False)
    Nt, Ny = (int(v) for v in grids[0])
    s, u = _sample_functions(s_fn, u_fn, omega, Nt, Ny)

    def fields(what, **_):
        _, (Sh, Uh, ks, Z, R) = _sampled_values(s, u, omega, lam)
        return _fields_from_hat(Sh, Uh, ks, Nt, Ny, omega, lam, Z, R, what)

    return _evaluation(best[0], lam, (Nt, Ny), float(est[0]), None, fields)
