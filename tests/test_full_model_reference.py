"""The independent spectral-element reference of the full model (tests/full_model_reference.py)
checked on its own (quadrature, differentiation, closed-form and weak limits, convergence in its
degree), and the package's full model held against it on a smooth gait and an edge-layer gait
at their default resolution (the promise: <V> within 1e-4 relative)."""
import math

import numpy as np
import pytest

import full_model_reference as ref
import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.optimization.certified import optimize


@pytest.fixture(scope="module")
def smooth():
    """The certified optimum of Basis(L=4) at lambda = 100 (smooth, periodic in y)."""
    return optimize(gs.Basis(L=4, K=1), 100.0).control


@pytest.fixture(scope="module")
def edge():
    """The continuum optimum at lambda = 1e4: edge layers of width ~1e-2, u1 jumping at the
    seam, a SegmentControl with kinks at its 12 knots."""
    return gs.continuum_optimum(1e4).control


CASES = {"smooth": (100.0, 0.3, 16), "edge": (1e4, 0.5, 10)}    # lambda, eps, degree


@pytest.fixture(scope="module")
def states(smooth, edge):
    """The reference at each case's degree (rtol 1e-8) and two degrees higher (1e-9)."""
    out = {}
    for name, ctrl in (("smooth", smooth), ("edge", edge)):
        lam, eps, n = CASES[name]
        out[name] = (ctrl, ref.periodic_state(ctrl, lam, eps, n=n, rtol=1e-8),
                     ref.periodic_state(ctrl, lam, eps, n=n + 2, rtol=1e-9))
    return out


def test_chebyshev_points_differentiate_and_integrate_polynomials_exactly():
    x, D, w = ref.chebyshev(9)
    for k in range(10):
        np.testing.assert_allclose(D @ x**k, k * x ** max(k - 1, 0) * (k > 0), atol=1e-12)
        assert w @ x**k == pytest.approx((1 - (-1) ** (k + 1)) / (k + 1), abs=1e-14)
    x, D, w = ref.chebyshev(8)
    assert w @ x**8 == pytest.approx(2 / 9, abs=1e-14)


def test_travelling_wave_tends_to_the_closed_form():
    """lambda = 0, travelling wave: <V>/eps^2 = P2 (1 + c eps^2) with P2 = 1/(4 pi) (eq. (27);
    arXiv:2405.09302, section VI)."""
    tw = gs.limits.travelling_wave()
    r = [ref.periodic_state(tw, 0.0, e, n=8, rtol=1e-8).mean_V / e**2
         / gs.limits.P2_slow_turnover for e in (0.04, 0.02)]
    c = [(ri - 1) / e**2 for ri, e in zip(r, (0.04, 0.02))]
    assert c[1] == pytest.approx(c[0], rel=1e-2)          # the correction is O(eps^2) ...
    assert abs(c[1]) < 0.05                                # ... and small
    assert (4 * r[1] - r[0]) / 3 == pytest.approx(1.0, abs=1e-7)     # Richardson in eps^2


def test_edge_layer_gait_tends_to_its_weak_P2(edge):
    """eps -> 0 at the continuum optimum, lambda = 1e4: <V>/eps^2 extrapolated from eps = 0.1
    and 0.05 (O(eps^2) correction) against the control's own P2 from the segment forms (the
    weak theory, another solver)."""
    r = [ref.periodic_state(edge, 1e4, e, n=10, rtol=1e-8).mean_V / e**2 for e in (0.1, 0.05)]
    assert r[1] != pytest.approx(edge.values()["P2"], rel=1e-5)          # eps^2 visible ...
    assert (4 * r[1] - r[0]) / 3 == pytest.approx(edge.values()["P2"], rel=1e-6)  # ... removed


@pytest.mark.parametrize("which", sorted(CASES))
def test_reference_converges_in_its_degree(which, states):
    """Degree and tolerance raised together: the values settle to the tolerance (exponential
    convergence in n; tests/full_model_reference.py)."""
    _, a, b = states[which]
    assert a.mean_V == pytest.approx(b.mean_V, rel=3e-8)
    assert a.cost == pytest.approx(b.cost, rel=3e-8)


@pytest.mark.parametrize("which", sorted(CASES))
def test_package_default_keeps_its_tolerance_against_the_reference(which, states):
    ctrl, _, want = states[which]
    lam, eps, _ = CASES[which]
    got = fm.periodic_state(ctrl, lam, eps)
    assert got.mean_V == pytest.approx(want.mean_V, rel=1e-4)
    assert got.cost == pytest.approx(want.cost, rel=2e-4)


def test_lambda_zero_state_is_normalised_and_periodic():
    tw = gs.limits.travelling_wave()
    st = ref.periodic_state(tw, 0.0, 0.3, n=10, rtol=1e-8)
    x, _, w = ref.chebyshev(10)
    h = np.diff(np.linspace(-0.5, 0.5, 5))
    mass = sum(hi / 2 * w @ np.exp(qi) for hi, qi in zip(h, st.q0))
    assert mass == pytest.approx(1.0, abs=1e-12)
    assert st.defect < 10 * 1e-8 * 0.3 and math.isfinite(st.mean_V)


def test_elements_off_the_controls_knots_are_refused():
    """An element end a few ulps off a knot of a SegmentControl would evaluate the neighbouring
    spline piece's S' at that point and the reference would converge only like a power of n
    (measured: at lambda = 1e4, eps = 0.5, 4.5e-5, 2.9e-5, 1.9e-5 off at n = 8, 10, 12 on
    such cuts, against 3e-12 with the knots exact): the reference refuses them."""
    ctrl = gs.continuum_optimum(1e4).control
    knots = np.asarray(ctrl.disc.dnodes, dtype=float)
    off = np.r_[0.0, knots[1:-1] + 3e-15, 0.5]
    with pytest.raises(ValueError, match="knot"):
        ref.periodic_state(ctrl, 1e4, 0.5, n=4, rtol=1e-5, dnodes=off)
    mid = np.sort(np.r_[knots, 0.5 * (knots[:-1] + knots[1:])])     # the knots and between
    assert ref.periodic_state(ctrl, 1e4, 0.05, n=4, rtol=1e-5, dnodes=mid).mean_V > 0
