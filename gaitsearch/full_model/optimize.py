"""The best gait of the full model: maximise its <V> at fixed full-model cost and amplitude.

Problem.  Over the coordinates x of a control space, at fixed eps and lambda,

    maximise <V>(x)   subject to   C(x) / eps**2 = cost,   <f1**2 + u1**2>(x) <= amplitude,

where <V> and C (the cost of section IV, eq. (18), on the nonlinear solution) are the full
model's spectral-element periodic state (:func:`gaitsearch.full_model.periodic.periodic_state`:
exponentially convergent in the degree and the time points) and the amplitude is the quadratic
form of eq. (28).  As eps -> 0 this is the weak problem (P2 at C2 = cost, amplitude bound; eqs.
(23), (27), (28)).

Spaces (:class:`ControlSpace`).  A :class:`~gaitsearch.SegmentBasis` (the graded edge-resolving
space: hundreds of coordinates, whitened so that the amplitude is ``|x|^2``) or a Fourier
:class:`~gaitsearch.Basis` (its coefficients).  Either gives the control of x, the weak forms
``P, C, A`` in x, and the linear map from the full model's gradient (with respect to the
control's own coefficients, :func:`gaitsearch.full_model.periodic_adjoint.solution_gradient`)
to x.

Start.  By default the weak optimum of the space's continuum: for a SegmentBasis the
continuum optimum at this lambda (:func:`gaitsearch.continuum_optimum`, projected on the space:
exact where the space contains it, e.g. the basis of :func:`continuum_basis`), for a Basis its
certified optimum (:func:`gaitsearch.optimize`).  It is rescaled by one factor to the
full-model cost (:func:`_at_cost`): that gait, ``weak_mean_V_at_cost``, is the comparison, and
where its amplitude is within the bound it is feasible, so the result is never worse (should the
iteration end below it, the rescaled gait itself is returned, with ``success`` False).

Method: trust-region SQP (scipy's ``trust-constr``, Byrd-Omojokun steps with projected CG) on
``-<V>/eps**2``, with the exact gradients of the discrete <V> and C (the discrete adjoint) and,
as the model of the Lagrangian's Hessian, the weak problem's: ``-2 P`` for the objective,
``2 C`` and ``2 A`` for the constraints (exact as eps -> 0, where the full problem is the weak
one).  Where that fixed model reaches no KKT point (at large eps the full problem's curvature
departs from the weak one's), the run goes on from where it stopped with SR1 quasi-Newton
models started from the same weak Hessians, and the better of the two points (the smaller KKT
residual) is kept: the fixed model first needs fewer iterations than SR1 from the start and
converges where SR1 alone wanders off.  The amplitude bound is handled by an active set: first
as an equality (the weak optima have it active), and if its multiplier at the end has the wrong
sign, again with the cost alone, from there.  Convergence is certified by
the KKT conditions at the returned point: the multipliers by least squares from the gradients,
the residual ``|grad(-V) + mu grad C + nu grad A|_inf / |grad V|_inf`` (``kkt_residual``),
``nu >= 0``, and the constraints' violations (``cost_error``, ``amplitude`` against the
bound).

Cost per iteration: one full-model solve at the trial point (Newton from the last accepted
state) and, where it is accepted, one adjoint gradient (two transposed GMRES solves, less than a
solve's work whatever the number of coordinates n; its contraction with the control's synthesis
is O(n N) for N element points), plus the SQP step's projected CG: O(n^2) per CG
iteration with the dense weak Hessian, at most a few tens of iterations.  At n = 300-600 the
linear algebra is milliseconds against tens to hundreds of milliseconds of a solve
(``benchmarks/bench_full_model_optimum.py`` measures both).

Grid.  The gradients are those of the discrete equations on one grid ``(Nt, p)``, so the grid
is fixed for one run: by default the level :func:`gaitsearch.full_model.periodic.
periodic_state` reaches for the start at this eps and its ``tol``.  If the optimum needs a
finer level for that ``tol`` (a tol-driven solve there, started from the optimum, ends on more
time points or a higher degree), the run is repeated from the optimum on that level (at most
:data:`MAX_ROUNDS` runs).

Rejected points.  A trial point where the density leaves its range or Newton's method fails
(within :data:`TRIAL_MAX_ITERATIONS` iterations from the last accepted state) is rejected: the
objective and the constraints are given :data:`REJECTED_MERIT`, far worse than at any
admissible point, so the trust region shrinks.  Gradients are taken only at accepted points;
should one be asked for at a rejected point, the run stops at the last accepted iterate (success False).  No NaN reaches the result.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy.optimize import SR1, LinearConstraint, NonlinearConstraint, minimize

from gaitsearch.checks import actuation_amplitude, integer, nonnegative_lam, positive_number
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.controls.symmetry import time_pairs
from gaitsearch.full_model.errors import FullModelError, SolverError
from gaitsearch.full_model.newton import MAX_ITERATIONS
from gaitsearch.full_model.periodic import (DEFAULT_TOL, FullModelSolution, check_options,
                                            periodic_state)
from gaitsearch.full_model.periodic_adjoint import solution_gradient
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.interrupts import interruptible
from gaitsearch.optimization.certified import optimize as weak_optimize
from gaitsearch.optimization.continuum import continuum_optimum
from gaitsearch.weak.forms import spectral_forms
from gaitsearch.weak.segment.basis import SegmentBasis, _assembled
from gaitsearch.weak.segment.forms import segment_spaces

REJECTED_MERIT = 1e3
MAX_ROUNDS = 3
TRIAL_MAX_ITERATIONS = 30


@dataclass(frozen=True)
class FullModelGait:
    """The result of :func:`optimize`.

    Attributes
    ----------
    control : Control or SegmentControl
        The optimised first-order control (the model is driven by ``eps`` times it).
    x : ndarray
        Its coordinates in the space (:class:`ControlSpace`).
    mean_V : float
        Its full-model ``<V>``.
    weak_mean_V : float
        The full model's ``<V>`` of the weak optimum (the start, unscaled) at the same eps.
    cost, amplitude : float
        The constraint values reached: ``C / eps**2`` (full model) and ``<f1**2 + u1**2>``.
    cost_error : float
        ``|C / eps**2 - cost|``, the cost constraint's violation.
    weak_cost : float
        ``C / eps**2`` of the weak optimum at this eps.
    weak_mean_V_at_cost, weak_amplitude_at_cost : float or None
        The full model's ``<V>`` and the amplitude of the weak optimum rescaled (by one factor)
        to the same full-model cost: the comparison at equal cost (its amplitude may exceed
        the bound where the full model's cost is below the weak one); None where that rescaled
        gait leaves the density range.
    weak_control : Control or SegmentControl
        The weak optimum (the start, unscaled).
    weak_P2 : float
        P2 (eq. (27)) of the weak optimum: P2*(lambda) for a SegmentBasis start.
    P2 : float
        The weak-theory P2 (eq. (27)) of the optimised control.
    kkt_residual : float
        ``|grad(-<V>) + mu grad C + nu grad A|_inf / |grad <V>|_inf`` at the result (module
        docstring), the multipliers ``mu`` (cost) and ``nu`` (amplitude, >= 0 where active)
        by least squares; ``amplitude_active`` says whether the bound is.
    lam, eps : float
    dimension : int
        Coordinates of the space.
    iterations, evaluations, rejected : int
        SQP iterations, full-model solves, and trial points rejected (density, periodicity or
        solver failure), summed over the runs.
    rounds : int
        Runs (more than one where the optimum's density range asked for more steps, or the
        amplitude bound was released).
    seconds : float
        CPU seconds of the call.
    success : bool
    message : str
    solution : FullModelSolution
    """

    control: object
    x: np.ndarray
    mean_V: float
    weak_mean_V: float
    cost: float
    amplitude: float
    cost_error: float
    weak_cost: float
    weak_mean_V_at_cost: Optional[float]
    weak_amplitude_at_cost: Optional[float]
    weak_control: object
    weak_P2: float
    P2: float
    kkt_residual: float
    mu: float
    nu: float
    amplitude_active: bool
    lam: float
    eps: float
    dimension: int
    iterations: int
    evaluations: int
    rejected: int
    rounds: int
    seconds: float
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


class ControlSpace:
    """A control space in the coordinates the optimiser works in (module docstring, Spaces).

    Attributes
    ----------
    basis : Basis or SegmentBasis
    lam : float
    P, C, A : ndarray (n, n)
        The weak forms of P2, C2 and the amplitude in the coordinates (``x @ P @ x`` is P2).
    """

    def __init__(self, basis, lam):
        self.basis, self.lam = basis, lam
        if isinstance(basis, SegmentBasis):
            F, Qs, self._disc = _assembled(basis, lam)
            # [Re c; Im c] of harmonic k = [[Re Q, -Im Q], [Im Q, Re Q]] [x_re; x_im]
            blocks, self._Qs = [], Qs
            n_coef = self._disc.n
            K, n = len(Qs), F.size
            T = np.zeros((2 * K * n_coef, n))
            start = 0
            for k, Q in enumerate(Qs):
                r = Q.shape[1]
                re, im = slice(k * n_coef, (k + 1) * n_coef), slice((K + k) * n_coef,
                                                                    (K + k + 1) * n_coef)
                T[re, start:start + r], T[re, start + r:start + 2 * r] = Q.real, -Q.imag
                T[im, start:start + r], T[im, start + r:start + 2 * r] = Q.imag, Q.real
                start += 2 * r
            self.T = T
        elif isinstance(basis, Basis):
            F = spectral_forms(basis, lam)
            self.T = None
        else:
            raise TypeError(f"basis must be a gaitsearch.Basis or SegmentBasis, got "
                            f"{type(basis).__name__}")
        self.P, self.A = np.asarray(F.P), np.asarray(F.A)
        self.C = np.asarray(F.C_mech) + np.asarray(F.C_chem)
        self.n = self.P.shape[0]

    @property
    def segment(self) -> bool:
        return self.T is not None

    def control(self, x):
        x = np.asarray(x, dtype=float)
        if self.segment:
            return self.basis.control(self.lam, x)
        return Control(self.basis, x.copy())

    def pullback(self, g):
        """A gradient with respect to the control's own coefficients, in the coordinates."""
        return g if self.T is None else self.T.T @ g

    def coordinates(self, ctrl):
        """The coordinates of a control (a SegmentControl is projected on the space in the
        amplitude inner product: exact for a control of the space); ``(x, residual)``, the
        residual the amplitude of what the projection leaves out."""
        if not self.segment:
            return np.array(ctrl.coeffs, dtype=float), 0.0
        spaces = segment_spaces(self._disc, self.lam, self.basis.omega, self.basis.K)
        parts = []
        for k, h in enumerate(spaces):
            side, d, _ = h.rule
            y = h.coordinates(ctrl.complex_fields(None, 1, side, d)[0][k],
                              ctrl.complex_fields(None, 0, side, d)[1][k])
            parts.append(np.r_[y.real, y.imag])
        x = np.concatenate(parts)
        total = ctrl.values()["amplitude"] if hasattr(ctrl, "values") else float(x @ x)
        return x, max(total - float(x @ self.A @ x), 0.0)

    def amplitude(self, x):
        return float(x @ self.A @ x)

    def phase_generator(self, x):
        """``d/dtau`` of the coordinates of the control shifted in time by tau, per unit of
        ``omega tau``: harmonic k's phasor turns at rate k (orthogonal to x)."""
        x = np.asarray(x, dtype=float)
        if self.segment:
            k, part = self.basis.phases(self.lam)
            g = np.empty_like(x)
            re, im = np.flatnonzero(part == 0), np.flatnonzero(part == 1)
            g[re], g[im] = -k[re] * x[im], k[im] * x[re]
            return g
        c, s_, k = time_pairs(self.basis)
        g = np.zeros_like(x)
        g[c], g[s_] = k * x[s_], -k * x[c]
        return g


def continuum_basis(lam, tol=1e-4, **kwargs) -> SegmentBasis:
    """The SegmentBasis whose space contains the continuum optimum at ``lam`` (its degree,
    on the default mesh; :func:`gaitsearch.continuum_optimum` with ``tol`` and kwargs)."""
    g = continuum_optimum(lam, tol=tol, **kwargs)
    return SegmentBasis(p=g.control.disc.p, K=g.control.K, omega=g.omega)


class _WeakSR1(SR1):
    """SR1 updates of a Hessian model that starts from the weak problem's (module docstring)."""

    def __init__(self, H0):
        super().__init__(init_scale=H0)
        self._H0 = H0

    def initialize(self, n, approx_type):
        super().initialize(n, approx_type)
        self.B = np.array(self._H0, dtype=float)


class _RejectedIterate(FullModelError):
    """The optimiser asked for a gradient at a rejected point."""


class _Problem:
    """Values and gradients at x, cached for the last few points (the optimiser asks for the
    objective, the constraints and their gradients at the same points, and returns to the
    iterate after a rejected trial); the solve of a value call serves the gradient."""

    CACHED = 4

    def __init__(self, space, lam, eps, options):
        self.space, self.lam, self.eps, self.options = space, lam, eps, options
        self.trial = {**options, "max_iterations": min(
            options.get("max_iterations", MAX_ITERATIONS), TRIAL_MAX_ITERATIONS)}
        self.cache = {}                      # x bytes -> [value or None, sol, grad, error]
        self.evaluations = self.rejected = 0
        self.accepted = None                 # the last admissible point with gradients
        self.accepted_grad = None
        self.accepted_sol = None             # its state (where trial solves start)

    def _entry(self, x):
        key = x.tobytes()
        if key not in self.cache:
            try:
                sol = periodic_state(self.space.control(x), self.lam, self.eps,
                                     start=self.accepted_sol, **self.trial)
                entry = [(sol.mean_V, sol.cost), sol, None, None]
                self.evaluations += 1
            except FullModelError as exc:
                self.rejected += 1
                entry = [None, None, None, exc]
            if len(self.cache) >= self.CACHED:
                self.cache.pop(next(iter(self.cache)))
            self.cache[key] = entry
        return self.cache[key]

    def at(self, x):
        """``(<V>, C)`` at x, or None where x is rejected (module docstring)."""
        return self._entry(x)[0]

    def solution(self, x):
        return self._entry(x)[1]

    def gradients(self, x):
        """``(grad <V>, grad C)`` in the coordinates at x; at a rejected x those of the last
        admissible point (a quasi-Newton update then sees no change and skips; the point
        itself has the rejected merit), _RejectedIterate where there is none yet."""
        e = self._entry(x)
        if e[0] is None:
            if self.accepted_grad is None:
                raise _RejectedIterate(f"gradient asked at a rejected point ({e[3]})")
            return self.accepted_grad
        if e[2] is None:
            s = solution_gradient(e[1])
            e[2] = (self.space.pullback(s.grad_V), self.space.pullback(s.grad_cost))
            self.accepted, self.accepted_grad, self.accepted_sol = x.copy(), e[2], e[1]
        return e[2]


def kkt(space, grad_V, grad_C, x, amplitude_active, gauge):
    """``(residual, mu, nu)``: the multipliers of ``grad(-V) + mu grad C + nu grad A + g gauge
    = 0`` (nu = 0 where the bound is inactive; ``gauge`` the phase condition's normal, module
    docstring) by least squares, and the relative residual."""
    cols = [grad_C] + ([2.0 * space.A @ x] if amplitude_active else []) + [gauge]
    B = np.stack(cols, axis=1)
    m = np.linalg.lstsq(B, grad_V, rcond=None)[0]
    r = -grad_V + B @ m
    res = float(np.abs(r).max() / max(np.abs(grad_V).max(), 1e-300))
    return res, float(m[0]), (float(m[1]) if amplitude_active else 0.0)


def _run(prob, x0, cost, amplitude, active, gauge, max_iter, gtol, kkt_tol):
    """The fixed weak Hessian models from x0, then SR1 from their end where that is no KKT point
    (module docstring, Method): ``(x, residual, mu, nu, iterations, message)`` of the better
    point; SolverError where not even x0 is admissible on the run's grid."""
    x, n, message = _sqp(prob, x0, cost, amplitude, active, gauge, max_iter, gtol, False)
    if x is None:
        raise SolverError(f"no admissible point: the start is rejected on the grid "
                          f"{prob.options['grid']} ({message})")
    best = (x, *kkt(prob.space, *prob.gradients(x), x, active, gauge), n, message)
    if best[1] <= kkt_tol:
        return best
    y, m, msg = _sqp(prob, x, cost, amplitude, active, gauge, max_iter, gtol, True)
    n += m
    if y is not None:
        r = kkt(prob.space, *prob.gradients(y), y, active, gauge)
        (Vx, Cx), (Vy, Cy) = prob.at(x), prob.at(y)
        e2 = prob.eps**2
        if (r[0] < best[1] and Vy >= Vx * (1 - kkt_tol)
                and abs(Cy / e2 - cost) <= max(abs(Cx / e2 - cost), kkt_tol * cost)):
            return (y, *r, n, f"{msg} (SR1 after the fixed weak model)")
    return best[:4] + (n, best[5])


def _sqp(prob, x0, cost, amplitude, active, gauge, max_iter, gtol, quasi_newton):
    """One trust-constr run from x0 with the amplitude an equality (active) or left out:
    ``(x, iterations, message)``, x accepted (module docstring)."""
    sp, e2 = prob.space, prob.eps**2
    H_obj = -2.0 * sp.P
    H_C, H_A = 2.0 * sp.C, 2.0 * sp.A

    def f(x):
        v = prob.at(x)
        return REJECTED_MERIT if v is None else -v[0] / e2

    def g(x):
        return -prob.gradients(x)[0] / e2

    def c(x):
        v = prob.at(x)
        out = [REJECTED_MERIT if v is None else v[1] / e2]
        if active:
            out.append(sp.amplitude(x))
        return np.array(out)

    def jac(x):
        rows = [prob.gradients(x)[1] / e2]
        if active:
            rows.append(2.0 * sp.A @ x)
        return np.array(rows)

    lb = np.array([cost, amplitude] if active else [cost])
    if quasi_newton:
        con = [NonlinearConstraint(lambda x: c(x)[:1], lb[:1], lb[:1], jac=lambda x: jac(x)[:1],
                                   hess=_WeakSR1(H_C))]
        if active:
            con.append(NonlinearConstraint(sp.amplitude, amplitude, amplitude,
                                           jac=lambda x: 2.0 * sp.A @ x,
                                           hess=lambda x, v: v[0] * H_A))
        hobj = _WeakSR1(H_obj)
    else:
        con = [NonlinearConstraint(c, lb, lb, jac=jac, hess=lambda x, v: v[0] * H_C + (
            v[1] * H_A if active else 0.0))]
        hobj = lambda x: H_obj  # noqa: E731
    con.append(LinearConstraint(gauge[None, :], 0.0, 0.0))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)   # "delta_grad == 0.0" and the like
            res = minimize(f, x0, jac=g, hess=hobj, method="trust-constr",
                           constraints=con,
                           options=dict(maxiter=max_iter, gtol=gtol, xtol=1e-12,
                                        initial_tr_radius=0.05 * np.sqrt(max(x0 @ x0, 1e-30))))
    except _RejectedIterate as exc:
        return prob.accepted, 0, f"stopped at the last accepted iterate: {exc}"
    x = np.asarray(res.x, dtype=float)
    if prob.at(x) is None:
        return prob.accepted, int(res.nit), (f"ended on a rejected point ({res.message}); "
                                             "returned the last accepted iterate")
    return x, int(res.nit), str(res.message)


@interruptible
@single_threaded_blas
def optimize(basis, lam, eps, cost=0.5, amplitude=1.0, *, start=None, max_iter=200,
             gtol=1e-9, kkt_tol=1e-6, tol=DEFAULT_TOL, grid=None, **options) -> FullModelGait:
    """Maximise the full model's <V> over a control space at fixed full-model cost and
    amplitude (module docstring), from the weak optimum.

    Parameters
    ----------
    basis : SegmentBasis or Basis
        The space: a SegmentBasis (the edge-resolving space; :func:`continuum_basis` gives the
        one that contains the continuum optimum at lam) or a Fourier Basis.
    lam : float >= 0
    eps : float > 0
    cost : float > 0
        Full-model ``C / eps**2`` to hold (C2 = cost in the weak limit).
    amplitude : float > 0
        Bound on ``<f1**2 + u1**2>`` (eq. (28)).
    start : Control or SegmentControl, optional
        The weak gait to start from and compare with (default: the continuum optimum at lam
        for a SegmentBasis, the certified optimum of a Basis), rescaled to the full-model cost.
    max_iter : int
        SQP iterations per run.
    gtol : float
        trust-constr's tolerance on the Lagrangian's gradient and the constraints.
    kkt_tol : float
        The KKT residual and the cost error (relative) below which the result is a success.
    tol : float
        The full model's relative tolerance: the grid is the level
        :func:`gaitsearch.full_model.periodic.periodic_state` reaches for it (module docstring,
        Grid).
    grid : (Nt, p), optional
        Solve on this grid throughout (no check of the resolution).
    **options
        Passed to :func:`gaitsearch.full_model.periodic.periodic_state` (rho_floor, rho_ceiling,
        newton_tol, max_iterations).

    Returns
    -------
    FullModelGait
    """
    c0 = time.process_time()
    check_options({k: v for k, v in options.items()
                   if k not in ("rho_floor", "rho_ceiling", "newton_tol", "max_iterations")})
    lam, eps = nonnegative_lam(lam), actuation_amplitude(eps)
    tol = positive_number("tol", tol)
    cost, amplitude = positive_number("cost", cost), positive_number("amplitude", amplitude)
    max_iter = integer("max_iter", max_iter, 1)
    space = ControlSpace(basis, lam)
    weak_ctrl, weak_P2 = _weak_start(space, start)
    xw, _ = space.coordinates(weak_ctrl)
    fixed_grid = grid is not None
    if fixed_grid:
        options = {**options, "grid": grid}
        weak_sol = periodic_state(space.control(xw), lam, eps, **options)
    else:
        weak_sol = periodic_state(space.control(xw), lam, eps, tol=tol, **options)
        options = {**options, "grid": (weak_sol.grid[0], weak_sol.mesh.p)}
    try:
        scale, scaled = _at_cost(space.control(xw), lam, eps, cost, weak_sol, options)
        xs = scale * xw
        V_at_cost, A_at_cost = scaled.mean_V, space.amplitude(xs)
    except FullModelError:
        xs, V_at_cost, A_at_cost = xw, None, None
    # start feasible where the rescaled gait is within the bound; else on the bound
    x = xs if A_at_cost is None or A_at_cost <= amplitude else xs * np.sqrt(
        amplitude / A_at_cost)
    gauge = space.phase_generator(x)
    gauge /= np.linalg.norm(gauge)
    active = True
    nit = evaluations = rejected = rounds = 0
    message = ""
    while rounds < MAX_ROUNDS + 1:
        rounds += 1
        prob = _Problem(space, lam, eps, options)
        x, res, mu, nu, n, message = _run(prob, x, cost, amplitude, active, gauge, max_iter,
                                          gtol, kkt_tol)
        nit, evaluations, rejected = nit + n, evaluations + prob.evaluations, (
            rejected + prob.rejected)
        if active and nu < 0 and rounds <= MAX_ROUNDS:
            active = False                    # the bound pushes the wrong way: release it
            x = x * (1 - 1e-3)
            continue
        if fixed_grid or rounds > MAX_ROUNDS:
            break
        sol = prob.solution(x)
        check = periodic_state(space.control(x), lam, eps, tol=tol, start=sol,
                               **_solver_options(options))
        Nt, p = options["grid"]
        if check.grid[0] <= Nt and check.mesh.p <= p:
            break
        options = {**options, "grid": (max(Nt, check.grid[0]), max(p, check.mesh.p))}
        weak_sol = periodic_state(space.control(xw), lam, eps, **options)
        if V_at_cost is not None:
            scale, scaled = _at_cost(space.control(xw), lam, eps, cost, weak_sol, options)
            V_at_cost = scaled.mean_V
    sol = prob.solution(x)
    A_x = space.amplitude(x)
    cost_error = abs(sol.cost / eps**2 - cost)
    success = bool(res <= kkt_tol and cost_error <= kkt_tol * cost
                   and A_x <= amplitude * (1 + kkt_tol) and (not active or nu >= 0))
    if V_at_cost is not None and A_at_cost <= amplitude and sol.mean_V < V_at_cost:
        success, message = False, (f"ended below the rescaled weak optimum ({message}); "
                                   "returned that gait")
        x, sol = xs, periodic_state(space.control(xs), lam, eps, **options)
        A_x, cost_error = space.amplitude(xs), abs(sol.cost / eps**2 - cost)
    return FullModelGait(
        control=sol.control, x=x, mean_V=sol.mean_V, weak_mean_V=weak_sol.mean_V,
        cost=sol.cost / eps**2, amplitude=A_x, cost_error=cost_error,
        weak_cost=weak_sol.cost / eps**2, weak_mean_V_at_cost=V_at_cost,
        weak_amplitude_at_cost=A_at_cost, weak_control=weak_ctrl, weak_P2=weak_P2,
        P2=float(x @ space.P @ x),
        kkt_residual=res, mu=mu, nu=nu, amplitude_active=active, lam=lam, eps=eps,
        dimension=space.n, iterations=nit, evaluations=evaluations, rejected=rejected,
        rounds=rounds, seconds=time.process_time() - c0, success=success, message=message,
        solution=sol)


def _weak_start(space, start):
    """``(control, P2)`` of the start: given, or the weak optimum of the space's continuum
    (module docstring)."""
    if start is not None:
        x, _ = space.coordinates(start)
        return start, float(x @ space.P @ x)
    if space.segment:
        b = space.basis
        g = continuum_optimum(space.lam, omega=b.omega, K=b.K)
        return g.control, g.P2
    g = weak_optimize(space.basis, space.lam)
    return g.control, g.P2


def _at_cost(ctrl, lam, eps, cost, sol, options):
    """``(sigma, state)`` with the full-model cost of ``sigma * ctrl`` equal to ``cost eps^2``
    to 1e-10 relative.

    The cost is smooth and increasing in sigma but far from ``sigma^2`` beyond the breakdown
    amplitude, where a secant on the cost itself jumps out of the density range.  So: a secant
    on ``log C`` against ``log sigma`` through the last two points (exact for a power law),
    kept inside the bracket of the sigmas seen on either side (the geometric mean where it
    would leave it); SolverError if 40 solves do not reach the cost."""
    target = cost * eps**2
    lo = hi = prev = None                 # (log sigma, log ratio): below, above, last
    x = 0.0
    for _ in range(40):
        r = float(np.log(sol.cost / target))
        if abs(r) <= 1e-10:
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
        sol = periodic_state(_scaled(ctrl, float(np.exp(x))), lam, eps, start=sol, **options)
    raise SolverError(f"the rescaled weak optimum did not reach the cost {cost:g} eps^2 in 40 "
                      f"solves (sigma = {np.exp(x):.6g}, C/eps^2 = {sol.cost / eps**2:.6g})")


def _scaled(ctrl, sigma):
    if isinstance(ctrl, Control):
        return ctrl.scaled(sigma)
    return type(ctrl)(ctrl.disc, ctrl.lam, ctrl.omega, sigma * ctrl.coefs)


def _solver_options(options):
    """The periodic_state options other than the grid and the start."""
    return {k: v for k, v in options.items() if k not in ("grid", "start")}
