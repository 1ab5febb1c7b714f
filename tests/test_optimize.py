"""Certified optima (gaitsearch.optimize).

References, none computed by the code under test:

* exact QCQP solutions from linear programming: for P = R'Q diag(p) Q'R, C = R'Q diag(c) Q'R,
  A = R'R the substitution t_i = (Q'R x)_i^2 >= 0 turns the problem into the LP
  ``max p.t  s.t.  c.t = cost, sum t <= amplitude, t >= 0`` (scipy's HiGHS solves it), with
  degenerate p, singular and indefinite C, an inactive amplitude bound and infeasible cases;
* the closed-form limits of sections VII and VIII (gaitsearch.limits; docs/paper-notes.md,
  notes 1 and 2) and the chemical-only limit 1/(4 pi) derived in test_chemical_only_large_lam;
* an independent check of the certificate (generalised eigenvalues by scipy), random feasible
  controls evaluated by gaitsearch.evaluate, and scipy's trust-constr.
"""
import json
import math

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.optimize as so

import gaitsearch as gs
from gaitsearch.weak.forms import quadratic_forms
from gaitsearch.controls.symmetry import canonical_phase
from gaitsearch.optimization.certified import Gait, optimize
from _local import optimize_local
from gaitsearch.optimization.qcqp import FEASIBILITY_TOL, Infeasible, solve_qcqp

P2_0 = 1 / (4 * math.pi)
ANSATZ = gs.Basis()


# --------------------------------------------------------------------------------------------
# the QCQP against linear programming
# --------------------------------------------------------------------------------------------
def _lp_instance(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    p, c = rng.standard_normal(n), rng.standard_normal(n)
    cost = 0.01 + 0.5 * abs(rng.standard_normal())
    amplitude = rng.uniform(0.5, 2.0)
    kind = seed % 7
    if kind == 0:
        p[1] = p[0]                      # degenerate objective: a two-dimensional top space
    elif kind == 1:
        c[-2:] = 0.0                     # singular cost form
    elif kind == 2:
        c = np.abs(c)                    # semidefinite cost form, as in the model
    elif kind == 3:
        c[-1] = 1e-9                     # nearly singular
    elif kind == 5:
        # every eigenvalue doubled, as the time-shift symmetry does to the model's forms
        m = max(n // 2, 1)
        n = 2 * m
        p, c = np.repeat(p[:m], 2), np.repeat(np.abs(c[:m]), 2)
    elif kind == 6:
        c = np.abs(c)
        cost = amplitude * c.max()       # exact boundary: feasible set = top eigenspace of C
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    M = rng.standard_normal((n, n))
    A = M @ M.T + 0.1 * np.eye(n)
    R = np.linalg.cholesky(A).T           # A = R'R
    B = Q.T @ R                           # t = (B x)^2
    P, C = B.T @ np.diag(p) @ B, B.T @ np.diag(c) @ B
    lp = so.linprog(-p, A_ub=[np.ones(n)], b_ub=[amplitude], A_eq=[c], b_eq=[cost],
                    bounds=[(0, None)] * n, method="highs")
    return P, C, A, cost, amplitude, lp


@pytest.mark.parametrize("seed", range(70))
def test_qcqp_matches_linear_programme(seed):
    P, C, A, cost, amplitude, lp = _lp_instance(seed)
    if lp.status == 2:                    # the LP is infeasible: so is the QCQP
        with pytest.raises(Infeasible):
            solve_qcqp(P, C, A, cost, amplitude)
        return
    assert lp.status == 0
    ref = -lp.fun
    sol = solve_qcqp(P, C, A, cost, amplitude)
    scale = max(1.0, abs(ref), np.abs(P).max())
    # HiGHS solves the LP to ~1e-9 in its own feasibility tolerance; the QCQP side is exact to
    # round-off times the conditioning of A (entries up to ~10): 1e-8 separates the two cleanly
    # from any real error (a wrong vertex is off by O(1)).
    assert sol.value == pytest.approx(ref, abs=1e-8 * scale)
    assert sol.upper_bound == pytest.approx(ref, abs=1e-8 * scale)
    assert sol.gap <= 1e-12 * scale and sol.gap >= -1e-12 * scale
    x = sol.x
    assert x @ C @ x == pytest.approx(cost, rel=1e-12)
    assert x @ A @ x <= amplitude * (1 + FEASIBILITY_TOL)
    assert sol.amplitude_active == (sol.case != "amplitude inactive")
    if seed % 7 == 6:
        assert sol.case == "boundary"


def test_qcqp_crossing_needs_two_eigenvectors():
    # max y1^2 s.t. y2^2 = 1/2, |y| <= 1: the optimum (1/sqrt2, 1/sqrt2) mixes the top
    # eigenvectors of the two branches that cross at the dual minimiser mu = -1 (module
    # docstring): value 1/2, neither eigenvector alone is feasible and optimal.
    P, C, A = np.diag([1.0, 0.0]), np.diag([0.0, 1.0]), np.eye(2)
    sol = solve_qcqp(P, C, A, 0.5, 1.0)
    assert sol.value == pytest.approx(0.5, abs=1e-14)
    assert sol.upper_bound == pytest.approx(0.5, abs=1e-14)
    assert sol.mu == pytest.approx(-1.0, abs=1e-12)
    assert np.abs(sol.x) == pytest.approx([math.sqrt(0.5)] * 2, abs=1e-12)


def test_qcqp_amplitude_inactive():
    # max y1^2 - y2^2 s.t. 2 y1^2 + y2^2 = 1, |y| <= 1: y = (1/sqrt2, 0), amplitude 1/2 < 1
    sol = solve_qcqp(np.diag([1.0, -1.0]), np.diag([2.0, 1.0]), np.eye(2), 1.0, 1.0)
    assert sol.value == pytest.approx(0.5, abs=1e-14)
    assert sol.case == "amplitude inactive" and sol.nu == pytest.approx(0.0, abs=1e-14)
    assert sol.x @ sol.x == pytest.approx(0.5, rel=1e-12)


def test_qcqp_boundary_with_coupling():
    # Feasible set = unit sphere of E = span(e1, e2), the top eigenspace of C (cost = lambda_max
    # of C at amplitude 1).  The optimum is lambda_max of P compressed to E, computed here
    # directly.  With P coupling E to its complement the dual bound is approached only as
    # mu -> -infinity (module docstring): it must still bound the value, with a gap well below
    # the coupling's O(1) effect (1e-5: D(mu) - optimum ~ |P_EF|^2 / |mu| at the |mu| ~ 1e6
    # where the subgradient vanishes to 1e-13).
    rng = np.random.default_rng(4)
    Q, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    C = Q @ np.diag([1.0, 1.0, 0.5, 0.2, 0.0, -0.3]) @ Q.T
    M = rng.standard_normal((6, 6))
    M = M + M.T
    P = Q @ M @ Q.T
    ref = np.linalg.eigvalsh(M[:2, :2])[-1]
    sol = solve_qcqp(P, C, np.eye(6), 1.0, 1.0)
    assert sol.case == "boundary"
    assert sol.value == pytest.approx(ref, abs=1e-12)
    assert -1e-12 <= sol.gap <= 1e-5


def test_qcqp_bad_input():
    I2 = np.eye(2)
    with pytest.raises(ValueError, match="symmetric"):
        solve_qcqp(np.array([[0, 1.0], [0, 0]]), I2, I2, 0.5)
    with pytest.raises(ValueError, match="positive definite"):
        solve_qcqp(I2, I2, np.diag([1.0, -1.0]), 0.5)
    with pytest.raises(ValueError, match="shape"):
        solve_qcqp(I2, np.eye(3), I2, 0.5)
    with pytest.raises(ValueError, match="NaN"):
        solve_qcqp(np.full((2, 2), np.nan), I2, I2, 0.5)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="cost"):
            solve_qcqp(I2, I2, I2, bad)
        with pytest.raises(ValueError, match="amplitude"):
            solve_qcqp(I2, I2, I2, 0.5, bad)
    with pytest.raises(TypeError):
        solve_qcqp(I2, I2, I2, "half")


# --------------------------------------------------------------------------------------------
# the certificate, checked independently
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("basis,lam", [(ANSATZ, 0.0), (ANSATZ, 1e-3), (ANSATZ, 3.0),
                                       (ANSATZ, 300.0), (ANSATZ, 1e6),
                                       (gs.Basis(fields="s"), 10.0),
                                       (gs.Basis(fields="u"), 50.0),
                                       (gs.Basis(L=3, K=3), 20.0)])
def test_certificate(basis, lam):
    g = optimize(basis, lam)
    F = quadratic_forms(basis, lam)
    # (1) P - mu C - nu A <= 0: the largest generalised eigenvalue of (P - mu C, A) is <= nu.
    #     eigh's backward error is ~ n eps |P - mu C|: allow 1e-12 of that scale.
    M = F.P - g.mu * F.C
    top = sla.eigh(M, F.A, eigvals_only=True)[-1]
    assert top <= g.nu + 1e-12 * max(1.0, np.abs(M).max())
    assert g.nu >= 0
    # (2) the bound is what the multipliers prove, (3) the primal is feasible, (4) no gap
    assert g.upper_bound == pytest.approx(g.mu * g.cost + g.nu * g.amplitude_used,
                                          rel=1e-13, abs=1e-15)
    assert g.C2 == pytest.approx(0.5, rel=1e-12)
    assert g.amplitude <= 1 + FEASIBILITY_TOL
    assert abs(g.gap) <= 1e-13 * max(1.0, abs(g.P2))
    # the reported values are those of the control, by the direct evaluator
    ev = g.evaluate()
    for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
        assert getattr(ev, name) == pytest.approx(getattr(g, name), abs=1e-13)


def test_never_below_random_feasible_controls():
    # 2000 random directions put on the cost sphere; those within the amplitude bound are
    # feasible gaits, and the certified optimum must beat (or tie) every one of them.
    lam = 5.0
    g = optimize(ANSATZ, lam)
    rng = np.random.default_rng(11)
    best = -math.inf
    n_feasible = 0
    for x in rng.standard_normal((2000, ANSATZ.size)):
        ev = gs.evaluate(gs.Control(ANSATZ, x), lam)
        s = math.sqrt(0.5 / ev.C2)
        if ev.amplitude * s * s <= 1.0:
            n_feasible += 1
            best = max(best, ev.P2 * s * s)
    assert n_feasible > 100          # the test means something only with many feasible samples
    assert best <= g.P2 + 1e-14
    assert best > 0.5 * g.P2         # and the samples are not all trivially poor


# --------------------------------------------------------------------------------------------
# the paper's limits
# --------------------------------------------------------------------------------------------
def test_slow_turnover_limit():
    # lam = 0: exactly P2_slow_turnover (docs/paper-notes.md, note 1), a travelling wave, no
    # chemistry
    g = optimize(ANSATZ, 0.0)
    assert g.P2 == pytest.approx(gs.limits.P2_slow_turnover, rel=1e-13)
    assert np.abs(g.control.coeffs[4:]).max() < 1e-12
    assert g.C2_chem == 0.0
    # lam -> 0: the deficit shrinks linearly in lam (ratio 10 per decade, within 5%)
    d = [gs.limits.P2_slow_turnover - optimize(ANSATZ, lam).P2 for lam in (1e-2, 1e-3, 1e-4)]
    assert all(x > 0 for x in d)
    assert 9.5 < d[0] / d[1] < 10.5 and 9.5 < d[1] / d[2] < 10.5


def test_fast_turnover_limit_from_below():
    # lam -> infinity: P2_fast_turnover = 0.444447 (docs/paper-notes.md, note 2), approached from
    # below, the deficit falling like 1/lam (ratio 10 per decade, within 5%)
    d = [gs.limits.P2_fast_turnover - optimize(ANSATZ, lam).P2 for lam in (1e5, 1e6, 1e7)]
    assert all(x > 0 for x in d)
    assert 9.5 < d[0] / d[1] < 10.5 and 9.5 < d[1] / d[2] < 10.5
    assert d[2] < 2e-5


def test_fast_turnover_gait_is_the_standing_wave():
    # at large lam the optimum tends to eq. (47) (times sqrt 2), up to a time
    # shift: compare canonical representatives; distance O(1/lam) (1e-3 at lam = 1e6 is loose)
    g = optimize(ANSATZ, 1e6)
    sw = canonical_phase(gs.limits.standing_wave())
    assert np.abs(g.control.coeffs - sw.coeffs).max() < 1e-3
    assert g.theta < 1e-6
    assert g.C2_mech < 0 < g.C2_chem      # section VIII: the mechanical actuators brake


def test_mechanical_only_lam0_is_travelling_wave():
    # s-only ansatz at lam = 0: amplitude = 2 C2 for every control (docs/paper-notes.md, note 9),
    # so the feasible set is its own boundary; the optimum is the travelling wave,
    # theta = 1 - 1/sqrt2
    g = optimize(gs.Basis(fields="s"), 0.0)
    assert g.case == "boundary"
    assert g.P2 == pytest.approx(P2_0, rel=1e-13)
    assert g.amplitude <= 1 + FEASIBILITY_TOL
    assert g.theta == pytest.approx(gs.limits.THETA_TRAVELLING, abs=1e-12)
    tw = canonical_phase(gs.limits.travelling_wave(gs.Basis(fields="s")))
    assert np.abs(g.control.coeffs - tw.coeffs).max() < 1e-12


def test_boundary_tolerance():
    # With amplitude bound a < 1 the s-only problem at lam = 0 needs amplitude 2 C2 = 1 > a:
    # infeasible unless 1 <= a (1 + 1e-10), the stated tolerance.
    b = gs.Basis(fields="s")
    with pytest.raises(Infeasible):
        optimize(b, 0.0, amplitude=1 - 1e-6)
    g = optimize(b, 0.0, amplitude=1 - 5e-11)
    assert g.amplitude_used <= (1 - 5e-11) * (1 + FEASIBILITY_TOL)
    assert g.amplitude == pytest.approx(1.0, rel=1e-12)
    assert g.P2 == pytest.approx(P2_0, rel=1e-12)


def test_chemical_only_large_lam():
    # Chemical-only, lam -> infinity (eqs. (40), (41) with s1 = 0): for the l = 1 block
    # u1 = Re(e^{i Omega t} (alpha cos 2 pi y + beta sin 2 pi y)), P2 -> -(q/2) Re(alpha conj
    # beta), C2 -> q^2 (|alpha|^2 + |beta|^2)/4 = 1/2 with q = 2 pi, so the best P2 is
    # q/2 * (|alpha|^2 + |beta|^2)/2 = 1/(2q) = 1/(4 pi), the paper's statement; amplitude
    # (|alpha|^2 + |beta|^2)/4 = 1/(2 q^2) < 1: the bound is inactive.  Deficit ~ 1/lam.
    b = gs.Basis(fields="u")
    d = [P2_0 - optimize(b, lam).P2 for lam in (1e5, 1e6)]
    assert 0 < d[1] < 1e-4 * P2_0 * 10
    assert 9.5 < d[0] / d[1] < 10.5
    g = optimize(b, 1e6)
    assert g.case == "amplitude inactive"
    assert g.amplitude == pytest.approx(1 / (2 * (2 * math.pi) ** 2), rel=1e-4)
    assert g.theta < 1e-6                # a standing wave (section VIII)


# --------------------------------------------------------------------------------------------
# infeasible problems
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [0.0, 1e-3, 0.3, 0.45])
def test_chemical_only_infeasible_at_slow_turnover(lam):
    # s1 = 0: C2 <= lam * amplitude (docs/paper-notes.md, note 9), below 1/2 for lam < 1/2
    with pytest.raises(Infeasible) as info:
        optimize(gs.Basis(fields="u"), lam)
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value, __import__("gaitsearch.search.feasible").search.feasible.Infeasible)
    assert info.value.max_cost <= lam * (1 + 1e-12)
    assert "lam" in str(info.value)


def test_cost_out_of_reach():
    # at lam = 0 the ansatz reaches at most C2 = 1/2 at amplitude 1 (the travelling wave:
    # Omega^2/(Omega^2 + q^4) = 1/2 of the amplitude, test_forms._reference_lam0)
    with pytest.raises(Infeasible) as info:
        optimize(ANSATZ, 0.0, cost=0.6)
    assert info.value.max_cost == pytest.approx(0.5, rel=1e-12)
    # scaling: cost 0.6 is fine with amplitude 1.2, and P2 scales with it
    g = optimize(ANSATZ, 0.0, cost=0.6, amplitude=1.2)
    assert g.P2 == pytest.approx(1.2 * P2_0, rel=1e-12)


def test_optimize_bad_input():
    with pytest.raises(TypeError):
        optimize("ansatz", 1.0)
    with pytest.raises(ValueError):
        optimize(ANSATZ, -1.0)
    with pytest.raises(ValueError):
        optimize(ANSATZ, 1.0, cost=0.0)
    with pytest.raises(ValueError):
        optimize(ANSATZ, 1.0, amplitude=-1.0)
    with pytest.raises(ValueError, match="solver"):
        optimize(ANSATZ, 1.0, solver="none")


# --------------------------------------------------------------------------------------------
# canonical phase
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [0.0, 2.0, 100.0, 1e4])
def test_canonical_phase_stable_under_time_shift(lam):
    g = optimize(ANSATZ, lam)
    F = g.forms
    rng = np.random.default_rng(5)
    for tau in rng.uniform(0, ANSATZ.period, 4):
        shifted = g.control.time_shifted(tau)
        assert np.abs(shifted.coeffs - g.control.coeffs).max() > 1e-3   # the shift did move it
        c = canonical_phase(shifted)
        # a rotation by the angle -arg(z) to double precision: a few ulps of the coefficients
        assert np.abs(c.coeffs - g.control.coeffs).max() < 1e-13
    # the representative: the reference pair has sine coefficient 0 and cosine > 0
    x = g.control.coeffs
    pairs = [(i, ANSATZ.index(f, k, "sin", l, sp)) for i, (f, k, tm, l, sp)
             in enumerate(ANSATZ._table) if tm == "cos"]
    assert any(x[i] > 0 and x[j] == 0.0 for i, j in pairs)
    v = F.values(x)
    assert v["P2"] == pytest.approx(g.P2, rel=1e-14)


def test_canonical_phase_multiharmonic():
    # harmonics 2 and 3 only: the shift is fixed modulo T/2 by k = 2, and the remaining choice by
    # k = 3; the representative must not depend on the input phase.
    b = gs.Basis(L=2, K=3)
    rng = np.random.default_rng(2)
    x = rng.standard_normal(b.size)
    k = b.index_arrays[1]
    x[k == 1] = 0.0
    ctrl = gs.Control(b, x)
    ref = canonical_phase(ctrl)
    for tau in rng.uniform(0, b.period, 5):
        assert np.abs(canonical_phase(ctrl.time_shifted(tau)).coeffs - ref.coeffs).max() < 1e-12


def test_optimize_is_reproducible():
    a, b = optimize(ANSATZ, 7.0), optimize(ANSATZ, 7.0)
    assert np.array_equal(a.control.coeffs, b.control.coeffs)
    assert isinstance(a, Gait)


# --------------------------------------------------------------------------------------------
# the local optimiser
# --------------------------------------------------------------------------------------------
def test_local_optimiser_never_beats_the_certificate():
    lam = 3.0
    g = optimize(ANSATZ, lam)
    df = optimize_local(ANSATZ, lam, n_starts=4, seed=1, reference=g)
    assert len(df) == 4
    X = np.array([json.loads(c) for c in df.coeffs])
    assert X.shape == (4, ANSATZ.size)
    # the reported values are those of the reported coefficients (direct evaluator)
    ev = gs.evaluate(gs.Control(ANSATZ, X[0]), lam)
    assert df.P2[0] == pytest.approx(ev.P2, rel=1e-12)
    feas = df[df.feasible]
    assert len(feas) >= 1
    # a feasible local result may exceed the bound only by its constraint violation (<= 1e-6
    # relative, times P2's scale)
    assert (feas.P2 <= g.upper_bound * (1 + 2e-6)).all()
    # in the 8-coefficient ansatz at lam = 3 every start we tried ends at the optimum
    assert df.hit.any()


def test_local_optimiser_reproducible_per_start():
    a = optimize_local(ANSATZ, 1.0, n_starts=3, seed=4)
    b = optimize_local(ANSATZ, 1.0, n_starts=2, seed=4)
    assert list(a.coeffs[:2]) == list(b.coeffs)
    with pytest.raises(ValueError):
        optimize_local(ANSATZ, 1.0, n_starts=0)


# --------------------------------------------------------------------------------------------
# the FD forms
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [1.0, 1e3])
def test_optimize_with_fd_forms(lam):
    # Richardson-extrapolated FD forms (default grids): the optimum agrees with the exact one to
    # the forms' accuracy (a few 1e-6 observed; 2e-5 leaves room), and the certificate holds for
    # the FD problem itself to round-off.
    g = optimize(ANSATZ, lam, solver="fd")
    ref = optimize(ANSATZ, lam)
    assert g.solver == "fd+richardson" and g.grid[0] is not None
    assert g.P2 == pytest.approx(ref.P2, rel=2e-5)
    assert abs(g.gap) <= 1e-13 * max(1.0, abs(g.P2))
    F = g.forms
    top = sla.eigh(F.P - g.mu * F.C, F.A, eigvals_only=True)[-1]
    assert top <= g.nu + 1e-12


def test_fd_boundary_case_needs_a_tolerance():
    # At lam = 0 the exact problem sits on its boundary (max C2 at amplitude 1 is exactly 1/2);
    # the FD forms miss it by their truncation error (~5e-7 on the default grids), more than the
    # 1e-10 tolerance: a clear infeasibility, which a tolerance of the FD error's size lifts.
    with pytest.raises(Infeasible, match="discretisation error"):
        optimize(ANSATZ, 0.0, solver="fd")
    g = optimize(ANSATZ, 0.0, solver="fd", tol=1e-5)
    assert g.P2 == pytest.approx(P2_0, rel=1e-5)
    assert g.amplitude <= 1 + 1e-5
