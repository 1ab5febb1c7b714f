"""The accuracy floor of the full model's mean velocity, and ``<V>`` reported against it."""
from __future__ import annotations

import numpy as np

from gaitsearch.diagnostics import EPS, at_floor

__all__ = ["mean_V_floor", "checked_mean_V"]


def mean_V_floor(sol) -> float:
    """The accuracy floor of ``sol.mean_V`` (absolute; ``sol`` a
    :class:`~gaitsearch.full_model.FullModelSolution`): the periodicity defect carried to
    V through the seam difference ``V = -(w_0 - w_{N-1}) / dc`` (a state error delta moves
    ``w = s + log r`` by at most ``delta / r`` at each of the two seam cells), averaged
    over the Nt values of the period as independent errors (divided by sqrt(Nt)), plus the
    round-off of that mean, ``64 eps sqrt(Nt) max |V|``.  A bound, not an estimate:
    measured on the travelling wave at eps = 0.1, ``<V> = -2.7e-13`` at lam = 1e12 against
    the true 1e-34 (eq. (27) times eps^2), under this floor (2.5e-10); at lam = 1e10 and 1e6
    ``|<V>|`` = 1e-17 and 8e-17 (true 1e-28, 9.8e-17) under 9e-15; at lam = 100 it is 7e-5
    of ``<V>`` at eps = 0.1 and 1e-8 at eps = 1e-3; at eps = 32 (lam = 0, 192 steps, 2536
    cells) 7% of ``<V>``, where the grid's error is 3e-4 of it."""
    Nt = len(sol.V)
    dc = float(sol.cells.dc[-1]) if sol.cells is not None else 1.0 / max(sol.grid[1], 1)
    seam = float(min(sol.rho[:, 0].min(), sol.rho[:, -1].min()))
    carried = 2.0 * sol.residual / (max(seam, 1e-300) * dc * np.sqrt(Nt))
    return carried + 64.0 * EPS * np.sqrt(Nt) * float(np.max(np.abs(sol.V)))


def checked_mean_V(sol, stacklevel=2) -> float:
    """``sol.mean_V``, or 0 with a :class:`~gaitsearch.diagnostics.DoubtfulResult` when it
    lies at or below :func:`mean_V_floor` (never the sign its round-off happened to have)."""
    value, _ = at_floor("<V>", sol.mean_V, mean_V_floor(sol), stacklevel=stacklevel,
                        why=f"full model at lam = {sol.lam:g}, eps = {sol.eps:g}")
    return value
