"""Random search: samplers, the feasible map, wave measures, reproducibility, cross-checks."""
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import gaitsearch as gs
from gaitsearch.controls import waves
from gaitsearch.search.feasible import FeasibleMap, Infeasible
from gaitsearch.weak.forms import quadratic_forms
from gaitsearch.controls.samplers import sample_coefficients
from gaitsearch.search.driver import _Pool, _forms_chunk, random_search, save_gaits
from gaitsearch.controls.symmetry import canonical_phase
from gaitsearch.optimization.certified import optimize


@pytest.mark.parametrize("lam", [0.0, 1e-6, 1.0, 1e4])
@pytest.mark.parametrize("L,K,fields", [(1, 1, "su"), (4, 2, "su"), (1, 1, "s")])
def test_feasible_map_lands_on_the_constraint_set(lam, L, K, fields):
    basis = gs.Basis(L=L, K=K, fields=fields)
    forms = quadratic_forms(basis, lam)
    fmap = FeasibleMap(forms.C, forms.A, cost=0.5, amplitude=1.0)
    X = np.random.default_rng(0).standard_normal((500, basis.size))
    Y = fmap(X)
    v = forms.values(Y)
    # exact rescaling: C2 = 1/2 to round-off; amplitude within the stated 1e-10 tolerance
    np.testing.assert_allclose(v["C2"], 0.5, rtol=1e-12)
    assert np.all(v["amplitude"] <= 1 + 1e-10)
    # rows that were feasible after plain rescaling are only rescaled (same direction)
    plain = fmap.rescale(X)
    ok = fmap.feasible(plain)
    np.testing.assert_allclose(Y[ok], plain[ok], rtol=1e-12, atol=1e-15)


def test_feasible_map_follows_the_generalised_eigen_flow():
    """FeasibleMap's output for an infeasible direction x is the flow
    x(tau) = V diag(exp(tau mu)) V^{-1} x (module docstring) at the smallest tau that meets the
    amplitude bound, rescaled: in the generalised-eigen coordinates a = V'A x the output is
    s exp(tau mu) a (log-ratios linear in mu, slope tau >= 0), it lies on the cost sphere and on
    the amplitude bound, and a tighter bound needs a longer flow."""
    forms = quadratic_forms(gs.Basis(L=2, K=1), 0.05)
    x = np.random.default_rng(1).standard_normal(forms.size)
    rho_x = float(x @ forms.C @ x / (x @ forms.A @ x))
    taus = []
    for m in (0.5 / rho_x * 0.9, 0.5 / rho_x * 0.6, 0.5 / rho_x * 0.3):   # all infeasible
        fmap = FeasibleMap(forms.C, forms.A, cost=0.5, amplitude=m)
        y = fmap(x)[0]
        assert y @ forms.C @ y == pytest.approx(0.5, rel=1e-12)
        assert y @ forms.A @ y == pytest.approx(m, rel=1e-9)             # on the bound
        a, b = fmap.VtA @ x, fmap.VtA @ y
        slope, icpt = np.polyfit(fmap.mu, np.log(b / a), 1)
        assert np.allclose(np.log(b / a), slope * fmap.mu + icpt, rtol=0, atol=1e-8)
        taus.append(slope)
    assert 0 < taus[0] < taus[1] < taus[2]


@pytest.mark.parametrize("lam", [0.0, 0.1])
def test_chemical_only_is_infeasible_at_small_lambda(lam):
    # docs/paper-notes.md, notes 6 and 9: C2 <= lam * amplitude for s1 = 0
    with pytest.raises(Infeasible):
        random_search(gs.Basis(fields="u"), lam, 100, seed=0)


def test_samplers():
    basis = gs.Basis(L=6, K=3)
    rng = np.random.default_rng(2)
    X = sample_coefficients(basis, 4000, rng, "smooth", smoothness=2.0)
    _, k, _, l, _ = basis.index_arrays
    hi = (k == 3) & (l == 6)
    lo = (k == 1) & (l == 1)
    # std (k l)^-2: ratio 18^2 between the (1,1) and (3,6) blocks
    assert X[:, lo].std() / X[:, hi].std() == pytest.approx(18.0**2, rel=0.1)
    Xs = sample_coefficients(basis, 200, rng, "sparse", density=0.1)
    assert np.all((Xs != 0).any(axis=1)) and (Xs == 0).mean() > 0.8
    with pytest.raises(ValueError, match="sampler"):
        sample_coefficients(basis, 1, rng, "levy")


def test_wave_measures():
    tw, sw = gs.limits.travelling_wave(), gs.limits.standing_wave()
    assert waves.travelling_fraction(tw) == pytest.approx(1.0)
    assert waves.travelling_fraction(tw, signed=True) == pytest.approx(1.0)
    assert waves.travelling_fraction(tw.reflected(), signed=True) == pytest.approx(-1.0)
    assert waves.travelling_fraction(sw) == pytest.approx(0.0, abs=1e-15)
    assert waves.travelling_fraction(sw, "u") == pytest.approx(0.0, abs=1e-15)
    assert waves.theta_weighted(tw) == pytest.approx(gs.limits.THETA_TRAVELLING)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_theta_and_travelling_fraction_are_tied(block):
    # per block, theta = 1 - sqrt((1 + sqrt(1 - tau^2))/2) (derivation in gaitsearch.waves).
    # Near a pure travelling wave (tau -> 1) a round-off eps in tau becomes sqrt(2 eps) ~ 2e-8
    # in sqrt(1 - tau^2), hence the tolerance 1e-7; elsewhere the two agree to ~1e-15.
    ctrl = gs.Control(gs.Basis(fields="s"), block)
    tau = waves.travelling_fraction(ctrl)
    assert gs.limits.theta(ctrl) == pytest.approx(1 - np.sqrt((1 + np.sqrt(1 - tau**2)) / 2), abs=1e-7)


@pytest.mark.parametrize("strategy", ["blind", "cem"])
def test_search_rows_satisfy_the_constraints(strategy):
    table = random_search(gs.Basis(L=2, K=2), 3.0, 3000, seed=1, strategy=strategy)
    assert list(table.P2) == sorted(table.P2, reverse=True)
    np.testing.assert_allclose(table.C2, 0.5, rtol=1e-12)
    assert np.all(table.amplitude <= 1 + 1e-10)
    # the forms path re-evaluates the kept gaits with the exact evaluator: round-off agreement
    assert table.attrs["recheck_max_error"] < 1e-12
    assert table.attrs["n_evaluations"] == 3000


def test_same_seed_same_table_whatever_the_workers():
    basis = gs.Basis(L=2, K=1)
    a = random_search(basis, 10.0, 6000, seed=5, path="spectral")
    with ThreadPoolExecutor(2) as ex:
        b = random_search(basis, 10.0, 6000, seed=5, path="spectral", executor=ex)
    assert a.equals(b)
    c = random_search(basis, 10.0, 6000, seed=6, path="spectral")
    assert not a.equals(c)


def test_saved_gaits_read_back_with_their_context(tmp_path):
    basis = gs.Basis(L=2, K=2)
    table = random_search(basis, 3.0, 600, seed=1, strategy="blind", n_keep=3, cost=0.4)
    assert len(table) == 3
    paths = save_gaits(table, basis, tmp_path, metadata={"note": "mine"})
    for rank, (path, (_, row)) in enumerate(zip(paths, table.iterrows())):
        ctrl, meta = gs.Control.load_with_metadata(path)
        ev = gs.evaluate(ctrl, meta["lam"])
        assert ev.P2 == pytest.approx(row.P2, abs=1e-14)
        assert ev.C2 == pytest.approx(0.4, abs=1e-14)
        assert (meta["lam"], meta["cost"], meta["amplitude"], meta["rank"]) == (3.0, 0.4, 1.0, rank)
        assert gs.Basis.from_dict(meta["basis"]) == basis and meta["note"] == "mine"
        assert meta["result"]["P2"] == row.P2 and "commit" in meta["provenance"]


def test_search_of_one_optimum_gives_one_row():
    # In Basis(L=2, K=1) at lambda = 1 the ascent's restarts all reach one optimum: its 100
    # best evaluations are that gait (and time shifts of it), so the table has one row, the
    # certified optimum (independent method: the QCQP of gaitsearch.optimization.certified).
    basis = gs.Basis(L=2, K=1)
    table = random_search(basis, 1.0, 2000, seed=0)
    assert len(table) == 1
    assert {k: table.attrs[k] for k in ("n_evaluations", "n_candidates", "n_distinct", "n_kept")} \
        == {"n_evaluations": 2000, "n_candidates": 100, "n_distinct": 1, "n_kept": 1}
    # the ascent's best point is within its convergence of the optimum (measured 1.4e-7 here)
    # and never above it (the certified optimum is the global maximum)
    best = optimize(basis, 1.0).P2
    assert best * (1 - 1e-6) < table.P2[0] <= best * (1 + 1e-12)
    for col in ("P2", "C2_mech", "C2_chem", "amplitude"):
        assert col in table.columns


def test_distinct_gaits_both_stay_and_time_shifts_merge():
    # the pool of candidates holds a travelling wave, two time shifts of it and a standing wave
    # (the ranking is by P2, equal for the shifts): two gaits, each once, best first (the ranking is by P2 at C2 = 1/2)
    basis = gs.Basis()
    tw, sw = gs.limits.travelling_wave(), gs.limits.standing_wave()
    X = np.array([c.coeffs for c in (tw, tw.time_shifted(0.1), sw, tw.time_shifted(0.37))])
    pool = _Pool(n_keep=100, cost=0.5, amplitude=10.0)
    pool.add(X, _forms_chunk(quadratic_forms(basis, 1.0), X))
    table, n_distinct = pool.table(basis, 1.0, "blind", "forms", n_keep=10)
    assert n_distinct == 2 and len(table) == 2 and pool.size == 4
    ev_tw, ev_sw = gs.evaluate(tw, 1.0), gs.evaluate(sw, 1.0)
    assert list(table.P2) == pytest.approx(sorted([ev_tw.P2 * 0.5 / ev_tw.C2,
                                                   ev_sw.P2 * 0.5 / ev_sw.C2], reverse=True))
    for ctrl, (_, row) in zip(sorted((tw, sw), key=lambda c: -gs.evaluate(c, 1.0).P2 / gs.evaluate(c, 1.0).C2),
                              table.iterrows()):
        want = canonical_phase(ctrl).coeffs * np.sqrt(0.5 / gs.evaluate(ctrl, 1.0).C2)
        np.testing.assert_allclose(np.array(eval(row.coeffs)), want, atol=1e-12)


def test_search_rows_are_distinct_up_to_a_time_shift():
    basis = gs.Basis(L=2, K=2)
    table = random_search(basis, 3.0, 3000, seed=1, strategy="blind")
    assert table.attrs["n_kept"] == len(table) == 10 <= table.attrs["n_distinct"]
    canon = [canonical_phase(c).coeffs for c in gs.search.gaits(table, basis)]
    for i in range(len(canon)):
        for j in range(i):
            assert np.linalg.norm(canon[i] - canon[j]) > 1e-3 * np.linalg.norm(canon[i])


def test_bad_search_input():
    with pytest.raises(ValueError, match="strategy"):
        random_search(gs.Basis(), 1.0, 10, strategy="annealing")
    with pytest.raises(ValueError, match="n_samples"):
        random_search(gs.Basis(), 1.0, 0)
    with pytest.raises(ValueError, match="lam"):
        random_search(gs.Basis(), -1.0, 10)
    with pytest.raises(ValueError, match="path"):
        random_search(gs.Basis(), 1.0, 10, path="gpu")


def test_a_short_ascent_at_low_acceptance_still_finds_feasible_gaits():
    """At 1% acceptance a 400-evaluation ascent's 40 blind starts hold no feasible row; the
    feasible map takes over, the table is not empty, and the best gait lies on the constraint
    set below the certified optimum."""
    basis = gs.Basis(L=2, K=2)
    table = gs.random_search(basis, 1.0, 400, seed=0)
    assert len(table) >= 1 and table.attrs["feasible_map"]
    ev = gs.evaluate(gs.search.gaits(table, basis)[0], 1.0)
    assert abs(ev.C2 - 0.5) < 1e-9 and ev.amplitude <= 1.0 + 1e-9
    assert ev.P2 <= gs.optimize(basis, 1.0).upper_bound + 1e-12
