"""Compiled kernels of the finite-difference solver (:mod:`gaitsearch.fd`).

Every kernel is a module-level ``njit(nogil=True)`` function (:mod:`gaitsearch.kernel_cache`) that takes all
its parameters as arguments and parses no options, so each compiles once per signature (one
signature each: C-contiguous float64/complex128 arrays and float64/int64 scalars) and is reused
for a whole search; ``nogil`` lets threads of a ThreadPoolExecutor run them in parallel.  The
Python wrappers in :mod:`gaitsearch.fd` validate input and build the arrays.

The discretisation is described in :mod:`gaitsearch.fd`.  In brief, for one temporal frequency
of the periodic trapezoidal rule (warped frequency ``Om``) and the grid ``y_j = -1/2 + j h``,
``j = 0..N-1`` (node 0 is the seam), the first-order unknown ``z = w1 - s1 - u1`` solves the
periodic tridiagonal system

    -z[j-1] + (2 + mu) z[j] - z[j+1] = h^2 (-i Om u[j]) + (s+u)[j-1] - 2 (s+u)[j] + (s+u)[j+1],
    mu = h^2 (lam + i Om),

and the time average of eq. (26) is a real periodic tridiagonal problem of the
same form with ``mu = lam h^2``.
"""
from __future__ import annotations

import math

import numpy as np

from gaitsearch.kernel_cache import njit
from gaitsearch.weak import functionals

_jit = njit(nogil=True)


# Compiled twins of the densities of gaitsearch.weak.functionals: the same Python functions,
# compiled by Numba, called on complex scalars with pair_point (the kernels' cache is keyed on
# functionals.py too: gaitsearch.kernel_cache).
amplitude_density = _jit(functionals.amplitude_density)
mech_cost_density = _jit(functionals.mech_cost_density)
chem_cost_density = _jit(functionals.chem_cost_density)
transport_rhs = _jit(functionals.transport_rhs)
turnover_rhs = _jit(functionals.turnover_rhs)


@_jit
def pair_point(a, b):
    """:func:`gaitsearch.weak.functionals.pair` of one harmonic at one point (the kernels sum
    the harmonics by accumulating over the frequencies)."""
    return 0.5 * (a * np.conj(b)).real


@njit(nogil=True)
def solve_periodic(mu, g, x, cp, e):
    """Solve the periodic system ``-x[j-1] + (2 + mu) x[j] - x[j+1] = g[j]`` (indices mod N).

    The seam node 0 is eliminated last ("pinning"): the Dirichlet problem on nodes 1..N-1 is
    solved by the Thomas algorithm for the two right-hand sides ``g`` and ``1``,
    ``x = X + x0 (1 - mu E)``, and row 0 gives
    ``x0 = (g0 + X1 + X_{N-1}) / (mu (1 + E1 + E_{N-1}))``,
    a Schur complement written without the cancellation ``2 + mu - Y1 - Y_{N-1}`` (Y = 1 - mu E),
    so it stays accurate for ``|mu|`` from 1e-20 to 1e10.  ``Re(mu) >= 0`` makes the Dirichlet
    matrix diagonally dominant (no pivoting needed).  For ``mu == 0`` (singular: constants are
    in the kernel) the gauge ``x0 = 0`` is used and the caller fixes the mean.

    Parameters
    ----------
    mu : complex
    g : complex128[N]      right-hand side (already multiplied by h^2)
    x : complex128[N]      output
    cp, e : complex128[N]  work arrays
    """
    N = g.shape[0]
    d = 2.0 + mu
    inv = 1.0 / d
    cp[1] = -inv
    x[1] = g[1] * inv
    e[1] = inv
    for i in range(2, N):
        inv = 1.0 / (d + cp[i - 1])
        cp[i] = -inv
        x[i] = (g[i] + x[i - 1]) * inv
        e[i] = (1.0 + e[i - 1]) * inv
    for i in range(N - 2, 0, -1):
        x[i] -= cp[i] * x[i + 1]
        e[i] -= cp[i] * e[i + 1]
    if mu == 0.0:
        x0 = 0.0 + 0.0j
    else:
        x0 = (g[0] + x[1] + x[N - 1]) / (mu * (1.0 + e[1] + e[N - 1]))
    x[0] = x0
    for i in range(1, N):
        x[i] += x0 * (1.0 - mu * e[i])


@njit(nogil=True)
def seam_slope(R, lam, h, x, cp):
    """``P2 = -(W[1] - W[N-1]) / (2 h)`` for the periodic solution of
    ``-(W[j-1] - 2 W[j] + W[j+1]) / h^2 + lam W[j] = R[j]`` (eqs. (26), (27)).

    The homogeneous part ``x0 (1 - mu E)`` of the pinned solution (see :func:`solve_periodic`)
    is symmetric about the seam, so the central difference at the seam equals that of the
    Dirichlet solution X with ``W(seam) = 0``: one real Thomas solve, for every lam >= 0
    (at lam = 0 neither the solvability condition nor the gauge enters: the mean of R and the
    constant of W drop out of the difference by the same symmetry).
    """
    N = R.shape[0]
    h2 = h * h
    d = 2.0 + lam * h2
    inv = 1.0 / d
    cp[1] = -inv
    x[1] = h2 * R[1] * inv
    for i in range(2, N):
        inv = 1.0 / (d + cp[i - 1])
        cp[i] = -inv
        x[i] = (h2 * R[i] + x[i - 1]) * inv
    for i in range(N - 2, 0, -1):
        x[i] -= cp[i] * x[i + 1]
    return -(x[1] - x[N - 1]) / (2.0 * h)


@_jit
def _rhs(sh, uh, jm, j, jp, iO, h2):
    """Node j of the first-order right-hand side ``h^2 (-i Om u) + D2 (s + u)`` (times h^2),
    with neighbours jm and jp."""
    return (-h2 * iO * uh[j] + (sh[jm] + uh[jm]) - 2.0 * (sh[j] + uh[j])
            + (sh[jp] + uh[jp]))


@_jit
def _mean_shift(ubar, zbar, N, iO, lam):
    """What to add to z for its exact spatial mean, from the sums of u and z over the N nodes:
    summing the rows, ``(i Om + lam) mean(z) = -i Om mean(u)``."""
    den = iO + lam
    exact = -iO * (ubar / N) / den if den != 0.0 else 0.0j
    return exact - zbar / N


@njit(nogil=True)
def _forcing(sh, uh, iO, h2, g):
    """The right-hand side :func:`_rhs` of the first-order system into g (N,)."""
    N = sh.shape[0]
    for j in range(N):
        jm = j - 1 if j > 0 else N - 1
        jp = j + 1 if j < N - 1 else 0
        g[j] = _rhs(sh, uh, jm, j, jp, iO, h2)


@njit(nogil=True)
def _exact_mean(uh, z, iO, lam):
    """Give z (N,) its exact spatial mean (:func:`_mean_shift`)."""
    N = uh.shape[0]
    ubar = 0.0j
    zbar = 0.0j
    for j in range(N):
        ubar += uh[j]
        zbar += z[j]
    shift = _mean_shift(ubar, zbar, N, iO, lam)
    for j in range(N):
        z[j] += shift


@njit(nogil=True)
def first_order_frequency(sh, uh, Om, lam, h, z, g, cp, e):
    """First-order solve of one temporal frequency: z (output) is the DFT coefficient of
    ``z = w1 - s1 - u1`` for the DFT coefficients sh, uh (N,) of s1, u1 (see :func:`frequency`);
    g, cp, e are work arrays."""
    N = sh.shape[0]
    if np.isinf(Om):
        for j in range(N):
            z[j] = -uh[j]
        return
    iO = 1j * Om
    h2 = h * h
    _forcing(sh, uh, iO, h2, g)
    solve_periodic(h2 * (lam + iO), g, z, cp, e)
    _exact_mean(uh, z, iO, lam)


@njit(nogil=True)
def factor_dirichlet(lam, h, inv):
    """Reciprocal pivots of the real Dirichlet matrix ``tridiag(-1, 2 + lam h^2, -1)`` on nodes
    1..N-1 of :func:`seam_slope` (once per grid and lam, for
    :func:`gaitsearch.weak.fd.rows.seam_weights`)."""
    N = inv.shape[0]
    d = 2.0 + lam * h * h
    inv[1] = 1.0 / d
    for i in range(2, N):
        inv[i] = 1.0 / (d - inv[i - 1])


@njit(nogil=True)
def frequency(sh, uh, Om, wt, lam, h, z, g, cp, e, R):
    """First-order solve of one temporal frequency and its share of every functional.

    Parameters
    ----------
    sh, uh : complex128[N]
        Temporal DFT coefficients (``rfft(.)/Nt``) of s1 and u1 at this frequency, on the grid.
    Om : float
        Warped frequency of the periodic trapezoidal rule, ``(2/dt) tan(pi k/Nt)``; ``inf`` for
        the Nyquist frequency of an even Nt (where the rule gives ``w1 = s1``, i.e. z = -u1).
    wt : float
        Parseval weight of the frequency (2, or 1 for the Nyquist frequency).
    lam, h : float
    z : complex128[N]
        Output: the DFT coefficient of z = w1 - s1 - u1.
    g, cp, e : complex128[N]
        Work arrays.
    R : float64[N]
        Accumulates the right-hand side of eq. (26) at the nodes: the transport
        term of :mod:`gaitsearch.weak.functionals` formed at the half points (forward
        differences D) and averaged to the nodes, plus the turnover term at the nodes.

    Returns
    -------
    (C2_mech, C2_chem, amplitude) contributions: the densities of
    :mod:`gaitsearch.weak.functionals` (eqs. (23), (28)) averaged over the grid, with D
    the forward difference for d_y.  The functionals come from that module (compiled twins),
    evaluated with :func:`pair_point` on the amplitudes ``sqrt(2 wt)`` times the DFT
    coefficients (so that pair is the grid's exact time mean).
    """
    first_order_frequency(sh, uh, Om, lam, h, z, g, cp, e)
    return frequency_functionals(sh, uh, z, wt, lam, h, R)


@_jit
def _scaled(a, w):
    """``a * w`` for real a and complex w in two real products (Numba multiplies a real by a
    complex as two complex numbers, four products, with the same values)."""
    return complex(a * w.real, a * w.imag)


@njit(nogil=True)
def frequency_functionals(sh, uh, z, wt, lam, h, R):
    """The share of one frequency in every functional (the second half of :func:`frequency`,
    whose parameters these are): R (N,) accumulates eq. (26)'s right-hand side; returns the
    (C2_mech, C2_chem, amplitude) contributions (grid means)."""
    N = sh.shape[0]
    # amplitudes of the real fields: pair() of them is the grid's exact (Parseval) time mean
    c = math.sqrt(2.0 * wt)
    # V1 = -d_y w1 at the seam, central difference across node 0
    V = -c * ((z[1] + sh[1] + uh[1]) - (z[N - 1] + sh[N - 1] + uh[N - 1])) / (2.0 * h)
    mech = 0.0
    chem = 0.0
    amp = 0.0
    # a product, not a complex division (Numba divides complex by real as complex by complex,
    # which does not vectorise); identical for the power-of-two Ny of the tolerance mode
    ih = 1.0 / h
    for j in range(N):
        jp = j + 1 if j < N - 1 else 0
        Zj, Uj = _scaled(c, z[j]), _scaled(c, uh[j])
        # forward differences: the half point j + 1/2
        Ds = _scaled(ih, _scaled(c, sh[jp] - sh[j]))
        Dz = _scaled(ih, _scaled(c, z[jp] - z[j]))
        Du = _scaled(ih, _scaled(c, uh[jp] - uh[j]))
        Dw = Dz + Ds + Du
        lamZ, lamU = _scaled(lam, Zj), _scaled(lam, Uj)
        mech += mech_cost_density(Dw, Ds, pair_point)
        chem += chem_cost_density(lamZ, Uj, pair_point)
        amp += amplitude_density(Ds, Uj, pair_point)
        # transport term at the half point, averaged to its two nodes; turnover at the node
        p = 0.5 * transport_rhs(Dw, V, Dz, Du, pair_point)
        R[j] += p
        R[jp] += p
        R[j] += turnover_rhs(lamZ, lamU, Zj, Uj, pair_point)
    return mech / N, chem / N, amp / N


@njit(nogil=True)
def sampled_control(Sh, Uh, Om, wt, lam, h, Z, R):
    """All functionals of one control given by its temporal DFT on the grid.

    Parameters
    ----------
    Sh, Uh : complex128[nk, N]
        ``rfft(s1)/Nt``, ``rfft(u1)/Nt`` at the nk frequencies solved (the zero frequency is
        excluded: controls have zero time mean).
    Om, wt : float64[nk]
        Warped frequencies and Parseval weights (see :func:`frequency`).
    lam, h : float
    Z : complex128[nk, N]
        Output: the DFT coefficients of z.
    R : float64[N]
        Output: the right-hand side of eq. (26).

    Returns
    -------
    (P2, C2_mech, C2_chem, amplitude)
    """
    nk, N = Sh.shape
    g = np.empty(N, dtype=np.complex128)
    cp = np.empty(N, dtype=np.complex128)
    e = np.empty(N, dtype=np.complex128)
    x = np.empty(N, dtype=np.float64)
    cpr = np.empty(N, dtype=np.float64)
    c2m = 0.0
    c2c = 0.0
    amp = 0.0
    for j in range(N):
        R[j] = 0.0
    for k in range(nk):
        a, b, c = frequency(Sh[k], Uh[k], Om[k], wt[k], lam, h, Z[k], g, cp, e, R)
        c2m += a
        c2c += b
        amp += c
    return seam_slope(R, lam, h, x, cpr), c2m, c2c, amp


# the kernels inline functionals.py: flush their cache when it is newer (Numba checks this file)
