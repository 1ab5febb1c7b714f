"""Compiled mode-wise closed forms of the spectral and finite-difference evaluations of one
modal control (the single-call path of :mod:`gaitsearch.weak.fd.single`).

A control of a :class:`~gaitsearch.controls.basis.Basis` holds, per temporal harmonic k, the
spatial Fourier modes ``e^{2 pi i l y}``, ``|l| <= L``, with complex amplitudes ``S, U``
(``basis.synthesis @ x``).  Both routes are diagonal in these modes, so every functional is a
finite sum over the modes (or over pairs of them), independent of any grid size:

* first order (eq. (21)), for ``z = w1 - s1 - u1``:
  ``Z_l = -(sig_l S_l + (i Om_k + sig_l) U_l) / (i Om_k + sig_l + lam)``, with ``sig_l`` the
  symbol of ``-d_yy`` and ``Om_k`` the frequency of harmonic k;
* costs (eq. (23)) and amplitude (eq. (28)): the densities of
  :mod:`gaitsearch.weak.functionals` summed over the modes (Parseval), with ``dsym_l`` the symbol
  of the route's d_y;
* ``V1 = -sum_l vsym_l W_l`` (eq. (22)), ``vsym`` the symbol of the route's seam slope;
* ``P2 = int H R`` (eq. (27)) with R of eq. (26): the products of modes l1, l2 integrate
  against the seam weight to ``G(l1 - l2)``, ``G_d = -vsym_d / (sig_d + lam)`` (``G_0 = 0``),
  times ``half_d`` for the transport term (formed at the half points by the FD route).

Symbols of the two routes (``q = 2 pi l``, ``h = 1/Ny``, ``Om_k`` warped for FD):

=========  =====================  =====================================================
symbol     spectral               finite differences (:mod:`gaitsearch.weak.fd.solver`)
=========  =====================  =====================================================
sig        q^2                    4 sin^2(q h/2) / h^2   (3-point Laplacian)
dsym       i q                    (e^{i q h} - 1) / h     (forward difference, half point)
vsym       i q (-1)^l             i sin(q h) / h (-1)^l   (central difference at the seam)
half       1                      (1 + e^{-i q h}) / 2    (half points averaged to nodes)
Om_k       k omega                (2/dt) tan(pi k/Nt)     (periodic trapezoidal rule)
=========  =====================  =====================================================

The densities are the compiled twins of :mod:`gaitsearch.weak.functionals`
(:mod:`gaitsearch.weak.fd.kernels`), called on complex scalars with
:func:`~gaitsearch.weak.fd.kernels.pair_point`; the products of the weighted P2 sum enter them
through their first argument (``pair(G a, b) = Re(G a conj b)/2``, the densities are linear in
each argument).  The FD values are those of the grid kernels
(:func:`gaitsearch.weak.fd.kernels.modal_batch`) to round-off, and the tolerance ladder is the
same as :func:`gaitsearch.weak.fd.ladder._run_levels` (grids doubled from the control's first grid,
:func:`gaitsearch.weak.fd.ladder_kernels.estimate_rows` after each level from the third), in one call.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.kernel_cache import njit
from gaitsearch.weak.fd import kernels as K_
from gaitsearch.weak.fd import ladder_kernels as LK
from gaitsearch.weak import functionals

OM, SIG, DSYM, VSYM, SIG2, VSYM2, HALF = range(7)
"""Rows of a route's table T (7, W): the frequencies Om_k (row OM, K entries, real), the
per-mode symbols (2L + 1 entries, l = -L..L) and the per-difference ones (4L + 1 entries,
d = -2L..2L)."""

_jit = njit(nogil=True)
_pair = K_.pair_point
_amplitude, _mech, _chem = K_.amplitude_density, K_.mech_cost_density, K_.chem_cost_density
_transport, _turnover = K_.transport_rhs, K_.turnover_rhs


@_jit
def synthesise(x, G, S, U):
    """``S, U = G[0] @ x, G[1] @ x`` (complex (K, M)) for the synthesis matrix G of the basis."""
    K, M, n = G.shape[1], G.shape[2], G.shape[3]
    for k in range(K):
        for m in range(M):
            s = 0j
            u = 0j
            for i in range(n):
                xi = x[i]
                if xi != 0.0:
                    s += G[0, k, m, i] * xi
                    u += G[1, k, m, i] * xi
            S[k, m] = s
            U[k, m] = u


@_jit
def modal_values(S, U, T, lam, work):
    """(P2, C2_mech, C2_chem, amplitude) of amplitudes S, U (K, M) with the route's table T
    (rows OM... HALF, module docstring); ``work``: complex (6, >= 4L + 1)."""
    K, M = S.shape
    L = (M - 1) // 2
    G, Z, lamZ, dW, dZ, dU = work[0], work[1], work[2], work[3], work[4], work[5]
    for d in range(4 * L + 1):
        v = T[VSYM2, d]
        G[d] = 0j if v == 0 else -v / (T[SIG2, d] + lam)
    p2 = 0.0
    c2m = 0.0
    c2c = 0.0
    amp = 0.0
    for k in range(K):
        iO = 1j * T[OM, k].real
        V = 0j
        for m in range(M):
            sig = T[SIG, m]
            D = iO + sig + lam
            num = -(sig * S[k, m] + (iO + sig) * U[k, m])
            Z[m] = num / D
            lamZ[m] = (lam / D) * num
            W = Z[m] + S[k, m] + U[k, m]
            V -= T[VSYM, m] * W
            ds = T[DSYM, m]
            dS = ds * S[k, m]
            dW[m] = ds * W
            dZ[m] = ds * Z[m]
            dU[m] = ds * U[k, m]
            c2m += _mech(dW[m], dS, _pair)
            c2c += _chem(lamZ[m], U[k, m], _pair)
            amp += _amplitude(dS, U[k, m], _pair)
        for m1 in range(M):
            Vm = V if m1 == L else 0j             # V1 is uniform in y: the mode l = 0
            for m2 in range(M):
                d = m1 - m2 + 2 * L
                g = G[d]
                gt = g * T[HALF, d]
                p2 += _transport(gt * dW[m1], gt * Vm, dZ[m2], dU[m2], _pair)
                p2 += _turnover(g * lamZ[m1], g * (lam * U[k, m1]), Z[m2], U[k, m2], _pair)
    return p2, c2m, c2c, amp


@_jit
def _workspace(G):
    """(S, U, work) for the synthesis matrix G (2, K, M, size): see :func:`modal_values`."""
    K, M = G.shape[1], G.shape[2]
    return (np.empty((K, M), dtype=np.complex128), np.empty((K, M), dtype=np.complex128),
            np.empty((6, 2 * M - 1), dtype=np.complex128))


@_jit
def spectral_single(x, G, T, lam):
    """The spectral route's (P2, C2_mech, C2_chem, amplitude) of coefficients x, with the
    synthesis matrix G (2, K, 2L+1, size) of the basis and the spectral table T (1, 7, W)."""
    S, U, work = _workspace(G)
    synthesise(x, G, S, U)
    return modal_values(S, U, T[0], lam, work)


@_jit
def _first_power(n):
    """log2 of the smallest power of two >= n, at least 3 (the first grid is at least 8)."""
    p = 3
    while (1 << p) < n:
        p += 1
    return p


@_jit
def _first_grid(x, G):
    """log2 of :func:`gaitsearch.weak.fd.ladder._initial_grid` for the highest harmonic and spatial
    mode (read off the synthesis matrix G) of a nonzero coefficient of x."""
    K, M, n = G.shape[1], G.shape[2], G.shape[3]
    L = (M - 1) // 2
    Ke, Le = 1, 1
    for i in range(n):
        if x[i] == 0.0:
            continue
        for k in range(K):
            for m in range(M):
                if G[0, k, m, i] != 0 or G[1, k, m, i] != 0:
                    Ke = max(Ke, k + 1)
                    Le = max(Le, abs(m - L))
    return _first_power(2 * Ke + 1), _first_power(4 * Le + 1)


@_jit
def fd_ladder(x, G, T, lam, tol, max_points):
    """The FD tolerance mode of one modal control in one call (module docstring).

    ``T[p]`` (7, W) is the table of the grid of size ``2**p`` in t (row OM) and in y (the
    symbols).  Returns ``(status, P2, C2_mech, C2_chem, amplitude, error estimate, Nt, Ny)``:
    status 0 when the estimate met tol, 1 when the next grid would exceed ``max_points``, 2
    when the tables end first."""
    pt, py = _first_grid(x, G)
    S, U, work = _workspace(G)
    synthesise(x, G, S, U)
    top = T.shape[0] - max(pt, py)
    hist = np.empty((max(top, 1), 1, 4))
    best = np.empty((1, 4))
    est = np.empty(1)
    order = np.empty((1, 4), dtype=np.int64)
    amp_ok = np.empty(1, dtype=np.bool_)
    Tl = np.empty(T.shape[1:], dtype=np.complex128)
    for level in range(top):
        Nt, Ny = 1 << (pt + level), 1 << (py + level)
        if Nt * Ny > max_points:
            return 1, 0.0, 0.0, 0.0, 0.0, np.inf, Nt, Ny
        Tl[:OM + 1] = T[pt + level, :OM + 1]         # the frequencies of Nt,
        Tl[OM + 1:] = T[py + level, OM + 1:]         # the symbols of Ny
        v = modal_values(S, U, Tl, lam, work)
        for q in range(4):
            hist[level, 0, q] = v[q]
        if level >= 2:
            LK.estimate_rows(hist[:level + 1], 1.0 / Ny, True, tol, best, est, order, amp_ok)
            if est[0] <= tol and amp_ok[0]:
                return 0, best[0, 0], best[0, 1], best[0, 2], best[0, 3], est[0], Nt, Ny
    return 2, 0.0, 0.0, 0.0, 0.0, np.inf, 0, 0
