"""The result of the full-model optimiser (:func:`gaitsearch.full_model.optimize`): the
optimised gait with its constraints, its KKT certificate, its comparison with the weak
optimum rescaled to the same full-model cost and the work it took."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from gaitsearch.full_model.periodic import FullModelSolution


@dataclass(frozen=True)
class FullModelGait:
    """The result of :func:`~gaitsearch.full_model.optimize`.

    Attributes
    ----------
    control : Control or SegmentControl
        The optimised first-order control (the model is driven by ``eps`` times it).
    x : ndarray
        Its coordinates in the space (:class:`ControlSpace`).
    mean_V : float
        Its full-model ``<V>``.
    weak_mean_V : float or None
        The full model's ``<V>`` of the weak optimum (the start, unscaled) at the same eps.
    cost, amplitude : float
        The constraint values reached: ``C / eps**2`` (full model) and ``<f1**2 + u1**2>``.
    cost_error : float
        ``|C / eps**2 - cost|``, the cost constraint's violation.
    weak_cost : float or None
        ``C / eps**2`` of the weak optimum at this eps; with ``weak_mean_V`` None where it has
        no periodic state there (:mod:`gaitsearch.full_model.optimize`, Start).
    weak_mean_V_at_cost, weak_amplitude_at_cost : float or None
        The full model's ``<V>`` and the amplitude of the weak optimum rescaled (by one factor)
        to the same full-model cost: the comparison at equal cost (its amplitude may exceed
        the bound where the full model's cost is below the weak one); None where that rescaled
        gait has no periodic state (it leaves the density range, or Newton's method fails).
    weak_control : Control or SegmentControl
        The weak optimum (the start, unscaled).
    weak_P2 : float
        P2 (eq. (27)) of the weak optimum: P2*(lambda) for a SegmentBasis start.
    P2 : float
        The weak-theory P2 (eq. (27)) of the optimised control.
    kkt_residual : float
        ``|grad(-<V>) + mu grad C + nu grad A|_inf / |grad <V>|_inf`` at the result
        (:mod:`gaitsearch.full_model.optimize`), the multipliers ``mu`` (cost) and ``nu``
        (amplitude, >= 0 where active) by least squares; ``amplitude_active`` says whether
        the bound is.
    error_estimate : float or None
        The relative error estimate of ``mean_V`` and ``cost`` (the larger): that of the
        tol-driven solve started from the result (the check of
        :mod:`gaitsearch.full_model.optimize`, Grid), whose last level is the run's grid or
        coarser; None on a given ``grid``, where that check
        failed (``success`` False, ``message`` says why) or where the rescaled weak optimum is
        returned.
    lam, eps : float
    dimension : int
        Coordinates of the space.
    iterations, evaluations, curvature_solves, rejected : int
        SQP iterations, full-model solves at trial points, solves of the Hessian products
        (:meth:`gaitsearch.full_model.sqp.Problem.curvature`, one each), and trial points
        rejected (density, periodicity or solver failure), summed over the runs.
    rounds : int
        Runs (more than one where the optimum's density range asked for more steps, or the
        amplitude bound was released).
    seconds : float
        CPU seconds of the call.
    success : bool
    message : str
        Also says where a ``guess`` was not used, and why.
    started_from : str
        "weak" (the rescaled weak optimum) or "guess" (the rescaled ``guess`` of
        :func:`~gaitsearch.full_model.optimize`, where it was faster at the cost).
    guess_mean_V_at_cost : float or None
        The full model's ``<V>`` of the guess rescaled to the cost (on the run's grid where
        the run started from it; else from the rough rescaling, to
        :data:`gaitsearch.full_model.optimize.ROUGH_COST` in the
        cost and taken to the cost to first order); None without a guess or where it has
        no periodic state.
    solution : FullModelSolution
    """

    control: object
    x: np.ndarray
    mean_V: float
    weak_mean_V: Optional[float]
    cost: float
    amplitude: float
    cost_error: float
    weak_cost: Optional[float]
    weak_mean_V_at_cost: Optional[float]
    weak_amplitude_at_cost: Optional[float]
    weak_control: object
    weak_P2: float
    P2: float
    kkt_residual: float
    mu: float
    nu: float
    amplitude_active: bool
    error_estimate: Optional[float]
    lam: float
    eps: float
    dimension: int
    iterations: int
    evaluations: int
    curvature_solves: int
    rejected: int
    rounds: int
    seconds: float
    success: bool
    message: str
    started_from: str = "weak"
    guess_mean_V_at_cost: Optional[float] = None
    solution: Optional[FullModelSolution] = field(default=None, repr=False, compare=False)

    @property
    def gain(self) -> Optional[float]:
        """``mean_V / weak_mean_V_at_cost``: the gain over the weak optimum at equal cost
        (None where the rescaled weak optimum leaves the density range, and where it does not
        move forward, ``weak_mean_V_at_cost <= 0``: a ratio to it means nothing there)."""
        if self.weak_mean_V_at_cost is None or self.weak_mean_V_at_cost <= 0:
            return None
        return self.mean_V / self.weak_mean_V_at_cost
