"""Bases, controls, sampling, mode tables and input checking."""
import math

import numpy as np
import pytest

import gaitsearch as gs

W = gs.OMEGA_PAPER


def test_ansatz_layout():
    b = gs.Basis()
    assert b.size == 8
    lab = b.labels
    assert list(lab.columns) == ["field", "k", "time", "l", "space"]
    # eq. (48) order: s_cc, s_cs, s_sc, s_ss, u_cc, u_cs, u_sc, u_ss
    names = [f"{r.field}_{r.time[0]}{r.space[0]}" for r in lab.itertuples()]
    assert names == ["s_cc", "s_cs", "s_sc", "s_ss", "u_cc", "u_cs", "u_sc", "u_ss"]
    # fields x K x time x (L x space) + u_mean: K x time
    assert gs.Basis(L=3, K=2, u_mean=True).size == 2 * 2 * 2 * (3 * 2) + 2 * 2
    assert gs.Basis(fields="s").size == 4


def test_sampling_matches_modes():
    rows = [("s", 2, "sin", 3, "cos", 0.7), ("u", 1, "cos", 1, "sin", -1.2), ("u", 1, "sin", 0, "cos", 0.4)]
    ctrl = gs.Control.from_modes(rows, W)
    Nt, Ny = 7, 9
    s, u = ctrl.sample(Nt, Ny)
    T = 2 * np.pi / W
    t = np.arange(Nt) * T / Nt
    y = -0.5 + np.arange(Ny) / Ny
    tt, yy = np.meshgrid(t, y, indexing="ij")
    s_ref = 0.7 * np.sin(2 * W * tt) * np.cos(6 * np.pi * yy)
    u_ref = -1.2 * np.cos(W * tt) * np.sin(2 * np.pi * yy) + 0.4 * np.sin(W * tt)
    np.testing.assert_allclose(s, s_ref, atol=1e-14)
    np.testing.assert_allclose(u, u_ref, atol=1e-14)


@pytest.mark.parametrize("Nt,Ny", [(8, 16), (9, 15), (6, 12)])
def test_from_fields_is_the_interpolant(Nt, Ny):
    rng = np.random.default_rng(Nt * Ny)
    basis = gs.Basis(L=(Ny - 1) // 2, K=(Nt - 1) // 2)   # no Nyquist modes: exactly resolved
    ctrl = gs.Control(basis, rng.standard_normal(basis.size))
    s, u = ctrl.sample(Nt, Ny)
    back = gs.Control.from_fields(s, u, ctrl.period)
    # band-limited samples: the interpolant is the control itself
    ref = ctrl.in_basis(gs.Basis(L=back.basis.L, K=back.basis.K, omega=ctrl.omega))
    np.testing.assert_allclose(back.coeffs, ref.coeffs, atol=1e-13)
    # and it interpolates: resampling reproduces the data
    s2, u2 = back.sample(Nt, Ny)
    np.testing.assert_allclose(s2, s, atol=1e-13)
    np.testing.assert_allclose(u2, u, atol=1e-13)


def test_from_fields_nyquist_and_uniform_u():
    Nt, Ny = 8, 8
    t = np.arange(Nt) / Nt
    y = -0.5 + np.arange(Ny) / Ny
    tt, yy = np.meshgrid(t, y, indexing="ij")
    u = np.cos(2 * np.pi * 4 * tt) * np.cos(2 * np.pi * 4 * yy) + np.sin(2 * np.pi * tt)
    c = gs.Control.from_fields(None, u, 1.0)
    assert c.basis.u_mean and c.basis.fields == "u"
    np.testing.assert_allclose(c.sample(Nt, Ny)[1], u, atol=1e-14)


def test_from_function():
    c = gs.Control.from_function(lambda t, y: np.sin(W * t - 2 * np.pi * y), None, W, Nt=8, Ny=8)
    assert c.coeffs[c.basis.index("s", 1, "sin", 1, "cos")] == pytest.approx(1.0)
    assert c.coeffs[c.basis.index("s", 1, "cos", 1, "sin")] == pytest.approx(-1.0)
    assert np.abs(c.coeffs).sum() == pytest.approx(2.0)


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_mode_table_round_trip(tmp_path, suffix):
    rng = np.random.default_rng(1)
    b = gs.Basis(L=3, K=2, omega=1.2345678901234567, u_mean=True)
    ctrl = gs.Control(b, rng.standard_normal(b.size) * 10.0 ** rng.integers(-20, 20, b.size))
    path = ctrl.save(tmp_path / f"gait{suffix}")
    back = gs.Control.load(path)
    assert back == ctrl            # bit-for-bit coefficients and the same basis
    assert back.basis.omega == b.omega


def test_to_modes_round_trip():
    rows = [("s", 1, "cos", 2, "sin", 0.5), ("u", 3, "sin", 1, "cos", -2.0)]
    c = gs.Control.from_modes(rows, W)
    assert sorted(c.to_modes()) == sorted(rows)
    assert gs.Control.from_modes(c.to_modes(), W) == c


def test_time_shift_and_reflection():
    rng = np.random.default_rng(2)
    b = gs.Basis(L=2, K=2, u_mean=True)
    c = gs.Control(b, rng.standard_normal(b.size))
    tau = 0.37 * c.period
    t = np.linspace(0, c.period, 5, endpoint=False)
    y = np.linspace(-0.5, 0.5, 7, endpoint=False)
    s, u = c.fields(t + tau, y)
    s2, u2 = c.time_shifted(tau).fields(t, y)
    np.testing.assert_allclose(s2, s, atol=1e-13)
    np.testing.assert_allclose(u2, u, atol=1e-13)
    s, u = c.fields(t, -y)
    s3, u3 = c.reflected().fields(t, y)
    np.testing.assert_allclose(s3, s, atol=1e-13)
    np.testing.assert_allclose(u3, u, atol=1e-13)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), -1e-300])
def test_bad_lambda(bad):
    with pytest.raises(ValueError, match="lam"):
        gs.evaluate(gs.limits.travelling_wave(), bad)


def test_bad_inputs():
    b = gs.Basis()
    with pytest.raises(ValueError, match="NaN"):
        gs.Control(b, [np.nan] + [0.0] * 7)
    with pytest.raises(ValueError, match="shape"):
        gs.Control(b, np.zeros(7))
    with pytest.raises(ValueError, match="l = 0"):
        gs.Control.from_modes([("u", 1, "cos", 0, "sin", 1.0)], W)
    with pytest.raises(ValueError, match="k must be"):
        gs.Control.from_modes([("u", 0, "cos", 1, "sin", 1.0)], W)
    with pytest.raises(ValueError, match="field"):
        gs.Control.from_modes([("v", 1, "cos", 1, "sin", 1.0)], W)
    with pytest.raises(ValueError, match="fields"):
        gs.Basis(fields="x")
    with pytest.raises(ValueError, match="omega"):
        gs.Basis(omega=-1.0)
    with pytest.raises(ValueError, match="u_mean"):
        gs.Basis(fields="s", u_mean=True)
    with pytest.raises(TypeError, match="lam"):
        gs.evaluate(gs.limits.travelling_wave(), "1")
    with pytest.raises(ValueError, match="method"):
        gs.evaluate(gs.limits.travelling_wave(), 1.0, method="magic")
    with pytest.raises(ValueError, match="time mean"):
        gs.Control.from_fields(np.ones((4, 4)), None, 1.0)
    with pytest.raises(ValueError, match="shape"):
        gs.Control.from_fields(np.zeros((4, 4)), np.zeros((4, 5)), 1.0)
    with pytest.raises(ValueError, match="NaN"):
        gs.Control.from_fields(np.full((4, 4), np.nan), None, 1.0)
    with pytest.raises(ValueError, match="empty"):
        gs.Control.from_modes([], W)


def test_theta_limits():
    # docs/paper-notes.md, note 10
    assert gs.limits.theta(gs.limits.travelling_wave()) == pytest.approx(1 - 1 / math.sqrt(2), abs=1e-15)
    assert gs.limits.theta(gs.limits.standing_wave()) == pytest.approx(0.0, abs=1e-15)
    # the paper's section-VIII form: theta = 1 - (s+ + s-)/(2 s0)
    rng = np.random.default_rng(4)
    S = rng.standard_normal((2, 2))
    (scc, scs), (ssc, sss) = S
    s0 = math.sqrt(scc**2 + sss**2 + scs**2 + ssc**2) / 2
    ds = (scc * sss - scs * ssc) / 2
    paper = 1 - (math.sqrt(s0**2 + ds) + math.sqrt(s0**2 - ds)) / (2 * s0)
    assert gs.limits.theta_of_block(S) == pytest.approx(paper, abs=1e-14)


def test_units():
    lam = gs.units.lam_from_dimensional(xi=2.0, psi_tilde=3.0, L=0.5, nu=4.0, E=1.5)
    assert lam == pytest.approx(2.0 * 9.0 * 0.25 / (4.0 * 2.25))
    assert gs.units.dimensional_velocity(0.1, 0.2, E=1.5, xi=2.0, L=0.5) == pytest.approx(0.04 * 0.1 * 1.5 / 1.0)
    with pytest.raises(ValueError, match="xi"):
        gs.units.lam_from_dimensional(xi=0.0, psi_tilde=1.0, L=1.0, nu=1.0, E=1.0)


def test_zero_controls_are_refused_where_normalised():
    zero = gs.Control(gs.Basis(), np.zeros(8))
    with pytest.raises(ValueError, match="zero"):
        gs.limits.theta(zero)
    with pytest.raises(ValueError, match="C2"):
        gs.weak.evaluation.scale_to_cost(zero, 1.0)
    # a chemical-only control costs nothing at lam = 0 (docs/paper-notes.md, note 6)
    chem = gs.Control(gs.Basis(fields="u"), np.ones(4))
    with pytest.raises(ValueError, match="costs nothing"):
        gs.weak.evaluation.scale_to_cost(chem, 0.0)
    c = gs.weak.evaluation.scale_to_cost(gs.Control(gs.Basis(), np.arange(8.0)), 3.0)
    assert gs.evaluate(c, 3.0).C2 == pytest.approx(0.5, rel=1e-14)


def test_symmetry_align_undoes_a_time_shift_and_sign():
    # align() searches a grid of 64 K shifts: a shift on the grid is undone exactly
    from gaitsearch.controls import symmetry

    basis = gs.Basis(L=2, K=2)
    x = np.random.default_rng(5).standard_normal(basis.size)
    n_grid = 64 * basis.K
    tau = 7 * basis.period / n_grid
    moved = -symmetry.time_shift(basis, x, tau)
    back = symmetry.align(basis, moved[None, :], x, n_grid=n_grid)[0]
    np.testing.assert_allclose(back, x, rtol=0, atol=1e-12)
    # time shifts preserve every functional; the reflection flips P2
    ev, es = gs.evaluate(gs.Control(basis, x), 3.0), gs.evaluate(gs.Control(basis, moved), 3.0)
    assert es.P2 == pytest.approx(ev.P2, rel=1e-12) and es.C2 == pytest.approx(ev.C2, rel=1e-12)
    er = gs.evaluate(gs.Control(basis, symmetry.reflect(basis, x)), 3.0)
    assert er.P2 == pytest.approx(-ev.P2, rel=1e-12)
