"""The periodic state of the full model: the period map iterated to its fixed point.

:func:`periodic_state` works in named steps: check the options (:func:`_options`), build the
semi-discretisation and the start state, iterate the period map (:class:`_PeriodMap`, which
turns kernel failures into the errors of :mod:`gaitsearch.full_model.errors`) with Anderson
acceleration (:func:`anderson_step`), stop by the scale-aware rule of :class:`_Stopping`, and
package the result (:class:`FullModelSolution`).

Stopping rule
-------------
The state is periodic when the defect ``delta = max |Phi(v) - v|`` is at most ``tol * eps**2``
(``tol = 1e-9`` by default; ``<V> ~ eps**2 P2``, and a defect delta changes ``<V>`` by about
``delta / (mu T dc_seam)``, mu ~ 4 pi^2 + lam the slowest decay rate: at most a few 1e-6
relative at the defaults, estimated).  The state is the deviation v = r - 1, so the defect's round-off floor scales with
eps (measured: 7e-19 at eps = 1e-4, where ``tol eps^2 = 1e-17``); with r itself it was a fixed
~3e-14, above ``tol eps^2`` for eps < 0.01.  Where a tolerance lies below what one period can
reach anyway, the period map is iterated until the defect stagnates: the state is accepted as
periodic at round-off when the defect has not fallen by a factor 2 over
``STAGNATION_PERIODS`` periods and is below the round-off bound ``ROUNDOFF_FACTOR * u * Nt *
max |v|`` (u the unit round-off); :attr:`FullModelSolution.residual` records the defect reached
and ``converged`` says which criterion ended the iteration.  A defect that stagnates above that
bound means the period map is not converging: PeriodicStateError, saying the defect reached and
what to change (never an option that is already on).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from gaitsearch.checks import integer, nonnegative_lam, positive_number
from gaitsearch.controls.control import Control
from gaitsearch.full_model import drive, kernels
from gaitsearch.full_model.errors import (DensityBlowUpError, DensityCollapseError,
                                          PeriodicStateError, SolverError)
from gaitsearch.full_model.grid import CellGrid
from gaitsearch.full_model.resolution import (DEFAULT_TOL, default_grid, default_steps,
                                              time_sharpness)
from gaitsearch.full_model.semidiscrete import (DEFAULT_TABLEAU, NEWTON_MAXIT,
                                                SemiDiscretisation, check_cells, check_control,
                                                check_eps, check_tableau)
from gaitsearch.interrupts import interruptible
from gaitsearch.kernel_cache import note_first_compile
from gaitsearch.weak.segment.control import SegmentControl

STAGNATION_PERIODS = 4
MAX_DOUBLINGS = 4
ROUNDOFF_FACTOR = 64.0
UNIT_ROUNDOFF = np.finfo(float).eps / 2


@dataclass(frozen=True)
class FullModelSolution:
    """The periodic state of the full model (eqs. (12), (13)) for one control.

    Attributes
    ----------
    mean_V : float
        ``<V>``, the mean edge velocity over one period (eq. (24): P = <V>).
    t : ndarray (Nt,)
        Step points ``t_n = n T / Nt`` of the period.
    V : ndarray (Nt,)
        Edge velocity V(t_n) = -d_y w at the seam (eq. (13)).
    y : ndarray (Ny,)
        Cell centres.
    rho : ndarray (Nt, Ny)
        ``rho / rho_tilde`` at (t_n, y_j).
    eps, lam : float
    grid : (Nt, Ny)
    periods : int
        Period maps evaluated to reach the periodic state (the last one included).
    residual : float
        ``max |Phi(r) - r|`` of the returned state (the periodicity defect).
    mass : float
        ``integral of rho / rho_tilde dy`` at t = 0 (conserved, = 1, at lam = 0).
    max_substeps : int
        Most substeps one time step needed (1 unless Newton's method failed on a full step,
        which happens only when the grid is too coarse in time for the amplitude).
    cost_mech, cost_chem : float
        The full-model actuation cost (section IV, eq. (18)), mechanical and chemical
        parts (:meth:`SemiDiscretisation.cost`); ``cost / eps**2 -> C2`` (eq. (23)).
    converged : str
        ``"tol"`` (defect <= tol eps**2) or ``"roundoff"`` (stagnated at round-off, module
        docstring).
    cells : CellGrid
        The grid in y.
    deviation : ndarray (Ny,)
        ``rho / rho_tilde - 1`` at t = 0, to full relative precision (what the kernels
        integrate; ``rho[0] - 1`` loses digits at small eps).
    tableau : ndarray (S, S)
        The Butcher matrix of the steps (:data:`~gaitsearch.full_model.semidiscrete.
        DEFAULT_TABLEAU`, ESDIRK4, unless ``periodic_state`` was given another).
    """

    mean_V: float
    t: np.ndarray
    V: np.ndarray
    y: np.ndarray
    rho: np.ndarray
    eps: float
    lam: float
    grid: tuple
    periods: int
    residual: float
    mass: float
    max_substeps: int = 1
    cost_mech: float = float("nan")
    cost_chem: float = float("nan")
    converged: str = "tol"
    cells: Optional[CellGrid] = field(default=None, repr=False, compare=False)
    deviation: Optional[np.ndarray] = field(default=None, repr=False, compare=False)
    control: Optional[Union[Control, SegmentControl]] = field(default=None, repr=False,
                                                              compare=False)
    tableau: np.ndarray = field(default_factory=lambda: DEFAULT_TABLEAU, repr=False,
                                compare=False)

    @property
    def P2_estimate(self) -> float:
        """``<V> / eps**2``, which tends to P2 (eq. (27)) as eps -> 0."""
        return self.mean_V / self.eps**2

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
        """Smallest ``rho / rho_tilde`` over the period (at the step points)."""
        return float(self.rho.min())

    @property
    def rho_max(self) -> float:
        """Largest ``rho / rho_tilde`` over the period (at the step points)."""
        return float(self.rho.max())


def anderson_step(X, Gs, depth):
    """Anderson-accelerated next iterate from the histories of iterates X and images Gs
    (type II: minimise the combined residual; the coefficients sum to one, so the mass of the
    images, conserved at lam = 0, is kept)."""
    m = min(depth, len(X) - 1)
    if m == 0:
        return Gs[-1]
    X, Gs = X[-m - 1:], Gs[-m - 1:]
    f = [g - x for x, g in zip(X, Gs)]
    dF = np.stack([f[i + 1] - f[i] for i in range(m)], axis=1)
    dG = np.stack([Gs[i + 1] - Gs[i] for i in range(m)], axis=1)
    gamma, *_ = np.linalg.lstsq(dF, f[-1], rcond=1e-12)
    return Gs[-1] - dG @ gamma


def _options(tol, rho_floor, rho_ceiling, max_periods, newton_tol, newton_maxit, max_halvings,
             anderson, tableau=None):
    """The solver options, checked."""
    rho_ceiling = float(rho_ceiling)
    if not rho_ceiling > 1.0:
        raise ValueError(f"rho_ceiling must be > 1, got {rho_ceiling!r}")
    return dict(tol=positive_number("tol", tol),
                rho_floor=positive_number("rho_floor", rho_floor, 1.0), rho_ceiling=rho_ceiling,
                max_periods=integer("max_periods", max_periods, 1),
                newton_tol=positive_number("newton_tol", newton_tol),
                newton_maxit=integer("newton_maxit", newton_maxit, 1),
                max_halvings=integer("max_halvings", max_halvings, 0),
                anderson=integer("anderson", anderson, 0),
                tableau=check_tableau(DEFAULT_TABLEAU if tableau is None else tableau))


def check_grid(grid, ctrl):
    """``(Nt, cells)`` with cells an integer (uniform) or a CellGrid; enough steps and cells for
    the control's harmonics and modes."""
    try:
        Nt, cells = grid
    except (TypeError, ValueError):
        raise ValueError(f"grid must be a pair (Nt, Ny) or (Nt, CellGrid), got {grid!r}") from None
    Nt = integer("Nt", Nt, 4)
    K = drive.harmonics(ctrl)
    if Nt < 4 * K:
        raise ValueError(f"Nt = {Nt} steps per period under-resolve harmonic K = {K}: use "
                         "Nt >= 4 K")
    return Nt, check_cells(cells, ctrl)


def _initial_state(rho0, Ny):
    """The start deviation ``v = rho0 - 1`` (0 without rho0)."""
    if rho0 is None:
        return np.zeros(Ny)
    x = np.array(rho0, dtype=float)
    if x.shape != (Ny,):
        raise ValueError(f"rho0 must have shape ({Ny},), got {x.shape}")
    if not np.all(np.isfinite(x)) or x.min() <= 0:
        raise ValueError("rho0 must be finite and positive")
    return x - 1.0


class _PeriodMap:
    """``r -> Phi(r)``, one period of Nt steps; kernel failures become the module's errors."""

    def __init__(self, sd, Nt, opts):
        self.sd, self.Nt, self.opts = sd, Nt, opts
        self.substeps = 1
        self.calls = 0

    def __call__(self, x):
        sd, Nt, o = self.sd, self.Nt, self.opts
        g, V, rho, status, info = sd.advance(
            x, Nt, newton_tol=o["newton_tol"], newton_maxit=o["newton_maxit"],
            max_halvings=o["max_halvings"], rho_floor=o["rho_floor"],
            rho_ceiling=o["rho_ceiling"], tableau=o["tableau"])
        self.calls += 1
        if status != kernels.OK:
            self._raise(status, info)
        self.substeps = max(self.substeps, int(info[3]))
        return g, V, rho

    def _raise(self, status, info):
        sd, Nt, o = self.sd, self.Nt, self.opts
        dt = sd.period / Nt
        n, k = int(info[0]), int(info[1])
        where = f"y = {sd.y[k]:.4f}, t = {n * dt:.4g} (step {n} of {Nt})"
        eps, lam = sd.eps, sd.lam
        if status in (kernels.COLLAPSE, kernels.BLOWUP):
            collapse = status == kernels.COLLAPSE
            cls = DensityCollapseError if collapse else DensityBlowUpError
            what = (f"fell to {info[2]:.3g} <= rho_floor = {o['rho_floor']:g}" if collapse
                    else f"rose to {info[2]:.3g} >= rho_ceiling = {o['rho_ceiling']:g}")
            raise cls(f"full model: rho/rho_tilde {what} at {where}, for eps = {eps:g}, "
                      f"lam = {lam:g}: the control is too strong for the model; reduce eps",
                      eps, lam, n * dt, float(sd.y[k]), float(info[2]))
        raise SolverError(f"full model: Newton's method failed at t = {n * dt:.4g} (step {n} of "
                          f"{Nt}) even on 2**{o['max_halvings']} substeps, for eps = {eps:g}, "
                          f"lam = {lam:g}, grid = ({Nt}, {sd.Ny}) (min rho/rho_tilde there "
                          f"{info[2]:.3g}): the amplitude is too large for this grid; use more "
                          "time steps (grid) or more substeps (max_halvings)")


class _Stopping:
    """The scale-aware stopping rule of the module docstring."""

    def __init__(self, atol, Nt):
        self.atol, self.Nt = atol, Nt
        self.history = []

    def roundoff_bound(self, x):
        return ROUNDOFF_FACTOR * UNIT_ROUNDOFF * self.Nt * float(np.max(np.abs(x)))

    def __call__(self, residual, x):
        """``"tol"``, ``"roundoff"`` or None (go on)."""
        self.history.append(residual)
        if residual <= self.atol:
            return "tol"
        h = self.history
        if (len(h) > STAGNATION_PERIODS and residual > 0.5 * min(h[:-STAGNATION_PERIODS])
                and residual <= self.roundoff_bound(x)):
            return "roundoff"
        return None

    def failure(self, x, max_periods, anderson, sd):
        """PeriodicStateError saying the defect reached and what to change (never an option
        that is already on)."""
        h = self.history
        best = min(h)
        stalled = len(h) > STAGNATION_PERIODS and min(h[-STAGNATION_PERIODS:]) > 0.5 * min(
            h[:-STAGNATION_PERIODS])
        if not stalled:
            advice = f"the defect is still falling: raise max_periods (now {max_periods})"
            if not anderson:
                advice += " or use anderson > 0"
        elif not anderson:
            advice = "the plain iteration stalls: use anderson > 0"
        else:
            advice = (f"the defect stalls at {best:.3g}, above the round-off bound "
                      f"{self.roundoff_bound(x):.3g}: raise tol to at least "
                      f"{2 * best / sd.eps**2:.2g}, or change anderson (now {anderson})")
        return PeriodicStateError(
            f"full model: no periodic state after {len(h)} periods (periodicity defect "
            f"{h[-1]:.3g}, smallest {best:.3g}, > {self.atol:.3g} = tol eps^2) for eps = "
            f"{sd.eps:g}, lam = {sd.lam:g}; {advice}")


@interruptible
def periodic_state(ctrl, lam, eps, *, grid=None, tol=1e-9, max_periods=200,
                   rho_floor=1e-6, rho_ceiling=1e6, newton_tol=1e-12,
                   newton_maxit=NEWTON_MAXIT, max_halvings=10, anderson=3, rho0=None,
                   tableau=None) -> FullModelSolution:
    """Periodic state of the full model driven by ``eps*s1`` and ``eps*u1``: <V>, V(t), rho(y, t).

    Solves eq. (12) with its boundary conditions eq. (13), in the flux form (1) of
    :mod:`gaitsearch.full_model`, by finite volumes in y and the ESDIRK4 time stepper (stage
    order 2), and iterates the period map (Anderson-accelerated) from ``rho = rho_tilde`` until
    the defect ``max |Phi(r) - r|`` is below ``tol * eps**2`` or stagnates at round-off (module
    docstring).

    Parameters
    ----------
    ctrl : Control or SegmentControl
        The first-order controls (s1, u1); the model is driven by ``s = eps s1`` and
        ``u = mu rho_tilde = eps u1``.
    lam : float >= 0
        Turnover ratio lambda = 1 / (tau rho_tilde^2) (eq. (16)).
    eps : float > 0
        Actuation amplitude.
    grid : (Nt, Ny) or (Nt, CellGrid), optional
        Time steps per period and cells (an integer: uniform cells); default
        :func:`default_grid` at ``tol = 1e-4`` on ``<V>`` (graded towards the seam for the
        control and lambda; the steps from an error model of ESDIRK4 in ``lam T``), and where the
        periodic state on it has a density of log range ``log(rho_max / rho_min) > 1.5`` (large
        eps), solved again, from that state, on more steps, doubled until ``<V>`` settles
        (:func:`resolve_steps`; :mod:`~gaitsearch.full_model.resolution`, "Large amplitude").
    tol : float
        Periodicity tolerance, relative to eps**2 (it bounds the error of ``<V>/eps**2`` by
        about tol).
    max_periods : int
        At most this many period maps (PeriodicStateError beyond).
    rho_floor, rho_ceiling : float
        ``rho / rho_tilde`` must stay in (rho_floor, rho_ceiling), else DensityCollapseError or
        DensityBlowUpError.  The exact solution stays positive; a density near zero means the
        control is too strong for the model (and the grid cannot resolve it).
    newton_tol, newton_maxit : float, int
        Newton's method on each stage: stop when the update is below ``newton_tol`` relative to
        ``max(1, r)``, after at most ``newton_maxit`` iterations (default
        :data:`~gaitsearch.full_model.semidiscrete.NEWTON_MAXIT` = 50).
    max_halvings : int
        A step whose Newton iteration fails is retried as 2, 4, ..., 2**max_halvings substeps.
    anderson : int
        Anderson depth for the period map (0: plain iteration).
    rho0 : array (Ny,), optional
        Initial ``rho / rho_tilde`` (e.g. a periodic state at a nearby eps; default 1).  At lam = 0
        its mass is kept, and ``<V>`` does not depend on it.
    tableau : array (S, S), optional
        The stiffly accurate DIRK of the steps (:func:`~gaitsearch.full_model.semidiscrete.
        check_tableau`): ESDIRK4_A (default, stage order 2) or SDIRK4_A (stage order 1).  The default grid's steps are ESDIRK4's
        (:mod:`~gaitsearch.full_model.resolution`); the gradients
        (:mod:`~gaitsearch.full_model.adjoint`) differentiate the solution's own steps.

    Returns
    -------
    FullModelSolution

    Raises
    ------
    DensityCollapseError, DensityBlowUpError
        rho left (rho_floor, rho_ceiling).
    SolverError
        Newton's method failed even on the smallest substep.
    PeriodicStateError
        No periodic state within max_periods.

    Examples
    --------
    >>> import gaitsearch as gs
    >>> from gaitsearch import full_model
    >>> sol = full_model.periodic_state(gs.limits.travelling_wave(), 0.0, 0.5, grid=(32, 128))
    >>> sol.rho.shape, round(sol.mass, 12), sol.rho_min > 0.9
    ((32, 128), 1.0, True)
    """
    note_first_compile("full-model", kernels.integrate_period)
    ctrl = check_control(ctrl)
    lam, eps = nonnegative_lam(lam), check_eps(eps)
    options = dict(tol=tol, max_periods=max_periods, rho_floor=rho_floor,
                   rho_ceiling=rho_ceiling, newton_tol=newton_tol, newton_maxit=newton_maxit,
                   max_halvings=max_halvings, anderson=anderson, tableau=tableau)
    opts = _options(**options)
    if grid is not None:
        return _solve(ctrl, lam, eps, check_grid(grid, ctrl), opts, rho0)
    sol = _solve(ctrl, lam, eps, check_grid(default_grid(ctrl, lam), ctrl), opts, rho0)
    return resolve_steps(sol, **options)


def resolve_steps(sol, resolution_tol=DEFAULT_TOL, **options) -> FullModelSolution:
    """The periodic state of ``sol``'s control, lambda and eps on its cells with the steps its
    amplitude asks for (:mod:`~gaitsearch.full_model.resolution`, "Large amplitude"): ``sol``
    itself where the density's log range ``D = log(rho_max / rho_min)`` is at most 1.5;
    otherwise solved again, from ``sol``'s state, on ``default_steps(ctrl, lam,
    resolution_tol, log_range=D)`` and on twice as many steps, doubling (at most MAX_DOUBLINGS
    times) until ``<V>`` and the cost change by at most ``resolution_tol / 2`` relative; the
    finer of the last two is returned.  ``options`` go to :func:`periodic_state` (not grid, rho0)."""
    D = float(np.log(sol.rho_max / sol.rho_min))
    if time_sharpness(D) == 1.0:
        return sol
    ctrl, cells = sol.control, sol.cells

    def on(Nt, start):
        return periodic_state(ctrl, sol.lam, sol.eps, grid=(Nt, cells),
                              rho0=1.0 + start.deviation, **options)
    Nt = default_steps(ctrl, sol.lam, resolution_tol, log_range=D)
    if Nt > sol.grid[0]:
        sol = on(Nt, sol)
    for _ in range(MAX_DOUBLINGS):
        fine = on(2 * sol.grid[0], sol)
        if (abs(fine.mean_V - sol.mean_V) <= 0.5 * resolution_tol * abs(fine.mean_V)
                and abs(fine.cost - sol.cost) <= 0.5 * resolution_tol * abs(fine.cost)):
            break
        sol = fine
    return fine


def _solve(ctrl, lam, eps, grid, opts, rho0):
    """:func:`periodic_state` on a checked grid."""
    Nt, cells = grid
    sd = SemiDiscretisation(ctrl, lam, eps, cells)
    x = _initial_state(rho0, sd.Ny)
    phi = _PeriodMap(sd, Nt, opts)
    stop = _Stopping(opts["tol"] * eps**2, Nt)
    depth = opts["anderson"]
    X, Gs = [], []
    for _ in range(opts["max_periods"]):
        g, V, rho = phi(x)
        residual = float(np.max(np.abs(g - x)))
        how = stop(residual, x)
        if how is not None:
            return _solution(sd, Nt, x, V, rho, residual, phi, how, ctrl)
        X, Gs = (X + [x])[-(depth + 1):], (Gs + [g])[-(depth + 1):]
        x_new = anderson_step(X, Gs, depth) if depth else g
        if not (np.all(np.isfinite(x_new)) and x_new.min() > -1.0):
            x_new, X, Gs = g, [], []              # the plain iterate is always admissible
        x = x_new
    raise stop.failure(x, opts["max_periods"], depth, sd)


def _solution(sd, Nt, x, V, v, residual, phi, how, ctrl):
    t = np.arange(Nt) * (sd.period / Nt)
    cost_mech, cost_chem = sd.cost(t, v)
    return FullModelSolution(
        mean_V=float(V.mean()), t=t, V=V, y=sd.y.copy(), rho=1.0 + v, eps=sd.eps, lam=sd.lam,
        grid=(Nt, sd.Ny), periods=phi.calls, residual=residual, mass=1.0 + sd.mass(x),
        max_substeps=phi.substeps, cost_mech=cost_mech, cost_chem=cost_chem, converged=how,
        cells=sd.grid, deviation=x.copy(), control=ctrl, tableau=phi.opts["tableau"])


@interruptible
def mean_velocity(ctrl, lam, eps, **options) -> float:
    """``<V>`` over a period of the full model (eq. (12), eq. (13)) driven by
    ``eps*s1`` and ``eps*u1``, at its periodic state; ``<V>/eps**2 -> P2`` as eps -> 0.

    Parameters
    ----------
    ctrl : Control or SegmentControl
        A SegmentControl (e.g. ``gs.continuum_optimum(lam).control``) drives the model by its
        own fields, sampled at the cell centres (:mod:`~gaitsearch.full_model.drive`), on a
        grid graded to its edge layer (:func:`default_grid`).
    lam : float >= 0
    eps : float > 0
    **options
        Passed to :func:`periodic_state` (``grid=(Nt, Ny)``, ``tol``, ``rho_floor``, ...).

    Examples
    --------
    >>> import gaitsearch as gs
    >>> from gaitsearch import full_model
    >>> V = full_model.mean_velocity(gs.limits.travelling_wave(), 0.0, 0.1)
    >>> round(V / 0.1**2, 3)
    0.08
    """
    return periodic_state(ctrl, lam, eps, **options).mean_V


@interruptible
def weak_limit(ctrl, lam, *, grid=None, eps=1e-2, **options) -> float:
    """P2 of this semi-discretisation: ``lim <V>/eps**2`` as eps -> 0 on a fixed grid.

    Estimated as ``(<V>(eps) + <V>(-eps)) / (2 eps**2)`` (the control ``-s1, -u1`` gives
    ``<V>(-eps)``), both on one grid (default: :func:`periodic_state`'s at this eps, the more
    steps of the two where their density ranges differ), which cancels the odd orders in eps
    and leaves an O(eps**2) error, a few
    1e-6 relative at the default eps = 1e-2 for the gaits of the paper's ansatz (their
    correction is ``<V>/eps**2 = P2 (1 + c eps**2)`` with ``|c| < 0.05``).  Comparing
    ``<V>/eps**2`` with it on the same grid separates the finite-amplitude effect from the grid
    error; it tends to the exact P2 (eq. (27)) at second order in the cell width.
    """
    eps = check_eps(eps)
    if grid is None:         # the default grid at this eps (steps for the density's log range)
        sols = [periodic_state(c, lam, eps, **options) for c in (ctrl, ctrl.scaled(-1.0))]
        Nt = max(s.grid[0] for s in sols)
        if all(s.grid[0] == Nt for s in sols):
            return (sols[0].mean_V + sols[1].mean_V) / (2 * eps**2)
        grid = (Nt, sols[0].cells)
    plus = periodic_state(ctrl, lam, eps, grid=grid, **options).mean_V
    minus = periodic_state(drive.negated(ctrl), lam, eps, grid=grid, **options).mean_V
    return (plus + minus) / (2 * eps**2)
