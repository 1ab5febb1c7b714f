"""Asymptotic limits (gaitsearch.asymptotics): small lam, omega -> 0, large lam.

References, none produced by the code under test:

* small lam (derivation in :mod:`gaitsearch.asymptotics.small_lambda`): the closed form
  ``P2_TW(lam)`` of step 4 against the exact evaluator; the slope ``-1/(8 pi^3)`` against the
  derivative of that closed form and against finite differences of certified optima;
* omega -> 0 (:mod:`gaitsearch.asymptotics.quasi_static`): the spectral evaluator called with
  Omega = 0 exactly; the real (cos-in-time) half problem; the closed-form feasibility threshold
  ``4 pi^2/(1 + 8 pi^2)`` against generalised eigenvalues; the omega^2 approach;
* large lam (:mod:`gaitsearch.asymptotics.edge_layer`): direct sums against the closed-form
  sums of the outer frontier; the layer norms 1/2 (steps 5, by quadrature of the Fourier
  integrals and by finite elements); the unreduced discretised problem solved by the certified
  QCQP converging to c; the leading-order control evaluated exactly at lam = 1e6; the measured
  split of certified Fourier optima at lam = 1e4 against the predicted one.
"""
import math

import numpy as np
import pytest
import scipy.integrate as si
import scipy.linalg as sla

import gaitsearch as gs
from gaitsearch.asymptotics import edge_layer as el
from gaitsearch.asymptotics import quasi_static as qs
from gaitsearch.asymptotics import small_lambda as sl
from gaitsearch.optimization.certified import Infeasible, solve_qcqp
from gaitsearch.weak.spectral import solver as spectral
from gaitsearch.weak.forms import quadratic_forms

P2_0 = 1 / (4 * math.pi)


# --------------------------------------------------------------------------------------------
# small lambda
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [0.0, 1e-3, 0.5, 7.0, 300.0])
def test_travelling_wave_closed_form_matches_exact_evaluator(lam):
    """Step 4's closed form is the exact P2 of the unit travelling wave at every lam."""
    tw = gs.limits.travelling_wave(gs.Basis(L=3))
    assert gs.evaluate(tw, lam).P2 == pytest.approx(sl.travelling_wave_P2(lam), rel=1e-12)


def test_slope_is_derivative_of_closed_form():
    """a = -1/(8 pi^3) is d/dlam P2_TW at 0 (central difference of the closed form, whose
    third derivative is O(1e-7): error ~1e-13 at h = 1e-3)."""
    h = 1e-3
    fd = (sl.travelling_wave_P2(h) - sl.travelling_wave_P2(-h)) / (2 * h)
    assert fd == pytest.approx(sl.SLOPE, rel=1e-9)
    assert sl.travelling_wave_P2(0.0) == pytest.approx(P2_0, rel=1e-15)


@pytest.mark.parametrize("L", [1, 3, 8])
def test_lam0_structure_behind_the_regular_expansion(L):
    """Step 3: boundary case (max C2 = 1/2 on a 4-dim E), optimal set = travelling-wave circle,
    E invariant under P0 and C1 = 0 on E (else the expansion would be in sqrt(lam))."""
    chk = sl.expansion_checks(gs.Basis(L=L))
    assert chk["cost_max"] == pytest.approx(0.5, rel=1e-12)
    assert chk["dim_E"] == 4 and chk["dim_O"] == 2
    assert chk["P0_top"] == pytest.approx(P2_0, rel=1e-12)
    assert chk["P0_leak"] < 1e-12
    assert chk["C1_on_E"] < 1e-10


@pytest.mark.parametrize("L", [1, 5])
def test_slope_is_top_eigenvalue_of_derivative_form_on_optimal_set(L):
    a, ev = sl.slope_on_optimal_set(gs.Basis(L=L))
    a_half, _ = sl.slope_on_optimal_set(gs.Basis(L=L), h=0.025)
    assert a == pytest.approx(sl.SLOPE, rel=1e-9)
    assert abs(a - a_half) < 1e-12                      # polynomial derivative converged
    assert ev[0] == pytest.approx(ev[-1], rel=1e-9)     # time-shift symmetry: one eigenvalue


@pytest.mark.parametrize("L", [1, 4, 16])
def test_certified_optima_have_the_derived_slope(L):
    """Finite differences of certified optima at lam = 1e-4, 1e-3 (Richardson) give a to 1e-10
    for every L: the slope does not see the Fourier sequence's 1/L convergence."""
    slopes, extrapolated = sl.slope_from_optima(L)
    assert extrapolated == pytest.approx(sl.SLOPE, abs=1e-10)
    assert slopes[0] == pytest.approx(sl.SLOPE, abs=1e-7)   # a + O(lam), |a2| ~ 5e-4


# --------------------------------------------------------------------------------------------
# omega -> 0
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [0.7, 50.0, 3e4])
def test_static_forms_are_the_omega_zero_problem(lam):
    """The forms at OMEGA_STATIC reproduce the spectral evaluator run at Omega = 0 exactly."""
    B = qs.static_basis(4)
    F = quadratic_forms(B, lam)
    rng = np.random.default_rng(1)
    X = rng.standard_normal((3, B.size))
    S, U = spectral.batch_spectra(B, X)
    ref = spectral.evaluate_spectra(S, U, 0.0, lam)
    for i, x in enumerate(X):
        v = F.values(x)
        scale = abs(x @ np.abs(F.P) @ np.abs(x))
        assert abs(v["P2"] - ref["P2"][i]) < 1e-12 * scale
        assert v["C2"] == pytest.approx(ref["C2_mech"][i] + ref["C2_chem"][i], rel=1e-12)


def test_static_optimum_is_a_real_problem():
    """Step 2: real and imaginary time parts decouple, so the cos-in-time half basis alone
    reaches the optimum."""
    lam = 200.0
    B = qs.static_basis(6)
    F = quadratic_forms(B, lam)
    cos = (B.labels["time"] == "cos").values
    sub = lambda M: M[np.ix_(cos, cos)]  # noqa: E731
    half = solve_qcqp(sub(F.P), sub(F.C), sub(F.A), 0.5, 1.0)
    assert half.value == pytest.approx(qs.static_optimum(lam, 6).P2, rel=1e-10)


def test_static_feasibility_threshold():
    """Step 3: the largest static C2 at unit amplitude is lam (1 + q^2)/(q^2 + lam); checked
    against the generalised eigenvalue of the forms, and the threshold decides feasibility."""
    for lam in (0.3, 2.0):
        F = quadratic_forms(qs.static_basis(5), lam)
        assert sla.eigh(F.C, F.A, eigvals_only=True)[-1] == pytest.approx(
            qs.static_max_cost(lam, 5), rel=1e-10)
    assert qs.LAM_FEASIBLE == pytest.approx(0.493747, abs=1e-6)
    with pytest.raises(Infeasible):
        qs.static_optimum(0.999 * qs.LAM_FEASIBLE, 4)
    assert qs.static_optimum(1.001 * qs.LAM_FEASIBLE, 4).P2 > 0


def test_optima_approach_the_limit_like_omega_squared():
    lam, L = 10.0, 8
    P0 = qs.static_optimum(lam, L).P2
    d = [gs.optimize(gs.Basis(L=L, omega=w * gs.OMEGA_PAPER), lam).P2 - P0 for w in (1e-2, 1e-3)]
    assert d[0] / d[1] == pytest.approx(100.0, rel=2e-2)


def test_more_harmonics_gain_nothing_in_the_limit():
    lam = 300.0
    one = qs.static_optimum(lam, 4).P2
    two = gs.optimize(qs.static_basis(4, K=2), lam).P2
    assert two == pytest.approx(one, rel=1e-10)


# --------------------------------------------------------------------------------------------
# large lambda
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("eps", [0.05, 0.3, 0.58, 1.0])
def test_outer_frontier_closed_form_against_direct_sums(eps):
    n = np.arange(1, 2_000_001)
    q2 = (2 * np.pi * n) ** 2
    S1 = 2 * np.sum(1 / (eps * q2 + 1))
    S1 += 2 / (eps * 4 * np.pi**2 * n[-1])                 # tail of sum 1/(eps q^2)
    A2 = 2 * np.sum((eps**2 * q2 + 1) / (eps * q2 + 1) ** 2)
    A2 += 2 * eps / (eps * 4 * np.pi**2 * n[-1])
    C2 = 2 * np.sum(q2 / (eps * q2 + 1) ** 2) + 2 / (eps**2 * 4 * np.pi**2 * n[-1])
    a_out, c_out = el.outer_frontier(eps)
    assert a_out == pytest.approx(A2 / (2 * S1**2), rel=1e-9)
    assert c_out == pytest.approx((1 - eps) ** 2 * C2 / (2 * S1**2), rel=1e-9, abs=1e-14)


def test_layer_norms_by_fourier_quadrature():
    """Step 5: int (1-k^2)^2/(1+k^2)^3 dk/2pi = 1/4 and the optimal tau has Q = 1/8,
    l_tau = 1/4 (transform i(1-k^2)/(k(1+k^2)))."""
    val = si.quad(lambda k: (1 - k * k) ** 2 / (1 + k * k) ** 3, -np.inf, np.inf)[0] / (2 * np.pi)
    assert val == pytest.approx(0.25, rel=1e-10)
    # 2-norm of e^{-|X|}/2 (the sigma bound)
    assert si.quad(lambda x: np.exp(-2 * abs(x)) / 4, -np.inf, np.inf)[0] == pytest.approx(0.25)


def test_layer_norms_by_finite_elements_converge():
    """The FE layer functionals reproduce the norms 1/2 (Cauchy-Schwarz bounds), error falling
    with refinement (P1 on a sinh-graded mesh)."""
    errs = []
    for n in (20, 40, 80):
        fe = el.layer_fe(n, 30.0)
        w, V = np.linalg.eigh(fe["Q"])
        keep = w > 1e-12 * w.max()
        tau2 = 0.5 * np.sum((V[:, keep].T @ fe["l_tau"]) ** 2 / w[keep])   # max l^2 at 2Q = 1
        sig2 = fe["l_sigma"] @ np.linalg.solve(fe["K_sigma"], fe["l_sigma"])
        errs.append(max(abs(tau2 - 0.25), abs(sig2 - 0.25)))
    assert errs[-1] < 2e-4
    assert errs[2] < errs[1] < errs[0]


def test_leading_constant_and_its_unreduced_discretisation():
    """c from the reduced problem; the unreduced discretised problem (certified QCQP) converges
    to it from below (O(1/n_outer) from the truncated outer series)."""
    p = el.leading_constant()
    assert p["c"] == pytest.approx(0.20741, abs=1e-5)
    assert p["layer_cost"] + p["outer_cost"] == pytest.approx(0.5, rel=1e-12)
    assert p["layer_amplitude"] + p["outer_amplitude"] == pytest.approx(1.0, rel=1e-12)
    assert p["P2_tau"] + p["P2_sigma"] == pytest.approx(p["c"], rel=1e-12)
    c1, s1 = el.discretised_problem(20, 40)
    c2, s2 = el.discretised_problem(40, 80)
    assert s1.gap < 1e-8 and s2.gap < 1e-8              # certified (relative ~1e-8)
    e1, e2 = p["c"] - c1, p["c"] - c2
    assert 0 < e2 < e1 < 5e-3
    assert e1 / e2 == pytest.approx(2.0, rel=0.25)


def test_leading_order_control_attains_c_at_large_lam():
    """The leading-order optimum built at lam = 1e4 and 1e6 and evaluated exactly: C2 and
    amplitude tend to the constraints and P2/lam^(1/4) to c (within 3% at 1e6, and the
    deviation shrinks by more than lam^(-1/4) predicts, a factor 3, over the two decades)."""
    c = el.leading_constant()["c"]
    dev = []
    for lam in (1e4, 1e6):
        S, U = el.asymptotic_control(lam, 2**14)
        r = el.evaluate_amplitudes(S, U, lam, gs.OMEGA_PAPER)
        dev.append(c - r["P2"] / lam**0.25)
    assert 0 < dev[1] < 0.03 * c
    assert dev[1] < dev[0] / 3
    assert r["C2"] == pytest.approx(0.5, rel=0.02)
    assert r["amplitude"] == pytest.approx(1.0, rel=0.005)


def test_leading_order_functionals_for_other_shapes():
    """Steps 2-4 for shapes that are not optimal: the exact evaluation at lam = 1e6, 1e8 of a
    control with tau ~ sign(X)(e^{-2|X|} - 1/2), sigma ~ sign(X)(1 - e^{-|X|/2})/2 and an outer field at
    eps = 0.3 against the predicted P2 = lam^(1/4) Ubar (l_tau - l_sigma)/2, C2 = Q(tau) +
    outer cost and amplitude = |sigma_X|^2/2 + outer amplitude, with the layer integrals by
    quadrature in Fourier space (tau^ = i alpha (r^2 - k^2)/(k (r^2 + k^2))); the deviations
    shrink like lam^(-1/4), the order of the neglected terms."""
    sh = dict(eps=0.3, Ubar=0.4, alpha=1.0, beta=0.8, rate_tau=2.0, rate_sigma=0.5)
    r, rs = sh["rate_tau"], sh["rate_sigma"]
    quad = lambda f: si.quad(f, 0, np.inf, limit=200)[0] / np.pi  # noqa: E731  (even integrands)
    l_tau = sh["alpha"] * quad(lambda k: (1 - k * k) * (r * r - k * k)
                               / ((1 + k * k) ** 2 * (r * r + k * k)))
    Q = 0.5 * sh["alpha"] ** 2 * quad(lambda k: (r * r - k * k) ** 2
                                      / ((1 + k * k) * (r * r + k * k) ** 2))
    l_sigma = -sh["beta"] * rs / (2 * (1 + rs))            # -int (e^{-|X|}/2) sigma_X dX
    amp_sigma = sh["beta"] ** 2 * rs / 8
    a_out, c_out = el.outer_frontier(sh["eps"])
    pred = np.array([0.5 * sh["Ubar"] * (l_tau - l_sigma), Q + sh["Ubar"] ** 2 * c_out,
                     amp_sigma + sh["Ubar"] ** 2 * a_out])
    dev = []
    for lam, L in ((1e6, 2**15), (1e8, 2**18)):
        S, U = el.asymptotic_control(lam, L, shape=sh)
        got = el.evaluate_amplitudes(S, U, lam, gs.OMEGA_PAPER)
        dev.append(np.array([got["P2"] / lam**0.25, got["C2"], got["amplitude"]]) / pred - 1)
    assert np.all(np.abs(dev[1]) < [0.01, 0.005, 1e-3])
    # P2 and C2 deviate by O(lam^(-1/4)): a factor 10^(1/2) over two decades
    assert dev[0][0] / dev[1][0] == pytest.approx(10**0.5, rel=0.15)
    assert dev[0][1] / dev[1][1] == pytest.approx(10**0.5, rel=0.15)


def test_fourier_optimum_spends_its_amplitude_as_predicted():
    """At lam = 1e4, L = 32 the certified optimum: f1 carries ~97% of the amplitude, u1 the
    rest (predicted outer u1 share 0.023, O(lam^(-1/4)) corrections), u1 at the seam near the
    predicted Ubar = 0.486, over half of f1's amplitude within 5 layer widths of the seam, and
    the same split of P2 between s1, u1 and their cross term as the leading-order control."""
    p = el.leading_constant()
    g = gs.optimize(gs.Basis(L=32), 1e4)
    s = el.fourier_optimum_split(g)
    assert s["f_total"] + s["u_total"] == pytest.approx(1.0, rel=1e-9)
    assert s["u_total"] == pytest.approx(p["outer_amplitude_u"], abs=0.015)
    assert s["u_seam"] == pytest.approx(p["Ubar"], rel=0.1)
    assert s["f_layer"] > 0.5
    # the gain: s1 alone gives almost nothing; u1 alone and the cross term carry it, as in the
    # leading-order control evaluated exactly at the same lam
    S, U = el.asymptotic_control(1e4, 2**12)
    r = el.evaluate_amplitudes(S, U, 1e4, gs.OMEGA_PAPER, split=True)
    for part in ("P2_s_only", "P2_u_only", "P2_cross"):
        assert s[part] == pytest.approx(r[part], abs=0.1 * g.P2)
    assert abs(s["P2_s_only"]) < 0.02 * g.P2
