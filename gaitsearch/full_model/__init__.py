"""The full nonlinear model (eqs. model_nd, model_bc_nd) at finite actuation amplitude.

Everything else in gaitsearch uses the weak-actuation expansion (eqs. expansions, first_order,
second_order_aver, perf_2).  This module solves the model that expansion came from, driven by
``s = eps * s1`` and ``u = eps * u1`` (``mu = u / rho_tilde``), so that ``<V> / eps**2`` can be
compared with P2 and the amplitude where the expansion fails can be found.

Equations
---------
Eq. model_nd with ``f = -d_y s`` and ``mu = u / rho_tilde`` reads, for ``r = rho / rho_tilde``,

    d_t r = d_y J + lam (1/r - 1 + u),      J = d_y r + r (d_y s + V),      (1)

with ``lam = 1 / (tau rho_tilde**2)`` (eq. const_06): dividing eq. model_nd by rho_tilde,
``rho (f - V) - d_y rho = -rho_tilde J`` and ``(1/tau)(1/rho - 1/rho_tilde + mu) / rho_tilde =
lam (1/r - 1 + u)``.  The boundary conditions eq. model_bc_nd (rho equal at both edges, zero flux
``J = 0`` at both edges, which defines V) make it a problem on the circle y in [-1/2, 1/2)
(PAPER-NOTES item 5) with the crawler's edges at the seam y = +-1/2, where

    V(t) = -d_y w at the seam,    w = s + log r.                            (2)

In ``q = log r`` eq. (1) is PAPER-NOTES item 7,
``d_t q = d_yy w + d_y q (d_y w + V) + lam (e^{-2q} - e^{-q} + u e^{-q})``; the flux form (1) is
the one discretised, because it conserves the mass ``mean(r)`` exactly at lam = 0.  Linearised
about r = 1 (``q = eps q1``, ``w1 = s1 + q1``), (1) gives ``d_t q1 = d_yy w1 + lam (u1 - q1)``, i.e.
eq. first_order ``d_t w1 - d_yy w1 + lam w1 = d_t s1 + lam (s1 + u1)``, and at second order eq.
second_order with ``s2 = u2 = 0``; ``tests/test_full_model.py`` checks the first statement on
the discrete right-hand side and the consequence ``<V>/eps**2 -> P2`` on the solutions.

At lam = 0 eq. (1) is homogeneous of degree one in r (a constant factor only shifts w), so the
periodic states form a one-parameter family indexed by the mass and ``<V>`` does not depend on
it; the solver starts from ``rho = rho_tilde`` (mass 1) and keeps the mass fixed.  At lam = 0 the
mean velocity is also a bulk integral, ``<V> = <mean(r f)> / mean(r)`` (integrate ``y`` times (1)
over the body), which the tests use as an independent check of the seam formula (2).

Discretisation
--------------
*Space*: ``Ny`` finite-volume cells of width ``h = 1/Ny`` centred at ``y_j = -1/2 + (j + 1/2) h``,
so that the seam is a cell face.  The flux on the face between cells j and j+1 is the
Scharfetter-Gummel flux ``J = (B(-x) r_{j+1} - B(x) r_j) / h``, ``x = s_{j+1} - s_j + V h``,
``B(x) = x / (e^x - 1)``: second order, exact on the discrete equilibria ``r ~ exp(-s - V y)``,
and a monotone (M-matrix) scheme, so implicit steps keep r > 0.  Zero flux on the seam face
gives ``V = -(w_0 - w_{N-1}) / h`` exactly, the centred (second-order) form of (2).  The
semi-discretisation is an ODE for r alone, with a Jacobian that is tridiagonal plus the two
columns through which r_0 and r_{N-1} set V (a rank-one term).

*Time*: ``Nt`` fixed steps per period of the 5-stage, order-4, L-stable, stiffly accurate SDIRK
of Hairer & Wanner (gamma = 1/4), stable for any lam and any h.  Each stage is solved by Newton's
method with the exact Jacobian, each Newton step by a tridiagonal (Thomas) solve and the
Sherman-Morrison formula for the rank-one V term: O(Ny) work.  Stage derivatives are
re-evaluated as ``F(Y_i)``, so the discrete mass is conserved to round-off at lam = 0.

*Periodic state*: the period map ``r -> Phi(r)`` (one period of time steps) is iterated from
``r = 1`` with Anderson acceleration (depth 3; it removes the slowly decaying uniform mode,
rate lam, that plain iteration would need ~1/(lam T) periods for when lam is small).  The state
is periodic when ``max |Phi(r) - r| <= max(tol * eps**2, 1e-13)`` (default ``tol = 1e-9``;
1e-13 is the round-off level of one period): a residual
``delta`` changes ``<V>`` by about ``delta`` (the slowest transient, mode l = 1, decays at rate
``4 pi^2 + lam``, comparable to ``omega``), and ``<V> ~ eps**2 P2``, so this bounds the error of
``<V>/eps**2`` by about ``1e-9``.  ``<V>`` is the mean of V over the Nt step points of the last
period (spectrally accurate for a periodic V).

Accuracy: second order in ``1/Ny`` and fourth order in ``1/Nt``.  The default grid
(:func:`default_grid`, ``(Nt, Ny) = (96 K, 320 L)``) gives ``<V>`` within 1e-4 relative of its
grid limit for the gaits of the paper's ansatz at amplitude 1 and eps <= 1 (measured by
``benchmarks/bench_full_model.py``).

Examples
--------
>>> import gaitsearch as gs
>>> from gaitsearch import full_model
>>> tw = gs.limits.travelling_wave()
>>> P = full_model.mean_velocity(tw, 0.0, 0.05) / 0.05**2     # -> 1/(4 pi) = 0.0796
>>> abs(P - gs.limits.P2_slow_turnover) < 1e-3
True
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Optional

import numba
import numpy as np

from gaitsearch.controls.control import Control
from gaitsearch.jit import note_first_compile
from gaitsearch.checks import integer, positive_number
from gaitsearch.weak.evaluation import check_lam

__all__ = ["mean_velocity", "periodic_state", "weak_limit", "default_grid", "FullModelSolution",
           "SemiDiscretisation", "FullModelError", "DensityError", "DensityCollapseError",
           "DensityBlowUpError", "SolverError", "PeriodicStateError", "SDIRK4_A", "SDIRK4_C"]

# Hairer & Wanner, Solving ODEs II, Table IV.6.5 ("SDIRK4"): L-stable, stiffly accurate, order 4.
SDIRK4_A = np.array([
    [1 / 4, 0, 0, 0, 0],
    [1 / 2, 1 / 4, 0, 0, 0],
    [17 / 50, -1 / 25, 1 / 4, 0, 0],
    [371 / 1360, -137 / 2720, 15 / 544, 1 / 4, 0],
    [25 / 24, -49 / 48, 125 / 16, -85 / 12, 1 / 4],
])
SDIRK4_C = SDIRK4_A.sum(axis=1)

# status codes of the kernels
_OK, _COLLAPSE, _BLOWUP, _NEWTON = 0, 1, 2, 3
# periodicity defect reachable in double precision: one period of steps with Newton matrices of
# condition ~ 1 + dt/h^2 leaves round-off of a few 1e-14 in r
_ROUNDOFF_FLOOR = 1e-13


# ----------------------------------------------------------------------------------------------
# errors
class FullModelError(RuntimeError):
    """Base class of the full-model solver's failures."""


class DensityError(FullModelError):
    """The density left the range the solver accepts (``rho_floor < rho/rho_tilde <
    rho_ceiling``); the attributes say where and when.

    Attributes
    ----------
    eps, lam : float
    t, y : float
        Time (within the period being integrated) and cell centre of the extreme value.
    rho : float
        The offending value of ``rho / rho_tilde``.
    """

    def __init__(self, message, eps, lam, t, y, rho):
        super().__init__(message)
        self.eps, self.lam, self.t, self.y, self.rho = eps, lam, t, y, rho


class DensityCollapseError(DensityError):
    """The control drives rho towards zero: ``rho/rho_tilde <= rho_floor`` somewhere."""


class DensityBlowUpError(DensityError):
    """The control drives rho without bound (at lam > 0 the reaction has no positive
    equilibrium where ``u >= 1``): ``rho/rho_tilde >= rho_ceiling`` somewhere."""


class SolverError(FullModelError):
    """Newton's method failed on an implicit stage (time step too large for the nonlinearity)."""


class PeriodicStateError(FullModelError):
    """The period map did not reach the periodic state within ``max_periods`` periods."""


# ----------------------------------------------------------------------------------------------
# compiled kernels: module level, every parameter an argument (compiled once per signature)
@numba.njit(cache=True)
def _bern(x):
    """Bernoulli function ``B(x) = x / (e^x - 1)``, B(0) = 1, accurate to round-off."""
    if abs(x) < 0.1:
        x2 = x * x
        return 1.0 - 0.5 * x + x2 * (1.0 / 12.0 - x2 * (1.0 / 720.0 - x2 * (1.0 / 30240.0
                                                                            - x2 / 1209600.0)))
    if x > 0.0:
        e = math.exp(-x)
        return x * e / (1.0 - e)
    return x / math.expm1(x)


@numba.njit(cache=True)
def _dbern(x):
    """``B'(x) = (e^x - 1 - x e^x) / (e^x - 1)^2``, B'(0) = -1/2."""
    if abs(x) < 0.1:
        x2 = x * x
        return -0.5 + x * (1.0 / 6.0 - x2 * (1.0 / 180.0 - x2 * (1.0 / 5040.0 - x2 / 151200.0)))
    if x > 0.0:
        e = math.exp(-x)
        d = 1.0 - e
        return e * (1.0 - e - x) / (d * d)
    e = math.exp(x)
    d = e - 1.0
    return (d - x * e) / (d * d)


@numba.njit(cache=True)
def _rhs(r, ds, u, lam, h, F):
    """Right-hand side of the semi-discrete eq. (1) into F; returns V (eq. (2)).

    ``ds[k] = s_{k+1} - s_k`` (``ds[N-1] = s_0 - s_{N-1}``, the seam face), ``u`` at the cells.
    ``r`` must be positive.
    """
    N = r.size
    V = -(ds[N - 1] + math.log(r[0]) - math.log(r[N - 1])) / h
    Jm = 0.0                      # flux through the seam face: zero, which is what defines V
    for k in range(N - 1):
        x = ds[k] + V * h
        J = (_bern(-x) * r[k + 1] - _bern(x) * r[k]) / h
        F[k] = (J - Jm) / h
        Jm = J
    F[N - 1] = -Jm / h
    if lam != 0.0:
        for k in range(N):
            F[k] += lam * (1.0 / r[k] - 1.0 + u[k])
    return V


@numba.njit(cache=True)
def _seam_velocity(r, ds, h):
    N = r.size
    return -(ds[N - 1] + math.log(r[0]) - math.log(r[N - 1])) / h


@numba.njit(cache=True)
def _jacobian(r, ds, lam, h, lo, di, up, b, c):
    """Jacobian of ``_rhs`` in r: tridiagonal (lo, di, up) plus ``outer(b, c)``.

    ``lo[j] = dF_j/dr_{j-1}``, ``up[j] = dF_j/dr_{j+1}``, ``b = dF/dV``, ``c = dV/dr`` (nonzero at
    j = 0 and N-1 only).
    """
    N = r.size
    V = -(ds[N - 1] + math.log(r[0]) - math.log(r[N - 1])) / h
    h2 = h * h
    for k in range(N):
        di[k] = 0.0
        lo[k] = 0.0
        up[k] = 0.0
        b[k] = 0.0
        c[k] = 0.0
    dJm = 0.0
    for k in range(N - 1):
        x = ds[k] + V * h
        Bp, Bm = _bern(x), _bern(-x)
        # J_k = (Bm r_{k+1} - Bp r_k)/h enters F_k with +1/h and F_{k+1} with -1/h
        up[k] = Bm / h2
        di[k] += -Bp / h2
        di[k + 1] += -Bm / h2
        lo[k + 1] = Bp / h2
        dJ = -_dbern(-x) * r[k + 1] - _dbern(x) * r[k]       # dJ_k / dV
        b[k] = (dJ - dJm) / h
        dJm = dJ
    b[N - 1] = -dJm / h
    if lam != 0.0:
        for k in range(N):
            di[k] -= lam / (r[k] * r[k])
    c[0] = -1.0 / (h * r[0])
    c[N - 1] = 1.0 / (h * r[N - 1])


@numba.njit(cache=True)
def _newton_matrix_solve(lo, di, up, b, c, a, g, x, work1, work2, work3):
    """Solve ``(I - a (T + b c^T)) x = g`` (T tridiagonal) by Thomas + Sherman-Morrison.

    ``I - a T`` is column diagonally dominant (the flux part of T has zero column sums, the
    reaction part is nonpositive), so elimination without pivoting is stable.  Returns False if
    the Sherman-Morrison denominator vanishes.
    """
    N = g.size
    # forward elimination on M0 = I - a T, applied to the two right-hand sides g and b
    cp = work1
    y1 = work2
    y2 = work3
    m = 1.0 - a * di[0]
    cp[0] = -a * up[0] / m
    y1[0] = g[0] / m
    y2[0] = b[0] / m
    for k in range(1, N):
        lk = -a * lo[k]
        m = (1.0 - a * di[k]) - lk * cp[k - 1]
        cp[k] = (-a * up[k] / m) if k < N - 1 else 0.0
        y1[k] = (g[k] - lk * y1[k - 1]) / m
        y2[k] = (b[k] - lk * y2[k - 1]) / m
    for k in range(N - 2, -1, -1):
        y1[k] -= cp[k] * y1[k + 1]
        y2[k] -= cp[k] * y2[k + 1]
    # M = M0 - a b c^T:  x = y1 + a y2 (c.y1) / (1 - a c.y2)
    cy1 = c[0] * y1[0] + c[N - 1] * y1[N - 1]
    cy2 = c[0] * y2[0] + c[N - 1] * y2[N - 1]
    den = 1.0 - a * cy2
    if den == 0.0 or not math.isfinite(den):
        return False
    fac = a * cy1 / den
    for k in range(N):
        x[k] = y1[k] + fac * y2[k]
    return True


@numba.njit(cache=True)
def _control_at(t, omega, dsc, dss, uc, us, ds, u):
    """Control data at time t: ``ds = sum_k dsc_k cos(k omega t) + dss_k sin(k omega t)`` (face
    differences of eps s1) and likewise u (cell values of eps u1), k = 1..K."""
    K, N = dsc.shape
    for j in range(N):
        ds[j] = 0.0
        u[j] = 0.0
    for k in range(K):
        ck = math.cos((k + 1) * omega * t)
        sk = math.sin((k + 1) * omega * t)
        for j in range(N):
            ds[j] += dsc[k, j] * ck + dss[k, j] * sk
            u[j] += uc[k, j] * ck + us[k, j] * sk


@numba.njit(cache=True)
def _sdirk_step(r, t, dt, omega, dsc, dss, uc, us, lam, h, A, newton_tol, newton_maxit, Kst,
                work):
    """One SDIRK step of the semi-discrete eq. (1) from (t, r), in place.

    ``Kst`` (S, N) receives the stage derivatives; ``work`` (15, N) is scratch.  Returns _OK, or
    _NEWTON when Newton's method fails on a stage (the caller retries with a smaller step); r is
    then left unchanged.
    """
    S, N = Kst.shape
    z, Y, G, dx, F = work[0], work[1], work[2], work[3], work[4]
    lo, di, up, bb, cc = work[5], work[6], work[7], work[8], work[9]
    ds, u, w1, w2, w3 = work[10], work[11], work[12], work[13], work[14]
    a = A[S - 1, S - 1] * dt
    for i in range(S):
        _control_at(t + (A[i, :].sum()) * dt, omega, dsc, dss, uc, us, ds, u)
        if i == 0:
            _rhs(r, ds, u, lam, h, F)             # predictor slope: F(t_n + c_1 dt, r_n)
            for k in range(N):
                Kst[0, k] = F[k]
        for k in range(N):
            acc = r[k]
            for j in range(i):
                acc += dt * A[i, j] * Kst[j, k]
            z[k] = acc
            # predictor: the explicit guess from the previous stage's slope
            g = acc + a * Kst[max(i - 1, 0), k]
            Y[k] = g if g > 0.0 else (acc if acc > 0.0 else r[k])
        converged = False
        for it in range(newton_maxit):
            _rhs(Y, ds, u, lam, h, F)
            for k in range(N):
                G[k] = -(Y[k] - z[k] - a * F[k])
            _jacobian(Y, ds, lam, h, lo, di, up, bb, cc)
            if not _newton_matrix_solve(lo, di, up, bb, cc, a, G, dx, w1, w2, w3):
                return _NEWTON
            # damp the update so that Y stays positive (V involves log r)
            step = 1.0
            for k in range(N):
                if Y[k] + step * dx[k] <= 0.0:
                    step = min(step, 0.5 * Y[k] / (-dx[k]))
            err = 0.0
            for k in range(N):
                Y[k] += step * dx[k]
                e = abs(step * dx[k]) / max(1.0, Y[k])
                if not (e <= err):                # NaN makes this true, and is caught below
                    err = e
            if not math.isfinite(err):
                return _NEWTON
            if err <= newton_tol and step == 1.0:
                converged = True
                break
        if not converged:
            return _NEWTON
        _rhs(Y, ds, u, lam, h, F)
        for k in range(N):
            Kst[i, k] = F[k]
    # r_{n+1} = r_n + dt sum_i b_i K_i with K_i = F(Y_i) (b = last row of A, stiffly accurate):
    # the mass is then conserved to round-off at lam = 0 whatever the Newton tolerance
    for k in range(N):
        acc = r[k]
        for j in range(S):
            acc += dt * A[S - 1, j] * Kst[j, k]
        r[k] = acc
    return _OK


@numba.njit(cache=True)
def _integrate_period(r, Nt, T, omega, dsc, dss, uc, us, lam, h, A, newton_tol, newton_maxit,
                      max_halvings, rho_floor, rho_ceiling, V_out, r_out, info):
    """One period of ``Nt`` SDIRK steps of the semi-discrete eq. (1) from t = 0, r in place.

    V_out (Nt,) and r_out (Nt, N) receive V and r at the step points t_n = n T / Nt.  A step
    whose Newton iteration fails is retried as 2, 4, ... substeps (at most 2**max_halvings).
    info (4,): [step, cell, value, most substeps used].  Returns _OK, _COLLAPSE (r <= rho_floor),
    _BLOWUP (r >= rho_ceiling) or _NEWTON.
    """
    S = A.shape[0]
    N = r.size
    dt = T / Nt
    Kst = np.empty((S, N))
    work = np.empty((15, N))
    save = np.empty(N)
    ds = np.empty(N)
    u = np.empty(N)
    info[3] = 1.0
    for n in range(Nt):
        t = n * dt
        _control_at(t, omega, dsc, dss, uc, us, ds, u)
        V_out[n] = _seam_velocity(r, ds, h)
        for k in range(N):
            r_out[n, k] = r[k]
            save[k] = r[k]
        m = 1
        while True:
            status = _OK
            for sub in range(m):
                status = _sdirk_step(r, t + sub * (dt / m), dt / m, omega, dsc, dss, uc, us,
                                     lam, h, A, newton_tol, newton_maxit, Kst, work)
                if status != _OK:
                    break
            if status == _OK:
                break
            for k in range(N):
                r[k] = save[k]
            m *= 2
            if m > 2 ** max_halvings:
                info[0] = n
                kmin = 0
                for k in range(N):
                    if r[k] < r[kmin]:
                        kmin = k
                info[1] = kmin
                info[2] = r[kmin]
                return _NEWTON
        if m > info[3]:
            info[3] = m
        kmin = 0
        kmax = 0
        for k in range(N):
            if r[k] < r[kmin]:
                kmin = k
            if r[k] > r[kmax]:
                kmax = k
        if not (r[kmin] > rho_floor):
            info[0] = n + 1
            info[1] = kmin
            info[2] = r[kmin]
            return _COLLAPSE
        if not (r[kmax] < rho_ceiling):
            info[0] = n + 1
            info[1] = kmax
            info[2] = r[kmax]
            return _BLOWUP
    return _OK


# ----------------------------------------------------------------------------------------------
# Python layer: validation, control data, the periodic-state driver
def _check_eps(eps) -> float:
    return positive_number("eps (the actuation amplitude)", eps)


def _check_grid(grid, ctrl):
    try:
        Nt, Ny = grid
    except (TypeError, ValueError):
        raise ValueError(f"grid must be a pair (Nt, Ny), got {grid!r}") from None
    for name, n, lo in (("Nt", Nt, 4), ("Ny", Ny, 8)):
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, numbers.Integral):
            raise TypeError(f"{name} must be an integer, got {n!r}")
        if n < lo:
            raise ValueError(f"{name} must be >= {lo}, got {n}")
    L, K = ctrl.basis.L, ctrl.basis.K
    if Ny < 8 * L:
        raise ValueError(f"Ny = {Ny} cells under-resolve spatial mode L = {L}: use Ny >= 8 L")
    if Nt < 4 * K:
        raise ValueError(f"Nt = {Nt} steps per period under-resolve harmonic K = {K}: use "
                         "Nt >= 4 K")
    return int(Nt), int(Ny)


def default_grid(ctrl: Control) -> tuple:
    """``(Nt, Ny) = (96 K, 320 L)``: better than 1e-4 relative accuracy in ``<V>`` for the gaits
    of the paper's ansatz (K = L = 1) at lam in [0, 100] and eps <= 1, scaled with the highest
    harmonic K and spatial mode L of the control.

    The error is second order in 1/Ny and fourth order in 1/Nt (order ~3.7 at lam = 100, where
    the stiff reaction reduces the order of the DIRK); ``benchmarks/bench_full_model.py``
    measures the coarsest grids that reach 1e-4: (24, 320) for the travelling wave at lam = 0
    and (96, 64) for the optimum of Basis(L=4, K=1) at lam = 100, both at eps = 0.5.  The
    scaling with L is conservative for gaits dominated by their l = 1 modes.
    """
    return 96 * ctrl.basis.K, 320 * max(ctrl.basis.L, 1)


class SemiDiscretisation:
    """The method-of-lines system of eq. (1) for one control, amplitude and number of cells.

    ``rhs(t, r)``, ``velocity(t, r)`` and ``jac(t, r)`` (a ``scipy.sparse`` matrix: tridiagonal
    plus the columns of r_0 and r_{N-1}, through which V depends on r) are the compiled kernels
    that :func:`periodic_state` integrates; they exist for reference integrators (scipy's
    ``solve_ivp`` in the tests and the benchmark).

    Parameters
    ----------
    ctrl : Control
    lam : float >= 0
    eps : float > 0
    Ny : int
        Number of cells; centres ``y_j = -1/2 + (j + 1/2)/Ny``.

    Attributes
    ----------
    y : ndarray (Ny,)
    h : float
    dsc, dss, uc, us : ndarray (K, Ny)
        Harmonic k of the face differences ``eps (s1(y_{j+1}) - s1(y_j))`` (cos and sin parts)
        and of ``eps u1(y_j)``; the seam face is j = Ny - 1.
    """

    def __init__(self, ctrl, lam, eps, Ny):
        if not isinstance(ctrl, Control):
            raise TypeError(f"ctrl must be a gaitsearch.Control, got {type(ctrl).__name__}")
        self.ctrl, self.lam, self.eps = ctrl, check_lam(lam), _check_eps(eps)
        _, self.Ny = _check_grid((4 * ctrl.basis.K, Ny), ctrl)
        self.omega = float(ctrl.omega)
        self.period = float(ctrl.period)
        self.h = 1.0 / self.Ny
        self.y = -0.5 + (np.arange(self.Ny) + 0.5) * self.h
        L = ctrl.basis.L
        ey = np.exp(2j * np.pi * np.outer(np.arange(-L, L + 1), self.y))
        # Re(e^{i k omega t} P_k(y)) = Re P_k cos(k omega t) - Im P_k sin(k omega t)
        Ps, Pu = (self.eps * (ctrl.spectrum[f] @ ey) for f in range(2))
        Pds = np.roll(Ps, -1, axis=-1) - Ps
        self._Ps, self._Pu = Ps, Pu
        self.dsc, self.dss = np.ascontiguousarray(Pds.real), np.ascontiguousarray(-Pds.imag)
        self.uc, self.us = np.ascontiguousarray(Pu.real), np.ascontiguousarray(-Pu.imag)
        self._buf = [np.empty(self.Ny) for _ in range(7)]

    def fields(self, t):
        """``(eps s1, eps u1)`` at the cells for the times t (1-D), shape (len(t), Ny)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        et = np.exp(1j * self.omega * np.outer(t, np.arange(1, self.ctrl.basis.K + 1)))
        return np.real(et @ self._Ps), np.real(et @ self._Pu)

    def cost(self, t, rho):
        """Time-averaged power of the actuation (section IV, eq. expansions11) over the samples
        ``rho`` (len(t), Ny) at equally spaced times t of one period: ``(C_mech, C_chem)``.

        In the scaled variables ``C = <mean(f (f - d_y rho / rho))> + (1/tau) <mean(mu (mu +
        1/rho - 1/rho_tilde))>`` is ``<mean(-f d_y w)> + lam <mean(u (u + 1/r - 1))>`` with
        ``f = -d_y s``, ``w = s + log r``, ``r = rho / rho_tilde``; ``C / eps**2 -> C2`` of eq.
        perf1 (``-f d_y w -> d_y s1 d_y w1``, ``u (u + 1/r - 1) -> u1 (u1 + s1 - w1)``).
        Derivatives are centred differences on the cells (second order).
        """
        s, u = self.fields(t)
        r = np.asarray(rho, dtype=float)
        w = s + np.log(r)
        def d(a):
            return (np.roll(a, -1, axis=-1) - np.roll(a, 1, axis=-1)) / (2 * self.h)

        mech = float(np.mean(d(s) * d(w)))
        chem = float(self.lam * np.mean(u * (u + 1.0 / r - 1.0))) if self.lam else 0.0
        return mech, chem

    def control_data(self, t):
        """``(ds, u)`` at time t: face differences of ``eps s1`` and cell values of ``eps u1``."""
        ds, u = np.empty(self.Ny), np.empty(self.Ny)
        _control_at(float(t), self.omega, self.dsc, self.dss, self.uc, self.us, ds, u)
        return ds, u

    def rhs(self, t, r):
        """Right-hand side of the semi-discrete eq. (1) (``r`` positive)."""
        ds, u = self.control_data(t)
        F = np.empty(self.Ny)
        _rhs(np.ascontiguousarray(r, dtype=float), ds, u, self.lam, self.h, F)
        return F

    def velocity(self, t, r):
        """V(t) of eq. (2) for the state r."""
        ds, _ = self.control_data(t)
        return float(_seam_velocity(np.ascontiguousarray(r, dtype=float), ds, self.h))

    def jac(self, t, r):
        """Jacobian of :meth:`rhs` in r, as a CSC sparse matrix."""
        import scipy.sparse as sp

        ds, _ = self.control_data(t)
        lo, di, up, b, c = self._buf[:5]
        _jacobian(np.ascontiguousarray(r, dtype=float), ds, self.lam, self.h, lo, di, up, b, c)
        N = self.Ny
        tri = sp.diags([lo[1:], di, up[:-1]], [-1, 0, 1], format="csc")
        cols = sp.csc_matrix((np.concatenate([b * c[0], b * c[N - 1]]),
                              (np.tile(np.arange(N), 2), np.repeat([0, N - 1], N))), shape=(N, N))
        return (tri + cols).tocsc()

    def period_map(self, r, Nt, *, newton_tol=1e-12, newton_maxit=25, max_halvings=10,
                   rho_floor=1e-6, rho_ceiling=1e6):
        """One period of Nt SDIRK4 steps from ``r`` at t = 0.

        Returns ``(r_T, V, rho, status, info)``: the state after one period, V and r at the
        Nt step points, the kernel status (0: ok) and its info array.
        """
        x = np.array(r, dtype=float)
        V = np.empty(Nt)
        rho = np.empty((Nt, self.Ny))
        info = np.zeros(4)
        status = _integrate_period(x, Nt, self.period, self.omega, self.dsc, self.dss, self.uc,
                                   self.us, self.lam, self.h, SDIRK4_A, newton_tol, newton_maxit,
                                   max_halvings, rho_floor, rho_ceiling, V, rho, info)
        return x, V, rho, status, info


@dataclass(frozen=True)
class FullModelSolution:
    """The periodic state of the full model (eqs. model_nd, model_bc_nd) for one control.

    Attributes
    ----------
    mean_V : float
        ``<V>``, the mean edge velocity over one period (eq. perf: P = <V>).
    t : ndarray (Nt,)
        Step points ``t_n = n T / Nt`` of the period.
    V : ndarray (Nt,)
        Edge velocity V(t_n) = -d_y w at the seam (eq. model_bc_nd).
    y : ndarray (Ny,)
        Cell centres ``-1/2 + (j + 1/2)/Ny``.
    rho : ndarray (Nt, Ny)
        ``rho / rho_tilde`` at (t_n, y_j).
    eps, lam : float
    grid : (Nt, Ny)
    periods : int
        Period maps evaluated to reach the periodic state (the last one included).
    residual : float
        ``max |Phi(r) - r|`` of the returned state (the periodicity defect).
    mass : float
        ``mean(rho / rho_tilde)`` at t = 0 (conserved, = 1, at lam = 0).
    max_substeps : int
        Most substeps one time step needed (1 unless Newton's method failed on a full step,
        which happens only when the grid is too coarse in time for the amplitude).
    cost_mech, cost_chem : float
        The full-model actuation cost (section IV, eq. expansions11), mechanical and chemical
        parts (:meth:`SemiDiscretisation.cost`); ``cost / eps**2 -> C2`` (eq. perf1).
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
    control: Optional[Control] = field(default=None, repr=False, compare=False)

    @property
    def P2_estimate(self) -> float:
        """``<V> / eps**2``, which tends to P2 (eq. perf_2) as eps -> 0."""
        return self.mean_V / self.eps**2

    @property
    def cost(self) -> float:
        """Full-model cost C = cost_mech + cost_chem; ``C / eps**2 -> C2`` (eq. perf1)."""
        return self.cost_mech + self.cost_chem

    @property
    def C2_estimate(self) -> float:
        """``C / eps**2``, which tends to C2 (eq. perf1) as eps -> 0."""
        return self.cost / self.eps**2

    @property
    def rho_min(self) -> float:
        """Smallest ``rho / rho_tilde`` over the period (at the step points)."""
        return float(self.rho.min())

    @property
    def rho_max(self) -> float:
        """Largest ``rho / rho_tilde`` over the period (at the step points)."""
        return float(self.rho.max())


def _anderson_step(X, Gs, depth):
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


def periodic_state(ctrl: Control, lam, eps, *, grid=None, tol=1e-9, max_periods=200,
                   rho_floor=1e-6, rho_ceiling=1e6, newton_tol=1e-12, newton_maxit=25,
                   max_halvings=10, anderson=3, rho0=None) -> FullModelSolution:
    """Periodic state of the full model driven by ``eps*s1`` and ``eps*u1``: <V>, V(t), rho(y, t).

    Solves eq. model_nd with its boundary conditions eq. model_bc_nd, in the flux form (1) of
    the module docstring, by finite volumes in y and the SDIRK4 time stepper, and iterates the
    period map (Anderson-accelerated) from ``rho = rho_tilde`` until
    ``max |Phi(r) - r| <= max(tol * eps**2, 1e-13)``.

    Parameters
    ----------
    ctrl : Control
        The first-order controls (s1, u1); the model is driven by ``s = eps s1`` and
        ``u = mu rho_tilde = eps u1``.
    lam : float >= 0
        Turnover ratio lambda = 1 / (tau rho_tilde^2) (eq. const_06).
    eps : float > 0
        Actuation amplitude.
    grid : (Nt, Ny), optional
        Time steps per period and cells; default :func:`default_grid` (about 1e-4 relative
        accuracy in <V>).
    tol : float
        Periodicity tolerance, relative to eps**2 (module docstring: it bounds the error of
        ``<V>/eps**2`` by about tol).
    max_periods : int
        At most this many period maps (PeriodicStateError beyond).
    rho_floor, rho_ceiling : float
        ``rho / rho_tilde`` must stay in (rho_floor, rho_ceiling), else DensityCollapseError or
        DensityBlowUpError.  The exact solution stays positive; a density near zero means the
        control is too strong for the model (and the grid cannot resolve it).
    newton_tol, newton_maxit : float, int
        Newton's method on each stage: stop when the update is below ``newton_tol`` relative to
        ``max(1, r)``.
    max_halvings : int
        A step whose Newton iteration fails is retried as 2, 4, ..., 2**max_halvings substeps.
    anderson : int
        Anderson depth for the period map (0: plain iteration).
    rho0 : array (Ny,), optional
        Initial ``rho / rho_tilde`` (e.g. a periodic state at a nearby eps; default 1).  At lam = 0
        its mass is kept, and ``<V>`` does not depend on it (module docstring).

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
    note_first_compile("full-model", _integrate_period)
    if not isinstance(ctrl, Control):
        raise TypeError(f"ctrl must be a gaitsearch.Control, got {type(ctrl).__name__}")
    lam = check_lam(lam)
    eps = _check_eps(eps)
    Nt, Ny = _check_grid(default_grid(ctrl) if grid is None else grid, ctrl)
    tol = positive_number("tol", tol)
    newton_tol = positive_number("newton_tol", newton_tol)
    rho_floor = positive_number("rho_floor", rho_floor, 1.0)
    rho_ceiling = float(rho_ceiling)
    if not rho_ceiling > 1.0:
        raise ValueError(f"rho_ceiling must be > 1, got {rho_ceiling!r}")
    max_periods = integer("max_periods", max_periods, 1)
    newton_maxit = integer("newton_maxit", newton_maxit, 1)
    max_halvings = integer("max_halvings", max_halvings, 0)
    anderson = integer("anderson", anderson, 0)

    sd = SemiDiscretisation(ctrl, lam, eps, Ny)
    dt = sd.period / Nt
    if rho0 is None:
        x = np.ones(Ny)
    else:
        x = np.array(rho0, dtype=float)
        if x.shape != (Ny,):
            raise ValueError(f"rho0 must have shape ({Ny},), got {x.shape}")
        if not np.all(np.isfinite(x)) or x.min() <= 0:
            raise ValueError("rho0 must be finite and positive")
    atol = max(tol * eps**2, _ROUNDOFF_FLOOR)
    substeps = 1

    def period_map(x):
        nonlocal substeps
        g, V, rho, status, info = sd.period_map(
            x, Nt, newton_tol=newton_tol, newton_maxit=newton_maxit, max_halvings=max_halvings,
            rho_floor=rho_floor, rho_ceiling=rho_ceiling)
        n, k = int(info[0]), int(info[1])
        where = f"y = {sd.y[k]:.4f}, t = {n * dt:.4g} (step {n} of {Nt})"
        if status in (_COLLAPSE, _BLOWUP):
            cls = DensityCollapseError if status == _COLLAPSE else DensityBlowUpError
            what = (f"fell to {info[2]:.3g} <= rho_floor = {rho_floor:g}" if status == _COLLAPSE
                    else f"rose to {info[2]:.3g} >= rho_ceiling = {rho_ceiling:g}")
            raise cls(f"full model: rho/rho_tilde {what} at {where}, for eps = {eps:g}, "
                      f"lam = {lam:g}: the control is too strong for the model; reduce eps",
                      eps, lam, n * dt, float(sd.y[k]), float(info[2]))
        if status != _OK:
            raise SolverError(f"full model: Newton's method failed at t = {n * dt:.4g} (step {n}"
                              f" of {Nt}) even on 2**{max_halvings} substeps, for eps = {eps:g},"
                              f" lam = {lam:g}, grid = {(Nt, Ny)} (min rho/rho_tilde there "
                              f"{info[2]:.3g}): the amplitude is too large for this grid")
        substeps = max(substeps, int(info[3]))
        return g, V, rho

    X, Gs = [], []
    residual = np.inf
    for p in range(1, max_periods + 1):
        g, V, rho = period_map(x)
        residual = float(np.max(np.abs(g - x)))
        if residual <= atol:
            t = np.arange(Nt) * dt
            cost_mech, cost_chem = sd.cost(t, rho)
            return FullModelSolution(
                mean_V=float(V.mean()), t=t, V=V, y=sd.y.copy(), rho=rho, eps=eps, lam=lam,
                grid=(Nt, Ny), periods=p, residual=residual, mass=float(x.mean()),
                max_substeps=substeps, cost_mech=cost_mech, cost_chem=cost_chem, control=ctrl)
        X.append(x)
        Gs.append(g)
        X, Gs = X[-(anderson + 1):], Gs[-(anderson + 1):]
        x_new = _anderson_step(X, Gs, anderson) if anderson else g
        if not (np.all(np.isfinite(x_new)) and x_new.min() > 0):
            x_new = g                          # the plain iterate is always admissible
            X, Gs = [], []
        x = x_new
    raise PeriodicStateError(f"full model: no periodic state after {max_periods} periods "
                             f"(periodicity defect {residual:.3g} > {atol:.3g}) for eps = {eps:g},"
                             f" lam = {lam:g}; raise max_periods or use anderson > 0")


def mean_velocity(ctrl: Control, lam, eps, **options) -> float:
    """``<V>`` over a period of the full model (eq. model_nd, eq. model_bc_nd) driven by
    ``eps*s1`` and ``eps*u1``, at its periodic state; ``<V>/eps**2 -> P2`` as eps -> 0.

    Parameters
    ----------
    ctrl : Control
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


def weak_limit(ctrl: Control, lam, *, grid=None, eps=1e-2, **options) -> float:
    """P2 of this semi-discretisation: ``lim <V>/eps**2`` as eps -> 0 on a fixed grid.

    Estimated as ``(<V>(eps) + <V>(-eps)) / (2 eps**2)`` (the control ``-s1, -u1`` gives
    ``<V>(-eps)``), which cancels the odd orders in eps and leaves an O(eps**2) error, a few
    1e-6 relative at the default eps = 1e-2 for the gaits of the paper's ansatz (their
    correction is ``<V>/eps**2 = P2 (1 + c eps**2)`` with ``|c| < 0.05``).  Comparing
    ``<V>/eps**2`` with it on the same grid separates the finite-amplitude effect from the grid
    error; it tends to the exact P2 (eq. perf_2) at second order in 1/Ny.
    """
    eps = _check_eps(eps)
    plus = periodic_state(ctrl, lam, eps, grid=grid, **options).mean_V
    minus = periodic_state(ctrl.scaled(-1.0), lam, eps, grid=grid, **options).mean_V
    return (plus + minus) / (2 * eps**2)
