"""The segment discretisation and the continuum optimum (gaitsearch.weak.segment.forms,
gaitsearch.optimization.continuum).

References: the exact spectral evaluator (gaitsearch.weak.spectral.solver) for band-limited controls;
an extended-precision (long double) evaluation of a segment control written here (Cox-de Boor
recursion, Gauss-Legendre nodes refined by Newton, the seam weight in long double) for the
round-off;
the Fourier projection (L = 256, 512, error O(1/L) for a control that jumps across the seam) for a
seam-jump control; the Fourier L-sequence of certified optima, extrapolated in 1/L.
"""
import json
import math

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import cli
from gaitsearch.asymptotics import edge_layer, small_lambda
from gaitsearch.optimization.continuum import (NotConverged, _estimate, continuum_optimum,
                                               default_mesh, discrete_optimum, round_off)
from gaitsearch.optimization.polish import polish_kkt
from gaitsearch.optimization.qcqp import solve_qcqp
from gaitsearch.weak import functionals as fn
from gaitsearch.weak.spectral import solver as spectral
from gaitsearch.weak.evaluation import fourier_projection
from gaitsearch.weak.segment.forms import (SegmentDiscretisation, _rule, forms_of_fields,
                                           layer_width, segment_forms)
from gaitsearch.weak.segment.splines import gauss_rule, half_nodes

OM = 4 * math.pi**2


def _points(width, p, lam):
    """The segment rule (side, d, w) and its points y."""
    rule = _rule(SegmentDiscretisation(half_nodes(width), p), lam)
    return rule, rule[0] * (0.5 - rule[1])


def _values(Wd, Ud, W1s, rule, lam):
    """Functionals of one (W, U) pair given as exact values at the rule's points."""
    M = forms_of_fields([a[:, None] for a in Wd], [a[:, None] for a in Ud], [W1s], rule, lam, OM)
    c = np.array([1.0, 1.0])
    return {k: float(np.real(c.conj() @ v @ c)) / 2 for k, v in M.items()}


@pytest.mark.parametrize("lam", [0.0, 1.0, 100.0, 1e4, 1e8, 1e12])
@pytest.mark.parametrize("which", ["travelling", "L4 optimum"])
def test_functionals_match_spectral(lam, which):
    """The (W, U) formulas of the segment forms (S = W - (W'' + lam U)/kappa, R, H) against the
    exact spectral evaluator, for smooth periodic controls with W its spectral solution."""
    ctrl = (gs.limits.travelling_wave() if which == "travelling"
            else gs.optimize(gs.Basis(L=4), 100.0).control)
    ev = gs.evaluate(ctrl, lam)
    S, U = spectral.spectra_of(ctrl)
    _, _, W = spectral.first_order(S, U, OM, lam)
    _, q = spectral.wavenumbers(S.shape[-1])
    rule, x = _points(0.05 * layer_width(lam), 10, lam)
    E = np.exp(1j * np.outer(x, q))
    Wd = [(E * (1j * q) ** nu) @ W[0] for nu in range(4)]
    Ud = [(E * (1j * q) ** nu) @ U[0] for nu in range(2)]
    v = _values(Wd, Ud, (np.exp(0.5j * q) * 1j * q) @ W[0], rule, lam)
    assert v["P"] == pytest.approx(ev.P2, rel=1e-9, abs=1e-13)
    assert v["C_mech"] == pytest.approx(ev.C2_mech, rel=1e-12, abs=1e-13)
    assert v["C_chem"] == pytest.approx(ev.C2_chem, rel=1e-12, abs=1e-13)
    assert v["A"] == pytest.approx(ev.amplitude, rel=1e-12)


def _jump_control_values(lam, J=0.3, a=0.2):
    """A control with u1 jumping by J across the seam: U = J y (zero mean), W = a e^{2 pi i y}
    - lam J B(y) with B = y^3/6 - y/24 (B, B' periodic, B'' jumps by 1), so that S is periodic
    (W'' jump = -lam U jump).  Returns the exact segment values and the Fourier projection's
    spectral values at L = 256 and 512."""
    kap = 1j * OM + lam
    Wf = [lambda y: a * np.exp(2j * np.pi * y) - lam * J * (y**3 / 6 - y / 24),
          lambda y: 2j * np.pi * a * np.exp(2j * np.pi * y) - lam * J * (y**2 / 2 - 1 / 24),
          lambda y: -(2 * np.pi) ** 2 * a * np.exp(2j * np.pi * y) - lam * J * y,
          lambda y: -1j * (2 * np.pi) ** 3 * a * np.exp(2j * np.pi * y) - lam * J + 0 * y]
    Uf = [lambda y: J * y + 0j, lambda y: J + 0j * y]
    rule, x = _points(0.01, 12, lam)
    exact = _values([f(x) for f in Wf], [f(x) for f in Uf], Wf[1](np.array(0.5)), rule, lam)
    xs, ws = gauss_rule(np.linspace(-0.5, 0.5, 101), 30)
    Sx = Wf[0](xs) - (Wf[2](xs) + lam * Uf[0](xs)) / kap
    Ux = Uf[0](xs)
    out = []
    for L in (256, 512):
        ls = np.arange(-L, L + 1)
        E = np.exp(-2j * np.pi * np.outer(ls, xs)) * ws
        A = np.stack([E @ Sx, E @ Ux])
        A[:, L] = 0.0
        Ny = spectral.fft_size(L)
        F = spectral.to_fft_order(A[:, None, :], Ny)
        out.append(spectral.evaluate_spectra(F[0], F[1], OM, lam))
    return exact, out


@pytest.mark.parametrize("lam", [1.0, 100.0])
def test_seam_jump_control_against_fourier_projection(lam):
    """For a control jumping across the seam, the Fourier projection converges like 1/L: its
    values at L = 256, 512 extrapolated in 1/L agree with the exact segment values to well
    within the increment (measured: relative 1e-6 or better)."""
    exact, (f1, f2) = _jump_control_values(lam)
    for key, name in (("P", "P2"), ("C_mech", "C2_mech"), ("C_chem", "C2_chem"),
                      ("A", "amplitude")):
        a, b = float(f1[name]), float(f2[name])
        rich = 2 * b - a
        scale = abs(exact["A"])
        assert abs(b - exact[key]) < 2e-3 * scale          # plain projection: O(1/L)
        assert abs(rich - exact[key]) < 1e-5 * scale, (key, exact[key], a, b, rich)


@pytest.mark.parametrize("lam, rtol", [(1.0, 1e-8), (100.0, 5e-5)])
def test_continuum_optimum_against_fourier_limit(lam, rtol):
    """The continuum optimum against the Fourier L-sequence extrapolated in 1/L
    (2 P(64) - P(32); measured relative difference 1.6e-9 at lam = 1, 1.9e-5 at lam = 100 with
    increment ratio 0.503), and above every Fourier optimum (the continuum space contains better
    approximations)."""
    g = continuum_optimum(lam, tol=1e-9 if lam == 1.0 else 1e-6)
    P = {L: gs.optimize(gs.Basis(L=L), lam).P2 for L in (16, 32, 64)}
    rich = 2 * P[64] - P[32]
    assert abs(rich - g.P2) < rtol * g.P2
    for L, v in P.items():
        assert g.P2 >= v - g.error_estimate
    assert g.C2 == pytest.approx(0.5, rel=1e-9)
    assert g.amplitude == pytest.approx(1.0, rel=1e-8)


def test_continuum_small_lambda_and_zero():
    """lam = 0 is the Fourier L = 1 optimum 1/(4 pi) exactly; lam = 1e-2 is just below it."""
    g0 = continuum_optimum(0.0)
    assert g0.P2 == pytest.approx(1 / (4 * math.pi), rel=1e-12)
    g = continuum_optimum(1e-2)
    assert 0.0795 < g.P2 < 1 / (4 * math.pi)
    assert g.P2 >= gs.optimize(gs.Basis(L=8), 1e-2).P2 - g.error_estimate


@pytest.mark.parametrize("lam", [1e4, 1e8, 1e10, 1e12])
def test_error_estimate_is_conservative(lam):
    """The estimate at tol = 1e-4 covers the distance to a finer space (p + 3, solved afresh by
    the certified QCQP and polished, not warm-started from the sequence; measured at lam = 1e4:
    estimate 1.4e-5, distance 2.7e-6; 1e8: 5.5e-4 and 1.25e-4; 1e10: 2.3e-3 and 5.5e-4; 1e12:
    8.4e-3 and 1.7e-3; the tail assumes the ratio of the last two increments, and the
    convergence in p is faster than geometric, so the extrapolation overshoots)."""
    g = continuum_optimum(lam, tol=1e-4)
    sol, _, _ = discrete_optimum(lam, g.control.disc.dnodes, g.sequence[-1][0] + 3)
    assert abs(g.P2 - sol.value) <= g.error_estimate
    assert sol.value >= g.P2_discrete - round_off(lam, g.P2)            # nested spaces: monotone
    assert g.error_estimate <= 1e-4 * g.P2 and not g.at_floor


def test_second_harmonic_space_contains_the_first():
    """K = 2 contains the K = 1 controls: its optimum is at least the K = 1 optimum."""
    g1, g2 = continuum_optimum(100.0), continuum_optimum(100.0, K=2)
    assert g2.P2_discrete >= g1.P2_discrete - 1e-12
    assert g2.control.K == 2


def test_segment_control_round_trip(tmp_path):
    g = continuum_optimum(100.0)
    c = g.control
    ev = gs.evaluate(c, 100.0)
    assert ev.P2 == pytest.approx(g.P2_discrete, rel=1e-10)
    path = c.save(tmp_path / "c.json")
    c2 = gs.SegmentControl.load(path)
    assert gs.evaluate(c2, 100.0).P2 == ev.P2
    jump = c.seam_jump()
    assert abs(jump[0]) > 1e-3                                  # the optimum jumps at the seam
    s, u = c.sample(8, 16)
    assert s.shape == (8, 16)
    # the Fourier projection's amplitude tends to the control's (L2 projection)
    a = [gs.evaluate(c.to_control(L), 100.0).amplitude for L in (8, 64)]
    assert abs(a[1] - ev.amplitude) < abs(a[0] - ev.amplitude)


def test_bad_input():
    with pytest.raises(ValueError):
        continuum_optimum(-1.0)
    with pytest.raises(ValueError):
        continuum_optimum(1.0, tol=0.0)
    with pytest.raises(NotConverged):
        continuum_optimum(1e4, tol=1e-12, p_max=6)
    with pytest.raises(ValueError):
        SegmentDiscretisation(half_nodes(0.01), 2)


def test_above_validated_range_raises():
    """Above LAM_MAX the discretisation cannot certify its accuracy: a clear error, no number."""
    with pytest.raises(NotConverged, match="LAM_MAX"):
        continuum_optimum(1e13)


@pytest.mark.parametrize("lam", [1.0, 1e4, 1e12])
@pytest.mark.parametrize("which", ["travelling", "L4 optimum"])
def test_segment_control_evaluate_matches_spectral(lam, which):
    """gs.evaluate of a SegmentControl (written at lam = 0, re-solved at each lam by
    SegmentControl.at_lambda) against the exact spectral evaluator of the Fourier control it
    came from.  Measured: P2 within 4e-8, C2 within 2e-5 (lam = 1e12), amplitude 4e-8 for the
    L4 optimum (fit residual 2.5e-8 on the default lam = 0 mesh at p = 10); 1e-10 for the
    travelling wave."""
    ctrl = (gs.limits.travelling_wave() if which == "travelling"
            else gs.optimize(gs.Basis(L=4), 100.0).control)
    seg = gs.SegmentControl.from_control(ctrl, default_mesh(0.0), 10)
    ev, ref = gs.evaluate(seg, lam), gs.evaluate(ctrl, lam)
    tol = 1e-9 if which == "travelling" else 1e-4
    for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
        assert getattr(ev, name) == pytest.approx(getattr(ref, name), abs=tol * ref.amplitude)
    assert ev.error_estimate < 1e-3


def test_floor_rule_needs_convergence_into_the_band():
    """The round-off rule of the estimate (continuum.py, _estimate): increments within twice the
    floor stop the refinement only after one above it; the lam = 1e12 sequence of the QCQP
    without the Newton polish, with a floor of 1e-14 lam (p = 4 .. 9), has p = 5, 6 in the band
    and p = 7 0.035 above p = 6."""
    P = [207.360485, 207.371803, 207.370077, 207.404893, 207.408303, 207.405339]
    noise = 1e-12 * 207.4 + 1e-14 * 1e12
    assert _estimate(np.diff(P[:3]), noise, 1e12, 6, P[:3]) is None
    assert _estimate(np.diff(P[:4]), noise, 1e12, 7, P[:4]) is None
    tail, err, at_floor = _estimate(np.diff(P), noise, 1e12, 9, P)
    assert at_floor and tail == 0.0
    assert err == pytest.approx(2 * noise + (P[4] - P[3]))
    with pytest.raises(NotConverged):
        _estimate(np.diff(P[:2] + [P[1] - 3 * noise]), noise, 1e12, 6, P[:2])


def test_small_lambda_slope_agrees_with_asymptotics():
    """(P2*(lam) - 1/(4 pi))/lam -> a = -1/(8 pi^3) (gaitsearch.asymptotics.small_lambda,
    derived there by perturbing the lam = 0 problem), with an O(lam) remainder.  Measured:
    slope - a = 4.806e-7 at lam = 1e-3 and 4.827e-6 at 1e-2, i.e. 4.81e-4 lam and 4.83e-4 lam
    (the Fourier optima's O(lam^2) coefficient is 4.803e-4, README "Asymptotic limits")."""
    for lam in (1e-3, 1e-2):
        g = continuum_optimum(lam, tol=1e-11)
        slope = (g.P2 - 1 / (4 * math.pi)) / lam
        assert g.error_estimate / lam < 1e-8
        assert abs(slope - small_lambda.SLOPE) <= 1e-3 * lam


def test_large_lambda_approaches_edge_layer_constant():
    """P2*(lam)/lam^(1/4) -> c of the reduced leading-order problem (gaitsearch.asymptotics.
    edge_layer.leading_constant, c = 0.2074133), the neglected terms O(lam^(-1/4)) relative.
    Measured relative differences: -9.8e-4 at lam = 1e8, -9.1e-5 at 1e10 (and -1.9e-6 at 1e12,
    within that point's error bar 4.1e-5)."""
    c = edge_layer.leading_constant()["c"]
    for lam in (1e8, 1e10):
        g = continuum_optimum(lam)
        rel = (g.P2 / lam**0.25 - c) / c
        assert abs(rel) <= lam**-0.25
        assert abs(rel) > g.error_estimate / g.P2          # a difference the estimate resolves


@pytest.mark.parametrize("lam", [100.0, 1e6])
def test_mechanical_and_chemical_parts_against_spectral(lam):
    """SegmentControl.parts (u1 set to zero / s1 set to zero, refitted) against the exact spectral
    evaluator of the Basis(L=4) optimum with the other field zeroed on its sampled grid."""
    c = gs.optimize(gs.Basis(L=4), lam).control
    s, u = c.sample(16, 32)
    ref_m = gs.evaluate(gs.Control.from_fields(s=s, u=0 * u, T=c.period), lam).P2
    ref_c = gs.evaluate(gs.Control.from_fields(s=0 * s, u=u, T=c.period), lam).P2
    sc = gs.SegmentControl.from_control(c, default_mesh(lam), 8, lam)
    mech, chem, residual = sc.parts()
    assert residual < 1e-5
    # the scale: from_control's own fit (p = 8) moves P2 by 1.1e-6 relative at lam = 100
    tol = 1e-5 * abs(gs.evaluate(c, lam).P2)
    assert mech.values()["P2"] == pytest.approx(ref_m, abs=tol)
    assert chem.values()["P2"] == pytest.approx(ref_c, abs=tol)


def test_cli_continuum_writes_a_segment_control_that_evaluate_reads(tmp_path, capsys):
    """``gaitsearch continuum`` -> SegmentControl JSON (request, result, provenance) ->
    ``gaitsearch evaluate``: the saved control's own functionals are the certified optimum of
    its space (P2_discrete, C2 = 1/2, amplitude 1), and at another lambda the segment
    evaluator agrees with the Fourier projection L = 64's spectral value to its 1/L error."""
    out = tmp_path / "c.json"
    assert cli.main(["continuum", "--lam", "1", "--out", str(out)]) == 0
    made = json.loads(capsys.readouterr().out)
    ctrl, meta = gs.SegmentControl.load_with_metadata(out)
    assert meta["lam"] == 1.0 and meta["result"]["P2"] == made["P2"]
    assert meta["provenance"]["code_version"]
    assert cli.main(["evaluate", str(out)]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert ev["P2"] == pytest.approx(made["P2_discrete"], rel=1e-12)
    assert ev["C2"] == pytest.approx(0.5, rel=1e-10)
    assert ev["amplitude"] == pytest.approx(1.0, rel=1e-9)
    assert cli.main(["evaluate", str(out), "--lam", "10"]) == 0
    ev10 = json.loads(capsys.readouterr().out)
    ref = gs.evaluate(ctrl.to_control(64), 10.0).P2
    assert ev10["P2"] == pytest.approx(ref, rel=1e-4)
    assert cli.main(["continuum", "--lam", "1", "--out", str(out)]) == 2        # exists
    assert cli.main(["evaluate", str(out), "--method", "fd"]) == 2
    capsys.readouterr()


def test_fourier_projection_tolerance():
    """fourier_projection picks the smallest L meeting rtol and refuses what L_max cannot reach
    (the continuum optimum at lam = 100 projects with a 1/L error: 2.7e-2 at L = 64)."""
    g = continuum_optimum(100.0)
    proj, L, err = fourier_projection(g.control, 100.0, rtol=3e-2)
    assert L == 64 and err <= 3e-2
    assert abs(gs.evaluate(proj, 100.0).P2 / g.P2_discrete - 1) == pytest.approx(err)
    with pytest.raises(ValueError, match="1/L"):
        fourier_projection(g.control, 100.0, rtol=1e-3, L_max=64)


# --- extended precision ------------------------------------------------------------------
LD = np.longdouble


def _gauss_ld(n):
    """Gauss-Legendre nodes and weights in long double (float64 nodes refined by Newton)."""
    x = np.polynomial.legendre.leggauss(n)[0].astype(LD)
    for _ in range(8):
        p0, p1 = np.ones_like(x), x.copy()
        for k in range(2, n + 1):
            p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
        dp = n * (x * p1 - p0) / (x * x - 1)
        x = x - p1 / dp
    return x, 2 / ((1 - x * x) * dp * dp)


def _bspline_ld(t, k, x, nu):
    """Dense (len(x), n) nu-th derivatives of the degree-k B-splines on knots t at x, long double:
    Cox-de Boor for degree k - nu, then the derivative recursion on the coefficients."""
    t = np.asarray(t, dtype=LD)
    n = t.size - k - 1
    D = np.eye(n, dtype=LD)
    tk, kk = t, k
    for _ in range(nu):
        m = tk.size - kk - 1
        gap = tk[kk + 1:kk + m] - tk[1:m]
        c = np.where(gap > 0, kk / np.where(gap > 0, gap, 1), 0)
        step = np.zeros((m - 1, m), dtype=LD)
        step[np.arange(m - 1), np.arange(m - 1)] = -c
        step[np.arange(m - 1), np.arange(1, m)] = c
        D, tk, kk = step @ D, tk[1:-1], kk - 1
    B = np.zeros((x.size, tk.size - 1), dtype=LD)
    for i in range(tk.size - 1):
        if tk[i] < tk[i + 1]:
            B[:, i] = (x >= tk[i]) & ((x < tk[i + 1]) | ((tk[i + 1] == tk[-1]) & (x == tk[-1])))
    for j in range(1, kk + 1):
        Bn = np.zeros((x.size, tk.size - j - 1), dtype=LD)
        for i in range(tk.size - j - 1):
            a, b = tk[i + j] - tk[i], tk[i + j + 1] - tk[i + 1]
            if a > 0:
                Bn[:, i] += (x - tk[i]) / a * B[:, i]
            if b > 0:
                Bn[:, i] += (tk[i + j + 1] - x) / b * B[:, i + 1]
        B = Bn
    return B @ D


def _values_ld(ctrl):
    """P2, C2 and amplitude of a K = 1 SegmentControl in long double, on a Gauss rule of its own
    (p + 6 points on the mesh cells, split down to the layer width near the edges)."""
    D, lam, Om = ctrl.disc, LD(ctrl.lam), LD(ctrl.omega)
    w0 = layer_width(ctrl.lam)
    cuts = w0 * np.r_[np.arange(0, 16) / 2, 8 * 1.25 ** np.arange(0, 30)]
    edges = np.unique(np.r_[D.dnodes, cuts[cuts < 0.5]]).astype(LD)
    xi, wi = _gauss_ld(D.p + 6)
    a, b = edges[:-1, None], edges[1:, None]
    d = (0.5 * (a + b) + 0.5 * (b - a) * xi).ravel()
    w = (0.5 * (b - a) * wi).ravel()
    c = ctrl.coefs[0].astype(np.clongdouble)
    cw, cu = c[:D.W.size], c[D.W.size:]
    kap = np.clongdouble(1j) * Om + lam
    h, hu = D.W.half.size, D.U.half.size
    tot = dict(P=LD(0), C=LD(0), A=LD(0))
    for side in (-1, 1):                     # left half: y = -1/2 + d; right: y = 1/2 - d
        sw, su = (slice(0, h), slice(0, hu)) if side < 0 else (slice(h, 2 * h), slice(hu, 2 * hu))
        Wn = [(-side) ** nu * _bspline_ld(D.W.half.knots, D.p, d, nu) @ cw[sw] for nu in range(4)]
        Un = [(-side) ** nu * _bspline_ld(D.U.half.knots, D.p, d, nu) @ cu[su] for nu in range(2)]
        Sp = Wn[1] - (Wn[3] + lam * Un[1]) / kap
        Z = (Wn[2] - np.clongdouble(1j) * Om * Un[0]) / kap
        dZU = (Wn[3] + lam * Un[1]) / kap
        s = np.sqrt(lam)
        H = side * np.exp(-s * d) * np.expm1(-2 * s * (LD(0.5) - d)) / (2 * np.expm1(-s))
        # V1 = -W'(1/2) = +dW/dd at d = 0 on the right half
        V1 = (_bspline_ld(D.W.half.knots, D.p, np.array([LD(0)]), 1) @ cw[h:])[0]
        f = lambda v: v[None, :]  # noqa: E731
        pw = lambda x, y: fn.pair(f(x), f(y)) @ w  # noqa: E731
        pH = lambda x, y: fn.pair(f(x), f(y)) @ (w * H)  # noqa: E731
        tot["P"] += fn.second_order_rhs(f(Wn[1]), np.array([[V1]]), f(dZU), 0.0, f(lam * Z),
                                        f(lam * Un[0]), f(Z), f(Un[0]), pair=pH)[0]
        tot["C"] += (fn.mech_cost_density(Wn[1], Sp, pair=pw)
                     + fn.chem_cost_density(lam * Z, Un[0], pair=pw))
        tot["A"] += fn.amplitude_density(Sp, Un[0], pair=pw)
    return tot


@pytest.mark.parametrize("lam, p", [(1e8, 6), (1e10, 6), (1e12, 6), (3.16e7, 6), (10**5.5, 6),
                                    (237.1, 3), (1e3, 3)])
def test_round_off_floor_against_long_double(lam, p):
    """The floor of the estimate (round_off) covers the float64 error of the discrete optimum,
    measured against the same control's functionals in long double (_values_ld) carried to
    first order onto the constraints with the optimum's multipliers:
    ``P_ld + mu (cost - C_ld) + nu (1 - A_ld)`` is the optimum of the exact forms to second
    order.  Measured differences (p = 6): 1.4e-11 (1e8), 2.4e-9 (1e10), 1.6e-7 (1e12), against
    floors 1.0e-9, 1.0e-7, 1.0e-5.  At lam = 3.16e7 and 10^5.5 the width node falls just
    below a geometric node of the grading (an element of 0.025 and 0.14 times its inner
    neighbour if both were kept: 19 and 2.3 times the floor off); at lam = 237.1 the seam
    weight's scale is a fifth of the largest cells (the forms on the unsplit cells: 5800 times
    the floor off at p = 3); at lam = 1e3 and p = 3 the p + 3 Gauss points a piece of the
    weight's rule leave 4.2 times the floor."""
    sol, ctrl, _ = discrete_optimum(lam, default_mesh(lam), p)
    v = _values_ld(ctrl)
    exact = float(v["P"]) + sol.mu * (0.5 - float(v["C"])) + sol.nu * (1.0 - float(v["A"]))
    assert abs(sol.value - exact) <= round_off(lam, sol.value), (sol.value, exact)


def test_default_mesh_has_no_tiny_element():
    """From the edge inwards, every element of the default half-mesh is at least sigma = 0.3
    times the one before it and at most (1 - sigma^2) / sigma^2 times it (the geometric
    grading's own ratio 1/sigma, and the width node between two geometric nodes), at every
    lam of a fine grid over 1e-2 .. 1e12 and at small omega."""
    sigma = 0.3
    for lam in np.r_[np.logspace(-2, 12, 1401), 3.16e7]:
        for omega in (OM, 1e-3):
            h = np.diff(default_mesh(lam, omega))
            q = h[1:] / h[:-1]
            assert q.min() >= sigma and q.max() <= (1 + 1e-9) * (1 - sigma**2) / sigma**2, (
                lam, omega, q)


def test_polishing_recovers_what_the_eigen_solver_loses():
    """lam = 1e12, p = 5: the certified QCQP's optimum is found only to eps |P - mu C| (the gap
    of its own certificate is 0.14 on P2 = 207, and its value moves by 1e-2 under round-off
    changes of the forms).  Newton polishing from it, and the warm start from the p = 4
    optimum (continuum_optimum's path, certified by one eigen-solve), reach the same value to
    the round-off floor (1e-5; measured 3e-13), above the QCQP's value (measured 207.3803 ->
    207.40235) and within its dual bound (207.518).  At lam = 1 (certificate gap 3e-17) the
    polish returns from a perturbed start to the certified optimum."""
    lam = 1e12
    D = SegmentDiscretisation(default_mesh(lam), 5)
    F, Qs = segment_forms(D, lam, OM)
    C = F["C_mech"] + F["C_chem"]
    ref = solve_qcqp(F["P"], C, F["A"], 0.5, 1.0)
    r = Qs[0].shape[1]
    rot = lambda x: np.r_[-x[r:], x[:r]]  # noqa: E731
    floor = round_off(lam, ref.value)
    assert ref.gap > 1000 * floor                       # the eigen-solver's inaccuracy
    pol = polish_kkt(F["P"], C, F["A"], ref.x, ref.mu, ref.nu, 0.5, 1.0, [rot])
    assert pol.converged and ref.value <= pol.value <= ref.upper_bound
    s4, c4, _ = discrete_optimum(lam, D.dnodes, 4)
    warm, _, _ = discrete_optimum(lam, D.dnodes, 5, start=(c4, s4.mu, s4.nu))
    assert warm.iterations == 1                         # accepted by its one-solve certificate
    assert abs(warm.value - pol.value) <= 2 * floor

    D = SegmentDiscretisation(default_mesh(1.0), 6)
    F, Qs = segment_forms(D, 1.0, OM)
    C = F["C_mech"] + F["C_chem"]
    ref = solve_qcqp(F["P"], C, F["A"], 0.5, 1.0)
    assert ref.gap < 1e-15
    r = Qs[0].shape[1]
    rng = np.random.default_rng(1)
    x0 = ref.x + 1e-3 * np.linalg.norm(ref.x) * rng.standard_normal(ref.x.size) / np.sqrt(2 * r)
    x, value, mu, nu, steps, residual = polish_kkt(F["P"], C, F["A"], x0, 1.01 * ref.mu,
                                                   0.99 * ref.nu, 0.5, 1.0, [rot])
    assert steps >= 2 and residual <= 1e-12
    assert value == pytest.approx(ref.value, rel=1e-12)
    assert mu == pytest.approx(ref.mu, rel=1e-9) and nu == pytest.approx(ref.nu, rel=1e-9)


@pytest.mark.parametrize("lam", [1e2, 1e4, 1e12])
def test_seam_rule_integrates_like_the_refined_rule(lam):
    """The Gauss rules of the seam weight (p + 1 points a cell, measure_gauss_rule) give the
    integrals of every polynomial of degree 2p + 1 on each cell (Legendre polynomials of the
    cell) against |H| dy that the refined Gauss-Legendre rule gives (p + 3 points on every
    piece), to round-off of the cell's mass."""
    from numpy.polynomial import legendre
    from gaitsearch.weak.segment.quadrature import measure_gauss_rule
    p = 6
    dn = default_mesh(lam)
    d, w = gauss_rule(dn, p + 3, [0.0], layer_width(lam))
    h = w * fn.seam_weight(0.5 - d, lam)
    x, wx = measure_gauss_rule(dn, p + 1, d, h)
    assert x.size <= (p + 1) * (dn.size - 1) < d.size
    for a, b in zip(dn[:-1], dn[1:]):
        on, onx = (d > a) & (d < b), (x > a) & (x < b)
        mass = h[on].sum()
        if mass < 1e-100 * h.max():
            continue
        for deg in range(2 * p + 2):
            c = np.eye(deg + 1)[deg]
            ref = h[on] @ legendre.legval((2 * d[on] - a - b) / (b - a), c)
            new = wx[onx] @ legendre.legval((2 * x[onx] - a - b) / (b - a), c)
            assert abs(new - ref) <= 1e-14 * mass, (a, b, deg)


@pytest.mark.parametrize("lam", [1e2, 1e12])
def test_every_level_is_certified_by_its_warm_start(lam, monkeypatch):
    """The first level starts from the approximate optimum of degree 3 (the multiplier search
    of _dual_start), the others from the level below: each is accepted by its Cholesky
    certificate (no certified QCQP runs), and the dual bound lies above the value by less
    than the round-off floor."""
    from gaitsearch.optimization import segment_optimum as so
    ran = []
    monkeypatch.setattr(so, "_polished_qcqp", lambda *a, **k: ran.append(a) or None)
    g = continuum_optimum(lam)
    assert not ran
    assert 0 <= g.upper_bound - g.P2_discrete <= 2 * round_off(lam, g.P2_discrete)
