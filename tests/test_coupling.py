"""Coupled actuation: one drive a for both controls (gaitsearch.controls.coupling,
gaitsearch.weak.coupled_forms, gaitsearch.weak.segment.coupled, and the ``coupling=`` of
optimize, continuum_optimum, random_search and the CLI).

References, none sharing the coupling's algebra:

* a coupled control built by hand: a(t, y) sampled, s1 = cos(phi) a, and u1 from integrating
  the ODE ``tau d_t u1 + u1 = sin(phi) a`` in time (scipy's solve_ivp, to its periodic state),
  evaluated by the ordinary evaluator ``gs.evaluate`` (no transfer function anywhere);
* the mechanics-only and chemistry-only bases (``fields="s"``, ``fields="u"``) of the same L, K;
* the independent segment space of the same mesh and degree restricted numerically to
  ``cos(phi) U = g S`` at the points of a Gauss rule (a null space), against the coupled space
  built from W alone;
* the independent optima (certified and continuum), which bound every coupled one;
* at lam = 0 a closed form for the largest reachable C2 (derivation in the test).
"""
import functools
import importlib
import json
import math

import numpy as np
import pandas as pd
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

import gaitsearch as gs
from gaitsearch import cli
from gaitsearch.checks import WrongType
from gaitsearch.controls.coupling import (control_from_drive, drive_basis, drive_matrix)
from gaitsearch.optimization.qcqp import Infeasible, solve_qcqp
from gaitsearch.weak.coupled_forms import coupled_forms
from gaitsearch.weak.segment.basis import load_gait
from gaitsearch.weak.segment.forms import (SegmentDiscretisation, _fields, default_mesh,
                                           harmonic_space, hermitian_real)
from gaitsearch.weak.segment.splines import half_rule

OM = 4 * math.pi**2
HALF_PI = math.pi / 2


# --- the Coupling object ----------------------------------------------------------------------
@pytest.mark.parametrize("phi", [2.0, -1.6, math.nan, math.inf, HALF_PI * (1 + 1e-15)])
def test_phi_out_of_range_is_refused(phi):
    with pytest.raises(ValueError, match="phi must be a coupling angle"):
        gs.Coupling(phi, 0.0)


@pytest.mark.parametrize("tau", [-1e-300, -1.0, math.inf, math.nan])
def test_bad_tau_is_refused(tau):
    with pytest.raises(ValueError, match="tau must be a finite response time"):
        gs.Coupling(0.3, tau)


@pytest.mark.parametrize("bad", [("0.3", 0.0), (True, 0.0), (0.3, None), (None, 0.0)])
def test_non_numbers_are_refused(bad):
    with pytest.raises(WrongType):
        gs.Coupling(*bad)


def test_coupling_argument_must_be_a_coupling():
    with pytest.raises(WrongType, match="gaitsearch.Coupling"):
        gs.optimize(gs.Basis(), 1.0, coupling=(0.3, 0.0))


def test_limits_are_exact():
    """phi = +-pi/2 switch the stress off exactly (so the seam jump of u1 is allowed), phi = 0
    the chemistry."""
    assert gs.Coupling(HALF_PI).mechanical == 0.0 and gs.Coupling(-HALF_PI).mechanical == 0.0
    assert gs.Coupling(-HALF_PI).chemical(1, OM) == -1.0
    assert gs.Coupling(0.0, 3.0).chemical(2, OM) == 0.0
    c = gs.Coupling.from_dict(gs.Coupling(-0.4, 0.02).to_dict())
    assert c == gs.Coupling(-0.4, 0.02)
    with pytest.raises(ValueError, match="keys phi and tau"):
        gs.Coupling.from_dict({"phi": 0.1, "delay": 1.0})


# --- the drive map against a control built by hand ------------------------------------------
def _hand_built(drive: gs.Control, coupling: gs.Coupling, Nt=24, Ny=16):
    """(s1, u1) sampled on the standard grid from the drive's samples, u1 integrated in time.

    a(t, y) = sum_k [C_k(y) cos(k omega t) + D_k(y) sin(k omega t)]; u1 is linear in a, so it is
    sum_k [C_k(y) v_k(t) + D_k(y) w_k(t)] with ``tau v' + v = sin(phi) cos(k omega t)`` and
    ``tau w' + w = sin(phi) sin(k omega t)``, integrated together by solve_ivp from 0 over n
    periods, n T > 36 tau (the homogeneous part decays like exp(-t/tau): below 1e-15)."""
    omega, K = drive.basis.omega, drive.basis.K
    T = 2 * math.pi / omega
    t = np.arange(Nt) * T / Nt
    a = drive.sample(Nt, Ny)[0]
    A = np.fft.rfft(a, axis=0) / Nt                     # a's time harmonics at each y
    k = np.arange(1, K + 1)
    if coupling.tau == 0:
        v = coupling.chemical_gain * np.r_[np.cos(np.outer(k, omega * t)),
                                           np.sin(np.outer(k, omega * t))]
    else:
        n = math.ceil(36 * coupling.tau / T) + 1
        rhs = lambda tt, x: (coupling.chemical_gain * np.r_[np.cos(k * omega * tt),  # noqa
                                                            np.sin(k * omega * tt)] - x) / coupling.tau
        sol = solve_ivp(rhs, (0, n * T), np.zeros(2 * K), t_eval=(n - 1) * T + t, rtol=1e-12,
                        atol=1e-14, method="DOP853")
        v = sol.y
    C, D = 2 * A[1:K + 1].real, -2 * A[1:K + 1].imag     # a = C cos + D sin
    u = v[:K].T @ C + v[K:].T @ D
    return coupling.mechanical * a, u, T


@pytest.mark.parametrize("coupling", [gs.Coupling(-0.9, 0.01), gs.Coupling(0.5, 0.003),
                                      gs.Coupling(1.2, 0.0)])
def test_hand_built_optimum_matches_the_coupled_route(coupling):
    """The coupled optimum's drive, turned into (s1, u1) by hand and evaluated by gs.evaluate,
    has the P2, C2 and amplitude of the coupled route (the ODE integration's 1e-12 aside)."""
    basis, lam = gs.Basis(L=3, K=2), 30.0
    g = gs.optimize(basis, lam, coupling=coupling)
    s, u, T = _hand_built(g.drive, coupling)
    ev = gs.evaluate(gs.Control.from_fields(s, u, T), lam)
    assert ev.P2 == pytest.approx(g.P2, rel=1e-9, abs=1e-12)
    assert ev.C2 == pytest.approx(g.C2, rel=1e-9)
    assert ev.amplitude == pytest.approx(g.amplitude, rel=1e-9)
    assert g.C2 == pytest.approx(0.5, rel=1e-10)
    # the gait's (s1, u1) control is the same control
    ev2 = gs.evaluate(g.control, lam)
    assert (ev2.P2, ev2.C2) == pytest.approx((g.P2, g.C2), rel=1e-12)


def test_forms_pull_back_exactly():
    """a @ F @ a of the pulled-back forms is the exact evaluation of the control M a, for
    random drives, with FD forms too (there against the FD forms of the control)."""
    rng = np.random.default_rng(3)
    basis, c = gs.Basis(L=4, K=2), gs.Coupling(0.7, 0.02)
    M = drive_matrix(basis, c)
    for lam in (0.0, 3.0, 1e5):
        F = coupled_forms(basis, lam, c)
        for a in rng.standard_normal((3, F.size)):
            ev = gs.evaluate(gs.Control(basis, M @ a), lam)
            v = F.values(a)
            for key in ("P2", "C2_mech", "C2_chem", "amplitude"):
                assert v[key] == pytest.approx(getattr(ev, key), rel=1e-11,
                                               abs=1e-12 * ev.amplitude)
    Ffd = coupled_forms(basis, 3.0, c, solver="fd", grid=(16, 32))
    full = gs.weak.forms.quadratic_forms(basis, 3.0, solver="fd", grid=(16, 32))
    a = rng.standard_normal(Ffd.size)
    assert Ffd.values(a)["P2"] == pytest.approx(full.values(M @ a)["P2"], rel=1e-12)


def test_drive_basis_needs_both_fields():
    for bad in (gs.Basis(fields="s"), gs.Basis(u_mean=True)):
        with pytest.raises(ValueError, match="fields='su' and u_mean=False"):
            drive_basis(bad)
    with pytest.raises(ValueError, match="fields='s'"):
        control_from_drive(gs.limits.travelling_wave(), gs.Coupling(0.1))


# --- the limits phi = 0 and phi = +-pi/2 -----------------------------------------------------
@pytest.mark.parametrize("lam", [0.0, 1.0, 30.0, 1e4])
@pytest.mark.parametrize("tau", [0.0, 0.05])
def test_phi_zero_is_the_mechanics_only_optimum(lam, tau):
    basis = gs.Basis(L=4, K=2)
    g = gs.optimize(basis, lam, coupling=gs.Coupling(0.0, tau))
    ref = gs.optimize(gs.Basis(L=4, K=2, fields="s"), lam)
    assert g.P2 == pytest.approx(ref.P2, rel=1e-12)
    assert np.all(g.control.coeffs[basis.index_arrays[0] == 1] == 0)


@pytest.mark.parametrize("lam", [1.0, 30.0, 1e4])
@pytest.mark.parametrize("phi", [HALF_PI, -HALF_PI])
def test_phi_half_pi_is_the_chemistry_only_optimum(lam, phi):
    g = gs.optimize(gs.Basis(L=4, K=2), lam, coupling=gs.Coupling(phi, 0.0))
    ref = gs.optimize(gs.Basis(L=4, K=2, fields="u"), lam)
    assert g.P2 == pytest.approx(ref.P2, rel=1e-12)
    assert np.all(g.control.coeffs[g.basis.index_arrays[0] == 0] == 0)


def test_chemistry_only_at_lam_zero_is_infeasible():
    """At lam = 0 the chemistry drives nothing: C2 = 0 for every drive."""
    with pytest.raises(Infeasible, match="largest C2 at that amplitude is 0"):
        gs.optimize(gs.Basis(L=2), 0.0, coupling=gs.Coupling(HALF_PI))
    with pytest.raises(Infeasible):
        gs.continuum_optimum(0.0, coupling=gs.Coupling(-HALF_PI))
    with pytest.raises(Infeasible) as info:
        gs.optimize(gs.SegmentBasis(p=5), 0.0, coupling=gs.Coupling(HALF_PI))
    assert info.value.max_cost == 0.0


@pytest.mark.parametrize("phi,tau", [(0.3, 0.0), (-1.2, 0.01), (1.0, 1.0)])
def test_lam_zero_largest_cost_closed_form(phi, tau):
    """At lam = 0, for the drive mode l, k = 1 (q = 2 pi l, Omega = omega): W = i Omega S /
    (i Omega + q^2), so C2 = <d_y w d_y s> = q^2 |S|^2 Omega^2 / (Omega^2 + q^4) / 2 while the
    amplitude is q^2 |S|^2 / 2 + |U|^2 / 2 with U = g S / cos(phi): the largest C2 per unit
    amplitude is (Omega^2 / (Omega^2 + q^4)) / (1 + |g|^2 / (cos^2(phi) q^2)), largest at
    l = 1, where it is 1/2 / (1 + |g|^2 / (cos^2 phi 4 pi^2)) < 1/2: C2 = 1/2 is out of reach
    for every phi != 0, and the error names that largest C2."""
    c = gs.Coupling(phi, tau)
    g2 = abs(c.chemical(1, OM)) ** 2
    expected = 0.5 / (1 + g2 / (c.mechanical**2 * 4 * math.pi**2))
    with pytest.raises(Infeasible) as info:
        gs.continuum_optimum(0.0, coupling=c)
    assert info.value.max_cost == pytest.approx(expected, rel=1e-9)
    with pytest.raises(Infeasible) as info:
        gs.optimize(gs.Basis(L=6), 0.0, coupling=c)
    assert info.value.max_cost == pytest.approx(expected, rel=1e-9)
    assert f"{expected:.6g}" in str(info.value)


def test_lam_zero_phi_zero_is_the_travelling_wave():
    g = gs.continuum_optimum(0.0, coupling=gs.Coupling(0.0, 0.3))
    assert g.P2 == pytest.approx(gs.limits.P2_slow_turnover, rel=1e-12)


# --- the coupled segment space ----------------------------------------------------------------
@functools.lru_cache(maxsize=3)
def _independent_space(lam, p):
    """The independent segment space (mesh, p) at lam: its whitened forms, and the fields S, U
    of its directions at the points of a Gauss rule exact for them, with the rule's weights."""
    D = SegmentDiscretisation(default_mesh(lam), p)
    h = harmonic_space(D, lam, OM)
    side, d, w = half_rule(D.dnodes, p + 2)
    f = _fields([D.W.design(side, d, nu) for nu in range(4)],
                [D.U.design(side, d, nu) for nu in range(2)], lam, OM)
    return h.M, f["S"] @ h.Q, f["U"] @ h.Q, w


def _restricted_optimum(lam, p, c):
    """The optimum of the independent segment space (mesh, p) restricted to cos(phi) U = g S at
    the points of a Gauss rule exact for it (the null space of that map in whitened
    coordinates)."""
    M, S, U, w = _independent_space(lam, p)
    N = np.sqrt(w)[:, None] * (c.mechanical * U - c.transfer(OM) * S)
    _, s, Vh = sla.svd(N)
    Z = Vh[int(np.sum(s > 1e-9 * s[0])):].conj().T
    E = {k: hermitian_real(Z.conj().T @ v @ Z) for k, v in M.items()}
    return solve_qcqp(E["P"], E["C_mech"] + E["C_chem"], E["A"], 0.5, 1.0).value, Z.shape[1]


@pytest.mark.parametrize("lam", [1.0, 30.0, 1e4])
@pytest.mark.parametrize("coupling", [gs.Coupling(0.0), gs.Coupling(HALF_PI),
                                      gs.Coupling(-1.3), gs.Coupling(0.4, 0.1)])
def test_coupled_segment_space_is_the_restricted_independent_one(lam, coupling):
    ref, dim = _restricted_optimum(lam, 6, coupling)
    g = gs.optimize(gs.SegmentBasis(p=6), lam, coupling=coupling, estimate=False)
    assert g.P2 == pytest.approx(ref, rel=1e-10)
    assert g.basis.dimension(lam) == 2 * dim


@pytest.mark.parametrize("lam,c", [(1.0, gs.Coupling(0.6, 0.004)),
                                   (30.0, gs.Coupling(-1.0, 0.004)),
                                   (1e4, gs.Coupling(-1.2, 0.004))])
def test_coupled_segment_controls_are_coupled(lam, c):
    """The optimum's fields satisfy U = tan(phi) S / (1 + i omega tau) everywhere, S and U are
    continuous across the seam, and its own functionals are those the optimiser reports."""
    g = gs.continuum_optimum(lam, coupling=c)
    y = np.linspace(-0.5, 0.5, 41)
    S, U = g.control.complex_fields(y)
    assert np.max(np.abs(U - c.ratio(1, OM) * S)) < 1e-10 * np.max(np.abs(U))
    assert abs(g.control.seam_jump()[0]) < 1e-9 * np.max(np.abs(U))
    v = g.control.values()
    assert v["P2"] == pytest.approx(g.P2_discrete, rel=1e-9)
    assert v["C2"] == pytest.approx(0.5, rel=1e-9)


def test_continuum_phi_zero_against_fourier_mechanics_only():
    """phi = 0 in the continuum: the Fourier mechanics-only optima increase towards it (at lam =
    30, L = 32 is within 1e-4: s1 has no seam jump; at lam = 1e4 the layers of width lam^-1/2
    need L well above sqrt(lam) / (2 pi) = 16)."""
    g = gs.continuum_optimum(30.0, coupling=gs.Coupling(0.0))
    ref = gs.optimize(gs.Basis(L=32, fields="s"), 30.0).P2
    assert ref <= g.P2 + g.error_estimate
    assert g.P2 == pytest.approx(ref, rel=1e-4)
    g = gs.continuum_optimum(1e4, coupling=gs.Coupling(0.0, 0.1))
    P = [gs.optimize(gs.Basis(L=L, fields="s"), 1e4).P2 for L in (32, 64)]
    assert P[0] < P[1] < g.P2 + g.error_estimate
    assert g.P2 - P[1] < 0.03 * g.P2


def test_continuum_chemistry_only_against_fourier():
    """phi = pi/2: u1 jumps across the seam, the Fourier chemistry-only optima approach the
    continuum from below, slowly (like 1/L)."""
    lam = 30.0
    g = gs.continuum_optimum(lam, coupling=gs.Coupling(HALF_PI))
    P = [gs.optimize(gs.Basis(L=L, fields="u"), lam).P2 for L in (8, 16, 32)]
    assert P[0] < P[1] < P[2] < g.P2
    assert g.P2 - P[2] < 0.7 * (g.P2 - P[1])          # the gap shrinks with L
    assert abs(g.control.seam_jump()[0]) > 1e-2       # and the continuum optimum jumps


@pytest.mark.parametrize("lam", [0.3, 13.6, 1e4])
def test_coupled_never_beats_the_independent_optimum(lam):
    """Every coupled space is a subspace of the independent one of the same mesh and degree
    (exact inequality), and no coupled continuum optimum exceeds the independent one."""
    ind = gs.optimize(gs.SegmentBasis(p=6), lam, estimate=False).P2
    cont = gs.continuum_optimum(lam)
    for phi in np.linspace(-HALF_PI, HALF_PI, 7):
        for tau in (0.0, 0.3 / OM, 3 / OM):
            c = gs.Coupling(phi, tau)
            try:
                g = gs.optimize(gs.SegmentBasis(p=6), lam, coupling=c, estimate=False)
            except Infeasible as exc:
                assert exc.max_cost < 0.5
                continue
            assert g.P2 <= ind * (1 + 1e-12)
            gc = gs.continuum_optimum(lam, coupling=c)
            assert gc.P2 <= cont.P2 + cont.error_estimate + gc.error_estimate


def test_segment_basis_with_coupling_round_trips(tmp_path):
    c = gs.Coupling(0.8, 0.01)
    b = gs.SegmentBasis(p=5, coupling=c)
    assert gs.SegmentBasis.from_dict(b.to_dict()) == b
    assert "coupled phi=0.8" in b.describe()
    g = gs.optimize(gs.SegmentBasis(p=5), 30.0, coupling=c)
    assert g.basis == b and g.coupling == c and math.isfinite(g.error_estimate)
    g.save(tmp_path / "g.json")
    ctrl, basis, meta = load_gait(tmp_path / "g.json")
    assert basis == b and ctrl.values()["P2"] == pytest.approx(g.P2, rel=1e-12)
    with pytest.raises(ValueError, match="has a coupling already"):
        gs.optimize(b, 30.0, coupling=gs.Coupling(0.1))


# --- search -----------------------------------------------------------------------------------
def test_search_over_the_drive_reaches_the_certified_optimum():
    basis, lam, c = gs.Basis(L=2), 30.0, gs.Coupling(-0.9, 0.01)
    g = gs.optimize(basis, lam, coupling=c)
    table = gs.random_search(basis, lam, n_samples=1000, seed=1, coupling=c)
    best = table.iloc[0]
    assert best["P2"] <= g.upper_bound * (1 + 1e-9)
    assert best["P2"] == pytest.approx(g.P2, rel=1e-4)   # 1e-5 short after 1000 evaluations
    assert table.attrs["recheck_max_error"] < 1e-9       # the (s1, u1) rows, evaluated exactly
    assert (best["phi"], best["tau"]) == (c.phi, c.tau)
    drive = gs.Control(drive_basis(basis), json.loads(best["drive"]))
    np.testing.assert_allclose(control_from_drive(drive, c).coeffs, json.loads(best["coeffs"]),
                               rtol=0, atol=1e-15)
    blind = gs.random_search(basis, lam, n_samples=500, seed=1, strategy="blind", coupling=c)
    assert blind.iloc[0]["P2"] <= g.upper_bound * (1 + 1e-9)
    with pytest.raises(ValueError, match="path='forms'"):
        gs.random_search(basis, lam, n_samples=100, path="fd", coupling=c)


def test_segment_search_with_coupling():
    c = gs.Coupling(0.5, 0.01)
    g = gs.optimize(gs.SegmentBasis(p=5), 30.0, coupling=c, estimate=False)
    table = gs.random_search(gs.SegmentBasis(p=5), 30.0, n_samples=2000, seed=0, coupling=c)
    assert table.iloc[0]["P2"] <= g.upper_bound * (1 + 1e-9)
    assert table.iloc[0]["P2"] == pytest.approx(g.P2, rel=1e-5)
    assert "coupled" in table.iloc[0]["basis"] and table.iloc[0]["phi"] == 0.5


# --- the full model ---------------------------------------------------------------------------
def test_full_model_runs_the_coupled_optimum():
    """The coupled continuum optimum is an ordinary (s1, u1) control: the full model's <V>/eps^2
    approaches its P2 (O(eps^2))."""
    lam = 100.0
    g = gs.continuum_optimum(lam, coupling=gs.Coupling(-1.0, 0.005))
    ratio = [gs.full_model.mean_velocity(g.control, lam, eps) / eps**2 / g.P2
             for eps in (0.1, 0.05)]
    assert abs(ratio[1] - 1) < 3e-3
    assert abs(ratio[1] - 1) < 0.5 * abs(ratio[0] - 1)


# --- the command line -------------------------------------------------------------------------
def test_cli_coupled_optimize_and_continuum(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert cli.main(["optimize", "--lam", "30", "--L", "3", "--phi", "-0.9", "--tau", "0.01",
                     "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    g = gs.optimize(gs.Basis(L=3), 30.0, coupling=gs.Coupling(-0.9, 0.01))
    assert printed["P2"] == pytest.approx(g.P2, rel=1e-12)
    assert printed["coupling"] == {"phi": -0.9, "tau": 0.01}
    ctrl, meta = gs.Control.load_with_metadata(out)
    assert gs.evaluate(ctrl, 30.0).P2 == pytest.approx(g.P2, rel=1e-12)
    assert meta["coupling"] == {"phi": -0.9, "tau": 0.01}
    assert cli.main(["continuum", "--lam", "30", "--phi", "1.5707963267948966",
                     "--out", str(tmp_path / "c.json")]) == 0
    printed = json.loads(capsys.readouterr().out)
    ref = gs.continuum_optimum(30.0, coupling=gs.Coupling(HALF_PI))
    assert printed["P2"] == pytest.approx(ref.P2, rel=1e-12)


@pytest.mark.parametrize("argv,message", [
    (["--phi", "2"], "phi must be a coupling angle in [-pi/2, pi/2], got 2.0"),
    (["--phi", "0.1", "--tau", "-1"], "tau must be a finite response time >= 0"),
    (["--phi", "0.1", "--tau", "inf"], "tau must be a finite response time >= 0"),
    (["--tau", "0.1"], "--tau applies only with --phi"),
])
def test_cli_bad_coupling_is_exit_2(tmp_path, capsys, argv, message):
    status = cli.main(["optimize", "--lam", "1", *argv, "--out", str(tmp_path / "x.json")])
    assert status == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


def test_cli_infeasible_names_the_largest_cost(tmp_path, capsys):
    status = cli.main(["continuum", "--lam", "0.01", "--phi", "1", "--out",
                       str(tmp_path / "c.json")])
    assert status == 2
    err = capsys.readouterr().err
    assert "no control reaches C2 = 0.5" in err and "largest C2 at that amplitude is 0.47" in err


# --- sweeps -----------------------------------------------------------------------------------
def test_sweep_tasks_take_a_coupling(tmp_path):
    """``phi``/``tau`` keys of optimize and search tasks: the results are those of the coupled
    routes; the segment gait files record the coupling."""
    sw = importlib.import_module("gaitsearch.sweep")
    spec = {"sweep": {"seed": 3},
            "grid": {"kind": ["optimize"], "lam": [30.0], "L": [3], "phi": [-1.0, 0.5],
                     "tau": [0.004]}}
    sw.sweep(spec, tmp_path / "a", quiet=True)
    table = pd.read_csv(tmp_path / "a" / "results.csv")
    for row in table.itertuples():
        g = gs.optimize(gs.Basis(L=3), 30.0, coupling=gs.Coupling(row.phi, row.tau))
        assert row.P2 == pytest.approx(g.P2, rel=1e-12)
    spec = {"params": {"kind": "search", "lam": 30.0, "segment_p": 5, "phi": 0.5,
                       "n_samples": 200}}
    sw.sweep(spec, tmp_path / "b", quiet=True)
    ctrl, basis, meta = load_gait(next((tmp_path / "b" / "gaits").glob("*.json")))
    assert basis.coupling == gs.Coupling(0.5, 0.0)
    for bad, words in (({"phi": 2.0}, "phi must be a coupling angle"),
                       ({"tau": 0.1}, "tau applies only with phi"),
                       ({"phi": 0.1, "tau": -1.0}, "tau must be a finite response time")):
        with pytest.raises(sw.SpecError, match=words):
            sw.sweep({"params": {"kind": "optimize", "lam": 1.0, **bad}}, tmp_path / "c",
                     quiet=True)
