"""The spectral-element full model (gaitsearch.full_model.periodic): its building blocks, its
exponential convergence in the degree and the time points, its agreement with the independent
Chebyshev-collocation reference (tests/full_model_reference.py), its error estimate, the weak
limit, and its adjoint gradients against finite differences."""
import math

import numpy as np
import pytest

import full_model_reference as ref
import gaitsearch as gs
from gaitsearch.full_model import periodic as P
from gaitsearch.full_model.elements import half_mesh, lgl, mesh_for, uniform_mesh
from gaitsearch.full_model.newton import SpaceTime
from gaitsearch.full_model.periodic_adjoint import solution_gradient
from gaitsearch.optimization.certified import optimize
from gaitsearch.weak.segment.control import SegmentControl


@pytest.fixture(scope="module")
def edge():
    return gs.continuum_optimum(1e4).control


@pytest.fixture(scope="module")
def smooth():
    return optimize(gs.Basis(L=4, K=1), 100.0).control


def test_lgl_rule_integrates_and_differentiates_exactly():
    for p in (2, 5, 10):
        x, w, D = lgl(p)
        for k in range(2 * p):
            assert w @ x**k == pytest.approx((1 - (-1) ** (k + 1)) / (k + 1), abs=1e-14)
        for k in range(p + 1):
            np.testing.assert_allclose(D @ x**k, k * x ** max(k - 1, 0) * (k > 0), atol=1e-12)


def test_element_mesh_nodes_weights_and_interpolation():
    m = half_mesh([0.0, 1e-3, 0.05, 0.5], 6)
    assert m.E == 6 and m.N == 36 and m.W.sum() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(m.y[1:], -m.y[1:][::-1], atol=1e-16)       # mirror symmetric
    assert m.node_dist[0, 1] == pytest.approx(1e-3 * (1 + lgl(6)[0][1]) / 2, rel=1e-14)
    f = lambda y: y**4 - 2 * y**2  # noqa: E731         # degree 4 <= 6, equal at both edges
    fine = m.with_degree(9)
    np.testing.assert_allclose(m.interpolate(f(m.y), fine), f(fine.y), atol=1e-13)
    with pytest.raises(ValueError, match="even"):
        uniform_mesh(3, 4)


def test_jacobian_products_and_preconditioner_are_consistent():
    """J x against central differences of R, J^T against J, and the preconditioner's
    transposed solve against the transpose of its solve (lambda = 0: with the mass row;
    lambda = 1e-3: with the solvability row)."""
    basis = gs.Basis(L=2, K=2)
    ctrl = gs.Control(basis, 0.2 * np.random.default_rng(0).standard_normal(basis.size))
    for lam in (0.0, 1e-3, 30.0):
        st = SpaceTime(ctrl, lam, 0.5, uniform_mesh(4, 4), 9)
        rng = np.random.default_rng(1)
        X = 0.05 * rng.standard_normal(st.size)
        x, y = rng.standard_normal(st.size), rng.standard_normal(st.size)
        h = 1e-7
        st.terms(X + h * x, False)
        Rp = st.residual(X + h * x)
        st.terms(X - h * x, False)
        Rm = st.residual(X - h * x)
        st.terms(X)
        jv = st.jvp(x)
        np.testing.assert_allclose(jv, (Rp - Rm) / (2 * h), atol=1e-6 * np.abs(jv).max())
        assert y @ jv == pytest.approx(x @ st.vjp(y), rel=1e-12)
        st.factor()
        assert y @ st.psolve(x) == pytest.approx(x @ st.psolve(y, transposed=True), rel=1e-11)


def test_lambda_zero_keeps_unit_mass_and_matches_the_closed_form():
    """The travelling wave at lambda = 0: mass 1, and <V>/eps^2 = P2 (1 + c eps^2) with
    P2 = 1/(4 pi) (Richardson in eps^2 removes c)."""
    tw = gs.limits.travelling_wave()
    sols = [P.periodic_state(tw, 0.0, e, tol=1e-10) for e in (0.04, 0.02)]
    assert all(s.mass == pytest.approx(1.0, abs=1e-13) for s in sols)
    r = [s.mean_V / s.eps**2 / gs.limits.P2_slow_turnover for s in sols]
    assert (4 * r[1] - r[0]) / 3 == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("which", ["smooth", "edge"])
def test_exponential_convergence_in_degree_and_time_points(which, smooth, edge):
    """The error falls at least tenfold per step of 2 in the degree (and of 4 in the time
    points) down to 1e-10: spectral convergence (measured rates: benchmarks/
    bench_full_model_reference.py)."""
    ctrl, lam = (smooth, 100.0) if which == "smooth" else (edge, 1e4)
    best = P.periodic_state(ctrl, lam, 0.5, grid=(25, 14)).mean_V
    err_p = [abs(P.periodic_state(ctrl, lam, 0.5, grid=(25, p)).mean_V / best - 1)
             for p in (4, 6, 8, 10)]
    err_t = [abs(P.periodic_state(ctrl, lam, 0.5, grid=(Nt, 14)).mean_V / best - 1)
             for Nt in (5, 9, 13)]
    for errs in (err_p, err_t):
        assert all(b < 0.1 * a or b < 1e-11 for a, b in zip(errs, errs[1:])), errs
    assert err_p[-1] < 1e-8 and err_t[-1] < 1e-9


@pytest.mark.parametrize("which", ["smooth", "edge"])
def test_agrees_with_the_independent_reference(which, smooth, edge):
    """Chebyshev collocation in log density with Radau (tests/full_model_reference.py) against
    the Galerkin elements with Fourier time: two discretisations, one <V> and one cost, to
    the reference's own accuracy; the default's error estimate bounds its true error."""
    ctrl, lam, n, rtol = (smooth, 100.0, 20, 1e-10) if which == "smooth" else (edge, 1e4, 12,
                                                                                1e-9)
    want = ref.periodic_state(ctrl, lam, 0.5, n=n, rtol=rtol)
    got = P.periodic_state(ctrl, lam, 0.5, tol=1e-9)
    assert got.mean_V == pytest.approx(want.mean_V, rel=3e-9)
    assert got.cost == pytest.approx(want.cost, rel=3e-9)
    default = P.periodic_state(ctrl, lam, 0.5)
    err = abs(default.mean_V / want.mean_V - 1)
    assert err <= default.error_estimate <= 1e-4
    assert abs(default.cost / want.cost - 1) <= max(default.error_estimate, 3e-9)


def test_edge_layer_gait_tends_to_its_weak_P2(edge):
    r = [P.periodic_state(edge, 1e4, e, tol=1e-9).P2_estimate for e in (0.1, 0.05)]
    assert (4 * r[1] - r[0]) / 3 == pytest.approx(edge.values()["P2"], rel=1e-6)


@pytest.mark.parametrize("lam", [0.0, 1e-3, 10.0, 1e4])
def test_adjoint_gradient_matches_finite_differences(lam):
    basis = gs.Basis(L=2, K=2)
    c = gs.Control(basis, 0.15 * np.random.default_rng(1).standard_normal(basis.size))
    grid = (15, 8)
    S = solution_gradient(P.periodic_state(c, lam, 0.7, grid=grid))
    h = 1e-6
    for p in (0, 7, 13, 20):            # 20: a coefficient of u1
        e = np.zeros(basis.size)
        e[p] = h
        a = P.periodic_state(gs.Control(basis, c.coeffs + e), lam, 0.7, grid=grid)
        b = P.periodic_state(gs.Control(basis, c.coeffs - e), lam, 0.7, grid=grid)
        assert S.grad_V[p] == pytest.approx((a.mean_V - b.mean_V) / (2 * h), rel=1e-6,
                                            abs=1e-8 * np.abs(S.grad_V).max())
        assert S.grad_cost[p] == pytest.approx((a.cost - b.cost) / (2 * h), rel=1e-6,
                                               abs=1e-8 * np.abs(S.grad_cost).max())


def test_adjoint_directional_derivative_of_a_segment_control(edge):
    grid = (13, 8)
    S = solution_gradient(P.periodic_state(edge, 1e4, 0.5, grid=grid))
    rng = np.random.default_rng(2)
    d = SegmentControl(edge.disc, edge.lam, edge.omega,
                       0.1 * np.abs(edge.coefs).max() * rng.standard_normal(edge.coefs.shape))
    h = 1e-5
    vals = [P.periodic_state(SegmentControl(edge.disc, edge.lam, edge.omega,
                                            edge.coefs + s * h * d.coefs), 1e4, 0.5, grid=grid)
            for s in (1, -1)]
    assert S.directional(d, "V") == pytest.approx(
        (vals[0].mean_V - vals[1].mean_V) / (2 * h), rel=1e-7)
    assert S.directional(d, "cost") == pytest.approx(
        (vals[0].cost - vals[1].cost) / (2 * h), rel=1e-5)


def test_large_amplitude_and_bad_input(edge):
    sol = P.periodic_state(edge, 1e4, 2.0, grid=(25, 8))
    assert sol.rho_max > 5 and math.isfinite(sol.mean_V) and sol.mean_V > 0
    with pytest.raises(ValueError, match="odd"):
        P.periodic_state(edge, 1e4, 0.5, grid=(8, 6))
    with pytest.raises(ValueError, match="harmonic"):
        P.periodic_state(gs.Control(gs.Basis(L=1, K=3), np.ones(24)), 0.0, 0.1, grid=(5, 6))
    with pytest.raises(TypeError):
        P.periodic_state("gait", 0.0, 0.1)
    assert math.isfinite(P.mean_velocity(edge, 1e4, 0.1))
    assert mesh_for(edge, 6).E == 2 * (edge.disc.dnodes.size - 1)


def test_tiny_turnover_tends_to_lambda_zero_with_its_derived_limit_and_slope():
    """lambda = 1e-14, 1e-11, 1e-8 (lambda T far below round-off: the bordered solvability
    condition of gaitsearch.full_model.newton fixes the mass) against lambda = 0.  Derived
    limit: the state tends to m r0, r0 the lambda = 0 state (unit mass) and m = <int dy / r0>
    (the solvability condition <int (1/r - 1 + u) dy> = 0 at lambda = 0+); <V> = V0 + lambda
    V1 + O(lambda^2), the slope V1 from the independent reference (tests/full_model_reference.py)
    at lambda = 1e-5 started at the mass m (its own transient of the mass lasts 1/lambda)."""
    tw, eps, grid = gs.limits.travelling_wave(), 0.5, (15, 8)
    s0 = P.periodic_state(tw, 0.0, eps, grid=grid)
    m = float(np.mean((1.0 / s0.rho) @ s0.mesh.W))
    assert m > 1.003                                     # Jensen: m > 1 unless r0 = 1
    r0, r1 = (ref.periodic_state(tw, lam, eps, n=12, rtol=1e-10, mass=m if lam else 1.0)
              for lam in (0.0, 1e-5))
    assert s0.mean_V == pytest.approx(r0.mean_V, rel=1e-10)
    V1 = (r1.mean_V - r0.mean_V) / 1e-5
    for lam in (1e-14, 1e-11, 1e-8):
        sol = P.periodic_state(tw, lam, eps, grid=grid)
        np.testing.assert_allclose(sol.rho, m * s0.rho, rtol=0, atol=1e-15 + 10 * lam)
        assert sol.mass == pytest.approx(m, abs=1e-15 + 10 * lam)
        assert sol.mean_V - s0.mean_V == pytest.approx(lam * V1, rel=1e-3, abs=1e-15)
        assert sol.cost == pytest.approx(s0.cost, rel=1e-14 + 10 * lam)
        assert sol.iterations <= 8


def test_bordered_and_unbordered_systems_agree_where_they_meet():
    """The solvability border (lambda T below newton.BORDER_LAM_T) has the unbordered system's
    solutions: on either side of its threshold the state is the same to Newton's tolerance."""
    from gaitsearch.full_model import newton
    basis = gs.Basis(L=2, K=2)
    ctrl = gs.Control(basis, 0.2 * np.random.default_rng(4).standard_normal(basis.size))
    lam = newton.BORDER_LAM_T * ctrl.omega / (2 * math.pi)
    a, b = (P.periodic_state(ctrl, lam * f, 0.8, grid=(15, 8)) for f in (1 - 1e-9, 1 + 1e-9))
    assert SpaceTime(ctrl, lam * (1 - 1e-9), 0.8, a.mesh, 15).mass
    assert not SpaceTime(ctrl, lam * (1 + 1e-9), 0.8, a.mesh, 15).mass
    assert a.mean_V == pytest.approx(b.mean_V, rel=1e-11)
    assert a.cost == pytest.approx(b.cost, rel=1e-11)
    np.testing.assert_allclose(a.rho, b.rho, rtol=1e-11)


def test_large_amplitude_preconditioner_inverts_the_cyclic_implicit_euler_operator(edge):
    """The sweep preconditioner (gaitsearch.full_model.sweep) against its definition, applied
    with the Jacobian's own block products (galerkin.apply_blocks, not the assembled matrices):
    ``(P x)_n = W (xv_n - xv_{n-1}) / dt + K_n x_n``; its solve inverts P and its transposed
    solve is the transpose.  On a large-amplitude state (eps = 2, density from 0.46 to 8) it
    is what Newton uses, and GMRES needs several times fewer iterations than with the
    time-averaged Jacobian."""
    from gaitsearch.full_model import galerkin, newton
    from gaitsearch.full_model.sweep import PeriodicSweep

    sol = P.periodic_state(edge, 1e4, 2.0, grid=(15, 6))
    st = SpaceTime(edge, 1e4, 2.0, sol.mesh, 15)
    st.terms(st.pack(sol.deviation, sol.V))
    assert st.log_range > newton.SWEEP_LOG_RANGE
    dt = st.period / st.Nt
    sw = PeriodicSweep(st.A, st.b, st.c, st.d, st.index, st.mesh.weights, dt)
    rng = np.random.default_rng(3)
    xv, xV = rng.standard_normal((15, st.N)), rng.standard_normal(15)
    yv, yV = np.empty_like(xv), np.empty_like(xV)
    galerkin.apply_blocks(st.A, st.b, st.c, st.d, st.index, xv, xV, yv, yV)
    yv += st.W[None, :] * (xv - np.roll(xv, 1, axis=0)) / dt
    gv, gV = sw.solve(yv, yV)
    np.testing.assert_allclose(gv, xv, atol=1e-9 * np.abs(xv).max())
    np.testing.assert_allclose(gV, xV, atol=1e-9 * np.abs(xV).max())
    a = rng.standard_normal(st.size)
    b = rng.standard_normal(st.size)
    st.factor()
    assert b @ st.psolve(a) == pytest.approx(a @ st.psolve(b, transposed=True), rel=1e-10)
    its = {}
    for thr in (newton.SWEEP_LOG_RANGE, math.inf):
        old = newton.SWEEP_LOG_RANGE
        newton.SWEEP_LOG_RANGE = thr
        try:
            its[thr] = P.periodic_state(edge, 1e4, 2.0, grid=(31, 8)).gmres_iterations
        finally:
            newton.SWEEP_LOG_RANGE = old
    assert its[newton.SWEEP_LOG_RANGE] < its[math.inf] / 3, its


def test_elements_are_cut_where_the_density_is_steep_and_the_estimate_holds():
    """lambda = 1e6, eps = 2.65 (density 0.42 to 340, steep in the bulk where the continuum
    optimum's elements are wide): the default tolerance cuts the steep elements, and its
    error estimate bounds the error against a grid twice as fine in y and with 401 time
    points (self-convergence; the reference's elements are cut twice as often)."""
    from gaitsearch.full_model.elements import mesh_for
    ctrl = gs.continuum_optimum(1e6).control
    sol = None
    for e in np.geomspace(0.5, 2.65, 6):
        sol = P.periodic_state(ctrl, 1e6, e, start=sol)
    assert sol.mesh.E > mesh_for(ctrl, 4, lam=1e6).E
    counts = 2 * P.steep_splits(sol, mesh_for(ctrl, 4, lam=1e6))
    fine = P.periodic_state(ctrl, 1e6, 2.65, start=sol,
                            grid=(401, mesh_for(ctrl, 12, lam=1e6).refined(counts)))
    err = max(abs(sol.mean_V / fine.mean_V - 1), abs(sol.cost / fine.cost - 1))
    assert sol.rho_max > 300 and err <= sol.error_estimate <= P.DEFAULT_TOL


def _with_reuse(flag, fn):
    from gaitsearch.full_model import newton
    old = newton.REUSE
    newton.REUSE = flag
    try:
        return fn()
    finally:
        newton.REUSE = old


def test_a_kept_factorisation_changes_nothing_but_the_cost(edge):
    """At a large amplitude (eps = 2.5, the sweep preconditioner): Newton keeping its
    factorisation reaches the state of Newton factoring at every iteration to its tolerance,
    with fewer factorisations; a solve started from that state on its grid, and the adjoint
    gradient of the result, reuse it (none built) and agree with fresh factorisations."""
    grid = (31, 8)
    fresh = _with_reuse(False, lambda: P.periodic_state(edge, 1e4, 2.5, grid=grid))
    kept = P.periodic_state(edge, 1e4, 2.5, grid=grid)
    assert kept.factorization.kind == "sweep"
    assert fresh.factorizations == fresh.iterations
    assert kept.factorizations < fresh.factorizations / 2
    assert kept.mean_V == pytest.approx(fresh.mean_V, rel=1e-11)
    assert kept.cost == pytest.approx(fresh.cost, rel=1e-11)
    np.testing.assert_allclose(kept.rho, fresh.rho, rtol=1e-10)
    Sa = solution_gradient(kept)
    Sb = _with_reuse(False, lambda: solution_gradient(kept))
    assert Sa.factorizations == 0 and Sb.factorizations == 1
    for f in ("V", "cost"):
        g, h = Sa.coefficient_gradient(f), Sb.coefficient_gradient(f)
        assert np.abs(g - h).max() <= 1e-8 * np.abs(h).max()
    near = SegmentControl(edge.disc, edge.lam, edge.omega, edge.coefs * (1 + 1e-4))
    a = P.periodic_state(near, 1e4, 2.5, grid=grid, start=kept)
    b = _with_reuse(False, lambda: P.periodic_state(near, 1e4, 2.5, grid=grid, start=kept))
    assert a.factorizations == 0 and a.factorization is kept.factorization
    assert a.mean_V == pytest.approx(b.mean_V, rel=1e-11)
    assert a.cost == pytest.approx(b.cost, rel=1e-11)


def test_a_factorisation_serves_only_its_own_grid_and_is_released_when_old(edge):
    """A solution's factorisation is not taken on another grid; beyond the most recently used
    KEPT_FACTORIZATIONS it is released (and a pickled solution carries none): the next solve
    from it factors afresh and reaches the same state."""
    import pickle
    from gaitsearch.full_model import newton
    sol = P.periodic_state(edge, 1e4, 0.5, grid=(13, 8))
    other = P.periodic_state(edge, 1e4, 0.5, grid=(15, 8), start=sol)
    assert other.factorizations >= 1 and other.factorization is not sol.factorization
    again = pickle.loads(pickle.dumps(sol))
    assert not again.factorization.alive and sol.factorization.alive
    for _ in range(newton.KEPT_FACTORIZATIONS):
        P.periodic_state(edge, 1e4, 0.5, grid=(13, 6))
    assert not sol.factorization.alive
    redo = P.periodic_state(edge, 1e4, 0.5, grid=(13, 8), start=sol)
    assert redo.factorizations >= 1
    assert redo.mean_V == pytest.approx(sol.mean_V, rel=1e-11)
