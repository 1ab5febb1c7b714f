"""The accuracy floor of the full model's mean velocity, and ``<V>`` reported against it."""
from __future__ import annotations

import numpy as np

from gaitsearch.diagnostics import EPS, at_floor

__all__ = ["mean_V_floor", "checked_mean_V"]


def mean_V_floor(sol) -> float:
    """The accuracy floor of ``sol.mean_V`` (absolute; ``sol`` a
    :class:`~gaitsearch.full_model.FullModelSolution`): the round-off of the mean of the Nt
    velocities, ``64 eps sqrt(Nt) max |V|``, plus the largest residual of the returned state
    carried to V: a residual ``R`` (units of ``dv/dt``) leaves the density wrong by about
    ``R / max(lam, 1)`` (the turnover, or at slow turnover the diffusion across the body,
    relaxes it), which moves the seam slope that gives V (eq. (2)) by that over the narrowest
    element.  A bound, not an estimate: the travelling wave at eps = 0.1, whose ``<V> = eps^2
    P2`` falls from 3.3e-5 at lam = 100 to 1e-34 at lam = 1e12 (eq. (27)), has ``<V>`` above
    it (and correct to 1e-6) at lam <= 1e4 and within it at lam >= 1e6
    (``tests/test_doubtful.py``)."""
    Nt = len(sol.V)
    rounding = 64.0 * EPS * np.sqrt(Nt) * float(np.max(np.abs(sol.V)))
    carried = sol.residual / (max(sol.lam, 1.0) * float(np.min(sol.mesh.h)))
    return rounding + carried


def checked_mean_V(sol, stacklevel=2) -> float:
    """``sol.mean_V``, or 0 with a :class:`~gaitsearch.diagnostics.DoubtfulResult` when it
    lies at or below :func:`mean_V_floor` (never the sign its round-off happened to have)."""
    value, _ = at_floor("<V>", sol.mean_V, mean_V_floor(sol), stacklevel=stacklevel,
                        why=f"full model at lam = {sol.lam:g}, eps = {sol.eps:g}")
    return value
