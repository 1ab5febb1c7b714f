"""The continuum optimum: max P2 over every admissible control, by p-refinement on the segment.

:mod:`gaitsearch.weak.segment_forms` gives, for a mesh graded towards both edges and a degree
p, the exact quadratic forms of a subspace of the admissible controls (eq. (17), jumps of
u1 across the seam allowed); the certified QCQP solver (:func:`solve_qcqp`) gives its optimum,
polished by Newton on its KKT conditions (:func:`gaitsearch.optimization.polish.polish_kkt`,
see Round-off).  Raising p on a fixed mesh nests the spaces, so the optima P2(p) increase to
the continuum optimum; on the geometric mesh they do so exponentially (faster than geometric:
at lam = 1e12 the increments are 4.2e-2, 8.4e-3, 4.2e-4, 3.3e-5, 7e-7 for p = 5 ... 9).

Estimate: with the last two increments ``d_p``, ``d_{p-1}`` and ``r = d_p / d_{p-1}``, the tail is
``d_p r/(1 - r)``; the value returned is ``P2(p) + tail`` and the error estimate is
``max(d_p, 2 * tail)`` (more than the tail whenever r < 2/3).  It is accepted when it is below
``tol * P2`` and the last increments are positive and shrinking (0 < r < 2/3); an increment that
is negative beyond round-off means the forms are no longer accurate (see Limits) and raises.
When the increments reach the round-off floor (two in a row within twice :func:`round_off`,
after one above it) refinement stops there whatever tol asks: the estimate is then the floor,
``2 * round_off + max |last two increments|``, and ``at_floor`` is set (since the polishing
no lambda of the study grid stops there at tol = 1e-4; tol = 1e-9 at lam = 1e12 does).

Levels after the first start from the previous optimum (``discrete_optimum(start=...)``):
Newton from it, certified by one eigen-solve of ``P - mu C`` at its multipliers, instead of
the ~16 eigen-solves of a fresh QCQP; the first level (p = 4) is a full certified QCQP.

lambda = 0 is not refined: there C2 <= amplitude/2 for every control, with equality only on the
l = 1 travelling modes (PAPER-NOTES item 9, the boundary case of the QCQP), so the feasible set
at C2 = 1/2, amplitude <= 1 is that of the Fourier basis L = 1 and the optimum is exactly
``1/(4 pi)`` (:func:`gaitsearch.optimize` on ``Basis(L=1)``).

Round-off
---------
The forms evaluate P2, C2 and the amplitude of a given control accurately: against a long double
evaluation of the same control (tests/test_continuum.py) the float64 optimum of the space is off
by 1.4e-11 at lam = 1e8, 2.4e-9 at 1e10 and 1.6e-7 at 1e12 (P2 = 207; p = 6), i.e. about
``2e-19 lam``.  The cancellation of O(lam) terms in int H R (eq. (27)) costs nothing there:
the z-form of :mod:`gaitsearch.weak.functionals` forms ``lam Z`` without it.  What carried an
O(lam) error was the QCQP's eigen-solver: in amplitude-whitened coordinates the chemical cost
reaches lam per unit amplitude (a u1 rough on the layer scale) and P2 about lam/15, so
``|P - mu C| ~ 2e14`` at lam = 1e12 while the top eigenvalue is 120; a dense eigen-solve has
the backward error ``eps |P - mu C| ~ 0.04``, so the optimum was found only to ~1e-2 (the
certificate's gap 0.06 to 0.12, values scattered by 5e-3 under round-off changes of the
forms, and the former floor ``1e-14 lam``).  Newton on the KKT conditions with long-double
residuals removes that (:mod:`gaitsearch.optimization.polish`), leaving the forms' own
round-off; :func:`round_off` is set 40 to 70 times above the measured values.

Speed (one thread; profile of lam = 1e12, 1.7 s under a load of 6 on two cores, cProfile)
---------------------------------------------------------------------------------------
Dense linear algebra dominates and stays in LAPACK/BLAS: the first level's certified QCQP
(16 top eigenpairs, 0.26 s), the polishing's long-double residuals (numpy, no BLAS for long
double: 0.19 s) and float64 solves (0.14 s), the amplitude SVDs of the whitening (0.17 s), the
Gram products of the forms (0.16 s).  The one Python-level hot loop, the B-spline design
matrices (0.48 s of 2.7 s before), is compiled with Numba
(:func:`gaitsearch.weak.splines._basis_derivatives`, now 0.06 s).  Before this module polished
and warm-started, lam = 1e12 took 12.4 s (six fresh QCQPs up to 894 unknowns, 116
eigen-solves, 2.9 s of eigen-solves in a 6 s profile).

Limits
------
lam above ``LAM_MAX = 1e12`` is refused (the range the p-sequence was checked on).  The
whitening keeps directions down to RCOND = 1e-13 of the largest amplitude per unit coefficient:
a larger cut loses directions the optimum needs (at lam = 1e8 a cut at 1e-9 gave a
non-monotone sequence 20.72, 15.02, ..., against 20.7208 with 1e-13), and elements far below
|kappa|^-1/2 make such directions smaller still (a mesh graded to 0.01 |kappa|^-1/2 lost a
quarter of P2 at lam = 1e12), hence the default 0.3.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sla

from gaitsearch.checks import integer, positive_number
from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.optimization.certified import Infeasible, optimize, solve_qcqp
from gaitsearch.optimization.polish import CONVERGED, polish_kkt
from gaitsearch.optimization.qcqp import QCQPSolution
from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.weak.segment_forms import (SegmentDiscretisation, default_mesh, real_forms,
                                           segment_spaces)
from gaitsearch.weak.segment_control import SegmentControl
from gaitsearch.threads import single_threaded_blas

__all__ = ["ContinuumGait", "NotConverged", "continuum_optimum", "discrete_optimum",
           "default_mesh"]


CERTIFY_RTOL = 1e-3
"""A Newton point from a warm start is accepted when the dual bound at its multipliers exceeds its
P2 by less than the eigen-solver's noise ``64 eps |P - mu C|_F`` and less than this fraction of P2
(the bound's own error is eps |P - mu C|: 3e-4 of P2 at lam = 1e12, 1e-10 at 1e4).  A KKT point
on another branch of the pencil is off by the distance to the top eigenvalue (120 against 0.13
for the next at lam = 1e12), so it is rejected, and the QCQP solves that level afresh."""

LAM_MAX = 1e12
"""Largest lambda at which the p-sequence was checked to converge (module docstring, Limits)."""


def round_off(lam, value):
    """Round-off floor of the discrete optima (absolute): ``1e-12 |P2| + 1e-17 lam``.

    Measured error of the polished float64 optimum against long double (module docstring,
    Round-off): 1.4e-11 at lam = 1e8, 2.4e-9 at 1e10, 1.6e-7 at 1e12, against floors 1.0e-9,
    1.0e-7, 1.0e-5 (tests/test_continuum.py checks it at those three)."""
    return 1e-12 * abs(value) + 1e-17 * lam


class NotConverged(RuntimeError):
    """The refinement did not reach the requested tolerance (the message says why)."""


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
        floor allows: 1e-7 relative at lam = 1e12).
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


@single_threaded_blas
def discrete_optimum(lam, dnodes, p, omega=OMEGA_PAPER, K=1, cost=0.5, amplitude=1.0, start=None):
    """Optimum of one (mesh, p) space: ``(QCQPSolution, SegmentControl, values)``.

    Without ``start``: the certified QCQP (:func:`solve_qcqp`), then polished by Newton on its
    KKT conditions with long-double residuals (:func:`polish_kkt`; module docstring, Round-off)
    when the amplitude bound is active.  With ``start = (control, mu, nu)``, the optimum of a
    lower degree on the same mesh with its multipliers: Newton from there (the spaces are
    nested, so it starts close), accepted when one eigen-solve certifies it
    (:func:`_certified_from`), else the QCQP as above."""
    D = SegmentDiscretisation(np.asarray(dnodes, dtype=float), p)
    spaces = segment_spaces(D, lam, omega, K)
    F, Qs = real_forms(spaces)
    C = F["C_mech"] + F["C_chem"]
    sol = _certified_from(F, C, spaces, start, cost, amplitude) if start is not None else None
    if sol is None:
        sol = solve_qcqp(F["P"], C, F["A"], cost, amplitude)
        if sol.case != "boundary" and sol.nu > 0:
            x, value, mu, nu, _, _ = polish_kkt(F["P"], C, F["A"], sol.x, sol.mu, sol.nu, cost,
                                                amplitude, _phase_generators(Qs))
            if value > sol.value:       # both feasible: the better one (module docstring)
                sol = replace(sol, x=x, value=value, mu=mu, nu=nu, amplitude_active=True,
                              case="amplitude active")
    x = sol.x
    coefs, start = [], 0
    for Q in Qs:
        r = Q.shape[1]
        y = x[start:start + r] + 1j * x[start + r:start + 2 * r]
        coefs.append(Q @ y)
        start += 2 * r
    ctrl = SegmentControl(D, lam, omega, np.array(coefs))
    vals = {key: float(x @ F[key] @ x) for key in F}
    return sol, ctrl, vals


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


def _certified_from(F, C, spaces, start, cost, amplitude):
    """Newton (:func:`polish_kkt`) from a lower-degree optimum ``start = (control, mu, nu)``,
    as a QCQPSolution whose upper bound is the dual value at the Newton multipliers,
    ``mu cost + amplitude max(lambda_max(P - mu C, A), 0)`` (one eigen-solve); None when
    Newton did not converge (residual above polish.CONVERGED), the bound does not certify the
    point (gap above CERTIFY_RTOL of P2: a KKT point that is not the global optimum) or the
    amplitude is not active."""
    ctrl, mu, nu = start
    if not nu > 0:
        return None
    x0 = []
    for k, h in enumerate(spaces):
        side, d, _ = h.rule
        y = h.coordinates(ctrl.complex_fields(None, 1, side, d)[0][k],
                          ctrl.complex_fields(None, 0, side, d)[1][k])
        x0.append(np.r_[y.real, y.imag])
    x0 = np.concatenate(x0)
    x, value, mu, nu, _, residual = polish_kkt(F["P"], C, F["A"], x0, mu, nu, cost, amplitude,
                                               _phase_generators([h.Q for h in spaces]))
    if not residual <= CONVERGED:
        return None
    n, N = x.size, F["P"] - mu * C
    top = sla.eigh(N, F["A"], subset_by_index=[n - 1, n - 1], eigvals_only=True)
    upper = mu * cost + amplitude * max(float(top[0]), 0.0)
    noise = 64 * np.finfo(float).eps * amplitude * float(np.linalg.norm(N))    # Frobenius
    if not (nu > 0 and upper - value <= min(CERTIFY_RTOL * abs(value), noise)):
        return None
    return QCQPSolution(x=x, value=value, upper_bound=upper, mu=mu, nu=nu,
                        amplitude_used=amplitude, amplitude_active=True,
                        case="amplitude active", iterations=1)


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
    seq, P, start = [], [], None
    for p in range(p_start, p_max + 1):
        try:
            sol, ctrl, vals = discrete_optimum(lam, dnodes, p, omega, K, cost, amplitude, start)
        except Infeasible:          # small lam: the cost is reached only near the l = 1 modes
            if p == p_max:
                raise
            continue
        start = (ctrl, sol.mu, sol.nu) if sol.amplitude_active and sol.nu > 0 else None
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


def _estimate(d, noise, lam, p, P):
    """``(tail, error, at_floor)`` from the increments ``d`` of the p-sequence, or None when the
    sequence does not yet allow an estimate (module docstring, Estimate).

    At the floor: the last two increments both within ``2 noise`` after an earlier increment above
    it (the sequence was seen to converge into the round-off band; two in-band increments
    alone are not enough: in the unpolished lam = 1e12 sequence of the former floor 1e-14 lam,
    p = 4, 5, 6 lay in the band and p = 7 was 0.035 higher).
    The error is then ``2 noise + max |last two increments|`` and refinement stops: further
    degrees only move P2 within the band."""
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


def _zero_lambda(omega, K, cost, amplitude, t0):
    """lambda = 0 (module docstring): the Fourier L = 1 optimum is the continuum optimum."""
    g = optimize(Basis(L=1, K=K, omega=omega), 0.0, cost=cost, amplitude=amplitude)
    ctrl = SegmentControl.from_control(g.control, default_mesh(0.0, omega), 12)
    return ContinuumGait(
        P2=g.P2, error_estimate=abs(g.gap) + 1e-15, control=ctrl, P2_discrete=g.P2,
        C2_mech=g.C2_mech, C2_chem=g.C2_chem, amplitude=g.amplitude, lam=0.0, omega=omega,
        cost=cost, amplitude_bound=amplitude, upper_bound=g.upper_bound,
        sequence=[(1, g.basis.size, g.P2)], seconds=_time.perf_counter() - t0)
