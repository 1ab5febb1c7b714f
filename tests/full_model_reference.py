"""A slow, independent reference for the full nonlinear model: Chebyshev collocation on
elements at the control's own knots and the seam, scipy's Radau in time, nothing compiled.

It shares no code with :mod:`gaitsearch.full_model` (it reads a control only through the
control's own field evaluation) and no discretisation: the solver is a Galerkin spectral-element
method in the density and Fourier collocation in time; this is strong-form collocation in
``q = log(rho / rho_tilde)`` and an adaptive implicit Runge-Kutta method.

How to call it::

    import full_model_reference as ref          # tests/ on sys.path (pytest puts it there)
    st = ref.periodic_state(ctrl, lam, eps, n=24, rtol=1e-10)
    st.mean_V, st.cost, st.cost_mech, st.cost_chem, st.periods

``ctrl`` is a ``gaitsearch.Control`` (Fourier modes; elements of equal width, ``dnodes``) or a
``SegmentControl`` (e.g. ``gs.continuum_optimum(lam).control``; elements between its own knots).
``n`` is the polynomial degree on each element (``n + 1`` Chebyshev-Lobatto points), ``rtol``
Radau's relative tolerance; the error of ``mean_V`` falls exponentially in ``n`` down to about
``rtol``.  From outside the test suite: ``sys.path.insert(0, "tests")`` first.

The model (arXiv:2405.09302, section II, eq. (12) with the boundary conditions (13), in the
scaled variables), for ``q = log r``, ``r = rho / rho_tilde``, ``w = s + q``::

    d_t q = e^{-q} d_y J + lam (e^{-2q} - e^{-q} + u e^{-q}),    J = e^q (d_y w + V),

on y in [-1/2, 1/2] with ``J = 0`` at both edges and ``q(-1/2) = q(1/2)``; ``V`` is the third
condition's unknown, ``V = -d_y w`` at the seam.

Discretisation.  Each element carries the Chebyshev-Lobatto points of degree n, the interface
points shared.  At interior points the equation above holds (derivatives by the Chebyshev
differentiation matrix of the element).  At a point shared by two elements the flux is
continuous, i.e. (r being continuous) ``d_y w`` is: ``s' + q'`` from the left equals it from the
right, where ``s'`` (the control's own derivative, one-sided at its knots, where it jumps) is
read from the control.  At the seam, the one point y = -1/2 = 1/2, ``d_y w + V = 0`` from both
sides.  These conditions are linear in q and V, so the interface values and V are an affine
function of the interior values (one small dense solve, factored once); the interior values
obey an ODE, integrated by ``scipy.integrate.solve_ivp(method="Radau")`` with its dense analytic
Jacobian, augmented by the quadratures of V and of the two cost densities (under the same
error control):

* ``<V> = (1/T) int_0^T V dt``;
* mechanical cost ``<int -f d_y w dy>`` with ``f = -d_y s`` (section IV, eq. (18));
* chemical cost ``lam <int u (u + 1/r - 1) dy>``, written with the model as ``<int (J u' - r
  u_t) dy>`` (``lam (1/r - 1 + u) = d_t r - d_y J``; by parts in y with ``J = 0`` at the edges
  and in t over the period), so that no factor lam multiplies the error of q.

Integrals over y: Clenshaw-Curtis on each element's points.  The periodic state: the period map
iterated from ``q = 0`` until the state returns to within ``period_tol`` (default ``rtol eps``)
and ``<V>`` has settled; at lam = 0 the model is invariant under ``q -> q + c`` (the density's
scale, which no output depends on), and the state is normalised to unit mass after each period.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.integrate import solve_ivp
from threadpoolctl import threadpool_limits


@dataclass
class ReferenceState:
    """The reference's periodic state: ``mean_V``, the costs, and how it was reached."""

    mean_V: float
    cost_mech: float
    cost_chem: float
    periods: int
    defect: float
    q0: np.ndarray          # q at t = 0 on the points (E, n + 1)
    y: np.ndarray           # the points (E, n + 1)
    n: int
    rtol: float
    steps: int              # Radau steps over the last period

    @property
    def cost(self) -> float:
        return self.cost_mech + self.cost_chem


def chebyshev(n):
    """Chebyshev-Lobatto points ``x_j = -cos(pi j / n)`` (increasing), the differentiation
    matrix (Trefethen, Spectral Methods in MATLAB, ch. 6, diagonal by the negative row sum) and
    the Clenshaw-Curtis weights on [-1, 1]."""
    j = np.arange(n + 1)
    x = -np.cos(np.pi * j / n)
    c = np.where((j == 0) | (j == n), 2.0, 1.0) * (-1.0) ** j
    X = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (X + np.eye(n + 1))
    D -= np.diag(D.sum(axis=1))
    theta = np.pi * j / n
    w = np.zeros(n + 1)
    v = np.ones(n - 1)
    if n % 2 == 0:
        w[0] = w[n] = 1.0 / (n * n - 1)
        for k in range(1, n // 2):
            v -= 2.0 * np.cos(2 * k * theta[1:n]) / (4 * k * k - 1)
        v -= np.cos(n * theta[1:n]) / (n * n - 1)
    else:
        w[0] = w[n] = 1.0 / (n * n)
        for k in range(1, (n - 1) // 2 + 1):
            v -= 2.0 * np.cos(2 * k * theta[1:n]) / (4 * k * k - 1)
    w[1:n] = 2.0 * v / n
    return x, D, w


class _Elements:
    """The elements' points as (side, distance to that side's edge), their widths, and the
    control's time harmonics there: S' (one-sided at the element's ends), U, U'."""

    def __init__(self, ctrl, dnodes, n):
        x, D, wcc = chebyshev(n)
        dn = np.asarray(dnodes, dtype=float)
        left = [(-1.0, dn[i], dn[i + 1]) for i in range(dn.size - 1)]
        right = [(1.0, dn[i + 1], dn[i]) for i in range(dn.size - 2, -1, -1)]
        els = left + right                       # in order of increasing y, from the seam
        self.E, self.n = len(els), n
        self.D, self.x = D, x
        self.h = np.array([abs(b - a) for _, a, b in els])
        # distance of each point to its side's edge: y = side (1/2 - d); on the left half d
        # grows with y, on the right it falls
        side = np.array([[s] * (n + 1) for s, _, _ in els])
        d = np.array([a + (b - a) * (1 + x) / 2 for _, a, b in els])
        self.side, self.d = side, d
        self.y = side * (0.5 - d)
        self.wq = wcc[None, :] * self.h[:, None] / 2
        self.omega, self.K = float(ctrl.omega), _harmonics(ctrl)
        self.S1, self.U0, self.U1 = _fields(ctrl, side, d, els)

    def deriv(self, f):
        """``d_y f`` on each element (f: (E, n + 1))."""
        return (f @ self.D.T) * (2.0 / self.h)[:, None]


def _harmonics(ctrl):
    return ctrl.basis.K if hasattr(ctrl, "basis") else ctrl.K


def _fields(ctrl, side, d, els):
    """Per harmonic the complex amplitudes (K, E, n + 1) of s1', u1 and u1' at the points; at
    an element's ends the derivatives are the element's own (one-sided)."""
    if hasattr(ctrl, "spectrum"):                      # a Fourier Control: exact synthesis
        L = ctrl.basis.L
        ls = np.arange(-L, L + 1)
        y = side * (0.5 - d)
        e = np.exp(2j * np.pi * ls[:, None, None] * y[None])          # (2L+1, E, n+1)
        de = 2j * np.pi * ls[:, None, None] * e
        A = ctrl.spectrum
        return (np.einsum("kl,lej->kej", A[0], de), np.einsum("kl,lej->kej", A[1], e),
                np.einsum("kl,lej->kej", A[1], de))
    # a SegmentControl: its own splines, each element's ends nudged one ulp inside it so that
    # the spline evaluates the piece on this element (it is discontinuous in S' at the knots);
    # that needs every knot to be an element end exactly: an end a few ulps off a knot would
    # take the neighbouring piece's S' there, and the error would fall only like a power of n
    knots = np.asarray(ctrl.disc.dnodes, dtype=float)
    for _, a, b in els:
        inside = knots[(knots > min(a, b)) & (knots < max(a, b))]
        if inside.size:
            raise ValueError(f"the element [{float(min(a, b))!r}, {float(max(a, b))!r}] "
                             f"contains the control's knot {float(inside[0])!r}: the elements' ends must include "
                             "every knot exactly (dnodes)")
    dd = d.copy()
    for e, (_, a, b) in enumerate(els):
        lo, hi = min(a, b), max(a, b)
        dd[e] = np.clip(dd[e], np.nextafter(lo, np.inf), np.nextafter(hi, -np.inf))
    shape = d.shape
    s, dflat = side.ravel(), dd.ravel()
    S1, U1 = ctrl.complex_fields(None, 1, s, dflat)
    _, U0 = ctrl.complex_fields(None, 0, s, dflat)
    K = S1.shape[0]
    return S1.reshape(K, *shape), U0.reshape(K, *shape), U1.reshape(K, *shape)


class _Model:
    """The collocation ODE for the interior values, with V and the interface values eliminated
    (module docstring)."""

    def __init__(self, ctrl, lam, eps, dnodes, n):
        el = _Elements(ctrl, dnodes, n)
        self.el, self.lam, self.eps = el, float(lam), float(eps)
        E, D, h = el.E, el.D, el.h
        self.E, self.n = E, n
        self.NI = E * (n - 1)
        # linear conditions  MB z + MI qI + sigma(t) = 0,  z = (q at the element starts, V)
        MB = np.zeros((E + 1, E + 1))
        MI = np.zeros((E + 1, self.NI))
        MS = np.zeros((E + 1, E * (n + 1)))       # sigma = MS s' (the s' terms)

        def add_deriv(row, e, j, sign):
            g = 2.0 / h[e]
            MB[row, e] += sign * g * D[j, 0]
            MB[row, (e + 1) % E] += sign * g * D[j, n]
            MI[row, e * (n - 1):(e + 1) * (n - 1)] += sign * g * D[j, 1:n]
            MS[row, e * (n + 1) + j] += sign
        for e in range(1, E):               # d_y w continuous at the start of element e
            add_deriv(e, e - 1, n, 1.0)
            add_deriv(e, e, 0, -1.0)
        add_deriv(0, E - 1, n, 1.0)         # d_y w + V = 0 at the seam, from the left end ...
        MB[0, E] = 1.0
        add_deriv(E, 0, 0, 1.0)             # ... and from the right
        MB[E, E] = 1.0
        lu = sla.lu_factor(MB)
        self.G = -sla.lu_solve(lu, MI)       # z = G qI + Gs s'(t)
        self.Gs = -sla.lu_solve(lu, MS)
        # the four control fields at once: eps s1', eps u1, eps u1', eps d_t u1
        self._fields = np.stack([el.S1, el.U0, el.U1, el.U0])

    # --- control data at time t ----------------------------------------------------------
    def control(self, t):
        """``(eps s1', eps u1, eps u1', eps d_t u1)`` at the points at time t."""
        el = self.el
        wk = el.omega * np.arange(1, el.K + 1)
        e = np.exp(1j * wk * t)
        f = np.stack([e, e, e, 1j * wk * e])                  # (4, K)
        out = self.eps * np.real(np.einsum("fk,fkej->fej", f, self._fields))
        return out[0], out[1], out[2], out[3]

    def full(self, qI, z):
        E, n = self.E, self.n
        q = np.empty((E, n + 1))
        q[:, 1:n] = qI.reshape(E, n - 1)
        q[:, 0] = z[:E]
        q[:, n] = np.roll(z[:E], -1)
        return q, z[E]

    def state(self, t, qI):
        sp_, u, u1, ut = self.control(t)
        z = self.G @ qI + self.Gs @ sp_.ravel()
        q, V = self.full(qI, z)
        wp = sp_ + self.el.deriv(q)
        r = np.exp(q)
        J = r * (wp + V)
        return q, V, sp_, u, u1, ut, wp, r, J

    def rhs(self, t, y):
        NI, n, el, lam = self.NI, self.n, self.el, self.lam
        qI = y[:NI]
        q, V, sp_, u, u1, ut, wp, r, J = self.state(t, qI)
        Fq = np.exp(-q) * el.deriv(J)
        if lam:
            Fq += lam * (np.exp(-2 * q) - np.exp(-q) + u * np.exp(-q))
        out = np.empty(NI + 3)
        out[:NI] = Fq[:, 1:n].ravel()
        out[NI] = V
        out[NI + 1] = np.sum(el.wq * sp_ * wp)
        out[NI + 2] = np.sum(el.wq * (J * u1 - r * ut)) if lam else 0.0
        return out

    def jac(self, t, y):
        """The dense Jacobian of :meth:`rhs` (exact for q and the V quadrature; the cost
        quadratures' rows are left zero, which Radau's simplified Newton does not need)."""
        NI, E, n, el, lam = self.NI, self.E, self.n, self.el, self.lam
        qI = y[:NI]
        q, V, sp_, u, u1, ut, wp, r, J = self.state(t, qI)
        Jac = np.zeros((NI + 3, NI + 3))
        B = np.zeros((NI, E + 1))            # dF/dz: the interface values and V
        DJ = el.deriv(J)
        for e in range(E):
            g = 2.0 / el.h[e]
            De = g * el.D[1:n, :]                                 # interior rows, all points
            em = np.exp(-q[e, 1:n])
            # dF_i/dq_m for the element's points m (0..n), and dF_i/dV
            A = em[:, None] * (De * J[e][None, :] + (De * r[e][None, :]) @ (g * el.D))
            diag = -em * DJ[e, 1:n]
            if lam:
                diag += lam * (-2 * np.exp(-2 * q[e, 1:n]) + em - u[e, 1:n] * em)
            A[np.arange(n - 1), np.arange(1, n)] += diag
            dV = em * (De @ r[e])
            rows = slice(e * (n - 1), (e + 1) * (n - 1))
            Jac[rows, rows] = A[:, 1:n]
            B[rows, e] += A[:, 0]
            B[rows, (e + 1) % E] += A[:, n]
            B[rows, E] = dV
        Jac[:NI, :NI] += B @ self.G
        Jac[NI, :NI] = self.G[E]
        return Jac

    def mass(self, qI, t=0.0):
        q = self.state(t, qI)[0]
        return float(np.sum(self.el.wq * np.exp(q)))


def default_dnodes(ctrl):
    """The elements' ends as distances to the edge on each half: the SegmentControl's own
    knots, or four equal elements for a Fourier control."""
    if hasattr(ctrl, "disc"):
        return np.asarray(ctrl.disc.dnodes, dtype=float)
    return np.array([0.0, 0.25, 0.5])


def periodic_state(ctrl, lam, eps, *, n=24, rtol=1e-10, atol=None, dnodes=None,
                   period_tol=None, max_periods=60, mass=1.0) -> ReferenceState:
    """The periodic state of the full model driven by ``eps s1``, ``eps u1`` (module docstring).

    Parameters
    ----------
    n : int
        Polynomial degree on each element.
    rtol, atol : float
        Radau's tolerances (atol default ``rtol eps`` on q, scaled for the quadratures).
    dnodes : array, optional
        Element ends as distances to the edge (0 ... 1/2, mirrored on both halves): default
        :func:`default_dnodes`.
    period_tol : float, optional
        The state is periodic when one period moves it by at most this (max norm; default
        ``10 rtol eps``) and ``<V>`` by at most ``rtol`` relative.
    mass : float
        The start's mass (a uniform density).  Where the turnover is slow the mass relaxes
        only at the rate lam (over ``1 / lam``, many periods); a start at the periodic state's
        mass leaves a transient of the shape alone.
    """
    with threadpool_limits(1, "blas"):        # small dense matrices: threads only cost
        return _periodic_state(ctrl, float(lam), float(eps), n, rtol, atol, dnodes, period_tol,
                               max_periods, float(mass))


def _periodic_state(ctrl, lam, eps, n, rtol, atol, dnodes, period_tol, max_periods, mass):
    model = _Model(ctrl, lam, eps, default_dnodes(ctrl) if dnodes is None else dnodes, n)
    T = 2 * math.pi / model.el.omega
    NI = model.NI
    atol = rtol * eps if atol is None else atol
    scale = [eps / model.el.omega, eps * eps, eps * eps]
    atols = np.r_[np.full(NI, atol), [atol * s / eps for s in scale]]
    period_tol = 10 * rtol * eps if period_tol is None else period_tol
    qI = np.full(NI, math.log(mass))
    prev = None
    for p in range(1, max_periods + 1):
        sol = solve_ivp(model.rhs, (0.0, T), np.r_[qI, 0.0, 0.0, 0.0], method="Radau",
                        jac=model.jac, rtol=rtol, atol=atols)
        if not sol.success:
            raise RuntimeError(f"reference: Radau failed: {sol.message}")
        end = sol.y[:, -1]
        qT = end[:NI]
        if lam == 0.0:
            qT = qT - math.log(model.mass(qT))
        defect = float(np.max(np.abs(qT - qI)))
        mean_V = end[NI] / T
        settled = prev is not None and abs(mean_V - prev) <= rtol * abs(mean_V)
        qI = qT
        if defect <= period_tol and settled:
            q0 = model.state(0.0, qI)[0]
            return ReferenceState(mean_V=float(mean_V), cost_mech=float(end[NI + 1] / T),
                                  cost_chem=float(end[NI + 2] / T), periods=p, defect=defect,
                                  q0=q0, y=model.el.y, n=n, rtol=rtol, steps=sol.t.size - 1)
        prev = mean_V
    raise RuntimeError(f"reference: no periodic state in {max_periods} periods (defect "
                       f"{defect:.3g})")
