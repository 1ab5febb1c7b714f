"""The method-of-lines system of eq. (1) of :mod:`gaitsearch.full_model` for one control,
amplitude and cell grid: control data, right-hand side, Jacobian, one period, the costs."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from gaitsearch.checks import actuation_amplitude, nonnegative_lam
from gaitsearch.full_model import drive, kernels
from gaitsearch.full_model.grid import CellGrid, uniform

# Hairer & Wanner, Solving ODEs II, Table IV.6.5 ("SDIRK4"): L-stable, stiffly accurate, order 4.
SDIRK4_A = np.array([
    [1 / 4, 0, 0, 0, 0],
    [1 / 2, 1 / 4, 0, 0, 0],
    [17 / 50, -1 / 25, 1 / 4, 0, 0],
    [371 / 1360, -137 / 2720, 15 / 544, 1 / 4, 0],
    [25 / 24, -49 / 48, 125 / 16, -85 / 12, 1 / 4],
])
SDIRK4_C = SDIRK4_A.sum(axis=1)

# Kennedy & Carpenter (2003), ARK4(3)6L[2]SA, the implicit (ESDIRK) part, as tabulated in the
# SUNDIALS ARKODE documentation's Butcher tables ("ARK436L2SA_DIRK_6_3_4"): an explicit first
# stage (a_11 = 0), gamma = 1/4, order 4, L-stable, stiffly accurate, stage order 2
# (A c = c**2 / 2 row by row), where SDIRK4's stage order is 1.
ESDIRK4_A = np.array([
    [0, 0, 0, 0, 0, 0],
    [1 / 4, 1 / 4, 0, 0, 0, 0],
    [8611 / 62500, -1743 / 31250, 1 / 4, 0, 0, 0],
    [5012029 / 34652500, -654441 / 2922500, 174375 / 388108, 1 / 4, 0, 0],
    [15267082809 / 155376265600, -71443401 / 120774400, 730878875 / 902184768,
     2285395 / 8070912, 1 / 4, 0],
    [82889 / 524892, 0, 15625 / 83664, 69875 / 102672, -2260 / 8211, 1 / 4],
])
ESDIRK4_C = ESDIRK4_A.sum(axis=1)
# the full model's stepper: ESDIRK4, whose stage order 2 keeps its error small where the
# reaction is stiff over a step (lam dt >~ 1), at about the cost of SDIRK4 per step
# (benchmarks/bench_full_model_stepper.py; gaitsearch.full_model.resolution, "Steps")
DEFAULT_TABLEAU = ESDIRK4_A
# the default iteration limit of each implicit stage's simplified Newton method: ESDIRK4's first
# implicit stage (c = 1/2, predictor r_n, the explicit slope's gamma dt F(r_n) in its right
# side) needed up to 36 iterations on the default steps at eps = 2, lambda = 1e3 .. 1e6
# (certified optima of Basis(L=1, 4, 8)); beyond the limit a step is retried on substeps, which
# the tangent and the adjoint (fixed steps) refuse
NEWTON_MAXIT = 50


def check_tableau(A) -> np.ndarray:
    """A Butcher matrix the kernels can step with: square, lower triangular, stiffly accurate
    (the step's result is the last stage), one diagonal ``gamma > 0`` on every stage but
    possibly the first, whose diagonal is gamma (SDIRK) or 0 (an explicit first stage, ESDIRK,
    with ``c_1 = 0``)."""
    A = np.ascontiguousarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < 2:
        raise ValueError(f"tableau must be a square matrix of at least 2 stages, got shape "
                         f"{A.shape}")
    d = np.diag(A)
    if not (np.all(np.isfinite(A)) and np.all(np.triu(A, 1) == 0)):
        raise ValueError("tableau must be finite and lower triangular (a DIRK method)")
    gamma = d[-1]
    if not (gamma > 0 and np.all(d[1:] == gamma) and d[0] in (0.0, gamma)):
        raise ValueError(f"tableau's diagonal must be one gamma > 0 (the first entry gamma or "
                         f"0), got {d}")
    if d[0] == 0.0 and np.any(A[0] != 0):
        raise ValueError("an explicit first stage must have a zero first row (c_1 = 0)")
    return A


def check_control(ctrl):
    """A Control or a SegmentControl (:func:`gaitsearch.full_model.drive.check_control`)."""
    return drive.check_control(ctrl)


def check_eps(eps) -> float:
    return actuation_amplitude(eps)


def check_cells(cells, ctrl) -> CellGrid:
    """A CellGrid, or an integer Ny for the uniform grid; enough cells for the control's modes."""
    grid = cells if isinstance(cells, CellGrid) else uniform(cells)
    L = drive.fourier_modes(ctrl)
    if L is not None and grid.hc.max() * 4 * L > 1.0 + 1e-12:
        raise ValueError(f"Ny = {grid.N} cells (widest {grid.hc.max():.3g}) under-resolve "
                         f"spatial mode L = {L}: use cells no wider than 1/(4 L) (Ny >= 4 L "
                         "uniform cells; 8 L or more for accuracy)")
    return grid


class SemiDiscretisation:
    """The method-of-lines system of eq. (1) for one control, amplitude and cell grid.

    ``rhs(t, r)``, ``velocity(t, r)`` and ``jac(t, r)`` (a ``scipy.sparse`` matrix: tridiagonal
    plus the columns of r_0 and r_{N-1}, through which V depends on r) are the compiled kernels
    that :func:`gaitsearch.full_model.periodic_state` integrates; they exist for reference
    integrators (scipy's ``solve_ivp`` in the tests and the benchmark).

    Parameters
    ----------
    ctrl : Control or SegmentControl
        Sampled at the cell centres (:mod:`~gaitsearch.full_model.drive`).
    lam : float >= 0
    eps : float > 0
    cells : int or CellGrid
        Number of uniform cells (centres ``y_j = -1/2 + (j + 1/2)/Ny``), or a graded grid.

    Attributes
    ----------
    grid : CellGrid
    y, hc, dc : ndarray (Ny,)
        Centres, cell widths, centre distances (``dc[-1]`` across the seam).
    h : float
        Smallest cell width.
    dsc, dss, uc, us : ndarray (K, Ny)
        Harmonic k of the face differences ``eps (s1(y_{j+1}) - s1(y_j))`` (cos and sin parts)
        and of ``eps u1(y_j)``; the seam face is j = Ny - 1.
    """

    def __init__(self, ctrl, lam, eps, cells):
        self.ctrl = check_control(ctrl)
        self.lam, self.eps = nonnegative_lam(lam), check_eps(eps)
        self.grid = check_cells(cells, ctrl)
        self.Ny = self.grid.N
        self.y, self.hc, self.dc = self.grid.y, self.grid.hc, self.grid.dc
        self.h = self.grid.h_min
        self.omega = float(ctrl.omega)
        self.period = float(ctrl.period)
        self.K = drive.harmonics(ctrl)
        # Re(e^{i k omega t} P_k(y)) = Re P_k cos(k omega t) - Im P_k sin(k omega t)
        Ps, Pu = drive.cell_harmonics(ctrl, self.grid, self.eps)
        Pds = drive.face_harmonics(ctrl, self.grid, self.eps, self.lam, Ps)
        self._Ps, self._Pu = Ps, Pu
        self.dsc, self.dss = np.ascontiguousarray(Pds.real), np.ascontiguousarray(-Pds.imag)
        self.uc, self.us = np.ascontiguousarray(Pu.real), np.ascontiguousarray(-Pu.imag)

    def fields(self, t):
        """``(eps s1, eps u1)`` at the cells for the times t (1-D), shape (len(t), Ny)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        et = np.exp(1j * self.omega * np.outer(t, np.arange(1, self.K + 1)))
        return np.real(et @ self._Ps), np.real(et @ self._Pu)

    def mass(self, r) -> float:
        """``integral of r dy = sum(hc r)`` (conserved at lam = 0)."""
        return float(self.hc @ r)

    def cost(self, t, v):
        """Time-averaged power of the actuation (section IV, eq. (18)) over the samples
        ``v = rho/rho_tilde - 1`` (len(t), Ny) at equally spaced times t of one period:
        ``(C_mech, C_chem)``.

        In the scaled variables ``C = <mean(f (f - d_y rho / rho))> + (1/tau) <mean(mu (mu +
        1/rho - 1/rho_tilde))>`` is ``<int -f d_y w dy> + lam <int u (u + 1/r - 1) dy>`` with
        ``f = -d_y s``, ``w = s + log r``, ``r = rho / rho_tilde``; ``C / eps**2 -> C2`` of eq.
        (23) (``-f d_y w -> d_y s1 d_y w1``, ``u (u + 1/r - 1) -> u1 (u1 + s1 - w1)``).  The
        mechanical integral is the midpoint rule on the faces (``sum ds dw / dc``, with ds the
        face data of the steps, whose seam face carries the correction for a jump of u1,
        :mod:`~gaitsearch.full_model.drive`, so that the cost is the function the adjoint
        differentiates), the chemical one on the cells (both second order).

        The chemical integral is not taken in that direct form: where the bulk is quasi-static
        (large lam) ``u - v/(1+v)`` is O(omega / lam) and the factor lam would carry the time
        error of v into the cost undamped (first order in dt with a large constant: 5% off at
        96 steps at lambda = 1e6, 1e-3 at 384 steps at 1e4, for the continuum optima).  The
        semi-discrete eq. (1) gives ``hc_k lam (u_k - v_k/(1+v_k)) = hc_k dv_k/dt - (J_k -
        J_{k-1})``; summed by parts in y (no flux through the seam) and in t (periodic state),
        the chemical cost is the period mean of ``sum_f J_f (u_{f+1} - u_f) - sum_k hc_k v_k
        du_k/dt`` (:func:`~gaitsearch.full_model.kernels.chemical_density`), equal to the direct
        form for the time-continuous periodic state and free of the factor lam.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        v = np.atleast_2d(np.asarray(v, dtype=float))
        et = np.exp(1j * self.omega * np.outer(t, np.arange(1, self.K + 1)))
        Pds = self.dsc - 1j * self.dss
        ds_all = np.real(et @ Pds)                 # the face data the steps and V use
        q = np.log1p(v)
        mech = float(np.mean((ds_all * (ds_all + np.roll(q, -1, axis=-1) - q)) @ (1.0 / self.dc)))
        if not self.lam:
            return mech, 0.0
        ds, uk, udot = np.empty(self.Ny), np.empty(self.Ny), np.empty(self.Ny)
        chem = 0.0
        for tn, vn in zip(t, v):
            kernels.control_at(float(tn), self.omega, self.dsc, self.dss, self.uc, self.us, ds,
                               uk)
            kernels.control_rate_at(float(tn), self.omega, self.uc, self.us, udot)
            chem += kernels.chemical_density(np.ascontiguousarray(vn), ds, uk, udot, self.hc,
                                             self.dc)
        return mech, chem / len(t)

    def control_data(self, t):
        """``(ds, u)`` at time t: face differences of ``eps s1`` and cell values of ``eps u1``."""
        ds, u = np.empty(self.Ny), np.empty(self.Ny)
        kernels.control_at(float(t), self.omega, self.dsc, self.dss, self.uc, self.us, ds, u)
        return ds, u

    def rhs(self, t, r):
        """Right-hand side of the semi-discrete eq. (1) (``r`` positive)."""
        ds, u = self.control_data(t)
        F = np.empty(self.Ny)
        kernels.rhs(np.asarray(r, dtype=float) - 1.0, ds, u, self.lam, self.hc, self.dc, F)
        return F

    def velocity(self, t, r):
        """V(t) of eq. (2) for the state r."""
        ds, _ = self.control_data(t)
        return float(kernels.seam_velocity(np.asarray(r, dtype=float) - 1.0, ds, self.dc))

    def jac(self, t, r):
        """Jacobian of :meth:`rhs` in r, as a CSC sparse matrix."""
        ds, _ = self.control_data(t)
        N = self.Ny
        lo, di, up, b, c = (np.empty(N) for _ in range(5))
        kernels.jacobian(np.asarray(r, dtype=float) - 1.0, ds, self.lam, self.hc, self.dc,
                         lo, di, up, b, c)
        tri = sp.diags([lo[1:], di, up[:-1]], [-1, 0, 1], format="csc")
        cols = sp.csc_matrix((np.concatenate([b * c[0], b * c[N - 1]]),
                              (np.tile(np.arange(N), 2), np.repeat([0, N - 1], N))), shape=(N, N))
        return (tri + cols).tocsc()

    def period_map(self, r, Nt, **options):
        """One period of Nt steps (ESDIRK4 by default) from ``r`` at t = 0 (options of
        :meth:`advance`).

        Returns ``(r_T, V, rho, status, info)``: the state after one period, V and r at the
        Nt step points, the kernel status (0: ok) and its info array.
        """
        vT, V, v, status, info = self.advance(np.asarray(r, dtype=float) - 1.0, Nt, **options)
        return 1.0 + vT, V, 1.0 + v, status, info

    def advance(self, v, Nt, *, newton_tol=1e-12, newton_maxit=NEWTON_MAXIT, max_halvings=10,
                rho_floor=1e-6, rho_ceiling=1e6, tableau=DEFAULT_TABLEAU):
        """:meth:`period_map` for the deviation ``v = r - 1`` (what the kernels integrate), by
        the stiffly accurate DIRK ``tableau`` (:func:`check_tableau`; SDIRK4_A or ESDIRK4_A).

        Returns ``(v_T, V, v_steps, status, info)``.
        """
        tableau = check_tableau(tableau)
        x = np.array(v, dtype=float)
        V = np.empty(Nt)
        rho = np.empty((Nt, self.Ny))
        info = np.zeros(4)
        status = kernels.integrate_period(
            x, Nt, self.period, self.omega, self.dsc, self.dss, self.uc, self.us, self.lam,
            self.hc, self.dc, tableau, newton_tol, newton_maxit, max_halvings, rho_floor,
            rho_ceiling, V, rho, info)
        return x, V, rho, status, info
