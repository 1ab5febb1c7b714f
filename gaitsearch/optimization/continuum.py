"""The continuum optimum: max P2 over every admissible control, by p-refinement on the segment.

:mod:`gaitsearch.weak.segment_forms` gives, for a mesh graded towards both edges and a degree
p, the exact quadratic forms of a subspace of the admissible controls (eq. (17), jumps of
u1 across the seam allowed); the certified QCQP solver (:func:`solve_qcqp`) gives its optimum.
Raising p on a fixed mesh nests the spaces, so the optima P2(p) increase to the continuum
optimum; on the geometric mesh they do so exponentially, ``d_p = P2(p) - P2(p-1) ~ r^p``.

Estimate: with the last two increments ``d_p``, ``d_{p-1}`` and ``r = d_p / d_{p-1}``, the tail is
``d_p r/(1 - r)``; the value returned is ``P2(p) + tail`` and the error estimate is
``max(d_p, 2 * tail)`` (more than the tail whenever r < 2/3).  It is accepted when it is below
``tol * P2`` and the last increments are positive and shrinking (0 < r < 2/3); an increment that
is negative beyond round-off means the forms are no longer accurate (see Limits) and raises.
When the increments reach the round-off floor (two in a row within twice :func:`round_off`,
after one above it) refinement stops there whatever tol asks: the estimate is then the floor,
``2 * round_off + max |last two increments|``, and ``at_floor`` is set (lam = 1e12: p = 9,
1.1e-4 relative, instead of running on to p = 11 for nothing).

lambda = 0 is not refined: there C2 <= amplitude/2 for every control, with equality only on the
l = 1 travelling modes (PAPER-NOTES item 9, the boundary case of the QCQP), so the feasible set
at C2 = 1/2, amplitude <= 1 is that of the Fourier basis L = 1 and the optimum is exactly
``1/(4 pi)`` (:func:`gaitsearch.optimize` on ``Basis(L=1)``).

Limits
------
P2 = int H R collects terms of size lam that cancel (the edge layer), so the forms carry
absolute round-off growing like eps * lam (:func:`round_off`); the estimate never goes below
twice that floor, and increments below it count as converged.  At lam = 1e12 the floor is
1e-2 on P2 = 207, i.e. 5e-5 relative: tol = 1e-4 is about the limit there, and lam above
``LAM_MAX = 1e12`` is refused.  The whitening keeps directions down to RCOND = 1e-13 of the
largest amplitude per unit coefficient: a larger cut loses directions the optimum needs (at
lam = 1e8 a cut at 1e-9 gave a non-monotone sequence 20.72, 15.02, ..., against 20.7208 with
1e-13), and elements far below |kappa|^-1/2 make such directions smaller still (a mesh graded
to 0.01 |kappa|^-1/2 lost a quarter of P2 at lam = 1e12), hence the default 0.3.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np

from gaitsearch.checks import integer, positive_number
from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.optimization.certified import Infeasible, optimize
from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.optimization.segment_optimum import (NotConverged, discrete_optimum, round_off,
                                                     estimate as _estimate)
from gaitsearch.weak.segment_forms import default_mesh
from gaitsearch.weak.segment_control import SegmentControl

__all__ = ["ContinuumGait", "NotConverged", "continuum_optimum", "discrete_optimum",
           "default_mesh", "round_off"]


LAM_MAX = 1e12
"""Largest lambda at which the p-sequence was checked to converge (module docstring, Limits)."""


@dataclass(frozen=True)
class ContinuumGait:
    """The continuum optimum at one lambda.

    Attributes
    ----------
    P2 : float
        Extrapolated optimum (eq. (27)).
    error_estimate : float
        Absolute error estimate on P2 (module docstring).
    control : SegmentControl
        The optimal control of the finest space.
    P2_discrete : float
        Certified optimum of the finest space (a lower bound on the continuum optimum).
    C2_mech, C2_chem, amplitude : float
        Of ``control`` (eqs. (23), (28)).
    lam, omega, cost, amplitude_bound : float
        The problem.
    upper_bound : float
        Dual bound of the finest space's QCQP (certifies ``P2_discrete`` in that space).
    sequence : list of (p, real dimension, P2)
        The refinement sequence.
    at_floor : bool
        True when refinement stopped because the increments reached the round-off floor
        (:func:`round_off`); ``error_estimate`` may then exceed ``tol * P2`` (it is what the
        floor allows, e.g. 1.1e-4 relative at lam = 1e12).
    """

    P2: float
    error_estimate: float
    control: SegmentControl
    P2_discrete: float
    C2_mech: float
    C2_chem: float
    amplitude: float
    lam: float
    omega: float
    cost: float
    amplitude_bound: float
    upper_bound: float
    sequence: list = field(default_factory=list)
    seconds: float = 0.0
    at_floor: bool = False

    @property
    def C2(self):
        return self.C2_mech + self.C2_chem


def continuum_optimum(lam, *, omega=OMEGA_PAPER, K=1, cost=0.5, amplitude=1.0, tol=1e-4,
                      p_start=4, p_max=14, dnodes=None) -> ContinuumGait:
    """The continuum optimum of P2 at ``C2 = cost``, ``amplitude <= amplitude`` (section IV),
    over all admissible controls with K harmonics of omega, to relative accuracy ``tol``.

    Refines the degree p on the graded mesh (:func:`default_mesh`, or the half-mesh ``dnodes``) from
    ``p_start`` until the error estimate (module docstring) is below ``tol * P2``.

    Raises
    ------
    Infeasible
        When no space up to ``p_max`` reaches the cost within the amplitude bound.
    NotConverged
        When p reaches ``p_max`` first, or the sequence stops increasing beyond round-off
        (the forms have lost their accuracy: module docstring, Limits).
    """
    lam = check_lam(lam)
    omega = positive_number("omega", omega)
    K = integer("K", K, 1)
    cost = positive_number("cost", cost)
    amplitude = positive_number("amplitude", amplitude)
    tol = positive_number("tol", tol)
    t0 = _time.perf_counter()
    if lam == 0:
        return _zero_lambda(omega, K, cost, amplitude, t0)
    if lam > LAM_MAX:
        raise NotConverged(f"lam = {lam:g} is above LAM_MAX = {LAM_MAX:g}: the round-off of the "
                           "segment forms (cancellation of O(lam) terms in int H R) exceeds "
                           "1e-4 of P2 there; no converged value can be given")
    dnodes = default_mesh(lam, omega) if dnodes is None else np.asarray(dnodes, dtype=float)
    seq, P = [], []
    for p in range(p_start, p_max + 1):
        try:
            sol, ctrl, vals = discrete_optimum(lam, dnodes, p, omega, K, cost, amplitude)
        except Infeasible:          # small lam: the cost is reached only near the l = 1 modes
            if p == p_max:
                raise
            continue
        seq.append((p, sol.x.size, sol.value))
        P.append(sol.value)
        if len(P) < 3:
            continue
        est = _estimate(np.diff(P), round_off(lam, P[-1]), lam, p, P)
        if est is None:
            continue
        tail, err, at_floor = est
        if err <= tol * abs(P[-1]) or at_floor:
            return ContinuumGait(
                P2=P[-1] + tail, error_estimate=err, control=ctrl, P2_discrete=P[-1],
                C2_mech=vals["C_mech"], C2_chem=vals["C_chem"], amplitude=vals["A"], lam=lam,
                omega=omega, cost=cost, amplitude_bound=amplitude, upper_bound=sol.upper_bound,
                sequence=seq, seconds=_time.perf_counter() - t0, at_floor=at_floor)
    raise NotConverged(f"lam = {lam:g}: no estimate below tol = {tol:g} by p = {p_max}; "
                       f"sequence {[f'{v:.10g}' for v in P]}")


def _zero_lambda(omega, K, cost, amplitude, t0):
    """lambda = 0 (module docstring): the Fourier L = 1 optimum is the continuum optimum."""
    g = optimize(Basis(L=1, K=K, omega=omega), 0.0, cost=cost, amplitude=amplitude)
    ctrl = SegmentControl.from_control(g.control, default_mesh(0.0, omega), 12)
    return ContinuumGait(
        P2=g.P2, error_estimate=abs(g.gap) + 1e-15, control=ctrl, P2_discrete=g.P2,
        C2_mech=g.C2_mech, C2_chem=g.C2_chem, amplitude=g.amplitude, lam=0.0, omega=omega,
        cost=cost, amplitude_bound=amplitude, upper_bound=g.upper_bound,
        sequence=[(1, g.basis.size, g.P2)], seconds=_time.perf_counter() - t0)
