"""The full model's optimum (gaitsearch.full_model.optimize, on the spectral-element periodic
state of gaitsearch.full_model.periodic) in the edge-resolving space (a SegmentBasis) and in a
Fourier basis.

References: central finite differences of the full model itself (no adjoint, no weak forms)
for the gradients and for the first-order optimality of the result; the continuum optimum
(gaitsearch.continuum_optimum) for the start; the weak problem for the eps -> 0 limit; scipy's
brentq for the rescaling to the cost.
"""
import math
import sys

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.full_model import continuum_basis, optimize
from gaitsearch.full_model import periodic as fm
from gaitsearch.full_model.control_space import ControlSpace
from gaitsearch.full_model.periodic_adjoint import gradient

LAM = 1e3
#: a coarse grid for speed (the gradient is the exact derivative of the discrete model on any
#: grid, so the checks hold on it as on the default one)
GRID = (13, 8)


@pytest.fixture(scope="module")
def space():
    return ControlSpace(continuum_basis(LAM), LAM)


def _values(space, x, eps):
    s = fm.periodic_state(space.control(x), LAM, eps, grid=GRID, newton_tol=1e-13)
    return np.array([s.mean_V, s.cost])


def test_segment_gradient_matches_finite_differences(space):
    """The adjoint gradient of a SegmentControl, pulled back to the whitened coordinates,
    against central differences of <V> and C along random directions (h = 1e-5 of |x|): both
    agree to 1e-7 relative to |grad| |d|, which a wrong synthesis of the control data (a sign
    of an imaginary part, a missing term of S') misses by orders of magnitude."""
    g = gs.continuum_optimum(LAM)
    x, _ = space.coordinates(g.control)
    eps = 1.0
    S = gradient(space.control(x), LAM, eps, grid=GRID)
    gV, gC = space.pullback(S.grad_V), space.pullback(S.grad_cost)
    rng = np.random.default_rng(3)
    h = 1e-5
    for _ in range(3):
        d = rng.standard_normal(x.size)
        d /= np.linalg.norm(d)
        fd = (_values(space, x + h * d, eps) - _values(space, x - h * d, eps)) / (2 * h)
        for got, ref, grad in ((gV @ d, fd[0], gV), (gC @ d, fd[1], gC)):
            assert abs(got - ref) <= 1e-7 * np.linalg.norm(grad), (got, ref)


def test_curvature_products_match_second_differences(space):
    """The optimiser's Hessian products (forward differences of the adjoint gradients,
    Problem.curvature) at lambda = 1e3, eps = 1: along random directions d, ``d . H_V d`` and
    ``d . H_C d`` against the second central differences of <V> and C themselves (the model's
    values, no adjoint; h = 1e-3 of |x|, error O(h^2)) to 1e-5 of |H d| (measured 1.5e-7);
    and ``q . H p = p . H q`` (a Hessian is symmetric; a product at a stale point or a wrong
    pull-back is not)."""
    from gaitsearch.full_model.sqp import Problem

    eps = 1.0
    x, _ = space.coordinates(gs.continuum_optimum(LAM).control)
    prob = Problem(space, LAM, eps, dict(grid=GRID, newton_tol=1e-13))
    rng = np.random.default_rng(7)
    d, q = (v / np.linalg.norm(v) for v in rng.standard_normal((2, x.size)))
    h = 1e-3 * np.linalg.norm(x)
    second = (_values(space, x + h * d, eps) - 2 * _values(space, x, eps)
              + _values(space, x - h * d, eps)) / h**2
    Hd, Hq = prob.curvature(x, d), prob.curvature(x, q)
    for k in (0, 1):
        assert abs(d @ Hd[k] - second[k]) <= 1e-5 * np.linalg.norm(Hd[k]), (d @ Hd[k], second)
        assert abs(q @ Hd[k] - d @ Hq[k]) <= 1e-5 * np.linalg.norm(Hd[k])


def test_curvature_products_are_the_weak_hessians_at_small_eps(space):
    """As eps -> 0, <V> and C are eps^2 times the weak forms P2 and C2 (eqs. (23), (27)), so the
    products of Problem.curvature divided by eps^2 are ``2 P d`` and ``2 C d`` of the weak
    problem's spectral-element forms (ControlSpace), to O(eps^2): within 2e-4 at eps = 1e-2
    (measured 1.8e-5 and 8e-7)."""
    from gaitsearch.full_model.sqp import Problem

    eps = 1e-2
    x, _ = space.coordinates(gs.continuum_optimum(LAM).control)
    prob = Problem(space, LAM, eps, dict(grid=GRID))
    d = np.random.default_rng(8).standard_normal(x.size)
    d /= np.linalg.norm(d)
    HV, HC = (v / eps**2 for v in prob.curvature(x, d))
    for got, ref in ((HV, 2 * space.P @ d), (HC, 2 * space.C @ d)):
        assert np.linalg.norm(got - ref) <= 2e-4 * np.linalg.norm(ref)


def test_start_is_the_continuum_optimum(space):
    """The space of continuum_basis contains the continuum optimum: its coordinates give back
    its P2 (eq. (27)) and amplitude exactly, and nothing is left out by the projection."""
    g = gs.continuum_optimum(LAM)
    x, residual = space.coordinates(g.control)
    assert residual < 1e-12
    assert x @ space.P @ x == pytest.approx(g.P2_discrete, rel=1e-11)
    assert x @ space.A @ x == pytest.approx(g.amplitude, rel=1e-11)
    assert space.n > 150                   # hundreds of coordinates (measured 190 at 1e3)


def test_segment_optimum_at_finite_amplitude(space):
    """At lambda = 1e3, eps = 1: the optimum over the SegmentBasis holds the full-model cost and
    the amplitude to 1e-6, is a KKT point (residual < 1e-6, amplitude multiplier >= 0), beats
    the continuum optimum rescaled to the same cost (whose amplitude is inside the bound, so
    it is a feasible competitor), and is first-order optimal by an independent check: along
    random directions tangent to both constraints the central difference of <V> (the model's
    own values, no adjoint) is below 1e-4 of |grad <V>|."""
    eps = 1.0
    g = optimize(space.basis, LAM, eps, grid=GRID)
    assert g.success, g.message
    assert g.dimension == space.n and g.error_estimate is None      # a given grid
    assert abs(g.cost - 0.5) < 1e-6 and g.amplitude <= 1 + 1e-6
    assert g.kkt_residual < 1e-6 and g.nu >= 0 and g.amplitude_active
    assert g.weak_P2 == pytest.approx(gs.continuum_optimum(LAM).P2, rel=1e-12)
    assert g.weak_amplitude_at_cost < 1 and g.gain > 1.0
    x = g.x
    S = gradient(space.control(x), LAM, eps, grid=GRID)
    gV, gC = space.pullback(S.grad_V), space.pullback(S.grad_cost)
    B = np.stack([gC, 2 * space.A @ x], axis=1)
    Qb, _ = np.linalg.qr(B)
    rng = np.random.default_rng(5)
    h = 1e-4
    for _ in range(3):
        d = rng.standard_normal(x.size)
        d -= Qb @ (Qb.T @ d)
        d /= np.linalg.norm(d)
        fd = (_values(space, x + h * d, eps)[0] - _values(space, x - h * d, eps)[0]) / (2 * h)
        assert abs(fd) < 1e-4 * np.linalg.norm(gV), fd


def test_segment_optimum_small_eps_is_the_weak_optimum(space):
    """At eps = 0.05 the full problem is the weak one to O(eps^2): on the default resolution
    the optimum is within 2e-3 of the rescaled continuum optimum (gain 1 to that order) and
    its P2 within 1e-3 of P2*.  Its error estimate is within the tolerance and bounds the
    distance of its <V> and cost to a solve of the same gait at tol = 1e-10."""
    eps = 0.05
    g = optimize(space.basis, LAM, eps)
    assert g.success, g.message
    assert 1.0 <= g.gain < 1 + 2e-3
    assert g.P2 == pytest.approx(g.weak_P2, rel=1e-3)
    assert 0 < g.error_estimate <= 1e-4
    fine = fm.periodic_state(g.control, LAM, eps, tol=1e-10)
    assert abs(g.mean_V / fine.mean_V - 1) <= g.error_estimate
    assert abs(g.cost * eps**2 / fine.cost - 1) <= g.error_estimate


def test_fourier_optimum_and_its_resolution():
    """At eps = 1 the full-model optimum of Basis(L=1) at lam = 100 holds its constraints to
    1e-6, is a KKT point and beats the weak optimum rescaled to the same full-model cost; its
    grid is the level a tol-driven solve of the optimum itself needs (module docstring,
    Grid), and its <V> that solve's to the tolerance.  At eps = 0.05 it is the weak optimum
    (gain 1 to the O(eps^2) correction)."""
    basis, lam = gs.Basis(L=1), 100.0
    g = optimize(basis, lam, 1.0)
    assert g.success and abs(g.cost - 0.5) < 1e-6 and g.amplitude <= 1 + 1e-6
    assert g.kkt_residual < 1e-6 and g.nu >= 0
    assert g.gain > 1.03, g
    check = fm.periodic_state(g.control, lam, 1.0)
    assert check.grid[0] <= g.solution.grid[0] and check.mesh.p <= g.solution.mesh.p
    assert g.mean_V == pytest.approx(check.mean_V, rel=1e-4)
    small = optimize(basis, lam, 0.05)
    assert 1.0 <= small.gain < 1 + 1e-3, small


def test_rescaling_to_the_cost_beyond_breakdown(monkeypatch):
    """The weak optimum rescaled to the full-model cost: with a cost that is sigma^2 at small
    sigma and 260 times the target at sigma = 1 (C = 0.002 sigma^2 + sigma^12 in units of the
    target, the shape measured for Basis(L=8) at lambda = 1e6, eps = 2), the root is found in
    at most 12 solves, never beyond sigma = 1, and equals to 1e-8 the root of the same
    function by scipy's brentq (an independent root finder)."""
    from scipy.optimize import brentq

    optimize_module = sys.modules["gaitsearch.full_model.optimize"]
    target, eps = 0.5, 2.0
    cost_of = lambda sigma: target * eps**2 * (0.002 * sigma**2 + 260 * sigma**12)  # noqa: E731
    calls = []

    class State:
        def __init__(self, sigma):
            self.cost = cost_of(sigma)

    def fake_state(ctrl, lam, eps_, **options):
        sigma = float(ctrl.coeffs[0])
        calls.append(sigma)
        return State(sigma)

    monkeypatch.setattr(optimize_module, "periodic_state", fake_state)
    ctrl = gs.Control(gs.Basis(L=1), np.eye(8)[0])
    sigma, state = optimize_module._at_cost(ctrl, 0.0, eps, target, State(1.0), {})
    reference = brentq(lambda s: cost_of(s) / (target * eps**2) - 1, 1e-3, 1.0, xtol=1e-14)
    assert abs(sigma - reference) < 1e-8 * reference and abs(state.cost - cost_of(sigma)) == 0
    assert len(calls) <= 12 and max(calls) < 1.0, calls


def test_optimiser_rejects_points_that_leave_the_density_range():
    """A trial point whose density leaves its range gets no value (the optimiser's objective
    and constraint take REJECTED_MERIT, so the trust region shrinks), is counted and never
    raises; the optimiser run with a density range barely wider than the start's stays in it
    and returns finite values only."""
    from gaitsearch.full_model.sqp import Problem

    basis, lam, eps, grid = gs.Basis(L=1), 100.0, 3.0, (25, 8)
    weak = gs.optimize(basis, lam).control
    start = fm.periodic_state(weak, lam, eps, grid=grid)
    opts = dict(grid=grid, rho_floor=0.98 * start.rho_min, rho_ceiling=1.01 * start.rho_max)
    prob = Problem(ControlSpace(basis, lam), lam, eps, opts)
    assert prob.at(weak.coeffs.copy())[0] == start.mean_V
    strong = 1.2 * weak.coeffs
    assert prob.at(strong) is None and prob.rejected == 1
    g = optimize(basis, lam, eps, cost=0.9, **opts)
    assert g.success and abs(g.cost - 0.9) < 1e-6
    assert all(math.isfinite(x) for x in (g.mean_V, g.cost, g.amplitude))
    assert opts["rho_floor"] < g.solution.rho_min and g.solution.rho_max < opts["rho_ceiling"]


def test_start_without_periodic_state_is_rescaled_from_a_fraction():
    """A weak optimum whose own periodic state leaves the density range (here: rho_floor just
    above its density's minimum at eps = 3) while the gait rescaled to a lower cost stays in
    it: the rescaling starts from half of it, the result holds the cost and is a KKT point at
    least as fast as the rescaled gait, and the unscaled values are None."""
    basis, lam, eps, grid = gs.Basis(L=1), 100.0, 3.0, (25, 8)
    weak = gs.optimize(basis, lam).control
    full = fm.periodic_state(weak, lam, eps, grid=grid)
    half = fm.periodic_state(weak.scaled(0.5), lam, eps, grid=grid)
    floor = 0.5 * (full.rho_min + half.rho_min)
    with pytest.raises(gs.full_model.DensityCollapseError):
        fm.periodic_state(weak, lam, eps, grid=grid, rho_floor=floor)
    g = optimize(basis, lam, eps, cost=0.1, grid=grid, rho_floor=floor)
    assert g.success, g.message
    assert abs(g.cost - 0.1) < 1e-6 and g.amplitude <= 1 + 1e-6
    assert g.weak_mean_V is None and g.weak_cost is None
    assert g.weak_mean_V_at_cost is not None and g.gain >= 1.0
    assert g.solution.rho_min > floor


def test_optimiser_rejects_a_trial_point_without_periodic_state():
    """A trial point where Newton's method fails (here forced by max_iterations = 1) gets no
    value, is counted, and has no gradient."""
    from gaitsearch.full_model.sqp import Problem, RejectedIterate

    basis, lam = gs.Basis(L=1), 10.0
    prob = Problem(ControlSpace(basis, lam), lam, 1.0, dict(grid=(25, 8), max_iterations=1))
    c = gs.optimize(basis, lam).control.coeffs.copy()
    assert prob.at(c) is None and prob.rejected == 1
    with pytest.raises(RejectedIterate, match="Newton"):
        prob.gradients(c)


def test_the_first_solve_starts_from_a_nearby_state_or_from_zero(monkeypatch):
    """The first point of a Problem is solved from the state of a nearby control (here 0.9 of
    it), in fewer Newton iterations than from zero and to the same values (Newton's
    tolerance); where Newton's method does not reach it from that state (forced), it is solved
    from zero instead, and the point is accepted."""
    from gaitsearch.full_model import sqp
    from gaitsearch.full_model.errors import SolverError

    basis, lam, eps, grid = gs.Basis(L=1), 10.0, 1.0, (25, 8)
    c = gs.optimize(basis, lam).control.coeffs.copy()
    space = ControlSpace(basis, lam)
    near = fm.periodic_state(space.control(0.9 * c), lam, eps, grid=grid)
    cold = fm.periodic_state(space.control(c), lam, eps, grid=grid)
    prob = sqp.Problem(space, lam, eps, dict(grid=grid), start=near)
    warm = prob.solution(c)
    assert warm.iterations < cold.iterations
    assert warm.mean_V == pytest.approx(cold.mean_V, rel=1e-10)
    assert warm.cost == pytest.approx(cold.cost, rel=1e-10)
    real = sqp.periodic_state

    def refuse_the_start(ctrl, lam_, eps_, start=None, **kw):
        if start is near:
            raise SolverError("forced")
        return real(ctrl, lam_, eps_, start=start, **kw)

    monkeypatch.setattr(sqp, "periodic_state", refuse_the_start)
    prob = sqp.Problem(space, lam, eps, dict(grid=grid), start=near)
    assert prob.at(c)[0] == pytest.approx(cold.mean_V, rel=1e-10) and prob.rejected == 0


def test_optimize_errors():
    with pytest.raises(TypeError, match="Basis or SegmentBasis"):
        optimize("L=8", 1e3, 1.0)
    with pytest.raises(TypeError, match="finite-volume"):
        optimize(gs.Basis(L=1), 1e3, 1.0, cells=64)
    with pytest.raises(TypeError, match="unknown option 'method'"):
        optimize(gs.Basis(L=1), 1e3, 1.0, method="tangent")


def test_as_start_relabels_a_state_as_that_of_the_rescaled_control(space):
    """The model sees only eps times the control (eq. (12) is driven by ``eps s1`` and ``eps
    u1``), so the state of c at eps is the state of ``c / 2`` at ``2 eps``: the relabelled state
    (_as_start) has that eps and no levels of its own, a solve of ``c / 2`` at ``2 eps`` started
    from it takes at most one Newton iteration, and its <V> and cost equal those of the same
    problem solved from zero (no start, continuation in eps) to 1e-10.  As the start of ``c /
    2`` at eps itself (the use of the rescaling to the cost) it gives the state that a solve
    from zero gives, in fewer Newton iterations."""
    optimize_module = sys.modules["gaitsearch.full_model.optimize"]
    x, _ = space.coordinates(gs.continuum_optimum(LAM).control)
    eps = 1.0
    sol = fm.periodic_state(space.control(x), LAM, eps, grid=GRID)
    st = optimize_module._as_start(sol, 2.0)
    assert st.eps == 2 * eps and st.levels == () and sol.eps == eps
    assert st.mean_V == sol.mean_V and np.array_equal(st.deviation, sol.deviation)
    half = space.control(0.5 * x)
    warm = fm.periodic_state(half, LAM, 2 * eps, grid=GRID, start=st)
    cold = fm.periodic_state(half, LAM, 2 * eps, grid=GRID)
    assert warm.iterations <= 1 < cold.iterations
    for a, b in ((warm, cold), (warm, sol)):
        assert a.mean_V == pytest.approx(b.mean_V, rel=1e-10)
        assert a.cost == pytest.approx(b.cost, rel=1e-10)
    warm = fm.periodic_state(half, LAM, eps, grid=GRID, start=st)
    cold = fm.periodic_state(half, LAM, eps, grid=GRID)
    assert warm.iterations < cold.iterations
    assert warm.mean_V == pytest.approx(cold.mean_V, rel=1e-10)
    assert optimize_module._as_start(space, 2.0) is space         # not a solution: as it is


def test_continuation_from_the_optimum_at_a_neighbouring_eps(space):
    """Along an eps ladder (lambda = 1e3, eps 0.7 -> 1 on a fixed grid) the optimum at 0.7,
    passed as ``guess``, rescaled to the cost at eps = 1 is faster there than the rescaled
    continuum optimum, so the run starts from it; it reaches the optimum that the run from
    the weak start reaches (<V> to 1e-9, the same KKT conditions), in fewer SQP iterations,
    and carries the same weak comparison (the rescaled continuum optimum on the same grid)."""
    g07 = optimize(space.basis, LAM, 0.7, grid=GRID)
    weak = optimize(space.basis, LAM, 1.0, grid=GRID)
    cont = optimize(space.basis, LAM, 1.0, grid=GRID, guess=g07)
    assert g07.success and weak.success and cont.success, (weak.message, cont.message)
    assert weak.started_from == "weak" and weak.guess_mean_V_at_cost is None
    assert cont.started_from == "guess"
    assert cont.guess_mean_V_at_cost > cont.weak_mean_V_at_cost
    assert cont.weak_mean_V_at_cost == pytest.approx(weak.weak_mean_V_at_cost, rel=1e-9)
    assert cont.mean_V == pytest.approx(weak.mean_V, rel=1e-9)
    assert abs(cont.cost - 0.5) < 1e-6 and cont.amplitude <= 1 + 1e-6
    assert cont.kkt_residual < 1e-6 and cont.nu >= 0
    assert cont.iterations < weak.iterations, (cont.iterations, weak.iterations)


def test_a_guess_slower_than_the_weak_start_is_not_used(space):
    """A guess slower at the cost than the rescaled weak optimum (here the continuum optimum
    mirrored in y through its Fourier projection: it crawls the other way, <V> < 0) is not the
    start; the run is the one without a guess (the same <V>, iterations and comparison) and
    the message says why."""
    from gaitsearch.weak.segment.control import SegmentControl

    ctrl = gs.continuum_optimum(LAM).control
    mirrored = SegmentControl.from_control(ctrl.to_control(16).reflected(), ctrl.disc.dnodes,
                                           ctrl.disc.p, LAM)
    plain = optimize(space.basis, LAM, 1.0, grid=GRID)
    g = optimize(space.basis, LAM, 1.0, grid=GRID, guess=mirrored)
    assert g.started_from == "weak" and g.guess_mean_V_at_cost < 0 < g.mean_V
    assert "guess not used (below the rescaled weak optimum)" in g.message
    assert g.mean_V == plain.mean_V and g.iterations == plain.iterations
    assert g.weak_mean_V_at_cost == plain.weak_mean_V_at_cost


def test_a_guess_starts_the_run_where_the_weak_optimum_has_no_state(space, monkeypatch):
    """Where no fraction of the weak optimum has a periodic state (forced here), a guess (the
    optimum at eps = 0.7) still starts the run at eps = 1: it reaches the optimum that the
    weak start reaches (<V> to 1e-9), with no equal-cost comparison (None, and the message
    says why); without a guess that failure is the call's error."""
    from gaitsearch.full_model.errors import SolverError

    optimize_module = sys.modules["gaitsearch.full_model.optimize"]
    g07 = optimize(space.basis, LAM, 0.7, grid=GRID)
    weak = optimize(space.basis, LAM, 1.0, grid=GRID)

    def no_state(*args, **kwargs):
        raise SolverError("forced")

    monkeypatch.setattr(optimize_module, "_multiple_state", no_state)
    g = optimize(space.basis, LAM, 1.0, grid=GRID, guess=g07)
    assert g.started_from == "guess" and g.weak_mean_V_at_cost is None and g.gain is None
    assert "no equal-cost comparison" in g.message and "forced" in g.message
    assert g.mean_V == pytest.approx(weak.mean_V, rel=1e-9)
    assert g.kkt_residual < 1e-6 and abs(g.cost - 0.5) < 1e-6
    with pytest.raises(SolverError, match="forced"):
        optimize(space.basis, LAM, 1.0, grid=GRID)
