"""The full-model optimiser's iteration: trust-region SQP on the full model's <V> and cost.

Method: trust-region SQP (scipy's ``trust-constr``, Byrd-Omojokun steps with projected CG) on
``-<V>/eps**2`` at ``C/eps**2 = cost`` (the cost of arXiv:2405.09302 section IV, eq. (18), on
the nonlinear solution) and the amplitude (eq. (28)) on its bound, with the exact gradients of
the discrete <V> and C (the discrete adjoint) and, as the model of the Lagrangian's Hessian,
the weak problem's: ``-2 P`` for the objective, ``2 C`` and ``2 A`` for the constraints (exact
as eps -> 0, where the full problem is the weak one).  Where that fixed model reaches no KKT
point (at large eps the full problem's curvature departs from the weak one's), the run goes on
from where it stopped with SR1 quasi-Newton models started from the same weak Hessians, and
the better of the two points (the smaller KKT residual) is kept (:func:`run_sqp`): the fixed
model first needs fewer iterations than SR1 from the start and converges where SR1 alone
wanders off.  A phase condition (a linear constraint normal to the time-shift direction)
removes the time-translation invariance.  Convergence is certified by the KKT conditions at
the returned point (:func:`kkt`): the multipliers by least squares from the gradients, the
residual ``|grad(-V) + mu grad C + nu grad A|_inf / |grad V|_inf``.

Cost per iteration: one full-model solve at the trial point (Newton from the last accepted
state) and, where it is accepted, one adjoint gradient (two transposed GMRES solves, less than a
solve's work whatever the number of coordinates n; its contraction with the control's synthesis
is O(n N) for N element points), plus the SQP step's projected CG: O(n^2) per CG iteration
with the dense weak Hessian, at most a few tens of iterations.  At n = 300-600 the linear
algebra is milliseconds against tens to hundreds of milliseconds of a solve
(``benchmarks/bench_full_model_optimum.py`` measures both).

Rejected points (:class:`Problem`).  A trial point where the density leaves its range or
Newton's method fails (within :data:`TRIAL_MAX_ITERATIONS` iterations from the last accepted
state) is rejected: the objective and the constraints are given :data:`REJECTED_MERIT`, far
worse than at any admissible point, so the trust region shrinks.  Gradients are taken only at
accepted points; should one be asked for at a rejected point, the run stops at the last
accepted iterate.  No NaN reaches the result.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.optimize import SR1, LinearConstraint, NonlinearConstraint, minimize

from gaitsearch.full_model.errors import FullModelError, SolverError
from gaitsearch.full_model.newton import MAX_ITERATIONS
from gaitsearch.full_model.periodic import periodic_state
from gaitsearch.full_model.periodic_adjoint import solution_gradient

REJECTED_MERIT = 1e3
TRIAL_MAX_ITERATIONS = 30


class WeakSR1(SR1):
    """SR1 updates of a Hessian model that starts from the weak problem's (module docstring)."""

    def __init__(self, H0):
        super().__init__(init_scale=H0)
        self._H0 = H0

    def initialize(self, n, approx_type):
        super().initialize(n, approx_type)
        self.B = np.array(self._H0, dtype=float)


class RejectedIterate(FullModelError):
    """The optimiser asked for a gradient at a rejected point."""


class Problem:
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
    """The fixed weak Hessian models from x0, then SR1 from their end where that is no KKT point
    (module docstring): ``(x, residual, mu, nu, iterations, message)`` of the better
    point; SolverError where not even x0 is admissible on the run's grid."""
    x, n, message = trust_constr(prob, x0, cost, amplitude, active, gauge, max_iter, gtol, False)
    if x is None:
        raise SolverError(f"no admissible point: the start is rejected on the grid "
                          f"{prob.options['grid']} ({message})")
    best = (x, *kkt(prob.space, *prob.gradients(x), x, active, gauge), n, message)
    if best[1] <= kkt_tol:
        return best
    y, m, msg = trust_constr(prob, x, cost, amplitude, active, gauge, max_iter, gtol, True)
    n += m
    if y is not None:
        r = kkt(prob.space, *prob.gradients(y), y, active, gauge)
        (Vx, Cx), (Vy, Cy) = prob.at(x), prob.at(y)
        e2 = prob.eps**2
        if (r[0] < best[1] and Vy >= Vx * (1 - kkt_tol)
                and abs(Cy / e2 - cost) <= max(abs(Cx / e2 - cost), kkt_tol * cost)):
            return (y, *r, n, f"{msg} (SR1 after the fixed weak model)")
    return best[:4] + (n, best[5])


def trust_constr(prob, x0, cost, amplitude, active, gauge, max_iter, gtol, quasi_newton):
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
                                   hess=WeakSR1(H_C))]
        if active:
            con.append(NonlinearConstraint(sp.amplitude, amplitude, amplitude,
                                           jac=lambda x: 2.0 * sp.A @ x,
                                           hess=lambda x, v: v[0] * H_A))
        hobj = WeakSR1(H_obj)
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
    except RejectedIterate as exc:
        return prob.accepted, 0, f"stopped at the last accepted iterate: {exc}"
    x = np.asarray(res.x, dtype=float)
    if prob.at(x) is None:
        return prob.accepted, int(res.nit), (f"ended on a rejected point ({res.message}); "
                                             "returned the last accepted iterate")
    return x, int(res.nit), str(res.message)
