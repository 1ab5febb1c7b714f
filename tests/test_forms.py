"""Quadratic forms of P2, C2_mech, C2_chem and the amplitude (gaitsearch.weak.forms).

References, none of them computed by the code under test:

* the direct spectral evaluator ``gaitsearch.evaluate`` (it forms P2 of one control from its
  own fields; the forms are assembled from bilinear products of basis-vector fields);
* closed forms at lam = 0 (section V), derived below per travelling wave;
* closed forms of the lam -> infinity limit (section VI, eqs. (40), (41)), with their
  first-order convergence in 1/lam measured;
* symmetries: a time shift preserves every functional, the mirror y -> -y flips P2.
"""
import math

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.weak.forms import Forms, quadratic_forms

OMEGA = 4 * math.pi**2

BASES = [
    gs.Basis(),                                  # the paper's 8-coefficient ansatz
    gs.Basis(L=3, K=2, u_mean=True),             # several modes, with the uniform chemical mode
    gs.Basis(L=2, K=3, fields="s"),              # mechanical only
    gs.Basis(L=2, K=2, fields="u"),              # chemical only
]
LAMS = [0.0, 1e-3, 0.7, 25.0, 1e5]


def _ids(b):
    return b.describe().split(" omega")[0] + (" +u0" if b.u_mean else "")


# --------------------------------------------------------------------------------------------
# x'Px against the direct evaluator
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("basis", BASES, ids=_ids)
@pytest.mark.parametrize("lam", LAMS)
def test_forms_match_direct_evaluation(basis, lam):
    # Same mathematics, different order of summation: agreement to round-off.  Values are
    # compared relative to the amplitude of the control (P2, C2 and amplitude all scale with
    # it), and 1e-12 allows for a few hundred terms of size ~ 1 at double precision.
    F = quadratic_forms(basis, lam)
    rng = np.random.default_rng(7)
    for _ in range(4):
        x = rng.standard_normal(basis.size)
        ev = gs.evaluate(gs.Control(basis, x), lam)
        v = F.values(x)
        for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
            assert abs(v[name] - getattr(ev, name)) <= 1e-12 * ev.amplitude, name
        assert abs(v["C2"] - ev.C2) <= 1e-12 * ev.amplitude


def test_values_accepts_batches():
    F = quadratic_forms(gs.Basis(), 2.0)
    X = np.random.default_rng(0).standard_normal((5, 8))
    batch = F.values(X)
    for i in range(5):
        one = F.values(X[i])
        # the batch goes through the same einsum: equal to the last bits
        assert batch["P2"][i] == pytest.approx(one["P2"], rel=1e-14, abs=1e-15)
    assert batch["P2"].shape == (5,)


# --------------------------------------------------------------------------------------------
# lam = 0: closed forms per travelling wave
# --------------------------------------------------------------------------------------------
def _reference_lam0(basis):
    """Closed-form matrices at lam = 0.

    Derivation.  At lam = 0, with j1 = -d_y w1 and f1 = -d_y s1, eq. (21) is
    ``d_t j1 - d_yy j1 = d_t f1`` (eq. (29)).  For one wave
    ``f1 = Re F e^{i(Omega t + Q y)}`` (alpha = Q^2) it gives ``J = F i Omega/(i Omega + alpha)``
    and ``rho1 = (f1 - j1)/(iQ)``: ``R = F alpha/(iQ (i Omega + alpha))``.  Time and space
    averages of products of waves vanish unless the waves are the same, so per wave

        C2 = <mean(j1 f1)> = |F|^2/2 * Omega^2/(Omega^2 + alpha^2),
        P2 = <mean(rho1 j1)> (eq. (30)) = -|F|^2/2 * Omega alpha/(Q (Omega^2 + alpha^2)).

    A block (cc, cs, sc, ss) = (a, b, c, d) of s1 at (k, l), q = 2 pi l, Omega = k omega, is the
    sum of the waves cos/sin(Omega t -+ q y) with squared amplitudes ((a+d)^2 + (c-b)^2)/4
    (towards +y, Q = -q) and ((a-d)^2 + (b+c)^2)/4 (Q = +q), and |F| = q |S|.  Summing,

        P2 = q^3 Omega (a d - b c) / (2 (Omega^2 + q^4)),
        C2 = q^2 Omega^2 (a^2 + b^2 + c^2 + d^2) / (4 (Omega^2 + q^4)),
        amplitude = q^2 (a^2 + b^2 + c^2 + d^2)/4  (+ (a^2 + ...)/4 for u1, 1/2 per l = 0 term).

    The travelling wave of ``gs.limits.travelling_wave`` (a = d = 0, c = -b = sqrt(2)/(2 pi), k = l = 1) gives
    1/(4 pi), 1/2 and 1.  u1 enters nothing but the amplitude, and C2_chem = 0.
    """
    n = basis.size
    P, C, A = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for f, k, tm, l, sp in basis._table:
        i = basis.index(f, k, tm, l, sp)
        q, Om = 2 * math.pi * l, k * basis.omega
        if f == "u":
            A[i, i] = 0.5 if l == 0 else 0.25
            continue
        A[i, i] = q * q / 4
        C[i, i] = q * q * Om**2 / (4 * (Om**2 + q**4))
        if (tm, sp) == ("cos", "cos"):
            a, b = i, basis.index(f, k, "cos", l, "sin")
            c, d = basis.index(f, k, "sin", l, "cos"), basis.index(f, k, "sin", l, "sin")
            w = q**3 * Om / (2 * (Om**2 + q**4))
            P[a, d] = P[d, a] = w / 2
            P[b, c] = P[c, b] = -w / 2
    return P, C, A


@pytest.mark.parametrize("basis", [gs.Basis(), gs.Basis(L=3, K=2, u_mean=True),
                                   gs.Basis(L=2, K=3, fields="s"), gs.Basis(L=1, K=2, omega=5.0)],
                         ids=_ids)
def test_lam0_closed_form(basis):
    # closed forms evaluated in double precision: entries agree to a few ulps of their size
    F = quadratic_forms(basis, 0.0)
    P, C, A = _reference_lam0(basis)
    scale = max(np.abs(P).max(), np.abs(C).max(), np.abs(A).max())
    assert np.abs(F.P - P).max() <= 1e-13 * scale
    assert np.abs(F.C_mech - C).max() <= 1e-13 * scale
    assert np.abs(F.A - A).max() <= 1e-13 * scale
    assert np.abs(F.C_chem).max() == 0.0          # lam * (...) with lam = 0 exactly


def test_travelling_wave_values():
    # docs/paper-notes.md, note 1: P2 = 1/(4 pi), C2 = 1/2, amplitude 1 at lam = 0
    F = quadratic_forms(gs.Basis(), 0.0)
    v = F.values(gs.limits.travelling_wave().coeffs)
    assert v["P2"] == pytest.approx(1 / (4 * math.pi), rel=1e-14)
    assert v["C2"] == pytest.approx(0.5, rel=1e-14)
    assert v["amplitude"] == pytest.approx(1.0, rel=1e-14)


# --------------------------------------------------------------------------------------------
# lam -> infinity: eqs. (40) and (41)
# --------------------------------------------------------------------------------------------
def _reference_lam_inf(basis):
    """Limits as lam -> infinity (section VI, docs/paper-notes.md, note 3: w1 - s1 - u1 -> 0).

    ``C2 -> <mean((d_y (s1 + u1))^2)>`` (eq. (40)): per (k, l >= 1) coefficient pair of s1 and
    u1 with the same (time, space) functions, ``q^2 (x_s + x_u)^2 / 4``.

    ``P2 -> -(1/2) d_y <u1^2>`` at the seam y = 1/2 (eq. (41)).  Per harmonic write
    ``u1 = cos(Omega t) alpha(y) + sin(Omega t) beta(y)``; then ``<u1^2> = (alpha^2 + beta^2)/2``
    and ``d_y <u1^2> = alpha alpha' + beta beta'``.  At y = 1/2, ``cos(q_l/2) = (-1)^l`` and
    ``sin(q_l/2) = 0``, so ``alpha(1/2) = sum_l a_l (-1)^l`` (cos-space coefficients, the uniform
    mode l = 0 included) and ``alpha'(1/2) = sum_l b_l q_l (-1)^l`` (sin-space).  Different l
    couple (docs/paper-notes.md, note 4).
    """
    n = basis.size
    P, C, A = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for f, k, tm, l, sp in basis._table:
        i = basis.index(f, k, tm, l, sp)
        q = 2 * math.pi * l
        A[i, i] = (0.5 if l == 0 else 0.25) if f == "u" else q * q / 4
        for g in basis.fields:
            try:
                C[i, basis.index(g, k, tm, l, sp)] = q * q / 4
            except KeyError:
                pass
    if "u" in basis.fields:
        for k in range(1, basis.K + 1):
            for tm in ("cos", "sin"):
                val, der = np.zeros(n), np.zeros(n)
                for l in range(0 if basis.u_mean else 1, basis.L + 1):
                    val[basis.index("u", k, tm, l, "cos")] = (-1) ** l
                    if l:
                        der[basis.index("u", k, tm, l, "sin")] = 2 * math.pi * l * (-1) ** l
                M = np.outer(val, der)
                P -= 0.25 * (M + M.T)
    return P, C, A


@pytest.mark.parametrize("basis", [gs.Basis(), gs.Basis(L=3, K=2, u_mean=True),
                                   gs.Basis(L=2, K=2, fields="u")], ids=_ids)
def test_large_lam_limit_first_order(basis):
    # The corrections are O(1/lam) (lam z = -d_t u1 + d_yy (s1+u1) + O(1/lam)): the error must
    # fall by 10 when lam grows by 10.  [9, 11] leaves room for the O(1/lam^2) term at 1e6.
    P, C, A = _reference_lam_inf(basis)
    errs = []
    for lam in (1e6, 1e7):
        F = quadratic_forms(basis, lam)
        errs.append(max(np.abs(F.P - P).max(), np.abs(F.C - C).max()))
        assert np.abs(F.A - A).max() <= 1e-13 * np.abs(A).max()   # A does not depend on lam
    assert 9.0 < errs[0] / errs[1] < 11.0
    assert errs[1] < 1e-2 * max(np.abs(P).max(), np.abs(C).max())


def test_cost_form_nearly_singular_at_large_lam():
    # eq. (40): C2 -> <(d_y(s1 + u1))^2>, which vanishes along s1 = -u1: the smallest
    # generalised eigenvalue of (C, A) is O(1/lam); the forms keep it (no inversion anywhere).
    import scipy.linalg as sla
    for lam in (1e4, 1e6):
        F = quadratic_forms(gs.Basis(), lam)
        ev = sla.eigh(F.C, F.A, eigvals_only=True)
        assert 0 < ev[0] < 100.0 / lam


# --------------------------------------------------------------------------------------------
# symmetries
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [0.0, 3.0, 300.0])
def test_time_shift_invariance_and_mirror(lam):
    # A time shift maps a gait onto a gait with the same P2, C2, amplitude (eq. (21) is
    # autonomous); the mirror y -> -y (with the seam fixed at +-1/2) reverses the motion.
    basis = gs.Basis(L=2, K=2)
    F = quadratic_forms(basis, lam)
    rng = np.random.default_rng(3)
    x = rng.standard_normal(basis.size)
    ctrl = gs.Control(basis, x)
    v = F.values(x)
    scale = v["amplitude"]
    for tau in rng.uniform(0, basis.period, 3):
        w = F.values(ctrl.time_shifted(tau).coeffs)
        for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
            assert abs(w[name] - v[name]) <= 1e-12 * scale
    m = F.values(ctrl.reflected().coeffs)
    assert abs(m["P2"] + v["P2"]) <= 1e-12 * scale
    assert abs(m["C2"] - v["C2"]) <= 1e-12 * scale


# --------------------------------------------------------------------------------------------
# the FD hook
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("basis", BASES, ids=_ids)
@pytest.mark.parametrize("lam", LAMS)
def test_fd_forms_match_fd_evaluator(basis, lam):
    # The FD forms are the FD discretisation itself, assembled from n first-order solves; the
    # reference is the FD solver's own batched evaluation on the same grid.  Round-off only:
    # 1e-12 of the amplitude, as for the spectral forms (a few hundred terms, entries up to
    # 1/h^2 ~ 1e3 in the difference quotients, hence not tighter).
    from gaitsearch.weak import fd

    grid = (16, 32)
    F = quadratic_forms(basis, lam, solver="fd", grid=grid)
    assert F.solver == "fd" and F.grid == grid
    X = np.random.default_rng(8).standard_normal((4, basis.size))
    ref = fd.evaluate_batch(basis, X, lam, grid=grid)
    v = F.values(X)
    for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
        assert np.all(np.abs(v[name] - ref[name]) <= 1e-12 * ref["amplitude"]), name


@pytest.mark.parametrize("lam", [0.0, 0.7, 1e4])
def test_fd_forms_converge_at_second_order(lam):
    # The scheme is second order in h and dt (dt ~ h): doubling the grid divides the error
    # against the exact spectral forms by 4.  [3.5, 4.8] allows the O(h^4) term on these
    # coarse grids (4.0 to 4.4 observed).  Richardson on the default grids removes the h^2
    # term: 1e-4 of the entries' scale is far below the single-grid error (~1e-2).
    basis = gs.Basis(L=2, K=2)
    S = quadratic_forms(basis, lam)
    err = lambda F: max(np.abs(F.P - S.P).max(), np.abs(F.C - S.C).max(),  # noqa: E731
                        np.abs(F.A - S.A).max())
    e1 = err(quadratic_forms(basis, lam, solver="fd", grid=(16, 32)))
    e2 = err(quadratic_forms(basis, lam, solver="fd", grid=(32, 64)))
    assert 3.5 < e1 / e2 < 4.8
    scale = max(np.abs(S.P).max(), np.abs(S.C).max(), np.abs(S.A).max())
    R = quadratic_forms(basis, lam, solver="fd")
    assert R.solver == "fd+richardson"
    assert err(R) < 1e-4 * scale < e2


def test_fd_forms_agree_with_polarisation():
    # the kernel route (evaluate_batch, compiled) and the forms route (numpy, Gram pair) are
    # separate codes for the same FD discretisation: the forms recovered by polarisation of
    # n (n + 1)/2 batched evaluations, B(e_i, e_j) = (Q(e_i + e_j) - Q(e_i) - Q(e_j))/2, must
    # equal the assembled ones to round-off (differences of O(1) values, times 1/h for P2)
    from gaitsearch.weak import fd

    basis, lam, grid = gs.Basis(L=2, K=1), 3.0, (16, 32)
    mine = quadratic_forms(basis, lam, solver="fd", grid=grid)
    n = basis.size
    iu, ju = np.triu_indices(n, 1)
    E = np.eye(n)
    V = fd.evaluate_batch(basis, np.vstack([E, E[iu] + E[ju]]), lam, grid=grid)
    for name, key in (("P", "P2"), ("C_mech", "C2_mech"), ("C_chem", "C2_chem"), ("A", "amplitude")):
        v = V[key]
        M = np.diag(v[:n])
        M[iu, ju] = M[ju, iu] = 0.5 * (v[n:] - v[iu] - v[ju])
        a = getattr(mine, name)
        assert np.abs(a - M).max() <= 1e-11 * max(1.0, np.abs(M).max()), name


def test_fd_options_checked():
    with pytest.raises(TypeError, match="grid"):
        quadratic_forms(gs.Basis(), 1.0, solver="fd", tol=1e-6)
    with pytest.raises(ValueError, match="Nt"):
        quadratic_forms(gs.Basis(K=3), 1.0, solver="fd", grid=(4, 16))


# --------------------------------------------------------------------------------------------
# input checking
# --------------------------------------------------------------------------------------------
def test_bad_input():
    with pytest.raises(ValueError, match="solver"):
        quadratic_forms(gs.Basis(), 1.0, solver="magic")
    with pytest.raises(ValueError, match="lam"):
        quadratic_forms(gs.Basis(), -1.0)
    with pytest.raises(ValueError, match="lam"):
        quadratic_forms(gs.Basis(), float("nan"))
    with pytest.raises(TypeError, match="Basis"):
        quadratic_forms("8 coefficients", 1.0)
    with pytest.raises(TypeError, match="options"):
        quadratic_forms(gs.Basis(), 1.0, grid=(16, 16))
    F = quadratic_forms(gs.Basis(), 1.0)
    with pytest.raises(ValueError, match="shape"):
        F.values(np.zeros(7))
    assert isinstance(F, Forms) and F.size == 8
    with pytest.raises(ValueError):
        F.P[0, 0] = 1.0           # read-only: the cached matrices cannot be corrupted
