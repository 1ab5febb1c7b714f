"""Search strategies over a basis (see :mod:`gaitsearch.search.driver` for the overview).

Each strategy spends a budget of ``n_samples`` evaluations through ``evaluate`` (the driver's
chunked evaluator, whose ``count`` it reads), maps raw directions onto the constraint set with
``candidates`` and offers what it evaluates to ``pool`` (the best feasible gaits, with
``best_x``); ``probe`` is the driver's first draw of the sampler, ``bar`` a progress bar.  Random
draws come from :mod:`gaitsearch.search.samplers` only.

* :func:`blind`: pure sampling;
* :func:`cem`: the cross-entropy method over directions, elites aligned by the symmetries
  (:func:`gaitsearch.controls.symmetry.align`);
* :func:`ascent`: random restarts, then Krylov-subspace ascent on the constraint set with small
  certified QCQP solves.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.controls import symmetry
from gaitsearch.kernel_cache import Entry
from gaitsearch.optimization import qcqp_kernels as QK
from gaitsearch.optimization.qcqp import FEASIBILITY_TOL, KERNEL_CONSTS, solve_qcqp
from gaitsearch.search import ascent_kernels
from gaitsearch.search.samplers import correlated_gaussian
from gaitsearch.weak.blockdiag import as_blocks

STRATEGIES = ("blind", "cem", "ascent")

COMPILED_ASCENT_MAX = 256
"""Bases up to this many coefficients run the ascent's starts compiled on dense forms; larger
ones keep the forms' block storage (dense copies would cost n^2 memory and n^3 time)."""

__all__ = ["STRATEGIES", "blind", "cem", "ascent", "cem_sizes"]


def blind(n_samples, evaluate, candidates, pool, probe, bar, draw, chunk):
    """Pure sampling: ``draw(m)`` rows at a time (the probe first), mapped and evaluated."""
    first = True
    while evaluate.count < n_samples:
        m = min(chunk, n_samples - evaluate.count)
        X = probe[:m] if first and m <= len(probe) else draw(m)
        first = False
        X = candidates(X)
        pool.add(X, evaluate(X))
        bar.update(m)


def cem(basis, rng, n_samples, evaluate, candidates, pool, probe, bar, smoothing=0.7):
    """Cross-entropy method over directions (see the module docstring).

    Population ``max(240, 20 n)`` (at most an eighth of the budget, but not below 240) and
    ``max(3 n, pop/10)`` elites (at most half the population), so that the fitted covariance
    has full rank: with fewer elites than dimensions it collapses onto a subspace and the
    method stalls (measured: 2-3% gaps on the ansatz at lambda = 5 to 10 with 6 elites,
    below 1e-4 with 24).
    """
    n = basis.size
    pop, n_elite = cem_sizes(n, n_samples)
    mean = np.zeros(n)
    cov_root = np.eye(n)
    X0 = probe
    while evaluate.count < n_samples:
        m = min(pop, n_samples - evaluate.count)
        if X0 is not None:
            Z = X0[:m]
            X0 = None
        else:
            Z = correlated_gaussian(rng, mean, cov_root, m)
        X = candidates(Z)
        vals = evaluate(X)
        X, vals = pool.add(X, vals)
        bar.update(m)
        if len(X) < n_elite:
            continue
        order = np.argsort(vals["P2"])[::-1][:n_elite]
        elite = symmetry.align(basis, X[order], pool.best_x)
        new_mean = elite.mean(axis=0)
        dev = elite - new_mean
        cov = dev.T @ dev / (len(elite) - 1)
        scale = np.trace(cov) / n
        cov += 1e-10 * max(scale, 1e-300) * np.eye(n)
        mean = smoothing * new_mean + (1 - smoothing) * mean
        prev = cov_root @ cov_root.T
        cov = smoothing * cov + (1 - smoothing) * prev
        w, V = np.linalg.eigh(cov)
        cov_root = V * np.sqrt(np.clip(w, 0, None))


def ascent(forms, cost, amplitude, n_samples, evaluate, candidates, pool, probe, bar,
           max_iter=200, rtol=1e-13, krylov=4):
    """Random restarts followed by subspace ascent on the constraint set.

    A tenth of the budget (at most 2048) goes to blind candidates on the feasible set.  From the
    best of them, in turn, each iteration replaces x by the certified optimum of the problem
    restricted to span{x, x - x_prev, d, M d, ..., M^(b-1) d}: d = A^-1 r with
    r = (P - mu C - nu A) x the residual of the optimality condition (multipliers of the last
    restricted solve) and M = A^-1 (P - mu C - nu A), a Krylov block of b = ``krylov``
    directions (a small QCQP solved exactly, as :func:`gaitsearch.optimization.qcqp.solve_qcqp`
    does).  So P2 never decreases and every iterate is feasible: LOBPCG's idea applied to the
    two-constraint problem.  Each iterate counts as one evaluation and is evaluated through the
    search's path; each product with the forms (a gradient-sized computation) counts as one
    evaluation too.  A start ends when P2 stalls (two iterations without relative gain above
    ``rtol``).  The iterations of a start run in one compiled call
    (:func:`gaitsearch.search.ascent_kernels.start`); its iterates are then evaluated together.
    """
    dense = forms.P.shape[0] <= COMPILED_ASCENT_MAX
    n0 = int(min(max(n_samples // 10, 1), 2048, len(probe)))
    X = candidates(probe[:n0])
    vals = evaluate(X)
    X, vals = pool.add(X, vals)
    bar.update(n0)
    if not len(X):
        return
    starts = X[np.argsort(vals["P2"])[::-1]]
    if dense:       # compiled starts (dense forms: small bases)
        P, C, A = (np.array(M, dtype=float, order="C") for M in (forms.P, forms.C, forms.A))
        A_cho = np.linalg.cholesky(A)                  # A = L L'
        Lt_inv = np.linalg.inv(A_cho.T)                # small and fixed: one inversion, then matvecs
        A_inv = Lt_inv @ Lt_inv.T
        for x in starts:
            if evaluate.count >= n_samples:
                break
            status, iterates, *restricted = _START.call(
                np.array(x, dtype=float), P, C, A, A_cho, Lt_inv, A_inv, float(cost),
                float(amplitude), int(n_samples - evaluate.count), int(krylov), int(max_iter),
                float(rtol), _QCQP_ARGS, KERNEL_CONSTS)
            evaluate.count += krylov * len(iterates)      # the products with the forms
            bar.update(krylov * len(iterates))
            if len(iterates):
                pool.add(iterates, evaluate(iterates))
                bar.update(len(iterates))
            if status != QK.OK:
                solve_qcqp(*restricted, cost, amplitude)   # raises the restricted solve's error
                raise RuntimeError(f"the restricted QCQP failed (status {status})")  # pragma: no cover
        return
    # block forms (large bases): the same iteration in numpy, without dense n x n matrices
    P, C, A = as_blocks(forms.P), as_blocks(forms.C), as_blocks(forms.A)
    R = A.cholesky_upper()                         # A = R'R, block by block
    R_inv = R.inv()                                # small blocks: one inversion, then matvecs
    precondition = lambda v: R_inv @ (R_inv.T @ v)  # noqa: E731
    for x in starts:
        if evaluate.count >= n_samples:
            break
        prev = None
        mu, nu = float(x @ P @ x) / cost, 0.0
        best, stall = -np.inf, 0
        for _ in range(max_iter):
            if evaluate.count + krylov + 1 > n_samples:
                break
            L = lambda v: P @ v - mu * (C @ v) - nu * (A @ v)  # noqa: E731
            d = precondition(L(x))
            vecs = [x, d] + ([x - prev] if prev is not None else [])
            for _ in range(krylov - 1):
                d = precondition(L(d))
                d /= max(np.abs(d).max(), 1e-300)
                vecs.append(d)
            evaluate.count += krylov                  # the products with the forms
            bar.update(krylov)
            Q = _a_orthonormal(np.array(vecs).T, R, R_inv)
            sol = solve_qcqp(Q.T @ P @ Q, Q.T @ C @ Q, Q.T @ A @ Q, cost, amplitude)
            prev, x = x, Q @ sol.x
            mu, nu = sol.mu, sol.nu
            pool.add(x[None, :], evaluate(x[None, :]))
            bar.update(1)
            value = float(x @ P @ x)     # the stall test uses the forms: solver noise would stop it
            stall = stall + 1 if value <= best + rtol * max(abs(best), 1e-300) else 0
            best = max(best, value)
            if stall >= 2:
                break


_START = Entry(ascent_kernels.start, "search ascent")
_QCQP_ARGS = (FEASIBILITY_TOL, 1e-15, 200)       # solve_qcqp's defaults


def _a_orthonormal(V, R, R_inv):
    """Columns of V orthonormalised in the A inner product; near-dependent ones dropped."""
    W = R @ V                             # A = R'R, so <u, v>_A = (Ru).(Rv)
    Qw, T = np.linalg.qr(W)
    keep = np.abs(np.diag(T)) > 1e-12 * np.abs(np.diag(T)).max()
    return R_inv @ Qw[:, keep]


def cem_sizes(n, n_samples):
    """(population, elites) of the cross-entropy method for n coefficients."""
    pop = int(max(240, min(20 * n, n_samples // 8)))
    return pop, int(min(max(3 * n, pop // 10), pop // 2))
