"""The study scripts' core functions on cheap settings: sane tables and the identities they rest on.

The scripts in ``experiments/`` are programs (``main()`` writes ``data/``); their logic is in
importable functions, loaded here from the files.  Nothing here writes to ``data/``.
"""
from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import gaitsearch as gs
from gaitsearch.weak.forms import quadratic_forms
from gaitsearch.optimization.certified import optimize

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def load(name):
    """Import ``experiments/<name>.py`` as a module (registered, so worker processes and
    pickling find it)."""
    key = f"_experiments_{name}"
    if key in sys.modules:
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, EXPERIMENTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module
    spec.loader.exec_module(module)
    return module


# --- the cost-to-amplitude identity ---------------------------------------------------------
# P2, C2 and the amplitude are quadratic forms of the coefficients x (gaitsearch.weak.forms), so
# x -> sqrt(m) x multiplies each of them by m: it maps {C2 = c/m, amplitude <= 1} one-to-one
# onto {C2 = c, amplitude <= m} and P2 to m P2.  Hence P2*(c, m) = m P2*(c/m, 1), and one
# problem is infeasible exactly when the other is.  The certified optimiser solves both to
# round-off (its dual gap is ~1e-15 relative), so 1e-10 relative leaves a wide margin.
def test_forms_scale_quadratically():
    F = quadratic_forms(gs.Basis(L=2, K=1), 5.0)
    x = np.random.default_rng(0).standard_normal(F.size)
    for m in (0.5, 2.0, 7.0):
        a, b = F.values(math.sqrt(m) * x), F.values(x)
        for k in a:
            assert a[k] == pytest.approx(m * b[k], rel=1e-13, abs=1e-15)


@pytest.mark.parametrize("lam", [0.3, 37.0, 1e4])
@pytest.mark.parametrize("cost", [0.25, 2.0])
@pytest.mark.parametrize("m", [0.5, 2.0])
def test_cost_amplitude_identity(lam, cost, m):
    ext = load("study_extensions")
    check = ext.identity_check(gs.Basis(), lam, cost, m)
    assert check["same_feasibility"]
    assert check["rel"] <= 1e-10
    if not math.isnan(check["lhs"]):
        assert check["lhs"] == pytest.approx(check["rhs"], rel=1e-10)


def test_cost_ratio_table_marks_infeasible_rows():
    ext = load("study_extensions")
    table = ext.cost_ratio_table([0.3, 37.0], bases={"ansatz": (1, 1)})
    assert len(table) == 2 * len(ext.COSTS)
    # C2 <= max C2 = 1/2 + O(lam^2) at amplitude 1 for small lam: c = 2 is out of reach
    row = table[(table.lam == 0.3) & (table.cost == 2.0)].iloc[0]
    assert not row.feasible and row.case == "infeasible" and math.isnan(row.P2)
    assert row.max_cost < 2.0
    assert table[table.cost <= 0.5].feasible.all()
    assert (table.identity_rel_error <= ext.IDENTITY_RTOL).all()


def test_thresholds_bracket_the_feasible_range():
    ext = load("study_extensions")
    th = ext.thresholds(bases={"ansatz": (1, 1)}, costs=[0.5, 2.0], n=12).set_index("cost")
    assert th.loc[0.5, "lam_threshold"] == 0.0            # max C2 = 1/2 already at lam = 0
    lam_c = th.loc[2.0, "lam_threshold"]
    assert 1.0 < lam_c < 10.0
    assert ext.max_cost(gs.Basis(), lam_c) == pytest.approx(2.0, rel=1e-8)


def test_uniform_mode_never_loses():
    # Basis(L, K, u_mean=True) contains Basis(L, K): its optimum cannot be smaller
    ext = load("study_extensions")
    table = ext.u_mean_table([0.1, 1e3], Ls=(1,))
    ext_rows = table[table.u_mean]
    assert (ext_rows.extension).all() and not table[~table.u_mean].extension.any()
    assert (ext_rows.gain >= -1e-12).all()
    assert ((ext_rows.uniform_share >= 0) & (ext_rows.uniform_share <= 1)).all()


# --- convergence of the search strategies ---------------------------------------------------
def test_convergence_table_is_sane():
    conv = load("study_convergence")
    cfg = dict(budgets=[100, 300], lams=[10.0], n_seeds=1, ascent_seeds_at_max=1,
               bases=["ansatz", "L4K1"])
    table = conv.convergence_table(cfg, workers=1)
    assert len(table) == 2 * 3 * 2
    # forms path: exact to round-off, so never above the dual bound by more than 1e-12, at the
    # candidate's own C2 and amplitude (mu C2 + nu amplitude bounds every control) and, for
    # these budgets, at amplitude 1 too (the search's amplitude tolerance of 1e-10 could allow
    # nu * 1e-10 more: seen once in 30,000 CEM evaluations, 2.6e-12 at lam = 10)
    assert (table.excess_over_own_bound <= 1e-12).all()
    assert (table.P2_best <= table.upper_bound + 1e-12).all()
    assert (table.gap >= -1e-12).all() and (table.gap < 1).all()
    assert (table.n_evaluations <= table.budget).all()
    a = table[(table.strategy == "ascent") & (table.basis == "ansatz")]
    assert a.gap.max() < 1e-6
    summary = conv.summarise(table)
    assert set(summary.winner) <= set(gs.search.STRATEGIES)
    assert (summary[summary.basis == "ansatz"].winner == "ascent").all()


def test_default_strategy_at_lambda_zero():
    # the boundary case of the feasible set (amplitude = 2 C2 for s-only ansatz controls)
    conv = load("study_convergence")
    grid = conv.lambda_grid_check(dict(grid_lams=[0.0]), workers=1)
    assert grid.within_1pct.all() and abs(grid.gap.iloc[0]) < 1e-10


# --- the direct FD path ---------------------------------------------------------------------
def test_fd_search_agrees_with_forms_and_certificate():
    fds = load("study_fd_search")
    cfg = dict(n_samples=dict(blind=400, ascent=300), strategies=["blind", "ascent"],
               lams=[3.0], bases=["ansatz"], fd_options=fds.FD_OPTIONS)
    table = fds.fd_search_table(cfg, threads=2)
    v = fds.verdicts(table)
    assert v["fd_agrees_with_spectral"] and v["fd_never_above_bound"]
    assert v["forms_never_above_bound"]
    # blind: the same seed draws the same candidates on both paths; they differ by FD error
    blind = table[table.strategy == "blind"].set_index("path")
    assert abs(blind.P2["fd"] - blind.P2["forms"]) <= fds.FD_TOL
    g = optimize(gs.Basis(), 3.0)
    assert table.P2_opt.iloc[0] == pytest.approx(g.P2, rel=1e-14)


# --- the full-model optimum study (experiments/full_model_optimum.py) -----------------------
def test_full_model_optimum_structure_of_a_standing_mode():
    """s1 = cos(omega t) cos(2 pi y), u1 = 0, written in the segment spaces: <f1^2>(y) is
    proportional to sin^2(2 pi y) = sin^2(2 pi d), d = 1/2 - |y|, so the amplitude within d of
    the edges is proportional to d/2 - sin(4 pi d)/(8 pi) per half (of 1/4): half of it lies
    within d50 = 1/4 exactly (sin(pi) = 0); no u1 (chemical share 0); a standing wave (signed
    travelling fraction 0)."""
    from gaitsearch.weak.segment.control import SegmentControl
    from gaitsearch.weak.segment.forms import default_mesh

    study = load("full_model_optimum")
    basis = gs.Basis(L=1, K=1, fields="s")
    coeffs = np.zeros(basis.size)
    coeffs[basis.index("s", 1, "cos", 1, "cos")] = 1.0
    lam = 100.0
    seg = SegmentControl.from_control(gs.Control(basis, coeffs), default_mesh(lam), 8, lam)
    m = study.structure(seg)
    assert m["d50"] == pytest.approx(0.25, abs=1e-6)
    assert m["chem_amplitude_share"] < 1e-12
    assert abs(m["s_travelling"]) < 1e-9


def test_full_model_optimum_summary():
    """The growth exponent of a pure power law lambda^0.3 is 0.3 (least squares over 1e4 .. 1e6
    and between neighbours); the gain thresholds interpolate log-linearly in eps: a gain that is
    0 at eps = 1 and 0.02 at eps = 4 reaches 1 % at eps = 2; never reached gives None; a case
    that did not converge takes no part."""
    study = load("full_model_optimum")
    rows = []
    for lam in (1e4, 1e5, 1e6):
        for eps, gain in ((1.0, 1.0), (4.0, 1.02)):
            rows.append(dict(lam=lam, eps=eps, status="converged", V_eps2=lam**0.3,
                             P2_star=2 * lam**0.25, gain=gain))
    rows.append(dict(lam=1e6, eps=8.0, status="not converged", V_eps2=1.0, P2_star=0, gain=9))
    s = study.summary(pd.DataFrame(rows))
    growth = s[s.kind == "growth exponent"].set_index("eps")
    assert growth.exponent[1.0] == pytest.approx(0.3, rel=1e-12)
    assert growth.P2_star_exponent[1.0] == pytest.approx(0.25, rel=1e-12)
    assert growth["exponent_10000_100000"][4.0] == pytest.approx(0.3, rel=1e-12)
    thr = s[s.kind == "gain threshold"].set_index("lam")
    assert thr["eps_gain_0.01"][1e6] == pytest.approx(2.0, rel=1e-12)
    assert thr["eps_gain_0.1"].isna().all() and thr.largest_eps[1e6] == 4.0


def test_full_model_optimum_gain_only_where_the_rescaled_weak_optimum_moves_forward():
    """The table's gain is kept where the rescaled continuum optimum moves forward and
    missing where it moves backwards (a ratio to a negative speed, here -50, means nothing)
    or has no state; FullModelGait.gain follows the same rule."""
    import dataclasses

    from gaitsearch.full_model import FullModelGait

    study = load("full_model_optimum")
    t = pd.DataFrame(dict(V_eps2=[0.3, 0.02, 0.1], weak_V_eps2=[0.1, -0.0004, None],
                          gain=[3.0, -50.0, None]))
    got = study.gains(t).gain
    assert got[0] == 3.0 and got[1:].isna().all()
    names = [f.name for f in dataclasses.fields(FullModelGait)]
    g = FullModelGait(**{n: None for n in names})
    assert dataclasses.replace(g, mean_V=0.6, weak_mean_V_at_cost=0.2).gain == pytest.approx(3.0)
    assert dataclasses.replace(g, mean_V=0.6, weak_mean_V_at_cost=-0.2).gain is None
    assert dataclasses.replace(g, mean_V=0.6, weak_mean_V_at_cost=None).gain is None


def test_full_model_optimum_density_range_between_the_grid_points():
    """The density's extremes from the solution's interpolant: for rho - 1 = a cos(omega t -
    theta) (1 - 4 y^2), a single harmonic (its trigonometric interpolant is exact) times a
    quadratic in y (exact on every element), with theta halfway between two of Nt = 9 time
    points, min and max are 1 -+ a at t = theta / omega, y = 0: within 1e-4 a of that, where the
    grid's own points miss the peak by 1 - cos(pi / 9) = 6 % of a."""
    from types import SimpleNamespace

    from gaitsearch.full_model.elements import mesh_for
    from gaitsearch.full_model.periodic import trigonometric_values

    study = load("full_model_optimum")
    Nt, a, omega = 9, 0.3, 2 * math.pi
    mesh = mesh_for(gs.Control(gs.Basis(L=1), np.eye(8)[0]), 6)
    t = np.arange(Nt) / Nt
    theta = 2 * math.pi * 2.5 / Nt
    dev = a * np.cos(omega * t[:, None] - theta) * (1 - 4 * mesh.y[None, :] ** 2)
    sol = SimpleNamespace(grid=(Nt, mesh.N), t=t, mesh=mesh,
                          at_times=lambda ts: (trigonometric_values(dev, omega, ts), None))
    lo, hi = study.density_range(sol)
    assert abs(lo - (1 - a)) < 1e-4 * a and abs(hi - (1 + a)) < 1e-4 * a
    assert 1 + dev.max() < 1 + a * (1 - 0.05)


def test_full_model_optimum_ladder_from_a_checkpoint(tmp_path):
    """Rows of a checkpoint (JSON lines, numpy scalars written as numbers) are read back by
    lambda and (eps, ladder); a ladder made of them alone ends where they do, and one whose
    last case failed stops there."""
    import json

    study = load("full_model_optimum")
    path = tmp_path / "rows.jsonl"
    rows = [dict(lam=1e3, eps=e, ladder="ladder", status=s, Nt=np.int64(13),
                 V_eps2=np.float64(0.8))
            for e, s in ((0.1, "converged"), (0.2, "converged"), (0.3, "not converged"))]
    with open(path, "w") as f:
        for r in rows[:2]:
            f.write(json.dumps(r, default=study._plain) + "\n")
    done = study._checkpointed(str(path))
    assert set(done) == {1e3} and set(done[1e3]) == {(0.1, "ladder"), (0.2, "ladder")}
    assert done[1e3][(0.2, "ladder")]["Nt"] == 13
    got = study.run_lambda((1e3, (0.1, 0.2, 0.3, 0.5), 0, None, done[1e3], False))
    assert [r["eps"] for r in got] == [0.1, 0.2]
    failed = {(r["eps"], r["ladder"]): r for r in rows}
    got = study.run_lambda((1e3, (0.1, 0.2, 0.3, 0.5), 2, None, failed, False))
    assert [r["eps"] for r in got] == [0.1, 0.2, 0.3]


def test_full_model_optimum_continuation_guess():
    """The next rung's guess: none before the first optimum; the optimum computed in the
    process as it is; from a checkpoint row its control, scaled by eps_last / eps (the model
    then sees the same drive eps times the control)."""
    study = load("full_model_optimum")
    assert study._guess({}, 2.0) is None
    ctrl = gs.continuum_optimum(1e2).control
    last = dict(eps=1.4, gait=None, control=ctrl.to_json())
    g = study._guess(last, 2.0)
    assert g.lam == ctrl.lam and g.omega == ctrl.omega
    assert np.array_equal(g.disc.dnodes, ctrl.disc.dnodes) and g.disc.p == ctrl.disc.p
    assert np.allclose(2.0 * g.coefs, 1.4 * ctrl.coefs, rtol=1e-15, atol=0)
    assert study._guess(dict(last, gait="the gait"), 2.0) == "the gait"


def test_full_model_optimum_cpu_limit_stops_an_optimum_and_ends_its_ladder():
    """A block that uses more CPU than its limit is stopped by CPULimit (the list says it
    fired); one within it runs to the end.  A ladder whose case reached the limit ends there,
    with no bisections (those narrow down an admissibility limit, not a CPU one)."""
    study = load("full_model_optimum")
    with pytest.raises(study.CPULimit):
        with study.cpu_limit(0.05) as fired:
            while True:
                sum(range(1000))
    assert fired == [True]
    with study.cpu_limit(5.0) as fired:
        sum(range(1000))
    assert fired == []
    rows = {(e, "ladder"): dict(lam=1e3, eps=e, ladder="ladder", status=s)
            for e, s in ((0.1, "converged"), (0.2, "CPU limit"))}
    got = study.run_lambda((1e3, (0.1, 0.2, 0.3), 3, None, rows, False))
    assert [(r["eps"], r["status"]) for r in got] == [(0.1, "converged"), (0.2, "CPU limit")]


def test_full_model_optimum_ladder_end_and_density_trend():
    """What ends a ladder: its first case without an optimum (status, eps, reason), "ladder
    top" where the last rung has one, "not computed" where the rows stop below the top.  The
    density trend: rho_min = 0.9 - 0.2 ln eps on the last three rungs gives slope -0.2 and
    reaches 0 at eps = exp(4.5); a minimum c eps^-0.3 gives the power -0.3 exactly."""
    study = load("full_model_optimum")
    eps = (1.0, 2.0, 4.0, 8.0)
    rows = pd.DataFrame([dict(lam=1e4, eps=e, ladder="ladder", status="converged",
                              rho_min=0.9 - 0.2 * math.log(e), reason="") for e in eps])
    assert study.ladder_end(rows, 8.0) == dict(stop="ladder top", stop_eps=8.0, stop_reason="")
    assert study.ladder_end(rows, 16.0)["stop"] == "not computed"
    bad = pd.concat([rows, pd.DataFrame([dict(lam=1e4, eps=16.0, ladder="ladder",
                                              status="CPU limit", reason="over 600 s")])])
    assert study.ladder_end(bad, 22.6) == dict(stop="CPU limit", stop_eps=16.0,
                                               stop_reason="over 600 s")
    t = study.rho_trend(rows)
    assert t["rho_min_slope"] == pytest.approx(-0.2, rel=1e-10)
    assert t["eps_rho_zero"] == pytest.approx(math.exp(4.5), rel=1e-10)
    power = rows.assign(rho_min=[0.7 * e**-0.3 for e in eps])
    assert study.rho_trend(power)["rho_min_power"] == pytest.approx(-0.3, rel=1e-10)
    rising = rows.assign(rho_min=[0.5 + 0.01 * e for e in eps])
    assert study.rho_trend(rising)["eps_rho_zero"] is None


# --- study_coupling: the diagnostics of the results page ------------------------------------
# u1/s1 = r = t / (1 + i w) with t = tan(phi), w = omega tau, so 1/r = (1 + i w) / t: Re(1/r) =
# 1/t and Im(1/r) = w/t.  reproducing() inverts through conj(r)/|r|^2; Coupling.ratio computes
# r forwards from its chemical and mechanical gains, so the two share no algebra.
@pytest.mark.parametrize("phi,tau", [(-1.0, 0.004), (0.7, 0.0), (-0.3, 0.05), (1.4, 0.001)])
def test_coupling_reproducing_inverts_the_ratio(phi, tau):
    study = load("study_coupling")
    omega = gs.Basis().omega
    got = study.reproducing(gs.Coupling(phi, tau).ratio(1, omega))
    assert got == pytest.approx((phi, omega * tau), rel=1e-12, abs=1e-14)


def test_coupling_reproducing_refuses_a_leading_ratio():
    """u1 ahead of s1 (Re r and Im r of the same sign) needs tau < 0: no coupling gives it."""
    study = load("study_coupling")
    assert all(math.isnan(v) for v in study.reproducing(complex(-1.3, -0.02)))
    assert all(math.isnan(v) for v in study.reproducing(complex(0.0, 0.5)))


def test_coupling_ratio_fit_and_proportional_on_a_coupled_gait():
    """A coupled gait's u1 is exactly r s1: the L2 fit returns its r with coherence 1, and
    replacing u1 by r s1 changes none of its values."""
    study = load("study_coupling")
    c = gs.Coupling(-0.9, 0.01)
    g = gs.optimize(gs.SegmentBasis(p=5), 30.0, coupling=c, estimate=False)
    r, coherence, _ = study.ratio_fit(g.control)
    assert r == pytest.approx(c.ratio(1, g.control.omega), rel=1e-9)
    assert coherence == pytest.approx(1.0, abs=1e-12)
    P2, C2, amplitude = study.proportional(g.control, r)
    v = g.control.values()
    assert (P2, C2, amplitude) == pytest.approx((v["P2"], v["C2"], v["amplitude"]), rel=1e-8)


def test_coupling_reproducing_reads_a_round_off_imaginary_part_as_zero():
    """At fast turnover Im r falls below round-off and changes sign at random: either sign at
    1e-16 of |r| is u1 in phase with s1 (tau = 0, tan(phi) = Re r), a lead of 1e-13 of |r| is not."""
    study = load("study_coupling")
    for im in (1.5e-16, -1.5e-16):
        phi, wt = study.reproducing(complex(-1.7154, im))
        assert wt == 0.0 and phi == pytest.approx(math.atan(-1.7154), rel=1e-12)
    assert all(math.isnan(v) for v in study.reproducing(complex(-1.7155, -3.5e-13)))
