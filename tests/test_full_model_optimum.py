"""The full model's optimum in the edge-resolving space (gaitsearch.full_model.optimize on a
SegmentBasis) and the gradient it stands on (the adjoint of a SegmentControl).

References: central finite differences of the full model itself (no adjoint, no weak forms)
for the gradients and for the first-order optimality of the result; the continuum optimum
(gaitsearch.continuum_optimum) for the start; the weak problem for the eps -> 0 limit.
"""
import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model.grid import graded
from gaitsearch.full_model import continuum_basis
from gaitsearch.full_model.optimize import ControlSpace

LAM = 1e3
#: a coarse graded grid for speed (the gradient is the exact derivative of the discrete model
#: on any grid, so the checks hold on it as on the default one)
GRID = (24, graded(128, 3 * (LAM**2 + (4 * np.pi**2)**2) ** -0.25, 0.5 / (3 * (LAM**2 + (
    4 * np.pi**2)**2) ** -0.25)))


@pytest.fixture(scope="module")
def space():
    return ControlSpace(continuum_basis(LAM), LAM)


def _values(space, x, eps):
    s = fm.periodic_state(space.control(x), LAM, eps, grid=GRID, tol=1e-13)
    return np.array([s.mean_V, s.cost])


def test_segment_gradient_matches_finite_differences(space):
    """The adjoint gradient of a SegmentControl, pulled back to the whitened coordinates, against
    central differences of <V> and C along random directions (h = 1e-5 of |x|; truncation
    O(h^2) ~ 1e-10 relative, periodicity 1e-13): both agree to 1e-7 relative to |grad| |d|,
    which a wrong synthesis of the cell data (a missing seam correction, a sign of an
    imaginary part) misses by orders of magnitude."""
    g = gs.continuum_optimum(LAM)
    x, _ = space.coordinates(g.control)
    eps = 1.0
    sol = fm.periodic_state(space.control(x), LAM, eps, grid=GRID)
    S = fm.gradient(space.control(x), LAM, eps, grid=GRID)
    gV, gC = space.pullback(S.grad_V), space.pullback(S.grad_cost)
    assert S.grad_V.shape == (2 * g.control.coefs.size,)
    rng = np.random.default_rng(3)
    h = 1e-5
    for _ in range(3):
        d = rng.standard_normal(x.size)
        d /= np.linalg.norm(d)
        fd = (_values(space, x + h * d, eps) - _values(space, x - h * d, eps)) / (2 * h)
        for got, ref, grad in ((gV @ d, fd[0], gV), (gC @ d, fd[1], gC)):
            assert abs(got - ref) <= 1e-7 * np.linalg.norm(grad), (got, ref)
    assert abs(sol.mean_V - S.solution.mean_V) == 0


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
    g = fm.optimize(space.basis, LAM, eps, grid=GRID)
    assert g.success, g.message
    assert g.dimension == space.n
    assert abs(g.cost - 0.5) < 1e-6 and g.amplitude <= 1 + 1e-6
    assert g.kkt_residual < 1e-6 and g.nu >= 0 and g.amplitude_active
    assert g.weak_P2 == pytest.approx(gs.continuum_optimum(LAM).P2, rel=1e-12)
    assert g.weak_amplitude_at_cost < 1 and g.gain > 1.0
    x = g.x
    S = fm.gradient(space.control(x), LAM, eps, grid=GRID)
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
    """At eps = 0.05 the full problem is the weak one to O(eps^2): on the default grid (within
    1e-4 of its grid limit) the optimum is within 2e-3 of the rescaled continuum optimum (gain 1
    to that order; measured 1.0004) and its P2 within 1e-3 of P2* (measured 3.1e-4 below: the
    optimum follows the O(eps^2) and grid corrections of the model).  (On the coarse test grid
    the discrete model's own weak optimum differs from the continuum's by 0.6%.)"""
    g = fm.optimize(space.basis, LAM, 0.05)
    assert g.success, g.message
    assert 1.0 <= g.gain < 1 + 2e-3
    assert g.P2 == pytest.approx(g.weak_P2, rel=1e-3)


def test_optimize_errors():
    with pytest.raises(TypeError, match="Basis or SegmentBasis"):
        fm.optimize("L=8", 1e3, 1.0)
    with pytest.raises(ValueError, match="tangent"):
        fm.optimize(gs.SegmentBasis(p=4), 1e3, 1.0, method="tangent")
