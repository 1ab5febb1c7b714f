"""The full nonlinear model (gaitsearch.full_model) against the weak-actuation theory.

What is checked, and against what:

* the equations: the discrete right-hand side against the equation of docs/paper-notes.md,
  note 7, written out with exact derivatives (the nonlinear model), its linearisation against eq.
  (21), the first-order velocity against the exact spectral V1, the lam = 0 bulk formula for <V>;
* the numerics: the SDIRK4 and ESDIRK4 tableaus, the Jacobian, one period against scipy's Radau
  on the same semi-discretisation, second-order grid convergence in y and fourth-order in t, the
  order reduction at large lam (SDIRK4) and its absence (ESDIRK4, stage order 2), exact mass
  conservation and homogeneity at lam = 0, reflection and time-shift symmetry;
* the decisive check: <V>/eps**2 -> P2 for the travelling wave at lam = 0 (P2 = 1/(4 pi)) and
  for the certified optimum of the L <= 4 basis at lam = 100, with the measured order of the
  correction in eps, separated from the grid error by the eps -> 0 limit on the same grid;
* errors: bad input, density collapse and blow-up as exceptions, never NaN.
"""
import math
from fractions import Fraction

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model import kernels

TW = gs.limits.travelling_wave()
P2_TW = gs.limits.P2_slow_turnover


@pytest.fixture(scope="module")
def gait100():
    """Optimised gait with L <= 4 at lam = 100: the certified optimum of Basis(L=4, K=1)
    (gaitsearch.optimize); P2 = 0.1405."""
    from gaitsearch.optimization.certified import optimize

    return optimize(gs.Basis(L=4, K=1), 100.0).control


def random_control(seed, L=2, K=2, scale=0.15):
    basis = gs.Basis(L=L, K=K)
    return gs.Control(basis, scale * np.random.default_rng(seed).standard_normal(basis.size))


def observed_order(values, ratio=2.0):
    """Order p from three values at parameters h, h/ratio, h/ratio^2 (no reference needed)."""
    d1, d2 = values[0] - values[1], values[1] - values[2]
    return math.log(abs(d1 / d2)) / math.log(ratio)


def exact_fields(ctrl, t, y, eps):
    """eps*s1, its first and second y-derivatives, and eps*u1, from the control's spectrum."""
    L, K = ctrl.basis.L, ctrl.basis.K
    ls = np.arange(-L, L + 1)
    et = np.exp(1j * ctrl.omega * t * np.arange(1, K + 1))
    out = []
    for f, n in ((0, 0), (0, 1), (0, 2), (1, 0)):
        ey = (2j * np.pi * ls[:, None]) ** n * np.exp(2j * np.pi * np.outer(ls, y))
        out.append(eps * np.real(et @ ctrl.spectrum[f] @ ey))
    return out


# --------------------------------------------------------------------------------------------
# the time stepper
def order_4_conditions(A):
    """The eight rooted-tree conditions of order 4 for the tableau (A, b = last row of A,
    c = row sums) in exact arithmetic: ``(got, want)`` pairs (Hairer, Norsett & Wanner I,
    Table II.2.2)."""
    b, c = A[-1], [sum(row) for row in A]
    dot = lambda x, y: sum(p * q for p, q in zip(x, y))  # noqa: E731
    Ac = [dot(row, c) for row in A]
    Ac2 = [dot(row, [x * x for x in c]) for row in A]
    AAc = [dot(row, Ac) for row in A]
    return [(sum(b), 1), (dot(b, c), Fraction(1, 2)), (dot(b, [x * x for x in c]),
            Fraction(1, 3)), (dot(b, Ac), Fraction(1, 6)), (dot(b, [x**3 for x in c]),
            Fraction(1, 4)), (dot(b, [x * y for x, y in zip(c, Ac)]), Fraction(1, 8)),
            (dot(b, Ac2), Fraction(1, 12)), (dot(b, AAc), Fraction(1, 24))]


def stability_function(Af):
    """``R(z) = 1 + z b^T (I - z A)^{-1} 1`` of the stiffly accurate tableau Af (b = last row)."""
    S = Af.shape[0]
    return lambda z: 1 + z * Af[-1] @ np.linalg.solve(np.eye(S) - z * Af, np.ones(S))


def test_sdirk4_tableau_is_order_4_stiffly_accurate_and_L_stable():
    A = [[Fraction(1, 4), 0, 0, 0, 0], [Fraction(1, 2), Fraction(1, 4), 0, 0, 0],
         [Fraction(17, 50), Fraction(-1, 25), Fraction(1, 4), 0, 0],
         [Fraction(371, 1360), Fraction(-137, 2720), Fraction(15, 544), Fraction(1, 4), 0],
         [Fraction(25, 24), Fraction(-49, 48), Fraction(125, 16), Fraction(-85, 12),
          Fraction(1, 4)]]
    # the float tableau is the rational one to round-off
    np.testing.assert_allclose(fm.SDIRK4_A, np.array(A, dtype=float), rtol=0, atol=1e-16)
    assert sum(A[-1]) == 1                         # stiffly accurate: b = last row, c_5 = 1
    for got, want in order_4_conditions(A):        # all eight order conditions, exactly
        assert got == want
    # stability function R(z) = 1 + z b^T (I - z A)^{-1} 1: |R| <= 1 on the imaginary axis
    # (A-stable) and R(-inf) = 0 (L-stable), which is what large lam and fine grids need
    R = stability_function(fm.SDIRK4_A)
    assert max(abs(R(1j * y)) for y in np.logspace(-3, 6, 200)) <= 1 + 1e-12
    assert abs(R(-1e12)) < 1e-10


def test_esdirk4_tableau_is_order_4_stage_order_2_stiffly_accurate_and_L_stable():
    """ESDIRK4_A, Kennedy & Carpenter's ARK4(3)6L[2]SA implicit part, from its rationals as the
    SUNDIALS ARKODE documentation tabulates them ("ARK436L2SA_DIRK_6_3_4")."""
    F = Fraction
    g = F(1, 4)
    A = [[0, 0, 0, 0, 0, 0],
         [g, g, 0, 0, 0, 0],
         [F(8611, 62500), F(-1743, 31250), g, 0, 0, 0],
         [F(5012029, 34652500), F(-654441, 2922500), F(174375, 388108), g, 0, 0],
         [F(15267082809, 155376265600), F(-71443401, 120774400), F(730878875, 902184768),
          F(2285395, 8070912), g, 0],
         [F(82889, 524892), 0, F(15625, 83664), F(69875, 102672), F(-2260, 8211), g]]
    np.testing.assert_allclose(fm.ESDIRK4_A, np.array(A, dtype=float), rtol=0, atol=1e-16)
    c = [sum(row) for row in A]
    assert c == [0, F(1, 2), F(83, 250), F(31, 50), F(17, 20), 1]   # the documented nodes
    np.testing.assert_allclose(fm.ESDIRK4_C, np.array(c, dtype=float), rtol=0, atol=4e-16)
    assert all(x == 0 for x in A[0])               # explicit first stage: Y_1 = r_n, c_1 = 0
    assert all(A[i][i] == g for i in range(1, 6))  # one gamma on the implicit stages
    for got, want in order_4_conditions(A):        # order 4, b = A[-1] (stiffly accurate)
        assert got == want
    # stage order 2: every stage integrates t exactly, A c = c**2 / 2 row by row (SDIRK4's
    # stage order is 1: its first row gives a_11 c_1 = 1/16 against c_1**2 / 2 = 1/32)
    for row, ci in zip(A, c):
        assert sum(a * cj for a, cj in zip(row, c)) == ci * ci / 2
    assert sum(a * cj for a, cj in zip(fm.SDIRK4_A[0], fm.SDIRK4_C)) != fm.SDIRK4_C[0]**2 / 2
    # L-stability from the stability function via (A, b).  Stiffly accurate, R(z) = 1 + z
    # b^T k = k_S, with (I - z A) k = 1 (the last stage equation: z (A k)_S = k_S - 1); as
    # z -> inf, k_1 = 1 (explicit) and k_i -> -(1/gamma) sum_{j<i} a_ij k_j: R(inf) exactly
    k = [F(1)]
    for i in range(1, 6):
        k.append(-sum(A[i][j] * k[j] for j in range(i)) / g)
    assert k[-1] == 0                              # R(inf) = 0
    R = stability_function(fm.ESDIRK4_A)           # and |R| <= 1 on the imaginary axis
    assert max(abs(R(1j * y)) for y in np.logspace(-3, 6, 200)) <= 1 + 1e-12
    assert abs(R(-0.01) - math.exp(-0.01)) < 1e-11    # R = e^z + O(z^5): order 4


def test_check_tableau_rejects_what_the_kernels_cannot_step():
    from gaitsearch.full_model.semidiscrete import check_tableau

    for bad in (np.ones((3, 2)), np.triu(np.ones((3, 3))), np.diag([0.25, 0.3, 0.25]),
                np.diag([0.0, 0.0, 0.0]), np.array([[0.0, 0.0], [0.5, 0.0]]),
                np.array([[0.0, 0.0], [0.5, np.nan]])):
        with pytest.raises(ValueError):
            check_tableau(bad)
    check_tableau(fm.SDIRK4_A)
    check_tableau(fm.ESDIRK4_A)


def test_bernoulli_kernels():
    xs = np.concatenate([-np.logspace(-8, 2.5, 60), [0.0], np.logspace(-8, 2.5, 60)])
    for x in xs:
        # B(x) = x/expm1(x) is well conditioned; the series branch (|x| < 0.1) must agree
        ref = 1.0 if x == 0 else x / math.expm1(x)
        assert abs(kernels.bern(x) - ref) <= 4e-16 * max(1.0, abs(ref))
        # B' against a central difference of B (step 1e-5: truncation ~1e-11, round-off
        # ~1e-16 |B| / 1e-5 ~ 1e-11 |B|)
        hstep = 1e-5
        fd = (kernels.bern(x + hstep) - kernels.bern(x - hstep)) / (2 * hstep)
        assert abs(kernels.dbern(x) - fd) <= 1e-9 * max(1.0, abs(ref))
    assert kernels.dbern(0.0) == -0.5


@pytest.mark.parametrize("cells", [24, fm.graded(24, 0.05, 10.0)], ids=["uniform", "graded"])
def test_jacobian_matches_finite_differences(cells):
    ctrl = random_control(3)
    sd = fm.SemiDiscretisation(ctrl, 7.0, 2.0, cells)
    rng = np.random.default_rng(0)
    r = np.exp(0.3 * rng.standard_normal(sd.Ny))
    J = sd.jac(0.013, r).toarray()
    Jfd = np.empty_like(J)
    for j in range(sd.Ny):
        e = np.zeros(sd.Ny)
        e[j] = 1e-6
        Jfd[:, j] = (sd.rhs(0.013, r + e) - sd.rhs(0.013, r - e)) / 2e-6
    # central differences with step 1e-6 on entries of size ~1/h^2 = 576: error ~1e-8 relative
    np.testing.assert_allclose(J, Jfd, rtol=0, atol=1e-6 * np.abs(J).max())


def test_one_period_matches_scipy_radau():
    ctrl = random_control(5, L=1, K=1, scale=0.3)
    sd = fm.SemiDiscretisation(ctrl, 3.0, 1.0, 32)
    rT, V, rho, status, _ = sd.period_map(np.ones(sd.Ny), 64)
    assert status == 0
    ref = solve_ivp(sd.rhs, (0.0, sd.period), np.ones(sd.Ny), method="Radau", jac=sd.jac,
                    rtol=1e-12, atol=1e-14, dense_output=True)
    # ESDIRK4 (the default) with 64 steps per period: local error ~ (omega dt)^5 ~ 1e-7 per
    # step, global ~1e-6 of the O(eps) variation; the Radau reference is 1e-12 accurate
    np.testing.assert_allclose(rT, ref.y[:, -1], rtol=0, atol=2e-6)
    t = np.arange(64) * sd.period / 64
    Vref = np.array([sd.velocity(tk, ref.sol(tk)) for tk in t])
    np.testing.assert_allclose(V, Vref, rtol=0, atol=2e-6 / sd.h)


# --------------------------------------------------------------------------------------------
# the equations
@pytest.mark.parametrize("lam", [0.0, 5.0, 300.0])
def test_rhs_is_paper_notes_item7(lam):
    """Eq. (1) discretised equals d_t q = d_yy w + d_y q (d_y w + V) + lam (e^{-2q} - e^{-q}
    + u e^{-q}) (docs/paper-notes.md, note 7, from eq. (12)) up to O(h^2), for a large, nonlinear
    state: this checks the derivation, not only the linearisation."""
    ctrl = random_control(11, L=2, K=1, scale=0.4)
    eps, t = 1.5, 0.021
    errs = []
    for Ny in (32, 64, 128):
        sd = fm.SemiDiscretisation(ctrl, lam, eps, Ny)
        y = sd.y
        q = 0.4 * np.cos(2 * np.pi * y + 0.3) - 0.25 * np.sin(4 * np.pi * y)
        qy = -0.8 * np.pi * np.sin(2 * np.pi * y + 0.3) - np.pi * np.cos(4 * np.pi * y)
        qyy = -1.6 * np.pi**2 * np.cos(2 * np.pi * y + 0.3) + 4 * np.pi**2 * np.sin(4 * np.pi * y)
        s, sy, syy, u = exact_fields(ctrl, t, y, eps)
        _, sy_seam, _, _ = exact_fields(ctrl, t, np.array([0.5]), eps)
        V = -(sy_seam[0] + (-0.8 * np.pi * np.sin(np.pi + 0.3) - np.pi * np.cos(2 * np.pi)))
        item7 = (syy + qyy) + qy * (sy + qy + V) \
            + lam * (np.exp(-2 * q) - np.exp(-q) + u * np.exp(-q))
        r = np.exp(q)
        got = sd.rhs(t, r) / r                    # d_t q = d_t r / r
        errs.append(np.abs(got - item7).max() / np.abs(item7).max())
        assert abs(sd.velocity(t, r) - V) <= 0.05 * abs(V) * (32 / Ny) ** 2
    # second order in h: the error falls by ~4 per halving and is small
    assert 3.5 < errs[0] / errs[1] < 4.5 and 3.5 < errs[1] / errs[2] < 4.5, errs
    assert errs[-1] < 2e-3, errs


@pytest.mark.parametrize("lam", [0.0, 2.0, 100.0])
def test_linearisation_is_eq_first_order(lam):
    """F(1 + eps q1; eps s1, eps u1)/eps -> the semi-discrete eq. (21) written for q1 =
    w1 - s1, d_t q1 = D2 (s1 + q1) + lam (u1 - q1), with an O(eps) remainder; and V/eps -> V1 =
    -(w1_0 - w1_{N-1})/h, the centred form of eq. (22)."""
    ctrl = random_control(2, L=2, K=2)
    Ny, t = 48, 0.037
    h = 1.0 / Ny
    y = -0.5 + (np.arange(Ny) + 0.5) * h
    q1 = np.cos(2 * np.pi * y) + 0.5 * np.sin(6 * np.pi * y + 1.0)
    s1, _, _, u1 = exact_fields(ctrl, t, y, 1.0)
    w1 = s1 + q1
    D2 = lambda a: (np.roll(a, -1) - 2 * a + np.roll(a, 1)) / h**2  # noqa: E731
    lin = D2(w1) + lam * (u1 - q1)
    V1 = -(w1[0] - w1[-1]) / h
    rem, remV = [], []
    for eps in (1e-3, 5e-4, 2.5e-4):
        sd = fm.SemiDiscretisation(ctrl, lam, eps, Ny)
        r = 1 + eps * q1
        rem.append(np.abs(sd.rhs(t, r) / eps - lin).max() / np.abs(lin).max())
        remV.append(abs(sd.velocity(t, r) / eps - V1) / abs(V1))
    # the remainder is first order in eps (the second-order terms of eq. (25)), and small
    assert 1.9 < rem[0] / rem[1] < 2.1 and 1.9 < rem[1] / rem[2] < 2.1, rem
    assert rem[-1] < 5e-3
    assert 1.9 < remV[0] / remV[1] < 2.1 and remV[-1] < 5e-3, remV


@pytest.mark.parametrize("which,lam", [("tw", 0.0), ("gait100", 100.0), ("random", 1.0)])
def test_first_order_velocity_and_cost_are_the_weak_theory(which, lam, gait100):
    ctrl = {"tw": TW, "gait100": gait100, "random": random_control(4)}[which]
    eps, Nt = 1e-3, 64
    sol = fm.periodic_state(ctrl, lam, eps, grid=(Nt, 256))
    ev = gs.evaluate(ctrl, lam)
    _, V1 = ev.V1(Nt)                           # same time points t_n = n T / Nt
    # error: O(eps) from V2 (~1e-4 relative) + O(h^2) grid (~2e-4 at Ny = 256 for l <= 4 modes)
    assert np.abs(sol.V / eps - V1).max() <= 1e-3 * np.abs(V1).max()
    # the full-model power (eq. (18)) is eps^2 C2 (eq. (23)) at leading order; the
    # centred differences on 256 cells leave ~1.5e-4 of the amplitude
    assert abs(sol.cost_mech / eps**2 - ev.C2_mech) <= 5e-4 * ev.amplitude
    assert abs(sol.cost_chem / eps**2 - ev.C2_chem) <= 5e-4 * ev.amplitude


def test_bulk_formula_at_lam0():
    """At lam = 0, <V> = <mean(rho f)> / mean(rho) (f = -d_y s; integrate y times eq. (1)):
    an independent check of the seam velocity at finite amplitude."""
    ctrl = random_control(8, L=2, K=1, scale=0.3)
    eps, gaps = 2.0, []
    for Ny in (96, 192):
        sol = fm.periodic_state(ctrl, 0.0, eps, grid=(64, Ny))
        f = np.array([-exact_fields(ctrl, t, sol.y, eps)[1] for t in sol.t])
        bulk = np.mean(np.mean(sol.rho * f, axis=1) / np.mean(sol.rho, axis=1))
        gaps.append(abs(sol.mean_V - bulk) / abs(bulk))
    # both are second-order approximations of the same number: the gap shrinks ~4x per halving
    # (measured 1.8e-3 at Ny = 96, 4.4e-4 at 192)
    assert gaps[1] < 1e-3 and 3.0 < gaps[0] / gaps[1] < 5.0, gaps


def test_mass_conservation_and_homogeneity_at_lam0():
    ctrl = random_control(9)
    sol = fm.periodic_state(ctrl, 0.0, 2.0, grid=(32, 64))
    # the flux form telescopes: mass is conserved to round-off at every step of the period
    np.testing.assert_allclose(sol.rho.mean(axis=1), 1.0, rtol=0, atol=1e-13)
    # eq. (1) at lam = 0 is homogeneous of degree one in rho: the family of periodic states
    # indexed by the mass has one <V> (to round-off and the 1e-9 periodicity tolerance)
    sol2 = fm.periodic_state(ctrl, 0.0, 2.0, grid=(32, 64), rho0=np.full(64, 2.0))
    assert abs(sol2.mass - 2.0) < 1e-13
    np.testing.assert_allclose(sol2.rho, 2 * sol.rho, rtol=1e-9)
    assert abs(sol2.mean_V - sol.mean_V) <= 1e-9 * abs(sol.mean_V)
    # with turnover the mass is not conserved (a test that would catch a lam = 0 shortcut)
    sol3 = fm.periodic_state(ctrl, 5.0, 2.0, grid=(32, 64))
    assert np.ptp(sol3.rho.mean(axis=1)) > 1e-4


def test_reflection_and_time_shift_symmetry():
    ctrl = random_control(12)
    lam, eps, grid = 3.0, 1.5, (32, 64)
    sol = fm.periodic_state(ctrl, lam, eps, grid=grid)
    # y -> -y maps the cell grid onto itself and reverses the motion (P2 odd in the reflection): exact
    mirror = fm.periodic_state(ctrl.reflected(), lam, eps, grid=grid)
    assert abs(mirror.mean_V + sol.mean_V) <= 1e-10 * abs(sol.mean_V)
    # a time shift by whole steps gives the same discrete periodic orbit, rotated
    dt = ctrl.period / grid[0]
    shifted = fm.periodic_state(ctrl.time_shifted(5 * dt), lam, eps, grid=grid)
    np.testing.assert_allclose(shifted.V, np.roll(sol.V, -5), rtol=0,
                               atol=1e-9 * np.abs(sol.V).max())


# --------------------------------------------------------------------------------------------
# convergence to the weak-actuation theory (the decisive check)
def _eps_study(ctrl, lam, grid, eps_values):
    P = np.array([fm.periodic_state(ctrl, lam, e, grid=grid).P2_estimate for e in eps_values])
    P2h = fm.weak_limit(ctrl, lam, grid=grid)
    orders = [math.log((P[i] - P2h) / (P[i + 1] - P2h)) / math.log(2) for i in range(len(P) - 1)]
    return P, P2h, orders


def test_travelling_wave_at_lam0_tends_to_P2():
    eps_values = [0.8, 0.4, 0.2, 0.1]
    P, P2h, orders = _eps_study(TW, 0.0, (48, 192), eps_values)
    print("\ntravelling wave, lam = 0, grid (48, 192): P2 exact", P2_TW, "eps -> 0 on grid", P2h)
    for e, p in zip(eps_values, P):
        print(f"  eps = {e:4}: <V>/eps^2 = {p:.8f}, minus grid limit {p - P2h:+.3e}")
    print("  measured orders of the eps correction:", np.round(orders, 3))
    # the wave has one harmonic, so <V>(eps) is even in eps (eps -> -eps is a half-period shift):
    # the correction is O(eps^2); measured ~2.00 (threshold allows the O(eps^4) term at eps 0.8)
    assert all(1.9 < p < 2.1 for p in orders), orders
    # it is small and negative: <V>/eps^2 = P2 (1 - 0.0125 eps^2 + ...) for this wave
    assert np.all(P < P2h) and abs(P[-1] / P2h - 1) < 2e-4
    # the eps -> 0 limit on the grid is the exact P2 = 1/(4 pi) up to the O(h^2) grid error
    # (measured 1.6e-3 (64/Ny)^2 relative: 1.8e-4 at Ny = 192)
    assert abs(P2h / P2_TW - 1) < 3e-4
    assert abs(P[-1] / P2_TW - 1) < 5e-4


def test_optimised_gait_at_lam100_tends_to_P2(gait100):
    P2 = gs.evaluate(gait100, 100.0).P2
    eps_values = [0.8, 0.4, 0.2, 0.1]
    P, P2h, orders = _eps_study(gait100, 100.0, (64, 256), eps_values)
    print("\noptimum of Basis(L=4, K=1), lam = 100, grid (64, 256): P2 exact", P2,
          "eps -> 0 on grid", P2h)
    for e, p in zip(eps_values, P):
        print(f"  eps = {e:4}: <V>/eps^2 = {p:.8f}, minus grid limit {p - P2h:+.3e}")
    print("  measured orders of the eps correction:", np.round(orders, 3))
    # one harmonic again (K = 1): O(eps^2) correction, measured 1.99
    assert all(1.9 < p < 2.1 for p in orders), orders
    assert abs(P[-1] / P2h - 1) < 1e-3
    # grid limit vs exact P2: at lam = 100 the time error dominates (5e-5 at Nt = 64)
    assert abs(P2h / P2 - 1) < 2e-4
    assert abs(P[-1] / P2 - 1) < 1e-3


def test_eps_limit_on_the_grid_against_the_fd_weak_solver(gait100):
    """The eps -> 0 limit of the full model on Ny cells and the FD weak-theory P2 on Ny nodes
    (gaitsearch.fd, an independent discretisation of eqs. (21), (26),
    perf_2) are two O(h^2) approximations of the same P2: their gap falls ~4x per halving.  At
    the sizes used here the eps effect at eps = 0.1 (1e-4 relative) is smaller than either grid
    error (2.5e-4 for FD at Ny = 256), which is why the eps study compares with the limit on
    the same discretisation."""
    for ctrl, lam in ((TW, 0.0), (gait100, 100.0)):
        gaps = []
        for Ny in (64, 128, 256):
            # FD time-converged (its cost does not depend on Nt for a modal control); the full
            # model at Nt = 128 (time error < 1e-5)
            fd = gs.evaluate(ctrl, lam, method="fd", grid=(4096, Ny)).P2
            gaps.append(abs(fm.weak_limit(ctrl, lam, grid=(128, Ny)) - fd) / abs(fd))
        assert 3.5 < gaps[0] / gaps[1] < 4.5 and 3.5 < gaps[1] / gaps[2] < 4.5, gaps
        assert gaps[-1] < 1e-3, gaps


def test_two_harmonic_control_has_first_order_eps_correction():
    """With harmonics k = 1 and 2, cubic terms have a nonzero time mean and <V>/eps^2 - P2 is
    O(eps): the order measured from three eps values is ~1, not 2."""
    ctrl = random_control(0, L=2, K=2, scale=0.1)
    P = [fm.periodic_state(ctrl, 1.0, e, grid=(64, 64)).P2_estimate for e in (0.4, 0.2, 0.1)]
    assert 0.8 < observed_order(P) < 1.2, observed_order(P)


def test_grid_convergence():
    eps = 0.5
    Py = [fm.mean_velocity(TW, 0.0, eps, grid=(64, Ny)) for Ny in (32, 64, 128)]
    Pt = [fm.mean_velocity(TW, 0.0, eps, grid=(Nt, 64)) for Nt in (8, 16, 32)]
    print("\ngrid convergence, travelling wave, lam = 0, eps = 0.5: order in y",
          observed_order(Py), "order in t", observed_order(Pt))
    # finite volumes with Scharfetter-Gummel fluxes and the centred seam velocity: order 2
    assert 1.9 < observed_order(Py) < 2.1
    # ESDIRK4 (the default stepper): order 4 (measured 3.96 from Nt = 8, 16, 32)
    assert 3.6 < observed_order(Pt) < 4.6
    # at lam = 100 the problem is stiff and SDIRK4 shows the usual order reduction towards its
    # stage order; still better than 3 (measured 3.7 from Nt = 32, 64, 128).  ESDIRK4's error
    # is 1e-9 relative already at 32 steps, where differences of successive values are erratic
    # in sign; from 64 steps it is in its asymptotic range (measured 3.5)
    sw = gs.limits.standing_wave()
    for A, ladder in ((fm.SDIRK4_A, (32, 64, 128)), (fm.ESDIRK4_A, (64, 128, 256))):
        Ps = [fm.mean_velocity(sw, 100.0, eps, grid=(Nt, 64), tableau=A) for Nt in ladder]
        assert observed_order(Ps) > 3.0


def test_stage_order_2_removes_the_order_reduction_at_large_lambda():
    """Where the reaction is stiff over a step (lam = 1e4, lam dt = 10 .. 40 here), SDIRK4
    (stage order 1) loses its order and ESDIRK4 (stage order 2) does not: both against the
    periodic state on 1024 steps (where the two steppers agree to 1e-6: the reference is not
    the method's own), standing wave at eps = 0.5 on 64 graded cells.  Measured: SDIRK4 8.7e-4,
    2.3e-4, 6.2e-5 (order 1.9 over the two doublings), ESDIRK4 2.0e-5, 2.3e-6, 1.4e-7 (3.6) at
    16, 32, 64 steps."""
    sw, lam, eps, cells = gs.limits.standing_wave(), 1e4, 0.5, fm.graded(64, 0.15, 1 / 0.3)
    refs = [fm.mean_velocity(sw, lam, eps, grid=(1024, cells), tableau=A)
            for A in (fm.ESDIRK4_A, fm.SDIRK4_A)]
    assert abs(refs[0] - refs[1]) < 1e-6 * abs(refs[0])
    err = {name: np.array([abs(fm.mean_velocity(sw, lam, eps, grid=(Nt, cells), tableau=A)
                               - refs[0]) / abs(refs[0]) for Nt in (16, 32, 64)])
           for name, A in (("E", fm.ESDIRK4_A), ("S", fm.SDIRK4_A))}
    order = {k: math.log(e[0] / e[2]) / math.log(4.0) for k, e in err.items()}
    assert order["E"] > 3.0 and order["S"] < 2.5
    assert np.all(err["E"] < err["S"] / 30)


def test_periodic_state_at_small_lambda():
    """lam = 0.5: the uniform mode decays by only exp(-lam T) = 0.92 per period; Anderson
    acceleration reaches the stated criterion anyway, and the state is periodic."""
    ctrl = random_control(6, L=1, K=1, scale=0.3)
    eps = 1.0
    sol = fm.periodic_state(ctrl, 0.5, eps, grid=(32, 64))
    assert sol.periods < 40 and sol.residual <= 1e-9 * eps**2
    sd = fm.SemiDiscretisation(ctrl, 0.5, eps, 64)
    rT, V, _, status, _ = sd.period_map(sol.rho[0], 32)
    assert status == 0 and np.abs(rT - sol.rho[0]).max() <= 1e-9 * eps**2
    assert abs(V.mean() - sol.mean_V) <= 1e-8 * abs(sol.mean_V)
    with pytest.raises(fm.PeriodicStateError, match="no periodic state after 10 periods"):
        fm.periodic_state(ctrl, 0.5, eps, grid=(32, 64), anderson=0, max_periods=10)


# --------------------------------------------------------------------------------------------
# errors
def test_density_collapse_and_blow_up_are_errors_not_nan():
    with pytest.raises(fm.DensityCollapseError, match="rho_floor") as info:
        fm.periodic_state(TW, 0.0, 4.0, grid=(32, 64), rho_floor=0.5)   # rho_min = 0.41 there
    assert 0 < info.value.rho <= 0.5 and -0.5 <= info.value.y <= 0.5
    with pytest.raises(fm.DensityBlowUpError, match="rho_ceiling"):
        fm.periodic_state(gs.limits.standing_wave(), 100.0, 2.0, grid=(32, 64), rho_ceiling=2.0)
    # a control strong enough to empty part of the body: rho/rho_tilde < 1e-6 at eps = 48
    with pytest.raises(fm.DensityCollapseError):
        fm.periodic_state(TW, 0.0, 48.0, grid=(64, 256))
    # up to and beyond breakdown: a finite answer or a FullModelError, never NaN
    for eps in (8.0, 32.0, 64.0):
        try:
            V = fm.mean_velocity(gs.limits.standing_wave(), 1.0, eps, grid=(32, 128))
        except fm.FullModelError:
            continue
        assert math.isfinite(V)


@pytest.mark.parametrize("eps", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_eps(eps):
    with pytest.raises(ValueError, match="eps"):
        fm.mean_velocity(TW, 0.0, eps)


def test_bad_input():
    with pytest.raises(TypeError, match="eps"):
        fm.mean_velocity(TW, 0.0, True)
    with pytest.raises(TypeError, match="eps"):
        fm.mean_velocity(TW, 0.0, "0.1")
    for lam in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="lam"):
            fm.mean_velocity(TW, lam, 0.1)
    with pytest.raises(TypeError, match="Control"):
        fm.mean_velocity(np.zeros(8), 0.0, 0.1)
    for grid, exc in (((32,), ValueError), ((2, 64), ValueError), ((32, 4), ValueError),
                      ((32.0, 64), TypeError)):
        with pytest.raises(exc):
            fm.mean_velocity(TW, 0.0, 0.1, grid=grid)
    with pytest.raises(ValueError, match="under-resolve"):
        fm.mean_velocity(random_control(0, L=4, K=1), 0.0, 0.1, grid=(32, 12))
    with pytest.raises(ValueError, match="rho0"):
        fm.periodic_state(TW, 0.0, 0.1, grid=(32, 64), rho0=np.ones(10))
    with pytest.raises(ValueError, match="rho0"):
        fm.periodic_state(TW, 0.0, 0.1, grid=(32, 64), rho0=-np.ones(64))
    with pytest.raises(ValueError, match="tol"):
        fm.periodic_state(TW, 0.0, 0.1, grid=(32, 64), tol=0.0)
    with pytest.raises(ValueError, match="max_periods"):
        fm.periodic_state(TW, 0.0, 0.1, grid=(32, 64), max_periods=0)


# --------------------------------------------------------------------------------------------
# graded cells
def test_graded_cells_equidistribute_the_monitor():
    """Faces and centres are the images of uniform points under the inverse of the monitor's
    closed-form integral M(d) = d + A ell (1 - e^{-d/ell}): equal monitor mass per cell, the
    seam spacing h_bulk/(1 + A), symmetric about y = 0, widths summing to 1."""
    N, ell, A = 200, 0.01, 50.0
    g = fm.graded(N, ell, A)
    M = lambda d: d + A * ell * (1 - np.exp(-d / ell))  # noqa: E731
    d = 0.5 - np.abs(g.faces)                           # distance of each face to the seam
    left = g.faces <= 0
    mass = np.diff(M(d[left]))                          # monitor mass of the left half's cells
    np.testing.assert_allclose(mass, 2 * M(0.5) / N, rtol=1e-10)
    np.testing.assert_allclose(g.faces, -g.faces[::-1], atol=1e-15)
    np.testing.assert_allclose(g.y, -g.y[::-1], atol=1e-15)
    assert abs(g.hc.sum() - 1) < 1e-14 and np.all(g.hc > 0)
    # spacing at the seam and in the bulk: h_bulk / (1 + A) and h_bulk = 2 M(1/2) / N (to the
    # first order in the cell: the monitor varies by e^{-h/ell} across the seam cell)
    h_bulk = 2 * M(0.5) / N
    assert abs(g.hc[0] / (h_bulk / (1 + A)) - 1) < 0.05
    assert abs(g.hc[N // 2] / h_bulk - 1) < 1e-6
    # centres are the images of the half-integer points: dc across the seam is symmetric
    assert abs(g.dc[-1] - 2 * (g.y[0] + 0.5)) < 1e-15
    with pytest.raises(ValueError, match="even"):
        fm.graded(201, ell, A)
    with pytest.raises(ValueError, match="A"):
        fm.graded(200, ell, -1.0)


def test_graded_cells_keep_second_order_mass_and_symmetry():
    """On a graded grid (a smooth map of uniform cells) the finite volumes stay second order
    in 1/N: three graded grids N, 2N, 4N give the observed order ~2 (measured 1.95 from N = 96;
    1.77 from N = 48, where the seam cells are still pre-asymptotic); the mass sum(hc rho) is
    conserved at lam = 0 and reflection is exact (the grid is symmetric)."""
    ctrl = random_control(21, L=3, K=1, scale=0.3)
    lam, eps, Nt = 50.0, 0.5, 32
    P = [fm.mean_velocity(ctrl, lam, eps, grid=(Nt, fm.graded(N, 0.03, 20.0)))
         for N in (96, 192, 384)]
    assert 1.85 < observed_order(P) < 2.15, observed_order(P)
    g = fm.graded(64, 0.03, 20.0)
    sol = fm.periodic_state(ctrl, 0.0, 2.0, grid=(32, g))
    np.testing.assert_allclose(sol.rho @ g.hc, 1.0, rtol=0, atol=1e-13)
    mirror = fm.periodic_state(ctrl.reflected(), 0.0, 2.0, grid=(32, g))
    assert abs(mirror.mean_V + sol.mean_V) <= 1e-10 * abs(sol.mean_V)


@pytest.fixture(scope="module")
def fourier64():
    """Certified optima of the Fourier basis Basis(L=64) (edge layers at the seam)."""
    return {lam: gs.optimize(gs.Basis(L=64), lam).control for lam in (1e2, 1e4, 1e6)}


@pytest.mark.parametrize("lam", [1e2, 1e4, 1e6])
def test_default_grid_resolves_the_edge_layer_optima(lam, fourier64):
    """At the L = 64 Fourier optima the default grid (graded, 634 cells) gives <V>/eps^2 -> P2
    (exact spectral, eq. (27)) within 1e-4 (measured 2.3e-5, 1.4e-6, 1.6e-5 at eps = 1e-3,
    where the amplitude effect is ~1e-7), and the correction at eps = 0.1, 0.05 is second
    order in eps (one harmonic: <V>(eps) is even in eps).  A uniform grid of as many cells is
    worse by 10-30 at lam >= 1e4 (measured in benchmarks/bench_full_model.py)."""
    ctrl = fourier64[lam]
    P2 = gs.evaluate(ctrl, lam).P2
    dev = {e: fm.periodic_state(ctrl, lam, e).P2_estimate / P2 - 1 for e in (1e-3, 0.05, 0.1)}
    assert abs(dev[1e-3]) < 1e-4, dev
    p = math.log((dev[0.1] - dev[1e-3]) / (dev[0.05] - dev[1e-3])) / math.log(2)
    assert 1.8 < p < 2.2, (p, dev)


# --------------------------------------------------------------------------------------------
# the periodic state at small eps
@pytest.mark.parametrize("lam", [100.0, 1e6])
def test_small_eps_reaches_the_periodic_state(lam, gait100):
    """Down to eps = 1e-4 the state converges (the deviation v = rho/rho_tilde - 1 keeps its
    digits, the Newton and periodicity tests are relative to its size) and <V>/eps^2 follows
    P2_h (1 + c eps^2): the differences between eps = 1e-2, 1e-3, 1e-4 fall by 100 per decade."""
    grid = (96, 128)
    P = [fm.periodic_state(gait100, lam, e, grid=grid).P2_estimate for e in (1e-2, 1e-3, 1e-4)]
    d1, d2 = P[0] - P[1], P[1] - P[2]
    assert abs(d2) < 1e-7 * abs(P[2])
    assert 80 < d1 / d2 < 120, (d1, d2)
    # the case: the default grid at lam = 100, eps = 0.01
    sol = fm.periodic_state(gait100, 100.0, 0.01)
    assert sol.converged == "tol" and sol.residual <= 1e-9 * 0.01**2


def test_roundoff_stagnation_is_accepted_and_advice_names_only_what_is_off(gait100):
    """A tolerance below what one period can reach ends at the round-off stagnation test (the
    defect stopped falling and lies below the bound 64 u Nt max|v|); a period map that is still
    converging when max_periods runs out says to raise max_periods, and names anderson only
    when it is off."""
    from gaitsearch.full_model import solver

    sol = fm.periodic_state(gait100, 100.0, 0.01, grid=(32, 64), tol=1e-30)
    assert sol.converged == "roundoff"
    bound = solver.ROUNDOFF_FACTOR * solver.UNIT_ROUNDOFF * 32 * np.abs(sol.rho[0] - 1).max()
    assert 0 <= sol.residual <= bound
    ctrl = random_control(6, L=1, K=1, scale=0.3)
    with pytest.raises(fm.PeriodicStateError, match="raise max_periods") as info:
        fm.periodic_state(ctrl, 0.5, 1.0, grid=(32, 64), max_periods=3)
    assert "anderson" not in str(info.value)
    with pytest.raises(fm.PeriodicStateError, match="anderson > 0"):
        fm.periodic_state(ctrl, 0.5, 1.0, grid=(32, 64), anderson=0, max_periods=3)


# --------------------------------------------------------------------------------------------
# large amplitude (the gradients: tests/test_full_model_adjoint.py; the optimiser, which runs
# on the spectral-element periodic state: tests/test_full_model_optimum.py)
def test_default_grid_holds_its_tolerance_at_large_eps():
    """At eps = 32 the certified ansatz optimum (lambda = 0) drives the density over a log range
    of about 14 (rho from 5e-6 to 6.6), where 48 steps per period are 2.1e-4 off; the default
    resolution adds steps for that range (resolution.py, "Large amplitude") and must then be
    within the default tolerance 1e-4 of the grid limit.  Reference: Richardson extrapolation
    (second order in the cell width) of 1268 and 2536 uniform cells at 192 steps (time error
    about 1e-6 there: 2.1e-4 at 48 steps, fourth order)."""
    ctrl = gs.optimize(gs.Basis(), 0.0).control
    eps = 32.0
    sol = fm.periodic_state(ctrl, 0.0, eps)
    coarse, fine = (fm.mean_velocity(ctrl, 0.0, eps, grid=(192, N)) for N in (1268, 2536))
    reference = (4 * fine - coarse) / 3
    assert sol.grid[0] > fm.default_grid(ctrl, 0.0)[0]
    assert abs(sol.mean_V / reference - 1) < 1e-4
    assert abs(fine / reference - 1) < 1e-5           # the extrapolation is a small correction


# --------------------------------------------------------------------------------------------
# the cost's chemical part and the time steps chosen from the tolerance
def test_chemical_cost_carries_no_lam_amplified_time_error():
    """The chemical cost in the form of kernels.chemical_density (summed by parts in y and t)
    against the direct form integrated by scipy's Radau as one more component ``dQ/dt = lam
    sum_k hc_k u_k (u_k + 1/r_k - 1)`` (an independent integrator of the same
    semi-discretisation, one period from the periodic state: at lam = 1e6 the start's
    transient decays within 1e-5 of the period; rtol 1e-6 and 1e-7 agree to 1e-11).  The bulk
    is quasi-static there, ``u - v/(1+v) = O(omega/lam)``, and the direct form on the SDIRK4
    step points carries lam times the time error of v: measured 14% off at 48 steps, against
    1.65e-5 for the summed-by-parts form (on ESDIRK4's, the default stepper, whose time error
    of v is far smaller there, the direct form is 1.7e-4 off and the summed form 2.6e-8)."""
    import scipy.sparse as sparse

    lam, eps = 1e6, 0.5
    ctrl = gs.optimize(gs.Basis(L=4, K=1), lam).control
    sol, default = (fm.periodic_state(ctrl, lam, eps, grid=(48, 64), tableau=A)
                    for A in (fm.SDIRK4_A, None))
    sd = fm.SemiDiscretisation(ctrl, lam, eps, sol.cells)
    N = sd.Ny

    def u_at(t):
        return sd.fields([t])[1][0]

    def rhs(t, y):
        r, u = y[:N], u_at(t)
        return np.append(sd.rhs(t, r), lam * np.sum(sd.hc * u * (u + 1.0 / r - 1.0)))

    def jac(t, y):
        r, u = y[:N], u_at(t)
        row = sparse.csr_matrix((-lam * sd.hc * u / r**2).reshape(1, N))
        return sparse.bmat([[sd.jac(t, r), None], [row, sparse.csr_matrix((1, 1))]],
                           format="csc")
    ref = solve_ivp(rhs, (0.0, sd.period), np.append(1.0 + sol.deviation, 0.0), method="Radau",
                    jac=jac, rtol=1e-6, atol=1e-12)
    chem_ref = ref.y[N, -1] / sd.period
    assert abs(sol.cost_chem - chem_ref) < 1e-4 * abs(sol.cost)
    assert abs(default.cost_chem - chem_ref) < 1e-4 * abs(default.cost)
    _, u = sd.fields(sol.t)
    v = sol.rho - 1.0
    direct = lam * np.mean((u * (u - v / (1.0 + v))) @ sd.hc)
    assert abs(direct - chem_ref) > 1e-2 * abs(sol.cost)


@pytest.mark.parametrize("lam", [0.0, 100.0, 1e4, 1e5, 1e6])
def test_default_steps_hold_half_the_tolerance(lam):
    """The default steps (resolution.py, "Steps": the fewest with the modelled time error at
    most tol/2 = 5e-5) against four times as many on the same cells, for <V> and the cost, at
    the certified optimum of Basis(L=4, K=1) at eps = 0.5 (a gait outside the calibration
    set; measured with ESDIRK4 on 20, 23, 23, 21, 21 steps: 1.5e-5, 3.5e-6, 7.0e-6, 9.7e-7,
    9.5e-8 in <V>, at most 1.2e-5 in C; with SDIRK4 and its rule, on 22 .. 352 steps, 1.7e-5,
    4.7e-6, 1.3e-5, 1.7e-5, 6.4e-6 and 2.5e-5).  Four times the steps are at least 2.5 times
    more accurate (order >= 0.66, measured >= 1 everywhere; with ESDIRK4 the difference to 16
    times the steps is the same to 1e-6), so the difference bounds the error within a factor
    1.7."""
    ctrl = gs.optimize(gs.Basis(L=4, K=1), lam).control
    sol = fm.periodic_state(ctrl, lam, 0.5)
    fine = fm.periodic_state(ctrl, lam, 0.5, grid=(4 * sol.grid[0], sol.cells))
    assert sol.grid[0] == fm.default_grid(ctrl, lam)[0]
    assert abs(sol.mean_V / fine.mean_V - 1) < 5e-5
    assert abs(sol.cost / fine.cost - 1) < 5e-5


def test_step_doubling_resolves_a_large_amplitude_at_large_lambda():
    """At lambda = 1e6 the continuum optimum's density at eps = 2.4 spans a log range of 5.6;
    the small-amplitude steps times time_sharpness**(1/4) (68) are 3e-4 off in <V> (measured),
    so periodic_state doubles them until <V> and the cost settle (resolve_steps, 552 steps);
    the result is then within tol/2 = 5e-5 of four times its steps (measured 2.3e-6)."""
    lam, eps = 1e6, 2.4
    ctrl = gs.continuum_optimum(lam).control
    sol = fm.periodic_state(ctrl, lam, eps)
    assert sol.grid[0] >= 2 * fm.default_grid(ctrl, lam, log_range=5.5)[0]
    fine = fm.periodic_state(ctrl, lam, eps, grid=(4 * sol.grid[0], sol.cells))
    assert abs(sol.mean_V / fine.mean_V - 1) < 5e-5
    assert abs(sol.cost / fine.cost - 1) < 5e-5
