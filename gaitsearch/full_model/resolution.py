"""The error of a full-model periodic state in time and in space, separately.

:func:`~gaitsearch.full_model.periodic.periodic_state` refines time and space together and
reports one ``error_estimate``, the change between its last two levels; a state on a given grid
(``grid=``, as the optimiser's) has none.  :func:`resolution_errors` measures the two parts of
a state's error apart: it solves the same problem again, started from the state itself, once on
a grid finer in t only (Nt about :data:`TIME_FACTOR` times) and once finer in y only (the degree
:data:`DEGREE_STEP` higher on the same elements), and reports the relative change of ``<V>``
and of the cost (the larger) in each.  Both discretisations converge exponentially, so a step
that large leaves the finer grid's error far below the state's: each change is that part of
the state's error (not a bound: a step the finer grid does not resolve better shows little).

Why apart: the two parts converge at different rates and one of them can dominate where the
other is resolved.  At large amplitude and a turnover of lambda ~ 1e3 the time error of a
tol = 1e-4 state dominates and changes sign from one Nt to the next, so that the change
between two close levels can fall below the finer level's own error
(``benchmarks/check_full_model_amplitude.py`` measures both against the independent
reference).
"""
from __future__ import annotations

from dataclasses import dataclass

from gaitsearch.checks import integer, positive_number
from gaitsearch.full_model.levels import level_change
from gaitsearch.full_model.periodic import periodic_state

#: the finer grid in t has about this many times the time points of the state's
TIME_FACTOR = 2.0
#: the finer grid in y has this much higher a degree on the same elements; TIME_FACTOR and
#: DEGREE_STEP trade the estimate's cost against its margin (tuned: see docs/tuning.md)
DEGREE_STEP = 4

__all__ = ["ResolutionErrors", "resolution_errors", "TIME_FACTOR", "DEGREE_STEP"]


@dataclass(frozen=True)
class ResolutionErrors:
    """The error of a periodic state in time and in space (:func:`resolution_errors`).

    Attributes
    ----------
    time, space : float
        Relative change of ``<V>`` and the cost (the larger) from the state to the solution on
        the grid finer in t only, and on the grid finer in y only.
    finer_in_time, finer_in_space : FullModelSolution
        Those two solutions.
    """

    time: float
    space: float
    finer_in_time: object
    finer_in_space: object

    @property
    def total(self) -> float:
        """``time + space``: the state's error where the two parts add."""
        return self.time + self.space

    @property
    def dominant(self) -> str:
        """``"time"`` or ``"space"``, the larger part."""
        return "time" if self.time >= self.space else "space"


def resolution_errors(sol, *, time_factor=TIME_FACTOR, degree_step=DEGREE_STEP,
                      **options) -> ResolutionErrors:
    """The error of the periodic state ``sol`` in time and in space, apart (module docstring).

    Parameters
    ----------
    sol : FullModelSolution
        A state from :func:`~gaitsearch.full_model.periodic.periodic_state` (tol-driven or on a
        given grid); its control, lambda and eps are solved again.
    time_factor : float > 1
        The grid finer in t has the odd Nt nearest ``time_factor`` times ``sol``'s (at least
        two more points).
    degree_step : int >= 1
        The grid finer in y has the degree ``sol.mesh.p + degree_step`` on ``sol``'s elements.
    **options
        Passed to both solves (``rho_floor``, ``rho_ceiling``, ``newton_tol``, ...).

    Returns
    -------
    ResolutionErrors

    Examples
    --------
    >>> import gaitsearch as gs
    >>> from gaitsearch import full_model
    >>> tw = gs.limits.travelling_wave()
    >>> sol = full_model.periodic_state(tw, 10.0, 1.0, grid=(5, 12))
    >>> err = full_model.resolution_errors(sol)
    >>> err.dominant, err.time > 100 * err.space
    ('time', True)
    """
    if getattr(sol, "control", None) is None:
        raise ValueError("resolution_errors needs a FullModelSolution that carries its control")
    time_factor = positive_number("time_factor", time_factor)
    if not time_factor > 1.0:
        raise ValueError(f"time_factor must be > 1, got {time_factor!r}")
    degree_step = integer("degree_step", degree_step, 1)
    Nt, mesh = sol.grid[0], sol.mesh
    fine_Nt = max(Nt + 2, int(round(time_factor * Nt)))
    fine_Nt += 1 - fine_Nt % 2
    ctrl, lam, eps = sol.control, sol.lam, sol.eps
    in_time = periodic_state(ctrl, lam, eps, grid=(fine_Nt, mesh), start=sol, **options)
    in_space = periodic_state(ctrl, lam, eps, grid=(Nt, mesh.with_degree(mesh.p + degree_step)),
                              start=sol, **options)
    return ResolutionErrors(time=level_change(in_time, sol), space=level_change(in_space, sol),
                            finer_in_time=in_time, finer_in_space=in_space)
