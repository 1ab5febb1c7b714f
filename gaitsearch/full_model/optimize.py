"""The best gait of the full model: maximise its <V> at fixed full-model cost and amplitude.

Problem: over the coefficients c of a control basis, at fixed eps and lambda,

    maximise <V>(c)   subject to   C(c) / eps**2 = cost,   <f1**2 + u1**2>(c) <= amplitude,

where <V> and C (the cost of eq. (23) evaluated on the nonlinear solution, section IV eq.
(18)) are the full model's (:func:`gaitsearch.full_model.periodic_state`) and the
amplitude is the quadratic form of eq. (28) (:func:`gaitsearch.weak.forms.spectral_forms`).
As eps -> 0 this is the weak problem (P2 at C2 = cost, amplitude bound), whose certified optimum
(:func:`gaitsearch.optimize`) is the start.

Method: SLSQP (scipy) with the exact gradients of the discrete <V> and C (the discrete
adjoint through the periodic state, :mod:`gaitsearch.full_model.adjoint`: one solve, one
recorded period and two or three backward sweeps per gradient, whatever the number of
coefficients; ``method="tangent"`` for the tangent-linear reference) and of the amplitude
(``2 A c``).

Scaling.  SLSQP's quasi-Newton model of the Lagrangian's Hessian starts from the identity,
which for 64 coefficients is far from the curvature and costs tens of iterations to learn (the
constraints still 1.5% off after 30 iterations at eps = 1).  SLSQP therefore works in the
coordinates ``z = R (c - c0)``, ``R = M^{1/2}``, with M the absolute value of the weak problem's
Lagrangian Hessian at the start (:func:`weak_metric`; exact as eps -> 0, where the full problem
is the weak one), and on ``-<V> / eps**2``: its identity is then the weak curvature (Basis(L=8),
lambda = 1e2, eps = 1: 5 iterations to a KKT point, first-order residual 8e-7).

Steps.  The gradients differentiate a fixed-step scheme, so the grid is fixed for one SLSQP run:
by default the grid :func:`gaitsearch.full_model.periodic_state` chooses for the start at this
eps (its steps raised for the density's log range, :mod:`~gaitsearch.full_model.resolution`,
"Large amplitude"; multiplied further where the start needs substeps).  If the optimum's
density range asks for more steps than the run used (its steps fail the step-doubling check of
:func:`~gaitsearch.full_model.solver.resolve_steps`), SLSQP is run again from the optimum on
the steps that check accepts (at most :data:`MAX_ROUNDS` runs), so the result is resolved like
a periodic_state at its own amplitude.

Rejected steps.  SLSQP has no notion of a point where the model is undefined.  A trial point
where the density leaves its range (DensityCollapseError, DensityBlowUpError), the period map
does not converge (PeriodicStateError), Newton's method fails or substeps are needed (a
different discrete map than the fixed steps the gradients follow; SolverError) is rejected: the
objective and the cost constraint are given the value :data:`REJECTED_MERIT`, far worse than
at any admissible point, so SLSQP's line search (an L1 merit function, step factor at least
0.1 per retry) retries a shorter step.  Trial points are solved without substeps
(``max_halvings = 0``: a Newton failure rejects at once, as substeps would) and with at most
:data:`TRIAL_MAX_PERIODS` period maps (the admissible iterates need 2 to 10), so that a
rejection costs about what an accepted point does (Basis(L=1) at lambda = 1e6, eps = 2, 20 of
its trial points rejected: 1087 s before, 330 s after, the same result, load 11).
Rejections are counted (:attr:`FullModelGait.rejected`); gradients are taken only at accepted
points, and should SLSQP ever ask for one at a rejected point, or end on one, the run stops at
the last accepted iterate (success False, the reason in the message).  No NaN reaches the
result.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy.optimize import minimize

from gaitsearch.checks import integer, nonnegative_lam, positive_number
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.full_model.adjoint import solution_gradient
from gaitsearch.full_model.errors import FullModelError, SolverError
from gaitsearch.full_model.resolution import default_steps
from gaitsearch.full_model.semidiscrete import NEWTON_MAXIT, check_eps
from gaitsearch.full_model.sensitivity import tangent_gradient
from gaitsearch.full_model.solver import FullModelSolution, periodic_state, resolve_steps
from gaitsearch.optimization.certified import optimize as weak_optimize
from gaitsearch.weak.evaluation import evaluate
from gaitsearch.weak.forms import spectral_forms

REJECTED_MERIT = 1e3
MAX_ROUNDS = 3
TRIAL_MAX_PERIODS = 60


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
        SLSQP iterations, full-model solves, and trial points rejected (density, periodicity
        or solver failure), summed over the runs.
    rounds : int
        SLSQP runs (more than one where the optimum's density range asked for more steps).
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
    rounds: int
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


class _RejectedIterate(FullModelError):
    """SLSQP asked for a gradient at a rejected point."""


class _Problem:
    """Values and gradients at c, cached (SLSQP asks for the objective, the constraints and
    their gradients at the same points); the solve of a value call serves the gradient."""

    def __init__(self, basis, lam, eps, options, method="adjoint"):
        self.basis, self.lam, self.eps, self.options = basis, lam, eps, options
        # a trial that needs substeps is rejected anyway: no halvings; no long period maps
        self.trial = {"max_halvings": 0, **options,
                      "max_periods": min(options.get("max_periods", 200), TRIAL_MAX_PERIODS)}
        self.method = method
        self.A = np.asarray(spectral_forms(basis, lam).A)
        self.key, self.value, self.grad, self.sol = None, None, None, None
        self.evaluations = self.rejected = 0
        self.accepted = None                 # the last point with gradients (an iterate)

    def _at(self, c):
        """``(<V>, C)`` at c, or None where c is rejected (module docstring)."""
        key = c.tobytes()
        if key != self.key:
            self.key, self.grad = key, None
            try:
                sol = periodic_state(Control(self.basis, c.copy()), self.lam, self.eps,
                                     **self.trial)
                if sol.max_substeps > 1:
                    raise SolverError("substeps: not the fixed-step discrete map")
                self.sol, self.value = sol, (sol.mean_V, sol.cost)
                self.evaluations += 1
            except FullModelError as exc:
                self.rejected += 1
                self.sol, self.value, self.error = None, None, exc
        return self.value

    def _gradients(self, c):
        if self._at(c) is None:
            raise _RejectedIterate(f"SLSQP asked for a gradient at a rejected point "
                                   f"({self.error})")
        if self.grad is None:
            if self.method == "adjoint":
                o = self.options
                s = solution_gradient(self.sol, newton_tol=o.get("newton_tol", 1e-12),
                                      newton_maxit=o.get("newton_maxit", NEWTON_MAXIT))
            else:
                s = tangent_gradient(self.sol.control, self.lam, self.eps, **self.options)
            self.grad = (s.grad_V, s.grad_cost)
            self.accepted = c.copy()
        return self.grad

    def objective(self, c):
        v = self._at(c)
        return REJECTED_MERIT if v is None else -v[0]

    def objective_grad(self, c):
        return -self._gradients(c)[0]

    def cost_constraint(self, c, target):
        v = self._at(c)
        return REJECTED_MERIT if v is None else v[1] / self.eps**2 - target

    def cost_constraint_grad(self, c, target=None):
        return self._gradients(c)[1] / self.eps**2

    def amplitude(self, c):
        return float(c @ self.A @ c)


def weak_metric(forms, c0, cost):
    """``R = M^{1/2}`` with M the absolute value of the weak problem's Lagrangian Hessian at c0
    (module docstring, "Scaling"): ``2 (mu C + nu A - P)`` with the multipliers of
    ``P c0 = mu C c0 + nu A c0`` (least squares, nu >= 0), eigenvalues floored at 1e-3 of the
    largest; returns ``(R, R^{-1})``."""
    P, C, A = forms.P, forms.C_mech + forms.C_chem, forms.A
    B = np.stack([C @ c0, A @ c0], axis=1)
    mu, nu = np.linalg.lstsq(B, P @ c0, rcond=None)[0]
    if nu < 0:
        mu, nu = float((C @ c0) @ (P @ c0) / max((C @ c0) @ (C @ c0), 1e-300)), 0.0
    w, Q = np.linalg.eigh(2.0 * (mu * C + nu * A - P))
    w = np.maximum(np.abs(w), 1e-3 * np.abs(w).max())
    return (Q * np.sqrt(w)) @ Q.T, (Q / np.sqrt(w)) @ Q.T


def _slsqp(prob, c0, cost, amplitude, max_iter, ftol):
    """One SLSQP run from c0 in the coordinates ``z = R (c - c0)`` of :func:`weak_metric`:
    ``(c, iterations, success, message)``, c accepted (module docstring)."""
    R, Ri = weak_metric(spectral_forms(prob.basis, prob.lam), c0, cost)
    c_of = lambda z: c0 + Ri @ z  # noqa: E731
    e2 = prob.eps**2
    constraints = [
        dict(type="eq", fun=lambda z: prob.cost_constraint(c_of(z), cost),
             jac=lambda z: Ri @ prob.cost_constraint_grad(c_of(z))),
        dict(type="ineq", fun=lambda z: amplitude - prob.amplitude(c_of(z)),
             jac=lambda z: -2.0 * Ri @ (prob.A @ c_of(z)))]
    try:
        res = minimize(lambda z: prob.objective(c_of(z)) / e2, np.zeros(c0.size),
                       jac=lambda z: Ri @ prob.objective_grad(c_of(z)) / e2, method="SLSQP",
                       constraints=constraints, options=dict(maxiter=max_iter, ftol=ftol))
    except _RejectedIterate as exc:
        return prob.accepted, 0, False, f"stopped at the last accepted iterate: {exc}"
    c = c_of(np.asarray(res.x, dtype=float))
    if prob._at(c) is None:
        return prob.accepted, int(res.nit), False, (
            f"SLSQP ended on a rejected point ({res.message}); returned the last accepted "
            "iterate")
    return c, int(res.nit), bool(res.success), str(res.message)


def optimize(basis: Basis, lam, eps, cost=0.5, amplitude=1.0, *, start=None, max_iter=30,
             ftol=1e-9, method="adjoint", cells=None, **options) -> FullModelGait:
    """Maximise the full model's <V> over ``basis`` at fixed full-model cost and amplitude
    (module docstring), from the weak optimum.

    Parameters
    ----------
    basis : Basis
        Up to 64 coefficients.
    lam : float >= 0
    eps : float > 0
    cost : float > 0
        Full-model ``C / eps**2`` to hold (C2 = cost in the weak limit).
    amplitude : float > 0
        Bound on ``<f1**2 + u1**2>`` (eq. (28)).
    start : Control, optional
        Start (default: the certified weak optimum ``gaitsearch.optimize(basis, lam)``).
    max_iter : int
        SLSQP iterations per run.
    ftol : float
        SLSQP's tolerance on the objective.
    method : {"adjoint", "tangent"}
        The gradient route (:func:`gaitsearch.full_model.gradient`).
    cells : int or CellGrid, optional
        The cells in y (default: :func:`gaitsearch.full_model.default_grid`'s); the steps
        follow the resolution rule at the density's log range (module docstring, "Steps").
    **options
        Passed to :func:`gaitsearch.full_model.periodic_state` (grid, tol, rho_floor, ...);
        a given ``grid = (Nt, cells)`` is used as it is (no further steps for the density
        range).

    Returns
    -------
    FullModelGait
    """
    if not isinstance(basis, Basis):
        raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    if basis.size > 64:
        raise ValueError(f"basis has {basis.size} coefficients; the full-model optimiser takes "
                         "at most 64")
    if method not in ("adjoint", "tangent"):
        raise ValueError(f"method must be 'adjoint' or 'tangent', got {method!r}")
    lam, eps = nonnegative_lam(lam), check_eps(eps)
    cost, amplitude = positive_number("cost", cost), positive_number("amplitude", amplitude)
    max_iter = integer("max_iter", max_iter, 1)
    weak = weak_optimize(basis, lam).control
    c = np.array((start if start is not None else weak).coeffs, dtype=float)
    fixed_grid = options.get("grid") is not None
    if fixed_grid and cells is not None:
        raise ValueError("give grid or cells, not both")
    options = _fixed_steps(Control(basis, c), lam, eps, options, cells)
    nit, evaluations, rejected = 0, 0, 0
    for rounds in range(1, MAX_ROUNDS + 1):
        prob = _Problem(basis, lam, eps, options, method)
        c, n, success, message = _slsqp(prob, c, cost, amplitude, max_iter, ftol)
        nit, evaluations, rejected = nit + n, evaluations + prob.evaluations, (
            rejected + prob.rejected)
        sol = periodic_state(Control(basis, c), lam, eps, **options)
        if fixed_grid:
            break
        # resolve_steps returns the finer of its last two step counts: the steps in use pass
        # its doubling check when that is at most twice them
        Nt = resolve_steps(sol, **_solver_options(options)).grid[0]
        if Nt <= 2 * options["grid"][0]:
            break
        options = {**options, "grid": (Nt, options["grid"][1])}
    weak_sol = periodic_state(weak, lam, eps, **options)
    try:
        scale, scaled = _at_cost(weak, lam, eps, cost, weak_sol, options)
        V_at_cost, A_at_cost = scaled.mean_V, prob.amplitude(scale * weak.coeffs)
    except FullModelError:
        V_at_cost = A_at_cost = None
    return FullModelGait(
        control=sol.control, mean_V=sol.mean_V, weak_mean_V=weak_sol.mean_V,
        cost=sol.cost / eps**2, amplitude=prob.amplitude(c), weak_cost=weak_sol.cost / eps**2,
        weak_mean_V_at_cost=V_at_cost, weak_amplitude_at_cost=A_at_cost,
        P2=evaluate(sol.control, lam).P2, lam=lam, eps=eps, iterations=nit,
        evaluations=evaluations, rejected=rejected, rounds=rounds, success=success,
        message=message, solution=sol)


def _at_cost(ctrl, lam, eps, cost, sol, options):
    """``(sigma, state)`` with the full-model cost of ``sigma * ctrl`` equal to ``cost eps^2``
    to 1e-8 relative (the periodic state holds to tol = 1e-9 eps^2).

    The cost is smooth and increasing in sigma but far from ``sigma^2`` beyond the breakdown
    amplitude (Basis(L=8) optimum at lambda = 1e6, eps = 2: C/eps^2 = 130 at sigma = 1, 0.32 at
    0.5), where a secant on the cost itself jumps out of the density range (from sigma = 0.06
    to 7.4).  So: a secant on ``log C`` against ``log sigma`` through the last two points
    (exact for a power law), kept inside the bracket of the sigmas seen on either side (the
    geometric mean where it would leave it); SolverError if 40 solves do not reach the
    cost."""
    target = cost * eps**2
    lo = hi = prev = None                 # (log sigma, log ratio): below, above, last
    x = 0.0
    for _ in range(40):
        r = float(np.log(sol.cost / target))
        if abs(r) <= 1e-8:
            return float(np.exp(x)), sol
        if r < 0:
            lo = (x, r)
        else:
            hi = (x, r)
        if prev is None:
            new = x - r / 2                # C ~ sigma^2
        else:
            new = x - r * (x - prev[0]) / (r - prev[1])
        if lo is not None and hi is not None and not lo[0] < new < hi[0]:
            new = 0.5 * (lo[0] + hi[0])
        prev, x = (x, r), float(new)
        sol = periodic_state(ctrl.scaled(float(np.exp(x))), lam, eps, **options)
    raise SolverError(f"the rescaled weak optimum did not reach the cost {cost:g} eps^2 in 40 "
                      f"solves (sigma = {np.exp(x):.6g}, C/eps^2 = {sol.cost / eps**2:.6g})")


def _solver_options(options):
    """The periodic_state options other than the grid and the start (for resolve_steps)."""
    return {k: v for k, v in options.items() if k not in ("grid", "rho0")}


def _fixed_steps(ctrl, lam, eps, options, cells):
    """The options with a grid on which the start needs no substeps, fixed for one SLSQP run:
    the given grid, or the one :func:`periodic_state` chooses for the start at this eps (steps
    for its density's log range; on the given cells), its steps multiplied by the substeps the
    start needed."""
    options = dict(options)
    if options.get("grid") is None and cells is None:
        sol = periodic_state(ctrl, lam, eps, **options)
        options["grid"] = (sol.grid[0], sol.cells)
    elif options.get("grid") is None:
        sol = periodic_state(ctrl, lam, eps, **{**options, "grid": (default_steps(ctrl, lam),
                                                                    cells)})
        options["grid"] = (resolve_steps(sol, **_solver_options(options)).grid[0], cells)
    Nt, cells = options["grid"]
    for _ in range(4):
        sol = periodic_state(ctrl, lam, eps, **{**options, "grid": (Nt, cells)})
        if sol.max_substeps == 1:
            break
        Nt *= sol.max_substeps
    options["grid"] = (Nt, cells)
    return options
