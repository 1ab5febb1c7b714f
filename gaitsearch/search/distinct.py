"""Distinct gaits of a search: one row per local optimum, up to the symmetries of the problem.

A search finds each optimum many times: every restart of the ascent that reaches it, its
images under the symmetries (a phase per harmonic, time shifts and the sign among them; more at
lam = 0: :func:`gaitsearch.controls.symmetry.symmetry_group`), and, before it
has converged, a cloud of nearby points.  That cloud is wide: the maximum is flat, P2 falls
only quadratically away from it and much more slowly along some directions than others, so
after 400 evaluations copies of one optimum lie 2% to 40% apart in coefficients within 0.5% of
each other in P2 (measured: Basis(L=1..3, K=1..2), lam = 1 and 5;
see docs/tuning.md).  No fixed threshold on
coefficients separates such copies from genuinely different optima that happen to be close.

The rule.  Candidates (best first) within ``rtol`` of an image of a better candidate are
merged at once, as :func:`gaitsearch.controls.symmetry.distinct_rows` does (distance:
:func:`gaitsearch.controls.symmetry.orbit_distance`).  Each remaining one is then *polished*: steps of the search's own ascent (:class:`gaitsearch.search.strategies.Climber`,
on the search's quadratic forms, feasible at every step, P2 never decreasing) until it comes
within ``rtol`` of an image of a point already attributed to a better distinct optimum (merged:
the same gait), or stalls, or has taken ``POLISH_STEPS`` steps (kept: a distinct optimum, or
one not shown to be the same).  The points attributed to an optimum are its candidates and
every point of the polish of each of them: an ascent path stays in one basin, so this is the
2% rule of the raw candidates carried along the paths.  For the same reason the candidates of
one ascent start (one label of the pool) are one optimum, and only the best of them is
polished; so the polish costs a few steps per start that reached the pool.  Only the ascent's
candidates are polished: those of ``"blind"`` and ``"cem"`` are samples, whose rows are the
best samples distinct up to the symmetries within ``rtol`` (polish one with
:func:`gaitsearch.optimize` or a local optimiser to find its optimum).  Copies of one optimum, however spread,
climb towards it and meet its attributed points after a few steps; distinct local maxima stay
apart (an ascent never leaves a maximum's basin for a lower one).  The kept row is the best
candidate of its optimum, with the values the search measured (the polish only decides which
candidates are one gait).  The forms products the polish spends are counted in
``attrs["n_polish_products"]``, apart from ``n_evaluations``.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.controls.symmetry import orbit_distance
from gaitsearch.search.strategies import Climber

__all__ = ["distinct_optima", "POLISH_STEPS"]

POLISH_STEPS = 100
"""Most ascent steps per candidate in the polish. Tuned: see docs/tuning.md."""


def distinct_optima(forms, cost, amplitude, X, labels, rtol, lam=None):
    """``(kept, n_products)``: positions of the rows of X (feasible candidates, best first)
    that are distinct optima by the rule of the module docstring, and the number of products
    with the forms spent on the polish.  Rows of one label lie on one ascent path: they are
    one optimum, and only the best of them (the first) is polished."""
    basis = forms.basis
    X = np.atleast_2d(np.asarray(X, dtype=float))
    labels = np.asarray(labels)
    climber = Climber(forms, cost, amplitude)
    kept, products, done = [], 0, set()
    seen = np.empty((0, basis.size))                 # points attributed to the kept optima

    def near_seen(x):
        if not len(seen):
            return False
        limit = rtol * np.maximum(np.linalg.norm(x), np.linalg.norm(seen, axis=1))
        return bool(np.any(orbit_distance(basis, x, seen, lam) <= limit))

    for i in range(len(X)):
        if labels[i] in done:
            continue
        done.add(labels[i])
        path = [X[labels == labels[i]]]
        merged = near_seen(X[i])
        state = climber.start(X[i])
        for _ in range(0 if merged else POLISH_STEPS):
            state = climber.step(state)
            products += climber.krylov
            path.append(state.x[None, :])
            merged = near_seen(state.x)
            if merged or state.stall >= 2:
                break
        if not merged:
            kept.append(i)
        seen = np.concatenate([seen] + path)
    return kept, products
