"""Certified optimal gaits in a control basis, and a local optimiser like the paper's.

The problem (section IV, eqs. perf1, perf_2, ineq_const) in a basis with coefficients x is the
quadratically constrained quadratic programme

    maximise  P2 = x'Px   subject to   C2 = x'Cx = cost,   amplitude = x'Ax <= a,

with the forms of :mod:`gaitsearch.forms`: A positive definite, C symmetric (positive
semi-definite for this model, singular at lam = 0, nearly singular at large lam; it is never
inverted) and P indefinite.  :func:`optimize` returns its global maximum together with a dual
bound that proves it; :func:`optimize_local` runs scipy's interior-point ``trust-constr`` from
random starts, as the paper did for Fig. optP2, so the two can be compared.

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
s-only ansatz has amplitude = 2 C2 identically, PAPER-NOTES item 9) has its optimum on the top
eigenspace E_C of C, ``lambda_max(P|E_C)``, computed directly; D then decreases to it as
mu -> -infinity.  It is reached at finite mu when E_C is invariant under P, as in both lam = 0
cases of the paper (gap at round-off); otherwise the reported bound is D at the mu where the
subgradient vanished to 1e-13, and the gap is of order 1e-6.
Feasibility is decided at the stated tolerance: the problem is feasible when
``cost <= (1 + tol) * a * lambda_max(C, A)`` with ``tol = 1e-10``; when
``lambda_max < cost/a <= (1 + tol) lambda_max`` the amplitude bound used is raised to
``cost/lambda_max`` (at most ``a (1 + tol)``) and the gait reports that amplitude.

Cost
----
One Cholesky factorisation of A, then extreme eigenpairs of n x n matrices (LAPACK's subset
driver): 3 to set up, 10 to 30 in the search for mu*.  A basis of a few hundred coefficients
takes about 0.1-0.5 s, forms included; dense linear algebra runs with one BLAS thread
(:mod:`gaitsearch.threads`).

Canonical phase
---------------
A time shift maps gaits onto gaits of equal P2, cost and amplitude, so optima come in circles.
The reported control is the representative in which a reference pair of coefficients has its
cosine coefficient positive and its sine partner zero: see :func:`canonical_phase`.
"""
from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import pandas as pd
import scipy.linalg as sla

from gaitsearch import limits
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.checks import positive_number
from gaitsearch.weak.evaluation import check_lam
from gaitsearch.search.feasible import Infeasible as _FeasibleSetEmpty
from gaitsearch.weak.forms import Forms, quadratic_forms
from gaitsearch.threads import single_threaded_blas

__all__ = ["Gait", "Infeasible", "QCQPSolution", "solve_qcqp", "optimize", "canonical_phase",
           "optimize_local", "FEASIBILITY_TOL"]

FEASIBILITY_TOL = 1e-10
"""Relative tolerance on the amplitude bound when deciding feasibility (amplitude <= 1 + 1e-10)."""


class Infeasible(_FeasibleSetEmpty):
    """No control of the basis reaches ``C2 = cost`` with ``amplitude <= amplitude bound``.

    A ValueError, and a :class:`gaitsearch.search.feasible.Infeasible`, so either ``except`` catches it.

    Attributes
    ----------
    cost : float
        The cost asked for.
    max_cost : float
        The largest C2 any control of the basis reaches at the amplitude bound,
        ``amplitude * lambda_max(C, A)``.
    """

    def __init__(self, message, cost=None, max_cost=None):
        super().__init__(message)
        self.cost = cost
        self.max_cost = max_cost


# --------------------------------------------------------------------------------------------
# the QCQP: max x'Px  s.t.  x'Cx = cost,  x'Ax <= amplitude
# --------------------------------------------------------------------------------------------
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


def _check_matrix(name, M, n=None):
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or (n is not None and M.shape[0] != n):
        want = f"({n}, {n})" if n else "square"
        raise ValueError(f"{name} must be a {want} matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} contains NaN or infinite entries")
    scale = max(np.abs(M).max(), np.finfo(float).tiny)
    if np.abs(M - M.T).max() > 1e-10 * scale:
        raise ValueError(f"{name} must be symmetric")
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


@single_threaded_blas
def solve_qcqp(P, C, A, cost, amplitude=1.0, tol=FEASIBILITY_TOL, rtol=1e-15, max_iter=200):
    """Global maximum of ``x'Px`` subject to ``x'Cx = cost`` and ``x'Ax <= amplitude``.

    Parameters
    ----------
    P, C, A : array_like, shape (n, n)
        Symmetric; A positive definite (factorised), C any symmetric matrix (not inverted).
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
    P = _check_matrix("P", P)
    n = P.shape[0]
    C = _check_matrix("C", C, n)
    A = _check_matrix("A", A, n)
    cost = positive_number("cost", cost)
    amplitude = positive_number("amplitude", amplitude)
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
        max_cost = max(kappa, 0.0) * amplitude
        raise Infeasible(
            f"no control reaches C2 = {cost:g} with amplitude <= {amplitude:g}: the largest "
            f"C2 at that amplitude is {max_cost:.6g}", cost=cost, max_cost=max_cost)
    a_eff = max(1.0, chat)
    c = chat / a_eff                    # target of y'Cy on the unit ball, in (0, 1]
    Ch = Cw / kappa                     # lambda_max(Ch) = 1
    sP = max(abs(_extreme_eig(Pw, top=False)[0]), abs(_extreme_eig(Pw)[0])) or 1.0  # |P|_A
    Ph = Pw / sP
    pencil = _Pencil(Ph, Ch)

    dual = {"D": math.inf}                          # the best bound met so far

    def info(m):
        lam_top, v, cv, pv = pencil.top(m)
        D = m * c + max(lam_top, 0.0)
        s = c - cv if lam_top > 0 else c          # an element of the subdifferential of D
        t = dict(m=m, lam=lam_top, v=v, cv=cv, pv=pv, D=D, s=s)
        if D < dual["D"]:
            dual.update(t)
        return t

    # --- bracket the minimiser: s(lo) < 0 <= s(hi) --------------------------------------
    boundary = c >= 1.0 - 1e-12
    hi = info(0.0)
    step = 1.0
    lo = None
    if hi["s"] < 0:
        lo, hi = hi, None
        while hi is None:
            t = info(lo["m"] + step)
            if t["s"] >= 0:
                hi = t
            else:
                lo = t
            step *= 2.0
            if step > 1e30:
                raise RuntimeError("could not bracket the dual minimiser (unbounded multiplier)")
    else:
        # Going left, s -> c - 1 < 0 unless c = 1 to round-off: then the feasible set is the
        # top eigenspace of C (the boundary case) and D may decrease all the way to -infinity
        # in mu, with a subgradient that is zero to round-off.
        while lo is None:
            t = info(hi["m"] - step)
            if t["s"] < 0:
                lo = t
            else:
                hi = t
                if boundary and t["lam"] > 0 and abs(t["s"]) <= 1e-13:
                    break
                if step > 1e30:
                    raise RuntimeError("could not bracket the dual minimiser")
            step *= 2.0

    # --- candidates: feasible points from the current bracket ----------------------------
    best = {"val": -math.inf, "y": None}

    def offer(y, val):
        if val > best["val"]:
            best["val"], best["y"] = val, y

    def candidates(lo, hi):
        for side in (lo, hi):
            if side is not None and side["lam"] > 0 and side["cv"] >= c:
                # scale the top eigenvector onto the cost: |y|^2 = c/cv <= 1
                offer(side["v"] * math.sqrt(c / side["cv"]), c / side["cv"] * side["pv"])
        if lo is not None and hi is not None and hi["lam"] > 0 and hi["cv"] < c < lo["cv"]:
            comb = _combine(lo["v"], hi["v"], Ch, Ph, c)
            if comb is not None:
                offer(*comb)

    if boundary:
        # the feasible set is (to the tolerance) the unit sphere of the top eigenspace of C:
        # maximise P there (eigenvalues within 1e-8 of the top count as one cluster)
        evC, VC = np.linalg.eigh(Ch)
        E = VC[:, evC >= 1.0 - 1e-8]
        wE, UE = np.linalg.eigh(E.T @ Ph @ E)
        v = E @ UE[:, -1]
        cv = float(v @ Ch @ v)
        offer(v * math.sqrt(c / cv), c / cv * float(v @ Ph @ v))
    candidates(lo, hi)
    if lo is not None:
        f_lo, f_hi, kept = lo["s"], hi["s"], 0      # Illinois: values of the secant ends
        for _ in range(max_iter):
            if dual["D"] - best["val"] <= rtol * (1.0 + abs(dual["m"])):
                break                                 # certified to round-off
            width = hi["m"] - lo["m"]
            mid = 0.5 * (lo["m"] + hi["m"])
            if mid <= lo["m"] or mid >= hi["m"]:
                break                                 # the multiplier is pinned to round-off
            if hi["lam"] <= 0:
                # towards the kink lambda_max(P - mu C) = 0 (amplitude bound inactive): Newton
                # on lambda_max, whose derivative is -v'Cv; by convexity it stays left of it
                m = lo["m"] + lo["lam"] / lo["cv"]
            else:
                m = lo["m"] - f_lo * width / (f_hi - f_lo)
            margin = 0.05 * width
            if not (lo["m"] + margin <= m <= hi["m"] - margin) or not math.isfinite(m):
                m = mid                                # safeguard: bisection
            t = info(m)
            if t["s"] < 0:
                lo, f_lo = t, t["s"]
                if kept == 1:                          # hi kept twice: halve its value
                    f_hi *= 0.5
                kept = 1
            else:
                hi, f_hi = t, t["s"]
                if kept == -1:
                    f_lo *= 0.5
                kept = -1
            candidates(lo, hi)

    if best["y"] is None:        # pragma: no cover - a bracket always yields a candidate
        raise RuntimeError("no feasible candidate found")
    y = best["y"]
    m_star, nu_hat, ub_hat = dual["m"], max(dual["lam"], 0.0), dual["D"]
    if boundary:
        case = "boundary"
    else:
        case = "amplitude active" if float(y @ y) > 1.0 - 1e-12 else "amplitude inactive"

    # back to the original variables: x = sqrt(amplitude a_eff) R^{-1} y
    scale = math.sqrt(amplitude * a_eff)
    x = scale * (Rinv @ y)
    x = x * math.sqrt(cost / float(x @ C @ x))            # exact cost, to round-off
    value = float(x @ P @ x)
    amp_used = amplitude * a_eff
    return QCQPSolution(
        x=x, value=value, upper_bound=float(amp_used * sP * ub_hat),
        mu=float(m_star * sP / kappa), nu=float(nu_hat * sP), amplitude_used=amp_used,
        amplitude_active=case != "amplitude inactive", case=case, iterations=pencil.calls)


# --------------------------------------------------------------------------------------------
# canonical phase
# --------------------------------------------------------------------------------------------
def _pairs(basis: Basis):
    """Per harmonic k: list of (cos index, sin index) of the modes, in basis order."""
    _, k, tm, _, _ = basis.index_arrays
    out = {}
    for i in np.flatnonzero(tm == 0):
        out.setdefault(int(k[i]), []).append((int(i), int(basis.time_partner[i])))
    return out


def canonical_phase(ctrl: Control, rtol: float = 1e-6) -> Control:
    """The time-shifted copy of ``ctrl`` in canonical phase.

    Write each mode's pair of coefficients (time cos, time sin) of harmonic k as
    ``z = c_cos - i c_sin``; a time shift tau multiplies it by ``exp(i k omega tau)``.  The
    reference harmonic k1 is the lowest one whose largest pair norm is at least ``rtol`` times
    the largest pair norm of the control; its reference pair is the first pair in basis order
    whose norm is within a relative ``rtol`` of that harmonic's largest.  The shift makes the
    reference pair's cosine coefficient positive and its sine coefficient zero (set exactly to
    zero).  That fixes tau up to multiples of T/k1; when harmonics other than multiples of k1
    are present, the remaining choice maximises the cosine coefficient of the next such
    harmonic's reference pair.  Pair norms are invariant under time shifts, so the result does
    not depend on the phase of the input (only exact ties, to within ``rtol``, of pair norms
    could make it).

    Examples
    --------
    >>> import gaitsearch as gs
    >>> c = canonical_phase(gs.limits.travelling_wave().time_shifted(0.01))
    >>> bool(c.coeffs[0] > 0), float(c.coeffs[2])     # reference pair (s_cc, s_sc)
    (True, 0.0)
    """
    if not isinstance(ctrl, Control):
        raise TypeError(f"ctrl must be a gaitsearch.Control, got {type(ctrl).__name__}")
    x = ctrl.coeffs
    pairs = _pairs(ctrl.basis)
    z = {k: np.array([x[i] - 1j * x[j] for i, j in p]) for k, p in pairs.items()}
    peak = max(np.abs(v).max() for v in z.values())
    if peak == 0:
        return ctrl
    present = sorted(k for k, v in z.items() if np.abs(v).max() >= rtol * peak)

    def reference(k):
        mags = np.abs(z[k])
        return int(np.flatnonzero(mags >= (1.0 - rtol) * mags.max())[0])

    omega, T = ctrl.omega, ctrl.period
    k1 = present[0]
    r1 = reference(k1)
    tau0 = -np.angle(z[k1][r1]) / (k1 * omega)
    cands = [tau0 + j * T / k1 for j in range(k1)]
    for k in present[1:]:
        if len(cands) == 1:
            break
        if k % k1 == 0:
            continue
        r = reference(k)
        score = np.array([(z[k][r] * np.exp(1j * k * omega * t)).real for t in cands])
        cands = [t for t, s in zip(cands, score) if s >= score.max() - 1e-9 * abs(z[k][r])]
    shifted = ctrl.time_shifted(cands[0])
    xs = np.array(shifted.coeffs)
    i, j = pairs[k1][r1]
    xs[j] = 0.0
    xs[i] = abs(xs[i])
    return Control(ctrl.basis, xs)


# --------------------------------------------------------------------------------------------
# the public optimiser
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Gait:
    """A certified optimal gait of one basis at one lambda.

    Attributes
    ----------
    P2, C2_mech, C2_chem, amplitude : float
        Of ``control`` (eqs. perf_2, perf1, ineq_const), from the quadratic forms.
    control : Control
        The optimum, in canonical phase (:func:`canonical_phase`).
    upper_bound : float
        Dual bound: no control of the basis with ``C2 = cost`` and amplitude within the bound
        has a larger P2.  ``upper_bound - P2`` is the certificate gap.
    lam, cost, amplitude_bound : float
        The problem: turnover ratio, imposed C2 and amplitude bound.
    basis : Basis
    mu, nu : float
        Multipliers: ``P - mu C - nu A`` is negative semidefinite, nu >= 0, and
        ``upper_bound = mu cost + nu amplitude_used``.
    amplitude_used : float
        The amplitude bound actually used (``amplitude_bound`` unless feasibility needed the
        1e-10 tolerance).
    case : str
        "amplitude active", "amplitude inactive" or "boundary".
    solver : str
        Which solver supplied the forms ("spectral", "fd", "fd+richardson").
    grid : tuple
        The forms' grid: ``(None, Ny)`` spectral (Ny: product grid), ``(Nt, Ny)`` FD.
    iterations : int
        Eigenvalue problems solved.
    seconds : float
        Wall time, forms included.
    """

    P2: float
    C2_mech: float
    C2_chem: float
    amplitude: float
    control: Control
    upper_bound: float
    lam: float
    basis: Basis
    cost: float
    amplitude_bound: float
    mu: float
    nu: float
    amplitude_used: float
    case: str
    solver: str
    grid: tuple
    iterations: int
    seconds: float = 0.0
    forms: Optional[Forms] = field(default=None, repr=False, compare=False)

    @property
    def C2(self) -> float:
        return self.C2_mech + self.C2_chem

    @property
    def amplitude_active(self) -> bool:
        """Whether the optimum uses the full amplitude bound (``case != "amplitude inactive"``)."""
        return self.case != "amplitude inactive"

    @property
    def gap(self) -> float:
        """Certificate gap ``upper_bound - P2``: round-off when the optimum is certified."""
        return self.upper_bound - self.P2

    @property
    def theta(self) -> float:
        """The order parameter of section VIII from the (k, l) = (1, 1) block of s1 (of u1 for a
        chemical-only basis)."""
        return limits.theta(self.control, field="s" if "s" in self.basis.fields else "u")

    def evaluate(self, method="spectral", **options):
        """Re-evaluate the control with :func:`gaitsearch.evaluate` (an independent check)."""
        from gaitsearch.weak.evaluation import evaluate
        return evaluate(self.control, self.lam, method=method, **options)

    def as_dict(self) -> dict:
        return dict(lam=self.lam, P2=self.P2, upper_bound=self.upper_bound, gap=self.gap,
                    C2=self.C2, C2_mech=self.C2_mech, C2_chem=self.C2_chem,
                    amplitude=self.amplitude, mu=self.mu, nu=self.nu, case=self.case,
                    theta=self.theta)

    def to_frame(self) -> pd.DataFrame:
        """One-row DataFrame of :meth:`as_dict` with the coefficients as a JSON list
        (``coeffs``) and the basis (``basis``), as :func:`random_search` tables hold them."""
        return pd.DataFrame([{**self.as_dict(), "basis": self.control.basis.describe(),
                              "coeffs": json.dumps(self.control.coeffs.tolist())}])


@single_threaded_blas
def optimize(basis: Basis, lam, cost=0.5, amplitude=1.0, solver="spectral", tol=FEASIBILITY_TOL,
             canonical=True, **solver_options) -> Gait:
    """Certified global optimum of P2 at ``C2 = cost``, ``amplitude <= amplitude`` in ``basis``.

    Maximises P2 (eqs. second_order_aver, perf_2) over the controls of ``basis`` subject to the
    cost C2 of eq. perf1 equal to ``cost`` and the amplitude of eq. ineq_const at most
    ``amplitude``.  The problem is a QCQP in the coefficients (:mod:`gaitsearch.forms`); its
    global maximum is found with a dual bound proving it (module docstring: the bound is tight
    for two quadratic constraints one of which is positive definite).

    Parameters
    ----------
    basis : Basis
    lam : float >= 0
    cost : float > 0
        The imposed C2; the paper's value is C2^0 = 1/2 (section V).
    amplitude : float > 0
        Bound on ``<mean(f1**2 + u1**2)>``; the paper's value is 1 (eq. ineq_const).
    solver : {"spectral", "fd"}
        Which solver supplies the quadratic forms (:func:`gaitsearch.weak.forms.quadratic_forms`).
    tol : float
        Feasibility tolerance on the amplitude (default 1e-10, see the module docstring).
    canonical : bool
        Put the control in canonical phase (:func:`canonical_phase`).
    **solver_options
        Passed to the solver: for "fd", ``grid=(Nt, Ny)`` and ``richardson=``
        (:func:`gaitsearch.weak.forms.fd_forms`).

    Returns
    -------
    Gait

    Raises
    ------
    Infeasible
        When no control of the basis reaches the cost within the amplitude bound, e.g. the
        chemical-only ansatz below lambda of about 1/2 (PAPER-NOTES item 9) or at lam = 0
        (C2 = 0 identically, item 6).  With FD forms at small lambda (below about 1e-2 for the
        ansatz, where the largest C2 at amplitude 1 exceeds 1/2 by only ~0.013 lambda^2) the
        truncation error can decide feasibility: the message says so, and ``tol=`` of the FD
        error's size lifts it.

    Examples
    --------
    >>> import gaitsearch as gs
    >>> g = gs.optimize(gs.Basis(), 0.0)
    >>> round(g.P2 * 4 * 3.141592653589793, 10), abs(g.gap) < 1e-14
    (1.0, True)
    """
    if not isinstance(basis, Basis):
        raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    lam = check_lam(lam)
    t0 = _time.perf_counter()
    F = quadratic_forms(basis, lam, solver=solver, **solver_options)
    try:
        sol = solve_qcqp(F.P, F.C, F.A, cost, amplitude, tol=tol)
    except Infeasible as exc:
        hint = ""
        if F.solver != "spectral" and exc.max_cost >= cost * (1 - 1e-4):
            hint = (f" (the {F.solver} forms on grid {F.grid} carry a discretisation error that "
                    "can exceed the feasibility tolerance this close to the boundary: pass a "
                    "larger tol= or use solver='spectral')")
        raise Infeasible(f"{basis.describe()} at lam = {lam:g}: {exc}{hint}", cost=exc.cost,
                         max_cost=exc.max_cost) from None
    ctrl = Control(basis, sol.x)
    if canonical:
        ctrl = canonical_phase(ctrl)
    v = F.values(ctrl.coeffs)
    return Gait(P2=float(v["P2"]), C2_mech=float(v["C2_mech"]), C2_chem=float(v["C2_chem"]),
                amplitude=float(v["amplitude"]), control=ctrl, upper_bound=sol.upper_bound,
                lam=lam, basis=basis, cost=float(cost), amplitude_bound=float(amplitude),
                mu=sol.mu, nu=sol.nu, amplitude_used=sol.amplitude_used, case=sol.case,
                solver=F.solver, grid=F.grid, iterations=sol.iterations,
                seconds=_time.perf_counter() - t0, forms=F)


# --------------------------------------------------------------------------------------------
# a local optimiser like the paper's
# --------------------------------------------------------------------------------------------
@single_threaded_blas
def optimize_local(basis: Basis, lam, n_starts=20, seed=0, cost=0.5, amplitude=1.0,
                   solver="spectral", maxiter=1000, gtol=1e-10, xtol=1e-12, barrier_tol=1e-10,
                   reference: Optional[Gait] = None, rtol=1e-5,
                   **solver_options) -> pd.DataFrame:
    """Interior-point local optimisation (scipy ``trust-constr``) from random starts.

    Like the paper's Karush-Kuhn-Tucker solution of section VIII ("an interior-point method"),
    on the same QCQP as :func:`optimize`: maximise x'Px subject to x'Cx = cost (equality) and
    x'Ax <= amplitude, with exact gradients and Hessians of the quadratic forms.

    Starts: directions uniform on the amplitude ellipsoid (Gaussian in the coordinates where A is
    the identity), scaled onto the cost, ``x'Cx = cost``, or to the amplitude bound when the
    cost is out of reach along that direction.  Start i uses
    ``numpy.random.SeedSequence(seed).spawn(n_starts)[i]``, so a run does not depend on how many
    starts precede it.

    Parameters
    ----------
    basis, lam, cost, amplitude, solver, **solver_options
        As for :func:`optimize`.
    n_starts : int
    seed : int
    maxiter, gtol, xtol, barrier_tol
        Options of ``trust-constr`` (tighter than scipy's defaults, which stop with P2 a few
        1e-6 short of the optimum).
    reference : Gait, optional
        A certified optimum; adds the column ``hit`` (feasible and within ``rtol`` of its P2).
    rtol : float
        Relative tolerance for ``hit``.  The interior-point iterates end slightly inside the
        amplitude bound (by 1e-9 to 1e-6 of it), which costs P2 the same relative amount, so
        1e-5 separates "converged to the certified optimum" from "stopped elsewhere".

    Returns
    -------
    pandas.DataFrame
        One row per start: start, P2, C2, amplitude, violation (largest constraint violation,
        relative), feasible (violation <= 1e-6), success, status, nit, seconds, coeffs (the
        final coefficient vector as a JSON list, as in the tables of
        :func:`gaitsearch.random_search`), and ``hit`` when a reference is given.
    """
    from scipy.optimize import NonlinearConstraint, minimize

    if not isinstance(basis, Basis):
        raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    if isinstance(n_starts, bool) or int(n_starts) != n_starts or n_starts < 1:
        raise ValueError(f"n_starts must be a positive integer, got {n_starts!r}")
    lam = check_lam(lam)
    cost = positive_number("cost", cost)
    amplitude = positive_number("amplitude", amplitude)
    F = quadratic_forms(basis, lam, solver=solver, **solver_options)
    P, C, A = F.P, F.C, F.A
    Rinv = sla.solve_triangular(sla.cholesky(A), np.eye(basis.size))
    cons = [
        NonlinearConstraint(lambda x: x @ C @ x, cost, cost, jac=lambda x: 2 * C @ x,
                            hess=lambda x, v: 2 * v[0] * C),
        NonlinearConstraint(lambda x: x @ A @ x, -np.inf, amplitude, jac=lambda x: 2 * A @ x,
                            hess=lambda x, v: 2 * v[0] * A),
    ]
    rows = []
    for i, ss in enumerate(np.random.SeedSequence(seed).spawn(int(n_starts))):
        rng = np.random.default_rng(ss)
        d = Rinv @ rng.standard_normal(basis.size)
        d /= math.sqrt(d @ A @ d)
        cd = d @ C @ d
        r = math.sqrt(cost / cd) if cd > 0 and cost / cd <= amplitude else math.sqrt(amplitude)
        t0 = _time.perf_counter()
        res = minimize(lambda x: -(x @ P @ x), r * d, jac=lambda x: -2 * P @ x,
                       hess=lambda x: -2 * P, method="trust-constr", constraints=cons,
                       options=dict(maxiter=maxiter, gtol=gtol, xtol=xtol,
                                    barrier_tol=barrier_tol, verbose=0))
        x = res.x
        c2, amp = float(x @ C @ x), float(x @ A @ x)
        viol = max(abs(c2 - cost) / cost, max(amp - amplitude, 0.0) / amplitude)
        rows.append(dict(start=i, P2=float(x @ P @ x), C2=c2, amplitude=amp, violation=viol,
                         feasible=viol <= 1e-6, success=bool(res.success), status=res.status,
                         nit=res.nit, seconds=_time.perf_counter() - t0,
                         coeffs=json.dumps([float(c) for c in x])))
    df = pd.DataFrame(rows)
    if reference is not None:
        df["hit"] = df["feasible"] & (np.abs(df["P2"] - reference.P2)
                                      <= rtol * max(abs(reference.P2), 1e-300))
    return df
