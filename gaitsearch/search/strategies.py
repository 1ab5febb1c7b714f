"""Search strategies over a basis (see :mod:`gaitsearch.search.driver` for the overview).

Each strategy spends a budget of ``n_samples`` evaluations through ``evaluate`` (the driver's
chunked evaluator, whose ``count`` it reads), maps raw directions onto the constraint set with
``candidates`` and offers what it evaluates to ``pool`` (the best feasible gaits, with
``best_x``; rows may carry labels, ``pool.added_labels`` those of the rows just kept); ``probe`` is the driver's first draw of the sampler, ``bar`` a progress bar.  Random
draws come from :mod:`gaitsearch.controls.samplers` only.

* :func:`blind`: pure sampling;
* :func:`cem`: the cross-entropy method over directions, elites aligned by the symmetries
  (:func:`gaitsearch.controls.symmetry.align`);
* :func:`ascent`: random restarts, then Krylov-subspace ascent on the constraint set with small
  certified QCQP solves.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from gaitsearch.controls import symmetry
from gaitsearch.kernel_cache import Entry
from gaitsearch.optimization import qcqp_kernels as QK
from gaitsearch.optimization.qcqp import FEASIBILITY_TOL, KERNEL_CONSTS, solve_qcqp
from gaitsearch.search import ascent_kernels
from gaitsearch.controls.samplers import correlated_gaussian
from gaitsearch.linalg.blockdiag import as_blocks

STRATEGIES = ("blind", "cem", "ascent")

COMPILED_ASCENT_MAX = 256
"""Bases up to this many coefficients run the ascent's starts compiled on dense forms
(:mod:`gaitsearch.search.ascent_kernels`); larger ones run :class:`Climber` on the forms' block
storage (dense copies would cost n^2 memory and n^3 time).  Both stay: the compiled starts are
2.5 to 3.9 times faster up to 96 coefficients, and as fast as Climber at 256
(``benchmarks/bench_compiled_small.py``); Climber also polishes every search's candidates
(:mod:`gaitsearch.search.distinct`).  tests/test_fast_routes.py holds the two against each
other."""

__all__ = ["STRATEGIES", "blind", "cem", "ascent", "Climber", "cem_sizes"]


def blind(n_samples, evaluate, candidates, pool, probe, bar, draw, chunk):
    """Pure sampling, ``chunk`` rows at a time, mapped and evaluated: the probe's rows when it
    holds the whole budget, else ``draw(m)`` rows (so the samples do not depend on ``chunk``
    for the Gaussian samplers, whose draws are the same numbers in any pieces)."""
    from_probe, done = n_samples <= len(probe), 0
    while evaluate.count < n_samples:
        m = min(chunk, n_samples - evaluate.count)
        X = probe[done:done + m] if from_probe else draw(m)
        done += m
        X = candidates(X)
        pool.add(X, evaluate(X))
        bar.update(m)


def cem(basis, rng, n_samples, evaluate, candidates, pool, probe, bar, smoothing=0.7):
    """Cross-entropy method over directions (see the module docstring).

    Population ``max(240, 20 n)`` (at most an eighth of the budget, but not below 240) and
    ``max(3 n, pop/10)`` elites (at most half the population), so that the fitted covariance
    has full rank: with fewer elites than dimensions it collapses onto a subspace and the
    method stalls (measured: 2-3% gaps on the ansatz at lambda = 5 to 10 with 6 elites,
    below 1e-4 with 24).  Tuned: see docs/tuning.md.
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
    best of them, in turn, each iteration is a step of :class:`Climber`.  So P2 never decreases
    and every iterate is feasible: LOBPCG's idea applied to the two-constraint problem.  Each
    iterate counts as one evaluation and is evaluated through the search's path; each product
    with the forms (a gradient-sized computation) counts as one evaluation too.  A start ends
    when P2 stalls (two iterations without relative gain above ``rtol``).  The iterates of a
    start enter the pool with the start's label (one ascent path: one optimum, for
    :mod:`gaitsearch.search.distinct`).  Up to COMPILED_ASCENT_MAX coefficients the iterations
    of a start run in one compiled call (:func:`gaitsearch.search.ascent_kernels.start`, the
    same steps as :class:`Climber`), its iterates then evaluated together.
    """
    n0 = int(min(max(n_samples // 10, 1), 2048, len(probe)))
    X = candidates(probe[:n0])
    vals = evaluate(X)
    X, vals = pool.add(X, vals)
    labels = pool.added_labels
    bar.update(n0)
    if not len(X):
        return
    order = np.argsort(vals["P2"])[::-1]
    args = (cost, amplitude, n_samples, evaluate, pool, bar, max_iter, rtol, krylov)
    if forms.P.shape[0] <= COMPILED_ASCENT_MAX:
        _compiled_starts(forms, X[order], labels[order], *args)
    else:
        _climber_starts(Climber(forms, cost, amplitude, krylov), X[order], labels[order], *args)


def _compiled_starts(forms, starts, labels, cost, amplitude, n_samples, evaluate, pool, bar,
                     max_iter, rtol, krylov):
    """:func:`ascent`'s starts, each in one compiled call on dense copies of the forms."""
    P, C, A = (np.array(M, dtype=float, order="C") for M in (forms.P, forms.C, forms.A))
    A_cho = np.linalg.cholesky(A)                  # A = L L'
    Lt_inv = np.linalg.inv(A_cho.T)                # small and fixed: one inversion, then matvecs
    A_inv = Lt_inv @ Lt_inv.T
    for x, label in zip(starts, labels):
        if evaluate.count >= n_samples:
            break
        status, iterates, *restricted = _START.call(
            np.array(x, dtype=float), P, C, A, A_cho, Lt_inv, A_inv, float(cost),
            float(amplitude), int(n_samples - evaluate.count), int(krylov), int(max_iter),
            float(rtol), _QCQP_ARGS, KERNEL_CONSTS)
        evaluate.count += krylov * len(iterates)      # the products with the forms
        bar.update(krylov * len(iterates))
        if len(iterates):                              # the start's iterates carry its label
            pool.add(iterates, evaluate(iterates), np.repeat(label, len(iterates)))
            bar.update(len(iterates))
        if status != QK.OK:
            solve_qcqp(*restricted, cost, amplitude)   # raises the restricted solve's error
            raise RuntimeError(f"the restricted QCQP failed (status {status})")  # pragma: no cover


def _climber_starts(climb, starts, labels, cost, amplitude, n_samples, evaluate, pool, bar,
                    max_iter, rtol, krylov):
    """:func:`ascent`'s starts by :class:`Climber` steps (block forms, no dense copies)."""
    for x, label in zip(starts, labels):
        if evaluate.count >= n_samples:
            break
        state = climb.start(x)
        for _ in range(max_iter):
            if evaluate.count + krylov + 1 > n_samples:
                break
            state = climb.step(state, rtol)
            evaluate.count += krylov                  # the products with the forms
            bar.update(krylov)
            x = state.x
            pool.add(x[None, :], evaluate(x[None, :]), np.atleast_1d(label))
            bar.update(1)
            if state.stall >= 2:
                break


_START = Entry(ascent_kernels.start, "search ascent")
_QCQP_ARGS = (FEASIBILITY_TOL, 1e-15, 200)       # solve_qcqp's defaults


class Climber:
    """One ascent step on the constraint set ``C2 = cost``, ``amplitude <= amplitude``.

    The step replaces x by the certified optimum of the problem restricted to
    span{x, x - x_prev, d, M d, ..., M^(b-1) d}: d = A^-1 r with r = (P - mu C - nu A) x the
    residual of the optimality condition (multipliers of the last restricted solve) and
    M = A^-1 (P - mu C - nu A), a Krylov block of b = ``krylov`` directions (a small QCQP
    solved exactly by :func:`gaitsearch.optimization.qcqp.solve_qcqp`).  P2 never decreases.
    The forms stay in their block storage (A = R'R block by block).  Used by :func:`ascent`
    above :data:`COMPILED_ASCENT_MAX` coefficients (below it the same steps run compiled,
    :mod:`gaitsearch.search.ascent_kernels`) and by the polish of
    :mod:`gaitsearch.search.distinct`.
    """

    def __init__(self, forms, cost, amplitude, krylov=4):
        self.P, self.C, self.A = as_blocks(forms.P), as_blocks(forms.C), as_blocks(forms.A)
        self.cost, self.amplitude, self.krylov = cost, amplitude, krylov
        self.R = self.A.cholesky_upper()           # A = R'R, block by block
        self.R_inv = self.R.inv()                  # small blocks: one inversion, then matvecs

    def _precondition(self, v):
        return self.R_inv @ (self.R_inv.T @ v)

    def start(self, x):
        """The state at x."""
        return _State(x, None, float(x @ self.P @ x) / self.cost, 0.0, -np.inf, 0)

    def step(self, st, rtol=1e-13):
        """The next state (``krylov`` products with the forms and one small QCQP); its
        ``stall`` counts the steps in a row that raised P2 by at most ``rtol`` (relative)."""
        P, C, A = self.P, self.C, self.A
        x, prev, mu, nu = st.x, st.prev, st.mu, st.nu
        L = lambda v: P @ v - mu * (C @ v) - nu * (A @ v)  # noqa: E731
        d = self._precondition(L(x))
        vecs = [x, d] + ([x - prev] if prev is not None else [])
        for _ in range(self.krylov - 1):
            d = self._precondition(L(d))
            d /= max(np.abs(d).max(), 1e-300)
            vecs.append(d)
        Q = _a_orthonormal(np.array(vecs).T, self.R, self.R_inv)
        sol = solve_qcqp(Q.T @ P @ Q, Q.T @ C @ Q, Q.T @ A @ Q, self.cost, self.amplitude)
        new = Q @ sol.x
        value = float(new @ P @ new)   # the stall test uses the forms: solver noise would stop it
        stall = st.stall + 1 if value <= st.best + rtol * max(abs(st.best), 1e-300) else 0
        return _State(new, x, sol.mu, sol.nu, max(st.best, value), stall)


@dataclass(frozen=True)
class _State:
    """The ascent's state: iterate, previous iterate, multipliers, best P2, stall count."""
    x: np.ndarray
    prev: Optional[np.ndarray]
    mu: float
    nu: float
    best: float
    stall: int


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
