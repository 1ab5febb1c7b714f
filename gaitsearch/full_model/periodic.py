"""The periodic state of the full model: resolution levels, the error estimate, the result.

:func:`periodic_state` solves the periodic Galerkin equations (:mod:`~gaitsearch.full_model.
newton`) on a ladder of resolution levels, each finer in both y (degree p on the control's
elements) and t (time points Nt), each Newton solve started from the level before
(interpolated), until two successive levels agree to ``tol`` relative in ``<V>`` and in the
cost.  Both discretisations converge exponentially (measured:
``benchmarks/bench_full_model_reference.py``), so the coarser level's error is about that difference
and the finer one's far below it: the finer is returned, and the difference is its
``error_estimate`` (an upper bound where the convergence is monotone, as measured).  A given
``grid`` is solved as it is (no estimate); :func:`~gaitsearch.full_model.resolution.
resolution_errors` measures any state's error in time and in space apart.  At large amplitude
the time error can dominate and vary erratically with Nt (at lambda = 1e3, eps = 9.05 it changes
sign from one Nt to the next), and the change between two levels can then fall below the finer
level's error: there the tol = 1e-4 state is 1.27e-5 off at an estimate of 1.05e-5, measured
against the independent reference (``benchmarks/check_full_model_amplitude.py``, where every
other solve is within 0.4 of its estimate).

Where the density is steep (at lambda = 1e4, eps = 4.5 ``log r`` spreads by 3 to 4 over the
continuum optimum's bulk elements) the levels converge slowly on the control's elements, and
then their change underestimates the error (8 levels to degree 20 there, the cost 1.15e-4 off
at an estimate of 4e-5).  Where a change falls by less than a factor 4 from the one before
(:func:`~gaitsearch.full_model.levels.converges_slowly`) the elements are cut where ``log r``
spreads by more than 1 (:func:`~gaitsearch.full_model.elements.steep_splits`) and the levels
start again from the first on the cut elements, with Nt growing twice as fast per level
(:func:`~gaitsearch.full_model.levels.time_points`); a start that was cut passes its cuts on
(scaled to the new amplitude); where nothing is steep enough to cut, the change is taken as it
is.  Where the levels converge fast, as at slow turnover (lambda
= 100, eps = 6.4, the density from 0.24 to 12.9: the estimate 8e-8, the error 1.7e-9), no
element is cut.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from gaitsearch import memory, progress
from gaitsearch.checks import actuation_amplitude, integer, nonnegative_lam, positive_number
from gaitsearch.controls.control import Control
from gaitsearch.full_model import accuracy, galerkin
from gaitsearch.full_model.elements import (ElementMesh, element_count, mesh_for,
                                           steep_splits)
from gaitsearch.full_model.errors import FullModelError, PeriodicStateError, SolverError
from gaitsearch.full_model.levels import (P_START, P_STEP, converges_slowly,  # noqa: F401
                                          first_level, level, level_change, next_level,
                                          time_points)
from gaitsearch.full_model.newton import (MAX_ITERATIONS, NEWTON_TOL, Factorization,
                                          SpaceTime, solve)
from gaitsearch.full_model.nodal_drive import check_control, harmonics, negated
from gaitsearch.interrupts import interruptible
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.kernel_cache import note_first_compile
from gaitsearch.weak.segment.control import SegmentControl

DEFAULT_TOL = 1e-4
"""The default ``tol`` of :func:`periodic_state`: two resolution levels agree to it; its true
errors against the independent reference are on the Performance page
(``benchmarks/bench_full_model_reference.py``)."""
#: MAX_LEVELS caps the resolution ladder (a tolerance it cannot meet ends in an error);
#: CONTINUATION the fractions of eps solved in turn from rest, STEPS_FROM_START the geometric
#: steps in eps from a given start: both trade solves against Newton's reach (tuned: see
#: docs/tuning.md)
MAX_LEVELS = 8
CONTINUATION = (0.25, 0.5, 1.0)
STEPS_FROM_START = 4
FINITE_VOLUME_OPTIONS = {
    "tableau": "the solver has no time stepper (Fourier collocation in time)",
    "rho0": "start Newton from a nearby state with start=FullModelSolution",
    "max_periods": "the periodic state is solved directly (Newton), not by period maps; "
                   "bound Newton with max_iterations",
    "max_halvings": "there are no time steps to halve",
    "anderson": "the periodic state is solved directly (Newton), not by Anderson-"
                "accelerated period maps",
    "newton_maxit": "bound Newton with max_iterations",
    "cells": "the grid in y is the degree p on the control's elements: grid=(Nt, p)",
}


def check_options(options):
    """TypeError naming an option of the removed finite-volume time stepper and what replaces
    it here, or any other unknown option."""
    for name in options:
        if name in FINITE_VOLUME_OPTIONS:
            raise TypeError(f"full model: option {name!r} belongs to the removed "
                            f"finite-volume time stepper: {FINITE_VOLUME_OPTIONS[name]}")
        raise TypeError(f"full model: unknown option {name!r}")


@dataclass(frozen=True)
class FullModelSolution:
    """The periodic state of the full model (eqs. (12), (13)) for one control.

    Attributes
    ----------
    mean_V : float
        ``<V>``, the mean edge velocity over one period (eq. (24): P = <V>).
    t : ndarray (Nt,)
        Time points ``t_n = n T / Nt`` of the period (Nt odd).
    V : ndarray (Nt,)
        Edge velocity V(t_n) = -d_y w at the seam (eq. (13)).
    y : ndarray (N,)
        The nodes (node 0 the seam, y = -1/2).
    rho : ndarray (Nt, N)
        ``rho / rho_tilde`` at (t_n, y_j).
    deviation : ndarray (Nt, N)
        ``rho / rho_tilde - 1`` to full relative precision.
    eps, lam : float
    grid : (Nt, N)
    mesh : ElementMesh
        The elements and their degree.
    iterations, gmres_iterations : int
        Newton iterations and GMRES iterations (all levels).
    residual : float
        Largest scaled residual (units of ``dv/dt``) of the returned state.
    mass : float
        ``integral of rho / rho_tilde dy`` at t = 0: 1 at lam = 0; as lam -> 0+ it tends to
        ``<int dy / r>`` of the lam = 0 state (:mod:`~gaitsearch.full_model.newton`).
    cost_mech, cost_chem : float
        The full-model actuation cost (section IV, eq. (18)), mechanical and chemical
        parts; ``cost / eps**2 -> C2`` (eq. (23)).
    error_estimate : float or None
        Relative error estimate of ``<V>`` and the cost (the larger): the change from the
        level before (module docstring); None on a given grid.
    levels : tuple
        ``(Nt, p, mean_V, cost)`` of every level solved.
    control : Control or SegmentControl
    factorizations : int
        Preconditioner factorisations built (all levels).
    factorization : Factorization or None
        The factorised preconditioner of the last Newton iterations, on this grid
        (:class:`~gaitsearch.full_model.newton.Factorization`): a solve on the same grid
        started from this solution (``start=``) and :func:`~gaitsearch.full_model.
        periodic_adjoint.solution_gradient` use it while it serves, instead of factoring
        afresh (:mod:`~gaitsearch.full_model.newton`).
    """

    mean_V: float
    t: np.ndarray
    V: np.ndarray
    y: np.ndarray
    rho: np.ndarray
    deviation: np.ndarray
    eps: float
    lam: float
    grid: tuple
    mesh: ElementMesh
    iterations: int
    gmres_iterations: int
    residual: float
    mass: float
    cost_mech: float
    cost_chem: float
    error_estimate: Optional[float] = None
    levels: tuple = ()
    control: Optional[Union[Control, SegmentControl]] = field(default=None, repr=False,
                                                              compare=False)
    factorizations: int = 0
    factorization: Optional[Factorization] = field(default=None, repr=False, compare=False)

    @property
    def P2_estimate(self) -> float:
        """``<V> / eps**2``, which tends to P2 (eq. (27)) as eps -> 0."""
        return self.mean_V / self.eps**2

    @property
    def mean_V_floor(self) -> float:
        """The accuracy floor of :attr:`mean_V` (:func:`.accuracy.mean_V_floor`)."""
        return accuracy.mean_V_floor(self)

    @property
    def cost(self) -> float:
        """Full-model cost C = cost_mech + cost_chem; ``C / eps**2 -> C2`` (eq. (23))."""
        return self.cost_mech + self.cost_chem

    @property
    def C2_estimate(self) -> float:
        """``C / eps**2``, which tends to C2 (eq. (23)) as eps -> 0."""
        return self.cost / self.eps**2

    @property
    def rho_min(self) -> float:
        """Smallest ``rho / rho_tilde`` at the nodes and time points."""
        return float(self.rho.min())

    @property
    def rho_max(self) -> float:
        """Largest ``rho / rho_tilde`` at the nodes and time points."""
        return float(self.rho.max())

    def at_times(self, t):
        """``(deviation, V)`` at the times t (any, in units of the period's time): the
        trigonometric interpolants of the time points, which are the discrete solution itself
        (Fourier collocation); shapes (len(t), N) and (len(t),)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        omega = 2.0 * math.pi / (self.t[1] * self.t.size) if self.t.size > 1 else 1.0
        return (trigonometric_values(self.deviation, omega, t),
                trigonometric_values(self.V, omega, t))


def trigonometric_values(a, omega, t):
    """The trigonometric interpolant of the samples ``a`` (n odd, ...) at ``t_j = j T / n``,
    ``T = 2 pi / omega``, evaluated at the times t: shape (len(t), ...)."""
    n = a.shape[0]
    A = np.fft.rfft(a, axis=0) / n
    k = np.arange(A.shape[0])
    e = np.exp(1j * omega * np.outer(t, k))
    e[:, 1:] *= 2.0
    return np.real(np.tensordot(e, A, axes=(1, 0)))


def check_grid(grid, ctrl, lam=0.0):
    """``(Nt, mesh)`` from ``(Nt, ElementMesh)`` or ``(Nt, p)`` (the control's elements,
    :func:`~gaitsearch.full_model.elements.mesh_for`)."""
    try:
        Nt, m = grid
    except (TypeError, ValueError):
        raise ValueError(f"grid must be a pair (Nt, p) or (Nt, ElementMesh), got {grid!r}") \
            from None
    Nt = integer("Nt", Nt, 3)
    if Nt % 2 == 0:
        raise ValueError(f"Nt must be odd (Fourier collocation in time), got {Nt}")
    K = harmonics(ctrl)
    if Nt < 2 * K + 1:
        raise ValueError(f"Nt = {Nt} time points under-resolve harmonic K = {K}: use "
                         "Nt >= 2 K + 1")
    if isinstance(m, ElementMesh):
        E, p = m.E, m.p
    else:
        E, p = element_count(ctrl, lam), integer("p", m, 2)
    memory.require(f"the full model on Nt = {Nt} time points and degree p = {p} on {E} "
                   f"elements", memory.full_model_bytes(Nt, E, p), "use a coarser grid")
    mesh = m if isinstance(m, ElementMesh) else mesh_for(ctrl, p, lam=lam)
    return Nt, mesh


@progress.reported("full_model.periodic_state", unit="step")
@interruptible
@single_threaded_blas
def periodic_state(ctrl, lam, eps, *, tol=DEFAULT_TOL, grid=None, start=None,
                   rho_floor=1e-6, rho_ceiling=1e6, newton_tol=NEWTON_TOL,
                   max_iterations=MAX_ITERATIONS, **other) -> FullModelSolution:
    """Periodic state of the full model driven by ``eps*s1`` and ``eps*u1``: <V>, V(t), rho(y, t).

    Solves eq. (12) with its boundary conditions eq. (13), in the flux form (1) of
    :mod:`gaitsearch.full_model`, by Galerkin spectral elements in y on the control's own
    elements and Fourier collocation in t, the periodic state directly (Newton's method with
    preconditioned GMRES; :mod:`~gaitsearch.full_model.newton`), on one BLAS thread (its dense
    blocks are small: :mod:`gaitsearch.linalg.threads`).

    The keyword ``progress`` (None: when stderr is a terminal; True; False) shows a bar of
    the resolution levels (with the change between the last two against ``tol``) and of
    Newton's steps (with the residual) (:mod:`gaitsearch.progress`).

    Parameters
    ----------
    ctrl : Control or SegmentControl
        The first-order controls (s1, u1); the model is driven by ``s = eps s1`` and
        ``u = mu rho_tilde = eps u1``.
    lam : float >= 0
        Turnover ratio lambda = 1 / (tau rho_tilde^2) (eq. (16)).
    eps : float > 0
        Actuation amplitude.
    tol : float
        Relative tolerance on ``<V>`` and the cost: levels are refined until two agree to
        tol (module docstring); the result's ``error_estimate`` says how far they were.
    grid : (Nt, p) or (Nt, ElementMesh), optional
        Solve on this grid only (Nt odd time points; degree p on the control's elements).
    start : FullModelSolution, optional
        A periodic state of a nearby problem (another eps or control) to start Newton from.
    rho_floor, rho_ceiling : float
        ``rho / rho_tilde`` must stay in (rho_floor, rho_ceiling), else DensityCollapseError or
        DensityBlowUpError.
    newton_tol : float
        Newton stops when its update is below this relative to the state.
    max_iterations : int
        Newton iterations at most (per level).
    **other
        An option of the removed finite-volume time stepper (``tableau``, ``rho0``,
        ``max_periods``, ...) raises TypeError saying what replaces it.

    Returns
    -------
    FullModelSolution

    Raises
    ------
    DensityCollapseError, DensityBlowUpError
        rho left (rho_floor, rho_ceiling).
    SolverError
        Newton's method failed (even by continuation in eps from a quarter of it).
    PeriodicStateError
        The resolution levels did not agree to ``tol``.

    Examples
    --------
    >>> import gaitsearch as gs
    >>> from gaitsearch import full_model
    >>> sol = full_model.periodic_state(gs.limits.travelling_wave(), 0.0, 0.5, grid=(9, 8))
    >>> sol.rho.shape, round(sol.mass, 12), sol.rho_min > 0.9
    ((9, 32), 1.0, True)
    """
    check_options(other)
    note_first_compile("full-model", galerkin.element_terms)
    ctrl = check_control(ctrl)
    lam, eps = nonnegative_lam(lam), actuation_amplitude(eps)
    tol = positive_number("tol", tol)
    opts = dict(newton_tol=positive_number("newton_tol", newton_tol),
                max_iterations=integer("max_iterations", max_iterations, 1),
                rho_floor=positive_number("rho_floor", rho_floor, 1.0),
                rho_ceiling=float(rho_ceiling))
    if not opts["rho_ceiling"] > 1.0:
        raise ValueError(f"rho_ceiling must be > 1, got {rho_ceiling!r}")
    if grid is not None:
        Nt, mesh = check_grid(grid, ctrl, lam)
        st = SpaceTime(ctrl, lam, eps, mesh, Nt)
        X, it, kry = _solve(st, start, opts)
        return _solution(st, X, it, kry, None, ((Nt, mesh.p),), st.factorizations)
    j = first_level(tol)
    prev, levels, its, krys, facs, est = None, [], 0, 0, 0, math.inf
    base = mesh_for(ctrl, P_START, lam=lam)
    counts = (steep_splits(start, base, eps / start.eps)
              if start is not None and start.mesh.E > base.E else np.ones(base.E, dtype=int))
    changes, compared, jump = [], None, start   # changes so far, the level compared with
    for _ in range(MAX_LEVELS):
        Nt, p = level(ctrl, eps, j, refined=counts.max() > 1)
        mesh = mesh_for(ctrl, p, lam=lam)
        mesh = mesh.refined(counts) if counts.max() > 1 else mesh
        progress.stage(f"level {len(levels) + 1} (Nt = {Nt}, p = {p}, {mesh.E} elements"
                       + (f"; change {est:.1e}, tol {tol:g})" if levels[1:] else ")"))
        st = SpaceTime(ctrl, lam, eps, mesh, Nt)
        X, it, kry = _solve(st, prev if prev is not None else start, opts)
        its, krys, facs = its + it, krys + kry, facs + st.factorizations
        sol = _solution(st, X, its, krys, None, (), facs)
        levels.append((Nt, p, sol.mean_V, sol.cost))
        if compared is not None:
            est = level_change(sol, compared)
            slow = converges_slowly(est, changes, tol)
            changes.append(est)
            cut = np.maximum(counts, steep_splits(sol, base))
            if slow and np.any(cut > counts):   # levels again from the first, on cut elements
                counts, changes, j, jump = cut, [], first_level(tol), None
                prev, compared = sol, None
                continue
            if est <= tol:
                return _solution(st, X, its, krys, est, tuple(levels), facs)
            counts = cut if counts.max() > 1 else counts
        prev, compared, j = sol, sol, next_level(j, jump)
    raise PeriodicStateError(f"full model: {MAX_LEVELS} resolution levels did not agree to tol = "
                      f"{tol:g} (last change {est:.3g}) for eps = {eps:g}, lam = {lam:g}")


def _solve(st, start, opts):
    """Newton from ``start`` (resampled) or from zero; that failing, by continuation in eps:
    from zero through a quarter and a half of eps, from a start at another amplitude through
    :data:`STEPS_FROM_START` geometric steps from its eps (each solution scaled to start the
    next, :func:`scaled`)."""
    X0 = None if start is None else resample(start, st)
    try:
        return solve(st, X0, factorization=None if start is None else start.factorization,
                     **opts)
    except SolverError:
        if start is not None and start.eps == st.eps:
            raise
    if start is None:
        X, prev, amplitudes = None, None, [f * st.eps for f in CONTINUATION]
    else:
        prev = start.eps
        X = resample(start, SpaceTime(st.ctrl, st.lam, prev, st.mesh, st.Nt))
        ratio = st.eps / prev
        amplitudes = [prev * ratio ** (k / STEPS_FROM_START)
                      for k in range(1, STEPS_FROM_START + 1)]
        amplitudes[-1] = st.eps
    its = krys = 0
    factorization = None if start is None else start.factorization   # not the failed one's
    for a in amplitudes:
        sub = SpaceTime(st.ctrl, st.lam, a, st.mesh, st.Nt)
        X0 = None
        if X is not None:
            v, V, _ = sub.unpack(X)
            X0 = sub.pack(*scaled(v, V, a / prev))
        X, it, kry = solve(sub, X0, factorization=factorization, **opts)
        its, krys, prev, factorization = its + it, krys + kry, a, sub.pre
        st.pre, st.factorizations = sub.pre, st.factorizations + sub.factorizations
    return X, its, krys


def resample(sol: FullModelSolution, st: SpaceTime) -> np.ndarray:
    """The unknowns of ``sol`` on the grid of ``st``: ``log r`` in t by Fourier interpolation,
    in y by the element polynomials (the same elements; the log keeps the density positive
    between the nodes where it varies by a large factor), scaled to the amplitude of ``st``
    (:func:`scaled`)."""
    ell, V = np.log1p(sol.deviation), sol.V
    if sol.mesh.E == st.mesh.E and np.array_equal(sol.mesh.d_start, st.mesh.d_start):
        ell = sol.mesh.interpolate(ell, st.mesh)
    else:
        ell = np.array([np.interp(st.mesh.y, np.r_[sol.y, 0.5], np.r_[row, row[0]])
                        for row in ell])
    ell, V = _fourier_resample(ell, st.Nt), _fourier_resample(V, st.Nt)
    return st.pack(*scaled(np.expm1(ell), V, st.eps / sol.eps))


def scaled(v, V, f):
    """A state for the amplitude f times that of ``(v, V)``: ``log r`` and V scaled by f (the
    first order of both is linear in eps), so the density stays positive."""
    return np.expm1(f * np.log1p(v)), f * V


def _fourier_resample(a, Nt):
    """Samples ``a`` (n odd, ...) of a trigonometric polynomial at Nt (odd) points."""
    n = a.shape[0]
    if n == Nt:
        return a.copy()
    A = np.fft.rfft(a, axis=0) / n
    m = (Nt + 1) // 2
    B = np.zeros((m,) + A.shape[1:], dtype=complex)
    k = min(m, A.shape[0])
    B[:k] = A[:k]
    return np.fft.irfft(B * Nt, n=Nt, axis=0)


def _solution(st, X, its, krys, est, levels, factorizations):
    v, V, _ = st.unpack(X)
    v, V = np.ascontiguousarray(v), np.ascontiguousarray(V)
    st.terms(X, jacobian=False)
    R = st.scale * st.residual(X)
    mech, chem = costs(st, v, V)
    return FullModelSolution(
        mean_V=float(V.mean()), t=st.t, V=V.copy(), y=st.mesh.y.copy(), rho=1.0 + v,
        deviation=v.copy(), eps=st.eps, lam=st.lam, grid=(st.Nt, st.N), mesh=st.mesh,
        iterations=its, gmres_iterations=krys, residual=float(np.abs(R).max()),
        mass=float(st.W @ (1.0 + v[0])), cost_mech=mech, cost_chem=chem, error_estimate=est,
        levels=levels, control=st.ctrl, factorizations=factorizations, factorization=st.pre)


def costs(st, v, V):
    """``(C_mech, C_chem)``, the period means of :func:`~gaitsearch.full_model.galerkin.
    cost_terms`' densities."""
    Nt, N = v.shape
    E, P1 = st.mesh.E, st.mesh.p + 1
    mech, chem = np.empty(Nt), np.empty(Nt)
    z2, z1 = np.empty((Nt, N)), np.empty(Nt)
    zsp, zu = np.empty((2, Nt, E, P1)), np.empty((Nt, E, P1))
    galerkin.cost_terms(v, V, st.sp, st.u, st.ut, st.Dref, st.wref, st.h, False, mech, chem,
                        z2, z2, z1, zsp, zu, zu)
    return float(mech.mean()), (float(chem.mean()) if st.lam else 0.0)


def mean_velocity(ctrl, lam, eps, **options) -> float:
    """``<V>`` over a period of the full model (eq. (12), eq. (13)) driven by
    ``eps*s1`` and ``eps*u1``, at its periodic state; ``<V>/eps**2 -> P2`` as eps -> 0.
    At or below its accuracy floor ``<V>`` is 0, with a warning (:mod:`.accuracy`).

    Parameters
    ----------
    ctrl : Control or SegmentControl
        A SegmentControl (e.g. ``gs.continuum_optimum(lam).control``) drives the model by its
        own fields on elements at its own knots (:mod:`~gaitsearch.full_model.nodal_drive`).
    lam : float >= 0
    eps : float > 0
    **options
        Passed to :func:`periodic_state` (``tol``, ``grid``, ...).

    Examples
    --------
    >>> import gaitsearch as gs
    >>> from gaitsearch import full_model
    >>> V = full_model.mean_velocity(gs.limits.travelling_wave(), 0.0, 0.1)
    >>> round(V / 0.1**2, 3)
    0.08
    """
    return accuracy.checked_mean_V(periodic_state(ctrl, lam, eps, **options), stacklevel=4)


def weak_limit(ctrl, lam, *, grid=None, eps=1e-2, **options) -> float:
    """P2 of this discretisation: ``lim <V>/eps**2`` as eps -> 0 on a fixed grid.

    Estimated as ``(<V>(eps) + <V>(-eps)) / (2 eps**2)`` (the control ``-s1, -u1`` gives
    ``<V>(-eps)``) on one grid (default: the one :func:`periodic_state` reaches at this eps),
    which cancels the odd orders in eps and leaves an O(eps**2) error (a few 1e-6 relative at
    the default eps = 1e-2 for the gaits of the paper's ansatz).  Comparing ``<V>/eps**2``
    with it on the same grid separates the finite-amplitude effect from the grid error.
    """
    eps = actuation_amplitude(eps)
    if grid is None:
        sol = periodic_state(ctrl, lam, eps, **options)
        grid = (sol.grid[0], sol.mesh)
    else:
        sol = periodic_state(ctrl, lam, eps, grid=grid, **options)
    minus = periodic_state(negated(ctrl), lam, eps, grid=grid, **options).mean_V
    return (sol.mean_V + minus) / (2 * eps**2)


__all__ = ["FullModelSolution", "periodic_state", "mean_velocity", "weak_limit", "resample",
           "FullModelError"]
