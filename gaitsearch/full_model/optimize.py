"""The best gait of the full model: maximise its <V> at fixed full-model cost and amplitude.

Problem.  Over the coordinates x of a control space, at fixed eps and lambda,

    maximise <V>(x)   subject to   C(x) / eps**2 = cost,   <f1**2 + u1**2>(x) <= amplitude,

where <V> and C (the cost of arXiv:2405.09302 section IV, eq. (18), on the nonlinear solution)
are the full model's spectral-element periodic state
(:func:`gaitsearch.full_model.periodic.periodic_state`: exponentially convergent in the degree
and the time points) and the amplitude is the quadratic form of eq. (28).  As eps -> 0 this is
the weak problem (P2 at C2 = cost, amplitude bound; eqs. (23), (27), (28)).

Spaces (:class:`~gaitsearch.full_model.control_space.ControlSpace`).  A
:class:`~gaitsearch.SegmentBasis` (the graded edge-resolving space: hundreds of coordinates,
whitened so that the amplitude is ``|x|^2``) or a Fourier :class:`~gaitsearch.Basis`.

Start.  By default the weak optimum of the space's continuum: for a SegmentBasis the
continuum optimum at this lambda (:func:`gaitsearch.continuum_optimum`, projected on the space:
exact where the space contains it, e.g. the basis of
:func:`~gaitsearch.full_model.control_space.continuum_basis`), for a Basis its certified
optimum (:func:`gaitsearch.optimize`).  It is rescaled by one factor to the full-model cost
(:func:`_at_cost`): that gait, ``weak_mean_V_at_cost``, is the comparison, and where its
amplitude is within the bound it is feasible, so the result is never worse (should the
iteration end below it, the rescaled gait itself is returned, with ``success`` False).  At large
eps the weak optimum itself may have no periodic state (the density leaves its range, or
Newton's method fails) while the rescaled one, smaller where the full-model cost exceeds the
weak one, has: the rescaling then starts from the largest of :data:`START_FRACTIONS` of it
that has one.  A ``guess`` (the optimum at a neighbouring eps, along a ladder) is rescaled to
the cost the same way (a FullModelGait from its own solution: at ``guess.eps / eps`` times
its control the model sees the same drive) and is the start instead where it is faster there
and within the amplitude bound; the weak comparison stays, on the run's grid, so the result
is never worse than the rescaled weak optimum whichever the start (``started_from``).  Where
no fraction of the weak optimum has a periodic state, a guess still starts the run, without
the comparison (``weak_mean_V_at_cost`` None, the message says why).

Method (:mod:`gaitsearch.full_model.sqp`): trust-region SQP with the exact adjoint gradients
and the Lagrangian's curvature from differences of them (a Newton model), in coordinates that
the weak problem's Hessian at the start makes the identity; rejected trial points (density out
of range, no periodic state) shrink the trust region.  The amplitude bound is handled by an
active set: first as an equality (the weak optima have it active), and if its multiplier at
the end has the wrong sign, again with the cost alone, from there.  The result states the KKT
residual, the multipliers (``nu >= 0``) and the constraints' violations (``cost_error``,
``amplitude`` against the bound).

Grid.  The gradients are those of the discrete equations on one grid ``(Nt, p)``, so the grid
is fixed for one run: by default the level :func:`gaitsearch.full_model.periodic.
periodic_state` reaches for the rescaled start at this eps and its ``tol`` (the weak optimum
itself, at full amplitude, may need a far finer one): a rough rescaling by tol-driven solves
(to :data:`ROUGH_COST` in the cost) finds it, and the rescaling is finished on it.  Each
run's first solve starts from the state of a nearby gait (the rescaled start's, or the
check's below).  If the optimum needs a
finer level for that ``tol`` (a tol-driven solve there, started from the optimum, ends on more
time points or a higher degree), the run is repeated from the optimum on that level (at most
:data:`MAX_ROUNDS` runs).
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from gaitsearch import progress
from gaitsearch.checks import actuation_amplitude, integer, nonnegative_lam, positive_number
from gaitsearch.controls.control import Control
from gaitsearch.full_model.control_space import ControlSpace
from gaitsearch.full_model.errors import FullModelError, SolverError
from gaitsearch.full_model.periodic import (DEFAULT_TOL, FullModelSolution, check_options,
                                            periodic_state)
from gaitsearch.full_model.gait import FullModelGait
from gaitsearch.full_model.sqp import Problem, run_sqp, state_near
from gaitsearch.interrupts import interruptible
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.optimization.certified import optimize as weak_optimize
from gaitsearch.optimization.continuum import continuum_optimum

MAX_ROUNDS = 3
#: multiples of the weak optimum the rescaling starts from, the largest with a periodic state
START_FRACTIONS = (1.0, 0.5, 0.25, 0.125, 0.0625)
#: the relative cost the rough rescaling (tol-driven solves) that picks the run's grid reaches
ROUGH_COST = 1e-3


@progress.reported("full_model.optimize", unit="solve")
@interruptible
@single_threaded_blas
def optimize(basis, lam, eps, cost=0.5, amplitude=1.0, *, start=None, guess=None, max_iter=200,
             gtol=1e-9, kkt_tol=1e-6, tol=DEFAULT_TOL, grid=None, **options) -> FullModelGait:
    """Maximise the full model's <V> over a control space at fixed full-model cost and
    amplitude (module docstring), from the weak optimum.

    Parameters
    ----------
    basis : SegmentBasis or Basis
        The space: a SegmentBasis (the edge-resolving space;
        :func:`~gaitsearch.full_model.control_space.continuum_basis` gives the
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
    guess : FullModelGait, Control or SegmentControl, optional
        A gait to start the iteration from instead, e.g. the optimum at a neighbouring eps
        (continuation along an eps ladder): rescaled to the full-model cost, it is the start
        where its ``<V>`` there exceeds the rescaled weak optimum's and its amplitude is
        within the bound (module docstring, Start); the weak comparison is made either way.
    max_iter : int
        SQP iterations per run of the SQP (:data:`gaitsearch.full_model.sqp.RUNS` runs at
        most, each from the end of the one before).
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
    # the first solves: on the given grid, else tol-driven (they pick the run's grid)
    first = options if fixed_grid else {**_solver_options(options), "tol": tol}
    rough_rel = 1e-10 if fixed_grid else ROUGH_COST
    candidates, note = [], ""         # (name, unit coordinates, scale, state at the cost)
    try:
        sigma0, weak_sol = _multiple_state(space, xw, lam, eps, first)
    except FullModelError as exc:
        if guess is None:
            raise
        sigma0 = weak_sol = None       # no comparison: the guess alone can start the run
        note = (f"; no equal-cost comparison (no fraction of the weak optimum has a "
                f"periodic state: {type(exc).__name__}: {exc})")
    unscaled = weak_sol if sigma0 == 1.0 else None
    try:
        if weak_sol is not None:
            candidates.append(("weak", xw, *_at_cost(space.control(xw), lam, eps, cost,
                                                      weak_sol, first, sigma0, rel=rough_rel)))
    except FullModelError:
        pass
    V_guess = None
    if guess is not None:
        try:
            xg, sigma, gsol = _guess_state(space, guess, lam, eps, first)
            cand = ("guess", xg, *_at_cost(space.control(xg), lam, eps, cost, gsol, first,
                                           sigma, rel=rough_rel))
            V_guess = _value_at_cost(cand[3], cost, eps)
            weak_value = _value_at_cost(candidates[0][3], cost, eps) if candidates else None
            if candidates and space.amplitude(cand[2] * xg) > amplitude:
                note = "; the guess not used (its rescaling leaves the amplitude bound)"
            elif weak_value is not None and V_guess <= weak_value:
                note = "; the guess not used (below the rescaled weak optimum)"
            else:
                candidates.insert(0, cand)
        except FullModelError as exc:
            if weak_sol is None:
                raise
            note = f"; the guess not used ({type(exc).__name__}: {exc})"
    started, xs, near, rescaled = "weak", (sigma0 or 0.0) * xw, weak_sol, False
    scale = scaled = None                    # the rescaled weak optimum and its state
    if not fixed_grid and weak_sol is not None:
        options = {**options, "grid": (weak_sol.grid[0], weak_sol.mesh)}
    for name, xu, sc, sol in candidates:
        # the run's grid: the level the rescaled start needs for tol (the weak optimum's,
        # at full amplitude, is often far finer), found by the rough rescaling above
        on_grid = options if fixed_grid else {**options, "grid": (sol.grid[0], sol.mesh)}
        try:
            sc, sol = _rescale_on(space, xu, lam, eps, cost, sc, sol, on_grid, fixed_grid)
        except FullModelError as exc:
            note += f"; the {name} start not used ({type(exc).__name__}: {exc})"
            continue
        started, xs, near, options, rescaled = name, sc * xu, sol, on_grid, True
        if name == "weak":
            scale, scaled = sc, sol
        else:
            V_guess = sol.mean_V
        break
    if not rescaled and weak_sol is None:
        raise SolverError(f"no start at the cost{note}")
    if started == "guess" and candidates[-1][0] == "weak":   # the comparison on its grid
        try:
            scale, scaled = _rescale_on(space, xw, lam, eps, cost, *candidates[-1][2:],
                                        options, fixed_grid)
        except FullModelError as exc:
            note += f"; no equal-cost comparison ({type(exc).__name__}: {exc})"
    xw_s = V_at_cost = A_at_cost = None
    if scaled is not None:
        xw_s = scale * xw
        V_at_cost, A_at_cost = scaled.mean_V, space.amplitude(xw_s)
    A_start = space.amplitude(xs)
    # start feasible where the rescaled gait is within the bound; else on the bound
    x = xs if A_start <= amplitude else xs * np.sqrt(amplitude / A_start)
    gauge = space.phase_generator(x)
    gauge /= np.linalg.norm(gauge)
    if rescaled:
        near = _as_start(near, float(np.linalg.norm(xs) / np.linalg.norm(x)))
    active = True
    nit = evaluations = curvature = rejected = rounds = 0
    message = unresolved = ""
    estimate = None
    while rounds < MAX_ROUNDS + 1:
        rounds += 1
        prob = Problem(space, lam, eps, options, start=near)
        x, res, mu, nu, n, message = run_sqp(prob, x, cost, amplitude, active, gauge,
                                             max_iter, gtol, kkt_tol)
        nit, evaluations, rejected = nit + n, evaluations + prob.evaluations, (
            rejected + prob.rejected)
        curvature += prob.curvature_solves
        if active and nu < 0 and rounds <= MAX_ROUNDS:
            active = False                    # the bound pushes the wrong way: release it
            near = prob.solution(x)
            x = x * (1 - 1e-3)
            continue
        if fixed_grid or rounds > MAX_ROUNDS:
            break
        sol = prob.solution(x)
        try:
            check = periodic_state(space.control(x), lam, eps, tol=tol, start=sol,
                                   **_solver_options(options))
        except FullModelError as exc:
            unresolved = f"; the resolution check failed ({type(exc).__name__}: {exc})"
            break
        Nt, mesh = options["grid"]
        if check.grid[0] <= Nt and check.mesh.p <= mesh.p and check.mesh.E <= mesh.E:
            estimate = check.error_estimate
            break
        finer = check.mesh if check.mesh.E > mesh.E else mesh      # elements cut where steep
        options = {**options, "grid": (max(Nt, check.grid[0]),
                                       finer.with_degree(max(mesh.p, check.mesh.p)))}
        near = check                                  # the optimum's state, near the grid
        if V_at_cost is not None:                     # the comparison on the finer grid
            scale, scaled = _rescale_on(space, xw, lam, eps, cost, scale, scaled, options,
                                        False)
            xw_s = scale * xw
            V_at_cost, A_at_cost = scaled.mean_V, space.amplitude(xw_s)
    sol = prob.solution(x)
    A_x = space.amplitude(x)
    cost_error = abs(sol.cost / eps**2 - cost)
    success = bool(res <= kkt_tol and cost_error <= kkt_tol * cost
                   and A_x <= amplitude * (1 + kkt_tol) and (not active or nu >= 0)
                   and not unresolved)
    message += unresolved + note
    if V_at_cost is not None and A_at_cost <= amplitude and sol.mean_V < V_at_cost:
        success, message = False, (f"ended below the rescaled weak optimum ({message}); "
                                   "returned that gait")
        x, sol = xw_s, scaled
        estimate = None
        A_x, cost_error = space.amplitude(x), abs(sol.cost / eps**2 - cost)
    return FullModelGait(
        control=sol.control, x=x, mean_V=sol.mean_V,
        weak_mean_V=None if unscaled is None else unscaled.mean_V,
        cost=sol.cost / eps**2, amplitude=A_x, cost_error=cost_error,
        weak_cost=None if unscaled is None else unscaled.cost / eps**2,
        weak_mean_V_at_cost=V_at_cost,
        weak_amplitude_at_cost=A_at_cost, weak_control=weak_ctrl, weak_P2=weak_P2,
        P2=float(x @ space.P @ x),
        kkt_residual=res, mu=mu, nu=nu, amplitude_active=active, error_estimate=estimate,
        lam=lam, eps=eps,
        dimension=space.n, iterations=nit, evaluations=evaluations,
        curvature_solves=curvature, rejected=rejected,
        rounds=rounds, seconds=time.process_time() - c0, success=success, message=message,
        started_from=started, guess_mean_V_at_cost=V_guess, solution=sol)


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


def _multiple_state(space, x, lam, eps, options):
    """``(sigma, state)``: the periodic state of the largest multiple ``sigma`` of the gait
    x in :data:`START_FRACTIONS` that has one (module docstring, Start); the last error
    where none has."""
    for sigma in START_FRACTIONS:
        try:
            return sigma, periodic_state(space.control(sigma * x), lam, eps, **options)
        except FullModelError as exc:
            error = exc
    raise error


def _guess_state(space, guess, lam, eps, options):
    """``(x, sigma, state)``: the guess's coordinates x and the periodic state of ``sigma x``
    at eps.  For a FullModelGait with its solution (at its own eps), ``sigma = guess.eps /
    eps``: the model sees the same drive, so the solution is that state, relabelled
    (:func:`_as_start`) and solved from there on the grid the options ask for; else the
    largest multiple in :data:`START_FRACTIONS` with a state, from zero."""
    gait = guess if isinstance(guess, FullModelGait) else None
    x, _ = space.coordinates(guess if gait is None else gait.control)
    if gait is not None and gait.solution is not None:
        sigma = gait.eps / eps
        return x, sigma, state_near(space.control(sigma * x), lam, eps,
                                    _as_start(gait.solution, 1.0 / sigma), options)
    return (x, *_multiple_state(space, x, lam, eps, options))


def _value_at_cost(sol, cost, eps):
    """``<V>`` of a state near the cost, taken to it to first order (``<V>`` and C are both
    quadratic in a small control): ``<V> cost eps^2 / C``."""
    return sol.mean_V * cost * eps**2 / sol.cost


def _rescale_on(space, x, lam, eps, cost, sigma, sol, options, same_grid):
    """``(sigma, state)`` of the gait x rescaled to the cost on the grid of ``options``, from
    ``sol``, the state of ``sigma x`` (on that grid where ``same_grid``, else re-solved on it
    first)."""
    if not same_grid:
        Nt, mesh = options["grid"]
        if not (sol.grid[0] == Nt and sol.mesh is mesh):
            sol = state_near(space.control(sigma * x), lam, eps, sol, options)
    return _at_cost(space.control(x), lam, eps, cost, sol, options, sigma)


def _at_cost(ctrl, lam, eps, cost, sol, options, sigma=1.0, rel=1e-10):
    """``(sigma, state)`` with the full-model cost of ``sigma * ctrl`` equal to ``cost eps^2``
    to ``rel`` relative, from ``sol``, the state of ``sigma * ctrl`` for the given sigma.

    The cost is smooth and increasing in sigma but far from ``sigma^2`` beyond the breakdown
    amplitude, where a secant on the cost itself jumps out of the density range.  So: a secant
    on ``log C`` against ``log sigma`` through the last two points (exact for a power law),
    kept inside the bracket of the sigmas seen on either side (the geometric mean where it
    would leave it; the first step at most a factor e), each solve from the last state
    (:func:`_as_start`); SolverError if 40 solves do not reach the cost."""
    target = cost * eps**2
    lo = hi = prev = None                 # (log sigma, log ratio): below, above, last
    x = float(np.log(sigma))
    for _ in range(40):
        r = float(np.log(sol.cost / target))
        if abs(r) <= rel:
            return float(np.exp(x)), sol
        if r < 0:
            lo = (x, r)
        else:
            hi = (x, r)
        if prev is None:
            new = x - float(np.clip(r / 2, -1.0, 1.0))      # C ~ sigma^2, at most a factor e
        else:
            new = x - r * (x - prev[0]) / (r - prev[1])
        if lo is not None and hi is not None and not lo[0] < new < hi[0]:
            new = 0.5 * (lo[0] + hi[0])
        prev, x = (x, r), float(new)
        sol = periodic_state(_scaled(ctrl, float(np.exp(x))), lam, eps,
                             start=_as_start(sol, np.exp(prev[0] - x)), **options)
    raise SolverError(f"the rescaled weak optimum did not reach the cost {cost:g} eps^2 in 40 "
                      f"solves (sigma = {np.exp(x):.6g}, C/eps^2 = {sol.cost / eps**2:.6g})")


def _as_start(sol, ratio):
    """The state ``sol`` of a control c at eps as the start of a solve of ``c / ratio`` at
    eps: the model sees only eps times the control, so it is the state of ``c / ratio`` at
    ``ratio eps`` (the solve scales it to eps to first order and continues in eps from there
    where Newton's method needs it), with no resolution levels of its own (the solve picks
    its level afresh)."""
    if not isinstance(sol, FullModelSolution):
        return sol
    return dataclasses.replace(sol, eps=sol.eps * ratio, levels=())


def _scaled(ctrl, sigma):
    if isinstance(ctrl, Control):
        return ctrl.scaled(sigma)
    return type(ctrl)(ctrl.disc, ctrl.lam, ctrl.omega, sigma * ctrl.coefs)


def _solver_options(options):
    """The periodic_state options other than the grid and the start."""
    return {k: v for k, v in options.items() if k not in ("grid", "start")}
