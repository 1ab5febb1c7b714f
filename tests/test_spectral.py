"""The exact spectral evaluator against hand-derived formulas, closed forms and symmetries."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import gaitsearch as gs
from gaitsearch.weak.spectral import solver as spectral
from single_mode import single_mode

LAMS = [0.0, 1e-12, 1e-6, 1.0, 37.0, 1e4, 1e8, 1e12]
OMEGAS = [1e-3 * gs.OMEGA_PAPER, gs.OMEGA_PAPER, 1e4 * gs.OMEGA_PAPER]


def one_mode_control(s_block, u_block, k, l, omega):
    rows = []
    for field, blk in (("s", s_block), ("u", u_block)):
        for (tm, sp), c in zip([("cos", "cos"), ("cos", "sin"), ("sin", "cos"), ("sin", "sin")], blk):
            rows.append((field, k, tm, l, sp, c))
    return gs.Control.from_modes(rows, omega)


def random_control(rng, L, K, fields="su", u_mean=False, omega=gs.OMEGA_PAPER):
    basis = gs.Basis(L=L, K=K, omega=omega, fields=fields, u_mean=u_mean)
    return gs.Control(basis, rng.standard_normal(basis.size))


@pytest.mark.parametrize("lam", LAMS)
@pytest.mark.parametrize("omega", OMEGAS)
@pytest.mark.parametrize("k,l", [(1, 1), (2, 3), (3, 1), (1, 6)])
def test_single_mode_formula(lam, omega, k, l):
    rng = np.random.default_rng(1000 * k + l)
    s_block, u_block = rng.standard_normal(4), rng.standard_normal(4)
    ev = gs.evaluate(one_mode_control(s_block, u_block, k, l, omega), lam)
    ref = single_mode(s_block, u_block, k, l, omega, lam)
    # Round-off: each quantity is a short sum of products of O(1)-scaled terms (the lam-sized
    # pieces are formed as lam/D, never as differences), so the absolute error stays a few
    # hundred ulps of the natural scale, the amplitude times q (for P2) or times 1, or the
    # value itself where it is larger (C2_chem reaches 280 amplitudes at lam = 1e8, omega =
    # 1e4 omega_paper, k = 3: its round-off, ~10 ulps of itself, exceeds 1e-13 of the other).
    scale = ref[3] * (1 + 2 * np.pi * l)
    for name, got, want in zip(("P2", "C2_mech", "C2_chem", "amplitude"),
                               (ev.P2, ev.C2_mech, ev.C2_chem, ev.amplitude), ref):
        assert abs(got - want) <= 1e-13 * max(scale, abs(want)), (name, got, want)


@pytest.mark.parametrize("lam", [0.0, 37.0, 1e12])
def test_distinct_harmonics_add_up(lam):
    # Products of different temporal harmonics average to zero, so P2 and C2 of a control with
    # one (k, l) block per harmonic k are the sums of the single-mode values.
    rng = np.random.default_rng(7)
    blocks = {(1, 2): rng.standard_normal((2, 4)), (2, 1): rng.standard_normal((2, 4)),
              (3, 4): rng.standard_normal((2, 4))}
    rows = []
    for (k, l), (sb, ub) in blocks.items():
        rows += one_mode_control(sb, ub, k, l, gs.OMEGA_PAPER).to_modes()
    ev = gs.evaluate(gs.Control.from_modes(rows, gs.OMEGA_PAPER), lam)
    ref = np.sum([single_mode(sb, ub, k, l, gs.OMEGA_PAPER, lam)
                  for (k, l), (sb, ub) in blocks.items()], axis=0)
    np.testing.assert_allclose([ev.P2, ev.C2_mech, ev.C2_chem, ev.amplitude], ref,
                               rtol=0, atol=1e-12 * ref[3] * 30)


def test_travelling_wave_closed_form():
    # docs/paper-notes.md, note 1: P2 = 1/(4 pi), C2 = 1/2, amplitude 1 at lam = 0 (to round-off).
    ev = gs.evaluate(gs.limits.travelling_wave(), 0.0)
    assert ev.P2 == pytest.approx(gs.limits.P2_slow_turnover, rel=1e-14)
    assert ev.C2 == pytest.approx(0.5, rel=1e-14)
    assert ev.C2_chem == 0.0
    assert ev.amplitude == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("phase", [0.3, 2.0])
def test_travelling_wave_phase_is_free(phase):
    # eq. (39): the phase a is arbitrary.
    ev = gs.evaluate(gs.limits.travelling_wave(phase=phase), 0.0)
    assert ev.P2 == pytest.approx(1 / (4 * np.pi), rel=1e-13)


def test_standing_wave_tends_to_fast_turnover_limit():
    # docs/paper-notes.md, note 2: approached from below; C2 -> 1/2, amplitude 1.
    sw = gs.limits.standing_wave()
    lams = 10.0 ** np.arange(2, 13)
    gaps = np.array([gs.limits.P2_fast_turnover - gs.evaluate(sw, lam).P2 for lam in lams])
    assert np.all(gaps > 0)
    assert np.all(np.diff(gaps) < 0)
    # the correction is O(1/lam): at lam = 1e12 the gap is below 1e-9 relative
    assert gaps[-1] < 1e-9
    assert gs.evaluate(sw, 1e12).C2 == pytest.approx(0.5, rel=1e-9)
    assert gs.evaluate(sw, 1.0).amplitude == pytest.approx(1.0, rel=1e-14)
    assert gs.limits.P2_fast_turnover == pytest.approx(0.444447, abs=5e-7)


@pytest.mark.parametrize("lam", LAMS)
def test_cost_is_nonnegative(lam):
    # C2 is a time-averaged dissipation (eq. (5)): >= 0 for every control.
    rng = np.random.default_rng(11)
    for _ in range(20):
        ev = gs.evaluate(random_control(rng, 3, 2, u_mean=True), lam)
        assert ev.C2 >= -1e-13 * ev.amplitude * (1 + lam)


@pytest.mark.parametrize("lam", [0.0, 1.0, 1e6])
def test_symmetries(lam):
    rng = np.random.default_rng(3)
    ctrl = random_control(rng, 4, 2)
    ev = gs.evaluate(ctrl, lam)
    tol = 1e-12 * ev.amplitude
    # y -> -y reverses the motion at the same cost
    evr = gs.evaluate(ctrl.reflected(), lam)
    assert evr.P2 == pytest.approx(-ev.P2, abs=tol)
    assert evr.C2 == pytest.approx(ev.C2, abs=tol)
    # a time shift changes nothing
    evs = gs.evaluate(ctrl.time_shifted(0.123 * ctrl.period), lam)
    assert evs.P2 == pytest.approx(ev.P2, abs=tol)
    assert evs.C2_mech == pytest.approx(ev.C2_mech, abs=tol)
    # quadratic in the control
    eva = gs.evaluate(ctrl.scaled(-2.5), lam)
    assert eva.P2 == pytest.approx(6.25 * ev.P2, abs=6.25 * tol)
    assert eva.C2 == pytest.approx(6.25 * ev.C2, abs=6.25 * tol)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), L=st.integers(1, 6), K=st.integers(1, 3),
       lam=st.sampled_from(LAMS), u_mean=st.booleans())
def test_independent_of_grid_once_resolved(seed, L, K, lam, u_mean):
    # The default grid (Ny > 4L) resolves the quadratic products exactly; a finer grid and an
    # embedding into a larger basis must give the same numbers to round-off.
    rng = np.random.default_rng(seed)
    ctrl = random_control(rng, L, K, u_mean=u_mean)
    ev = gs.evaluate(ctrl, lam)
    S, U = spectral.spectra_of(ctrl, Ny=3 * spectral.fft_size(L) + 1)
    fine = spectral.evaluate_spectra(S, U, ctrl.omega, lam)
    big = gs.evaluate(ctrl.in_basis(gs.Basis(L=L + 3, K=K + 1, u_mean=True)), lam)
    tol = 1e-12 * ev.amplitude * (1 + L)
    for other in (fine, big.as_dict()):
        for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
            assert float(other[name]) == pytest.approx(getattr(ev, name), abs=tol), name


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bulk_formula_at_zero_lambda(seed):
    # eq. (30): at lam = 0, P2 = <mean(rho1 j1)>, rho1 = w1 - s1 (zero spatial mean),
    # j1 = -d_y w1.  Computed here from samples of w1 and s1 (differentiated by FFT, exact for
    # these band-limited fields; means of products exact on Nt > 2K, Ny > 4L points).
    rng = np.random.default_rng(seed)
    ctrl = random_control(rng, 3, 2)
    ev = gs.evaluate(ctrl, 0.0)
    Nt, Ny = 8, 16
    t, y, w1 = ev.w1(Nt, Ny)
    s1, _ = ctrl.sample(Nt, Ny)
    l = np.fft.fftfreq(Ny) * Ny
    j1 = -np.real(np.fft.ifft(2j * np.pi * l * np.fft.fft(w1, axis=1), axis=1))
    rho1 = w1 - s1
    rho1 -= rho1.mean(axis=1, keepdims=True)
    bulk = np.mean(rho1 * j1)
    assert bulk == pytest.approx(ev.P2, abs=1e-13 * ev.amplitude)


def test_solvability_at_zero_lambda():
    # At lam = 0 the mean of the right-hand side of eq. (26) vanishes.
    rng = np.random.default_rng(5)
    ctrl = random_control(rng, 5, 3)
    S, U = spectral.spectra_of(ctrl)
    out = spectral.evaluate_spectra(S, U, ctrl.omega, 0.0)
    Rhat = spectral.second_order_rhs(S, U, ctrl.omega, 0.0)
    assert abs(Rhat[0]) < 1e-13 * float(out["amplitude"]) * 100


def test_chemical_only_zero_cost_at_zero_lambda():
    # docs/paper-notes.md, note 6: a chemical-only control costs nothing at lam = 0 (and does not
    # move).
    rng = np.random.default_rng(9)
    ev = gs.evaluate(random_control(rng, 2, 2, fields="u"), 0.0)
    assert ev.C2 == 0.0 and abs(ev.P2) < 1e-15


def test_uniform_chemical_mode_alone():
    # u1 = cos(Omega t) uniform: z = -i Omega U/(i Omega + lam) uniform, so nothing moves and
    # C2_chem = (lam/2) Omega^2/(Omega^2 + lam^2) (derived from eq. (23)).
    lam, Om = 3.0, gs.OMEGA_PAPER
    ctrl = gs.Control.from_modes([("u", 1, "cos", 0, "cos", 1.0)], Om)
    assert ctrl.basis.u_mean and "extension" in ctrl.basis.describe()
    ev = gs.evaluate(ctrl, lam)
    assert ev.P2 == 0.0 or abs(ev.P2) < 1e-16
    assert ev.C2_chem == pytest.approx(lam / 2 * Om**2 / (Om**2 + lam**2), rel=1e-14)
    assert ev.C2_mech == pytest.approx(0.0, abs=1e-16)


def test_fields_for_plotting():
    tw = gs.limits.travelling_wave()
    ev = gs.evaluate(tw, 0.0)
    t, V = ev.V1(64)
    assert t.shape == V.shape == (64,)
    # V1 = -d_y w1 at the seam averages to zero over a period
    assert abs(V.mean()) < 1e-14
    t, y, w = ev.w1(16, 32)
    assert w.shape == (16, 32)
    y, W = ev.w2_mean(64)
    assert W.shape == (64,) and np.all(np.isfinite(W))
    # P2 = -d_y <w2> at the seam: check with a centred difference of the returned profile
    yy = np.array([0.5 - 1e-4, 0.5 + 1e-4])
    # evaluate the profile at points straddling the seam by periodic Fourier interpolation
    Wh = np.fft.fft(W) / W.size
    l = np.fft.fftfreq(W.size) * W.size
    vals = np.real(np.exp(2j * np.pi * np.outer(yy + 0.5, l)) @ Wh)
    assert -(vals[1] - vals[0]) / 2e-4 == pytest.approx(ev.P2, rel=1e-6)
