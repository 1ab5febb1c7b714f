"""The compiled small-n QCQP solver (optimization.qcqp_kernels, dispatched by solve_qcqp for
n <= SMALL_N) against the Python solver (the same steps in numpy, forced by SMALL_N = 0) on
several hundred random problems, degenerate ones included."""
import numpy as np
import pytest

from gaitsearch.optimization import qcqp

from gaitsearch.linalg import small_eigh
from gaitsearch.optimization.qcqp import Infeasible, solve_qcqp


def dense(*args, **kw):
    """solve_qcqp through the Python (dense) solver."""
    old, qcqp.SMALL_N = qcqp.SMALL_N, 0
    try:
        return solve_qcqp(*args, **kw)
    finally:
        qcqp.SMALL_N = old


def problems(count, seed=0):
    """(P, C, A, cost, amplitude): n = 1..16, of eight kinds: generic; C positive definite; C a
    multiple of A (the feasible set is its boundary); 2 x 2 blocks proportional to the identity
    (every eigenspace at least two-dimensional, as the time-shift symmetry makes them); P = 0;
    P = C (the objective constant on the cost sphere); C of rank one; and the cost at its
    largest feasible value (the boundary case)."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        n, kind = int(rng.integers(1, 17)), i % 8
        B = rng.standard_normal((n, n))
        A = B @ B.T + 0.1 * np.eye(n)
        P, C = (M + M.T for M in rng.standard_normal((2, n, n)))
        if kind == 1:
            C = C @ C.T
        elif kind == 2:
            C = 0.7 * A
        elif kind == 3:
            P, C, A = (np.kron(np.diag(d), np.eye(2))[:n, :n]
                       for d in (rng.standard_normal(n), rng.standard_normal(n),
                                 0.5 + rng.random(n)))
        elif kind == 4:
            P = np.zeros((n, n))
        elif kind == 5:
            P = C.copy()
        elif kind == 6:
            u = rng.standard_normal(n)
            C = np.outer(u, u)
        Rinv = np.linalg.inv(np.linalg.cholesky(A))
        kappa = np.linalg.eigvalsh(Rinv @ C @ Rinv.T)[-1]
        if kappa <= 0:
            continue
        amplitude = float(rng.uniform(0.5, 2.0))
        frac = 1.0 if kind == 7 else float(rng.uniform(0.01, 1.0))
        yield P, C, A, frac * kappa * amplitude, amplitude


def test_same_optimum_and_certificate():
    """Both solvers certify their answers: each value lies in [opt - gap, opt] and each bound
    in [opt, opt + gap], so the two values (and the two bounds) differ by at most the larger
    gap, plus round-off (1e-12 of the scale of P; measured 2e-13).  The compiled gap is as
    tight as the Python one (within 1.5 times, or round-off), its multipliers form a valid
    certificate (nu >= 0, P - mu C - nu A negative semidefinite to round-off) and give its
    bound, and the case agrees unless the amplitude bound is weakly active (nu = 0 to
    round-off: the optima include points inside and on the bound)."""
    n_solved = 0
    for P, C, A, cost, amplitude in problems(320):
        s, d = solve_qcqp(P, C, A, cost, amplitude), dense(P, C, A, cost, amplitude)
        scale = max(abs(d.upper_bound), np.abs(np.linalg.eigvalsh(P)).max() * amplitude, 1e-300)
        slack = max(s.gap, d.gap, 0.0) + 1e-12 * scale
        assert abs(s.value - d.value) <= slack and abs(s.upper_bound - d.upper_bound) <= slack
        assert s.gap <= 1.5 * max(d.gap, 1e-12 * scale)
        assert s.amplitude_used == pytest.approx(d.amplitude_used, rel=1e-14)
        assert s.nu >= 0
        # mu and nu are large and cancel in the boundary case: the bound to that round-off
        cancel = 1e-12 * (scale + abs(s.mu) * cost + s.nu * amplitude)
        assert abs(s.mu * cost + s.nu * s.amplitude_used - s.upper_bound) <= cancel
        assert np.linalg.eigvalsh(P - s.mu * C - s.nu * A).max() <= 1e-6 * max(scale, cancel)
        assert s.x @ C @ s.x == pytest.approx(cost, rel=1e-12)
        assert s.x @ A @ s.x <= s.amplitude_used * (1 + 1e-9)
        # nu = 0 to round-off: optima both inside and on the amplitude bound, either is right
        weakly_active = max(s.nu, d.nu) <= 1e-12 * scale / amplitude
        assert s.case == d.case or weakly_active
        n_solved += 1
    assert n_solved > 300


def test_errors_as_the_python_solver():
    P, C, A, cost, amplitude = next(problems(1, seed=3))
    n = P.shape[0]
    cases = [(P, C, A, 1e6 * cost, amplitude),                 # infeasible
             (P + np.triu(np.ones((n, n)), 1), C, A, cost, amplitude),  # P not symmetric
             (P, C, -A, cost, amplitude),                       # A not positive definite
             (P, np.where(np.eye(n) > 0, np.nan, C), A, cost, amplitude),
             (P, C, A, -1.0, amplitude)]
    for args in cases:
        with pytest.raises(ValueError) as small:
            solve_qcqp(*args)
        with pytest.raises(ValueError) as python:
            dense(*args)
        assert type(small.value) is type(python.value)
        assert str(small.value) == str(python.value)
    with pytest.raises(Infeasible):
        solve_qcqp(*cases[0])


def test_small_eigh_against_lapack():
    """optimization.small_eigh (tred2 + implicit QL) against np.linalg.eigh: eigenvalues to
    1e-14 of the largest entry (both backward stable: a few ulps times n), V orthogonal and
    V diag(w) V' = M to the same level, on random, identity, zero, rank-one-plus-diagonal and
    2 x 2-block-degenerate matrices of n = 1..16."""
    rng = np.random.default_rng(7)
    for n in range(1, 17):
        u = rng.standard_normal(n)
        B = rng.standard_normal((n, n))
        for M in (B + B.T, 3.0 * np.eye(n), np.zeros((n, n)),
                  1e-8 * np.outer(u, u) + np.diag(rng.integers(0, 2, n).astype(float)),
                  np.kron(np.diag(rng.standard_normal(n)), np.eye(2))[:n, :n]):
            w, V = small_eigh.eigh(M)
            s = max(np.abs(M).max(), 1e-300)
            assert np.all(np.diff(w) >= 0)
            assert np.abs(w - np.linalg.eigvalsh(M)).max() <= 1e-14 * s
            assert np.abs(V.T @ V - np.eye(n)).max() <= 1e-14
            assert np.abs(V @ np.diag(w) @ V.T - M).max() <= 1e-14 * s
