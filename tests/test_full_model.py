"""The full nonlinear model (gaitsearch.full_model) against the weak-actuation theory and its
own exact properties.

What is checked, and against what (the discretisation itself, its convergence and the
independent reference: tests/test_full_model_periodic.py, tests/test_full_model_reference.py):

* the first order: V/eps and the cost/eps**2 at small eps against the weak theory's exact V1
  and C2 (the spectral solver, another discretisation);
* exact properties at finite amplitude: the lam = 0 bulk formula for <V> (an independent check
  of the seam velocity), unit mass at every time at lam = 0, reflection and time-shift
  symmetry;
* the decisive check: <V>/eps**2 -> P2 for the travelling wave at lam = 0 (P2 = 1/(4 pi)) and
  for the certified optimum of the L <= 4 basis at lam = 100, with the measured order of the
  correction in eps; O(eps) where two harmonics give the cubic terms a mean;
* errors: bad input, the removed options and names, density collapse and blow-up as
  exceptions, never NaN.
"""
import math

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model.elements import element_count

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


def exact_drift(ctrl, t, y, eps):
    """``f = -d_y (eps s1)`` at (t, y) from the control's spectrum."""
    L, K = ctrl.basis.L, ctrl.basis.K
    ls = np.arange(-L, L + 1)
    et = np.exp(1j * ctrl.omega * t * np.arange(1, K + 1))
    ey = 2j * np.pi * ls[:, None] * np.exp(2j * np.pi * np.outer(ls, y))
    return -eps * np.real(et @ ctrl.spectrum[0] @ ey)


@pytest.mark.parametrize("which,lam", [("tw", 0.0), ("gait100", 100.0), ("random", 1.0)])
def test_first_order_velocity_and_cost_are_the_weak_theory(which, lam, gait100):
    ctrl = {"tw": TW, "gait100": gait100, "random": random_control(4)}[which]
    eps, Nt = 1e-3, 33
    sol = fm.periodic_state(ctrl, lam, eps, grid=(Nt, 12))
    ev = gs.evaluate(ctrl, lam)
    _, V1 = ev.V1(Nt)                           # same time points t_n = n T / Nt
    # what is left is eps V2 (the discretisation's error is below 1e-9 on this grid)
    assert np.abs(sol.V / eps - V1).max() <= 2e-3 * np.abs(V1).max()
    # the full-model power (eq. (18)) is eps^2 C2 (eq. (23)) up to O(eps) relative
    assert abs(sol.cost_mech / eps**2 - ev.C2_mech) <= 2e-3 * ev.amplitude
    assert abs(sol.cost_chem / eps**2 - ev.C2_chem) <= 2e-3 * ev.amplitude


def test_bulk_formula_at_lam0():
    """At lam = 0, <V> = <int(rho f)> / int(rho) (f = -d_y s; integrate y times eq. (1)): an
    independent check of the seam velocity at finite amplitude (eps = 2, rho from 0.4 to 2)."""
    ctrl = random_control(8, L=2, K=1, scale=0.3)
    sol = fm.periodic_state(ctrl, 0.0, 2.0, tol=1e-10)
    W = sol.mesh.W
    f = np.array([exact_drift(ctrl, t, sol.y, 2.0) for t in sol.t])
    bulk = np.mean((sol.rho * f) @ W / (sol.rho @ W))
    assert sol.rho_min < 0.7 and sol.rho_max > 1.4
    assert sol.mean_V == pytest.approx(bulk, rel=1e-9)


def test_unit_mass_at_every_time_at_lam0_and_turnover_changes_it():
    ctrl = random_control(9)
    sol = fm.periodic_state(ctrl, 0.0, 2.0, grid=(25, 10))
    # the flux form conserves the mass; the solver fixes it to 1
    np.testing.assert_allclose(sol.rho @ sol.mesh.W, 1.0, rtol=0, atol=1e-12)
    sol3 = fm.periodic_state(ctrl, 5.0, 2.0, grid=(25, 10))
    assert np.ptp(sol3.rho @ sol3.mesh.W) > 1e-4


def test_reflection_and_time_shift_symmetry():
    ctrl = random_control(12)
    lam, eps, grid = 3.0, 1.5, (25, 10)
    sol = fm.periodic_state(ctrl, lam, eps, grid=grid)
    # y -> -y maps the equal elements onto themselves and reverses the motion (P2 odd): exact
    mirror = fm.periodic_state(ctrl.reflected(), lam, eps, grid=grid)
    assert abs(mirror.mean_V + sol.mean_V) <= 1e-10 * abs(sol.mean_V)
    # a time shift by whole time points gives the same discrete periodic state, rotated
    dt = ctrl.period / grid[0]
    shifted = fm.periodic_state(ctrl.time_shifted(5 * dt), lam, eps, grid=grid)
    np.testing.assert_allclose(shifted.V, np.roll(sol.V, -5), rtol=0,
                               atol=1e-9 * np.abs(sol.V).max())


def test_state_between_time_points_is_its_trigonometric_interpolant():
    """at_times at the time points returns the state; between them it agrees with the state
    of a grid whose points fall there (3 Nt points), to the discretisation's error."""
    sol = fm.periodic_state(TW, 0.0, 0.8, grid=(21, 12))
    v, V = sol.at_times(sol.t)
    np.testing.assert_allclose(v, sol.deviation, atol=1e-13)
    np.testing.assert_allclose(V, sol.V, atol=1e-13)
    fine = fm.periodic_state(TW, 0.0, 0.8, grid=(63, 12))
    v, V = sol.at_times(fine.t)
    assert np.abs(V - fine.V).max() < 1e-7 * np.abs(fine.V).max()
    assert np.abs(v - fine.deviation).max() < 1e-7 * np.abs(fine.deviation).max()


# --------------------------------------------------------------------------------------------
# convergence to the weak-actuation theory (the decisive check)
def _eps_study(ctrl, lam, eps_values):
    P = np.array([fm.periodic_state(ctrl, lam, e, tol=1e-10).P2_estimate for e in eps_values])
    orders = [observed_order(P[i:i + 3]) for i in range(len(P) - 2)]
    rich = (4 * P[-1] - P[-2]) / 3                     # Richardson in eps^2
    return P, orders, rich


def test_travelling_wave_at_lam0_tends_to_P2():
    P, orders, rich = _eps_study(TW, 0.0, [0.8, 0.4, 0.2, 0.1])
    # the wave has one harmonic, so <V>(eps) is even in eps (eps -> -eps is a half-period shift):
    # the correction is O(eps^2) (threshold allows the O(eps^4) term at eps 0.8)
    assert all(1.9 < p < 2.1 for p in orders), orders
    # small and negative: <V>/eps^2 = P2 (1 - 0.0125 eps^2 + ...) for this wave
    assert np.all(P < P2_TW) and abs(P[-1] / P2_TW - 1) < 2e-4
    assert rich == pytest.approx(P2_TW, rel=1e-6)       # what is left: O(eps^4), 1.1e-7
    # the weak limit of the discretisation: (<V>(eps) + <V>(-eps)) / (2 eps^2) at eps = 1e-2
    # keeps the eps^2 term of a one-harmonic gait (about -0.013 eps^2 relative here)
    assert fm.weak_limit(TW, 0.0, tol=1e-10) == pytest.approx(P2_TW, rel=2e-6)


def test_optimised_gait_at_lam100_tends_to_P2(gait100):
    P2 = gs.evaluate(gait100, 100.0).P2
    P, orders, rich = _eps_study(gait100, 100.0, [0.8, 0.4, 0.2, 0.1])
    assert all(1.9 < p < 2.1 for p in orders), orders        # one harmonic: O(eps^2)
    assert rich == pytest.approx(P2, rel=1e-6)
    assert fm.weak_limit(gait100, 100.0, tol=1e-10) == pytest.approx(P2, rel=1e-5)


def test_two_harmonic_control_has_first_order_eps_correction():
    """With harmonics k = 1 and 2, cubic terms have a nonzero time mean and <V>/eps^2 - P2 is
    O(eps): the order measured from three eps values is ~1, not 2."""
    ctrl = random_control(0, L=2, K=2, scale=0.1)
    P = [fm.periodic_state(ctrl, 1.0, e, tol=1e-9).P2_estimate for e in (0.4, 0.2, 0.1)]
    assert 0.8 < observed_order(P) < 1.2, observed_order(P)


@pytest.mark.parametrize("lam", [100.0, 1e6])
def test_small_eps_keeps_full_relative_precision(lam, gait100):
    """The unknown is the deviation r - 1, so eps = 1e-4 is as accurate as eps = 1e-2."""
    P = [fm.periodic_state(gait100, lam, e, grid=(13, 10)).P2_estimate for e in (1e-4, 1e-2)]
    limit = fm.weak_limit(gait100, lam, grid=(13, 10), eps=1e-3)
    assert abs(P[0] / limit - 1) < 1e-7 and abs(P[1] / limit - 1) < 1e-3


@pytest.mark.parametrize("lam", [1e3, 1e4])
def test_fourier_control_at_fast_turnover_is_graded_into_its_edge_layers(lam):
    """Fast turnover gives the density of a smooth Fourier control edge layers of width
    lam^-1/2 (the weak theory's too, eq. (21)); the elements are graded into them, so the
    travelling wave's <V>/eps^2 at eps = 0.05 is its weak P2 (the spectral solver, another
    discretisation) to the O(eps^2) correction (measured 4.4e-6 at lam = 1e3, 4e-9 at 1e4,
    where P2 has fallen to 1e-8 of its lam = 0 value)."""
    sol = fm.periodic_state(TW, lam, 0.05)
    P2 = gs.evaluate(TW, lam).P2
    assert abs(sol.P2_estimate / P2 - 1) < 1e-5
    assert sol.mesh.E > 4 and sol.mesh.h.min() <= lam**-0.5
    assert element_count(TW, lam) == sol.mesh.E
    assert sol.error_estimate <= 1e-4


# --------------------------------------------------------------------------------------------
# errors
def test_density_collapse_and_blow_up_are_errors_not_nan():
    with pytest.raises(fm.DensityCollapseError, match="rho_floor") as info:
        fm.periodic_state(TW, 0.0, 4.0, rho_floor=0.5)              # rho_min = 0.41 there
    assert 0 < info.value.rho <= 0.5 and -0.5 <= info.value.y <= 0.5
    with pytest.raises(fm.DensityBlowUpError, match="rho_ceiling"):
        fm.periodic_state(gs.limits.standing_wave(), 100.0, 2.0, rho_ceiling=2.0)
    # up to and beyond breakdown: a finite answer or a FullModelError, never NaN
    for eps in (8.0, 32.0, 64.0):
        try:
            V = fm.mean_velocity(gs.limits.standing_wave(), 1.0, eps, grid=(25, 8))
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
    for lam in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="lam"):
            fm.mean_velocity(TW, lam, 0.1)
    with pytest.raises(TypeError, match="Control"):
        fm.mean_velocity(np.zeros(8), 0.0, 0.1)
    for grid, exc in (((33,), ValueError), ((1, 8), ValueError), ((33, 1), ValueError),
                      ((33.0, 8), TypeError)):
        with pytest.raises(exc):
            fm.mean_velocity(TW, 0.0, 0.1, grid=grid)
    with pytest.raises(ValueError, match="tol"):
        fm.periodic_state(TW, 0.0, 0.1, tol=0.0)
    with pytest.raises(ValueError, match="rho_ceiling"):
        fm.periodic_state(TW, 0.0, 0.1, rho_ceiling=1.0)


def test_options_and_names_of_the_finite_volume_stepper_say_what_replaces_them():
    for name, hint in (("tableau", "no time stepper"), ("rho0", "start="),
                       ("max_periods", "max_iterations"), ("cells", r"grid=\(Nt, p\)")):
        with pytest.raises(TypeError, match=hint):
            fm.periodic_state(TW, 0.0, 0.1, **{name: None})
    with pytest.raises(TypeError, match="unknown option 'colour'"):
        fm.mean_velocity(TW, 0.0, 0.1, colour=1)
    for name in ("default_grid", "SemiDiscretisation", "CellGrid", "ESDIRK4_A",
                 "tangent_gradient"):
        with pytest.raises(AttributeError, match="finite-volume solver"):
            getattr(fm, name)
    with pytest.raises(AttributeError, match="no attribute"):
        fm.no_such_name
