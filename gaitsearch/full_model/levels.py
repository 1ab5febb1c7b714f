"""The resolution levels of the full model's periodic state (:func:`~gaitsearch.full_model.
periodic.periodic_state`): the degree and time points of each level, where the ladder starts
and how it steps, and the change between two levels that is its error estimate."""
from __future__ import annotations

import math

from gaitsearch.full_model.nodal_drive import harmonics

#: P_START and P_STEP, the ladder's first degree and its step per level: the cost of a level
#: against the levels a tolerance takes (tuned: see docs/tuning.md)
P_START = 4
P_STEP = 2
#: the levels converge slowly where a change falls by less than this factor from the one
#: before, and the change is above SLOW_FLOOR tol (:func:`converges_slowly`;
#: tuned: see docs/tuning.md)
SLOW_RATIO = 0.25
SLOW_FLOOR = 0.1


def level(ctrl, eps, j, refined=False):
    """``(Nt, p)`` of resolution level j: degree ``4 + 2 j``; time points for
    :func:`time_points` at that level."""
    return time_points(ctrl, eps, j, refined), P_START + P_STEP * j


def time_points(ctrl, eps, j, refined=False) -> int:
    """Nt (odd) at level j: ``K (5 a + 4 j b)`` points per period, a = max(1, 2 eps) and
    b = max(1, eps): more at large eps (the nonlinearity's harmonics), each level's increment
    growing more slowly than the base (on the control's elements the degree in y, not Nt,
    limits the accuracy at large eps); ``K (5 a + 8 j b)`` on ``refined`` elements, where
    the time resolution is the limit."""
    K = harmonics(ctrl)
    n = int(math.ceil(K * (5 * max(1.0, 2.0 * eps) + (8 if refined else 4) * j
                           * max(1.0, eps))))
    return n + 1 - n % 2


def first_level(tol) -> int:
    """The level to start from for a tolerance (its estimate compares it with the next)."""
    return max(0, int(math.ceil((math.log10(1.0 / tol) - 3.0) / 2.0)))


def next_level(j, start) -> int:
    """The level after j: j + 1, or one below the level a nearby ``start`` (a
    FullModelSolution) was returned at where that is higher.  Along an eps ladder at a large
    amplitude the levels between hardly ever agree to tol and cost more than the one the
    answer comes from; the first level, coarse, takes Newton across the change of amplitude
    at little cost, and a jump is never taken for agreement (the finer level is compared
    with the next one)."""
    j_start = (start.mesh.p - P_START) // P_STEP if start is not None and start.levels else 0
    return max(j + 1, j_start - 1)


def level_change(sol, prev) -> float:
    """The relative change of ``<V>`` and the cost (the larger) from level ``prev`` to ``sol``;
    a change of ``<V>`` within the two levels' accuracy floors (:attr:`~gaitsearch.full_model.
    periodic.FullModelSolution.mean_V_floor`: a ``<V>`` at round-off, e.g. the travelling wave
    at lam >= 1e6) counts as none (the floor is then its error, and :func:`~gaitsearch.
    full_model.periodic.mean_velocity` reports 0)."""
    dV = abs(sol.mean_V - prev.mean_V)
    if dV <= sol.mean_V_floor + prev.mean_V_floor:
        dV = 0.0
    return max(dV / max(abs(sol.mean_V), 1e-300),
               abs(sol.cost - prev.cost) / max(abs(sol.cost), 1e-300))


def converges_slowly(change, changes, tol) -> bool:
    """Whether the levels converge too slowly for their last change to be taken for the finer
    level's error: it fell by less than :data:`SLOW_RATIO` from the change before, and it is
    above ``SLOW_FLOOR tol``.  Measured on the control's elements where the density is steep:
    at lambda = 1e4, eps = 6.4 the changes fall from 2.9e-4 to 8.9e-5 (0.31) with the finer
    level's ``<V>`` 1.1e-4 off; at lambda = 1e6, eps = 2.65 they fall over eight levels to
    4e-5 with the cost 1.15e-4 off."""
    return bool(changes) and change > SLOW_RATIO * changes[-1] and change > SLOW_FLOOR * tol
