"""Block-diagonal forms (linalg/blockdiag.py) and the large-n QCQP route (optimization/qcqp_blocks.py)
against the dense matrices and the dense route (references: numpy/scipy on ``to_dense()``)."""
import pickle

import numpy as np
import pytest
import scipy.linalg as sla

import gaitsearch as gs
from gaitsearch.optimization import qcqp, qcqp_blocks
from gaitsearch.search import driver
from gaitsearch.search.feasible import FeasibleMap
from gaitsearch.weak import forms as forms_module
from gaitsearch.linalg.blockdiag import BlockDiag, as_blocks, quad_many
from gaitsearch.weak.forms import Forms, quadratic_forms


def random_blockdiag(rng, n=11, sizes=(3, 3, 2, 2, 1), spd=False):
    perm = rng.permutation(n)
    index, data, o = {}, {}, 0
    for s in sizes:
        ix = perm[o:o + s]
        o += s
        B = rng.standard_normal((s, s))
        B = B @ B.T + s * np.eye(s) if spd else B + B.T
        index.setdefault(s, []).append(ix)
        data.setdefault(s, []).append(B)
    return BlockDiag(n, [np.array(index[s]) for s in index], [np.array(data[s]) for s in data])


def test_blockdiag_products_and_arithmetic_match_the_dense_matrix():
    rng = np.random.default_rng(0)
    M, N = random_blockdiag(rng), None
    N = BlockDiag(M.n, M.index, [rng.standard_normal(d.shape) for d in M.data])
    D, E = M.to_dense(), N.to_dense()
    x, X = rng.standard_normal(M.n), rng.standard_normal((5, M.n))
    assert np.allclose(M @ x, D @ x, rtol=0, atol=1e-13)
    assert np.allclose(x @ N, x @ E, rtol=0, atol=1e-13)
    assert np.allclose(X @ N, X @ E, rtol=0, atol=1e-13)
    assert np.allclose(N @ X.T, E @ X.T, rtol=0, atol=1e-13)
    assert np.allclose(np.asarray(M + N), D + E) and np.allclose(np.asarray(2.0 * M - N), 2 * D - E)
    assert np.allclose(np.asarray(N.T), E.T) and np.allclose(np.asarray(M @ N), D @ E)
    assert np.allclose(M.quad(X), np.einsum("mi,ij,mj->m", X, D, X), rtol=0, atol=1e-12)
    q = quad_many([M, N, D], X)          # a dense array is one block of another layout
    for v, ref in zip(q, (D, E, D)):
        assert np.allclose(v, np.einsum("mi,ij,mj->m", X, ref, X), rtol=0, atol=1e-12)
    assert isinstance(quad_many([M], x)[0], float)
    assert np.array_equal(as_blocks(D).to_dense(), D) and as_blocks(M) is M
    assert np.allclose(M.diagonal(), np.diag(D)) and M.nbytes < D.nbytes
    with pytest.raises(ValueError):
        M[0, 0] = 1.0
    assert np.array_equal(pickle.loads(pickle.dumps(M)).to_dense(), D)   # for process executors


def test_blockwise_factorisations_match_dense_ones():
    rng = np.random.default_rng(1)
    A = random_blockdiag(rng, spd=True)
    C = BlockDiag(A.n, A.index, [d + d.transpose(0, 2, 1) for d in
                                 (rng.standard_normal(x.shape) for x in A.data)])
    R = A.cholesky_upper()
    assert np.allclose(R.T.to_dense() @ R.to_dense(), A.to_dense())
    assert np.allclose(R.inv().to_dense() @ R.to_dense(), np.eye(A.n), atol=1e-12)
    w, V = C.eigh_generalized(A)
    Vd, Ad, Cd = V.to_dense(), A.to_dense(), C.to_dense()
    assert np.allclose(Vd.T @ Ad @ Vd, np.eye(A.n), atol=1e-12)
    assert np.allclose(Cd @ Vd, Ad @ Vd * w, atol=1e-12)
    assert np.allclose(np.sort(w), sla.eigh(Cd, Ad, eigvals_only=True), atol=1e-12)
    assert np.allclose(A.eigvalsh(), np.linalg.eigvalsh(Ad))


def test_spectral_forms_are_block_diagonal_with_the_dense_values():
    F = quadratic_forms(gs.Basis(L=3, K=2), 2.0)
    assert all(isinstance(M, BlockDiag) for M in (F.P, F.C_mech, F.C_chem, F.A, F.C))
    assert max(ix.shape[1] for ix in F.A.index) <= 8
    assert [ix.shape for ix in F.P.index] == [(2, 24)]                  # one block per harmonic
    x = np.random.default_rng(2).standard_normal(F.size)
    v = F.values(x)
    for key, M in (("P2", F.P), ("C2_mech", F.C_mech), ("amplitude", F.A)):
        assert v[key] == pytest.approx(float(x @ np.asarray(M) @ x), rel=1e-13)


def dense_forms(F):
    return Forms(P=as_blocks(np.asarray(F.P)), C_mech=as_blocks(np.asarray(F.C_mech)),
                 C_chem=as_blocks(np.asarray(F.C_chem)), A=as_blocks(np.asarray(F.A)),
                 basis=F.basis, lam=F.lam, solver=F.solver, grid=F.grid)


@pytest.mark.parametrize("L, K, lam", [(32, 1, 37.0), (16, 2, 5.0), (12, 3, 1.0),
                                       (40, 1, 1e-3)])     # small lambda: a near-double top
def test_block_route_of_the_qcqp_agrees_with_the_dense_route(L, K, lam):
    F = quadratic_forms(gs.Basis(L=L, K=K), lam)
    assert qcqp_blocks.applicable(F.P, F.C, F.A)
    out = qcqp_blocks.solve_large(F.P, F.C, F.A, 0.5, 1.0, qcqp.FEASIBILITY_TOL, qcqp.solve_qcqp,
                                  infeasible=None, boundary_tol=qcqp.BOUNDARY_TOL)
    assert out is not None                                              # certified by blocks
    P, C, A = (np.asarray(M) for M in (F.P, F.C, F.A))
    ref = qcqp._solve_dense(P, C, A, 0.5, 1.0, qcqp.FEASIBILITY_TOL, 1e-15, 200)
    assert out["value"] == pytest.approx(ref.value, rel=1e-12)
    assert out["upper_bound"] == pytest.approx(ref.upper_bound, rel=1e-12)
    assert out["upper_bound"] >= out["value"] and out["case"] == ref.case
    x = out["x"]
    assert float(x @ C @ x) == pytest.approx(0.5, rel=1e-13) and float(x @ A @ x) <= 1 + 1e-10
    # the certificate itself, checked densely: P - mu C - nu A <= 0
    top = sla.eigh(P - out["mu"] * C - out["nu"] * A, A, eigvals_only=True)[-1]
    assert top <= 1e-13 * abs(out["value"])


def test_block_route_falls_back_to_the_dense_route(monkeypatch):
    F = quadratic_forms(gs.Basis(L=32), 5.0)
    monkeypatch.setattr(qcqp_blocks, "MAX_STEPS", 1)                   # the search cannot end
    sol = qcqp.solve_qcqp(F.P, F.C, F.A, 0.5, 1.0)
    ref = qcqp._solve_dense(np.asarray(F.P), np.asarray(F.C), np.asarray(F.A), 0.5, 1.0,
                            qcqp.FEASIBILITY_TOL, 1e-15, 200)
    assert sol.value == pytest.approx(ref.value, rel=1e-14)           # (BLAS threads aside)
    assert sol.iterations == ref.iterations and sol.gap <= 1e-15


def test_optimize_and_search_through_blocks_equal_the_dense_forms(monkeypatch):
    """Blind search and optimize agree to round-off; the iterative strategies amplify the last
    bits (the ascent's stall test, the CEM's elites), so there the best gait is compared where
    the two searches end at one point (at L = 2, K = 2, lam = 37 both stop ~1e-7 below the
    optimum, at points that differ by that much)."""
    real = driver.quadratic_forms
    for basis, lam, converged in ((gs.Basis(), 5.0, True), (gs.Basis(L=3, K=2), 0.5, True),
                                  (gs.Basis(L=2, K=2), 37.0, False)):
        block = gs.optimize(basis, lam)
        blind = gs.random_search(basis, lam, 600, seed=1, strategy="blind")
        ascent = gs.random_search(basis, lam, 600, seed=1)
        monkeypatch.setattr(driver, "quadratic_forms", lambda *a, **k: dense_forms(real(*a, **k)))
        monkeypatch.setattr(gs.optimization.certified, "quadratic_forms",
                            lambda *a, **k: dense_forms(real(*a, **k)))
        dense = gs.optimize(basis, lam)
        blind_dense = gs.random_search(basis, lam, 600, seed=1, strategy="blind")
        ascent_dense = gs.random_search(basis, lam, 600, seed=1)
        monkeypatch.undo()
        assert dense.P2 == pytest.approx(block.P2, rel=1e-12)
        assert dense.upper_bound == pytest.approx(block.upper_bound, rel=1e-12)
        for key in ("P2", "C2", "amplitude"):
            assert np.allclose(blind_dense[key], blind[key], rtol=1e-12, atol=0)
        if converged:
            assert ascent_dense["P2"][0] == pytest.approx(ascent["P2"][0], rel=1e-12)


def test_feasible_map_by_blocks_equals_the_dense_map():
    F = quadratic_forms(gs.Basis(L=3, K=2), 0.05)          # small lambda: the map is needed
    X = np.random.default_rng(3).standard_normal((50, F.size))
    by_blocks = FeasibleMap(F.C, F.A)(X)
    dense = FeasibleMap(np.asarray(F.C), np.asarray(F.A))(X)
    assert np.allclose(by_blocks, dense, rtol=0, atol=1e-10 * np.abs(dense).max())


def test_block_route_converges_at_large_lambda():
    """At lam = 1e5 (C nearly singular along s = -u, the cost 1e-5 of its largest value) plain
    Krylov vectors stall; the block-diagonal Davidson correction converges, certified."""
    F = quadratic_forms(gs.Basis(L=40), 1e5)
    out = qcqp_blocks.solve_large(F.P, F.C, F.A, 0.5, 1.0, qcqp.FEASIBILITY_TOL, qcqp.solve_qcqp,
                                  infeasible=None, boundary_tol=qcqp.BOUNDARY_TOL)
    assert out is not None
    ref = qcqp._solve_dense(np.asarray(F.P), np.asarray(F.C), np.asarray(F.A), 0.5, 1.0,
                            qcqp.FEASIBILITY_TOL, 1e-15, 200)
    assert out["value"] == pytest.approx(ref.value, rel=1e-12)
    # delta (the round-off allowance of the certificate) is 1.6e-14 of |P_w|, and P2 is 2e-3 of
    # |P_w| here: the bound is looser than the dense route's by about 1e-11
    assert ref.value <= out["upper_bound"] <= ref.upper_bound * (1 + 3e-11)
