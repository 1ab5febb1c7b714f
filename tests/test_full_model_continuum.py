"""The full model driven by segment controls (the continuum optima) on elements at their own
knots: the control data, the eps -> 0 limit against the weak theory (the continuum P2 from the
segment forms, an independent solver), and the adjoint gradient with respect to the spline
coefficients against central differences of the model itself."""
import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model.elements import mesh_for
from gaitsearch.full_model.nodal_drive import negated, node_harmonics, segment_synthesis
from gaitsearch.weak.segment.control import SegmentControl


@pytest.fixture(scope="module")
def optima():
    return {lam: gs.continuum_optimum(lam).control for lam in (1e2, 1e4, 1e6)}


def test_segment_fields_match_the_fourier_control_they_were_fitted_to():
    """Spline evaluation of a SegmentControl fitted to a Fourier control against the Fourier
    synthesis of that control: same control data at the element points, same <V> (two
    independent samplings)."""
    ctrl = gs.optimize(gs.Basis(L=4), 10.0).control
    seg = SegmentControl.from_control(ctrl, np.linspace(0.0, 0.5, 9), 12, lam=10.0)
    assert seg.fit_residual < 1e-20                 # degree 12 on width 1/16 draws mode l = 4
    mesh = mesh_for(seg, 8)
    for a, b in zip(node_harmonics(ctrl, mesh), node_harmonics(seg, mesh)):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max())
    Va = fm.periodic_state(ctrl, 10.0, 0.3, grid=(13, mesh)).mean_V
    Vb = fm.periodic_state(seg, 10.0, 0.3, grid=(13, mesh)).mean_V
    assert Vb == pytest.approx(Va, rel=1e-9)


def test_synthesis_matrices_are_the_spline_evaluation(optima):
    ctrl = optima[1e4]
    mesh = mesh_for(ctrl, 6)
    Ms, Mu = segment_synthesis(ctrl, mesh)
    Sp, U = node_harmonics(ctrl, mesh)
    for k in range(ctrl.K):
        np.testing.assert_allclose(Ms[k] @ ctrl.coefs[k], Sp[k].ravel(), rtol=1e-10)
        np.testing.assert_allclose(Mu[k] @ ctrl.coefs[k], U[k].ravel(), rtol=1e-10)


def test_mean_velocity_drives_the_segment_control_itself(optima):
    """No Fourier projection: mean_velocity is the periodic state of the control's own fields,
    and its <V>/eps^2 is near the control's own P2 (a projection to L = 64 is 3e-2 off at
    lambda = 100: gaitsearch.weak.evaluation.fourier_projection)."""
    ctrl = optima[1e2]
    V = fm.mean_velocity(ctrl, 1e2, 0.05)
    assert V == fm.periodic_state(ctrl, 1e2, 0.05).mean_V
    assert V / 0.05**2 / ctrl.values()["P2"] == pytest.approx(1.0, abs=2e-4)


@pytest.mark.parametrize("lam", [1e2, 1e4, 1e6])
def test_eps_limit_is_the_continuum_P2_with_a_second_order_correction(lam, optima):
    """<V>/(eps^2 P2) = 1 + c eps^2 + O(eps^4) (K = 1: the half-period shift maps the control
    to its negative, so the odd orders vanish), P2 the control's own (segment forms, exact).
    The limit from eps = 0.05 and 0.1 is P2 to 1e-6, and c from (0.05, 0.1) agrees with c
    from (0.1, 0.2) to the O(eps^2) change of the next term."""
    ctrl = optima[lam]
    P2 = ctrl.values()["P2"]
    eps = np.array([0.05, 0.1, 0.2])
    r = np.array([fm.periodic_state(ctrl, lam, e, tol=1e-9).P2_estimate / P2 for e in eps])
    c_lo = (r[1] - r[0]) / (eps[1]**2 - eps[0]**2)
    c_hi = (r[2] - r[1]) / (eps[2]**2 - eps[1]**2)
    limit = r[0] - c_lo * eps[0]**2
    assert abs(limit - 1) < 1e-6
    assert abs(c_hi - c_lo) < 0.1 * abs(c_lo) + 1e-3
    assert 3e-3 < abs(c_lo) < 1.0                   # a real, measured correction


def test_weak_limit_takes_segment_controls(optima):
    ctrl = optima[1e4]
    neg = negated(ctrl)
    np.testing.assert_array_equal(neg.complex_fields([0.1])[0], -ctrl.complex_fields([0.1])[0])
    P = fm.weak_limit(ctrl, 1e4, grid=(9, 8), eps=0.01)
    assert P == pytest.approx(ctrl.values()["P2"], rel=1e-4)


@pytest.mark.parametrize("lam", [0.0, 1e4])
def test_spline_coefficient_gradient_matches_finite_differences(lam):
    """The adjoint gradient with respect to [Re coefs, Im coefs] against central differences of
    the model's own <V> and cost along random complex directions (h = 1e-6 relative to the
    coefficients, directions as large as the control: truncation ~1e-8 relative), and against
    the directional derivative."""
    ctrl = gs.continuum_optimum(lam).control
    grid = (9, 8)
    S = fm.gradient(ctrl, lam, 0.5, grid=grid)
    assert S.grad_V.shape == (2 * ctrl.coefs.size,)
    rng = np.random.default_rng(4)
    scale = np.abs(ctrl.coefs).max()
    for _ in range(2):
        dc = scale * (rng.standard_normal(ctrl.coefs.shape)
                      + 1j * rng.standard_normal(ctrl.coefs.shape))
        dvec = np.r_[dc.real.ravel(), dc.imag.ravel()]
        h = 1e-7
        vals = [fm.periodic_state(SegmentControl(ctrl.disc, ctrl.lam, ctrl.omega,
                                                 ctrl.coefs + s * h * dc), lam, 0.5, grid=grid,
                                  newton_tol=1e-13) for s in (1, -1)]
        for got, a, b in ((S.grad_V @ dvec, vals[0].mean_V, vals[1].mean_V),
                          (S.grad_cost @ dvec, vals[0].cost, vals[1].cost)):
            assert got == pytest.approx((a - b) / (2 * h), rel=1e-6)
        d = SegmentControl(ctrl.disc, ctrl.lam, ctrl.omega, dc)
        assert S.grad_V @ dvec == pytest.approx(S.directional(d, "V"), rel=1e-12)
