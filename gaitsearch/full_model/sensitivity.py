"""Derivatives of the full model's <V> and cost with respect to the control's coefficients:
the result type (:class:`Sensitivity`) and the tangent-linear route, the slow reference of the
adjoint (:mod:`gaitsearch.full_model.adjoint`, what :func:`gaitsearch.full_model.gradient` uses
by default).

The periodic state ``v* = Phi(v*; c)`` and ``<V>(c) = mean_n V(v_n, c)`` are differentiated
through the discrete scheme itself (discrete tangent-linear model,
:func:`gaitsearch.full_model.kernels.tangent_period`): all P coefficient directions are carried
at once along the periodic orbit, each stage's tangent solved with the stage's Newton matrix,
and the periodicity of the tangents, ``X = Phi_v X + Phi_c``, reached by iterating periods (it
contracts like the period map itself: two periods at lambda >= 1e4, ~20 at lambda = 10; at
lambda = 0 the uniform mode is neutral but is not excited, since every control conserves the
mass).  The result is the exact gradient of the discrete <V> and cost up to the periodicity and
Newton tolerances (checked against finite differences in ``tests/test_full_model.py``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitsearch.controls.control import Control
from gaitsearch.full_model import kernels
from gaitsearch.full_model.errors import PeriodicStateError, SolverError
from gaitsearch.full_model.semidiscrete import NEWTON_MAXIT, SemiDiscretisation
from gaitsearch.full_model.solver import FullModelSolution, periodic_state
from gaitsearch.interrupts import interruptible


@dataclass(frozen=True)
class Sensitivity:
    """``<V>`` and the full-model cost of a periodic state with their coefficient gradients.

    Attributes
    ----------
    solution : FullModelSolution
    grad_V, grad_cost : ndarray (P,)
        ``d<V>/dc`` and ``dC/dc`` (C = C_mech + C_chem, section IV, eq. (18)) with
        respect to ``ctrl.coeffs`` at fixed eps.
    periods : int
        Tangent periods iterated (tangent route) or backward sweeps (adjoint route).
    """

    solution: FullModelSolution
    grad_V: np.ndarray
    grad_cost: np.ndarray
    periods: int


def _direction_data(ctrl, lam, eps, cells):
    """The control data of each unit coefficient vector (the tangent directions)."""
    P = ctrl.basis.size
    data = [SemiDiscretisation(Control(ctrl.basis, np.eye(P)[p]), lam, eps, cells)
            for p in range(P)]
    return tuple(np.ascontiguousarray(np.stack([getattr(d, f) for d in data]))
                 for f in ("dsc", "dss", "uc", "us"))


def require_fixed_steps(sol, route):
    """SolverError where the periodic state needed substeps: the derivatives follow the
    fixed steps of the grid."""
    if sol.max_substeps > 1:
        raise SolverError(f"full model: the periodic state needed {sol.max_substeps} substeps "
                          f"per step; the {route} model follows fixed steps: use more time "
                          "steps (grid)")


@interruptible
def tangent_gradient(ctrl: Control, lam, eps, *, tangent_tol=1e-10, max_tangent_periods=400,
                     **options) -> Sensitivity:
    """The periodic state of :func:`periodic_state` (same options) and the gradients of its
    ``<V>`` and cost with respect to ``ctrl.coeffs`` by the tangent-linear model (module
    docstring): P tangents through every period, the slow reference of the adjoint.

    Raises SolverError where the state needed substeps (the tangent follows the fixed steps:
    use more steps), PeriodicStateError where the tangents do not become periodic.
    """
    sol = periodic_state(ctrl, lam, eps, **options)
    require_fixed_steps(sol, "tangent-linear")
    Nt = sol.grid[0]
    sd = SemiDiscretisation(ctrl, lam, eps, sol.cells)
    Tdata = _direction_data(ctrl, lam, eps, sol.cells)
    P = ctrl.basis.size
    X = np.zeros((P, sd.Ny))
    newton_tol = options.get("newton_tol", 1e-12)
    newton_maxit = options.get("newton_maxit", NEWTON_MAXIT)
    for periods in range(1, max_tangent_periods + 1):
        r = sol.deviation.copy()
        X_old = X.copy()
        dV = np.empty((Nt, P))
        dmech, dchem = np.zeros(P), np.zeros(P)
        status = kernels.tangent_period(
            r, X, Nt, sd.period, sd.omega, sd.dsc, sd.dss, sd.uc, sd.us, *Tdata, sd.lam, sd.hc,
            sd.dc, sol.tableau, newton_tol, newton_maxit, dV, dmech, dchem)
        if status != kernels.OK:
            raise SolverError("full model: Newton's method failed in the tangent-linear period "
                              "(the state itself converged): use more time steps (grid)")
        change = np.abs(X - X_old).max()
        if change <= tangent_tol * max(np.abs(X).max(), 1e-300):
            return Sensitivity(sol, dV.mean(axis=0), (dmech + dchem) / Nt, periods)
    raise PeriodicStateError(f"full model: the tangents did not become periodic in "
                             f"{max_tangent_periods} periods (last change {change:.3g}) for "
                             f"lam = {lam:g}; raise max_tangent_periods")
