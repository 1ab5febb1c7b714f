"""The dense solver of :func:`gaitsearch.optimization.qcqp.solve_qcqp`, in the named steps of
that module's docstring: whiten, dual, bracket, candidates, refine, unwhiten (on numpy and
LAPACK; the same steps compiled for small n: :mod:`gaitsearch.optimization.qcqp_kernels`)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from gaitsearch.optimization.qcqp_problem import (BOUNDARY_TOL, CLUSTER_TOL, FLAT_SUBGRADIENT,
                                                  MAX_STEP, SAFEGUARD, QCQPSolution,
                                                  _check_matrix, _infeasible)

__all__ = ["_solve_dense"]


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
