"""Fast turnover: the edge layer coupled to an outer field, ``P2* ~ c lam^(1/4)``, c = 0.20741.

Setting: K = 1, C2 = 1/2, amplitude <= 1, no uniform chemical mode (eq. (17)), the
circle picture of :mod:`gaitsearch.weak.spectral.solver` (the seam y = +-1/2 is the crawler's two
edges, where u1 and f1 = -d_y s1 may jump but s1, w1, d_y w1 are continuous).  Notation: T = S + U
(complex time amplitudes), Z = W - T, pair(a, b) = Re(a conj b)/2, and
``R = pair(W' + V1, Z' + U') + (1/2) pair(lam (Z + U), U + 3 Z)`` (eq. (26)),
``P2 = int H R dy`` with ``H = sinh(sqrt(lam) y) / (2 sinh(sqrt(lam)/2))`` (eq. (27)).

Derivation
----------
1. **Stretched coordinate.** Near the seam put ``X = sqrt(lam) (y - 1/2)`` (mod 1): X < 0 is the
   edge y = 1/2, X > 0 the edge y = -1/2, and the layer is one interval of the circle across the
   seam.  There ``H -> H_in(X) = -(1/2) sign(X) e^{-|X|}`` (Fourier transform ``i k/(1 + k^2)``),
   and eq. (21) ``(i Omega + lam) W - W_yy = i Omega S + lam T`` becomes
   ``W - W_XX = T + O(Omega/lam)``: **the layer is quasi-static**, ``W = G T`` with
   ``G = (1 - d_XX)^(-1)``.
2. **Costs in the layer.**  Eq. perf1 gives ``C2 = sqrt(lam) int pair(W_X, S_X) - pair(Z, U) dX``
   and with ``W = G T`` both terms combine to ``sqrt(lam) Q(T)``,
   ``Q(T) = (1/2) int k^2/(1 + k^2) |T^(k)|^2 dk/2 pi = (1/2) int T (T - G T) dX``: the layer
   cost sees only s1 + u1 (the large-lam degeneracy of eq. (40)), and a jump of T of size J
   costs ``sqrt(lam) J^2/4``.  In the outer region (scales O(1)) ``W = T + O(1/lam)`` and
   ``C2 = int |T'|^2/2 dy + O(1/lam)``.
3. **Scalings that balance cost and amplitude.**  Layer fields ``S = lam^(-1/4) sigma(X)``,
   ``U = lam^(-1/4) upsilon(X)``, ``T = lam^(-1/4) tau``: the layer cost is ``Q(tau) = O(1)``, the
   layer amplitude ``int |f1|^2 = int |sigma_X|^2/2 dX = O(1)`` (f1 ~ lam^(1/4) on a width
   lam^(-1/2)) while ``int |u1|^2 = O(lam^(-1))``: **u1 in the layer is free, only tau = sigma +
   upsilon is limited (by the cost)**.  An O(1) outer field (U, T) has O(1) cost and amplitude;
   it must be continuous at the seam up to the layer's O(lam^(-1/4)) jump (else the cost is
   O(sqrt(lam))), and ``int U = 0``.
4. **Where P2 comes from.**  Substituting ``U = Ubar + lam^(-1/4) upsilon`` (Ubar = the outer u1
   at the seam), ``Z = lam^(-1/4) zeta``, ``zeta = G tau - tau``, the term
   ``(lam/2) pair(Z + U, U + 3Z)`` has the part linear in the layer fields
   ``(lam^(3/4)/2) (pair(Ubar, upsilon + 3 zeta) + pair(zeta + upsilon, Ubar))
   = lam^(3/4) pair(Ubar, upsilon + 2 zeta)``, and integrated against H over the width
   lam^(-1/2) (``dy = lam^(-1/2) dX``) it gives

       P2 = lam^(1/4) pair(Ubar, l(sigma, tau)) + O(1),
       l = int H_in (upsilon + 2 zeta) dX = int H_in (2 G tau - tau) dX - int H_in sigma dX.

   Layer-layer and outer-outer products give O(1) (the outer ``(lam/4)|U|^2`` is even across
   the seam to leading order and H is odd).  Omega does not enter the leading order (the
   d_t terms are O(Omega/lam) in the layer and O(1) at most in the remainder).
   **So beta = 1/4, and the leading-order problem couples the layer to the outer region** through
   the single number Ubar: it is not a problem of the layer alone.  (The lead's heuristic, an
   outer field times a lam^(-1/4) layer, is confirmed; the layer's own quadratic P2 is O(1).)
5. **The leading-order problem** (static: real operators, so all phases align):

       c = max  (Ubar/2) (l_tau(tau) - l_sigma(sigma))
       s.t.  Q(tau) + int |T_out'|^2/2 <= 1/2,
             int (|S_out'|^2 + |U_out|^2)/2 + int |sigma_X|^2/2 <= 1,   U_out(seam) = Ubar.

   * Layer, by Cauchy-Schwarz in Fourier: ``max l_tau / sqrt(2 Q) = (int (1 - k^2)^2 / (1 +
     k^2)^3 dk/2 pi)^(1/2) = 1/2`` (k = tan t turns the integrand into cos^2 2t), attained by
     ``tau = sign(X) (e^{-|X|} - 1/2)`` (a jump of u1 at the seam); ``max -l_sigma /
     |sigma_X| = |e^{-|X|}/2| = 1/2``, attained by ``sigma_X ~ e^{-|X|}``.
     The limits of tau and sigma at X -> +-infinity differ by O(1): the outer field absorbs
     that O(lam^(-1/4)) mismatch with a ramp costing O(lam^(-1/2)).
   * Outer: for given Ubar = 1 the Pareto frontier of (amplitude, cost) is reached by
     ``U_n = 1/((eps q_n^2 + 1) S1)``, ``T_n = (1 - eps) U_n`` (n != 0, eps in (0, 1]:
     minimise amplitude + nu cost, eps = nu/(1 + nu)), with ``S1 = sum_{n != 0} 1/(eps q^2 +
     1)``, ``S2 = sum_{n != 0} 1/(eps q^2 + 1)^2`` in closed form from
     ``sum_n 1/(q_n^2 + a^2) = coth(a/2)/(2a)``: amplitude
     ``a_out = sum (eps^2 q^2 + 1) U_n^2 / 2 = (eps S1 + (1 - eps) S2) / (2 S1^2)`` (f1 = eps U'
     outside), cost
     ``c_out = (1 - eps)^2 (S1 - S2) / (2 eps S1^2)`` (times Ubar^2).
   * Hence ``c = max_{eps, Ubar} (Ubar/4) (sqrt(1 - 2 Ubar^2 c_out) + sqrt(2 - 2 Ubar^2 a_out))``,
     a smooth two-parameter maximisation (:func:`leading_constant`): c = 0.207413 at
     eps = 0.583, Ubar = 0.486 (the outer u1 spread over the body on the scale
     sqrt(eps) ~ 0.76, partly compensated by s1 = -eps u1).

Checks: :func:`discretised_problem` solves the leading-order problem of step 5 *without* the
Cauchy-Schwarz and frontier reductions, as a QCQP (finite elements on the stretched line with a
broken space for tau, whose jump at X = 0 is u1's; cosine modes for the outer field) with the
certified solver, converging to c under refinement; :func:`asymptotic_control` builds the
leading-order optimal control at a finite lam, whose exact spectral evaluation has
``P2 / lam^(1/4) -> c``, C2 -> 1/2, amplitude -> 1.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

from gaitsearch.optimization.certified import solve_qcqp
from gaitsearch.weak.spectral import solver as spectral

__all__ = ["BETA", "outer_frontier", "leading_value", "leading_constant", "layer_fe",
           "discretised_problem", "optimal_shape", "asymptotic_control", "evaluate_amplitudes",
           "fourier_optimum_split"]

BETA = 0.25
"""The exponent in ``P2* ~ c lam^beta`` (step 4)."""


# --------------------------------------------------------------------------------------------
# the reduced leading-order problem (step 5)
# --------------------------------------------------------------------------------------------
def _sums(eps):
    """``S1 = sum_{n != 0} 1/(eps q^2 + 1)``, ``S2 = sum_{n != 0} 1/(eps q^2 + 1)^2``,
    q = 2 pi n."""
    a = 1.0 / math.sqrt(eps)
    F = 1.0 / (2.0 * a * math.tanh(a / 2.0))                          # sum_n 1/(q^2 + a^2)
    dF = -1.0 / (2.0 * a * a * math.tanh(a / 2.0)) - 1.0 / (4.0 * a * math.sinh(a / 2.0) ** 2)
    S1 = F / eps - 1.0
    S2 = -dF / (2.0 * a) / eps**2 - 1.0
    return S1, S2


def outer_frontier(eps):
    """``(a_out, c_out)``: amplitude and cost of the outer field with seam value 1 on the
    Pareto frontier parameter eps in (0, 1] (step 5)."""
    if not 0.0 < eps <= 1.0:
        raise ValueError(f"eps must lie in (0, 1], got {eps!r}")
    S1, S2 = _sums(eps)
    a_out = (eps * S1 + (1.0 - eps) * S2) / (2.0 * S1**2)
    return a_out, (1.0 - eps) ** 2 * (S1 - S2) / (2.0 * eps * S1**2)


def leading_value(eps, Ubar):
    """The step-5 objective ``(Ubar/4)(sqrt(1 - 2 Ubar^2 c_out) + sqrt(2 - 2 Ubar^2 a_out))``
    (NaN outside the feasible range)."""
    a_out, c_out = outer_frontier(eps)
    q, b = 0.5 - Ubar**2 * c_out, 1.0 - Ubar**2 * a_out
    if q < 0 or b < 0:
        return math.nan
    return 0.25 * Ubar * (math.sqrt(2 * q) + math.sqrt(2 * b))


def _best_Ubar(eps):
    a_out, c_out = outer_frontier(eps)
    top = math.sqrt(min(1.0 / a_out, 0.5 / c_out if c_out > 0 else math.inf))
    r = minimize_scalar(lambda u: -leading_value(eps, u), bounds=(0.0, top), method="bounded",
                        options=dict(xatol=1e-13))
    return -r.fun, r.x


def leading_constant():
    """c in ``P2* ~ c lam^(1/4)`` from the reduced problem of step 5, with the optimum's parts.

    Returns a dict: ``c``, ``eps``, ``Ubar`` (outer u1 at the seam), ``layer_cost`` (Q(tau)),
    ``outer_cost``, ``layer_amplitude`` (of f1 in the layer), ``outer_amplitude`` and its
    split ``outer_amplitude_u`` / ``outer_amplitude_f``, and the P2 shares ``P2_tau``
    (the chemical-mechanical jump tau) and ``P2_sigma`` (the mechanical kink sigma).
    """
    r = minimize_scalar(lambda t: -_best_Ubar(math.exp(t))[0], bounds=(math.log(1e-3), 0.0),
                        method="bounded", options=dict(xatol=1e-11))
    eps = math.exp(r.x)
    c, Ubar = _best_Ubar(eps)
    a_out, c_out = outer_frontier(eps)
    S1, S2 = _sums(eps)
    amp_u = 0.5 * Ubar**2 * S2 / S1**2                                # int |U|^2/2
    q, b = 0.5 - Ubar**2 * c_out, 1.0 - Ubar**2 * a_out
    return dict(c=c, eps=eps, Ubar=Ubar, layer_cost=q, outer_cost=Ubar**2 * c_out,
                layer_amplitude=b, outer_amplitude=Ubar**2 * a_out, outer_amplitude_u=amp_u,
                outer_amplitude_f=Ubar**2 * a_out - amp_u,
                P2_tau=0.25 * Ubar * math.sqrt(2 * q), P2_sigma=0.25 * Ubar * math.sqrt(2 * b))


# --------------------------------------------------------------------------------------------
# the unreduced leading-order problem, discretised, solved by the certified QCQP
# --------------------------------------------------------------------------------------------
def _graded_nodes(n, X_max):
    """0 = X_0 < ... < X_n = X_max, spacing growing like sinh (fine near the seam)."""
    s = np.linspace(0.0, 1.0, n + 1)
    g = math.asinh(X_max / 0.05)
    return 0.05 * np.sinh(g * s)


def layer_fe(n=60, X_max=30.0, gauss=6):
    """P1 finite elements on ``[-X_max, X_max]`` for the layer functionals of steps 2 and 4.

    ``w`` (and sigma) continuous P1; tau broken at X = 0 (two nodes there: u1 may jump).
    Returns a dict of matrices and vectors in the node values:
    ``Q`` (cost form of tau), ``l_tau`` (vector of ``int H_in (2 G tau - tau)``), ``K_sigma``
    (``int sigma_X^2``, sigma pinned to 0 at X = 0), ``l_sigma`` (``int H_in sigma``),
    ``M_tau`` (mass of tau) and the nodes.  Neumann ends: constants are reproduced exactly.
    """
    xr = _graded_nodes(n, X_max)
    X = np.concatenate([-xr[::-1], xr[1:]])                  # continuous nodes, 0 at index n
    ne = len(X) - 1
    gx, gw = np.polynomial.legendre.leggauss(gauss)
    Nw = len(X)
    Nt = Nw + 1                                              # tau: node n doubled
    Mww = np.zeros((Nw, Nw)); Kww = np.zeros((Nw, Nw))
    Mwt = np.zeros((Nw, Nt)); Mtt = np.zeros((Nt, Nt))
    hw = np.zeros(Nw); ht = np.zeros(Nt)
    for e in range(ne):
        a, b = X[e], X[e + 1]
        L = b - a
        x = a + (gx + 1) * L / 2
        wq = gw * L / 2
        phi = np.stack([(b - x) / L, (x - a) / L])
        H = -0.5 * np.sign(0.5 * (a + b)) * np.exp(-np.abs(x))   # one sign per element
        iw = [e, e + 1]
        it = [e, e + 1] if e < n else [e + 1, e + 2]            # right of 0: shifted by one
        m = (phi * wq) @ phi.T
        k = np.array([[1, -1], [-1, 1]]) / L
        Mww[np.ix_(iw, iw)] += m
        Kww[np.ix_(iw, iw)] += k
        Mwt[np.ix_(iw, it)] += m
        Mtt[np.ix_(it, it)] += m
        hw[iw] += phi @ (wq * H)
        ht[it] += phi @ (wq * H)
    GM = np.linalg.solve(Mww + Kww, Mwt)                      # tau -> w = G tau
    Q = 0.5 * (Mtt - Mwt.T @ GM)
    l_tau = 2.0 * hw @ GM - ht
    keep = np.arange(Nw) != n                                # sigma(0) = 0
    return dict(Q=0.5 * (Q + Q.T), l_tau=l_tau, K_sigma=Kww[np.ix_(keep, keep)],
                l_sigma=hw[keep], M_tau=Mtt, nodes=X)


def discretised_problem(n_layer=60, n_outer=200, X_max=30.0, delta=1e-7):
    """The leading-order problem of step 5, unreduced, as ``solve_qcqp(P, C, A, 1/2, 1)``.

    Unknowns: outer cosine coefficients ``u_n``, ``t_n`` (n = 1..n_outer; U(d) = sum u_n sqrt(2)
    cos(2 pi n d), d the distance to the seam, ``int U = 0`` built in), the broken P1 values of
    tau and the continuous P1 values of sigma (:func:`layer_fe`).  Forms:
    ``P = sym(Ubar (l_tau . tau - l_sigma . sigma) / 2)``, ``C = Q(tau) + sum q^2 t_n^2 / 2``,
    ``A = sum (q^2 (u_n - t_n)^2 + u_n^2)/2 + sigma' K sigma / 2 + delta tau' M tau / 2``.
    tau carries no amplitude at leading order; ``delta`` (the physical value is O(1/lam)) keeps
    A positive definite and changes the optimum by O(delta).  Returns ``(c_h, solution)``.
    """
    fe = layer_fe(n_layer, X_max)
    N = n_outer
    q2 = (2 * math.pi * np.arange(1, N + 1)) ** 2
    nt, ns = fe["Q"].shape[0], fe["K_sigma"].shape[0]
    n = 2 * N + nt + ns
    iu, it = slice(0, N), slice(N, 2 * N)
    itau, isig = slice(2 * N, 2 * N + nt), slice(2 * N + nt, n)
    a = np.zeros(n); a[iu] = math.sqrt(2.0)                   # Ubar = a . x
    g = np.zeros(n); g[itau] = fe["l_tau"]; g[isig] = -fe["l_sigma"]
    P = 0.25 * (np.outer(a, g) + np.outer(g, a))
    C = np.zeros((n, n))
    C[it, it] = 0.5 * np.diag(q2)
    C[itau, itau] = fe["Q"]
    A = np.zeros((n, n))
    A[iu, iu] = 0.5 * np.diag(q2 + 1)
    A[it, it] = 0.5 * np.diag(q2)
    A[iu, it] = A[it, iu] = -0.5 * np.diag(q2)
    A[isig, isig] = 0.5 * fe["K_sigma"]
    A[itau, itau] = 0.5 * delta * fe["M_tau"]
    sol = solve_qcqp(P, C, A, 0.5, 1.0)
    return sol.value, sol


# --------------------------------------------------------------------------------------------
# the leading-order optimum as a control at finite lam, and the Fourier optima's own split
# --------------------------------------------------------------------------------------------
def optimal_shape():
    """The parameters of the leading-order optimum for :func:`asymptotic_control`."""
    p = leading_constant()
    return dict(eps=p["eps"], Ubar=p["Ubar"], alpha=math.sqrt(8 * p["layer_cost"]),
                beta=math.sqrt(8 * p["layer_amplitude"]), rate_tau=1.0, rate_sigma=1.0)


def asymptotic_control(lam, L, shape=None):
    """Fourier amplitudes ``(S, U)`` (modes -L..L, harmonic 1) of a leading-order control.

    Outer: ``U_out`` with ``U_n = Ubar / ((eps q^2 + 1) S1)``, ``S_out = -eps U_out``; layer:
    ``lam^(-1/4) sigma`` in s1 and ``lam^(-1/4) (tau - sigma)`` in u1 with
    ``tau = alpha sign(X) (e^{-r_tau |X|} - 1/2)`` and
    ``sigma = beta sign(X) (1 - e^{-r_sigma |X|}) / 2``, their far-field mismatch carried by the
    ramp y.  ``shape`` (dict of eps, Ubar, alpha, beta, rate_tau, rate_sigma) defaults to the
    optimum of step 5 (:func:`optimal_shape`, rates 1).  All coefficients in closed form
    (exponentially small terms e^{-sqrt(lam)/2} dropped), so the truncation to |l| <= L is exact.
    """
    sh = shape or optimal_shape()
    eps, Ub = sh["eps"], sh["Ubar"]
    S1, _ = _sums(eps)
    l = np.arange(-L, L + 1)
    k = 2 * math.pi * l
    sgn = np.where(l % 2 == 0, 1.0, -1.0)                     # e^{-i pi l}: seam at y = 1/2
    kappa = math.sqrt(lam)
    with np.errstate(divide="ignore", invalid="ignore"):
        ramp = np.where(l == 0, 0.0, 1j * sgn / k)            # coefficients of y (sawtooth)
    odd_exp = lambda r: -2j * sgn * k / ((r * kappa) ** 2 + k**2)  # noqa: E731  sign(X) e^{-r|X|}
    U_out = np.where(l == 0, 0.0, Ub / ((eps * k**2 + 1) * S1)) * sgn
    tau = sh["alpha"] * (odd_exp(sh["rate_tau"]) + ramp)
    sigma = sh["beta"] * (-0.5 * odd_exp(sh["rate_sigma"]) - ramp)
    s = lam ** -0.25
    S = -eps * U_out + s * sigma
    U = U_out + s * (tau - sigma)
    return S, U


def evaluate_amplitudes(S, U, lam, omega, split=False):
    """Exact spectral P2, C2, amplitude of harmonic-1 amplitudes S, U (modes -L..L); with
    ``split`` also ``P2_s_only``, ``P2_u_only`` and ``P2_cross`` as in
    :func:`fourier_optimum_split`."""
    if split:
        out = evaluate_amplitudes(S, U, lam, omega)
        out["P2_s_only"] = evaluate_amplitudes(S, 0 * U, lam, omega)["P2"]
        out["P2_u_only"] = evaluate_amplitudes(0 * S, U, lam, omega)["P2"]
        out["P2_cross"] = out["P2"] - out["P2_s_only"] - out["P2_u_only"]
        return out
    L = (len(S) - 1) // 2
    Ny = spectral.fft_size(L)
    r = spectral.evaluate_spectra(spectral.to_fft_order(S[None, :], Ny),
                                  spectral.to_fft_order(U[None, :], Ny), omega, lam)
    return dict(P2=float(r["P2"]), C2=float(r["C2_mech"] + r["C2_chem"]),
                amplitude=float(r["amplitude"]))


def fourier_optimum_split(gait, widths=5.0, n_grid=None):
    """How a certified Fourier optimum spends its amplitude: f1 vs u1, layer vs outer.

    ``layer`` means within ``widths / sqrt(lam)`` of the seam.  Returns a dict with the
    amplitude parts ``f_total``, ``u_total``, ``f_layer``, ``u_layer`` (time-averaged
    ``int f1^2`` etc., summing to the amplitude), ``u_seam`` (|U| at the seam: the mean of the
    two edges' values) and the gain split ``P2_s_only`` (P2 of the s1 part alone),
    ``P2_u_only`` and ``P2_cross`` (the rest: P2 is quadratic).
    """
    ctrl, lam = gait.control, gait.lam
    L = ctrl.basis.L
    Ny = n_grid or 64 * L
    A = spectral.to_fft_order(ctrl.spectrum, Ny)               # (2, K, Ny)
    _, q = spectral.wavenumbers(Ny)
    synth = lambda B: np.fft.ifft(B, axis=-1) * Ny  # noqa: E731
    f = synth(-1j * q * A[0])                                 # f1 = -d_y s1, (K, Ny)
    u = synth(A[1])
    y = np.arange(Ny) / Ny                                    # y_j = j/Ny, seam at y = 1/2
    d = np.abs(y - 0.5)
    layer = d < widths / math.sqrt(lam)
    dens = lambda F: 0.5 * np.sum(np.abs(F) ** 2, axis=0) / Ny  # noqa: E731
    fd, ud = dens(f), dens(u)
    # |U| at the seam: the Fourier series' value there (the mean of the two edges' values)
    ls = np.arange(-L, L + 1)
    seam = np.sum(ctrl.spectrum[1] * np.where(ls % 2 == 0, 1.0, -1.0), axis=-1)
    # the gain split P2 = P2(s1 alone) + P2(u1 alone) + cross, from the exact forms
    x = ctrl.coeffs
    is_s = (ctrl.basis.labels["field"] == "s").values
    P = gait.forms.P
    xs, xu = np.where(is_s, x, 0.0), np.where(is_s, 0.0, x)
    P2_s, P2_u = float(xs @ P @ xs), float(xu @ P @ xu)
    return dict(f_total=float(fd.sum()), u_total=float(ud.sum()), f_layer=float(fd[layer].sum()),
                u_layer=float(ud[layer].sum()), u_seam=float(np.abs(seam).max()),
                P2_s_only=P2_s, P2_u_only=P2_u, P2_cross=float(gait.P2) - P2_s - P2_u)
