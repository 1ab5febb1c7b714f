"""Certified optima of the segment spaces, and the p-refinement estimate of their distance to the
continuum optimum.

:func:`space_optimum` solves the QCQP of section IV (eqs. (23), (27), (28)) on the forms of a
:class:`~gaitsearch.weak.segment.basis.SegmentBasis` at one lambda with the certified solver
(:func:`~gaitsearch.optimization.qcqp.solve_qcqp`): the exact optimum over that subspace of the
admissible controls, a lower bound on the continuum optimum.  On a fixed mesh the spaces of
degree p nest, so ``P2(p)`` increases with p; :func:`estimate` turns the last increments into an
error estimate (:mod:`gaitsearch.optimization.continuum`, Estimate), and :func:`sequence_estimate`
applies it to the spaces p - 2, p - 1, p of a basis: the ``error_estimate`` of
:func:`gaitsearch.optimize` on a SegmentBasis.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from gaitsearch.controls.basis import OMEGA_PAPER
from gaitsearch.kernel_cache import njit
from gaitsearch.optimization.polish import CONVERGED, polish_kkt
from gaitsearch.optimization.qcqp import FEASIBILITY_TOL, Infeasible, QCQPSolution, solve_qcqp
from gaitsearch.linalg.lapack_kernels import potrf
from gaitsearch.linalg.malloc import keep_freed_memory
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.weak.segment.basis import P_MIN, SegmentBasis, _assembled
from gaitsearch.weak.segment.control import SegmentControl
from gaitsearch.weak.segment.coupled import EmptySpace
from gaitsearch.weak.segment.forms import (SegmentDiscretisation, real_forms, round_off,
                                           segment_spaces)

__all__ = ["NotConverged", "UnresolvedMesh", "round_off", "estimate", "space_optimum",
           "sequence_estimate", "discrete_optimum"]


class NotConverged(RuntimeError):
    """The refinement did not reach the requested tolerance (the message says why)."""


class UnresolvedMesh(NotConverged, ValueError):
    """A segment basis whose error estimate at the requested lambda is above the requested
    tolerance (bad input: a mesh or degree too coarse for that lambda)."""


CERTIFY_RTOL = 1e-3
"""A Newton point from a warm start is accepted when the dual bound at its multipliers exceeds its
P2 by less than the eigen-solver's noise ``64 eps |P - mu C|_F`` and less than this fraction of P2
(the bound's own error is eps |P - mu C|: 3e-4 of P2 at lam = 1e12, 1e-10 at 1e4).  A KKT point
on another branch of the pencil is off by the distance to the top eigenvalue (120 against 0.13
for the next at lam = 1e12), so it is rejected, and the QCQP solves that level afresh.
Tuned: see docs/tuning.md."""


def estimate(d, noise, lam, p, P):
    """``(tail, error, at_floor)`` from the increments ``d`` of the p-sequence ``P`` (ending at
    degree p), or None when the sequence does not yet allow an estimate
    (:mod:`gaitsearch.optimization.continuum`, Estimate).

    At the floor: the last two increments both within ``2 noise`` after an earlier increment above
    it (the sequence was seen to converge into the round-off band; two in-band increments
    alone are not enough: in an unpolished lam = 1e12 sequence, whose floor is 1e-14 lam,
    p = 4, 5, 6 lie in the band and p = 7 is 0.035 higher).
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
    try:
        F = basis.forms(lam)
    except EmptySpace as exc:
        raise Infeasible(f"{exc}: no control reaches C2 = {cost:g}", cost=cost,
                         max_cost=0.0) from None
    sol = _polished_qcqp(F.P, F.C, F.A, cost, amplitude, _assembled(basis, lam)[1], tol=tol)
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
def discrete_optimum(lam, dnodes, p, omega=OMEGA_PAPER, K=1, cost=0.5, amplitude=1.0, start=None,
                     coupling=None, spaces=None):
    """Optimum of one (mesh, p) space: ``(QCQPSolution, SegmentControl, values)``.

    Without ``start``: the certified QCQP (:func:`solve_qcqp`), then polished by Newton on its
    KKT conditions with extended-precision residuals (:func:`polish_kkt`; module docstring, Round-off)
    when the amplitude bound is active.  With ``start = (control, mu, nu)``, the optimum of a
    lower degree on the same mesh with its multipliers: Newton from there (the spaces are
    nested, so it starts close), accepted when one Cholesky factorisation certifies it
    (:func:`_certified_from`), else the QCQP as above.  With a ``coupling``
    (:class:`~gaitsearch.controls.coupling.Coupling`) the space is that of the coupled controls
    (:mod:`gaitsearch.weak.segment.coupled`).

    ``spaces = (D, [HarmonicSpace per harmonic])`` gives the space's forms ready made, in the
    spline coefficients of D (the nested spaces of :mod:`gaitsearch.weak.segment.nested`, whose
    controls live on the finest degree's discretisation D); ``start`` may then hold, in place
    of the control, its whitened coordinates in these spaces (the real embedding x)."""
    keep_freed_memory()
    sol, space, F = _discrete_solution(lam, dnodes, p, omega, K, cost, amplitude, start,
                                       coupling, spaces)
    return (sol, *_control_of(lam, omega, space, F, sol.x))


@single_threaded_blas
def _discrete_solution(lam, dnodes, p, omega, K, cost, amplitude, start, coupling, spaces):
    """:func:`discrete_optimum`'s ``QCQPSolution``, with the space ``(D, [HarmonicSpace])`` and
    the real forms it was found on (what :func:`_control_of` needs)."""
    if spaces is None:
        D = SegmentDiscretisation(np.asarray(dnodes, dtype=float), p)
        spaces = segment_spaces(D, lam, omega, K, coupling)
    else:
        D, spaces = spaces
    F, Qs = real_forms(spaces, cost_only=True)
    C = F["C"]
    sol = _certified_from(F, C, spaces, start, lam, cost, amplitude) if start is not None else None
    if sol is None:
        sol = _polished_qcqp(F["P"], C, F["A"], cost, amplitude, Qs)
    return sol, (D, spaces), F


def _control_of(lam, omega, space, F, x):
    """``(SegmentControl, values)`` of the point x (real embedding) of the space ``(D,
    [HarmonicSpace])`` with real forms F: its spline coefficients and ``dict(P, C_mech,
    C_chem, A)``."""
    D, spaces = space
    coefs, start = [], 0
    vals = {"P": float(x @ F["P"] @ x), "C_mech": 0.0, "C_chem": 0.0, "A": float(x @ F["A"] @ x)}
    for h in spaces:
        r = h.Q.shape[1]
        y = x[start:start + r] + 1j * x[start + r:start + 2 * r]
        coefs.append(h.Q @ y)
        for key in ("C_mech", "C_chem"):
            vals[key] += float(np.vdot(y, h.M[key] @ y).real)
        start += 2 * r
    return SegmentControl(D, lam, omega, np.array(coefs)), vals


def _polished_qcqp(P, C, A, cost, amplitude, Qs, tol=FEASIBILITY_TOL):
    """The certified QCQP (:func:`solve_qcqp`), polished by Newton on its KKT conditions with
    extended-precision residuals (:func:`polish_kkt`; continuum module docstring, Round-off) when the
    amplitude bound is active; of the two feasible points, the better one."""
    sol = solve_qcqp(P, C, A, cost, amplitude, tol=tol)
    if sol.case != "boundary" and sol.nu > 0:
        x, value, mu, nu, _, _ = polish_kkt(P, C, A, sol.x, sol.mu, sol.nu, cost, amplitude,
                                            _phase_generators(Qs))
        if value > sol.value:
            sol = replace(sol, x=x, value=value, mu=mu, nu=nu, amplitude_active=True,
                          case="amplitude active")
    return sol


def _phase_generators(Qs):
    """The time-shift invariance per harmonic block of the real embedding: ``(Re y, Im y) ->
    (-Im y, Re y)`` (each harmonic's forms are invariant under its own phase)."""
    gens, start = [], 0
    for Q in Qs:
        r = Q.shape[1]

        def g(x, a=start, r=r):
            out = np.zeros_like(x)
            out[a:a + r], out[a + r:a + 2 * r] = -x[a + r:a + 2 * r], x[a:a + r]
            return out
        gens.append(g)
        start += 2 * r
    return gens


@njit(nogil=True)
def _top_bound(P, C, mu, A, nu, noise, floor):
    """An upper bound t >= nu on the largest eigenvalue of the pencil (N, A), N = P - mu C,
    proved by a Cholesky factorisation of ``t A - N`` (positive definite), or -inf when none
    succeeds up to ``t = nu + 4 noise``.  At a KKT point nu is that eigenvalue (if it is the
    top one), so ``t`` is tried at ``nu + s`` for s from ``min(floor, noise / 1024)`` up in
    steps of 8: the factorisation needs s above its own round-off, at most ``~ eps |N|`` (the
    accuracy of an eigen-solve's largest eigenvalue) and far less on the graded forms of the
    edge layer (measured: it succeeds at s = 7e-8 at lam = 1e12, where ``eps |N| = 0.04``),
    and s below ``floor``, the round-off of the value, proves nothing more.  One factorisation
    (LAPACK dpotrf, :func:`gaitsearch.linalg.lapack_kernels.potrf`) costs ``n^3 / 3``, a
    twelfth of the top eigenvalue by LAPACK's subset driver."""
    n = P.shape[0]
    s = min(floor, noise / 1024)
    work = np.empty((n, n))
    while s <= 4 * noise:
        t = nu + s
        for i in range(n):
            for j in range(n):
                work[i, j] = t * A[i, j] - (P[i, j] - mu * C[i, j])
        if potrf(work) == 0:
            return t
        s *= 8.0
    return -np.inf


@njit(nogil=True)
def _shifted_norm(P, C, mu):
    """The Frobenius norm of ``P - mu C``, without forming it."""
    total = 0.0
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            v = P[i, j] - mu * C[i, j]
            total += v * v
    return np.sqrt(total)


def _certified_from(F, C, spaces, start, lam, cost, amplitude):
    """Newton (:func:`polish_kkt`) from a lower-degree optimum ``start = (control, mu, nu)``,
    as a QCQPSolution whose upper bound is the dual value at the Newton multipliers,
    ``mu cost + amplitude t``, ``t >= lambda_max(P - mu C, A)`` proved by a Cholesky
    factorisation (:func:`_top_bound`); None when
    Newton did not converge (residual above polish.CONVERGED), the bound does not certify the
    point (gap above CERTIFY_RTOL of P2: a KKT point that is not the global optimum) or the
    amplitude is not active."""
    ctrl, mu, nu = start
    if not nu > 0:
        return None
    if isinstance(ctrl, np.ndarray):        # coordinates in these spaces already
        x0 = ctrl
    else:
        x0 = []
        for k, h in enumerate(spaces):
            side, d, _ = h.rule
            y = h.coordinates(ctrl.complex_fields(None, 1, side, d)[0][k],
                              ctrl.complex_fields(None, 0, side, d)[1][k])
            x0.append(np.concatenate([y.real, y.imag]))
        x0 = np.concatenate(x0)
    x, value, mu, nu, _, residual = polish_kkt(F["P"], C, F["A"], x0, mu, nu, cost, amplitude,
                                               _phase_generators([h.Q for h in spaces]))
    if not residual <= CONVERGED:
        return None
    noise = 64 * np.finfo(float).eps * amplitude * _shifted_norm(F["P"], C, mu)  # Frobenius
    if not nu > 0:
        return None
    top = _top_bound(F["P"], C, mu, F["A"], nu, noise / amplitude,
                     round_off(lam, value) / amplitude)
    if top == -np.inf:
        return None
    upper = mu * cost + amplitude * top
    upper += 2 * np.finfo(float).eps * (abs(mu * cost) + amplitude * top)     # its rounding
    if not upper - value <= min(CERTIFY_RTOL * abs(value), noise):
        return None
    return QCQPSolution(x=x, value=value, upper_bound=upper, mu=mu, nu=nu,
                        amplitude_used=amplitude, amplitude_active=True,
                        case="amplitude active", iterations=1)
