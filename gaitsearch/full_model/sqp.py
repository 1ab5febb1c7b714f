"""The full-model optimiser's iteration: trust-region SQP on the full model's <V> and cost.

Method: trust-region SQP (scipy's ``trust-constr``, Byrd-Omojokun steps with projected CG) on
``-<V>/eps**2`` at ``C/eps**2 = cost`` (the cost of arXiv:2405.09302 section IV, eq. (18), on
the nonlinear solution) and the amplitude (eq. (28)) on its bound, with the exact gradients of
the discrete <V> and C (the discrete adjoint) and the exact curvature of the Lagrangian as a
Newton model: each product of a Hessian with a direction p is the forward difference of the
adjoint gradients along p (:meth:`Problem.curvature`: one solve at ``x + h p``, started from
the state at x, where Newton's method needs one or two iterations, and one adjoint).  The
projected CG asks for one product per iteration, so it must need few: the SQP runs in
coordinates ``y = S^-1 x`` in which the weak problem's Lagrangian Hessian at the start (``-2 P
+ 2 mu C + 2 nu A``, with the multipliers of the start; its eigenvalues in absolute value,
floored at the smallest of its restriction to the constraints' tangent space) is the identity.
The weak Hessian is exact as eps -> 0 and, at finite eps, close enough to the full one that in
these coordinates the reduced Hessian has a small spread of eigenvalues, while in the
whitened ones its condition number is that of the cost form (``benchmarks/
bench_full_model_optimum.py`` measures the iterations, solves and CPU time).  A phase condition
(a linear constraint normal to the time-shift direction) removes the time-translation
invariance.  Where a run ends on no KKT point, a second starts from its end, with the
coordinates and the trust region made afresh there (:data:`RUNS`).  Convergence is certified by
the KKT conditions at the returned point (:func:`kkt`): the multipliers by least squares from
the gradients, the residual ``|grad(-V) + mu grad C + nu grad A|_inf / |grad V|_inf``.

Cost per iteration: one full-model solve at the trial point (Newton from the last accepted
state) and, where it is accepted, one adjoint gradient (two transposed GMRES solves, less than a
solve's work whatever the number of coordinates n; its contraction with the control's synthesis
is O(n N) for N element points); per CG iteration one curvature product (a solve from a
neighbouring state and an adjoint) and O(n^2) of dense linear algebra (the coordinates' map).
At n = 300-600 the linear algebra is milliseconds against tens to hundreds of milliseconds of a
solve.

Rejected points (:class:`Problem`).  A trial point where the density leaves its range or
Newton's method fails (within :data:`TRIAL_MAX_ITERATIONS` iterations from the last accepted
state) is rejected: the objective and the constraints are given :data:`REJECTED_MERIT`, far
worse than at any admissible point, so the trust region shrinks.  Gradients and curvature are
taken only at accepted points; should one be asked for at a rejected point, the run stops at the
last accepted iterate.  No NaN reaches the result.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.optimize import LinearConstraint, NonlinearConstraint, minimize
from scipy.sparse.linalg import LinearOperator

from gaitsearch import progress
from gaitsearch.full_model.errors import FullModelError, SolverError
from gaitsearch.full_model.newton import MAX_ITERATIONS
from gaitsearch.full_model.periodic import periodic_state
from gaitsearch.full_model.periodic_adjoint import solution_gradient

REJECTED_MERIT = 1e3
TRIAL_MAX_ITERATIONS = 30
#: relative size of the step of the forward differences of the gradients (curvature products)
CURVATURE_STEP = 1e-5
#: Newton tolerance of the solves of the curvature products: from a state CURVATURE_STEP away,
#: two Newton iterations reach it, and the product's error is about it / CURVATURE_STEP
CURVATURE_NEWTON_TOL = 1e-9
#: runs of :func:`newton_constr`, each from the end of the one before, until a KKT point
RUNS = 2


class RejectedIterate(FullModelError):
    """The optimiser asked for a gradient at a rejected point."""


class Problem:
    """Values and gradients at x, cached for the last few points (the optimiser asks for the
    objective, the constraints and their gradients at the same points, and returns to the
    iterate after a rejected trial); the solve of a value call serves the gradient.  Trial
    solves start from the last accepted point's state; the first from ``start`` (a state of a
    nearby control, on any grid), or from zero (with continuation in eps) where none is given
    or Newton's method does not reach the point from it."""

    CACHED = 4

    def __init__(self, space, lam, eps, options, start=None):
        self.space, self.lam, self.eps, self.options = space, lam, eps, options
        self.start = start                   # a state near the first point (its solve starts there)
        self.trial = {**options, "max_iterations": min(
            options.get("max_iterations", MAX_ITERATIONS), TRIAL_MAX_ITERATIONS)}
        self.curvature_options = {**options, "newton_tol": max(
            options.get("newton_tol", 0.0), CURVATURE_NEWTON_TOL)}
        self.cache = {}                      # x bytes -> [value or None, sol, grad, error]
        self.evaluations = self.rejected = 0
        self.accepted = None                 # the last admissible point with gradients
        self.accepted_grad = None
        self.accepted_sol = start            # its state (where trial solves start)
        self.products = {}                   # (x, p) bytes -> (H_V p, H_C p) at one x
        self.curvature_solves = 0

    def _entry(self, x):
        key = x.tobytes()
        if key not in self.cache:
            try:
                ctrl = self.space.control(x)
                if self.accepted is None:        # the given start, else from zero
                    sol = state_near(ctrl, self.lam, self.eps, self.accepted_sol, self.trial,
                                     fallback=self.options)
                else:
                    sol = periodic_state(ctrl, self.lam, self.eps, start=self.accepted_sol,
                                         **self.trial)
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
        itself has the rejected merit), RejectedIterate where there is none yet."""
        e = self._entry(x)
        if e[0] is None:
            if self.accepted_grad is None:
                raise RejectedIterate(f"gradient asked at a rejected point ({e[3]})")
            return self.accepted_grad
        if e[2] is None:
            s = solution_gradient(e[1])
            e[2] = (self.space.pullback(s.grad_V), self.space.pullback(s.grad_cost))
            self.accepted, self.accepted_grad, self.accepted_sol = x.copy(), e[2], e[1]
        return e[2]


    def curvature(self, x, p):
        """``(H_V p, H_C p)``: the derivatives of the gradients of <V> and C at x along p, by a
        forward difference of the adjoint gradients (one solve started from x's state and one
        adjoint; the step is CURVATURE_STEP of |x|, its sign reversed where the forward point
        has no periodic state)."""
        key = (x.tobytes(), p.tobytes())
        if key in self.products:
            return self.products[key]
        if self.products and next(iter(self.products))[0] != key[0]:
            self.products.clear()            # the products of another iterate
        gV, gC = self.gradients(x)
        norm_p = float(np.linalg.norm(p))
        if norm_p == 0.0:
            return np.zeros_like(gV), np.zeros_like(gC)
        h = CURVATURE_STEP * max(float(np.linalg.norm(x)), 1e-300) / norm_p
        for step in (h, -h):
            try:
                sol = periodic_state(self.space.control(x + step * p), self.lam, self.eps,
                                     start=self.solution(x), **self.curvature_options)
                break
            except FullModelError:
                sol = None
        if sol is None:
            raise RejectedIterate("no periodic state within a difference step of an iterate")
        self.curvature_solves += 1
        s = solution_gradient(sol)
        out = ((self.space.pullback(s.grad_V) - gV) / step,
               (self.space.pullback(s.grad_cost) - gC) / step)
        self.products[key] = out
        return out


def state_near(ctrl, lam, eps, near, options, fallback=None):
    """The periodic state of ``ctrl`` solved from ``near``, the state of a nearby control (on
    any grid, at any eps), or from zero (with continuation in eps; with the options
    ``fallback``, by default ``options``) where ``near`` is None or Newton's method does not
    reach the state from it."""
    if near is not None:
        try:
            return periodic_state(ctrl, lam, eps, start=near, **options)
        except FullModelError:
            pass
    return periodic_state(ctrl, lam, eps, **(options if fallback is None else fallback))


def kkt(space, grad_V, grad_C, x, amplitude_active, gauge):
    """``(residual, mu, nu)``: the multipliers of ``grad(-V) + mu grad C + nu grad A + g gauge
    = 0`` (nu = 0 where the bound is inactive; ``gauge`` the phase condition's normal) by
    least squares, and the relative residual."""
    cols = [grad_C] + ([2.0 * space.A @ x] if amplitude_active else []) + [gauge]
    B = np.stack(cols, axis=1)
    m = np.linalg.lstsq(B, grad_V, rcond=None)[0]
    r = -grad_V + B @ m
    res = float(np.abs(r).max() / max(np.abs(grad_V).max(), 1e-300))
    return res, float(m[0]), (float(m[1]) if amplitude_active else 0.0)


def run_sqp(prob, x0, cost, amplitude, active, gauge, max_iter, gtol, kkt_tol):
    """:func:`newton_constr` from x0 and, where its end is no KKT point, once more from there
    (with the coordinates and the trust region made afresh at that point): ``(x, residual, mu,
    nu, iterations, message)`` of the better point; SolverError where not even x0 is
    admissible on the run's grid."""
    best, n = None, 0
    x = x0
    for attempt in range(RUNS):
        y, m, message = newton_constr(prob, x, cost, amplitude, active, gauge, max_iter, gtol)
        n += m
        if y is None:
            if best is None:
                raise SolverError(f"no admissible point: the start is rejected on the grid "
                                  f"{prob.options['grid']} ({message})")
            break
        r = kkt(prob.space, *prob.gradients(y), y, active, gauge)
        if best is None or _better(prob, r[0], y, best, kkt_tol):
            best = (y, *r, message if attempt == 0 else f"{message} (run {attempt + 1})")
        if best[1] <= kkt_tol:
            break
        x = best[0]
    return best[:4] + (n, best[4])


def _better(prob, residual, y, best, kkt_tol):
    """Whether y, with KKT residual ``residual``, improves on ``best`` without losing <V>."""
    (Vy, _), (Vx, _) = prob.at(y), prob.at(best[0])
    return residual < best[1] and Vy >= Vx * (1 - kkt_tol)


def newton_constr(prob, x0, cost, amplitude, active, gauge, max_iter, gtol):
    """trust-constr from x0 with the Lagrangian's curvature from differences of the adjoint
    gradients (:meth:`Problem.curvature`), in coordinates ``y = S^-1 x`` in which the weak
    Lagrangian at x0 is the identity (|eigenvalues|, floored at the smallest of its reduced
    Hessian): ``(x, iterations, message)``."""
    sp, e2 = prob.space, prob.eps**2
    if prob.at(x0) is None:
        return None, 0, f"the start has no periodic state ({prob.cache[x0.tobytes()][3]})"
    gV, gC = prob.gradients(x0)
    _, mu, nu = kkt(sp, gV, gC, x0, active, gauge)
    Hw = -2.0 * sp.P + 2.0 * mu * sp.C + (2.0 * nu / e2) * sp.A
    J = np.stack([gC, 2.0 * sp.A @ x0, gauge])
    Z = np.linalg.qr(J.T, mode="complete")[0][:, 3:]
    red = np.linalg.eigvalsh(Z.T @ Hw @ Z)
    lam_w, U = np.linalg.eigh(Hw)
    floor = red[0] if red[0] > 0 else 1e-6 * red[-1]
    d = np.maximum(np.abs(lam_w), floor)
    S = (U / np.sqrt(d)) @ U.T
    Sinv = (U * np.sqrt(d)) @ U.T
    SAS = 2.0 * S @ sp.A @ S
    n = sp.n

    def X(y):
        return S @ y

    def f(y):
        v = prob.at(X(y))
        return REJECTED_MERIT if v is None else -v[0] / e2

    def g(y):
        return S @ (-prob.gradients(X(y))[0] / e2)

    def products(y, which):
        x = X(y)
        return lambda p: S @ (prob.curvature(x, S @ np.ravel(p))[which] / e2)

    def hess_f(y):
        hv = products(y, 0)
        return LinearOperator((n, n), matvec=lambda p: -hv(p), dtype=float)

    def c_cost(y):
        v = prob.at(X(y))
        return np.array([REJECTED_MERIT if v is None else v[1] / e2])

    def jac_cost(y):
        return (S @ (prob.gradients(X(y))[1] / e2))[None, :]

    def hess_cost(y, v):
        hv = products(y, 1)
        return LinearOperator((n, n), matvec=lambda p: v[0] * hv(p), dtype=float)

    con = [NonlinearConstraint(c_cost, cost, cost, jac=jac_cost, hess=hess_cost)]
    if active:
        con.append(NonlinearConstraint(lambda y: sp.amplitude(X(y)), amplitude, amplitude,
                                       jac=lambda y: (SAS @ y)[None, :],
                                       hess=lambda y, v: v[0] * SAS))
    con.append(LinearConstraint((S @ gauge)[None, :], 0.0, 0.0))
    y0 = Sinv @ x0

    def iteration(xk, state):
        progress.advance(optimality=f"{state.optimality:.1e}")

    progress.stage("SQP iterations (at most)", total=max_iter)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            res = minimize(f, y0, jac=g, hess=hess_f, method="trust-constr", constraints=con,
                           callback=iteration,
                           options=dict(maxiter=max_iter, gtol=gtol, xtol=1e-12,
                                        initial_tr_radius=0.05 * np.linalg.norm(y0)))
    except RejectedIterate as exc:
        return prob.accepted, 0, f"stopped at the last accepted iterate: {exc}"
    x = X(np.asarray(res.x, dtype=float))
    if prob.at(x) is None:
        return prob.accepted, int(res.nit), (f"ended on a rejected point ({res.message}); "
                                             "returned the last accepted iterate")
    return x, int(res.nit), str(res.message)
