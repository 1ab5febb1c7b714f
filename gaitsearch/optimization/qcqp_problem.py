"""The QCQP of the gait problem, its answer and its checks: the tolerances of the solve,
:class:`Infeasible`, :class:`QCQPSolution` and the validation of the matrices (the solver:
:mod:`gaitsearch.optimization.qcqp`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Infeasible", "QCQPSolution", "FEASIBILITY_TOL"]

FEASIBILITY_TOL = 1e-10
"""Relative tolerance on the amplitude bound when deciding feasibility (amplitude <= 1 + 1e-10)."""


BOUNDARY_TOL = 1e-12
"""The normalised cost c counts as the boundary case (feasible set = top eigenspace of C) when
``c >= 1 - BOUNDARY_TOL``; likewise ``|y|^2 > 1 - BOUNDARY_TOL`` counts as the amplitude active."""


CLUSTER_TOL = 1e-8
"""Eigenvalues of the normalised C within this of its top one form its top eigenspace."""


FLAT_SUBGRADIENT = 1e-13
"""In the boundary case a subgradient below this ends the bracketing to the left."""


SAFEGUARD = 0.05
"""A secant or Newton step closer than this fraction of the bracket to its ends is replaced by
bisection."""


MAX_STEP = 1e30
"""Largest step in the multiplier while bracketing (beyond it the multiplier is unbounded)."""


class Infeasible(ValueError):
    """No control of the basis reaches ``C2 = cost`` with ``amplitude <= amplitude bound``.

    A ValueError; raised by :func:`solve_qcqp`, :func:`gaitsearch.optimize` and
    :class:`gaitsearch.search.feasible.FeasibleMap` (the one class of the package for it).

    Attributes
    ----------
    cost : float or None
        The cost asked for.
    max_cost : float or None
        The largest C2 any control of the basis reaches at the amplitude bound,
        ``amplitude * lambda_max(C, A)``.
    """

    def __init__(self, message, cost=None, max_cost=None):
        super().__init__(message)
        self.cost = cost
        self.max_cost = max_cost


@dataclass(frozen=True)
class QCQPSolution:
    """Certified solution of ``max x'Px  s.t.  x'Cx = cost, x'Ax <= amplitude``.

    Attributes
    ----------
    x : ndarray
        An optimal point, with ``x'Cx = cost`` to round-off.
    value : float
        ``x'Px``.
    upper_bound : float
        ``mu * cost + nu * amplitude_used``: since ``P - mu C - nu A`` is negative
        semidefinite and ``nu >= 0``, no feasible point exceeds it.
    mu, nu : float
        The dual multipliers of the cost and of the amplitude constraint.
    amplitude_used : float
        The amplitude bound the problem was solved with: ``amplitude``, or up to
        ``amplitude * (1 + tol)`` when feasibility needed the tolerance.
    amplitude_active : bool
        Whether the optimum needs the full amplitude (nu > 0).
    case : str
        "amplitude active", "amplitude inactive" or "boundary" (feasible set equal to its
        boundary: the top eigenspace of C).
    iterations : int
        Eigenvalue problems solved in the search for mu.
    """

    x: np.ndarray
    value: float
    upper_bound: float
    mu: float
    nu: float
    amplitude_used: float
    amplitude_active: bool
    case: str
    iterations: int

    @property
    def gap(self) -> float:
        """``upper_bound - value`` (>= 0 up to round-off)."""
        return self.upper_bound - self.value


_BAND = 256     # rows per band of _asymmetry: bounds its temporaries at _BAND x n


def _asymmetry(M):
    """``max |M - M'|`` in bands of rows (temporaries of _BAND x n only)."""
    asym = 0.0
    for r0 in range(0, M.shape[0], _BAND):
        d = M[r0:r0 + _BAND] - M[:, r0:r0 + _BAND].T
        asym = max(asym, float(np.abs(d).max(initial=0.0)))
    return asym


def _check_matrix(name, M, n=None):
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or (n is not None and M.shape[0] != n):
        want = f"({n}, {n})" if n else "square"
        raise ValueError(f"{name} must be a {want} matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} contains NaN or infinite entries")
    scale = max(float(M.max()), -float(M.min()), np.finfo(float).tiny)   # no n x n temporary
    asym = _asymmetry(M)
    if asym > 1e-10 * scale:
        raise ValueError(f"{name} must be symmetric")
    if asym == 0.0:           # exactly symmetric (the forms are): (M + M')/2 is M itself
        return M
    return 0.5 * (M + M.T)


def _infeasible(kappa, cost, amplitude):
    """The Infeasible error when the largest C2 at the amplitude bound is ``kappa amplitude``."""
    max_cost = max(kappa, 0.0) * amplitude
    return Infeasible(f"no control reaches C2 = {cost:g} with amplitude <= {amplitude:g}: the "
                      f"largest C2 at that amplitude is {max_cost:.6g}", cost=cost,
                      max_cost=max_cost)
