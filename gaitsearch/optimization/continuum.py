"""The continuum optimum: max P2 over every admissible control, by p-refinement on the segment.

:mod:`gaitsearch.weak.segment.forms` gives, for a mesh graded towards both edges and a degree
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
``2 * round_off + max |last two increments|``, and ``at_floor`` is set (no lambda of the
study grid stops there at tol = 1e-4; tol = 1e-9 at lam = 1e12 does).

The degrees ``p_start - 1 .. p_start + 2`` share one set of forms: the spaces of
:mod:`gaitsearch.weak.segment.nested` are those of degree ``p_start + 2`` in whitened
coordinates whose leading ``r_p`` span the space of degree p, so each lower space's forms are
leading blocks of the top one's (in exact arithmetic the same optimum as its own forms give;
measured against them: 1e-13 to 1e-9 relative at lam = 1e-2 .. 1e12, within
:func:`round_off`), formed once.  A degree above them forms its own space.  Every level starts
from the optimum of the degree below it on the same mesh (``discrete_optimum(start=...)``; in
the nested spaces its coordinates with zeros appended): Newton from it, certified by one
Cholesky factorisation of
``t A - (P - mu C)`` at its multipliers (:func:`gaitsearch.optimization.segment_optimum._top_bound`),
instead of the 10 to 20 eigen-solves of a fresh QCQP.  The first level starts from an
approximate optimum of the degree ``p_start - 1`` below it (3), the top eigenvector of
``P - mu C`` at the multiplier that meets the cost (:func:`_first_start`); a start outside
the optimum's basin would show as a failed certificate, and that level would then be solved
by the certified QCQP.

lambda = 0 is not refined: there C2 <= amplitude/2 for every control, with equality only on the l =
1 travelling modes (docs/paper-notes.md, note 9: the boundary case of the QCQP), so the feasible
set at C2 = 1/2, amplitude <= 1 is that of the Fourier basis L = 1 and the optimum is exactly
``1/(4 pi)`` (:func:`gaitsearch.optimize` on ``Basis(L=1)``).

Round-off
---------
The forms evaluate P2, C2 and the amplitude of a given control accurately: against a long double
evaluation of the same control (tests/test_continuum.py) the float64 optimum of the space is off
by 1.4e-11 at lam = 1e8, 2.4e-9 at 1e10 and 1.6e-7 at 1e12 (P2 = 207; p = 6), i.e. about
``2e-19 lam``.  The cancellation of O(lam) terms in int H R (eq. (27)) costs nothing there:
the z-form of :mod:`gaitsearch.weak.functionals` forms ``lam Z`` without it.  What carries an
O(lam) error is a dense eigen-solve: in amplitude-whitened coordinates the chemical cost
reaches lam per unit amplitude (a u1 rough on the layer scale) and P2 about lam/15, so
``|P - mu C| ~ 2e14`` at lam = 1e12 while the top eigenvalue is 120; an eigen-solve has
the backward error ``eps |P - mu C| ~ 0.04``, so its top eigenvector gives the optimum only
to ~1e-2 (a certificate's gap of 0.06 to 0.12, values scattered by 5e-3 under round-off
changes of the forms: a floor of ``1e-14 lam``).  Newton on the KKT conditions with
extended-precision residuals (double-double products, :mod:`gaitsearch.optimization.polish`)
removes that, leaving the forms' own round-off; :func:`round_off` is set 40 to 70 times above
the measured values at lam = 1e8 .. 1e12 (at lam ~ 1e3 .. 1e5, where the round-off is that of
the whitening, ``eps cond(B)``, the measured errors come within a few times of it).

Cost
----
One thread (``benchmarks/bench_continuum_floor.py`` measures it against one dense eigen-solve
of the finest space): the forms of the nested spaces (B-spline values times the coefficients,
a pivoted QR in blocks, Gram products on p + 1 points a cell, about 1.2 to 1.8 times the forms
of the top degree alone); per level Newton (one compiled call: two or three LU factorisations,
its other steps reuse the last one) and one Cholesky certificate (one compiled call); below
the first level 6 or 7 Hermitian top-eigenvector solves of its order.  At large lam the Gram
products and the factorisations are the cost, all in LAPACK/BLAS; at lam of order 1e2 the
many small calls around them, the nested forms about half of it.  So each degree's reduction,
elevation and complement, the block whitening, the Gauss rules of the seam weight and each
top eigenpair of the first start are one compiled call each, which calls LAPACK itself
(:mod:`gaitsearch.linalg.lapack_kernels`) with the arguments scipy's wrappers pass and sums in
numpy's order (the same results to the last bit as the numpy and scipy calls), a few hundred
Python-level calls an optimum rather than a few thousand.  Their temporaries (0.1 to 2.5 MB
blocks) are reused from call to call rather than mapped afresh
(:func:`gaitsearch.linalg.malloc.keep_freed_memory`, on glibc: the page faults of fresh
mappings would cost a tenth of the time from lam = 1e3 up).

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

import math
import time as _time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from gaitsearch import memory, progress
from gaitsearch.checks import integer, positive_number
from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.controls.coupling import Coupling, check_coupling
from gaitsearch.diagnostics import tolerance_missed
from gaitsearch.interrupts import interruptible
from gaitsearch.kernel_cache import njit
from gaitsearch.linalg.lapack_kernels import top_eigenpair
from gaitsearch.linalg.malloc import keep_freed_memory
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.optimization.certified import Infeasible, optimize
from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.optimization.segment_optimum import (NotConverged, _control_of,
                                                     _discrete_solution, discrete_optimum,
                                                     round_off, estimate as _estimate)
from gaitsearch.weak.segment.basis import P_MAX, P_MIN, P_RANGE
from gaitsearch.weak.segment.forms import (SegmentDiscretisation, default_mesh, require_space,
                                           segment_spaces)
from gaitsearch.weak.segment.nested import nested_spaces
from gaitsearch.weak.segment.control import SegmentControl

__all__ = ["ContinuumGait", "NotConverged", "continuum_optimum", "discrete_optimum",
           "default_mesh", "round_off"]


LAM_MAX = 1e12


class AboveLamMax(NotConverged, ValueError):
    """lam above :data:`LAM_MAX`: a documented limit of the input (a ValueError too)."""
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
        floor allows: 1e-7 relative at lam = 1e12), and when it does
        :func:`continuum_optimum` warns (:class:`~gaitsearch.diagnostics.DoubtfulResult`).
    coupling : Coupling or None
        The coupling of a coupled optimum (``control`` is then the (s1, u1) of one drive).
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
    coupling: Optional[Coupling] = None

    @property
    def C2(self):
        return self.C2_mech + self.C2_chem


@progress.reported("continuum_optimum", unit="level")
@interruptible
@single_threaded_blas
def continuum_optimum(lam, *, omega=OMEGA_PAPER, K=1, cost=0.5, amplitude=1.0, tol=1e-4,
                      p_start=4, p_max=14, dnodes=None, coupling=None) -> ContinuumGait:
    """The continuum optimum of P2 at ``C2 = cost``, ``amplitude <= amplitude`` (eq. (28)),
    over all admissible controls with K harmonics of omega, to relative accuracy ``tol``.

    Refines the degree p on the graded mesh (:func:`default_mesh`, or the half-mesh ``dnodes``) from
    ``p_start`` until the error estimate (module docstring) is below ``tol * P2``.

    ``progress`` (None: when stderr is a terminal; True; False) shows a bar of the levels with
    the error estimate reached (:mod:`gaitsearch.progress`).

    With a ``coupling`` (:class:`~gaitsearch.controls.coupling.Coupling`) the optimum is over
    the coupled controls, one drive a for s1 and u1 (the segment spaces of
    :mod:`gaitsearch.weak.segment.coupled`, refined in the same way; at lam = 0 the Fourier
    L = 1 coupled optimum, as without coupling).

    Warns
    -----
    DoubtfulResult
        When refinement stopped at the round-off floor with an error estimate above
        ``tol * P2`` (``at_floor``; :mod:`gaitsearch.diagnostics`).

    Raises
    ------
    Infeasible
        When no space up to ``p_max`` reaches the cost within the amplitude bound.
    NotConverged
        When p reaches ``p_max`` first, or the sequence stops increasing beyond round-off
        (the forms have lost their accuracy: module docstring, Limits).
    MemoryBudgetError
        At once, when the forms of degree ``p_max`` with K harmonics would not fit the memory
        budget (:mod:`gaitsearch.memory`).
    """
    keep_freed_memory()
    lam = check_lam(lam)
    omega = positive_number("omega", omega)
    K = integer("K", K, 1)
    cost = positive_number("cost", cost)
    amplitude = positive_number("amplitude", amplitude)
    tol = positive_number("tol", tol)
    coupling = check_coupling(coupling)
    p_start = integer("p_start", p_start, P_MIN + 1)
    p_max = integer("p_max", p_max, p_start, P_MAX, P_RANGE)
    if dnodes is not None:
        dnodes = np.asarray(dnodes, dtype=float)
        if dnodes.ndim != 1 or dnodes.size < 2 or not np.all(np.isfinite(dnodes)):
            raise ValueError("dnodes must be a half-mesh of at least two finite distances to "
                             f"the edge (0 to 0.5), got {dnodes.tolist()!r}")
    t0 = _time.perf_counter()
    if lam == 0:
        return _zero_lambda(omega, K, cost, amplitude, t0, coupling)
    if lam > LAM_MAX:
        raise AboveLamMax(f"lam = {lam:g} is above LAM_MAX = {LAM_MAX:g}: the round-off of the "
                           "segment forms (cancellation of O(lam) terms in int H R) exceeds "
                           "1e-4 of P2 there; no converged value can be given")
    dnodes = default_mesh(lam, omega) if dnodes is None else np.asarray(dnodes, dtype=float)
    _require_levels(dnodes, p_max, K)
    seq, P = [], []
    progress.stage("refinement")
    nested = _nested_levels(lam, dnodes, p_start - 1, min(p_start + 2, p_max), omega, K,
                            coupling)
    start = _first_start(lam, dnodes, p_start - 1, omega, K, cost, amplitude, coupling,
                         nested.get(p_start - 1))
    progress.advance(p=p_start - 1)
    for p in range(p_start, p_max + 1):
        spaces = nested.get(p)
        if start is not None and spaces is not None:
            start = (_padded(start[0], spaces[1]), start[1], start[2])
        try:
            sol, space, F = _discrete_solution(lam, dnodes, p, omega, K, cost, amplitude, start,
                                               coupling, spaces)
        except Infeasible as exc:   # small lam: the cost is reached only near the l = 1 modes
            if p == p_max:
                where = "" if coupling is None else f" {coupling.describe()}"
                raise Infeasible(f"lam = {lam:g}{where}, degrees {p_start}..{p_max}: {exc}",
                                 cost=exc.cost, max_cost=exc.max_cost) from None
            continue
        coords = spaces is not None and p + 1 in nested
        active = sol.amplitude_active and sol.nu > 0
        # the control of a level is made when the next level starts from it, or returned
        made = None if coords or not active else _control_of(lam, omega, space, F, sol.x)
        start = (((sol.x, spaces[1]) if coords else made[0]), sol.mu, sol.nu) if active else None
        seq.append((p, sol.x.size, sol.value))
        P.append(sol.value)
        est = _estimate(np.diff(P), round_off(lam, P[-1]), lam, p, P) if len(P) >= 3 else None
        progress.advance(p=p, P2=f"{P[-1]:.8g}", **({} if est is None else {
            "error": f"{est[1] / abs(P[-1]):.1e} (tol {tol:g})"}))
        if est is None:
            continue
        tail, err, at_floor = est
        if err <= tol * abs(P[-1]) or at_floor:
            if at_floor:
                tolerance_missed("P2", err, tol, P[-1] + tail, stacklevel=3, why=(
                    f"at lam = {lam:g} the p-refinement reached the round-off floor of the "
                    f"segment forms at p = {p}; tol >= {err / abs(P[-1] + tail):.2g} is met"))
            ctrl, vals = made if made is not None else _control_of(lam, omega, space, F, sol.x)
            return ContinuumGait(
                P2=P[-1] + tail, error_estimate=err, control=ctrl, P2_discrete=P[-1],
                C2_mech=vals["C_mech"], C2_chem=vals["C_chem"], amplitude=vals["A"], lam=lam,
                omega=omega, cost=cost, amplitude_bound=amplitude, upper_bound=sol.upper_bound,
                sequence=seq, seconds=_time.perf_counter() - t0, at_floor=at_floor,
                coupling=coupling)
    raise NotConverged(f"lam = {lam:g}: no estimate below tol = {tol:g} by p = {p_max}; "
                       f"sequence {[f'{v:.10g}' for v in P]}")


def _require_levels(dnodes, p_max, K):
    """MemoryBudgetError at once when the finest level the refinement may reach (degree
    ``p_max``) would not fit the memory budget (:func:`gaitsearch.memory.segment_bytes`)."""
    D = SegmentDiscretisation(dnodes, p_max)
    N = 2 * K * D.n
    memory.require(f"the continuum optimum with K = {K}, refined up to p_max = "
                   f"{p_max} on {dnodes.size} half-mesh nodes (segment forms of real dimension "
                   f"up to {N})", memory.segment_bytes(N), "use a smaller K or p_max")


def _nested_levels(lam, dnodes, p_low, p_top, omega, K, coupling):
    """``{p: (D, [HarmonicSpace per harmonic])}`` for p = p_low .. p_top: the nested spaces of
    these degrees (:func:`gaitsearch.weak.segment.nested.nested_spaces`, forms made once on
    degree p_top, D its discretisation); empty (each level then forms its own space) with a
    coupling, or when a harmonic's blocks are not well conditioned for them."""
    if coupling is not None or p_top <= p_low:
        return {}
    D = SegmentDiscretisation(dnodes, p_top)
    require_space(D, K)
    per_harmonic = []
    for k in range(1, K + 1):
        levels = nested_spaces(D, lam, k * omega, p_low)
        if levels is None:
            return {}
        per_harmonic.append(levels)
    return {p: (D, [levels[i] for levels in per_harmonic])
            for i, p in enumerate(range(p_low, p_top + 1))}


def _padded(start, spaces):
    """The real coordinates of a start in the nested ``spaces`` (one per harmonic): a control
    (returned as it is: :func:`discrete_optimum` projects it), or ``(x, lower)``, coordinates
    x in the nested spaces ``lower`` of a degree below, whose leading coordinates these are
    (the rest zero)."""
    if not isinstance(start, tuple):
        return start
    x, lower = start
    out, a = [], 0
    for h_low, h in zip(lower, spaces):
        r_low, r = h_low.Q.shape[1], h.Q.shape[1]
        y = np.zeros(2 * r)
        y[:r_low], y[r:r + r_low] = x[a:a + r_low], x[a + r_low:a + 2 * r_low]
        out.append(y)
        a += 2 * r_low
    return np.concatenate(out)


def _first_start(lam, dnodes, p, omega, K, cost, amplitude, coupling=None, nested=None):
    """The warm start of the first level: an approximate optimum of degree ``p_start - 1`` on
    the same mesh, ``(control, mu, nu)``, or None (no such degree, infeasible, or the amplitude
    bound inactive there).

    It only has to lie in the basin of the first level's optimum, which Newton then finds and
    one Cholesky factorisation certifies (Speed, module docstring), so it is the top
    eigenvector of ``P - mu C`` in the amplitude-whitened coordinates of each harmonic (where
    the amplitude is the identity to round-off) at the multiplier where its cost per unit
    amplitude is ``cost / amplitude`` to :data:`START_RTOL` (:func:`_dual_start`): 6 to 10
    Hermitian top-eigenvector solves of the harmonic's order, against the 17 to 26 of the
    real embedding (twice the order) that the certified QCQP needs.  Where that search does
    not apply (the multiplier negative: lam of order 1 and below) the certified QCQP gives
    the start.  With a ``coupling`` the spaces are those of the coupled controls."""
    if p < P_MIN:
        return None
    D, spaces = nested if nested is not None else (
        SegmentDiscretisation(dnodes, p), segment_spaces(SegmentDiscretisation(dnodes, p), lam,
                                                         omega, K, coupling))
    found = _dual_start([(h.M["P"], h.M["C_mech"] + h.M["C_chem"]) for h in spaces],
                        cost / amplitude)
    if found is None:
        try:
            sol, ctrl, _ = discrete_optimum(lam, dnodes, p, omega, K, cost, amplitude,
                                            coupling=coupling, spaces=nested)
        except Infeasible:
            return None
        start = (sol.x, spaces) if nested is not None else ctrl
        return (start, sol.mu, sol.nu) if sol.amplitude_active and sol.nu > 0 else None
    mu, nu, k, v, cv = found
    if nested is not None:
        x = [np.zeros(2 * h.Q.shape[1]) for h in spaces]
        y = v * np.sqrt(cost / cv)
        x[k] = np.concatenate([y.real, y.imag])
        return (np.concatenate(x), spaces), mu, nu
    coefs = np.zeros((K, D.n), dtype=complex)
    coefs[k] = spaces[k].Q @ (v * np.sqrt(cost / cv))
    return SegmentControl(D, lam, omega, coefs), mu, nu


START_RTOL = 1e-3
"""The first level's start is accepted at a multiplier where ``|log(v'Cv / target)|`` is
below this (:func:`_dual_start`)."""


FIRST_SLOPE = -3.5
"""The slope of ``log v'Cv`` against ``log mu`` assumed for the first secant step of
:func:`_dual_start`: between the first multiplier and the one that meets the cost it is -3.2
to -4.2 at lam = 1e2 .. 1e12 (measured), and with it the search takes 6 or 7 eigen-solves
there, against 8 to 10 with a slope of -1. Tuned: see docs/tuning.md."""


def _top_pair(blocks, m):
    """``(lambda, k, v, v'C v)``: the largest eigenvalue of ``P_k - m C_k`` over the harmonics'
    Hermitian blocks, its harmonic k and unit eigenvector."""
    best = None
    for k, (P, C) in enumerate(blocks):
        r = P.shape[0]
        if r <= 10:     # small: numpy's full decomposition has less call overhead (measured:
            # equal at r = 10, half the subset driver's 15 us at r = 6, twice its 48 us at 31;
            # tuned: see docs/tuning.md)
            w, V = np.linalg.eigh(P - m * C)
            w, v = w[-1], V[:, -1]
        else:
            w, v, found, info = _shifted_top(P, C, float(m))
            if info != 0 or found != 1:
                raise np.linalg.LinAlgError(f"the top eigenpair was not found (info {info})")
        if best is None or w > best[0]:
            best = (float(w), k, v)
    w, k, v = best
    return w, k, v, float(np.vdot(v, blocks[k][1] @ v).real)


def _top_eigenpair(N):
    """The largest eigenvalue of the Hermitian N and its unit eigenvector: LAPACK's zheevr for
    that one index, called as ``scipy.linalg.eigh(N, subset_by_index=[r - 1, r - 1])`` calls it
    (lower triangle, optimal workspaces), from compiled code
    (:func:`gaitsearch.linalg.lapack_kernels.top_eigenpair`)."""
    w, v, found, info = top_eigenpair(np.array(N, dtype=complex))
    if info != 0 or found != 1:
        raise np.linalg.LinAlgError(f"the top eigenpair was not found (info {info})")
    return w, v


@njit(nogil=True)
def _shifted_top(P, C, m):
    """:func:`_top_eigenpair` of ``P - m C`` (formed as numpy forms it), in one compiled call:
    ``(w, v, found, info)``."""
    r = P.shape[0]
    N = np.empty((r, r), dtype=np.complex128)
    for i in range(r):
        for j in range(r):
            N[i, j] = P[i, j] - m * C[i, j]
    return top_eigenpair(N)


def _dual_start(blocks, target, max_iter=40):
    """``(mu, nu, k, v, v'Cv)`` with v the top eigenvector of ``P - mu C`` (nu its eigenvalue,
    k its harmonic) and ``v'Cv`` within START_RTOL of ``target`` in the logarithm, mu > 0; or
    None (mu would be negative, nu not positive, or no such multiplier within max_iter).

    ``v'Cv`` decreases with mu (the derivative of the top eigenvalue is ``-v'Cv``), roughly as a
    power of mu over many decades at large lam (mu from 1 to 4e3 in the normalised units of the
    QCQP at lam = 1e12), so the search is on ``f = log(v'Cv / target)`` against ``log mu``:
    secant steps from the first multiplier ``nu_0 / v_0'Cv_0`` (the zero of the tangent of the
    top eigenvalue at mu = 0), the first with the slope :data:`FIRST_SLOPE`, until f changes
    sign, then Illinois steps on that bracket."""
    nu0, _, _, cv0 = _top_pair(blocks, 0.0)
    if not (cv0 > target and nu0 > 0):
        return None
    lo = hi = prev = None          # (log mu, f) of the bracket's ends and of the last point
    side = 0                       # which end the last two steps moved (Illinois)
    x = math.log(nu0 / cv0)
    for _ in range(max_iter):
        mu = math.exp(x)
        nu, k, v, cv = _top_pair(blocks, mu)
        if not (nu > 0 and cv > 0):
            return None
        f = math.log(cv / target)
        if abs(f) < START_RTOL:
            return mu, nu, k, v, cv
        if f > 0:
            lo, moved = [x, f], 1
        else:
            hi, moved = [x, f], -1
        if lo is None or hi is None:               # not bracketed yet: secant, at least x2
            slope = (f - prev[1]) / (x - prev[0]) if prev is not None else FIRST_SLOPE
            step = -f / slope if slope < 0 else math.copysign(1.0, f)
            step = math.copysign(min(max(abs(step), math.log(2.0)), math.log(1e6)), f)
            prev, x = (x, f), x + step
            continue
        if moved == side:                          # the same end twice: halve the other's f
            (hi if side == 1 else lo)[1] *= 0.5
        side = moved
        xn = lo[0] - lo[1] * (hi[0] - lo[0]) / (hi[1] - lo[1])
        if not min(lo[0], hi[0]) < xn < max(lo[0], hi[0]):
            xn = 0.5 * (lo[0] + hi[0])
        prev, x = (x, f), xn
    return None


def _zero_lambda(omega, K, cost, amplitude, t0, coupling=None):
    """lambda = 0 (module docstring): the Fourier L = 1 optimum is the continuum optimum.  With a
    coupling too: at lam = 0 u1 enters only the amplitude, so the feasible set is that of the
    l = 1 travelling modes of s1 with u1 = 0 (phi = 0) or empty."""
    g = optimize(Basis(L=1, K=K, omega=omega), 0.0, cost=cost, amplitude=amplitude,
                 coupling=coupling)
    ctrl = SegmentControl.from_control(g.control, default_mesh(0.0, omega), 12)
    return ContinuumGait(
        P2=g.P2, error_estimate=abs(g.gap) + 1e-15, control=ctrl, P2_discrete=g.P2,
        C2_mech=g.C2_mech, C2_chem=g.C2_chem, amplitude=g.amplitude, lam=0.0, omega=omega,
        cost=cost, amplitude_bound=amplitude, upper_bound=g.upper_bound,
        sequence=[(1, g.basis.size, g.P2)], seconds=_time.perf_counter() - t0,
        coupling=coupling)
