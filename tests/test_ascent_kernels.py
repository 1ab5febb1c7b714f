"""The compiled ascent (search.ascent_kernels: one start in one call, with the compiled QCQP)
against the same ascent written in Python (the slow reference: numpy products and the Python
QCQP solver, one evaluation per iterate)."""
import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.optimization import qcqp
from gaitsearch.search import driver, strategies


def python_ascent(forms, cost, amplitude, n_samples, evaluate, candidates, pool, probe, bar,
                  max_iter=200, rtol=1e-13, krylov=4):
    """strategies.ascent step by step in Python (the Python QCQP solver: SMALL_N = 0)."""
    P, C, A = forms.P, forms.C, forms.A
    A_cho = np.linalg.cholesky(A)
    Lt_inv = np.linalg.inv(A_cho.T)
    A_inv = Lt_inv @ Lt_inv.T
    n0 = int(min(max(n_samples // 10, 1), 2048, len(probe)))
    X = candidates(probe[:n0])
    X, vals = pool.add(X, evaluate(X))
    if not len(X):
        return
    for x in X[np.argsort(vals["P2"])[::-1]]:
        if evaluate.count >= n_samples:
            break
        prev, mu, nu = None, float(x @ P @ x) / cost, 0.0
        best, stall = -np.inf, 0
        for _ in range(max_iter):
            if evaluate.count + krylov + 1 > n_samples:
                break
            L = lambda v: P @ v - mu * (C @ v) - nu * (A @ v)  # noqa: E731
            d = A_inv @ L(x)
            vecs = [x, d] + ([x - prev] if prev is not None else [])
            for _ in range(krylov - 1):
                d = A_inv @ L(d)
                d /= max(np.abs(d).max(), 1e-300)
                vecs.append(d)
            evaluate.count += krylov
            Qw, R = np.linalg.qr(A_cho.T @ np.array(vecs).T)
            keep = np.abs(np.diag(R)) > 1e-12 * np.abs(np.diag(R)).max()
            Q = Lt_inv @ Qw[:, keep]
            sol = qcqp.solve_qcqp(Q.T @ P @ Q, Q.T @ C @ Q, Q.T @ A @ Q, cost, amplitude)
            prev, x = x, Q @ sol.x
            mu, nu = sol.mu, sol.nu
            pool.add(x[None, :], evaluate(x[None, :]))
            value = float(x @ P @ x)
            stall = stall + 1 if value <= best + rtol * max(abs(best), 1e-300) else 0
            best = max(best, value)
            if stall >= 2:
                break


def searches(monkeypatch, basis, lam, n):
    """(compiled, Python) default searches of ``basis`` at ``lam`` with n evaluations."""
    fast = gs.random_search(basis, lam, n, seed=2)
    with monkeypatch.context() as m:
        m.setattr(strategies, "ascent", python_ascent)
        m.setattr(driver, "ascent", python_ascent)
        m.setattr(qcqp, "SMALL_N", 0)
        ref = gs.random_search(basis, lam, n, seed=2)
    assert fast.attrs["n_evaluations"] == ref.attrs["n_evaluations"] == n
    assert fast.attrs["recheck_max_error"] < 1e-12
    return fast.P2.iloc[0], ref.P2.iloc[0]


@pytest.mark.parametrize("lam", [0.0, 37.0, 1e4])
def test_default_search_unchanged(monkeypatch, lam):
    """The default search of the ansatz (10,000 evaluations: converged): the same best P2 to
    the certified solves' round-off (relative 1e-12; measured at most 1.0e-15 at lam = 0, 1, 37, 1e4)."""
    fast, ref = searches(monkeypatch, gs.Basis(), lam, 10_000)
    assert fast == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("lam", [1.0])
def test_unconverged_search_within_its_convergence(monkeypatch, lam):
    """Basis(L=2, K=2) with 3,000 evaluations stops before the ascent has converged: the
    iterates of the two part at round-off and the budget cuts them at different points, so
    the best P2 differ by up to their distance to the certified optimum (the global maximum,
    gaitsearch.optimize), never more."""
    basis = gs.Basis(L=2, K=2)
    fast, ref = searches(monkeypatch, basis, lam, 3000)
    best = gs.optimize(basis, lam).P2
    assert max(fast, ref) <= best * (1 + 1e-12)
    assert abs(fast - ref) <= max(best - fast, best - ref) + 1e-12 * best
