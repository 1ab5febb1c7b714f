"""The best gait of the full model: maximise its <V> at fixed full-model cost and amplitude.

Problem (issue 12 item 3): over the coefficients c of a control basis, at fixed eps and lambda,

    maximise <V>(c)   subject to   C(c) / eps**2 = cost,   <f1**2 + u1**2>(c) <= amplitude,

where <V> and C (the cost of eq. (23) evaluated on the nonlinear solution, section IV eq.
(18)) are the full model's (:func:`gaitsearch.full_model.periodic_state`) and the
amplitude is the quadratic form of eq. (28) (:func:`gaitsearch.weak.forms.spectral_forms`).
As eps -> 0 this is the weak problem (P2 at C2 = cost, amplitude bound), whose certified optimum
(:func:`gaitsearch.optimize`) is the start.

Method: SLSQP (scipy) with the exact gradients of the discrete <V> and C
(:mod:`gaitsearch.full_model.sensitivity`, tangent-linear through the periodic state) and of
the amplitude (``2 A c``).  A trial point where the density leaves its range or the solver
fails (:class:`gaitsearch.full_model.FullModelError`), or needs substeps (a different discrete
map than the fixed steps the gradients follow), is rejected: it is given a merit far worse
than any admissible point, so SLSQP's line search retries a shorter step; such trials are
counted, never returned, and no NaN reaches the result.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy.optimize import minimize

from gaitsearch.checks import integer, nonnegative_lam, positive_number
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.full_model.errors import FullModelError, SolverError
from gaitsearch.full_model.resolution import default_grid
from gaitsearch.full_model.semidiscrete import check_eps
from gaitsearch.full_model.adjoint import gradient
from gaitsearch.full_model.solver import FullModelSolution, periodic_state
from gaitsearch.optimization.certified import optimize as weak_optimize
from gaitsearch.weak.evaluation import evaluate
from gaitsearch.weak.forms import spectral_forms

REJECTED_MERIT = 1e3


@dataclass(frozen=True)
class FullModelGait:
    """The result of :func:`optimize`.

    Attributes
    ----------
    control : Control
        The optimised first-order control (the model is driven by ``eps`` times it).
    mean_V : float
        Its full-model ``<V>``.
    weak_mean_V : float
        The full model's ``<V>`` of the weak optimum (the start) at the same eps.
    cost, amplitude : float
        The constraint values reached: ``C / eps**2`` (full model) and ``<f1**2 + u1**2>``.
    weak_cost : float
        ``C / eps**2`` of the weak optimum at this eps.
    weak_mean_V_at_cost, weak_amplitude_at_cost : float or None
        The full model's ``<V>`` and the amplitude of the weak optimum rescaled (by one factor)
        to the same full-model cost: the comparison at equal cost (its amplitude may exceed
        the bound where the full model's cost is below the weak one); None where that rescaled
        gait leaves the density range.
    P2 : float
        The weak-theory P2 (eq. (27)) of the optimised control.
    lam, eps : float
    iterations, evaluations, rejected : int
        SLSQP iterations, full-model solves, and trial points rejected (density or solver
        failure).
    success : bool
    message : str
    solution : FullModelSolution
    """

    control: Control
    mean_V: float
    weak_mean_V: float
    cost: float
    amplitude: float
    weak_cost: float
    weak_mean_V_at_cost: Optional[float]
    weak_amplitude_at_cost: Optional[float]
    P2: float
    lam: float
    eps: float
    iterations: int
    evaluations: int
    rejected: int
    success: bool
    message: str
    solution: Optional[FullModelSolution] = field(default=None, repr=False, compare=False)

    @property
    def gain(self) -> Optional[float]:
        """``mean_V / weak_mean_V_at_cost``: the gain over the weak optimum at equal cost
        (None where the rescaled weak optimum leaves the density range)."""
        if self.weak_mean_V_at_cost is None:
            return None
        return self.mean_V / self.weak_mean_V_at_cost


class _Problem:
    """Values and gradients at c, cached (SLSQP asks for the objective, the constraints and
    their gradients at the same points)."""

    def __init__(self, basis, lam, eps, options):
        self.basis, self.lam, self.eps, self.options = basis, lam, eps, options
        self.A = np.asarray(spectral_forms(basis, lam).A)
        self.key, self.value, self.grad = None, None, None
        self.evaluations = self.rejected = 0

    def _at(self, c, need_grad):
        key = c.tobytes()
        if key != self.key or (need_grad and self.grad is None):
            self.key, self.grad = key, None
            ctrl = Control(self.basis, c.copy())
            try:
                if need_grad:
                    s = gradient(ctrl, self.lam, self.eps, **self.options)
                    sol, self.grad = s.solution, (s.grad_V, s.grad_cost)
                else:
                    sol = periodic_state(ctrl, self.lam, self.eps, **self.options)
                    if sol.max_substeps > 1:
                        raise SolverError("substeps: not the fixed-step discrete map")
                self.value = (sol.mean_V, sol.cost)
                self.evaluations += 1
            except FullModelError:
                self.rejected += 1
                self.value = None
                if need_grad:                # SLSQP asks gradients only at accepted points
                    raise
        return self.value

    def objective(self, c):
        v = self._at(c, False)
        return REJECTED_MERIT if v is None else -v[0]

    def objective_grad(self, c):
        self._at(c, True)
        return -self.grad[0]

    def cost_constraint(self, c, target):
        v = self._at(c, False)
        return REJECTED_MERIT if v is None else v[1] / self.eps**2 - target

    def cost_constraint_grad(self, c, target=None):
        self._at(c, True)
        return self.grad[1] / self.eps**2

    def amplitude(self, c):
        return float(c @ self.A @ c)


def optimize(basis: Basis, lam, eps, cost=0.5, amplitude=1.0, *, start=None, max_iter=30,
             ftol=1e-9, **options) -> FullModelGait:
    """Maximise the full model's <V> over ``basis`` at fixed full-model cost and amplitude
    (module docstring), from the weak optimum.

    Parameters
    ----------
    basis : Basis
        Up to 64 coefficients (each gradient carries one tangent per coefficient).
    lam : float >= 0
    eps : float > 0
    cost : float > 0
        Full-model ``C / eps**2`` to hold (C2 = cost in the weak limit).
    amplitude : float > 0
        Bound on ``<f1**2 + u1**2>`` (eq. (28)).
    start : Control, optional
        Start (default: the certified weak optimum ``gaitsearch.optimize(basis, lam)``).
    max_iter : int
        SLSQP iterations.
    ftol : float
        SLSQP's tolerance on the objective.
    **options
        Passed to :func:`gaitsearch.full_model.periodic_state` (grid, tol, rho_floor, ...).

    Returns
    -------
    FullModelGait
    """
    if not isinstance(basis, Basis):
        raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    if basis.size > 64:
        raise ValueError(f"basis has {basis.size} coefficients; the full-model optimiser takes "
                         "at most 64")
    lam, eps = nonnegative_lam(lam), check_eps(eps)
    cost, amplitude = positive_number("cost", cost), positive_number("amplitude", amplitude)
    max_iter = integer("max_iter", max_iter, 1)
    weak = weak_optimize(basis, lam).control
    c0w = np.asarray(weak.coeffs, dtype=float)
    c0 = np.array((start if start is not None else weak).coeffs, dtype=float)
    options = _fixed_steps(Control(basis, c0), lam, eps, options)
    prob = _Problem(basis, lam, eps, options)
    weak_sol = periodic_state(weak, lam, eps, **options)
    constraints = [
        dict(type="eq", fun=prob.cost_constraint, jac=prob.cost_constraint_grad,
             args=(cost,)),
        dict(type="ineq", fun=lambda c: amplitude - prob.amplitude(c),
             jac=lambda c: -2.0 * prob.A @ c)]
    res = minimize(prob.objective, c0, jac=prob.objective_grad, method="SLSQP",
                   constraints=constraints, options=dict(maxiter=max_iter, ftol=ftol))
    c = np.asarray(res.x, dtype=float)
    ctrl = Control(basis, c)
    sol = periodic_state(ctrl, lam, eps, **options)    # SLSQP's iterates are admissible
    try:
        scale, scaled = _at_cost(weak, lam, eps, cost, weak_sol, options)
        V_at_cost, A_at_cost = scaled.mean_V, prob.amplitude(scale * c0w)
    except FullModelError:
        V_at_cost = A_at_cost = None
    return FullModelGait(
        control=ctrl, mean_V=sol.mean_V, weak_mean_V=weak_sol.mean_V,
        cost=sol.cost / eps**2, amplitude=prob.amplitude(c), weak_cost=weak_sol.cost / eps**2,
        weak_mean_V_at_cost=V_at_cost, weak_amplitude_at_cost=A_at_cost,
        P2=evaluate(ctrl, lam).P2, lam=lam, eps=eps, iterations=int(res.nit),
        evaluations=prob.evaluations, rejected=prob.rejected, success=bool(res.success),
        message=str(res.message), solution=sol)


def _at_cost(ctrl, lam, eps, cost, sol, options):
    """``(sigma, state)`` with the full-model cost of ``sigma * ctrl`` equal to ``cost eps^2``
    (secant iteration on sigma from ``C ~ sigma^2``; the cost is smooth and increasing)."""
    sigma, prev = 1.0, None
    for _ in range(20):
        ratio = sol.cost / (cost * eps**2)
        if abs(ratio - 1) <= 1e-10:
            break
        new = sigma / np.sqrt(ratio) if prev is None else sigma - (ratio - 1) * (
            sigma - prev[0]) / (ratio - prev[1])
        prev = (sigma, ratio)
        sigma = float(new)
        sol = periodic_state(ctrl.scaled(sigma), lam, eps, **options)
    return sigma, sol


def _fixed_steps(ctrl, lam, eps, options):
    """The options with a grid on which the start needs no substeps (the default grid, its
    steps multiplied by the substeps the start needed), fixed for the whole optimisation."""
    options = dict(options)
    Nt, cells = options.get("grid") or default_grid(ctrl, lam)
    for _ in range(4):
        sol = periodic_state(ctrl, lam, eps, **{**options, "grid": (Nt, cells)})
        if sol.max_substeps == 1:
            break
        Nt *= sol.max_substeps
    options["grid"] = (Nt, cells)
    return options
