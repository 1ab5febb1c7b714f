"""The reference routes of gaitsearch.routes: the switch really takes them, and they agree with
the fast routes on small cases.

Sentinels: each fast route's entry point is replaced by a counting wrapper; with the switch off
the cases below must go through every one of them (so the test would see a route that the
switch failed to turn off), with it on through none.  Agreement: the same cases computed both
ways, to round-off (values at 1e-12 of their scale; the search's best P2 at 1e-9: the compiled
ascent and Climber take the same steps, so the two runs differ by the round-off of each step).
Last, the table comparison of benchmarks/check_routes.py on hand-made tables (the expected
deviations from its definition, written next to them).
"""
import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import gaitsearch as gs
from gaitsearch import routes
from gaitsearch.optimization import qcqp, qcqp_blocks
from gaitsearch.routes import reference_routes
from gaitsearch.search import strategies
from gaitsearch.weak import forms
from gaitsearch.linalg import blockdiag
from gaitsearch.weak import fd
from gaitsearch.weak.fd import single
from gaitsearch.weak.spectral import blocks as spectral_blocks
from gaitsearch.weak.forms import quadratic_forms

SMALL = gs.Basis(L=2, K=2)          # 24 coefficients
LARGE = gs.Basis(L=8, K=4)          # 256: the block-whitened QCQP's smallest size

FAST = [(strategies, "_compiled_starts"), (qcqp, "_solve_small"), (qcqp_blocks, "solve_large"),
        (single, "spectral_values"), (single, "fd_tol_values"), (blockdiag, "_plan"),
        (fd.rows, "modal_rows"), (spectral_blocks, "assemble"), (forms, "_sym_by_harmonic")]


def _cases():
    """One use of every fast route (fresh lambdas: nothing cached from another test)."""
    rng = np.random.default_rng(1)
    ctrl = gs.Control(SMALL, rng.standard_normal(SMALL.size))
    gs.evaluate(ctrl, 3.25)
    gs.evaluate(ctrl, 3.25, method="fd", tol=1e-6)
    fd.evaluate_batch(SMALL, rng.standard_normal((3, SMALL.size)), 3.25, grid=(16, 32))
    quadratic_forms(SMALL, 3.25, "fd", grid=(16, 32)).values(rng.standard_normal(SMALL.size))
    gs.random_search(gs.Basis(), 3.25, 300, seed=2, recheck=False)
    gs.optimize(LARGE, 3.25)


@pytest.mark.parametrize("on", [False, True])
def test_switch_takes_the_reference_routes(monkeypatch, on):
    calls = {}
    for module, name in FAST:
        fn = getattr(module, name)

        def counted(*args, _fn=fn, _key=name, **kwargs):
            calls[_key] = calls.get(_key, 0) + 1
            return _fn(*args, **kwargs)

        monkeypatch.setattr(module, name, counted)
    monkeypatch.setattr(forms, "_CACHE", forms.BytesLRU())       # a fresh forms cache
    forms._dense_spectral_forms.cache_clear()
    with reference_routes(on):
        assert routes.reference() is on
        _cases()
    if on:
        assert calls == {}
    else:
        assert sorted(calls) == sorted(name for _, name in FAST)


def test_context_restores_the_choice():
    before = routes.reference()
    with reference_routes():
        with reference_routes(False):
            assert not routes.reference()
        assert routes.reference()
    assert routes.reference() is before


def _both(fn):
    fast = fn()
    with reference_routes():
        ref = fn()
    return fast, ref


def _close(a, b, rtol):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert np.all(np.abs(a - b) <= rtol * max(np.abs(a).max(), np.abs(b).max())), (a, b)


@pytest.mark.parametrize("lam", [0.0, 7.5, 1e4])
def test_evaluations_agree(lam):
    ctrl = gs.Control(SMALL, np.random.default_rng(3).standard_normal(SMALL.size))
    keys = ("P2", "C2_mech", "C2_chem", "amplitude")
    for kwargs in ({}, dict(method="fd", tol=1e-6), dict(method="fd", grid=(16, 64))):
        fast, ref = _both(lambda: gs.evaluate(ctrl, lam, **kwargs))
        _close([getattr(fast, k) for k in keys], [getattr(ref, k) for k in keys], 1e-12)
        assert fast.grid == ref.grid


@pytest.mark.parametrize("solver", ["spectral", "fd"])
def test_forms_agree(solver):
    lam = 11.0 if solver == "spectral" else 12.0      # the spectral forms are cached per lam
    opts = {} if solver == "spectral" else dict(grid=(16, 32))
    fast, ref = _both(lambda: quadratic_forms(SMALL, lam, solver, **opts))
    assert isinstance(fast.P, blockdiag.BlockDiag) and isinstance(ref.P, np.ndarray)
    for k in ("P", "C_mech", "C_chem", "A"):
        _close(np.asarray(getattr(fast, k)), getattr(ref, k), 1e-13)
    X = np.random.default_rng(4).standard_normal((5, SMALL.size))
    v_fast = fast.values(X)
    with reference_routes():
        v_ref = ref.values(X)
    for k in v_fast:
        _close(v_fast[k], v_ref[k], 1e-12)


@pytest.mark.parametrize("basis", [gs.Basis(), SMALL, LARGE], ids=["ansatz", "n24", "n256"])
def test_optima_agree(basis):
    fast, ref = _both(lambda: gs.optimize(basis, 21.0))
    _close([fast.P2, fast.upper_bound], [ref.P2, ref.upper_bound], 1e-12)


def test_searches_agree():
    fast, ref = _both(lambda: gs.random_search(gs.Basis(), 21.0, 400, seed=5))
    assert len(fast) == len(ref)
    _close(fast["P2"], ref["P2"], 1e-9)


def _check_routes():
    """benchmarks/check_routes.py (a script, not a package module)."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "check_routes.py"
    spec = importlib.util.spec_from_file_location("check_routes", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_table_comparison(tmp_path):
    cr = _check_routes()
    a = pd.DataFrame(dict(name=["tw", "sw"], P2=[0.4, 0.0], theta=[0.3, 1e-13],
                          seconds=[1.0, 2.0],
                          coeffs=["[1.0, 2.0]", "[3.0, 4.0]"]))
    b = a.assign(P2=[0.4 * (1 + 1e-6), -4.7e-18], seconds=[5.0, 9.0],
                 coeffs=["[1.0, 2.0000002]", "[3.0, 4.0]"])
    a.to_csv(tmp_path / "a.csv", index=False)
    b.to_csv(tmp_path / "b.csv", index=False)
    problem, devs = cr.compare_table(tmp_path / "a.csv", tmp_path / "b.csv")
    assert problem is None and "seconds" not in devs           # timing skipped
    assert devs["P2"][0] == pytest.approx(1e-6 / (1 + 1e-6), rel=1e-6)   # relative, row 0
    assert devs["theta"][0] == 0.0
    assert devs["coeffs"][0] == pytest.approx(1e-7, rel=1e-6)    # text compared as numbers
    # the zero computed as -4.7e-18 beside 0.4: 4.7e-18 / (1e-4 * 0.4) = 1.2e-13, round-off
    assert cr.deviation([0.4, 0.0], [0.4, -4.7e-18])[0] == pytest.approx(1.175e-13, rel=1e-3)
    assert cr.deviation([1.0, np.nan], [1.0, 2.0])[0] == np.inf
    b.assign(name=["tw", "standing"]).to_csv(tmp_path / "c.csv", index=False)
    problem, _ = cr.compare_table(tmp_path / "a.csv", tmp_path / "c.csv")
    assert "column 'name' differs" in problem
