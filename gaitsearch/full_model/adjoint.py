"""The gradient of the full model's <V> and cost by the discrete adjoint of the periodic state.

The periodic state is ``v_0 = v_Nt`` for the fixed-step scheme ``v_{n+1} = step_n(v_n; c)``, and
each functional is a step-point mean ``G(c) = (1/Nt) sum_n g(v_n; c)`` (<V> and the cost C of
:meth:`SemiDiscretisation.cost`).  With the adjoint recursion

    lbar_n = g_v(v_n) / Nt + step_{n,v}^T lbar_{n+1},      n = Nt-1 .. 0,      lbar_Nt = lbar_0,

the derivative is ``dG/dc = sum_n (g_c(v_n) / Nt + step_{n,c}^T lbar_{n+1})`` (multiply the
tangent recursion by lbar_{n+1} and sum over the period: the boundary terms cancel by the
periodicity of both).  The periodicity ``lbar_0 = Phi_v^T lbar_0 + G_0`` (Phi the period map) is
the transpose of the tangent's ``X = Phi_v X + Phi_c``: it is solved by the same means as the
forward state, sweeps of the backward recursion Anderson-accelerated
(:func:`gaitsearch.full_model.solver.anderson_step`), from ``lbar = 0``.  The period map
contracts its slowest mode by about ``exp(-(4 pi^2 + lam) T)`` near r = 1 (the uniform mode by
``exp(-lam T)``; the reaction's rate is ``lam / r^2``, slower where the density is high), so
at the default tolerance 1e-9 (measured on the weak optima at eps = 1) two sweeps suffice at
lam = 1e4 (the second confirms the first), three at lam = 1e2, four or five at lam = 0 to 10
(Anderson); at lam = 0 the uniform mode is neutral (the mass is conserved) but does not enter
the gradient (every control conserves the mass).

Cost: the periodic state (:func:`periodic_state`), one recorded period (the stage values, Nt S
Ny numbers, :func:`~gaitsearch.full_model.adjoint_kernels.record_period`) and the sweeps, each
about a period's work for both functionals together, independent of the number of
coefficients P; the control adjoints are accumulated as time harmonics on the cells and
contracted with the basis' synthesis matrix at the end (:func:`coefficient_gradient`, O(P K L
Ny)).  Measured in ``benchmarks/bench_full_model.py --gradient``.

:func:`gradient` is the public entry: the adjoint by default, the tangent-linear model
(:func:`gaitsearch.full_model.sensitivity.tangent_gradient`, P directions carried through the
period) as the slow reference.
"""
from __future__ import annotations

import numpy as np

from gaitsearch import memory
from gaitsearch.checks import integer, positive_number
from gaitsearch.controls.control import Control
from gaitsearch.full_model import adjoint_kernels, drive, kernels
from gaitsearch.full_model.errors import PeriodicStateError, SolverError
from gaitsearch.full_model.semidiscrete import (DEFAULT_TABLEAU, NEWTON_MAXIT,
                                                SemiDiscretisation)
from gaitsearch.full_model.sensitivity import (Sensitivity, require_fixed_steps,
                                               tangent_gradient)
from gaitsearch.full_model.solver import anderson_step, periodic_state
from gaitsearch.interrupts import interruptible
from gaitsearch.weak.segment.control import SegmentControl

ADJOINT_ANDERSON = 3


def coefficient_gradient(ctrl, sd, H):
    """``dG_q/dc`` (Q, P) from the harmonic accumulators H (Q, 4, K, Ny) of the control adjoints
    (cos and sin parts of the face differences of eps s1, then of the cells of eps u1).

    The data are ``Re(P e^{i k omega t}) = Re P cos - Im P sin`` with ``P = eps (G @ c) @ ey``
    (G the basis' synthesis matrix, ey the cell values of ``e^{2 pi i l y}``, differenced over
    the faces for s), so ``dG/dc_p = eps Re sum (G[f] @ e_p) . (E_f Z_f)`` with
    ``Z = H_cos + i H_sin``."""
    if isinstance(ctrl, SegmentControl):
        return _segment_gradient(ctrl, sd, H)
    L = ctrl.basis.L
    ey = np.exp(2j * np.pi * np.outer(np.arange(-L, L + 1), sd.y))
    dey = np.roll(ey, -1, axis=-1) - ey
    G = ctrl.basis.synthesis                                     # (2, K, 2L+1, P)
    Zs, Zu = H[:, 0] + 1j * H[:, 1], H[:, 2] + 1j * H[:, 3]      # (Q, K, Ny)
    Ws, Wu = (np.einsum("qkj,lj->qkl", Z, e) for Z, e in ((Zs, dey), (Zu, ey)))  # (Q, K, 2L+1)
    return sd.eps * np.real(np.einsum("qkl,klp->qp", Ws, G[0])
                            + np.einsum("qkl,klp->qp", Wu, G[1]))


def _segment_gradient(ctrl, sd, H):
    """``dG_q/dc`` (Q, 2 K n) of a SegmentControl with respect to its real coefficient vector
    ``[Re coefs.ravel(), Im coefs.ravel()]`` (the order of
    :meth:`gaitsearch.SegmentBasis.coefficients`): the data are ``Re(P e^{i k omega t})`` with
    ``P_k = eps M_k @ coefs_k`` (:func:`~gaitsearch.full_model.drive.segment_synthesis`), so
    ``dG = Re sum_k (Z_k M_k) . dcoefs_k``: ``Re(Z M)`` on the real parts, ``-Im(Z M)`` on the
    imaginary ones."""
    Ms, Mu = drive.segment_synthesis(ctrl, sd.grid, sd.lam)
    Zs, Zu = H[:, 0] + 1j * H[:, 1], H[:, 2] + 1j * H[:, 3]      # (Q, K, Ny)
    W = np.stack([Zs[:, k] @ Ms[k] + Zu[:, k] @ Mu[k] for k in range(ctrl.K)], axis=1)
    W = W.reshape(W.shape[0], -1)                                 # (Q, K n)
    return sd.eps * np.concatenate([W.real, -W.imag], axis=1)


class _Recorded:
    """The periodic orbit's step points and stage values, and the backward sweep over them."""

    def __init__(self, sd, Nt, v0, newton_tol=1e-12, newton_maxit=NEWTON_MAXIT,
                 tableau=DEFAULT_TABLEAU):
        self.tableau = tableau
        S = tableau.shape[0]
        memory.require(f"the adjoint's recorded period ({Nt} steps, {S} stages, {sd.Ny} cells)",
                       8.0 * Nt * (S + 1) * sd.Ny, hint="use fewer steps or cells (grid)")
        self.sd, self.Nt = sd, Nt
        self.R = np.empty((Nt, sd.Ny))
        self.Ys = np.empty((Nt, S, sd.Ny))
        status = adjoint_kernels.record_period(
            np.array(v0, dtype=float), Nt, sd.period, sd.omega, sd.dsc, sd.dss, sd.uc, sd.us,
            sd.lam, sd.hc, sd.dc, tableau, newton_tol, newton_maxit, self.R, self.Ys)
        if status != kernels.OK:
            raise SolverError("full model: Newton's method failed recording the periodic orbit "
                              "(the state itself converged): use more time steps (grid)")

    def sweep(self, terminal):
        """``(lbar_0, H)`` from ``lbar_Nt = terminal`` (2, Ny)."""
        sd = self.sd
        lbar = np.array(terminal, dtype=float)
        H = np.zeros((2, 4, sd.dsc.shape[0], sd.Ny))
        status = adjoint_kernels.adjoint_period(
            lbar, self.R, self.Ys, sd.period, sd.omega, sd.dsc, sd.dss, sd.uc, sd.us, sd.lam,
            sd.hc, sd.dc, self.tableau, H)
        if status != kernels.OK:
            raise SolverError("full model: a Newton matrix of the recorded orbit is singular in "
                              "the adjoint sweep: use more time steps (grid)")
        return lbar, H


@interruptible
def adjoint_gradient(ctrl: Control, lam, eps, *, adjoint_tol=1e-9, max_adjoint_periods=100,
                     **options) -> Sensitivity:
    """The periodic state of :func:`periodic_state` (same options) and the gradients of its
    ``<V>`` and cost with respect to ``ctrl.coeffs``, by the discrete adjoint (module
    docstring).

    Parameters
    ----------
    adjoint_tol : float
        Stop when a sweep changes the adjoint's start value by at most this, relative to its
        largest entry (for each functional); the default 1e-9 is the periodic state's own
        relative tolerance (``tol``), and the gradient's error is of that order relative.
    max_adjoint_periods : int
        At most this many backward sweeps (PeriodicStateError beyond).
    **options
        Passed to :func:`periodic_state`.

    Raises
    ------
    SolverError
        Where the state needed substeps (the adjoint follows the fixed steps: use more steps).
    PeriodicStateError
        Where the adjoint does not become periodic.
    """
    adjoint_tol = positive_number("adjoint_tol", adjoint_tol)
    max_adjoint_periods = integer("max_adjoint_periods", max_adjoint_periods, 1)
    sol = periodic_state(ctrl, lam, eps, **options)
    return solution_gradient(sol, adjoint_tol=adjoint_tol,
                             max_adjoint_periods=max_adjoint_periods,
                             newton_tol=options.get("newton_tol", 1e-12),
                             newton_maxit=options.get("newton_maxit", NEWTON_MAXIT))


def solution_gradient(sol, *, adjoint_tol=1e-9, max_adjoint_periods=100, newton_tol=1e-12,
                      newton_maxit=NEWTON_MAXIT) -> Sensitivity:
    """:func:`adjoint_gradient` at a periodic state already computed (``sol`` from
    :func:`periodic_state` with these Newton options, so that the recorded period repeats its
    last one)."""
    require_fixed_steps(sol, "adjoint")
    ctrl = sol.control
    sd = SemiDiscretisation(ctrl, sol.lam, sol.eps, sol.cells)
    orbit = _Recorded(sd, sol.grid[0], sol.deviation, newton_tol, newton_maxit,
                      sol.tableau)
    x = np.zeros(2 * sd.Ny)
    X, Gs = [], []
    for sweeps in range(1, max_adjoint_periods + 1):
        lbar, H = orbit.sweep(x.reshape(2, sd.Ny))
        g = lbar.ravel()
        change = np.abs(lbar - x.reshape(2, sd.Ny)).max(axis=1)
        if np.all(change <= adjoint_tol * np.maximum(np.abs(lbar).max(axis=1), 1e-300)):
            grad_V, grad_cost = coefficient_gradient(ctrl, sd, H)
            return Sensitivity(sol, grad_V, grad_cost, sweeps)
        X, Gs = (X + [x])[-(ADJOINT_ANDERSON + 1):], (Gs + [g])[-(ADJOINT_ANDERSON + 1):]
        x = anderson_step(X, Gs, ADJOINT_ANDERSON)
    raise PeriodicStateError(f"full model: the adjoint did not become periodic in "
                             f"{max_adjoint_periods} sweeps (last change {change.max():.3g}) for "
                             f"lam = {sd.lam:g}; raise max_adjoint_periods")


@interruptible
def gradient(ctrl: Control, lam, eps, *, method="adjoint", **options) -> Sensitivity:
    """The periodic state of ``ctrl`` and the gradients of its ``<V>`` and full-model cost with
    respect to ``ctrl.coeffs`` at fixed eps.

    Parameters
    ----------
    method : {"adjoint", "tangent"}
        ``"adjoint"`` (default; :func:`adjoint_gradient`: a few periods' work for all
        coefficients at once) or ``"tangent"`` (:func:`~gaitsearch.full_model.sensitivity.
        tangent_gradient`: one tangent per coefficient, the slow reference).
    **options
        Passed to the method (and from it to :func:`periodic_state`).

    Examples
    --------
    >>> import gaitsearch as gs
    >>> from gaitsearch import full_model
    >>> ctrl = gs.optimize(gs.Basis(L=1), 100.0).control
    >>> S = full_model.gradient(ctrl, 100.0, 0.5, grid=(48, 64))
    >>> S.grad_V.shape == (ctrl.basis.size,)
    True
    """
    if method == "adjoint":
        return adjoint_gradient(ctrl, lam, eps, **options)
    if method == "tangent":
        return tangent_gradient(ctrl, lam, eps, **options)
    raise ValueError(f"method must be 'adjoint' or 'tangent', got {method!r}")
