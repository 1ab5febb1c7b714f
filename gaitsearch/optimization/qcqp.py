"""The QCQP of the gait problem, solved with a certificate.

    maximise  P2 = x'Px   subject to   C2 = x'Cx = cost,   amplitude = x'Ax <= a,

A positive definite (factorised), C symmetric (never inverted), P indefinite.
:func:`solve_qcqp` returns the global maximum together with a dual bound that proves it.

Why the dual bound is tight
---------------------------
Whiten the amplitude, ``y = R x`` with ``A = R'R`` (Cholesky: A, not C, is factorised), and scale
to the unit ball.  The problem becomes ``max y'Py`` s.t. ``y'Cy = c``, ``|y| <= 1``.  For any
multipliers ``mu`` (free) and ``nu >= 0`` with ``P - mu C - nu I <= 0`` (negative semidefinite),
every feasible y has ``y'Py <= mu y'Cy + nu |y|^2 <= mu c + nu``.  The best such bound takes
``nu = max(lambda_max(P - mu C), 0)``, so the dual is the one-dimensional convex problem

    D* = min_mu D(mu),   D(mu) = mu c + max(lambda_max(P - mu C), 0).

It has no gap.  D is convex and tends to +infinity on both sides when the problem is strictly
feasible (``c < lambda_max(C)``; the slope is c > 0 on the right and ``lambda_max(C) - c > 0`` on
the left), so a minimiser mu* exists and ``0`` lies in the subdifferential of D there.  The
subdifferential of ``lambda_max(P - mu C)`` is ``{-v'Cv : v a unit vector of the top eigenspace
E}``, and this set is already an interval: ``v -> v'Cv`` maps the unit sphere of E, which is
connected when dim E >= 2, onto ``[lambda_min(C|E), lambda_max(C|E)]`` (a point when dim E = 1).
Hence 0 in the subdifferential yields a unit ``v`` in E and a ``t`` in [0, 1] with
``t v'Cv = c`` (t = 1 when ``lambda_max(P - mu* C) > 0``, the amplitude bound active; any t when
it is 0, the bound inactive).  The point ``y = sqrt(t) v`` is feasible and
``y'Py = t (lambda_max + mu* v'Cv) = mu* c + max(lambda_max, 0) = D*``: primal equals dual.
This is the S-lemma for two quadratic constraints one of which is positive definite (Polyak
1998; Yakubovich); the argument above is its direct form, and it is also how the optimum is
recovered: from the top eigenvectors on either side of mu*, combined in their span to hit
``v'Cv = c`` exactly when the top eigenspace is degenerate at mu* (a crossing of two branches; the
time-shift symmetry makes every eigenspace at least two-dimensional, and C is a multiple of the
identity on each such symmetric pair).

The boundary case ``c = lambda_max(C)`` (the feasible set is its own boundary: at lam = 0 the
s-only ansatz has amplitude = 2 C2 identically; docs/paper-notes.md, note 9) has its optimum on
the top eigenspace E_C of C, ``lambda_max(P|E_C)``, computed directly; D then decreases to it as
mu -> -infinity.  It is reached at finite mu when E_C is invariant under P, as in both lam = 0
cases of the paper (gap at round-off); otherwise the reported bound is D at the mu where the
subgradient vanished to 1e-13, and the gap is of order 1e-6.
Feasibility is decided at the stated tolerance: the problem is feasible when
``cost <= (1 + tol) * a * lambda_max(C, A)`` with ``tol = 1e-10``; when
``lambda_max < cost/a <= (1 + tol) lambda_max`` the amplitude bound used is raised to
``cost/lambda_max`` (at most ``a (1 + tol)``) and the gait reports that amplitude.

The solve, in named steps
-------------------------
1. :func:`_whiten`: ``y = R x`` with ``A = R'R``, scaled to the unit ball and normalised
   (``lambda_max(C) = 1``, ``|P| = 1``); decides feasibility.
2. :class:`_Dual`: ``D(mu)``, its subgradient and the top eigenpair of ``P - mu C`` at each
   multiplier tried, keeping the best bound met.
3. :func:`_bracket`: multipliers on both sides of the minimiser of D.
4. :class:`_Candidates`: feasible points from each bracket (scaled top eigenvectors, and their
   combination on the cost when the bracket straddles a crossing), and on the boundary case the
   top eigenspace of C.
5. :func:`_refine`: the safeguarded search for mu* (:func:`_next_multiplier`), stopping when
   primal and dual agree to round-off.
6. :func:`_unwhiten`: back to x, with the exact cost.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from gaitsearch.checks import positive_number
from gaitsearch.kernel_cache import Entry
from gaitsearch.optimization import qcqp_kernels as QK
from gaitsearch.optimization import qcqp_blocks
from gaitsearch.linalg.blockdiag import BlockDiag
from gaitsearch.linalg.threads import single_threaded_blas

__all__ = ["Infeasible", "QCQPSolution", "solve_qcqp", "FEASIBILITY_TOL"]

FEASIBILITY_TOL = 1e-10
"""Relative tolerance on the amplitude bound when deciding feasibility (amplitude <= 1 + 1e-10)."""

BOUNDARY_TOL = 1e-12
"""The normalised cost c counts as the boundary case (feasible set = top eigenspace of C) when
``c >= 1 - BOUNDARY_TOL``; likewise ``|y|^2 > 1 - BOUNDARY_TOL`` counts as the amplitude active."""

CLUSTER_TOL = 1e-8
"""Eigenvalues of the normalised C within this of its top one form its top eigenspace."""

FLAT_SUBGRADIENT = 1e-13
"""In the boundary case a subgradient below this ends the bracketing to the left."""

SAFEGUARD = 0.05
"""A secant or Newton step closer than this fraction of the bracket to its ends is replaced by
bisection."""

MAX_STEP = 1e30
"""Largest step in the multiplier while bracketing (beyond it the multiplier is unbounded)."""


class Infeasible(ValueError):
    """No control of the basis reaches ``C2 = cost`` with ``amplitude <= amplitude bound``.

    A ValueError; raised by :func:`solve_qcqp`, :func:`gaitsearch.optimize` and
    :class:`gaitsearch.search.feasible.FeasibleMap` (the one class of the package for it).

    Attributes
    ----------
    cost : float or None
        The cost asked for.
    max_cost : float or None
        The largest C2 any control of the basis reaches at the amplitude bound,
        ``amplitude * lambda_max(C, A)``.
    """

    def __init__(self, message, cost=None, max_cost=None):
        super().__init__(message)
        self.cost = cost
        self.max_cost = max_cost


@dataclass(frozen=True)
class QCQPSolution:
    """Certified solution of ``max x'Px  s.t.  x'Cx = cost, x'Ax <= amplitude``.

    Attributes
    ----------
    x : ndarray
        An optimal point, with ``x'Cx = cost`` to round-off.
    value : float
        ``x'Px``.
    upper_bound : float
        ``mu * cost + nu * amplitude_used``: since ``P - mu C - nu A`` is negative
        semidefinite and ``nu >= 0``, no feasible point exceeds it.
    mu, nu : float
        The dual multipliers of the cost and of the amplitude constraint.
    amplitude_used : float
        The amplitude bound the problem was solved with: ``amplitude``, or up to
        ``amplitude * (1 + tol)`` when feasibility needed the tolerance.
    amplitude_active : bool
        Whether the optimum needs the full amplitude (nu > 0).
    case : str
        "amplitude active", "amplitude inactive" or "boundary" (feasible set equal to its
        boundary: the top eigenspace of C).
    iterations : int
        Eigenvalue problems solved in the search for mu.
    """

    x: np.ndarray
    value: float
    upper_bound: float
    mu: float
    nu: float
    amplitude_used: float
    amplitude_active: bool
    case: str
    iterations: int

    @property
    def gap(self) -> float:
        """``upper_bound - value`` (>= 0 up to round-off)."""
        return self.upper_bound - self.value


_BAND = 256


def _asymmetry(M):
    """``max |M - M'|`` in bands of rows (temporaries of _BAND x n only)."""
    asym = 0.0
    for r0 in range(0, M.shape[0], _BAND):
        d = M[r0:r0 + _BAND] - M[:, r0:r0 + _BAND].T
        asym = max(asym, float(np.abs(d).max(initial=0.0)))
    return asym


def _check_matrix(name, M, n=None):
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or (n is not None and M.shape[0] != n):
        want = f"({n}, {n})" if n else "square"
        raise ValueError(f"{name} must be a {want} matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} contains NaN or infinite entries")
    scale = max(float(M.max()), -float(M.min()), np.finfo(float).tiny)   # no n x n temporary
    asym = _asymmetry(M)
    if asym > 1e-10 * scale:
        raise ValueError(f"{name} must be symmetric")
    if asym == 0.0:           # exactly symmetric (the forms are): (M + M')/2 is M itself
        return M
    return 0.5 * (M + M.T)


def _extreme_eig(M, top=True):
    """Largest (or smallest) eigenpair of a symmetric M: LAPACK's subset driver, with the full
    decomposition as a fallback (the subset driver can return no pair for some exactly
    degenerate matrices)."""
    n = M.shape[0]
    i = n - 1 if top else 0
    if n <= 32:        # small: numpy's full decomposition has far less call overhead
        w, V = np.linalg.eigh(M)
        return float(w[i]), V[:, i]
    w, V = sla.eigh(M, subset_by_index=[i, i])
    if w.shape[0] != 1 or not np.all(np.isfinite(V)):
        w, V = np.linalg.eigh(M)
        w, V = w[i:i + 1], V[:, i:i + 1]
    return float(w[0]), V[:, 0]


class _Pencil:
    """Top eigenpair of ``P - m C`` (whitened, normalised); counts the solves."""

    def __init__(self, P, C):
        self.P, self.C, self.calls = P, C, 0
        self.cache = {}

    def top(self, m):
        if m in self.cache:
            return self.cache[m]
        self.calls += 1
        w, v = _extreme_eig(self.P - m * self.C)
        out = (w, v, float(v @ self.C @ v), float(v @ self.P @ v))
        self.cache[m] = out
        return out


def _combine(u, v, C, P, c):
    """Unit vector in span(u, v) with ``y'Cy = c`` (u'Cu > c > v'Cv), or None if the span is
    one-dimensional.  Returns ``(y, y'Py)``."""
    v = v - (u @ v) * u
    nv = np.linalg.norm(v)
    if nv < 1e-8:
        return None
    v = v / nv
    a, b, e = u @ C @ u, v @ C @ v, u @ C @ v
    # c(phi) = a cos^2 + b sin^2 + 2 e sin cos = (a+b)/2 + (a-b)/2 cos 2phi + e sin 2phi
    mid, amp = 0.5 * (a + b), math.hypot(0.5 * (a - b), e)
    if amp == 0 or abs(c - mid) > amp:
        return None
    base = math.atan2(e, 0.5 * (a - b))
    best = None
    for sgn in (1.0, -1.0):
        two_phi = base + sgn * math.acos(max(-1.0, min(1.0, (c - mid) / amp)))
        y = math.cos(0.5 * two_phi) * u + math.sin(0.5 * two_phi) * v
        y = y * math.sqrt(c / (y @ C @ y))      # remove the last rounding in y'Cy
        val = float(y @ P @ y)
        if best is None or val > best[1]:
            best = (y, val)
    return best


@dataclass(frozen=True)
class _Whitened:
    """The normalised problem ``max y'Ph y`` s.t. ``y'Ch y = c``, ``|y| <= 1``, and the map back."""
    Ph: np.ndarray
    Ch: np.ndarray
    c: float            # target of y'Cy on the unit ball, in (0, 1]
    Rinv: np.ndarray
    kappa: float        # lambda_max of the whitened C
    sP: float           # |P| in the A norm
    a_eff: float        # amplitude bound used, in units of the one asked for (>= 1)
    boundary: bool


def _whiten(P, C, A, cost, amplitude, tol):
    """Step 1: Cholesky-whiten the amplitude, normalise, decide feasibility."""
    n = P.shape[0]
    try:
        R = sla.cholesky(A, lower=False)
    except sla.LinAlgError:
        raise ValueError("the amplitude form A must be positive definite") from None
    Rinv = sla.solve_triangular(R, np.eye(n), lower=False)
    Pw = Rinv.T @ P @ Rinv
    Cw = Rinv.T @ C @ Rinv
    Pw, Cw = 0.5 * (Pw + Pw.T), 0.5 * (Cw + Cw.T)
    kappa = _extreme_eig(Cw)[0]
    chat = cost / amplitude / kappa if kappa > 0 else math.inf
    if not chat <= 1.0 + tol:
        raise _infeasible(kappa, cost, amplitude)
    a_eff = max(1.0, chat)
    c = chat / a_eff
    sP = max(abs(_extreme_eig(Pw, top=False)[0]), abs(_extreme_eig(Pw)[0])) or 1.0
    return _Whitened(Ph=Pw / sP, Ch=Cw / kappa, c=c, Rinv=Rinv, kappa=kappa, sP=sP,
                     a_eff=a_eff, boundary=c >= 1.0 - BOUNDARY_TOL)


def _infeasible(kappa, cost, amplitude):
    """The Infeasible error when the largest C2 at the amplitude bound is ``kappa amplitude``."""
    max_cost = max(kappa, 0.0) * amplitude
    return Infeasible(f"no control reaches C2 = {cost:g} with amplitude <= {amplitude:g}: the "
                      f"largest C2 at that amplitude is {max_cost:.6g}", cost=cost,
                      max_cost=max_cost)


@dataclass(frozen=True)
class _Point:
    """The dual at one multiplier m: top eigenpair (lam, v) of ``P - m C``, ``cv = v'Cv``,
    ``pv = v'Pv``, ``D(m)`` and an element s of its subdifferential."""
    m: float
    lam: float
    v: np.ndarray
    cv: float
    pv: float
    D: float
    s: float


class _Dual:
    """Step 2: ``D(m) = m c + max(lambda_max(P - m C), 0)`` at the multipliers tried; ``best``
    is the point with the smallest D met so far (the bound reported)."""

    def __init__(self, w: _Whitened):
        self.pencil = _Pencil(w.Ph, w.Ch)
        self.c = w.c
        self.best = None

    def at(self, m) -> _Point:
        lam_top, v, cv, pv = self.pencil.top(m)
        D = m * self.c + max(lam_top, 0.0)
        s = self.c - cv if lam_top > 0 else self.c
        p = _Point(m=m, lam=lam_top, v=v, cv=cv, pv=pv, D=D, s=s)
        if self.best is None or D < self.best.D:
            self.best = p
        return p


def _bracket(dual: _Dual, boundary: bool):
    """Step 3: (lo, hi) with ``s(lo) < 0 <= s(hi)``; lo is None in the boundary case when D
    decreases to the left with a flat subgradient."""
    hi = dual.at(0.0)
    step = 1.0
    if hi.s < 0:
        lo, hi = hi, None
        while hi is None:
            t = dual.at(lo.m + step)
            if t.s >= 0:
                hi = t
            else:
                lo = t
            step *= 2.0
            if step > MAX_STEP:
                raise RuntimeError("could not bracket the dual minimiser (unbounded multiplier)")
        return lo, hi
    # Going left, s -> c - 1 < 0 unless c = 1 to round-off: then the feasible set is the top
    # eigenspace of C (the boundary case) and D may decrease all the way to -infinity in mu,
    # with a subgradient that is zero to round-off.
    lo = None
    while lo is None:
        t = dual.at(hi.m - step)
        if t.s < 0:
            lo = t
        else:
            hi = t
            if boundary and t.lam > 0 and abs(t.s) <= FLAT_SUBGRADIENT:
                break
            if step > MAX_STEP:
                raise RuntimeError("could not bracket the dual minimiser")
        step *= 2.0
    return lo, hi


class _Candidates:
    """Step 4: the best feasible point (y, y'Py) of the normalised problem met so far."""

    def __init__(self, w: _Whitened):
        self.w = w
        self.val, self.y = -math.inf, None

    def offer(self, y, val):
        if val > self.val:
            self.val, self.y = val, y

    def from_bracket(self, lo, hi):
        c = self.w.c
        for side in (lo, hi):
            if side is not None and side.lam > 0 and side.cv >= c:
                # scale the top eigenvector onto the cost: |y|^2 = c/cv <= 1
                self.offer(side.v * math.sqrt(c / side.cv), c / side.cv * side.pv)
        if lo is not None and hi is not None and hi.lam > 0 and hi.cv < c < lo.cv:
            comb = _combine(lo.v, hi.v, self.w.Ch, self.w.Ph, c)
            if comb is not None:
                self.offer(*comb)

    def from_top_eigenspace_of_C(self):
        """The boundary case: the feasible set is (to the tolerance) the unit sphere of the top
        eigenspace of C; maximise P there."""
        Ch, Ph, c = self.w.Ch, self.w.Ph, self.w.c
        evC, VC = np.linalg.eigh(Ch)
        E = VC[:, evC >= 1.0 - CLUSTER_TOL]
        _, UE = np.linalg.eigh(E.T @ Ph @ E)
        v = E @ UE[:, -1]
        cv = float(v @ Ch @ v)
        self.offer(v * math.sqrt(c / cv), c / cv * float(v @ Ph @ v))


def _next_multiplier(lo: _Point, hi: _Point, f_lo, f_hi):
    """Newton on ``lambda_max(P - mu C) = 0`` towards the kink where the amplitude bound becomes
    inactive (derivative ``-v'Cv``; by convexity it stays left of it), else an Illinois secant
    step on the subgradient; bisection when the step leaves the safeguarded bracket."""
    width = hi.m - lo.m
    if hi.lam <= 0:
        m = lo.m + lo.lam / lo.cv
    else:
        m = lo.m - f_lo * width / (f_hi - f_lo)
    margin = SAFEGUARD * width
    if not (lo.m + margin <= m <= hi.m - margin) or not math.isfinite(m):
        m = 0.5 * (lo.m + hi.m)
    return m


def _refine(dual: _Dual, cands: _Candidates, lo, hi, rtol, max_iter):
    """Step 5: shrink the bracket until primal and dual agree to round-off (or the multiplier is
    pinned); every bracket update offers its feasible candidates."""
    f_lo, f_hi, kept = lo.s, hi.s, 0            # Illinois: values of the secant ends
    for _ in range(max_iter):
        if dual.best.D - cands.val <= rtol * (1.0 + abs(dual.best.m)):
            break                               # certified to round-off
        mid = 0.5 * (lo.m + hi.m)
        if mid <= lo.m or mid >= hi.m:
            break                               # the multiplier is pinned to round-off
        t = dual.at(_next_multiplier(lo, hi, f_lo, f_hi))
        if t.s < 0:
            lo, f_lo = t, t.s
            if kept == 1:                       # hi kept twice: halve its value
                f_hi *= 0.5
            kept = 1
        else:
            hi, f_hi = t, t.s
            if kept == -1:
                f_lo *= 0.5
            kept = -1
        cands.from_bracket(lo, hi)


def _unwhiten(w: _Whitened, dual: _Dual, y, P, C, cost, amplitude) -> QCQPSolution:
    """Step 6: ``x = sqrt(amplitude a_eff) R^{-1} y`` with the exact cost, and the multipliers
    in the original scaling."""
    if w.boundary:
        case = "boundary"
    else:
        case = "amplitude active" if float(y @ y) > 1.0 - BOUNDARY_TOL else "amplitude inactive"
    x = math.sqrt(amplitude * w.a_eff) * (w.Rinv @ y)
    x = x * math.sqrt(cost / float(x @ C @ x))            # exact cost, to round-off
    amp_used = amplitude * w.a_eff
    best = dual.best
    return QCQPSolution(
        x=x, value=float(x @ P @ x), upper_bound=float(amp_used * w.sP * best.D),
        mu=float(best.m * w.sP / w.kappa), nu=float(max(best.lam, 0.0) * w.sP),
        amplitude_used=amp_used, amplitude_active=case != "amplitude inactive", case=case,
        iterations=dual.pencil.calls)


@single_threaded_blas
def solve_qcqp(P, C, A, cost, amplitude=1.0, tol=FEASIBILITY_TOL, rtol=1e-15, max_iter=200):
    """Global maximum of ``x'Px`` subject to ``x'Cx = cost`` and ``x'Ax <= amplitude``.

    Parameters
    ----------
    P, C, A : array_like or BlockDiag, shape (n, n)
        Symmetric; A positive definite (factorised), C any symmetric matrix (not inverted).
        With C and A block-diagonal of one layout (:class:`~gaitsearch.linalg.blockdiag.BlockDiag`,
        as the forms are) and n >= 256, the problem is whitened block by block and solved on
        a subspace with a Cholesky certificate (:mod:`gaitsearch.optimization.qcqp_blocks`),
        in about the time of one dense eigensolve; otherwise densely.
    cost, amplitude : float > 0
    tol : float
        Feasibility tolerance on the amplitude bound (see the module docstring).
    rtol : float
        Stop when the certificate gap is below ``rtol (1 + |mu|)`` in units of the scale of P
        (the round-off of ``lambda_max(P - mu C)`` in the whitened problem), or when the
        multiplier is pinned to round-off.
    max_iter : int
        Most refinement steps of the multiplier search (after bracketing).

    Returns
    -------
    QCQPSolution

    Raises
    ------
    Infeasible
        When ``cost > (1 + tol) * amplitude * lambda_max(C, A)``.
    ValueError
        For non-symmetric or non-finite matrices, or A not positive definite.

    Notes
    -----
    The dual ``min_mu mu c + max(lambda_max(P - mu C), 0)`` (module docstring) is minimised by a
    safeguarded search on its monotone subgradient ``c - v'Cv``: Newton steps on
    ``lambda_max(P - mu C) = 0`` (its derivative is ``-v'Cv``) towards a kink where the
    amplitude bound becomes inactive, secant (Illinois) steps where the subgradient changes sign
    smoothly, bisection otherwise.  Every bracket update yields a feasible candidate, so the
    search stops as soon as primal and dual agree to round-off.
    """
    cost = positive_number("cost", cost)
    amplitude = positive_number("amplitude", amplitude)
    if qcqp_blocks.applicable(P, C, A):
        for name, M in (("P", P), ("C", C), ("A", A)):
            _check_blocks(name, M, C.n)
        out = qcqp_blocks.solve_large(
            P, C, A, cost, amplitude, tol, dense_solver=solve_qcqp,
            infeasible=lambda kappa: _infeasible(kappa, cost, amplitude),
            boundary_tol=BOUNDARY_TOL)
        if out is not None:
            return QCQPSolution(**out)
    small = _solve_small(P, C, A, cost, amplitude, tol, rtol, max_iter)
    if small is not None:
        return small
    return _solve_dense(P, C, A, cost, amplitude, tol, rtol, max_iter)


def _check_blocks(name, M, n):
    """Shape, finiteness and symmetry of a BlockDiag (block by block) or dense matrix."""
    if not isinstance(M, BlockDiag):
        _check_matrix(name, M, n)
        return
    if M.n != n:
        raise ValueError(f"{name} must be a ({n}, {n}) matrix, got shape {M.shape}")
    for d in M.data:
        if not np.isfinite(d.max(initial=0.0) + d.min(initial=0.0)):   # no n x n temporary
            raise ValueError(f"{name} contains NaN or infinite entries")
        scale = max(float(d.max(initial=0.0)), -float(d.min(initial=0.0)), np.finfo(float).tiny)
        if d.shape[1] > _BAND:
            asym = max(_asymmetry(b) for b in d)
        else:
            asym = float(np.abs(d - d.transpose(0, 2, 1)).max(initial=0.0))
        if asym > 1e-10 * scale:
            raise ValueError(f"{name} must be symmetric")


def _solve_dense(P, C, A, cost, amplitude, tol, rtol, max_iter):
    """The dense route of :func:`solve_qcqp` (steps 1-6 of the module docstring)."""
    P = _check_matrix("P", P)
    n = P.shape[0]
    C = _check_matrix("C", C, n)
    A = _check_matrix("A", A, n)
    w = _whiten(P, C, A, cost, amplitude, tol)
    dual = _Dual(w)
    lo, hi = _bracket(dual, w.boundary)
    cands = _Candidates(w)
    if w.boundary:
        cands.from_top_eigenspace_of_C()
    cands.from_bracket(lo, hi)
    if lo is not None:
        _refine(dual, cands, lo, hi, rtol, max_iter)
    if cands.y is None:        # pragma: no cover - a bracket always yields a candidate
        raise RuntimeError("no feasible candidate found")
    return _unwhiten(w, dual, cands.y, P, C, cost, amplitude)


SMALL_N = 16
"""Largest n solved by the compiled solver (:mod:`gaitsearch.optimization.qcqp_kernels`):
the same steps, without the per-call overhead of numpy and of the Python objects (~1 ms for
the search's 6 x 6 problems, against ~20 us)."""

_SMALL = Entry(QK.solve, "small QCQP")
KERNEL_CONSTS = (BOUNDARY_TOL, CLUSTER_TOL, FLAT_SUBGRADIENT, SAFEGUARD, MAX_STEP)
"""The constants of the solve, in the order :func:`gaitsearch.optimization.qcqp_kernels.solve`
takes them."""
_CASES = ("amplitude inactive", "amplitude active", "boundary")


def _solve_small(P, C, A, cost, amplitude, tol, rtol, max_iter):
    """:func:`solve_qcqp` for n <= SMALL_N by the compiled solver, or None for a larger (or
    malformed: :func:`_check_matrix` raises then) problem."""
    shape = np.shape(P)
    if len(shape) != 2 or not 0 < shape[0] <= SMALL_N:     # before any dense copy
        return None
    mats = [np.array(M, dtype=float, order="C") for M in (P, C, A)]   # one signature
    n = shape[0]
    if any(M.shape != (n, n) for M in mats):
        return None
    cost = positive_number("cost", cost)
    amplitude = positive_number("amplitude", amplitude)
    out = _SMALL.call(*mats, cost, amplitude, float(tol), float(rtol), int(max_iter), KERNEL_CONSTS)
    status, which, x, yy, value, upper, mu, nu, amp_used, boundary, iterations, kappa = out
    if status == QK.NOT_FINITE or status == QK.ASYMMETRIC:
        _check_matrix("PCA"[which], mats[which], n)        # raises
    if status == QK.NOT_PD:
        raise ValueError("the amplitude form A must be positive definite")
    if status == QK.INFEASIBLE:
        max_cost = max(kappa, 0.0) * amplitude
        raise Infeasible(
            f"no control reaches C2 = {cost:g} with amplitude <= {amplitude:g}: the largest "
            f"C2 at that amplitude is {max_cost:.6g}", cost=cost, max_cost=max_cost)
    if status == QK.UNBOUNDED:
        raise RuntimeError("could not bracket the dual minimiser (unbounded multiplier)")
    if status == QK.NO_BRACKET:
        raise RuntimeError("could not bracket the dual minimiser")
    if status == QK.NO_CANDIDATE:        # pragma: no cover - a bracket always yields one
        raise RuntimeError("no feasible candidate found")
    case = _CASES[2 if boundary else int(yy > 1.0 - BOUNDARY_TOL)]
    return QCQPSolution(x=x, value=value, upper_bound=upper, mu=mu, nu=nu,
                        amplitude_used=amp_used, amplitude_active=case != "amplitude inactive",
                        case=case, iterations=iterations)

