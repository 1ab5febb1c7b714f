"""``quad_many`` (linalg/blockdiag.py) and the search's forms evaluator against an independent
reference, plain numpy ``einsum('ij,jk,ik->i', X, M, X)`` on the dense matrices: row counts
around the kernels' tiles and row blocks (0, 1, odd), strided and Fortran-ordered X, outputs
given as views, threads sharing the rows of row- and column-major X (the values then equal the serial ones exactly: the
same row blocks through the same kernels)."""
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.search import driver
from gaitsearch.linalg import blockdiag
from gaitsearch.linalg.blockdiag import BlockDiag, block_rows, quad_many
from gaitsearch.weak.forms import quadratic_forms


def _dense_reference(mats, X):
    return [np.einsum("ij,jk,ik->i", X, np.asarray(M), X) for M in mats]


def _close(values, ref):
    scale = max([float(np.max(np.abs(r))) for r in ref if r.size] + [1.0])
    return all(v.shape == r.shape and np.all(np.abs(v - r) <= 1e-13 * scale)
               for v, r in zip(values, ref))


def _search_forms(L, K, lam=3.0):
    F = quadratic_forms(gs.Basis(L=L, K=K), lam)
    return [F.P, F.C_mech, F.C_chem, F.A]


@pytest.mark.parametrize("L, K", [(1, 1), (6, 2), (3, 3)])
def test_search_forms_equal_the_dense_forms_for_any_rows(L, K):
    """The four forms of a Basis (routes: the unrolled parity kernels, the cross kernel for P's
    harmonic blocks) on row counts around tiles (64, 256 rows) and row blocks."""
    mats = _search_forms(L, K)
    n = mats[0].shape[0]
    rng = np.random.default_rng(L + 10 * K)
    big = 2 * block_rows(n) + 3
    for m in (0, 1, 63, 65, 257, big):
        X = rng.standard_normal((m, n))
        for order in "CF":           # column-major X: copied block by block into one buffer
            Xo = np.asarray(X, order=order)
            assert _close(quad_many(mats, Xo), _dense_reference(mats, X)), (m, order)
    x = rng.standard_normal(n)
    one = quad_many(mats, x)
    assert all(isinstance(v, float) for v in one)
    assert _close([np.array([v]) for v in one], _dense_reference(mats, x[None]))


def test_strided_inputs_and_outputs_equal_the_dense_forms():
    mats = _search_forms(6, 2)
    n = mats[0].shape[0]
    rng = np.random.default_rng(5)
    base = rng.standard_normal((1201, 2 * n))
    for X in (base[::3, ::2], base[:, n:], np.asfortranarray(base[:700, :n])):
        ref = _dense_reference(mats, X)
        assert _close(quad_many(mats, X), ref)
        out = np.full((6, 3 * X.shape[0]), np.nan)
        view = out[1:5, ::3]                                 # written in place, nothing else
        rows = quad_many(mats, X, out=view)
        assert _close(rows, ref) and all(np.shares_memory(r, out) for r in rows)
        assert np.all(np.isnan(out[0])) and np.all(np.isnan(out[1:5, 1::3]))
    with pytest.raises(ValueError, match="out must be"):
        quad_many(mats, base[:, :n], out=np.empty((4, 10)))


@pytest.mark.parametrize("threads", [2, 3])
def test_threads_share_the_rows_with_the_serial_values(monkeypatch, threads):
    monkeypatch.setattr(blockdiag, "PARALLEL_MIN", 1)
    rng = np.random.default_rng(threads)
    for mats in (_search_forms(1, 1), _search_forms(6, 2)):
        n = mats[0].shape[0]
        for m in (1, block_rows(n) + 1, 3 * block_rows(n) + 17):
            X = rng.standard_normal((m, n))
            if m % 2:
                X = np.asfortranarray(X)
            serial = quad_many(mats, X)
            with ThreadPoolExecutor(threads) as pool:
                shared = quad_many(mats, X, executor=pool)
            assert all(np.array_equal(a, b) for a, b in zip(shared, serial))
            assert _close(shared, _dense_reference(mats, X))


def test_padded_cross_blocks_and_mixed_layouts_equal_the_dense_forms():
    """Cross-parity blocks whose halves are not multiples of 4 (18 = 2 x 9: padded), beside a
    form of another layout and a dense array (its own layout)."""
    rng = np.random.default_rng(7)
    n = 40
    index = [rng.permutation(n)[:36].reshape(2, 18)]
    odd = np.add.outer(np.arange(18), np.arange(18)) % 2 == 1
    P = BlockDiag(n, index, [np.where(odd, rng.standard_normal((2, 18, 18)), 0.0)])
    B = rng.standard_normal((n, n))
    other = BlockDiag(n, [np.arange(n).reshape(5, 8)], [rng.standard_normal((5, 8, 8))])
    mats = [P, B + B.T, other]
    for m in (0, 1, 333):
        X = rng.standard_normal((m, n))
        assert _close(quad_many(mats, X), _dense_reference(mats, X))


def test_the_search_evaluator_writes_every_chunk_into_one_output():
    F = quadratic_forms(gs.Basis(L=4), 2.0)
    mats = [F.P, F.C_mech, F.C_chem, F.A]
    X = np.random.default_rng(8).standard_normal((1001, F.size))
    ref = _dense_reference(mats, X)
    for rows, executor in ((7, None), (1001, None), (300, ThreadPoolExecutor(2))):
        evaluate = driver._Evaluator(None, 2.0, "forms", F, None, executor, rows)
        out = evaluate(X)
        assert list(out) == list(driver.FORMS_KEYS) and evaluate.count == len(X)
        assert _close([out[k] for k in driver.FORMS_KEYS], ref)
        if executor is not None:
            executor.shutdown()
    empty = driver._Evaluator(None, 2.0, "forms", F, None, None, 8)(X[:0])
    assert all(v.shape == (0,) for v in empty.values())


def test_a_process_executor_leaves_the_forms_serial():
    """The forms path writes one shared output: it does not use another kind of executor."""
    with ProcessPoolExecutor(1) as procs, ThreadPoolExecutor(3) as threads:
        assert blockdiag._threads(procs) == 1 and blockdiag._threads(threads) == 3
    assert blockdiag._threads(None) == 1
