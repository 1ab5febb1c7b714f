"""The discrete adjoint of the full model's periodic state (gaitsearch.full_model.adjoint).

References: dense linear algebra (the transposed Newton-matrix solve), the tangent-linear model
(kernels.tangent_period, the slow route; the adjoint must be its exact transpose, so the two
agree to round-off), and central finite differences of the periodic state itself."""
import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model import adjoint, adjoint_kernels, kernels
from gaitsearch.full_model.semidiscrete import ESDIRK4_A, SDIRK4_A, SemiDiscretisation
from gaitsearch.full_model.sensitivity import _direction_data

GRID = (32, 48)
EPS = 0.7


def random_control(seed, L=2, K=1, scale=0.3):
    basis = gs.Basis(L=L, K=K)
    return gs.Control(basis, scale * np.random.default_rng(seed).standard_normal(basis.size))


def test_transposed_newton_solve_matches_dense():
    """``M^{-T} g`` for ``M = I - a (T + b c^T)`` (the Newton matrix of one stage) against
    numpy's dense solve of the assembled transpose."""
    ctrl = random_control(3)
    sd = SemiDiscretisation(ctrl, 50.0, EPS, fm.graded(40, 0.1, 5.0))
    rng = np.random.default_rng(4)
    v = 0.3 * rng.standard_normal(sd.Ny)
    ds, _ = sd.control_data(0.013)
    N, a = sd.Ny, 0.02
    lo, di, up, b, c, cp, im, y2, yt, x = (np.zeros(N) for _ in range(10))
    kernels.jacobian(v, ds, sd.lam, sd.hc, sd.dc, lo, di, up, b, c)
    kernels.factor_newton_matrix(lo, di, up, b, c, a, cp, im, y2)
    adjoint_kernels._thomas_transpose(lo, a, cp, im, c, yt)
    den = 1.0 - a * (b @ yt)
    g = rng.standard_normal(N)
    adjoint_kernels.transpose_solve(lo, b, a, cp, im, yt, den, g, x)
    M = np.eye(N) - a * sd.jac(0.013, 1.0 + v).toarray()
    np.testing.assert_allclose(x, np.linalg.solve(M.T, g), rtol=0, atol=1e-12 * np.abs(x).max())


@pytest.mark.parametrize("tableau", [ESDIRK4_A, SDIRK4_A], ids=["ESDIRK4", "SDIRK4"])
@pytest.mark.parametrize("lam", [0.0, 100.0])
def test_one_period_adjoint_is_the_transpose_of_the_tangent(lam, tableau):
    """The duality identity of one period from a non-periodic start v_0, without the
    periodicity, for both steppers (ESDIRK4's explicit first stage included): for tangents X_n
    (directions e_p) and any terminal adjoint mu,
    ``mu . X_Nt[p] + dG_V[p] = lbar_0 . X_0[p] + grad_V[p]`` with dG_V the tangent of the period
    mean of V.  The two routes integrate the same steps (the tangent kernel refactors its
    Newton matrices, so its stage values differ at the Newton tolerance, 1e-12)."""
    ctrl = random_control(7)
    sd = SemiDiscretisation(ctrl, lam, EPS, 40)
    rng = np.random.default_rng(8)
    v0 = 0.05 * rng.standard_normal(sd.Ny)
    v0 -= sd.mass(v0)                                        # mass 1, as the solver's states
    Nt, P, N = GRID[0], ctrl.basis.size, sd.Ny
    X0 = rng.standard_normal((P, N))
    X, r = X0.copy(), v0.copy()
    dV, dmech, dchem = np.empty((Nt, P)), np.zeros(P), np.zeros(P)
    status = kernels.tangent_period(
        r, X, Nt, sd.period, sd.omega, sd.dsc, sd.dss, sd.uc, sd.us,
        *_direction_data(ctrl, lam, EPS, sd.grid), sd.lam, sd.hc, sd.dc, tableau, 1e-14, 50,
        dV, dmech, dchem)
    assert status == kernels.OK
    orbit = adjoint._Recorded(sd, Nt, v0, newton_tol=1e-14, newton_maxit=50, tableau=tableau)
    mu = rng.standard_normal((2, N))
    lbar, H = orbit.sweep(mu)
    grad = adjoint.coefficient_gradient(ctrl, sd, H)
    lhs_V = X @ mu[0] + dV.mean(axis=0)
    lhs_C = X @ mu[1] + (dmech + dchem) / Nt
    np.testing.assert_allclose(lhs_V, X0 @ lbar[0] + grad[0], rtol=0,
                               atol=1e-11 * np.abs(lhs_V).max())
    np.testing.assert_allclose(lhs_C, X0 @ lbar[1] + grad[1], rtol=0,
                               atol=1e-11 * np.abs(lhs_C).max())


@pytest.mark.parametrize("lam", [0.0, 10.0, 100.0, 1e4])
def test_adjoint_gradient_matches_the_tangent_linear_gradient(lam):
    """Both periodicity iterations to 1e-13 (at lam = 10 the slowest, the tangents' 19
    periods): the gradients agree to round-off (measured 4e-14 to 8e-13 of the largest
    component; asserted 1e-10).  With the finite-difference test below this also checks the
    tangent route."""
    ctrl = random_control(31)
    opts = dict(grid=GRID, tol=1e-13)
    A = fm.gradient(ctrl, lam, EPS, adjoint_tol=1e-13, **opts)
    T = fm.gradient(ctrl, lam, EPS, method="tangent", tangent_tol=1e-13, **opts)
    for a, t in ((A.grad_V, T.grad_V), (A.grad_cost, T.grad_cost)):
        np.testing.assert_allclose(a, t, rtol=0, atol=1e-10 * np.abs(t).max())
    assert A.solution.mean_V == T.solution.mean_V


@pytest.mark.parametrize("lam", [0.0, 100.0, 1e4])
def test_adjoint_gradient_matches_finite_differences(lam):
    """Against central differences of the periodic state (step 1e-6: truncation ~1e-12,
    round-off ~1e-15 / 1e-6; periodic states to tol 1e-13), on a graded grid at lam > 0:
    agreement to 1e-6 of the largest component (measured 5e-10 to 9e-9)."""
    ctrl = random_control(5)
    cells = 48 if lam == 0 else fm.graded(48, 0.15, 1 / 0.3)
    opts, h = dict(grid=(GRID[0], cells), tol=1e-13), 1e-6
    S = fm.gradient(ctrl, lam, EPS, **opts)
    n = ctrl.basis.size
    fdV, fdC = np.empty(n), np.empty(n)
    for p in range(n):
        e = np.zeros(n)
        e[p] = h
        sp, sm = (fm.periodic_state(gs.Control(ctrl.basis, ctrl.coeffs + sgn * e), lam, EPS,
                                    **opts) for sgn in (1, -1))
        fdV[p] = (sp.mean_V - sm.mean_V) / (2 * h)
        fdC[p] = (sp.cost - sm.cost) / (2 * h)
    np.testing.assert_allclose(S.grad_V, fdV, rtol=0, atol=1e-6 * np.abs(fdV).max())
    np.testing.assert_allclose(S.grad_cost, fdC, rtol=0, atol=1e-6 * np.abs(fdC).max())


def test_adjoint_gradient_with_two_harmonics_and_graded_cells():
    """K = 2 (two time harmonics in the accumulators) on graded cells, lam = 1e3: the adjoint
    against the tangent-linear gradient to round-off (measured 1e-13, 5e-13; asserted 1e-10)."""
    ctrl = random_control(11, L=1, K=2)
    opts = dict(grid=(32, fm.graded(48, 0.15, 1 / 0.3)), tol=1e-13)
    A = fm.gradient(ctrl, 1e3, EPS, adjoint_tol=1e-13, **opts)
    T = fm.gradient(ctrl, 1e3, EPS, method="tangent", tangent_tol=1e-13, **opts)
    for a, t in ((A.grad_V, T.grad_V), (A.grad_cost, T.grad_cost)):
        np.testing.assert_allclose(a, t, rtol=0, atol=1e-10 * np.abs(t).max())


@pytest.mark.parametrize("L,lam", [(1, 1e4), (4, 1e6)])
def test_default_steps_need_no_substeps_at_large_amplitude(L, lam):
    """The gradients follow fixed steps, so the default grid's steps must not need substeps
    where the optimiser works (eps up to ~2): ESDIRK4's first implicit stage needs up to 36
    simplified-Newton iterations there on the default 21-23 steps (semidiscrete.NEWTON_MAXIT =
    50; with a limit of 25 both cases take substeps and the gradient refuses them).  (At
    eps = 2 the default route adds steps for the density's log range, from a first solve on
    these steps.)"""
    ctrl = gs.optimize(gs.Basis(L=L), lam).control
    grid = fm.default_grid(ctrl, lam)
    assert fm.periodic_state(ctrl, lam, 2.0, grid=grid).max_substeps == 1
    assert fm.gradient(ctrl, lam, 2.0, grid=grid).grad_V.shape == (ctrl.basis.size,)


def test_gradient_errors():
    ctrl = random_control(1)
    with pytest.raises(ValueError, match="method must be"):
        fm.gradient(ctrl, 1.0, EPS, grid=GRID, method="reverse")
    with pytest.raises(ValueError, match="adjoint_tol"):
        fm.gradient(ctrl, 1.0, EPS, grid=GRID, adjoint_tol=-1.0)
    with pytest.raises(fm.PeriodicStateError, match="max_adjoint_periods"):
        fm.gradient(ctrl, 10.0, EPS, grid=GRID, adjoint_tol=1e-13, max_adjoint_periods=1)


# --------------------------------------------------------------------------------------------
def test_weak_limit_default_grid_follows_the_amplitude():
    """weak_limit on its default grid uses the steps periodic_state takes at that eps (the
    density's log range at eps = 8 is about 3.4 for the ansatz optimum at lambda = 0, where the
    small-amplitude 22 steps are not enough), the same grid for +eps and -eps.  Equal up to the
    periodicity tolerance (periodic_state's second solve starts from the first's state;
    measured 1.6e-10)."""
    ctrl = gs.optimize(gs.Basis(), 0.0).control
    eps = 8.0
    plus, minus = (fm.periodic_state(c, 0.0, eps) for c in (ctrl, ctrl.scaled(-1.0)))
    assert min(plus.grid[0], minus.grid[0]) > fm.default_grid(ctrl, 0.0)[0]
    grid = (max(plus.grid[0], minus.grid[0]), plus.cells)
    expected = sum(fm.mean_velocity(c, 0.0, eps, grid=grid)
                   for c in (ctrl, ctrl.scaled(-1.0))) / (2 * eps**2)
    assert fm.weak_limit(ctrl, 0.0, eps=eps) == pytest.approx(expected, rel=1e-8)
