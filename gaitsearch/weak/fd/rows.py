"""The finite-difference batch kernel (:func:`gaitsearch.weak.fd.batch.evaluate_batch`): many
controls of one basis, each in closed form in its spatial modes and vectorised over the nodes.

:func:`modal_rows` evaluates the discretisation of :mod:`gaitsearch.weak.fd.solver` (that of
:func:`gaitsearch.weak.fd.kernels.frequency`, whose docstrings state it) for modal controls:

- **Time.**  The temporal DFT of a modal control sampled on a grid with ``Nt > 2K`` is known in
  closed form: harmonic k of ``cos(k omega t)`` contributes 1/2 and of ``sin(k omega t)``
  ``-i/2`` at frequency k, and nothing else, so only the K frequencies 1..K are solved (the
  others have zero forcing and zero solution).
- **Space.**  The first-order system of frequency k,
  ``-z[j-1] + (2 + mu) z[j] - z[j+1] = h^2 (-i Om u) + D2 (s + u)``, ``mu = h^2 (lam + i Om_k)``,
  is circulant, so the sampled modes ``cos/sin(2 pi l y_j)`` are its eigenvectors: ``D2``
  (times h^2) multiplies mode l by ``-ev_l``, ``ev_l = 4 sin^2(pi l h)``, and the coefficient of
  z in mode l is ``(w u_l - ev_l (s_l + u_l)) / (mu + ev_l)``, ``w = -h^2 i Om_k``
  (:func:`_mode_responses`): the exact solution of the system, one product by a reciprocal
  computed once per (harmonic, grid) instead of a tridiagonal solve per control.  Its mean
  (l = 0) is the exact mean of :func:`gaitsearch.weak.fd.kernels._mean_shift`.
- **Samples.**  The six real fields of a harmonic (Re and Im of s, u and z) on the nodes are the
  products of their mode coefficients with the sampled modes (:func:`_synthesise`, two fields
  a pass), above ``Ny = 64`` halved by the mirror symmetry ``y_{N-j} = -y_j`` of the grid (cos
  modes even, sin modes odd; on coarser grids one sum over every mode on every node: fewer,
  longer loops).  An inverse FFT of the same coefficients is 4-6 times slower at Ny = 256 and
  1024 and no faster at Ny = 32 for the 12 modes of ``Basis(L=6, K=2)`` (measured by
  ``python benchmarks/bench_fd.py --batch``).
- **Functionals.**  The densities of :mod:`gaitsearch.weak.functionals` (eqs. (23), (28)) and
  the right-hand side R of eq. (26) at the half points and nodes, as in
  :func:`gaitsearch.weak.fd.kernels.frequency_functionals`; eq. (27) as
  ``P2 = sum_j g_j R_j`` with the discrete seam weights g (:func:`seam_weights`, the exact
  equivalent of the Dirichlet solve of :func:`gaitsearch.weak.fd.kernels.seam_slope`), so that
  no R is stored: each harmonic adds ``(g_j + g_{j+1}) p_{j+1/2} + g_j t_j`` for the transport
  term p (half of it to each node) and the turnover term t (:func:`_functionals`).

Every loop over the nodes is vectorised; the sums over the nodes are reassociated for that
(``fastmath={"reassoc"}`` in :func:`_functionals` only: round-off, and the same for a control
whatever the other rows, since each row is computed on its own, in the same order).
"""
from __future__ import annotations

import numpy as np

from gaitsearch.kernel_cache import njit
from gaitsearch.weak.fd import kernels as K_
from gaitsearch.weak import functionals

_jit = njit(nogil=True)

# the densities of gaitsearch.weak.functionals, compiled (the twins of fd_kernels)
_mech = K_.mech_cost_density
_chem = K_.chem_cost_density
_amp = K_.amplitude_density
_transport = K_.transport_rhs
_turnover = K_.turnover_rhs
_pair = K_.pair_point

# the parts of a harmonic's fields, rows of the sample array (6, N + 1)
S_RE, S_IM, U_RE, U_IM, Z_RE, Z_IM = range(6)


@_jit
def seam_weights(lam, h, g):
    """The weights ``g_j`` (j = 0..N, ``g_0 = g_N = 0``) with ``P2 = sum_j g_j R_j`` for the
    seam difference of the Dirichlet problem ``A X = h^2 R`` on nodes 1..N-1 of
    :func:`gaitsearch.weak.fd.kernels.seam_slope` (A = tridiag(-1, 2 + lam h^2, -1),
    symmetric): ``g = -(h/2) A^{-1} (e_1 - e_{N-1})``, by the Thomas algorithm with the pivots
    of :func:`gaitsearch.weak.fd.kernels.factor_dirichlet` (as
    :func:`gaitsearch.weak.fd.grid.seam_weights`, which solves it by LAPACK)."""
    N = g.shape[0] - 1
    inv = np.empty(N)
    K_.factor_dirichlet(lam, h, inv)
    g[:] = 0.0
    g[1] = inv[1]
    for i in range(2, N):
        g[i] = ((-1.0 if i == N - 1 else 0.0) + g[i - 1]) * inv[i]
    for i in range(N - 2, 0, -1):
        g[i] += inv[i] * g[i + 1]
    for i in range(1, N):
        g[i] *= -0.5 * h


@_jit
def _mode_responses(a, w, ev, dinv):
    """The coefficients of z in the modes (see the module docstring) into ``a[Z_RE], a[Z_IM]``
    from those of s and u in ``a[S_RE] .. a[U_IM]`` (DFT coefficients, real and imaginary
    parts); ``dinv[i] = 1 / (mu + ev_i)``."""
    m = a.shape[1]
    for i in range(m):
        zc = (w * complex(a[U_RE, i], a[U_IM, i])
              - ev[i] * (complex(a[S_RE, i], a[S_IM, i]) + complex(a[U_RE, i], a[U_IM, i])))
        zc = zc * dinv[i]
        a[Z_RE, i] = zc.real
        a[Z_IM, i] = zc.imag


@_jit
def _mode_sum(a, p, phi, i0, i1, f, q, H):
    """``f[q + k, :H] = sum_{i0 <= i < i1} a[p + k, i] phi[i, :H]`` for the two fields k = 0, 1,
    in the order of the modes: four at a time, then the last one to three in one pass (few
    passes over f, each reading the modes once for both fields, and no array views: on coarse
    grids the loops are short)."""
    i = i0
    r, s = q + 1, p + 1
    if i1 - i0 < 4:
        for j in range(H):
            f[q, j] = 0.0
            f[r, j] = 0.0
    else:
        a0, a1, a2, a3 = a[p, i], a[p, i + 1], a[p, i + 2], a[p, i + 3]
        b0, b1, b2, b3 = a[s, i], a[s, i + 1], a[s, i + 2], a[s, i + 3]
        for j in range(H):
            p0, p1, p2, p3 = phi[i, j], phi[i + 1, j], phi[i + 2, j], phi[i + 3, j]
            f[q, j] = a0 * p0 + a1 * p1 + a2 * p2 + a3 * p3
            f[r, j] = b0 * p0 + b1 * p1 + b2 * p2 + b3 * p3
        i += 4
    while i + 3 < i1:
        a0, a1, a2, a3 = a[p, i], a[p, i + 1], a[p, i + 2], a[p, i + 3]
        b0, b1, b2, b3 = a[s, i], a[s, i + 1], a[s, i + 2], a[s, i + 3]
        for j in range(H):
            p0, p1, p2, p3 = phi[i, j], phi[i + 1, j], phi[i + 2, j], phi[i + 3, j]
            f[q, j] = f[q, j] + a0 * p0 + a1 * p1 + a2 * p2 + a3 * p3
            f[r, j] = f[r, j] + b0 * p0 + b1 * p1 + b2 * p2 + b3 * p3
        i += 4
    left = i1 - i
    if left == 3:
        a0, a1, a2, b0, b1, b2 = a[p, i], a[p, i + 1], a[p, i + 2], a[s, i], a[s, i + 1], a[s, i + 2]
        for j in range(H):
            p0, p1, p2 = phi[i, j], phi[i + 1, j], phi[i + 2, j]
            f[q, j] = f[q, j] + a0 * p0 + a1 * p1 + a2 * p2
            f[r, j] = f[r, j] + b0 * p0 + b1 * p1 + b2 * p2
    elif left == 2:
        a0, a1, b0, b1 = a[p, i], a[p, i + 1], a[s, i], a[s, i + 1]
        for j in range(H):
            p0, p1 = phi[i, j], phi[i + 1, j]
            f[q, j] = f[q, j] + a0 * p0 + a1 * p1
            f[r, j] = f[r, j] + b0 * p0 + b1 * p1
    elif left == 1:
        a0, b0 = a[p, i], a[s, i]
        for j in range(H):
            p0 = phi[i, j]
            f[q, j] = f[q, j] + a0 * p0
            f[r, j] = f[r, j] + b0 * p0


@_jit
def _synthesise(a, phi, mc, F, t):
    """``F[b, j] = sum_i a[b, i] mode_i(y_j)`` for the six parts b and j = 0..N
    (``F[b, N] = F[b, 0]``, the periodic neighbour of node N-1), from the modes sampled at nodes
    0..N/2 (phi (m, N//2 + 1), the mc cos modes first): cos modes are even about y = 0 and sin
    modes odd, and ``y_{N-j} = -y_j``, so the sums e (cos) and o (sin) at node j give nodes j
    and N - j as ``e + o`` and ``e - o``.  Two fields a pass (:func:`_mode_sum`); t (2, N//2 + 1)
    work."""
    m, H = phi.shape
    N = F.shape[1] - 1
    if H == N + 1:                      # the table of all nodes: one sum over every mode
        for b in range(0, F.shape[0], 2):
            _mode_sum(a, b, phi, 0, m, F, b, H)
        return
    for b in range(0, F.shape[0], 2):
        _mode_sum(a, b, phi, 0, mc, F, b, H)
        _mode_sum(a, b, phi, mc, m, t, 0, H)
        for k in range(2):
            for j in range(1, N - H + 1):
                F[b + k, N - j] = F[b + k, j] - t[k, j]
            for j in range(H):
                F[b + k, j] = F[b + k, j] + t[k, j]
            F[b + k, N] = F[b + k, 0]


@njit(nogil=True, fastmath={"reassoc"})
def _functionals(F, amp, lam, h, g, acc):
    """One harmonic's share of every functional of one control from the samples F (6, N + 1)
    of its fields (the DFT coefficients at this frequency), added to acc = (P2, C2_mech,
    C2_chem, amplitude): the densities of :mod:`gaitsearch.weak.functionals` (compiled twins,
    on complex scalars formed from the parts) of the amplitudes ``amp`` times the DFT
    coefficients, forward differences at the half points (grid means), and the share of eq.
    (26) weighted by the seam weights g (N + 1,) (see the module docstring).
    ``V1 = -d_y w1`` at the seam is the central difference across node 0."""
    N = F.shape[1] - 1
    sr, si, ur, ui, zr, zi = F[S_RE], F[S_IM], F[U_RE], F[U_IM], F[Z_RE], F[Z_IM]
    v = -amp / (2.0 * h)
    V = complex(v * ((zr[1] + sr[1] + ur[1]) - (zr[N - 1] + sr[N - 1] + ur[N - 1])),
                v * ((zi[1] + si[1] + ui[1]) - (zi[N - 1] + si[N - 1] + ui[N - 1])))
    cih = amp / h
    perf = 0.0
    mech = 0.0
    chem = 0.0
    am = 0.0
    for j in range(N):
        Zj = complex(amp * zr[j], amp * zi[j])
        Uj = complex(amp * ur[j], amp * ui[j])
        Ds = complex(cih * (sr[j + 1] - sr[j]), cih * (si[j + 1] - si[j]))
        Dz = complex(cih * (zr[j + 1] - zr[j]), cih * (zi[j + 1] - zi[j]))
        Du = complex(cih * (ur[j + 1] - ur[j]), cih * (ui[j + 1] - ui[j]))
        Dw = Dz + Ds + Du
        lamZ = complex(lam * Zj.real, lam * Zj.imag)
        lamU = complex(lam * Uj.real, lam * Uj.imag)
        mech += _mech(Dw, Ds, _pair)
        chem += _chem(lamZ, Uj, _pair)
        am += _amp(Ds, Uj, _pair)
        # the transport term at the half point, half to each of its nodes; turnover at node j
        p = 0.5 * _transport(Dw, V, Dz, Du, _pair)
        perf += (g[j] + g[j + 1]) * p + g[j] * _turnover(lamZ, lamU, Zj, Uj, _pair)
    acc[0] += perf
    acc[1] += mech / N
    acc[2] += chem / N
    acc[3] += am / N


@_jit
def modal_rows(X, idx, phi, mc, ev, Om, lam, h, out):
    """All functionals of many controls of one basis (rows of X), each on its own (see the
    module docstring); a harmonic a control does not use is skipped.

    Parameters
    ----------
    X : float64[n, size]          coefficient rows
    idx : int64[K, 4, m]          coefficient of (harmonic, block, spatial mode), -1 if none;
                                  blocks (s cos, s sin, u cos, u sin) in time
    phi : float64[m, N//2 + 1]    the spatial modes sampled at nodes 0..N/2 (``h = 1/N``), the
                                  mc cos modes first
    mc : int
    ev : float64[m]               ``4 sin^2(pi l h)`` of each mode (its eigenvalue of -D2 h^2)
    Om : float64[K]               warped frequencies of harmonics 1..K (finite)
    lam, h : float
    out : float64[n, 4]           output rows (P2, C2_mech, C2_chem, amplitude)
    """
    n = X.shape[0]
    K, nb, m = idx.shape
    N = int(round(1.0 / h))
    h2 = h * h
    dinv = np.empty((K, m), dtype=np.complex128)
    for k in range(K):
        mu = h2 * (lam + 1j * Om[k])
        for i in range(m):
            dinv[k, i] = 1.0 / (mu + ev[i])
    g = np.empty(N + 1)
    seam_weights(lam, h, g)
    a = np.empty((6, m))
    F = np.empty((6, N + 1))
    t = np.empty((2, min(phi.shape[1], N)))
    acc = np.empty(4)
    for r in range(n):
        acc[:] = 0.0
        for k in range(K):
            used = False
            for b in range(nb):
                # times the DFT factor of the block (1/2, -1/2: exact): real and imaginary
                # parts of the DFT coefficients of s (b = 0, 1) and u (b = 2, 3)
                scale = 0.5 if b % 2 == 0 else -0.5
                for i in range(m):
                    col = idx[k, b, i]
                    v = scale * X[r, col] if col >= 0 else 0.0
                    a[b, i] = v
                    used = used or v != 0.0
            if not used:
                continue
            _mode_responses(a, -h2 * 1j * Om[k], ev, dinv[k])
            _synthesise(a, phi, mc, F, t)
            _functionals(F, 2.0, lam, h, g, acc)
        for q in range(4):
            out[r, q] = acc[q]
