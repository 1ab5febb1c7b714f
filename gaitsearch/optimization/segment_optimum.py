"""Certified optima of the segment spaces, and the p-refinement estimate of their distance to the
continuum optimum.

:func:`space_optimum` solves the QCQP of section IV (eqs. (23), (27), (28)) on the forms of a
:class:`~gaitsearch.weak.segment_basis.SegmentBasis` at one lambda with the certified solver
(:func:`~gaitsearch.optimization.qcqp.solve_qcqp`): the exact optimum over that subspace of the
admissible controls, a lower bound on the continuum optimum.  On a fixed mesh the spaces of
degree p nest, so ``P2(p)`` increases with p; :func:`estimate` turns the last increments into an
error estimate (:mod:`gaitsearch.optimization.continuum`, Estimate), and :func:`sequence_estimate`
applies it to the spaces p - 2, p - 1, p of a basis: the ``error_estimate`` of
:func:`gaitsearch.optimize` on a SegmentBasis.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.controls.basis import OMEGA_PAPER
from gaitsearch.optimization.qcqp import FEASIBILITY_TOL, Infeasible, solve_qcqp
from gaitsearch.threads import single_threaded_blas
from gaitsearch.weak.segment_basis import P_MIN, SegmentBasis

__all__ = ["NotConverged", "UnresolvedMesh", "round_off", "estimate", "space_optimum",
           "sequence_estimate", "discrete_optimum"]


class NotConverged(RuntimeError):
    """The refinement did not reach the requested tolerance (the message says why)."""


class UnresolvedMesh(NotConverged, ValueError):
    """A segment basis whose error estimate at the requested lambda is above the requested
    tolerance (bad input: a mesh or degree too coarse for that lambda)."""


def round_off(lam, value):
    """Round-off floor of the discrete optima (absolute): ``1e-12 |P2| + 1e-14 lam``.

    P2 = int H R collects terms of size lam that cancel (edge layer), so the forms carry
    absolute errors growing like eps * lam; measured spread of P2(p) once converged: below 1e-5
    at lam = 1e10, about 1e-2 at lam = 1e12 (P2 = 207)."""
    return 1e-12 * abs(value) + 1e-14 * lam


def estimate(d, noise, lam, p, P):
    """``(tail, error, at_floor)`` from the increments ``d`` of the p-sequence ``P`` (ending at
    degree p), or None when the sequence does not yet allow an estimate
    (:mod:`gaitsearch.optimization.continuum`, Estimate).

    At the floor: the last two increments both within ``2 noise`` after an earlier increment above
    it (the sequence was seen to converge into the round-off band; two in-band increments
    alone are not enough: at lam = 1e12 p = 4, 5, 6 lie in the band and p = 7 is 0.035 higher).
    The error is then ``2 noise + max |last two increments|`` and refinement stops: further
    degrees only move P2 within the band.  NotConverged when the sequence decreases beyond
    round-off (nested spaces: the forms lost accuracy)."""
    d1, d2 = d[-2], d[-1]
    if d2 < -2 * noise:
        raise NotConverged(
            f"lam = {lam:g}: P2(p) decreased from p = {p - 1} to {p} by {-d2:.3g} (nested "
            f"spaces: the forms lost accuracy); sequence {[f'{v:.10g}' for v in P]}")
    in_band = np.abs(d) <= 2 * noise
    if in_band[-1] and in_band[-2] and not in_band[:-2].all():
        return 0.0, 2 * noise + max(abs(d1), abs(d2)), True
    if in_band[-1]:     # needs an earlier increment above the band (lam = 1e12, p = 6: no)
        return (0.0, 2 * noise + abs(d2), False) if not in_band[:-1].all() else None
    r = d2 / d1 if d1 > noise else 0.0
    if 0 < r < 2.0 / 3.0:
        tail = d2 * r / (1 - r)
        return tail, max(d2, 2 * tail, 2 * noise), False
    return None


@single_threaded_blas
def space_optimum(basis: SegmentBasis, lam, cost=0.5, amplitude=1.0, tol=FEASIBILITY_TOL):
    """``(QCQPSolution, SegmentControl, values, forms)``: the certified optimum of the space of
    ``basis`` at ``lam``; values are ``dict(P, C_mech, C_chem, A)`` of the forms at the optimum.

    Raises Infeasible when no control of the space reaches the cost within the bound."""
    F = basis.forms(lam)
    sol = solve_qcqp(F.P, F.C, F.A, cost, amplitude, tol=tol)
    x = sol.x
    vals = {"P": float(x @ F.P @ x), "C_mech": float(x @ F.C_mech @ x),
            "C_chem": float(x @ F.C_chem @ x), "A": float(x @ F.A @ x)}
    return sol, basis.control(lam, x), vals, F


def sequence_estimate(basis: SegmentBasis, lam, P2, cost=0.5, amplitude=1.0):
    """``(error_estimate, sequence)``: the estimate of ``P2* - P2`` for the optimum ``P2`` of
    the space of ``basis`` at ``lam`` (absolute; :func:`estimate` on the optima of the degrees
    p - 2, p - 1, p on the same mesh), and the sequence ``[(p, P2)]``.  ``inf`` when the
    sequence allows no estimate (p - 2 below the smallest degree, an infeasible coarser space,
    or increments that are not yet geometric: the space does not resolve lambda)."""
    p = basis.p
    seq = []
    for q in (p - 2, p - 1):
        if q < P_MIN:
            continue
        try:
            seq.append((q, space_optimum(basis.with_p(q), lam, cost, amplitude)[0].value))
        except Infeasible:
            pass
    seq.append((p, P2))
    if len(seq) < 3:
        return float("inf"), seq
    P = [v for _, v in seq]
    est = estimate(np.diff(P), round_off(lam, P[-1]), lam, p, P)
    return (float("inf") if est is None else float(est[0] + est[1])), seq


@single_threaded_blas
def discrete_optimum(lam, dnodes, p, omega=OMEGA_PAPER, K=1, cost=0.5, amplitude=1.0):
    """Certified optimum of one (mesh, p) space: ``(QCQPSolution, SegmentControl, values)``
    (:func:`space_optimum` of ``SegmentBasis(p, mesh=dnodes, K, omega)``)."""
    basis = SegmentBasis(p=p, mesh=tuple(np.asarray(dnodes, dtype=float)), K=K, omega=omega)
    sol, ctrl, vals, _ = space_optimum(basis, lam, cost, amplitude)
    return sol, ctrl, vals
