"""The periodic Galerkin equations of the full model in space and time, and their solution by
Newton's method with preconditioned GMRES.

Unknowns: the density deviation ``v = r - 1`` at the N nodes and the velocity V, at the Nt
(odd) time points ``t_n = n T / Nt`` of one period, and where the turnover is slow a
multiplier mu of a border row (below).  Equations (:mod:`~gaitsearch.full_model.galerkin`):

    R_v = W D_t v - G(v, V) + W mu = 0,    R_g = g(v, V) = 0,    R_mu = 0,

``D_t`` the Fourier collocation derivative (exact for trigonometric polynomials of degree below
Nt/2: the periodic state is analytic in t, so its error falls exponentially in Nt).

*The density's scale.*  Integrating eq. (1) of :mod:`gaitsearch.full_model` over the circle,
the flux term drops (J = 0 at the seam), so ``d/dt int r dy = lam int (1/r - 1 + u) dy``, and
over one period of the periodic state ``lam <int (1/r - 1 + u) dy> = 0``: for lam > 0 the
*solvability condition* ``<int (1/r - 1 + u) dy> = 0`` is what fixes the mass.  The discrete
equations keep it exactly (``D_t`` has zero mean and the flux terms telescope, so the sum of
R_v over nodes and time points is ``-lam Nt S`` with ``S = mean_n sum_e sum_i w_i (u_i -
v_i/r_i)``, the element points' GLL weights and u, :mod:`~gaitsearch.full_model.galerkin`),
but only multiplied by lam: the scale direction ``dv ~ c (1 + v)`` of the Newton matrix has
an eigenvalue of order ``lam T``, and below ``lam T ~ 1e-8`` round-off (relative ``1e-16 /
(lam T)``) swamps it and Newton fails.  Where ``lam T <`` :data:`BORDER_LAM_T` the system is
therefore bordered: the multiplier mu (column W) and the row

    R_mu = mean_n sum_e sum_i w_i (v_i / r_i - u_i) = -S         (0 < lam T < BORDER_LAM_T)

the solvability condition without its factor lam.  Summing R_v then gives ``mu = lam S``, so
``mu = 0`` at the solution: the bordered system has exactly the solutions of the unbordered
one (the switch is continuous in lam) and a scale direction of order one at every lam > 0.
At lam = 0 every multiple of a periodic state is one (the equations are homogeneous of degree
one in r and conserve the mass, the columns of A summing to zero, as does b); the row there is
unit mass, ``R_mu = W . mean_n v_n = 0`` (rho_tilde the mean density), and again mu = 0 at the
solution.  As lam -> 0+ the state tends to ``m r0``, r0 the lam = 0 state and ``m = <int dy /
r0>`` (the solvability condition at lam = 0+; u has zero period mean), so the mass is
discontinuous at lam = 0 (a convention there) while ``<V>`` and the cost, which do not depend
on the scale at lam = 0, are continuous, with corrections of order lam.

Newton's method from ``v = 0, V = 0`` (or a given start), each step ``J dX = -R`` solved by
GMRES (:mod:`~gaitsearch.full_model.krylov`) on the rows scaled to the units of ``dv/dt``
(R_v / W), preconditioned on the left by the time-averaged Jacobian
(:mod:`~gaitsearch.full_model.precondition`) or, at a large density range and fast turnover,
by the periodic implicit-Euler sweep (:mod:`~gaitsearch.full_model.sweep`, :meth:`SpaceTime.
factor`); the step is shortened where it would make the density non-positive or raise the
line search's norm (:meth:`SpaceTime.merit`: the scaled residual, or with the sweep the
preconditioned one, which measures the distance to the solution where the stiff reaction
rows dominate the residual).  It stops when the update is below
``newton_tol`` relative to the state (v and V separately), or when it has stagnated below
1e-8 relative for two iterations (round-off at its floor).

*Keeping the factorisation.*  A factorised preconditioner (:class:`Factorization`) is kept
across Newton iterations, and passed from a solution to the solves started from it on its grid
(``start=``) and to its adjoint gradient (:mod:`~gaitsearch.full_model.periodic_adjoint`), as
long as it serves: the Newton matrix is exact at every iterate (only GMRES's speed depends on
the preconditioner), so a preconditioner of a nearby state changes the result only within the
solve's tolerance.  The first GMRES solve with a factorisation sets its rate (iterations per
decade of residual reduction, separately for the Newton steps and the transposed adjoint
solves); every later solve adds the iterations it took beyond that rate to the
factorisation's excess, and once the excess exceeds what a factorisation costs
(:data:`FACTOR_COST`, in GMRES iterations) it is rebuilt at the current iterate: the
iterations lost to a stale factorisation stay about the cost of a fresh one.  It is also
rebuilt after a Newton step that reduced the residual's norm by less than
:data:`REUSE_CONTRACTION` (far from the solution, where the state moves most).  With the sweep
a factorisation costs 20 to 50 GMRES iterations (its period map is N sweeps), so at a large
amplitude it is most of a solve started near its solution; the averaged Jacobian's, 3 to 5.
Only the :data:`KEPT_FACTORIZATIONS` most recently used factorisations are kept alive (a
stored solution keeps its handle, not the memory).
"""
from __future__ import annotations

import math
import threading
from collections import OrderedDict

import numpy as np

from gaitsearch import progress
from gaitsearch.full_model import galerkin, precondition
from gaitsearch.full_model.elements import ElementMesh, lgl
from gaitsearch.full_model.errors import DensityBlowUpError, DensityCollapseError, SolverError
from gaitsearch.full_model.krylov import gmres
from gaitsearch.full_model.nodal_drive import node_harmonics, sampled
from gaitsearch.full_model.sweep import PeriodicSweep

#: Newton's defaults: NEWTON_TOL the relative size of a full update that ends it (near
#: round-off); MAX_ITERATIONS a cap that ends a run that has not converged with an error;
#: GMRES_TOL the smallest forcing term (a floor that keeps GMRES above round-off); ETA_MAX the
#: largest forcing term, the inexact-Newton trade of GMRES iterations against Newton iterations
#: (tuned: see docs/tuning.md); STAGNATION_TOL the relative size of a full update below which
#: an update that no longer shrinks counts as converged at round-off
NEWTON_TOL = 1e-12
MAX_ITERATIONS = 40
GMRES_TOL = 1e-11
ETA_MAX = 1e-2
STAGNATION_TOL = 1e-8
#: below this lam T the system is bordered by the solvability condition (module docstring)
BORDER_LAM_T = 1e-2
MAX_BACKTRACKS = 12     # step halvings of the line search before Newton stops with an error
#: where the sweep preconditioner is used: lam T and the density's log range above these, and
#: below SWEEP_LAM_T the log range above SWEEP_LOG_RANGE_SLOW (at lam T of a few to 100 the
#: implicit Euler symbol's error at the high frequencies makes the averaged Jacobian the faster
#: up to that range); below SWEEP_MIN_LAM_T, and where the system is bordered (BORDER_LAM_T),
#: only the averaged Jacobian.  Fitted on the continuum optima's eps ladders at lambda = 100 to
#: 1e4, each rung started from the one below; ``benchmarks/bench_full_model_amplitude.py``
#: times both preconditioners rung by rung at lambda = 1e4.
SWEEP_LOG_RANGE = 1.5
SWEEP_LOG_RANGE_SLOW = 4.5
SWEEP_LAM_T = 100.0
SWEEP_MIN_LAM_T = 3.0
#: a factorisation costs about this many preconditioned GMRES iterations (measured: the sweep
#: 18 to 50 at N = 176 .. 360, Nt = 73 .. 167; the averaged Jacobian 3 to 5): it is rebuilt
#: once the GMRES iterations it cost beyond those at its own first rate add up to that
#: (module docstring); REUSE = False factors afresh at every Newton iteration and adjoint
#: (``benchmarks/bench_full_model_amplitude.py`` times the two along an eps ladder)
REUSE = True
FACTOR_COST = {"sweep": 20.0, "averaged": 3.0}
#: ... and when a Newton step reduced the residual's norm by less than this (tuned: see
#: docs/tuning.md)
REUSE_CONTRACTION = 0.5
#: factorisations kept alive for reuse (the most recently used; older ones are released and
#: rebuilt where asked for again): bounds the memory that stored solutions hold (tuned: see
#: docs/tuning.md)
KEPT_FACTORIZATIONS = 8


def uses_sweep(lam_T, log_range) -> bool:
    """Whether the sweep preconditioner is used at this lam T and density log range (above)."""
    if lam_T >= SWEEP_LAM_T:
        return log_range > SWEEP_LOG_RANGE
    return lam_T >= SWEEP_MIN_LAM_T and log_range > max(SWEEP_LOG_RANGE, SWEEP_LOG_RANGE_SLOW)


class Factorization:
    """A factorised preconditioner of the Newton matrix (module docstring), at the blocks of
    one state, on one grid.

    Attributes
    ----------
    kind : str
        ``"sweep"`` (:class:`~gaitsearch.full_model.sweep.PeriodicSweep`) or ``"averaged"``
        (the time-averaged Jacobian's frequency blocks, :mod:`~gaitsearch.full_model.
        precondition`).
    signature : tuple
        The grid, lambda and bordering it fits (:meth:`SpaceTime.signature`): it serves any
        state and control on that grid, as a preconditioner.
    eps : float
        The amplitude of the state it was built at.
    rate : dict
        GMRES iterations per decade of residual reduction in the first solve with it, of the
        Newton steps (key False) and of the adjoint (True); None before.
    excess : float
        GMRES iterations spent beyond that rate in the solves since (module docstring).
    alive : bool
        False once released (only the :data:`KEPT_FACTORIZATIONS` most recently used are
        kept; a pickled copy has none): it is then rebuilt where asked for.
    """

    def __init__(self, kind, data, signature, eps):
        self.kind, self.data, self.signature, self.eps = kind, data, signature, float(eps)
        self.rate = {False: None, True: None}
        self.excess = 0.0

    @property
    def alive(self) -> bool:
        return self.data is not None

    def release(self):
        self.data = None

    def __getstate__(self):
        return {**self.__dict__, "data": None}

    def __repr__(self):
        return (f"Factorization({self.kind}, Nt={self.signature[0]}, N={self.signature[1]}, "
                f"eps={self.eps:g}{'' if self.alive else ', released'})")


_kept: "OrderedDict[int, Factorization]" = OrderedDict()
_kept_lock = threading.Lock()


def _keep(f: Factorization):
    """Mark f as the most recently used; release the least recently used beyond
    :data:`KEPT_FACTORIZATIONS`."""
    with _kept_lock:
        _kept[id(f)] = f
        _kept.move_to_end(id(f))
        while len(_kept) > max(KEPT_FACTORIZATIONS, 1):
            _kept.popitem(last=False)[1].release()


class SpaceTime:
    """The discrete periodic problem for one control, lambda, eps, element mesh and Nt."""

    def __init__(self, ctrl, lam, eps, mesh: ElementMesh, Nt):
        if Nt % 2 == 0:
            raise ValueError(f"Nt must be odd, got {Nt}")
        self.ctrl, self.lam, self.eps, self.mesh, self.Nt = ctrl, float(lam), float(eps), mesh, Nt
        self.omega = float(ctrl.omega)
        self.period = 2 * math.pi / self.omega
        self.t = np.arange(Nt) * (self.period / Nt)
        self.Sp, self.U = node_harmonics(ctrl, mesh)
        self.K = self.Sp.shape[0]
        self.sp = np.ascontiguousarray(sampled(self.Sp, self.omega, Nt, eps))
        self.u = np.ascontiguousarray(sampled(self.U, self.omega, Nt, eps))
        self.ut = np.ascontiguousarray(sampled(self.U, self.omega, Nt, eps, rate=True))
        self.N = mesh.N
        self.mass = self.lam * self.period < BORDER_LAM_T       # bordered (module docstring)
        self.size = Nt * (self.N + 1) + (1 if self.mass else 0)
        _, self.wref, self.Dref = lgl(mesh.p)
        self.wref = np.ascontiguousarray(self.wref)
        self.Dref = np.ascontiguousarray(self.Dref)
        self.h = np.ascontiguousarray(mesh.h)
        self.W = mesh.W
        self.index = np.ascontiguousarray(mesh.index, dtype=np.int64)
        self.nk = (Nt + 1) // 2
        self.freq = self.omega * np.arange(self.nk)
        self._ik = 1j * self.freq[:, None]
        self.scale = np.concatenate([np.tile(1.0 / self.W, Nt), np.ones(Nt + self.mass)])
        E, P1 = mesh.E, mesh.p + 1
        self.G = np.empty((Nt, self.N))
        self.g = np.empty(Nt)
        self.A = np.empty((Nt, E, P1, P1))
        self.b = np.empty((Nt, E, P1))
        self.c = np.empty((Nt, 2, P1))
        self.d = np.empty(Nt)
        self.pre = None                 # the Factorization psolve uses
        self.factorizations = 0         # built by this SpaceTime
        self.log_range = 0.0
        self.border_row = np.tile(self.W, (Nt, 1))      # d R_mu / d v_n, times Nt

    # --- layout -------------------------------------------------------------------------
    def unpack(self, X):
        Nt, N = self.Nt, self.N
        v = X[:Nt * N].reshape(Nt, N)
        V = X[Nt * N:Nt * N + Nt]
        mu = X[-1] if self.mass else 0.0
        return v, V, mu

    def pack(self, v, V, mu=0.0):
        return np.concatenate([np.ravel(v), V] + ([[mu]] if self.mass else []))

    def dt(self, v):
        """The Fourier collocation derivative along axis 0 (Nt odd: no Nyquist frequency)."""
        return np.fft.irfft(self._ik * np.fft.rfft(v, axis=0), n=self.Nt, axis=0)

    # --- equations ----------------------------------------------------------------------
    def terms(self, X, jacobian=True):
        """Assemble at X; False where the density is not positive."""
        v, V, _ = self.unpack(X)
        lo, hi = 1.0 + float(v.min()), 1.0 + float(v.max())
        self.log_range = math.log(hi / lo) if lo > 0 else math.inf
        st = galerkin.element_terms(np.ascontiguousarray(v), np.ascontiguousarray(V), self.sp,
                                    self.u, self.Dref, self.wref, self.h, self.lam, self.G,
                                    self.g, self.A, self.b, self.c, self.d, jacobian)
        if st == galerkin.OK and self.mass and self.lam:
            self.border_row = self.W[None, :] / (1.0 + v) ** 2
        return st == galerkin.OK

    def border(self, v):
        """R_mu (module docstring): unit mass at lam = 0, else the solvability condition."""
        if not self.lam:
            return float(self.W @ v.mean(axis=0))
        ve = v[:, self.index]
        return float(np.sum(self.mesh.weights * (ve / (1.0 + ve) - self.u)) / self.Nt)

    def residual(self, X):
        """R at X from the last :meth:`terms` (at the same X)."""
        v, V, mu = self.unpack(X)
        Rv = self.W[None, :] * (self.dt(v) + mu) - self.G
        out = [Rv.ravel(), self.g.copy()]
        if self.mass:
            out.append([self.border(v)])
        return np.concatenate(out)

    def jvp(self, x):
        """J x with the blocks of the last :meth:`terms`."""
        xv, xV, xmu = self.unpack(x)
        yv, yV = np.empty((self.Nt, self.N)), np.empty(self.Nt)
        galerkin.apply_blocks(self.A, self.b, self.c, self.d, self.index,
                              np.ascontiguousarray(xv), np.ascontiguousarray(xV), yv, yV)
        yv += self.W[None, :] * (self.dt(xv) + xmu)
        out = [yv.ravel(), yV]
        if self.mass:
            out.append([float(np.sum(self.border_row * xv)) / self.Nt])
        return np.concatenate(out)

    def vjp(self, y):
        """J^T y with the blocks of the last :meth:`terms`."""
        yv, yV, ymu = self.unpack(y)
        xv, xV = np.empty((self.Nt, self.N)), np.empty(self.Nt)
        galerkin.apply_blocks_transposed(self.A, self.b, self.c, self.d, self.index,
                                         np.ascontiguousarray(yv), np.ascontiguousarray(yV),
                                         xv, xV)
        Wy = self.W[None, :] * yv
        xv -= self.dt(Wy)                          # D_t^T = -D_t (Nt odd)
        if self.mass:
            xv += self.border_row * (ymu / self.Nt)
        out = [xv.ravel(), xV]
        if self.mass:
            out.append([float(np.sum(Wy))])
        return np.concatenate(out)

    # --- preconditioner -----------------------------------------------------------------
    def signature(self) -> tuple:
        """What a :class:`Factorization` must fit to serve here: the grid, lambda, the
        bordering."""
        m = self.mesh
        return (self.Nt, self.N, m.E, m.p, m.ends.tobytes(), self.lam, self.mass)

    def adopt(self, f) -> bool:
        """Use the factorisation f (of a nearby state) where it fits this grid (and is alive);
        whether it was taken."""
        if not REUSE or f is None or not f.alive or f.signature != self.signature():
            return False
        self.pre = f
        _keep(f)
        return True

    def factor(self) -> Factorization:
        """Factor the preconditioner at the blocks of the last :meth:`terms` (it becomes
        :attr:`pre`): the cyclic implicit-Euler sweep with every time point's Jacobian
        (:mod:`~gaitsearch.full_model.sweep`) where the turnover is fast and the density's
        log range large (:func:`uses_sweep`), else the time-averaged Jacobian
        (:mod:`~gaitsearch.full_model.precondition`)."""
        self.factorizations += 1
        if uses_sweep(self.lam * self.period, self.log_range):
            data = PeriodicSweep(self.A, self.b, self.c, self.d, self.index,
                                 self.mesh.weights, self.period / self.Nt)
            self.pre = Factorization("sweep", data, self.signature(), self.eps)
            _keep(self.pre)
            return self.pre
        E, p = self.mesh.E, self.mesh.p
        nI, nb = p - 1, 3 + self.mass
        nS = E + 1 + self.mass
        f = dict(Minv=np.empty((self.nk, E, nI, nI), complex),
                 Z=np.empty((self.nk, E, nI, nb), complex),
                 C=np.empty((self.nk, E, nb, nI), complex),
                 Sinv=np.empty((self.nk, nS, nS), complex))
        mrow = self.mesh.weights
        if self.mass and self.lam:
            mrow = np.ascontiguousarray(self.border_row.mean(axis=0)[self.index]
                                        * (self.mesh.weights / self.W[self.index]))
        precondition.factor(self.A.mean(axis=0), self.b.mean(axis=0), self.c.mean(axis=0),
                            float(self.d.mean()), self.mesh.weights, mrow, self.freq,
                            self.mass, f["Minv"], f["Z"], f["C"], f["Sinv"])
        self.pre = Factorization("averaged", f, self.signature(), self.eps)
        _keep(self.pre)
        return self.pre

    def merit(self, R, pR=None):
        """The norm Newton's line search reduces: with the sweep preconditioner the
        preconditioned residual ``|P^-1 R|`` (an estimate of the distance to the solution; the
        scaled residual, dominated by the stiff reaction rows at a large density, would take
        steps of a few percent there), else the scaled residual."""
        if self.pre.kind != "sweep":
            return float(np.linalg.norm(self.scale * R))
        return float(np.linalg.norm(self.psolve(R) if pR is None else pR))

    def psolve(self, r, transposed=False):
        """The preconditioner's solve (its conjugate-transposed per frequency: the transpose
        in time)."""
        Nt, N = self.Nt, self.N
        rv = r[:Nt * N].reshape(Nt, N)
        rV = r[Nt * N:Nt * N + Nt]
        if self.pre.kind == "sweep":
            xv, xV = self.pre.data.solve(rv, rV, transposed)
            return np.concatenate([xv.ravel(), xV])
        Rh = np.fft.rfft(np.concatenate([rv, rV[:, None]], axis=1), axis=0)
        if self.mass:
            Rh = np.concatenate([Rh, np.zeros((self.nk, 1), complex)], axis=1)
            Rh[0, N + 1] = Nt * r[-1] if not transposed else r[-1]
        Xh = np.empty_like(Rh)
        f = self.pre.data
        precondition.solve(f["Minv"], f["Z"], f["C"], f["Sinv"], Rh, Xh, transposed)
        X = np.fft.irfft(Xh[:, :N + 1], n=Nt, axis=0)
        out = [X[:, :N].ravel(), X[:, N]]
        if self.mass:
            out.append([Xh[0, N + 1].real / Nt if not transposed else Xh[0, N + 1].real])
        return np.concatenate(out)


def solve(st: SpaceTime, X0=None, *, newton_tol=NEWTON_TOL, max_iterations=MAX_ITERATIONS,
          rho_floor=1e-6, rho_ceiling=1e6, factorization=None):
    """Newton's method on the periodic equations (module docstring), its preconditioner
    ``factorization`` (a :class:`Factorization` of a nearby state, used where it fits the
    grid) or factored at the start, kept while it serves (module docstring).  Returns ``(X,
    iterations, gmres_iterations)``; ``st.pre`` is the last factorisation used, and
    ``st.factorizations`` counts those built.  The density range is checked on the converged
    state (an iterate may overshoot it on the way)."""
    X = np.zeros(st.size) if X0 is None else np.array(X0, dtype=float)
    if not st.terms(X):
        raise SolverError("full model: the start has a non-positive density")
    R = st.residual(X)
    total = 0
    eta, ratio, history = ETA_MAX, None, []
    rebuild = not st.adopt(factorization)
    for it in range(1, max_iterations + 1):
        if rebuild:
            st.factor()
        fresh, rebuild = st.pre.rate[False] is None, False
        pR = st.psolve(R)
        norm = st.merit(R, pR)
        if ratio is not None:                   # Eisenstat & Walker (1996), choice 2
            eta_new = 0.9 * ratio ** 2
            if 0.9 * eta * eta > 0.1:
                eta_new = max(eta_new, 0.9 * eta * eta)
            eta = min(ETA_MAX, max(eta_new, GMRES_TOL))
        dX, k, rel = gmres(lambda z: st.psolve(st.jvp(z)), lambda q: q, -pR, eta)
        total += k
        rebuild = not serves(st.pre, k, rel, fresh)
        progress.advance(residual=f"{norm:.1e}", gmres=k)
        v, V, _ = st.unpack(X)
        dv, dV, _ = st.unpack(dX)
        step = 1.0
        neg = dv < 0
        if np.any(neg):
            step = min(1.0, 0.9 * float(np.min((1.0 + v[neg]) / -dv[neg])))
        for _ in range(MAX_BACKTRACKS):
            Xn = X + step * dX
            if st.terms(Xn):
                Rn = st.residual(Xn)
                nn = st.merit(Rn)
                if nn < norm or step * max(np.abs(dv).max(), 0) <= 1e-3 * (1 + np.abs(v).max()):
                    break
            step *= 0.5
        else:
            raise SolverError("full model: Newton's method made no progress (the residual "
                              f"{norm:.3g} did not fall along its step) for eps = {st.eps:g}, "
                              f"lam = {st.lam:g}")
        ratio = nn / norm
        rebuild = rebuild or (ratio > REUSE_CONTRACTION and not fresh)
        X, R = Xn, Rn
        vn, Vn, _ = st.unpack(X)
        rel = max(step * np.abs(dv).max() / max(np.abs(vn).max(), 1e-300),
                  step * np.abs(dV).max() / max(np.abs(Vn).max(), 1e-300))
        history.append(rel)
        if step == 1.0 and rel <= newton_tol:
            _check_range(st, vn, rho_floor, rho_ceiling)
            return X, it, total
        # at round-off: the update stagnates (an ill-conditioned direction amplifies the
        # residual's round-off) well below what any output needs
        if (step == 1.0 and rel <= STAGNATION_TOL and len(history) > 2
                and rel > 0.5 * min(history[:-2])):
            _check_range(st, vn, rho_floor, rho_ceiling)
            return X, it, total
    raise SolverError(f"full model: Newton's method did not converge in {max_iterations} "
                      f"iterations (scaled residual {norm:.3g}) for eps = {st.eps:g}, lam = "
                      f"{st.lam:g}")


def serves(f, k, rel, fresh, transposed=False) -> bool:
    """Whether the factorisation f still serves after a GMRES solve of k iterations to rel
    (module docstring): the first solve with it (of the Newton steps, or of the adjoint,
    ``transposed``) sets its rate (iterations per decade), each later one adds its iterations
    beyond that rate to f's excess, and f serves while the excess is below
    :data:`FACTOR_COST`."""
    if not REUSE:
        return False
    if k == 0:
        return True
    decades = max(math.log10(1.0 / max(rel, 1e-300)), 1.0)
    if fresh or f.rate[transposed] is None:
        f.rate[transposed] = k / decades
        return True
    f.excess += max(0.0, k - f.rate[transposed] * decades)
    return f.excess <= FACTOR_COST[f.kind]


def _check_range(st, v, rho_floor, rho_ceiling):
    lo, hi = float(v.min()), float(v.max())
    if 1.0 + lo <= rho_floor or 1.0 + hi >= rho_ceiling:
        collapse = 1.0 + lo <= rho_floor
        n, k = np.unravel_index(int(np.argmin(v) if collapse else np.argmax(v)), v.shape)
        cls = DensityCollapseError if collapse else DensityBlowUpError
        val = 1.0 + (lo if collapse else hi)
        what = (f"fell to {val:.3g} <= rho_floor = {rho_floor:g}" if collapse
                else f"rose to {val:.3g} >= rho_ceiling = {rho_ceiling:g}")
        raise cls(f"full model: rho/rho_tilde {what} at y = {st.mesh.y[k]:.4f}, t = "
                  f"{st.t[n]:.4g}, for eps = {st.eps:g}, lam = {st.lam:g}: the control is too "
                  "strong for the model; reduce eps", st.eps, st.lam, float(st.t[n]),
                  float(st.mesh.y[k]), val)
