"""The finite-difference solver (gaitsearch.fd) against the exact spectral evaluator.

Covers the measured orders in dt and h, the hard cases (stiff lambda and omega, many
modes, discontinuous sampled controls against their analytic Fourier series), the honesty of
the tolerance-driven error estimate, the batched kernel, the second-order problem (lambda = 0
solvability and gauge, the lambda = 1e12 layer) and input validation.

The spectral evaluator (gs.evaluate(..., method="spectral")) is exact for band-limited controls
up to round-off (tests/test_spectral.py), so every "error" below is the FD error.
"""
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.special import polygamma

import gaitsearch as gs
from gaitsearch.weak import fd
from gaitsearch.weak import forms as gs_forms
from gaitsearch.weak.spectral import solver as spectral

LAMS = [0.0, 1e-12, 1e-6, 1.0, 37.0, 1e4, 1e8, 1e12]
NAMES = ("P2", "C2_mech", "C2_chem", "amplitude")


def values(ev):
    return np.array([getattr(ev, n) for n in NAMES])


def random_control(L, K, omega=gs.OMEGA_PAPER, seed=0):
    basis = gs.Basis(L=L, K=K, omega=omega)
    c = gs.Control(basis, np.random.default_rng(seed).standard_normal(basis.size))
    return c.scaled(1.0 / math.sqrt(gs.evaluate(c, 0.0).amplitude))


def fd_error(ev, ref):
    """max |FD - spectral| of P2, C2_mech, C2_chem over the amplitude (the tol norm)."""
    return float(np.max(np.abs(values(ev)[:3] - values(ref)[:3])) / ref.amplitude)


def observed_orders(errors):
    """log2 of successive error ratios (grids halved each step)."""
    e = np.abs(np.asarray(errors, dtype=float))
    return np.log2(e[:-1] / e[1:])


def assert_second_order(errs, label, lam, exact=()):
    """Every column of errs (one per output, rows on grids refined by 2) of order 2: the last
    observed orders within 0.05 of 2 (the next term of the even expansion moves them by well
    under that at these resolutions).  Outputs in ``exact`` (or C2_chem at lam = 0, which
    vanishes identically) must have no error at all, to round-off."""
    for i, name in enumerate(NAMES[:errs.shape[1]]):
        if name in exact or (name == "C2_chem" and lam == 0):
            assert np.all(np.abs(errs[:, i]) <= 1e-13), name
            continue
        p = observed_orders(errs[:, i])
        print(f"order in {label}, lam={lam:g}, {name}: {np.round(p, 3)}")
        assert np.all(np.abs(p[1:] - 2) < 0.05), (name, p)


# --------------------------------------------------------------------------------------------
# orders
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [0.0, 37.0, 1e4])
def test_second_order_in_h(lam):
    # Nt = 2**20 makes the temporal error ((2 pi K/Nt)^2/12 ~ 1e-11 relative) negligible next
    # to the spatial one (1e-5 at Ny = 512), so the errors against spectral measure h alone.
    ctrl = random_control(4, 2, seed=1)
    ref = gs.evaluate(ctrl, lam)
    Nys = [64, 128, 256, 512]
    errs = np.array([values(fd.evaluate_fd(ctrl, lam, grid=(2**20, Ny), estimate=False))
                     - values(ref) for Ny in Nys])
    assert_second_order(errs, "h", lam)


@pytest.mark.parametrize("lam", [0.0, 37.0, 1e4])
def test_second_order_in_dt(lam):
    # With Ny fixed, the difference to the same Ny at Nt = 2**20 is the temporal error of the
    # discrete problem alone (the periodic trapezoidal rule: warped frequency
    # (2/dt) tan(omega dt/2) = omega (1 + (omega dt)^2/12 + ...)).
    ctrl = random_control(4, 2, seed=2)
    Ny = 128
    fine = values(fd.evaluate_fd(ctrl, lam, grid=(2**20, Ny), estimate=False))
    Nts = [16, 32, 64, 128]
    errs = np.array([values(fd.evaluate_fd(ctrl, lam, grid=(Nt, Ny), estimate=False)) - fine
                     for Nt in Nts])
    # the amplitude does not depend on dt: the samples' temporal DFT is exact for Nt > 2K;
    # the others expand in (omega dt)^2
    assert_second_order(errs, "dt", lam, exact=("amplitude",))


def test_second_order_sampled_path_joint():
    # Joint refinement (Nt, Ny) = (N, N) through the sampled-array path (FFT in t of
    # ctrl.sample): error ratios 4 (order 2) against spectral for P2, C2_mech, C2_chem.
    ctrl = gs.limits.standing_wave()
    lam = 37.0
    ref = gs.evaluate(ctrl, lam)
    Ns = [32, 64, 128, 256]
    errs = []
    for N in Ns:
        s, u = ctrl.sample(N, N)
        errs.append(values(fd.evaluate_sampled(s, u, ctrl.omega, lam, estimate=False))
                    - values(ref))
    assert_second_order(np.array(errs)[:, :3], "(N, N)", lam)


@pytest.mark.parametrize("lam", [0.0, 37.0, 1e12])
def test_sampled_and_modal_paths_agree(lam):
    # Both solve the same space-time difference equations; they differ only in how the
    # temporal DFT of the samples is obtained (closed form vs FFT of ctrl.sample), i.e. by
    # round-off, ~1e-15 of the scale, amplified by at most 1/h by the seam difference of P2.
    ctrl = random_control(4, 2, seed=3)
    Nt, Ny = 16, 64
    s, u = ctrl.sample(Nt, Ny)
    a = values(fd.evaluate_sampled(s, u, ctrl.omega, lam, estimate=False))
    b = values(fd.evaluate_fd(ctrl, lam, grid=(Nt, Ny), estimate=False))
    scale = np.maximum(np.abs(b), b[3])
    assert np.all(np.abs(a - b) <= 1e-14 * Ny * scale), (a, b)


# --------------------------------------------------------------------------------------------
# hard cases, tol-driven, against spectral
# --------------------------------------------------------------------------------------------
def _check_tol_case(ctrl, lam, tol=1e-6):
    ev = gs.evaluate(ctrl, lam, method="fd", tol=tol)
    ref = gs.evaluate(ctrl, lam)
    vals = values(ev)
    assert np.all(np.isfinite(vals)) and math.isfinite(ev.error_estimate)
    assert ev.method == "fd" and len(ev.grid) == 2 and ev.grid[0] > 2 * ctrl.basis.K
    err = fd_error(ev, ref)
    # the contract of tol mode: the estimate meets tol, and it is honest (the true error
    # against the exact evaluator is within it)
    assert ev.error_estimate <= tol
    assert err <= ev.error_estimate, (err, ev.error_estimate, ev.grid)
    # the amplitude is extrapolated too; it is exact in spectral
    assert abs(ev.amplitude - ref.amplitude) <= tol * ref.amplitude
    return err


@pytest.mark.parametrize("lam", LAMS)
@pytest.mark.parametrize("which", ["travelling", "random"])
def test_hard_cases_lambda(which, lam):
    ctrl = gs.limits.travelling_wave() if which == "travelling" else random_control(4, 2)
    _check_tol_case(ctrl, lam)


@pytest.mark.parametrize("lam", [0.0, 37.0, 1e8])
@pytest.mark.parametrize("factor", [1e-3, 1e4])
@pytest.mark.parametrize("which", ["travelling", "random"])
def test_hard_cases_omega(which, factor, lam):
    # dt lam and dt/h^2 are large here (stiff in time): the warped-frequency resolvent of the
    # trapezoidal rule is bounded by |forcing| / max(lam, |Om|) for every discrete frequency
    omega = factor * gs.OMEGA_PAPER
    ctrl = (gs.limits.travelling_wave(gs.Basis(omega=omega)) if which == "travelling"
            else random_control(4, 2, omega=omega, seed=4))
    _check_tol_case(ctrl, lam)


@pytest.mark.parametrize("lam", [0.0, 100.0])
def test_hard_case_many_modes(lam):
    _check_tol_case(random_control(64, 1, seed=5), lam)


def test_tol_mode_refines_with_tol():
    # A tighter tolerance must not use a coarser grid, and both estimates must be honest.
    ctrl = random_control(4, 2, seed=6)
    a = gs.evaluate(ctrl, 1.0, method="fd", tol=1e-3)
    b = gs.evaluate(ctrl, 1.0, method="fd", tol=1e-9)
    assert b.grid[1] >= a.grid[1] and b.error_estimate <= 1e-9
    ref = gs.evaluate(ctrl, 1.0)
    assert fd_error(a, ref) <= a.error_estimate and fd_error(b, ref) <= b.error_estimate


def test_default_is_tol_1e6():
    ev = gs.evaluate(gs.limits.travelling_wave(), 1.0, method="fd")
    assert ev.error_estimate <= fd.DEFAULT_TOL == 1e-6


def test_grid_mode_estimate_is_the_half_grid_difference():
    ctrl = random_control(4, 2, seed=7)
    ev = gs.evaluate(ctrl, 37.0, method="fd", grid=(32, 128))
    coarse = gs.evaluate(ctrl, 37.0, method="fd", grid=(16, 64), estimate=False)
    d = np.max(np.abs(values(ev)[:3] - values(coarse)[:3])) / ev.amplitude
    # the same two evaluations, so equal up to the rounding of the division by the amplitude
    assert ev.grid == (32, 128) and ev.error_estimate == pytest.approx(d, rel=1e-12)
    # second order: the half-grid difference is about 3 times the error of the fine grid, so
    # it bounds that error
    err = fd_error(ev, gs.evaluate(ctrl, 37.0))
    assert err <= ev.error_estimate
    assert math.isnan(gs.evaluate(ctrl, 37.0, method="fd", grid=(32, 128),
                                  estimate=False).error_estimate)


# --------------------------------------------------------------------------------------------
# discontinuous sampled controls against their analytic Fourier series
# --------------------------------------------------------------------------------------------
OM = gs.OMEGA_PAPER
A_SQ = 1.0 / (2.0 * math.pi)     # s1 amplitude: <f1^2> = (2 pi a)^2 / 2 = 1/2, <u1^2> = 1/2
Q = 2.0 * math.pi


def _sgn(x):
    # the mean of the one-sided limits at a jump (what the Fourier series converges to)
    return np.where(np.abs(x) < 1e-9, 0.0, np.sign(x))


def s_square(t, y):
    return A_SQ * _sgn(np.sin(OM * t)) * np.sin(2 * np.pi * y)


def u_square(t, y):
    return _sgn(np.cos(2 * np.pi * y)) * np.cos(OM * t)


def _odd_tail(L, power):
    """sum over odd l > L (L odd) of l^-power, exactly for power 2 (psi'), else a bound."""
    if power == 2:
        return float(polygamma(1, (L + 1) // 2 + 0.5)) / 4.0
    return 0.5 * L ** (1 - power) / (power - 1)       # <= (1/2) int_L^inf x^-power dx


def square_reference(lam, K=2001, L=2001, y0=0.0):
    """(values, bounds) for s1 = a sq(omega t) sin(2 pi y), u1 = sign(cos 2 pi y) cos(omega t).

    Fourier series (by hand): sq(x) = sign(sin x) = (4/pi) sum_{k odd} sin(k x)/k, and
    sign(cos 2 pi y) = (4/pi) sum_{l odd} (-1)^((l-1)/2) cos(2 pi l y)/l.  So s1 has the modes
    b_k sin(k omega t) sin(2 pi y), b_k = 4a/(pi k) (k odd), and u1 the modes
    c_l cos(omega t) cos(2 pi l y), c_l = (4/pi)(-1)^((l-1)/2)/l (l odd), harmonic 1 only.
    Products of different harmonics average to zero, so every functional is a sum over
    harmonics: harmonic 1 (s and u, truncated at mode L) and harmonics 3..K (s only) are
    evaluated exactly by the spectral evaluator, separately.

    Tails and what bounds them (q = 2 pi, Omega_k = k omega, D_l = i Omega + q_l^2 + lam):
    * amplitude = <f1^2> + <u1^2> = (q a)^2/2 + 1/2 exactly (sq^2 = sign^2 = 1 a.e.).
    * C2_mech = <f1^2> + <d_y z d_y s1> (+ <d_y u1 d_y s1> = 0): the <f1^2> tail over k > K is
      added exactly, (q^2/4) sum b_k^2; per harmonic |<d_y z d_y s1>| <= (q^2/4)|Z||S| with
      |Z| <= q^2 b_k / Omega_k, so the rest is <= (q^4/(4 omega)) (16 a^2/pi^2) sum k^-3.
    * C2_chem = lam <u1^2> - lam <u1 rho>, rho = z + u1 = w1 - s1 (diagonal in l): the
      lam <u1^2> tail over l > L is added exactly, lam sum c_l^2/4; with |rho_l| <= lam |c_l|/
      q_l^2 the rest is <= (lam^2/pi^4) sum l^-4.
    * P2 sees only the part of R odd about the seam (P2 = -sum_m q_m (-1)^m r_m/(q_m^2 + lam)
      for R = sum r_m sin(2 pi m y); cosine modes drop out).  u1 and everything it drives are
      even about the seam, s1 (sin 2 pi y) odd, so harmonics k >= 3 (s only) and the u-u
      products give nothing (checked below), and truncating u1 only changes the s-u cross
      terms, through delta u = sum_{l > L} c_l cos(2 pi l y) cos(omega t) and the response
      delta rho_l = lam c_l / D_l (delta V1 = 0 by the same symmetry).  Bounding each cross
      term mode by mode (|q_m / (q_m^2 + lam)| <= 1/q_{l-1}, and for the lam <rho_s delta u>
      term, whose modes l +- 1 come with opposite signs, the difference of the seam weights,
      <= 1/(pi (l-1)^2)) gives, with W, P the harmonic-1 amplitudes of w1 and rho driven by s1,
      |delta P2| <= (lam/(4 pi^2 L^2)) (L/(L-1))^2 (2|W| + 2|P|) + lam^2 |P| (L/(L-1))
      / (8 pi^4 L^3).
    ``y0`` shifts u1 to ``sign(cos 2 pi (y - y0))``; the P2 bound needs y0 = 0 (the symmetry)
    and is NaN otherwise.
    """
    Ny = spectral.fft_size(L)
    S = np.zeros((1, Ny), complex)
    U = np.zeros((1, Ny), complex)
    b1 = A_SQ * 4 / np.pi
    S[0, 1], S[0, -1] = -b1 / 2, b1 / 2              # b1 sin(omega t) sin(2 pi y)
    ls = np.arange(1, L + 1, 2)
    c = (4 / np.pi) * (-1.0) ** ((ls - 1) // 2) / ls
    U[0, ls] = c / 2 * np.exp(-2j * np.pi * ls * y0)  # c_l cos(omega t) cos(2 pi l (y - y0))
    U[0, Ny - ls] = c / 2 * np.exp(2j * np.pi * ls * y0)
    h1 = spectral.evaluate_spectra(S, U, OM, lam)
    ks = np.arange(3, K + 1, 2)
    S = np.zeros((K, 5), complex)
    bk = A_SQ * 4 / (np.pi * ks)
    S[ks - 1, 1], S[ks - 1, -1] = -bk / 2, bk / 2
    hk = spectral.evaluate_spectra(S, np.zeros_like(S), OM, lam)
    assert abs(float(hk["P2"])) <= 1e-15           # harmonics >= 3 carry no P2 (symmetry)
    vals = np.array([float(h1[n] + hk[n]) for n in NAMES])
    vals[1] += Q**2 / 4 * (16 * A_SQ**2 / np.pi**2) * _odd_tail(K, 2)
    vals[2] += lam * (4 / np.pi**2) * _odd_tail(L, 2)
    vals[3] = (Q * A_SQ) ** 2 / 2 + 0.5
    D1 = 1j * OM + Q**2 + lam
    P, W = Q**2 * b1 / abs(D1), b1 * abs(1j * OM + lam) / abs(D1)
    r = L / (L - 1)
    bounds = np.array([
        lam / (4 * np.pi**2 * L**2) * r**2 * (2 * W + 2 * P)
        + lam**2 * P * r / (8 * np.pi**4 * L**3),
        Q**4 / (4 * OM) * (16 * A_SQ**2 / np.pi**2) * _odd_tail(K, 3),
        lam**2 / np.pi**4 * _odd_tail(L, 4),
        0.0])
    if y0 != 0.0:
        bounds[0] = np.nan
    return vals, bounds


@pytest.mark.parametrize("lam", [0.0, 1.0, 100.0])
def test_discontinuous_controls_against_fourier_series(lam):
    ref, bound = square_reference(lam)
    # the reference is good to far better than the 1e-3 asked of FD
    assert np.all(bound <= 1e-6), bound
    # the series converges: doubling the truncation moves it by less than the bounds
    ref2, _ = square_reference(lam, K=4001, L=4001)
    assert np.all(np.abs(ref2 - ref) <= bound + 1e-13), (ref2 - ref, bound)
    ev = fd.evaluate_functions(s_square, u_square, OM, lam, tol=1e-3)
    vals = values(ev)
    assert np.all(np.isfinite(vals)) and ev.control is None
    err = np.abs(vals - ref)
    print(f"discontinuous, lam={lam:g}: grid {ev.grid}, est {ev.error_estimate:.2e}, "
          f"errors {err}")
    # the promise: within 1e-3 of the amplitude, less what the reference itself may be off by
    assert np.all(err[:3] <= 1e-3 * ref[3] - bound[:3])
    # and within the solver's own estimate (honesty), up to the reference's bound
    assert np.max(err[:3] - bound[:3]) / ref[3] <= ev.error_estimate


@pytest.mark.parametrize("lam", [0.0, 1.0, 100.0])
def test_discontinuous_controls_tol_1e9_raises(lam):
    # convergence is algebraic for point-sampled jumps: the budget cannot reach 1e-9
    with pytest.raises(ValueError, match="not reachable within the grid budget"):
        fd.evaluate_functions(s_square, u_square, OM, lam, tol=1e-9)


@pytest.mark.parametrize("lam", [1.0, 100.0])
def test_off_grid_jumps_estimate_stays_honest(lam):
    # Jumps that do not sit on grid points (u1 shifted by y0 = 0.1) give an oscillating
    # first-order error; the estimate must not mistake it for a clean order: either it is
    # honest or tol is declared unreachable.  Reference truncated at L = 16001 (no symmetry
    # left for a P2 bound; the truncation is checked against L = 8001 to be < 1e-5, far below
    # the 1e-3 asked).
    ref, _ = square_reference(lam, K=4001, L=16001, y0=0.1)
    ref_half, _ = square_reference(lam, K=4001, L=8001, y0=0.1)
    assert np.max(np.abs(ref - ref_half)) <= 1e-5
    u_shifted = lambda t, y: u_square(t, y - 0.1)  # noqa: E731
    try:
        ev = fd.evaluate_functions(s_square, u_shifted, OM, lam, tol=1e-3)
    except ValueError as e:
        assert "not reachable" in str(e)
        return
    err = np.max(np.abs(values(ev)[:3] - ref[:3])) / ref[3]
    assert ev.error_estimate <= 1e-3 and err <= ev.error_estimate - 1e-5, (err, ev.error_estimate)


# --------------------------------------------------------------------------------------------
# the second-order problem
# --------------------------------------------------------------------------------------------
def test_lambda_zero_solvability_and_gauge():
    # At lam = 0 the right-hand side must have zero mean (solvability of -W'' = R).  With the
    # half-point products the discrete identity sum_j R_j = -sum_k Re(i Om_k |rho_k|^2) = 0
    # holds to round-off (a few ulps of sum |R_j|).  The gauge: <w2> has zero mean.
    ctrl = random_control(4, 2, seed=8)
    Nt, Ny = 16, 64
    s, u = ctrl.sample(Nt, Ny)
    _, (Sh, Uh, ks, Z, R) = fd.solver._sampled_values(s, u, ctrl.omega, 0.0)
    assert abs(R.sum()) <= 1e-13 * np.abs(R).sum()
    ev = fd.evaluate_fd(ctrl, 0.0, grid=(Nt, Ny))
    y, W = ev.w2_mean()
    # the gauge is set by subtracting the mean: zero up to the rounding of that subtraction
    assert abs(W.mean()) <= 1e-14 * np.abs(W).max()
    # P2 is the central difference of <w2> at the seam (node 0); the periodic solve and the
    # Dirichlet solve behind ev.P2 differ by round-off only (1e-12 relative leaves a margin
    # of ~100 over the 1/h-amplified ulps of W)
    assert -(W[1] - W[-1]) * Ny / 2 == pytest.approx(ev.P2, rel=1e-12)


@pytest.mark.parametrize("lam", [0.0, 1.0, 1e12])
def test_w2_solves_the_discrete_problem(lam):
    # -(W[j-1] - 2W[j] + W[j+1])/h^2 + lam W = R (at lam = 0 up to the mean of R, which is 0
    # to round-off); the residual is round-off of a tridiagonal solve.
    ctrl = random_control(4, 2, seed=9)
    Nt, Ny = 16, 64
    s, u = ctrl.sample(Nt, Ny)
    _, (Sh, Uh, ks, Z, R) = fd.solver._sampled_values(s, u, ctrl.omega, lam)
    y, W = fd.evaluate_sampled(s, u, ctrl.omega, lam).w2_mean()
    h = 1.0 / Ny
    rhs = R - R.mean() if lam == 0 else R
    res = -(np.roll(W, 1) - 2 * W + np.roll(W, -1)) / h**2 + lam * W - rhs
    # the terms are ~ (4/h^2 + lam) |W|, up to ~400 max|R| at lam <= 1 (W ~ R/q_1^2) and
    # ~max|R| at lam = 1e12, so a few ulps of that: 2e-14 of max|R| is seen; 1e-12 leaves ~50
    assert np.max(np.abs(res)) <= 1e-12 * np.max(np.abs(R)), np.max(np.abs(res)) / np.max(np.abs(R))


def test_lambda_1e12_seam_layer_is_oscillation_free():
    # u1 = cos(omega t) * saw(y): a jump at the seam, so at lam = 1e12 <w2> has a layer of
    # width 1e-6 << h at the seam.  The 3-point operator with lam h^2 = 2.4e8 is an M-matrix:
    # the discrete <w2> obeys min(R)/lam <= W <= max(R)/lam (no over- or undershoot), and its
    # seam difference P2 stays finite.  (A Fourier inversion of the same R would ring.)
    lam, Nt, Ny = 1e12, 16, 64
    t, y = np.arange(Nt) / Nt * (2 * np.pi / OM), -0.5 + np.arange(Ny) / Ny
    u = np.cos(OM * t)[:, None] * y[None, :]
    s = np.zeros_like(u)
    _, (Sh, Uh, ks, Z, R) = fd.solver._sampled_values(s, u, OM, lam)
    ev = fd.evaluate_sampled(s, u, OM, lam)
    _, W = ev.w2_mean()
    slack = 1e-12 * np.max(np.abs(R)) / lam
    assert np.all(W <= R.max() / lam + slack) and np.all(W >= R.min() / lam - slack)
    assert np.all(np.isfinite(values(ev)))


@pytest.mark.parametrize("lam", [0.0, 37.0, 1e12])
def test_fields_converge_to_spectral(lam):
    # V1(t), w1(t, y), <w2>(y) on the FD grid: second order, ratio ~4 when the grid halves
    ctrl = random_control(4, 2, seed=10)
    sp = gs.evaluate(ctrl, lam)
    errs = {"V1": [], "w1": [], "w2": []}
    for Nt, Ny in [(32, 128), (64, 256)]:
        ev = fd.evaluate_fd(ctrl, lam, grid=(Nt, Ny), estimate=False)
        t, V = ev.V1()
        errs["V1"].append(np.max(np.abs(V - sp.V1(Nt=Nt)[1])))
        t, y, w = ev.w1()
        errs["w1"].append(np.max(np.abs(w - sp.w1(Nt=Nt, Ny=Ny)[2])))
        y, W = ev.w2_mean()
        errs["w2"].append(np.max(np.abs(W - sp.w2_mean(Ny=Ny)[1])))
    for name, (e1, e2) in errs.items():
        if e2 < 1e-10:          # w1 at lam = 1e12 is ~s1 + u1 up to O(1/lam): nothing to see
            continue
        # ratio 4 +- 15% (pre-asymptotic terms of relative size (q h)^2 at these grids)
        assert 3.4 < e1 / e2 < 4.6, (name, e1, e2)


# --------------------------------------------------------------------------------------------
# batched evaluation
# --------------------------------------------------------------------------------------------
@settings(deadline=None, max_examples=15)
@given(seed=st.integers(0, 2**31 - 1), lam=st.sampled_from(LAMS),
       LK=st.sampled_from([(1, 1), (2, 3), (4, 2)]), u_mean=st.booleans())
def test_batch_matches_one_at_a_time(seed, lam, LK, u_mean):
    basis = gs.Basis(L=LK[0], K=LK[1], u_mean=u_mean)
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((5, basis.size))
    X[1, : basis.size // 2] = 0.0          # rows with inactive harmonics/fields too
    grid = (4 * LK[1] + 4, 16 * LK[0])
    out = fd.evaluate_batch(basis, X, lam, grid=grid)
    for i, x in enumerate(X):
        one = values(fd.evaluate_fd(gs.Control(basis, x), lam, grid=grid, estimate=False))
        got = np.array([out[n][i] for n in NAMES])
        # same kernel, same arithmetic: 1e-14 relative to the row's scale
        assert np.all(np.abs(got - one) <= 1e-14 * np.maximum(np.abs(one), one[3]))


def test_batch_tol_mode_and_executor():
    basis = gs.Basis(L=2, K=2)
    X = np.random.default_rng(11).standard_normal((7, basis.size))
    serial = fd.evaluate_batch(basis, X, 37.0, tol=1e-6)
    with ThreadPoolExecutor(2) as pool:
        par = fd.evaluate_batch(basis, X, 37.0, tol=1e-6, executor=pool, chunk_size=3)
    for i, x in enumerate(X):
        ref = gs.evaluate(gs.Control(basis, x), 37.0)
        err = max(abs(serial[n][i] - getattr(ref, n)) for n in NAMES[:3]) / ref.amplitude
        assert serial["error_estimate"][i] <= 1e-6 and err <= serial["error_estimate"][i]
    # every row is refined on its own, so the chunks give the rows' results unchanged
    for n in NAMES + ("error_estimate",):
        assert np.array_equal(par[n], serial[n]), n
    assert np.array_equal(par["grids"], serial["grids"]) and par["grid"] == serial["grid"]


def _exact_rows(basis, X, lam):
    S, U = spectral.batch_spectra(basis, X)
    r = spectral.evaluate_spectra(S, U, basis.omega, lam)
    return np.stack([r[n] for n in NAMES], axis=1)


@pytest.mark.parametrize("L, n, lam, finest", [(1, 4000, 37.0, (256, 256)),
                                               (4, 2000, 1e3, (256, 1024))])
def test_batch_tol_mode_random_rows_honest(L, n, lam, finest):
    # Hard rows: those whose h^2 error term (nearly) vanishes, or is exactly h^2, leave the
    # next Richardson column at round-off, which grows like eps/h for C2_mech and C2_chem as
    # for P2; and rows whose h^2 coefficient is small next to the h^4 one change sign between
    # grids.  A naive estimate gives such rows infinite or 1e7-times conservative estimates (so
    # that tol=1e-6 raises for the whole batch at L = 4, lam = 1e3), or estimates below their
    # true error.  Every row must meet tol honestly with at most 6 grids.
    basis = gs.Basis(L=L)
    X = np.random.default_rng(13).standard_normal((n, basis.size))
    out = fd.evaluate_batch(basis, X, lam, tol=1e-6)
    ref = _exact_rows(basis, X, lam)
    got = np.stack([out[k] for k in NAMES], axis=1)
    err = np.max(np.abs(got[:, :3] - ref[:, :3]), axis=1) / ref[:, 3]
    est = out["error_estimate"]
    assert np.all(np.isfinite(got)) and np.all(est <= 1e-6)
    assert np.all(err <= est), (np.max(err / est), int(np.argmax(err / est)))
    assert np.all(np.abs(got[:, 3] - ref[:, 3]) <= 1e-6 * ref[:, 3])
    # not absurdly conservative: no row refines past the grid that the h^2 error alone needs
    assert out["grid"][0] <= finest[0] and out["grid"][1] <= finest[1], out["grid"]
    print(f"L={L} lam={lam:g}: max err/est {np.max(err / est):.3f}, grids used "
          f"{sorted(set(map(tuple, out['grids'].tolist())))}")


def test_batch_rows_independent_of_the_batch():
    # per-row refinement: a row's result (values, estimate, grid) is that of the row alone,
    # whatever else is in the batch, including rows that start on other grids (fewer modes)
    basis = gs.Basis(L=4, K=2)
    rng = np.random.default_rng(14)
    X = rng.standard_normal((40, basis.size))
    f, k, tm, l, sp = basis.index_arrays
    X[3, l > 1] = 0.0                    # one spatial mode only: a coarser first grid
    X[5, k > 1] = 0.0                    # one harmonic only
    X[7] = 0.0                           # the zero control
    full = fd.evaluate_batch(basis, X, 37.0, tol=1e-6)
    part = fd.evaluate_batch(basis, X[[3, 5, 7, 11]], 37.0, tol=1e-6)
    for j, i in enumerate([3, 5, 7, 11]):
        one = fd.evaluate_fd(gs.Control(basis, X[i]), 37.0, tol=1e-6)
        a = np.array([full[n][i] for n in NAMES])
        b = np.array([part[n][j] for n in NAMES])
        scale = np.maximum(np.abs(values(one)), one.amplitude)
        assert np.all(np.abs(a - values(one)) <= 1e-14 * scale), (i, a, values(one))
        assert np.all(np.abs(b - values(one)) <= 1e-14 * scale), (i, b, values(one))
        assert full["error_estimate"][i] == part["error_estimate"][j]
        assert full["error_estimate"][i] == pytest.approx(one.error_estimate, rel=1e-14, abs=0)
        assert tuple(full["grids"][i]) == tuple(part["grids"][j]) == one.grid
    assert tuple(full["grids"][3]) < tuple(full["grids"][11])     # it did start coarser


def test_extrapolate_smooth_round_off_and_sign_change():
    # Synthetic sequences on grids h = 2^-3 .. 2^-10 with the known even expansion.
    h = 2.0 ** -np.arange(3, 11)
    noise_rng = np.random.default_rng(15)
    eps_h = 2.2e-16 / h                                   # round-off growing like eps/h
    floor = 256 * 2.2e-16 / h[-1]
    # (a) no h^2 term: a pure h^4 error, then round-off; the estimate must stay finite,
    # honest, and near the round-off level rather than the unextrapolated |D|
    F = 1.0 + 3.0 * h**4 + eps_h * noise_rng.uniform(-1, 1, h.size)
    v, e, p = fd.ladder._extrapolate(F, floor, True)
    assert math.isfinite(e) and abs(v - 1.0) <= e <= 1e-9, (v - 1.0, e)
    # (b) the error exactly h^2: the next column is round-off only
    F = 1.0 + 0.5 * h**2 + eps_h * noise_rng.uniform(-1, 1, h.size)
    v, e, p = fd.ladder._extrapolate(F, floor, True)
    assert math.isfinite(e) and abs(v - 1.0) <= e <= 1e-9, (v - 1.0, e)
    # (c) a small h^2 coefficient against a large h^4 one: the differences change sign
    # between grids; the h^4 column confirms the expansion, and the estimate is honest
    for J in range(3, h.size + 1):
        F = (1.0 - 1e-3 * h**2 + 2.0 * h**4 + 5.0 * h**6)[:J]
        v, e, p = fd.ladder._extrapolate(F, 256 * 2.2e-16 / h[J - 1], True)
        assert abs(v - 1.0) <= e, (J, v - 1.0, e)


def test_fd_forms_match_batch_and_converge_to_spectral():
    basis = gs.Basis(L=2, K=1)
    forms = gs_forms.fd_forms(basis, 37.0, grid=(8, 32))
    X = np.random.default_rng(12).standard_normal((4, basis.size))
    out = fd.evaluate_batch(basis, X, 37.0, grid=(8, 32))
    got = forms.values(X)
    for n in NAMES:
        # two codes (compiled kernel, numpy Gram products) for one discretisation: round-off
        # ~1e-15 of the amplitude scale, times 1/h for P2
        atol = 1e-12 * np.max(np.abs(out["amplitude"])) * 32
        assert np.allclose(got[n], out[n], rtol=0, atol=atol)
    # Richardson-extrapolated forms close to the spectral ones (O(h^4) left)
    fine = gs_forms.fd_forms(basis, 37.0, grid=(64, 256), richardson=True)
    exact = gs_forms.spectral_forms(basis, 37.0)
    for a, b in ((fine.P, exact.P), (fine.C_mech, exact.C_mech), (fine.C_chem, exact.C_chem)):
        assert np.max(np.abs(a - b)) <= 1e-6 * np.max(np.abs(exact.A))


# --------------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------------
def test_bad_input_raises():
    tw = gs.limits.travelling_wave()
    with pytest.raises(ValueError, match="either grid"):
        gs.evaluate(tw, 1.0, method="fd", grid=(16, 16), tol=1e-6)
    for tol in (0.0, -1e-3, float("nan"), "x"):
        with pytest.raises(ValueError, match="tol"):
            gs.evaluate(tw, 1.0, method="fd", tol=tol)
    for grid in ((16,), (16, 16, 16), "ab", (16.5, 16), (2, 16), (16, 3)):
        with pytest.raises(ValueError, match="grid"):
            gs.evaluate(tw, 1.0, method="fd", grid=grid)
    with pytest.raises(ValueError, match="must exceed 2K"):
        gs.evaluate(random_control(1, 3), 1.0, method="fd", grid=(6, 16))
    with pytest.raises(ValueError, match="must exceed 2L"):
        gs.evaluate(random_control(8, 1), 1.0, method="fd", grid=(8, 16))
    with pytest.raises(ValueError, match="lam"):
        gs.evaluate(tw, -1.0, method="fd")
    with pytest.raises(TypeError):
        gs.evaluate(tw, 1.0, method="fd", gird=(16, 16))
    s, u = tw.sample(16, 16)
    with pytest.raises(ValueError, match="time mean"):
        fd.evaluate_sampled(s + 1.0, u, tw.omega, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        fd.evaluate_sampled(np.where(s > 0.1, np.nan, s), u, tw.omega, 1.0)
    with pytest.raises(ValueError, match="same shape"):
        fd.evaluate_sampled(s, u[:, :8], tw.omega, 1.0)
    with pytest.raises(ValueError, match="omega"):
        fd.evaluate_sampled(s, u, -1.0, 1.0)
    with pytest.raises(ValueError, match="shape"):
        fd.evaluate_batch(gs.Basis(), np.zeros((3, 5)), 1.0, grid=(8, 8))
    with pytest.raises(ValueError, match="max_points"):
        gs.evaluate(tw, 1.0, method="fd", tol=1e-6, max_points=0)
    with pytest.raises(ValueError, match="not reachable"):
        gs.evaluate(random_control(64, 1), 1.0, method="fd", tol=1e-9, max_points=2**12)
