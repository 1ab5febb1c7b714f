"""The full model driven by segment controls (the continuum optima) on grids graded to their
edge layer: sampling, the seam correction, refinement and the eps -> 0 limit against the weak
theory (the continuum P2 from the segment forms, an independent solver)."""
import math

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model import drive
from gaitsearch.weak.segment.control import SegmentControl


@pytest.fixture(scope="module")
def optima():
    return {lam: gs.continuum_optimum(lam).control for lam in (1e2, 1e4, 1e6)}


def test_graded_cells_carry_the_edge_distance_exactly():
    cells = fm.graded(64, 1e-4, 5e3)
    assert np.all(cells.dist > 0) and cells.dist[0] < 1e-5
    np.testing.assert_allclose(cells.side * (0.5 - cells.dist), cells.y, rtol=0, atol=1e-16)
    # the smallest centre distance, from the monitor's closed form: M(d) = xi M(1/2)
    M = lambda d: d + 5e3 * 1e-4 * (1 - math.exp(-d / 1e-4))  # noqa: E731
    assert M(cells.dist[0]) == pytest.approx(0.5 / 32 * M(0.5), rel=1e-13)
    with pytest.raises(ValueError, match="dist"):
        fm.CellGrid(faces=cells.faces, y=cells.y, dist=cells.dist + 1e-6)


def test_segment_fields_match_the_fourier_control_they_were_fitted_to():
    """Spline evaluation of a SegmentControl fitted to a Fourier control against the Fourier
    synthesis of that control: same control data, same <V> (two independent samplings)."""
    ctrl = gs.optimize(gs.Basis(L=4), 10.0).control
    seg = SegmentControl.from_control(ctrl, np.linspace(0.0, 0.5, 9), 12, lam=10.0)
    assert seg.fit_residual < 1e-20                 # degree 12 on width 1/16 draws mode l = 4
    cells = fm.graded(96, 0.3, 1.5)
    a, b = fm.SemiDiscretisation(ctrl, 10.0, 0.3, cells), fm.SemiDiscretisation(seg, 10.0, 0.3,
                                                                                cells)
    for name in ("dsc", "dss", "uc", "us"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-12)
    Va = fm.periodic_state(ctrl, 10.0, 0.3, grid=(96, cells)).mean_V
    Vb = fm.periodic_state(seg, 10.0, 0.3, grid=(96, cells)).mean_V
    assert Vb == pytest.approx(Va, rel=1e-9)


def test_mean_velocity_drives_the_segment_control_itself(optima):
    """No Fourier projection: mean_velocity is the periodic state of the control's own fields,
    and its <V>/eps^2 is near the control's own P2 (a projection to L = 64 is 3e-2 off at
    lambda = 100: gaitsearch.weak.evaluation.fourier_projection)."""
    ctrl = optima[1e2]
    V = fm.mean_velocity(ctrl, 1e2, 0.05)
    assert V == fm.periodic_state(ctrl, 1e2, 0.05).mean_V
    assert V / 0.05**2 / ctrl.values()["P2"] == pytest.approx(1.0, abs=2e-4)


def test_seam_correction_is_second_order_and_consistent(optima, monkeypatch):
    """u1 of the continuum optimum jumps at the edges, so w'' does (drive module docstring).
    The seam-face data carry the correction ``lam eps (u1(-1/2) - u1(1/2)) a^2 / 2``; with it
    the cell refinement is second order, tends to the same limit as without it, with a smaller
    error constant."""
    lam, eps, ctrl = 1e2, 0.1, optima[1e2]
    family = [fm.graded(N, 0.29, 0.5 / 0.29) for N in (64, 128, 256)]
    sd = fm.SemiDiscretisation(ctrl, lam, eps, family[0])
    S, U = ctrl.complex_fields(None, 0, [1.0, -1.0, 1.0], [family[0].dist[-1],
                                                          family[0].dist[0], 0.0])
    _, U_left = ctrl.complex_fields(None, 0, [-1.0], [0.0])
    a = family[0].hc[0] / 2
    expected = eps * (S[:, 1] - S[:, 0]) + lam * eps * (U_left[:, 0] - U[:, 2]) * a * a / 2
    np.testing.assert_allclose(sd.dsc[:, -1] - 1j * sd.dss[:, -1], expected, rtol=1e-12)
    assert abs(U_left[0, 0] - U[0, 2]) > 0.1          # the jump is not small here

    def limit_and_error():
        V = np.array([fm.periodic_state(ctrl, lam, eps, grid=(192, c)).mean_V for c in family])
        order = math.log2(abs(V[1] - V[0]) / abs(V[2] - V[1]))
        ref = V[2] + (V[2] - V[1]) / 3
        return order, ref, abs(V[0] - ref) / abs(ref)

    order, ref, err = limit_and_error()
    monkeypatch.setattr(drive, "face_harmonics",
                        lambda ctrl, grid, eps, lam, Ps: np.roll(Ps, -1, axis=-1) - Ps)
    order_plain, ref_plain, err_plain = limit_and_error()
    assert 1.9 < order < 2.1 and 1.9 < order_plain < 2.1
    assert ref == pytest.approx(ref_plain, rel=1e-6)
    assert err < 0.7 * err_plain


@pytest.mark.parametrize("lam", [1e2, 1e4, 1e6])
def test_eps_limit_is_the_continuum_P2_with_a_second_order_correction(lam, optima):
    """<V>/(eps^2 P2) = 1 + c eps^2 + O(eps^4) on the default grid (K = 1: the half-period shift
    maps the control to its negative, so the odd orders vanish), P2 the control's own (segment
    forms, exact).  The limit is within the grid tolerance 1e-4 of P2, and c from eps = (0.05,
    0.1) agrees with c from (0.1, 0.2) to the O(eps^2) change of the next term."""
    ctrl = optima[lam]
    P2 = ctrl.values()["P2"]
    eps = np.array([0.05, 0.1, 0.2])
    r = np.array([fm.periodic_state(ctrl, lam, e).P2_estimate / P2 for e in eps])
    c_lo = (r[1] - r[0]) / (eps[1]**2 - eps[0]**2)
    c_hi = (r[2] - r[1]) / (eps[2]**2 - eps[1]**2)
    limit = r[0] - c_lo * eps[0]**2
    assert abs(limit - 1) < 1e-4
    assert abs(c_hi - c_lo) < 0.1 * abs(c_lo) + 1e-3
    assert 3e-3 < abs(c_lo) < 1.0                   # a real, measured correction


def test_default_grid_is_within_tol_of_its_refinement_limit_at_lam_1e6(optima):
    """The cell family of default_grid refined 2x and 4x at twice the steps, extrapolated at
    second order (Richardson): the default <V> within 1e-4 of that limit."""
    lam, eps, ctrl = 1e6, 0.1, optima[1e6]
    Nt, cells = fm.default_grid(ctrl, lam)
    assert cells.ell == pytest.approx(3e-3, rel=1e-3) and cells.h_min < 2e-5
    V = fm.periodic_state(ctrl, lam, eps).mean_V
    V2, V4 = (fm.periodic_state(ctrl, lam, eps, grid=(2 * Nt, cells.with_cells(f * cells.N))
                                ).mean_V for f in (2, 4))
    ref = (4 * V4 - V2) / 3
    assert abs(V - ref) < 1e-4 * abs(ref)
    assert abs(V4 - ref) < 1e-5 * abs(ref)         # the refinement is in its asymptotic range


def test_weak_limit_and_resolution_take_segment_controls(optima):
    ctrl = optima[1e4]
    neg = drive.negated(ctrl)
    np.testing.assert_array_equal(neg.complex_fields([0.1])[0], -ctrl.complex_fields([0.1])[0])
    Nt, cells = fm.default_grid(ctrl, 1e4, tol=1e-3)
    assert cells.ell == pytest.approx(3 * (1e8 + (4 * math.pi**2)**2) ** -0.25)
    P = fm.weak_limit(ctrl, 1e4, grid=(Nt, cells), eps=0.01)
    assert P == pytest.approx(ctrl.values()["P2"], rel=2e-3)


def test_bad_input():
    with pytest.raises(TypeError, match="SegmentControl"):
        fm.SemiDiscretisation(object(), 1.0, 0.1, 64)
    ctrl = gs.continuum_optimum(1e2).control
    faces = np.r_[-0.5, np.linspace(-0.49, 0.5, 32)]        # seam cells 0.01 and 0.0319 wide
    lopsided = fm.CellGrid(faces=faces, y=(faces[1:] + faces[:-1]) / 2)
    with pytest.raises(ValueError, match="seam cells"):
        fm.SemiDiscretisation(ctrl, 1e2, 0.1, lopsided)
    fm.SemiDiscretisation(ctrl, 0.0, 0.1, lopsided)         # lam = 0: no correction needed
