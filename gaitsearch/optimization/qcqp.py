"""The QCQP of the gait problem, solved with a certificate.

    maximise  P2 = x'Px   subject to   C2 = x'Cx = cost,   amplitude = x'Ax <= a,

A positive definite (factorised), C symmetric (never inverted), P indefinite.
:func:`solve_qcqp` returns the global maximum together with a dual bound that proves it.

Why the dual bound is tight
---------------------------
Whiten the amplitude, ``y = R x`` with ``A = R'R`` (Cholesky: A, not C, is factorised), and scale
to the unit ball.  The problem becomes ``max y'Py`` s.t. ``y'Cy = c``, ``|y| <= 1``.  For any
multipliers ``mu`` (free) and ``nu >= 0`` with ``P - mu C - nu I <= 0`` (negative semidefinite),
every feasible y has ``y'Py <= mu y'Cy + nu |y|^2 <= mu c + nu``.  The best such bound takes
``nu = max(lambda_max(P - mu C), 0)``, so the dual is the one-dimensional convex problem

    D* = min_mu D(mu),   D(mu) = mu c + max(lambda_max(P - mu C), 0).

It has no gap.  D is convex and tends to +infinity on both sides when the problem is strictly
feasible (``c < lambda_max(C)``; the slope is c > 0 on the right and ``lambda_max(C) - c > 0`` on
the left), so a minimiser mu* exists and ``0`` lies in the subdifferential of D there.  The
subdifferential of ``lambda_max(P - mu C)`` is ``{-v'Cv : v a unit vector of the top eigenspace
E}``, and this set is already an interval: ``v -> v'Cv`` maps the unit sphere of E, which is
connected when dim E >= 2, onto ``[lambda_min(C|E), lambda_max(C|E)]`` (a point when dim E = 1).
Hence 0 in the subdifferential yields a unit ``v`` in E and a ``t`` in [0, 1] with
``t v'Cv = c`` (t = 1 when ``lambda_max(P - mu* C) > 0``, the amplitude bound active; any t when
it is 0, the bound inactive).  The point ``y = sqrt(t) v`` is feasible and
``y'Py = t (lambda_max + mu* v'Cv) = mu* c + max(lambda_max, 0) = D*``: primal equals dual.
This is the S-lemma for two quadratic constraints one of which is positive definite (Polyak
1998; Yakubovich); the argument above is its direct form, and it is also how the optimum is
recovered: from the top eigenvectors on either side of mu*, combined in their span to hit
``v'Cv = c`` exactly when the top eigenspace is degenerate at mu* (a crossing of two branches; the
time-shift symmetry makes every eigenspace at least two-dimensional, and C is a multiple of the
identity on each such symmetric pair).

The boundary case ``c = lambda_max(C)`` (the feasible set is its own boundary: at lam = 0 the
s-only ansatz has amplitude = 2 C2 identically; docs/paper-notes.md, note 9) has its optimum on
the top eigenspace E_C of C, ``lambda_max(P|E_C)``, computed directly; D then decreases to it as
mu -> -infinity.  It is reached at finite mu when E_C is invariant under P, as in both lam = 0
cases of the paper (gap at round-off); otherwise the reported bound is D at the mu where the
subgradient vanished to 1e-13, and the gap is of order 1e-6.
Feasibility is decided at the stated tolerance: the problem is feasible when
``cost <= (1 + tol) * a * lambda_max(C, A)`` with ``tol = 1e-10``; when
``lambda_max < cost/a <= (1 + tol) lambda_max`` the amplitude bound used is raised to
``cost/lambda_max`` (at most ``a (1 + tol)``) and the gait reports that amplitude.

The solve, in named steps
-------------------------
The dense solver (:mod:`gaitsearch.optimization.qcqp_dense`):

1. ``_whiten``: ``y = R x`` with ``A = R'R``, scaled to the unit ball and normalised
   (``lambda_max(C) = 1``, ``|P| = 1``); decides feasibility.
2. ``_Dual``: ``D(mu)``, its subgradient and the top eigenpair of ``P - mu C`` at each
   multiplier tried, keeping the best bound met.
3. ``_bracket``: multipliers on both sides of the minimiser of D.
4. ``_Candidates``: feasible points from each bracket (scaled top eigenvectors, and their
   combination on the cost when the bracket straddles a crossing), and on the boundary case
   the top eigenspace of C.
5. ``_refine``: the safeguarded search for mu* (``_next_multiplier``), stopping when primal
   and dual agree to round-off.
6. ``_unwhiten``: back to x, with the exact cost.

Two implementations of these steps stay, each the faster one on its side of n of about 40
(``benchmarks/bench_compiled_small.py``, CPU time on the spectral forms: the compiled one 11
times faster at n = 8, the dense one 13 times faster at n = 128): the dense one, on numpy and
LAPACK, and the compiled one of :mod:`gaitsearch.optimization.qcqp_kernels` for n <=
:data:`SMALL_N`, whose cost at small n is arithmetic rather than numpy's per-call overhead.
Block-diagonal forms from n = 256 are solved on a subspace by
:mod:`gaitsearch.optimization.qcqp_blocks`.  The problem's tolerances, :class:`Infeasible` and
:class:`QCQPSolution` are in :mod:`gaitsearch.optimization.qcqp_problem`.
tests/test_qcqp_small.py holds the two against each other.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.checks import positive_number
from gaitsearch.kernel_cache import Entry
from gaitsearch.optimization import qcqp_kernels as QK
from gaitsearch.optimization import qcqp_blocks
from gaitsearch.optimization.qcqp_dense import _solve_dense
from gaitsearch.optimization.qcqp_problem import (BOUNDARY_TOL, CLUSTER_TOL, FEASIBILITY_TOL,
                                                  FLAT_SUBGRADIENT, MAX_STEP, SAFEGUARD,
                                                  Infeasible, QCQPSolution, _asymmetry,
                                                  _BAND, _check_matrix, _infeasible)
from gaitsearch.linalg.blockdiag import BlockDiag
from gaitsearch.linalg.threads import single_threaded_blas

__all__ = ["Infeasible", "QCQPSolution", "solve_qcqp", "FEASIBILITY_TOL"]


@single_threaded_blas
def solve_qcqp(P, C, A, cost, amplitude=1.0, tol=FEASIBILITY_TOL, rtol=1e-15, max_iter=200):
    """Global maximum of ``x'Px`` subject to ``x'Cx = cost`` and ``x'Ax <= amplitude``.

    Parameters
    ----------
    P, C, A : array_like or BlockDiag, shape (n, n)
        Symmetric; A positive definite (factorised), C any symmetric matrix (not inverted).
        With C and A block-diagonal of one layout (:class:`~gaitsearch.linalg.blockdiag.BlockDiag`,
        as the forms are) and n >= 256, the problem is whitened block by block and solved on
        a subspace with a Cholesky certificate (:mod:`gaitsearch.optimization.qcqp_blocks`),
        in about the time of one dense eigensolve; otherwise densely.
    cost, amplitude : float > 0
    tol : float
        Feasibility tolerance on the amplitude bound (see the module docstring).
    rtol : float
        Stop when the certificate gap is below ``rtol (1 + |mu|)`` in units of the scale of P
        (the round-off of ``lambda_max(P - mu C)`` in the whitened problem), or when the
        multiplier is pinned to round-off.
    max_iter : int
        Most refinement steps of the multiplier search (after bracketing).

    Returns
    -------
    QCQPSolution

    Raises
    ------
    Infeasible
        When ``cost > (1 + tol) * amplitude * lambda_max(C, A)``.
    ValueError
        For non-symmetric or non-finite matrices, or A not positive definite.

    Notes
    -----
    The dual ``min_mu mu c + max(lambda_max(P - mu C), 0)`` (module docstring) is minimised by a
    safeguarded search on its monotone subgradient ``c - v'Cv``: Newton steps on
    ``lambda_max(P - mu C) = 0`` (its derivative is ``-v'Cv``) towards a kink where the
    amplitude bound becomes inactive, secant (Illinois) steps where the subgradient changes sign
    smoothly, bisection otherwise.  Every bracket update yields a feasible candidate, so the
    search stops as soon as primal and dual agree to round-off.
    """
    cost = positive_number("cost", cost)
    amplitude = positive_number("amplitude", amplitude)
    if qcqp_blocks.applicable(P, C, A):
        for name, M in (("P", P), ("C", C), ("A", A)):
            _check_blocks(name, M, C.n)
        out = qcqp_blocks.solve_large(
            P, C, A, cost, amplitude, tol, dense_solver=solve_qcqp,
            infeasible=lambda kappa: _infeasible(kappa, cost, amplitude),
            boundary_tol=BOUNDARY_TOL)
        if out is not None:
            return QCQPSolution(**out)
    small = _solve_small(P, C, A, cost, amplitude, tol, rtol, max_iter)
    if small is not None:
        return small
    return _solve_dense(P, C, A, cost, amplitude, tol, rtol, max_iter)


def _check_blocks(name, M, n):
    """Shape, finiteness and symmetry of a BlockDiag (block by block) or dense matrix."""
    if not isinstance(M, BlockDiag):
        _check_matrix(name, M, n)
        return
    if M.n != n:
        raise ValueError(f"{name} must be a ({n}, {n}) matrix, got shape {M.shape}")
    for d in M.data:
        if not np.isfinite(d.max(initial=0.0) + d.min(initial=0.0)):   # no n x n temporary
            raise ValueError(f"{name} contains NaN or infinite entries")
        scale = max(float(d.max(initial=0.0)), -float(d.min(initial=0.0)), np.finfo(float).tiny)
        if d.shape[1] > _BAND:
            asym = max(_asymmetry(b) for b in d)
        else:
            asym = float(np.abs(d - d.transpose(0, 2, 1)).max(initial=0.0))
        if asym > 1e-10 * scale:
            raise ValueError(f"{name} must be symmetric")


SMALL_N = 16
"""Largest n solved by the compiled solver (:mod:`gaitsearch.optimization.qcqp_kernels`):
the same steps, without the per-call overhead of numpy and of the Python objects (module
docstring, "Two implementations")."""


_SMALL = Entry(QK.solve, "small QCQP")


KERNEL_CONSTS = (BOUNDARY_TOL, CLUSTER_TOL, FLAT_SUBGRADIENT, SAFEGUARD, MAX_STEP)
"""The constants of the solve, in the order :func:`gaitsearch.optimization.qcqp_kernels.solve`
takes them."""


_CASES = ("amplitude inactive", "amplitude active", "boundary")


def _solve_small(P, C, A, cost, amplitude, tol, rtol, max_iter):
    """:func:`solve_qcqp` for n <= SMALL_N by the compiled solver, or None for a larger (or
    malformed: :func:`_check_matrix` raises then) problem."""
    shape = np.shape(P)
    if len(shape) != 2 or not 0 < shape[0] <= SMALL_N:     # before any dense copy
        return None
    mats = [np.array(M, dtype=float, order="C") for M in (P, C, A)]   # one signature
    n = shape[0]
    if any(M.shape != (n, n) for M in mats):
        return None
    cost = positive_number("cost", cost)
    amplitude = positive_number("amplitude", amplitude)
    out = _SMALL.call(*mats, cost, amplitude, float(tol), float(rtol), int(max_iter), KERNEL_CONSTS)
    status, which, x, yy, value, upper, mu, nu, amp_used, boundary, iterations, kappa = out
    if status == QK.NOT_FINITE or status == QK.ASYMMETRIC:
        _check_matrix("PCA"[which], mats[which], n)        # raises
    if status == QK.NOT_PD:
        raise ValueError("the amplitude form A must be positive definite")
    if status == QK.INFEASIBLE:
        max_cost = max(kappa, 0.0) * amplitude
        raise Infeasible(
            f"no control reaches C2 = {cost:g} with amplitude <= {amplitude:g}: the largest "
            f"C2 at that amplitude is {max_cost:.6g}", cost=cost, max_cost=max_cost)
    if status == QK.UNBOUNDED:
        raise RuntimeError("could not bracket the dual minimiser (unbounded multiplier)")
    if status == QK.NO_BRACKET:
        raise RuntimeError("could not bracket the dual minimiser")
    if status == QK.NO_CANDIDATE:        # pragma: no cover - a bracket always yields one
        raise RuntimeError("no feasible candidate found")
    case = _CASES[2 if boundary else int(yy > 1.0 - BOUNDARY_TOL)]
    return QCQPSolution(x=x, value=value, upper_bound=upper, mu=mu, nu=nu,
                        amplitude_used=amp_used, amplitude_active=case != "amplitude inactive",
                        case=case, iterations=iterations)
