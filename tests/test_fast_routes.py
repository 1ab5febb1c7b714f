"""Every fast route of the package against the slow, obvious route it replaced, on one set of
small cases: the compiled single calls of ``gs.evaluate`` against the array routes, the FD batch
solved mode by mode against one solve per control, the block-diagonal forms and their compiled
products against dense matrices and generic products, the block and compiled QCQPs against
the dense one, the compiled ascent against :class:`~gaitsearch.search.strategies.Climber`.

The slow routes are in tests/slow_routes.py, or are the package's own general routes forced by
the tests (the dense QCQP, Climber).  Values agree to round-off, 1e-12 of their scale; the
search's best P2 to 1e-9: the compiled ascent and Climber take the same steps, so the two
searches differ by the round-off of each step.
"""
from __future__ import annotations

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.optimization import certified, qcqp, qcqp_blocks
from gaitsearch.search import driver, strategies
from gaitsearch.weak import evaluation, fd, forms
from gaitsearch.weak.fd import single
from gaitsearch.weak.forms import Forms, quadratic_forms
from gaitsearch.weak.spectral import blocks as spectral_blocks
from gaitsearch.linalg import blockdiag
from gaitsearch.linalg.blockdiag import BlockDiag

import slow_routes

SMALL = gs.Basis(L=2, K=2)          # 24 coefficients
LARGE = gs.Basis(L=8, K=4)          # 256: the block-whitened QCQP's smallest size
KEYS = ("P2", "C2_mech", "C2_chem", "amplitude")


#: the entry point of every fast route
FAST = [(strategies, "_compiled_starts"), (qcqp, "_solve_small"), (qcqp_blocks, "solve_large"),
        (single, "spectral_values"), (single, "fd_tol_values"), (blockdiag, "_plan"),
        (fd.rows, "modal_rows"), (spectral_blocks, "assemble"), (forms, "_sym_by_harmonic")]


def test_the_default_paths_take_every_fast_route(monkeypatch):
    """Each fast route's entry point, wrapped in a counter, is called by these uses of the
    public API (fresh lambdas: nothing cached from another test): no fast route is silently
    bypassed."""
    calls = {}
    for module, name in FAST:
        fn = getattr(module, name)

        def counted(*args, _fn=fn, _key=name, **kwargs):
            calls[_key] = calls.get(_key, 0) + 1
            return _fn(*args, **kwargs)

        monkeypatch.setattr(module, name, counted)
    monkeypatch.setattr(forms, "_CACHE", forms.BytesLRU())       # a fresh forms cache
    rng = np.random.default_rng(1)
    ctrl = gs.Control(SMALL, rng.standard_normal(SMALL.size))
    gs.evaluate(ctrl, 3.25)
    gs.evaluate(ctrl, 3.25, method="fd", tol=1e-6)
    fd.evaluate_batch(SMALL, rng.standard_normal((3, SMALL.size)), 3.25, grid=(16, 32))
    quadratic_forms(SMALL, 3.25, "fd", grid=(16, 32)).values(rng.standard_normal(SMALL.size))
    gs.random_search(gs.Basis(), 3.25, 300, seed=2, recheck=False)
    gs.optimize(LARGE, 3.25)
    assert sorted(calls) == sorted(name for _, name in FAST)


def _close(a, b, rtol):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert np.all(np.abs(a - b) <= rtol * max(np.abs(a).max(), np.abs(b).max())), (a, b)


def _per_row(basis, X, lam, Nt, Ny):
    return slow_routes.fd_rows_one_by_one(basis, X, lam, Nt, Ny)


def _dense(F):
    """The forms F with dense matrices (the QCQP and the search then take their dense routes)."""
    return Forms(P=np.asarray(F.P), C_mech=np.asarray(F.C_mech), C_chem=np.asarray(F.C_chem),
                 A=np.asarray(F.A), basis=F.basis, lam=F.lam, solver=F.solver, grid=F.grid)


def _slow_optimisers(monkeypatch):
    """Dense forms, the dense QCQP for every n, Climber for every start."""
    real = quadratic_forms
    monkeypatch.setattr(certified, "quadratic_forms", lambda *a, **k: _dense(real(*a, **k)))
    monkeypatch.setattr(driver, "quadratic_forms", lambda *a, **k: _dense(real(*a, **k)))
    monkeypatch.setattr(qcqp, "SMALL_N", 0)
    monkeypatch.setattr(qcqp_blocks, "applicable", lambda *a, **k: False)
    monkeypatch.setattr(strategies, "COMPILED_ASCENT_MAX", 0)


@pytest.mark.parametrize("lam", [0.0, 7.5, 1e4])
def test_evaluations_agree(lam, monkeypatch):
    """gs.evaluate (compiled single calls, the FD batch kernel) against the spectral array route
    and evaluate_fd with one FD solve per control."""
    ctrl = gs.Control(SMALL, np.random.default_rng(3).standard_normal(SMALL.size))
    fast = gs.evaluate(ctrl, lam)
    ref = evaluation._spectral_route(ctrl, lam)
    _close([getattr(fast, k) for k in KEYS], [getattr(ref, k) for k in KEYS], 1e-12)
    assert fast.grid == ref.grid
    for kwargs in (dict(tol=1e-6), dict(grid=(16, 64))):
        fast = gs.evaluate(ctrl, lam, method="fd", **kwargs)
        with monkeypatch.context() as m:
            m.setattr(fd.solver, "_run_modal", _per_row)
            ref = fd.evaluate_fd(ctrl, lam, **kwargs)
        _close([getattr(fast, k) for k in KEYS], [getattr(ref, k) for k in KEYS], 1e-12)
        assert fast.grid == ref.grid


def test_fd_batch_agrees_with_one_solve_per_control():
    X = np.random.default_rng(6).standard_normal((7, SMALL.size))
    out = fd.evaluate_batch(SMALL, X, 2.5, grid=(16, 32))
    _close(np.stack([out[k] for k in KEYS], axis=1), _per_row(SMALL, X, 2.5, 16, 32), 1e-12)


@pytest.mark.parametrize("solver", ["spectral", "fd"])
def test_forms_agree(solver):
    """The forms kept by blocks against dense ones, and their compiled products against
    generic ones."""
    lam = 11.0 if solver == "spectral" else 12.0      # the spectral forms are cached per lam
    if solver == "spectral":
        fast = quadratic_forms(SMALL, lam)
        ref = slow_routes.dense_spectral_forms(SMALL, lam)
    else:
        fast = quadratic_forms(SMALL, lam, "fd", grid=(16, 32))       # one grid, no Richardson
        ref = tuple(slow_routes.symmetric(M) for M in forms._fd_forms_on_grid(SMALL, lam, 16, 32))
    mats = (fast.P, fast.C_mech, fast.C_chem, fast.A)
    assert all(isinstance(M, BlockDiag) for M in mats)
    for M, R in zip(mats, ref):
        _close(np.asarray(M), R, 1e-13)
    X = np.random.default_rng(4).standard_normal((5, SMALL.size))
    v_fast = fast.values(X)
    for key, R in zip(KEYS, ref):
        _close(v_fast[key], slow_routes.quad(R, X), 1e-12)


@pytest.mark.parametrize("basis", [gs.Basis(), SMALL, LARGE], ids=["ansatz", "n24", "n256"])
def test_optima_agree(basis, monkeypatch):
    fast = gs.optimize(basis, 21.0)
    _slow_optimisers(monkeypatch)
    ref = gs.optimize(basis, 21.0)
    _close([fast.P2, fast.upper_bound], [ref.P2, ref.upper_bound], 1e-12)


def test_searches_agree(monkeypatch):
    fast = gs.random_search(gs.Basis(), 21.0, 400, seed=5)
    _slow_optimisers(monkeypatch)
    ref = gs.random_search(gs.Basis(), 21.0, 400, seed=5)
    assert len(fast) == len(ref)
    _close(fast["P2"], ref["P2"], 1e-9)
