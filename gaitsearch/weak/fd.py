"""Finite-difference solvers of the first- and second-order weak-actuation problems.

The time-periodic solution is computed directly on the periodic space-time grid
``t_n = n T/Nt``, ``y_j = -1/2 + j/Ny``, with node ``j = 0`` at the seam.

First order (eq. (21), with eq. (22))
    The unknown is ``z = w1 - s1 - u1`` (the large-lambda balance of section VIII;
    docs/paper-notes.md, note 3), which solves
    ``d_t z - d_yy z + lam z = -d_t u1 + d_yy (s1 + u1)``: it is small when lam is large, so
    ``lam (s1 + u1 - w1) = -lam z`` is formed without cancellation.  Space: the 3-point
    Laplacian ``(z[j-1] - 2 z[j] + z[j+1]) / h^2``.  Time: the periodic trapezoidal rule (Crank-Nicolson on a circle),
    ``(z_n - z_{n-1})/dt + A (z_n + z_{n-1})/2 = ...`` for every term, including
    ``-d_t u1 -> -(u_n - u_{n-1})/dt``.  The system is circulant in time, so the temporal DFT
    diagonalises it exactly: frequency k of the grid sees the exact resolvent of the spatial
    operator at the warped frequency ``Om_k = (2/dt) tan(pi k/Nt)`` (the bilinear map),

        (i Om_k + lam - D2) z_k = -i Om_k u_k + D2 (s_k + u_k),

    one complex periodic tridiagonal system per frequency, solved in a Numba kernel
    (:func:`gaitsearch.weak.fd_kernels.solve_periodic`).  Because ``Re(i Om_k + lam - D2) >= 0`` for
    every k, the discrete response never exceeds ``|forcing| / max(lam, |Om_k|)``: there is no
    amplification or oscillation however large ``dt lam`` or ``dt/h^2`` are, and at the Nyquist
    frequency of an even Nt the rule gives ``w1 = s1`` (z = -u1), the limit ``Om -> infinity``.
    Errors are ``O(dt^2 + h^2)`` with expansions in even powers of dt and h.

Functionals
    The combinations of first-order fields are those of :mod:`gaitsearch.weak.functionals` (the
    one definition), evaluated by the kernels through their compiled twins and by
    :func:`functionals_of` in numpy; this solver supplies the discretisation: the forward
    difference D for d_y at the half points, the staggering of R below, grid means, and the
    discrete seam weight :func:`seam_weights` of eq. (27).

Cost and amplitude (eqs. (23), (28))
    ``C2_mech = <mean(D w1 D s1)>`` with the forward difference D at the half points (the form
    that sums by parts to the 3-point Laplacian), ``C2_chem = -lam <mean(u1 z)>``,
    ``amplitude = <mean((D s1)^2 + u1^2)>``.  Time means of products are exact grid means,
    computed by the discrete Parseval identity from the temporal DFT.

Second order (eqs. (26), (27))
    ``R = <(D w1 + V1) D(z + u1)> + (lam/2) <(z + u1)(u1 + 3 z)>`` (the right-hand side in terms
    of z, see :mod:`gaitsearch.spectral`); the first product is formed at the half points and
    averaged to the nodes, ``V1 = -(w1[1] - w1[-1])/(2h)`` is the central difference across the
    seam.  ``<w2>`` is the periodic solution of ``-(W[j-1] - 2W[j] + W[j+1])/h^2 + lam W = R``
    and ``P2 = -(W[1] - W[-1])/(2h)``, the second-order central difference at the seam.  With
    the half-point form, the discrete solvability condition at lam = 0 holds to round-off
    (``sum_j R_j = 0``, the discrete image of ``<d_t (z + u1)^2> = 0``); P2 never depends on the
    mean of R nor on the gauge of ``<w2>``: it is computed from the Dirichlet problem with
    ``W(seam) = 0``, whose seam difference equals the periodic one because the homogeneous
    solution is symmetric about the seam.  The matrix ``tridiag(-1, 2 + lam h^2, -1)`` is an
    M-matrix, so for lam up to 1e12 (a layer of width lam**-0.5 at the seam when R is not
    smooth across it) the discrete solution obeys the maximum principle: no spurious
    oscillation, ``min(R)/lam <= W <= max(R)/lam``.

Resolution
    ``grid=(Nt, Ny)`` evaluates on one grid (``error_estimate`` from the grid halved in both
    directions).  ``tol=...`` chooses the first grid from the control's modes (Nt > 2K for the
    temporal DFT, Ny > 4L so that the quadratic products do not alias; lambda and omega need no
    extra resolution for band-limited controls, whose discrete solution has no layers), doubles
    Nt and Ny together (dt proportional to h) and extrapolates, Richardson with orders checked
    on the data (:func:`_extrapolate`), until its own estimate of the error of P2, C2_mech and
    C2_chem, divided by the amplitude, meets tol (and the amplitude's own estimate too).  For a
    modal control the expansion is in even powers (the discrete solution is analytic in h^2 and
    dt^2): a Romberg table with the orders 2, 4, 6, ..., each column checked on its observed
    ratio, a column at the round-off floor (``eps/h`` of the amplitude: every output is a
    difference quotient) counting as converged; for sampled functions every order must be
    confirmed by two ratios, a leading first-order term (point-sampled jumps) is removed once
    and nothing assumed beyond it, and without a confirmed order the estimate is a first-order
    envelope of the last differences.  In a batch every row is refined on its own until its
    own estimate meets tol, and no further.  A tol the budget ``max_points`` (Nt * Ny) cannot
    reach raises ValueError.  The fields ``V1``, ``w1``, ``<w2>`` of the result are those of
    the finest grid (not extrapolated).

For a modal :class:`~gaitsearch.controls.control.Control` the temporal DFT of its samples on a grid with
``Nt > 2K`` is known in closed form (nonzero at frequencies 1..K only), so only those K systems
are solved: the result is the exact solution of the (Nt, Ny) space-time difference equations at
a cost independent of Nt.  Each of those systems is circulant in space, so it is solved in
closed form in the control's spatial modes (:mod:`gaitsearch.weak.fd_rows`, the kernel of
:func:`evaluate_fd` and :func:`evaluate_batch`).  Sampled arrays (any function, smooth or not) go through an FFT in t
and every frequency is solved.

Public functions: :func:`evaluate_fd` (what ``gs.evaluate(ctrl, lam, method="fd")`` calls),
:func:`evaluate_sampled` (arrays s1, u1 on a grid), :func:`evaluate_functions` (callables,
sampled on the grids the tolerance needs), :func:`evaluate_batch` (rows of a coefficient
matrix, one kernel call), :func:`functionals_of` (the FD route in numpy, with any bilinear
``pair``: the FD quadratic forms of :mod:`gaitsearch.weak.forms` use it) and
:func:`seam_weights` (the discrete seam weight of eq. (27)).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

import scipy.linalg as sla

from gaitsearch import memory, routes
from gaitsearch.kernel_cache import note_first_compile
from gaitsearch.weak import fd_kernels as K_
from gaitsearch.weak import fd_rows as KR
from gaitsearch.weak import functionals as F
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control, grid as std_grid
from gaitsearch.checks import integer, positive_number
from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.weak.result import Evaluation

__all__ = ["evaluate_fd", "evaluate_sampled", "evaluate_functions", "evaluate_batch",
           "functionals_of", "gram_functionals", "seam_weights", "warped_frequencies", "row_bytes", "DEFAULT_TOL",
           "MAX_POINTS"]

DEFAULT_TOL = 1e-6
"""Tolerance used when neither ``grid`` nor ``tol`` is given."""

MAX_POINTS = 2**22
"""Default grid budget: the largest ``Nt * Ny`` a tolerance-driven evaluation may use."""

_NAMES = ("P2", "C2_mech", "C2_chem", "amplitude")

SCHEME_ORDER = K_.SCHEME_ORDER
"""Order of the discretisation in h and dt (both expansions are in even powers)."""


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------
def _check_grid(grid, K=None, L=None):
    """(Nt, Ny) as ints; ValueError for a malformed grid or one too coarse for the control."""
    try:
        Nt, Ny = grid
    except (TypeError, ValueError):
        raise ValueError(f"grid must be a pair (Nt, Ny) of integers, got {grid!r}") from None
    Nt = integer("grid Nt", Nt, 3)
    Ny = integer("grid Ny", Ny, 4)
    if K is not None and Nt <= 2 * K:
        raise ValueError(f"grid Nt = {Nt} must exceed 2K = {2 * K}: the control's highest "
                         f"harmonic K = {K} must lie below the temporal Nyquist frequency")
    if L is not None and Ny <= 2 * L:
        raise ValueError(f"grid Ny = {Ny} must exceed 2L = {2 * L}: the samples must resolve "
                         f"the control's highest spatial mode L = {L}")
    return Nt, Ny


def _grid_or_tol(grid, tol):
    if grid is not None and tol is not None:
        raise ValueError("give either grid=(Nt, Ny) or tol=..., not both")
    if grid is None and tol is None:
        tol = DEFAULT_TOL
    return grid, (None if tol is None else positive_number("tol", tol))


# --------------------------------------------------------------------------------------------
# discretisation pieces
# --------------------------------------------------------------------------------------------
def warped_frequencies(omega, Nt, ks):
    """``Om_k = (2/dt) tan(pi k/Nt)``, ``dt = 2 pi/(omega Nt)``: the frequency that the periodic
    trapezoidal rule assigns to DFT frequency k (``inf`` at the Nyquist frequency k = Nt/2)."""
    ks = np.asarray(ks, dtype=float)
    Om = (omega * Nt / math.pi) * np.tan(math.pi * ks / Nt)
    return np.where(2 * ks == Nt, np.inf, Om)


@lru_cache(maxsize=128)
def _modal_tables(basis: Basis, Nt: int, Ny: int):
    """Arrays for :func:`_modal_hat` and the FD forms: field, harmonic, temporal DFT
    factor (1/2 for cos, -i/2 for sin), spatial samples ``cos/sin(2 pi l y_j)`` and the warped
    frequencies of harmonics 1..K."""
    f, k, tm, l, sp = basis.index_arrays
    y = -0.5 + np.arange(Ny) / Ny
    arg = 2 * np.pi * np.outer(l, y)
    phi = np.where(sp[:, None] == 0, np.cos(arg), np.sin(arg))
    tre = np.where(tm == 0, 0.5, 0.0)
    tim = np.where(tm == 0, 0.0, -0.5)
    Om = warped_frequencies(basis.omega, Nt, np.arange(1, basis.K + 1))
    out = (np.ascontiguousarray(f, dtype=np.int64), np.ascontiguousarray(k, dtype=np.int64),
           np.ascontiguousarray(tre), np.ascontiguousarray(tim), np.ascontiguousarray(phi),
           np.ascontiguousarray(Om))
    for a in out:
        a.setflags(write=False)
    return out


def _modal_hat(basis, x, Nt, Ny):
    """Temporal DFT (rfft/Nt) of a modal control's samples at frequencies 1..K: (Sh, Uh)."""
    f, k, tre, tim, phi, Om = _modal_tables(basis, Nt, Ny)
    Sh = np.zeros((basis.K, Ny), dtype=complex)
    Uh = np.zeros((basis.K, Ny), dtype=complex)
    for i in np.flatnonzero(x):
        target = Sh if f[i] == 0 else Uh
        target[k[i] - 1] += x[i] * (tre[i] + 1j * tim[i]) * phi[i]
    return Sh, Uh, np.arange(1, basis.K + 1), Om


FULL_TABLE_NY = 64
"""Up to this Ny the batch kernel samples the modes on every node (one sum over all modes a
field: fewer, longer loops where they are short); above it on nodes 0..Ny/2 only, the others
by the mirror symmetry of the modes (half the products)."""


@lru_cache(maxsize=64)
def _row_tables(basis: Basis, Nt: int, Ny: int):
    """Arrays for :func:`gaitsearch.weak.fd_rows.modal_rows` on grid (Nt, Ny): ``idx``
    (K', 4, m), the coefficient of each (harmonic, block, spatial mode) with blocks (s, u) x
    (cos, sin) in time (-1 where the basis has none), ``phi`` (m, Ny), the m spatial modes
    ``cos/sin(2 pi l y_j)`` of the basis sampled on the grid, and the warped frequencies of
    harmonics 1..K', ``K' = min(K, (Nt - 1) // 2)`` (the harmonics below the temporal Nyquist
    frequency; the callers check that no row uses the others)."""
    f, k, tm, l, sp = basis.index_arrays
    modes = sorted(set(zip(sp.tolist(), l.tolist())))           # cos (sp = 0) first, by l
    where = {mode: i for i, mode in enumerate(modes)}
    Kg = min(basis.K, (Nt - 1) // 2)
    idx = np.full((Kg, 4, len(modes)), -1, dtype=np.int64)
    for i in np.flatnonzero(k <= Kg):
        idx[k[i] - 1, 2 * f[i] + tm[i], where[(sp[i], l[i])]] = i
    y = -0.5 + np.arange(Ny // 2 + 1 if Ny > FULL_TABLE_NY else Ny + 1) / Ny
    sps, ls = (np.array(v) for v in zip(*modes))
    arg = 2 * np.pi * np.outer(ls, y)
    phi = np.ascontiguousarray(np.where(sps[:, None] == 0, np.cos(arg), np.sin(arg)))
    ev = np.ascontiguousarray(4.0 * np.sin(np.pi * ls / Ny) ** 2)
    Om = np.ascontiguousarray(warped_frequencies(basis.omega, Nt, np.arange(1, Kg + 1)))
    for arr in (idx, phi, ev, Om):
        arr.setflags(write=False)
    return idx, phi, int(np.count_nonzero(sps == 0)), ev, Om


def _run_modal(basis, X, lam, Nt, Ny):
    """(n, 4) array of (P2, C2_mech, C2_chem, amplitude) on grid (Nt, Ny), one kernel call
    (:func:`gaitsearch.weak.fd_rows.modal_rows`: each row on its own, the first-order systems
    solved mode by mode)."""
    note_first_compile("finite-difference", KR.modal_rows)
    idx, phi, mc, ev, Om = _row_tables(basis, Nt, Ny)
    X = np.ascontiguousarray(X, dtype=np.float64)
    if idx.shape[0] < basis.K and np.any(X[:, basis.index_arrays[1] > idx.shape[0]]):
        raise ValueError(f"grid Nt = {Nt} must exceed twice the highest harmonic used")
    if routes.reference():                      # one single-control solve per row
        return _rows_one_by_one(basis, X, lam, Nt, Ny, idx.shape[0])
    out = np.empty((X.shape[0], 4))
    KR.modal_rows(X, idx, phi, mc, ev, Om, float(lam), 1.0 / Ny, out)
    return out


def _rows_one_by_one(basis, X, lam, Nt, Ny, Kg):
    """:func:`_run_modal` by the single-control kernel, row by row (the reference route of
    :mod:`gaitsearch.routes`): harmonics 1..Kg, those below the temporal Nyquist frequency."""
    out = np.empty((X.shape[0], 4))
    for r, x in enumerate(X):
        Sh, Uh, ks, Om = _modal_hat(basis, x, Nt, Ny)
        out[r] = _solve_hat(Sh[:Kg], Uh[:Kg], ks[:Kg], Om[:Kg], Nt, Ny, lam)[0]
    return out


def _sampled_hat(s, u, Nt, Ny, omega):
    """rfft/Nt of sampled arrays at frequencies 1..Nt//2 (the zero frequency must vanish)."""
    Sh = np.fft.rfft(s, axis=0) / Nt
    Uh = np.fft.rfft(u, axis=0) / Nt
    for name, a, A in (("s", s, Sh), ("u", u, Uh)):
        scale = max(float(np.abs(a).max()), np.finfo(float).tiny)
        if np.abs(A[0]).max() > 1e-12 * scale:
            raise ValueError(f"{name} has a nonzero time mean (controls have zero time mean, "
                             "eq. (17)): subtract its mean over t first")
    ks = np.arange(1, Nt // 2 + 1)
    return (np.ascontiguousarray(Sh[1:]), np.ascontiguousarray(Uh[1:]), ks,
            warped_frequencies(omega, Nt, ks))


def _weights(ks, Nt):
    return np.where(2 * ks == Nt, 1.0, 2.0)


def _solve_hat(Sh, Uh, ks, Om, Nt, Ny, lam):
    """Run the single-control kernel; returns (values (4,), Z, R)."""
    nk = Sh.shape[0]
    Z = np.empty((nk, Ny), dtype=complex)
    R = np.empty(Ny)
    vals = K_.sampled_control(np.ascontiguousarray(Sh, dtype=complex),
                              np.ascontiguousarray(Uh, dtype=complex),
                              np.ascontiguousarray(Om, dtype=float),
                              np.ascontiguousarray(_weights(ks, Nt)), float(lam), 1.0 / Ny, Z, R)
    return np.array(vals), Z, R


def _fields_from_hat(Sh, Uh, ks, Nt, Ny, omega, lam, Z, R, what):
    """(t, V1), (t, y, w1) or (y, <w2>) on the grid from the DFT coefficients."""
    t, y = std_grid(Nt, Ny, 2 * math.pi / omega)
    h = 1.0 / Ny
    W = Z + Sh + Uh

    def synth(A):  # from coefficients at frequencies ks (rfft/Nt) to real samples
        full = np.zeros((Nt // 2 + 1,) + A.shape[1:], dtype=complex)
        full[ks] = A
        return np.fft.irfft(full, n=Nt, axis=0) * Nt

    if what == "V1":
        V = -(W[:, 1] - W[:, -1]) / (2 * h)
        return t, synth(V)
    if what == "w1":
        return t, y, synth(W)
    if what == "w2":
        g = (h * h) * R.astype(complex)
        x = np.empty(Ny, dtype=complex)
        cp = np.empty(Ny, dtype=complex)
        e = np.empty(Ny, dtype=complex)
        mu = complex(lam * h * h)
        K_.solve_periodic(mu, g, x, cp, e)
        w2 = x.real
        mean = R.mean() / lam if lam > 0 else 0.0   # exact mean (summed rows) or the gauge
        return y, w2 - w2.mean() + mean
    raise ValueError(f"what must be 'V1', 'w1' or 'w2', got {what!r}")


def seam_weights(lam, Ny):
    """Weights g_j with ``P2 = sum_j g_j R_j`` for the discrete second-order problem
    (:func:`gaitsearch.weak.fd_kernels.seam_slope`): the exact discrete equivalent of
    ``int H R dy`` with the seam weight H of :func:`gaitsearch.weak.functionals.seam_weight`
    (``g_j / h -> H(y_j)``, tested).  The seam difference is that of the Dirichlet problem
    ``A X = h^2 R`` on the nodes 1..N-1 (A = tridiag(-1, 2 + lam h^2, -1), symmetric), so
    ``g = -(h/2) A^{-1} (e_1 - e_{N-1})`` and ``g_0 = 0``."""
    h = 1.0 / Ny
    n = Ny - 1
    bands = np.empty((2, n))
    bands[0] = -1.0
    bands[1] = 2.0 + lam * h * h
    rhs = np.zeros(n)
    rhs[0], rhs[-1] = 1.0, -1.0
    g = np.zeros(Ny)
    g[1:] = -0.5 * h * sla.solveh_banded(bands, rhs)
    return g


def functionals_of(Sh, Uh, Z, wt, lam, integrate=F.points):
    """P2, C2_mech, C2_chem, amplitude of the FD discretisation from the DFT coefficients
    ``Sh, Uh, Z`` (…, nk, Ny) of s1, u1 and z at frequencies of Parseval weights ``wt`` (nk,),
    with the functionals of :mod:`gaitsearch.weak.functionals`: the numpy route of what
    :func:`gaitsearch.weak.fd_kernels.frequency` compiles (forward differences D at the half
    points, the transport term of R averaged from the half points to the nodes, the turnover
    term at the nodes, V1 the central difference across the seam, grid means for the costs,
    :func:`seam_weights` for P2).  ``integrate(weights)`` is the bilinear pair integrated over
    the points, as in :func:`gaitsearch.weak.spectral.functionals_of` (:func:`gaitsearch.weak.functionals.gram` gives
    the forms)."""
    Ny = Sh.shape[-1]
    h = 1.0 / Ny
    c = np.sqrt(2.0 * np.asarray(wt, dtype=float))[:, None]
    S, U, Zc = c * Sh, c * Uh, c * Z
    D = lambda a: (np.roll(a, -1, axis=-1) - a) / h  # noqa: E731  (forward difference)
    dS, dZ, dU = D(S), D(Zc), D(U)
    dW = dZ + dS + dU
    W = Zc + S + U
    V = -(W[..., 1:2] - W[..., -1:]) / (2 * h)
    mean = integrate(np.full(Ny, h))
    g = seam_weights(lam, Ny)
    return dict(
        C2_mech=F.mech_cost_density(dW, dS, mean),
        C2_chem=F.chem_cost_density(lam * Zc, U, mean),
        amplitude=F.amplitude_density(dS, U, mean),
        P2=(F.transport_rhs(dW, V, dZ, dU, integrate(0.5 * (g + np.roll(g, -1))))
            + F.turnover_rhs(lam * Zc, lam * U, Zc, U, integrate(g))))


GRAM_ROW_ARRAYS = 20
"""Complex (nk, Ny) arrays per basis vector that :func:`functionals_of` with the Gram pair holds
at its peak (17.7 measured with tracemalloc, the forms' inputs included, Basis(L=20),
Ny = 4096; 20 assumed)."""


def gram_functionals(Sh, Uh, Z, wt, lam, held=0.0):
    """:func:`functionals_of` with the Gram pair (:func:`gaitsearch.weak.functionals.gram`) for
    the basis vectors on axis 0: the matrices of the FD quadratic forms, assembled in blocks of
    basis vectors so that the temporaries stay within the memory budget beside ``held`` bytes
    (:func:`gaitsearch.memory.rows_per_chunk`).  Block (I, J) comes from the rows I and J
    stacked: the Gram pair of a stack holds every cross product, and each entry depends on its
    two rows only, so the blocks are those of the whole (to round-off: the matrix products
    sum in another order)."""
    n = Sh.shape[0]
    per_row = 16.0 * GRAM_ROW_ARRAYS * Sh[0].size
    rows = memory.rows_per_chunk("the finite-difference forms", 2 * per_row, held, cap=n)
    if rows >= n:
        return functionals_of(Sh, Uh, Z, wt, lam, integrate=F.gram)
    rows = max(1, rows)
    blocks = [np.arange(i, min(i + rows, n)) for i in range(0, n, rows)]
    out = {}
    for a, I in enumerate(blocks):
        for J in blocks[a:]:
            idx = I if J is I else np.concatenate([I, J])
            part = functionals_of(Sh[idx], Uh[idx], Z[idx], wt, lam, integrate=F.gram)
            for key, M in part.items():
                full = out.setdefault(key, np.empty((n, n)))
                full[np.ix_(idx, idx)] = M
    return out


# --------------------------------------------------------------------------------------------
# error estimation: Richardson extrapolation with detected orders
# --------------------------------------------------------------------------------------------
def _extrapolate(F, noise, smooth):
    """Best value, absolute error estimate and order reached for one output, from its values
    ``F[0..J]`` on grids refined by 2 in t and y (dt proportional to h).

    Richardson extrapolation: a column ``c_j`` with differences ``D_j = c_j - c_{j-1}`` has
    order p *confirmed* when its last ratio(s) ``|D_{j-1}| / |D_j|`` are within a factor
    ``2**0.3`` of ``2**p`` (differences of one sign); ``c_j + D_j / (2**p - 1)`` is the next
    column.  A column whose last two differences are below the round-off level ``noise``
    (``|D_J| <= noise``, ``|D_{J-1}| <= 16 noise``) is converged: its finest entry, estimate
    ``noise``.

    * ``smooth=True`` (a modal, band-limited control): the discrete solution is an analytic
      function of h^2 and dt^2 once the grid resolves the control, so the orders are known,
      p = 2, 4, 6, ... for columns 0, 1, 2, ... (a Romberg table), and each column's order is
      checked on its last ratio.  A column whose check fails (its leading coefficient is small
      next to the following ones and changes sign between the grids, or it is round-off) is
      still eliminated when no column below it was confirmed: the elimination of a known
      power is exact whatever the size of its coefficient, and a confirmed column higher up
      shows that the expansion holds on these grids.  After the first confirmed column the
      table stops at the first column that fails, with the value of the last confirmed
      column's extrapolant and the estimate ``|D_J| / (2**p - 1)`` of that column (the error
      of its finest entry, which bounds that of the extrapolant for any ratio in the accepted
      band).  If the failing column's last two differences are far below that estimate (by
      16: round-off, or a vanishing coefficient), the error is at that level: its finest
      entry, estimate twice its largest last difference.  With no confirmed column at all,
      the value is ``F[J]`` and the estimate a geometric tail ``2 |D_J| / (min(r, 4) - 1)``
      (r the last ratio, above 1.2), or ``2 max(|D_J|, |D_{J-1}|/2)`` when the last two
      differences change sign, or infinity.
    * ``smooth=False`` (sampled data, possibly with jumps): orders are read off the data and
      checked on the last two ratios, column by column from the first.  A confirmed order
      p >= 2 is treated as above (the table stops at the first failure); p = 1 (the energy of
      point-sampled jumps) is removed once and nothing is assumed beyond it, because past its
      leading term the expansion of sampled jumps depends on where they sit on the grid: the
      estimate is the geometric tail ``2 |D'_J| / (r' - 1)`` of the extrapolated column when
      two of its ratios agree (r' the smaller, above 2**1.7), else ``|D_J|``.  Without any
      confirmed order (jumps off the grid points give an oscillating first-order error) the
      value is ``F[J]`` and the estimate ``2 max(|D_J|, |D_{J-1}|/2, |D_{J-2}|/4)``: a
      first-order envelope with a safety factor 2, or infinity when the differences do not
      decrease.
    """
    return K_.extrapolate(np.ascontiguousarray(F, dtype=np.float64), float(noise), bool(smooth))


def _run_levels(level_fn, grid0, tol, max_points, smooth, n=1):
    """Refine (Nt, Ny) by 2, row by row, until each row's estimate meets tol * amplitude.

    ``level_fn(Nt, Ny, rows)`` -> array (len(rows), 4) of (P2, C2_mech, C2_chem, amplitude) of
    the rows ``rows`` (indices into 0..n-1) on grid (Nt, Ny).  A row that meets tol (and whose
    amplitude meets it too) is done: it is not evaluated on finer grids, and its result depends
    on its own values only (not on the other rows).  ValueError when the next grid would exceed
    max_points with rows left.  Returns (best (n, 4), est_rel (n,), grids (n, 2) (each row's
    finest grid), order (n, 4)).  ``smooth`` selects the extrapolation rules of
    :func:`_extrapolate` (and 3 or 4 grids at least)."""
    Nt, Ny = grid0
    need = 3 if smooth else 4
    best = np.full((n, 4), np.nan)
    est = np.full(n, np.nan)
    grids = np.zeros((n, 2), dtype=np.int64)
    order = np.zeros((n, 4), dtype=np.int64)
    active = np.arange(n)
    hist = []                         # one (len(active at that level), 4) array per level
    last = ""
    while True:
        if Nt * Ny > max_points:
            if len(hist) < need:
                last = (f"; only {len(hist)} grid(s) from {grid0} fit, and the estimate needs "
                        f"{need}")
            rows = "" if n == 1 else f" for {active.size} of {n} rows"
            raise ValueError(f"tol={tol:g} is not reachable within the grid budget "
                             f"max_points={max_points} (Nt*Ny){rows}{last}; the convergence "
                             "may be only algebraic (non-smooth control) or the control may "
                             "need more resolution: raise max_points or relax tol")
        hist.append(np.asarray(level_fn(Nt, Ny, active), dtype=float).reshape(active.size, 4))
        if len(hist) >= need:
            b, e, o, amp_ok = _estimate_rows(hist, 1.0 / Ny, smooth, tol)
            # the amplitude normalises the tolerance: it must be converged to tol as well
            done = (e <= tol) & amp_ok
            rows = active[done]
            best[rows], est[rows], order[rows] = b[done], e[done], o[done]
            grids[rows] = (Nt, Ny)
            keep = ~done
            if not keep.any():
                return best, est, grids, order
            active = active[keep]
            hist = [v[keep] for v in hist]
            last = (f"; the finest affordable grid {(Nt, Ny)} gives an error estimate of "
                    f"{float(np.max(e[keep])):.2e} of the amplitude")
        Nt, Ny = 2 * Nt, 2 * Ny


def _estimate_rows(vals, h, smooth, tol=np.inf):
    """Per row (control): extrapolated values (:func:`_extrapolate` on each output), est_rel =
    the largest absolute estimate of P2, C2_mech, C2_chem divided by the (extrapolated)
    amplitude, the orders reached per output, and whether the amplitude's own estimate meets
    tol (relative).  The round-off level of each output on the finest grid is 256 ulps of
    max(|value|, amplitude), times 1/h for P2, C2_mech and C2_chem (difference quotients and
    sums of their products: the measured round-off grows like eps/h, about 3 eps/h of the
    amplitude at most).  Compiled: :func:`gaitsearch.weak.fd_kernels.estimate_rows`."""
    V = np.ascontiguousarray(np.stack(vals), dtype=np.float64)      # (levels, n, 4)
    n = V.shape[1]
    best = np.empty((n, 4))
    est_rel = np.empty(n)
    order = np.empty((n, 4), dtype=np.int64)
    amp_ok = np.empty(n, dtype=np.bool_)
    K_.estimate_rows(V, float(h), bool(smooth), float(tol), best, est_rel, order, amp_ok)
    return best, est_rel, order, amp_ok


def _initial_grid(K, L):
    """First grid of the tol-driven sequence: Nt > 2K (temporal DFT without aliasing) and
    Ny > 4L (quadratic products without aliasing), powers of two, at least (8, 8)."""
    Nt = max(8, 1 << int(math.ceil(math.log2(2 * K + 1))))
    Ny = max(8, 1 << int(math.ceil(math.log2(4 * L + 1))))
    return Nt, Ny


def _finest_ny(grid0, max_points):
    """Largest Ny of the doubling sequence from ``grid0`` within ``max_points`` (memory bound)."""
    Nt, Ny = grid0
    while 4 * Nt * Ny <= max_points:
        Nt, Ny = 2 * Nt, 2 * Ny
    return Ny


def _effective_KL(basis, X):
    """Highest harmonic and spatial mode carrying a nonzero coefficient in any row of X."""
    f, k, tm, l, sp = basis.index_arrays
    used = np.any(np.asarray(X) != 0, axis=0)
    if not used.any():
        return 1, 1
    return int(k[used].max()), max(int(l[used].max()), 1)


def _row_initial_grids(basis, X):
    """(n, 2) first grid of each row's tol-driven sequence, from the row's own highest
    harmonic and spatial mode (so a row's result does not depend on the batch it is in)."""
    f, k, tm, l, sp = basis.index_arrays
    used = np.asarray(X) != 0
    Kr = np.maximum(np.max(np.where(used, k[None, :], 0), axis=1, initial=0), 1)
    Lr = np.maximum(np.max(np.where(used, l[None, :], 0), axis=1, initial=0), 1)
    cache = {}
    out = np.empty((used.shape[0], 2), dtype=np.int64)
    for i, KL in enumerate(zip(Kr.tolist(), Lr.tolist())):
        if KL not in cache:
            cache[KL] = _initial_grid(*KL)
        out[i] = cache[KL]
    return out


# --------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------
def evaluate_fd(ctrl: Control, lam, *, grid=None, tol=None, max_points=MAX_POINTS,
                estimate=True) -> Evaluation:
    """Finite-difference evaluation of a control: eqs. (21), (23), (26),
    perf_2 on the periodic space-time grid (see the module docstring).

    Parameters
    ----------
    ctrl : Control
    lam : float >= 0
    grid : (Nt, Ny), optional
        One explicit grid (``Nt > 2K``, ``Ny > 2L``).  ``error_estimate`` is then the largest
        difference of P2, C2_mech, C2_chem to the grid (Nt/2, Ny/2), divided by the amplitude
        (NaN when that grid is too coarse or ``estimate=False``).
    tol : float, optional
        Target for the absolute error of P2, C2_mech and C2_chem divided by the amplitude
        (default 1e-6 when no grid is given).  The grid is refined by 2 in t and y and the
        results extrapolated until the estimate meets tol; ValueError if that needs more than
        ``max_points`` grid points.
    max_points : int
        Budget ``Nt * Ny`` of the finest grid in tol mode.
    estimate : bool
        In grid mode, whether to spend the (cheaper) half grid on an error estimate.

    Returns
    -------
    Evaluation
        ``method="fd"``, ``grid=(Nt, Ny)`` (the finest grid used), ``error_estimate`` as above.

    Examples
    --------
    >>> import gaitsearch as gs
    >>> ev = gs.evaluate(gs.limits.travelling_wave(), 0.0, method="fd", tol=1e-8)
    >>> abs(ev.P2 - gs.limits.P2_slow_turnover) < 1e-8
    True
    """
    if not isinstance(ctrl, Control):
        raise TypeError(f"ctrl must be a gaitsearch.Control, got {type(ctrl).__name__}")
    lam = check_lam(lam)
    grid, tol = _grid_or_tol(grid, tol)
    basis = ctrl.basis
    x = ctrl.coeffs[None, :]
    if grid is not None:
        Nt, Ny = _check_grid(grid, basis.K, basis.L)
        vals = _run_modal(basis, x, lam, Nt, Ny)[0]
        err = _grid_estimate(vals, lambda a, b: _run_modal(basis, x, lam, a, b)[0], Nt, Ny,
                             basis.K, basis.L, estimate)
    else:
        max_points = integer("max_points", max_points, 16)
        Kx, Lx = _effective_KL(basis, x)
        memory.require(f"finite differences of {basis.describe()} to tol={tol:g}",
                       memory.fd_bytes(basis.size, _finest_ny(_initial_grid(Kx, Lx), max_points)))
        best, est, grids, _ = _run_levels(lambda a, b, rows: _run_modal(basis, x, lam, a, b),
                                          _initial_grid(Kx, Lx), tol, max_points, True)
        vals, err = best[0], float(est[0])
        Nt, Ny = (int(v) for v in grids[0])

    def fields(what, **_):
        Sh, Uh, ks, Om = _modal_hat(basis, ctrl.coeffs, Nt, Ny)
        _, Z, R = _solve_hat(Sh, Uh, ks, Om, Nt, Ny, lam)
        return _fields_from_hat(Sh, Uh, ks, Nt, Ny, basis.omega, lam, Z, R, what)

    return _evaluation(vals, lam, (Nt, Ny), err, ctrl, fields)


def _evaluation(vals, lam, grid, err, ctrl, fields):
    return Evaluation(P2=float(vals[0]), C2_mech=float(vals[1]), C2_chem=float(vals[2]),
                      amplitude=float(vals[3]), lam=lam, method="fd", grid=tuple(grid),
                      error_estimate=float(err), control=ctrl, _fields=fields)


def _grid_estimate(vals, coarse_fn, Nt, Ny, K, L, estimate):
    """max |fine - coarse| / amplitude for P2, C2_mech, C2_chem with the grid halved."""
    if not estimate or Nt % 2 or Ny % 2 or Nt // 2 <= 2 * K or Ny // 2 <= 2 * L or Ny // 2 < 4:
        return float("nan")
    coarse = coarse_fn(Nt // 2, Ny // 2)
    d = float(np.max(np.abs(vals[:3] - coarse[:3])))
    return 0.0 if d == 0 else (d / vals[3] if vals[3] > 0 else float("inf"))


def _check_fields(s, u):
    if s is None and u is None:
        raise ValueError("give at least one of s and u")
    arrs = []
    for name, a in (("s", s), ("u", u)):
        if a is None:
            arrs.append(None)
            continue
        a = np.asarray(a, dtype=float)
        if a.ndim != 2:
            raise ValueError(f"{name} must be a 2-D array of shape (Nt, Ny), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or infinite samples")
        arrs.append(a)
    shape = next(a.shape for a in arrs if a is not None)
    for name, a in zip("su", arrs):
        if a is not None and a.shape != shape:
            raise ValueError(f"s and u must have the same shape, got {arrs[0].shape} and "
                             f"{arrs[1].shape}")
    s, u = (np.zeros(shape) if a is None else a for a in arrs)
    _check_grid(shape)
    return s, u


def _sampled_values(s, u, omega, lam):
    Nt, Ny = s.shape
    Sh, Uh, ks, Om = _sampled_hat(s, u, Nt, Ny, omega)
    vals, Z, R = _solve_hat(Sh, Uh, ks, Om, Nt, Ny, lam)
    return vals, (Sh, Uh, ks, Z, R)


def evaluate_sampled(s, u, omega, lam, *, estimate=True) -> Evaluation:
    """Finite-difference evaluation of sampled controls (no band limit needed).

    Parameters
    ----------
    s, u : array_like, shape (Nt, Ny), or None (a zero field)
        s1 and u1 on ``t_n = n T/Nt``, ``y_j = -1/2 + j/Ny``, ``T = 2 pi/omega``; zero time mean.
    omega : float > 0
    lam : float >= 0
    estimate : bool
        Spend the subsampled grid ``[::2, ::2]`` (both sizes even) on an error estimate:
        ``error_estimate`` = max difference of P2, C2_mech, C2_chem / amplitude (NaN otherwise).

    Returns
    -------
    Evaluation with ``control=None``.
    """
    omega = positive_number("omega", omega)
    lam = check_lam(lam)
    s, u = _check_fields(s, u)
    Nt, Ny = s.shape
    vals, (Sh, Uh, ks, Z, R) = _sampled_values(s, u, omega, lam)
    err = _grid_estimate(vals, lambda a, b: _sampled_values(s[::2, ::2], u[::2, ::2], omega,
                                                            lam)[0], Nt, Ny, 1, 1, estimate)

    def fields(what, **_):
        return _fields_from_hat(Sh, Uh, ks, Nt, Ny, omega, lam, Z, R, what)

    return _evaluation(vals, lam, (Nt, Ny), err, None, fields)


def _sample_functions(s_fn, u_fn, omega, Nt, Ny):
    """Samples on the standard grid; the functions get the broadcastable arrays t (Nt, 1) and
    y (1, Ny), so separable functions cost O(Nt + Ny) before the product."""
    t, y = std_grid(Nt, Ny, 2 * math.pi / omega)
    t, y = t[:, None], y[None, :]
    out = []
    for fn in (s_fn, u_fn):
        if fn is None:
            out.append(np.zeros((Nt, Ny)))
            continue
        a = np.asarray(fn(t, y), dtype=float)
        if a.shape != (Nt, Ny):
            try:
                a = np.array(np.broadcast_to(a, (Nt, Ny)))
            except ValueError:
                raise ValueError(f"the function returned shape {a.shape}, which does not "
                                 f"broadcast to the grid {(Nt, Ny)}") from None
        out.append(a)
    return out


def evaluate_functions(s_fn, u_fn, omega, lam, *, grid=None, tol=None, start=(16, 16),
                       max_points=MAX_POINTS, estimate=True) -> Evaluation:
    """Finite-difference evaluation of controls given as functions ``s_fn(t, y)``,
    ``u_fn(t, y)`` (numpy-vectorised; None for a zero field), sampled on the FD grids.

    The functions are called with broadcastable arrays ``t`` of shape (Nt, 1) and ``y`` of
    shape (1, Ny) and must return an array that broadcasts to (Nt, Ny).  At a jump, sample the
    mean of the one-sided limits (as ``np.sign(0) = 0`` does, and as the Fourier series
    converges): the sampled energies then have an error expansion in integer powers of h.

    Unlike :meth:`Control.from_function` nothing is band-limited: a discontinuous function is
    sampled as it is, and the (then algebraic) convergence is what the estimate sees.

    Parameters
    ----------
    s_fn, u_fn : callable or None
    omega : float > 0
    lam : float >= 0
    grid : (Nt, Ny), optional
        One explicit grid; the estimate compares with the subsampled grid.
    tol : float, optional
        As in :func:`evaluate_fd`; the sequence starts at ``start`` and doubles both sizes.
    start : (Nt, Ny)
        First grid of the tol-driven sequence.
    max_points : int
        Budget ``Nt * Ny`` of the finest grid.
    estimate : bool
        In grid mode, whether to spend the subsampled grid on an error estimate.
    """
    omega = positive_number("omega", omega)
    lam = check_lam(lam)
    if s_fn is None and u_fn is None:
        raise ValueError("give at least one of s_fn and u_fn")
    for name, fn in (("s_fn", s_fn), ("u_fn", u_fn)):
        if fn is not None and not callable(fn):
            raise TypeError(f"{name} must be callable or None, got {type(fn).__name__}")
    grid, tol = _grid_or_tol(grid, tol)
    if grid is not None:
        Nt, Ny = _check_grid(grid)
        return evaluate_sampled(*_sample_functions(s_fn, u_fn, omega, Nt, Ny), omega, lam,
                                estimate=estimate)
    max_points = integer("max_points", max_points, 16)
    Nt0, Ny0 = _check_grid(start)
    best, est, grids, _ = _run_levels(
        lambda a, b, rows: _sampled_values(*_check_fields(*_sample_functions(s_fn, u_fn, omega,
                                                                             a, b)),
                                           omega, lam)[0][None, :],
        (Nt0, Ny0), tol, max_points, False)
    Nt, Ny = (int(v) for v in grids[0])
    s, u = _sample_functions(s_fn, u_fn, omega, Nt, Ny)

    def fields(what, **_):
        _, (Sh, Uh, ks, Z, R) = _sampled_values(s, u, omega, lam)
        return _fields_from_hat(Sh, Uh, ks, Nt, Ny, omega, lam, Z, R, what)

    return _evaluation(best[0], lam, (Nt, Ny), float(est[0]), None, fields)


def evaluate_batch(basis: Basis, X, lam, *, grid=None, tol=None, max_points=MAX_POINTS,
                   executor=None, chunk_size=4096) -> dict:
    """P2, C2_mech, C2_chem and amplitude of many controls of one basis (rows of X).

    One compiled kernel call per grid (:func:`gaitsearch.weak.fd_rows.modal_rows`), serial
    inside; with an ``executor`` (any :class:`concurrent.futures.Executor`, e.g. a
    ProcessPoolExecutor whose workers set NUMBA_NUM_THREADS=1) the rows are split into chunks of
    ``chunk_size`` evaluated in parallel.  Row by row the arithmetic is that of
    :func:`evaluate_fd` on the same grid.

    Parameters
    ----------
    basis : Basis
    X : array_like, shape (n, basis.size)
    lam : float >= 0
    grid : (Nt, Ny), optional
        One grid for all rows.
    tol : float, optional
        Tolerance mode (default 1e-6 when no grid): each row is refined on its own grid
        sequence (from its own highest harmonic and mode) until its own estimate meets tol,
        and then no further, so a row's result does not depend on the other rows of the batch
        (it equals :func:`evaluate_fd` of that row); ``error_estimate`` per row.  ValueError
        if a row needs more than ``max_points``.
    max_points, executor, chunk_size
        See above.  Without an executor the rows are evaluated in chunks that keep within the
        memory budget (:func:`gaitsearch.memory.rows_per_chunk`, :func:`row_bytes` per row
        beside the mode tables): rows are independent, so the chunks change nothing.

    Returns
    -------
    dict
        Arrays ``P2, C2_mech, C2_chem, amplitude, error_estimate`` of shape (n,), ``grids``
        of shape (n, 2) (each row's finest grid) and ``grid``, the finest of them.
    """
    if not isinstance(basis, Basis):
        raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    lam = check_lam(lam)
    X = np.asarray(X, dtype=float)
    if X.ndim == 1:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != basis.size:
        raise ValueError(f"X must have shape (n, {basis.size}) for {basis.describe()}, "
                         f"got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains NaN or infinite values")
    grid, tol = _grid_or_tol(grid, tol)
    chunk_size = integer("chunk_size", chunk_size, 1)
    if executor is not None and X.shape[0] > chunk_size:
        parts = [X[i:i + chunk_size] for i in range(0, X.shape[0], chunk_size)]
        futures = [executor.submit(evaluate_batch, basis, p, lam, grid=grid, tol=tol,
                                   max_points=max_points) for p in parts]
        return _joined([f.result() for f in futures])
    rows = memory.rows_per_chunk(f"finite differences of {basis.describe()}", row_bytes(basis),
                                 _batch_bytes(basis, X, grid, max_points))
    if X.shape[0] > rows:          # rows are independent: the chunks change nothing
        return _joined([evaluate_batch(basis, X[i:i + rows], lam, grid=grid, tol=tol,
                                       max_points=max_points)
                        for i in range(0, X.shape[0], rows)])
    n = X.shape[0]
    if grid is not None:
        Nt, Ny = _check_grid(grid, basis.K, basis.L)
        vals = _run_modal(basis, X, lam, Nt, Ny)
        est = np.full(n, np.nan)
        grids = np.tile(np.array([Nt, Ny], dtype=np.int64), (n, 1))
    else:
        max_points = integer("max_points", max_points, 16)
        vals = np.empty((n, 4))
        est = np.empty(n)
        grids = np.zeros((n, 2), dtype=np.int64)
        starts = _row_initial_grids(basis, X)
        # rows with the same first grid share the grid sequence; each row is refined until
        # its own estimate meets tol (rows that need no more are not evaluated further)
        for g0 in np.unique(starts, axis=0):
            sel = np.flatnonzero(np.all(starts == g0, axis=1))
            Xg = X[sel]
            b, e, gr, _ = _run_levels(lambda a, c, rows: _run_modal(basis, Xg[rows], lam, a, c),
                                      (int(g0[0]), int(g0[1])), tol, max_points, True,
                                      n=sel.size)
            vals[sel], est[sel], grids[sel] = b, e, gr
    out = {name: vals[:, i].copy() for i, name in enumerate(_NAMES)}
    out["error_estimate"] = est
    out["grids"] = grids
    out["grid"] = (_finest(grids) if n else
                   (grid if grid is not None else _initial_grid(*_effective_KL(basis, X))))
    return out


def row_bytes(basis: Basis, levels: int = 24) -> float:
    """Memory per row of :func:`evaluate_batch`: its contiguous copy, the masks of
    :func:`_row_initial_grids` (three (n, size) arrays) and the values of up to ``levels``
    grids of the tolerance mode."""
    return 8.0 * 4 * basis.size + 8.0 * 4 * 3 * levels


def _batch_bytes(basis, X, grid, max_points):
    """Fixed memory of :func:`evaluate_batch`: the mode tables of the finest grid
    (:func:`gaitsearch.memory.fd_bytes`)."""
    if grid is not None:
        return memory.fd_bytes(basis.size, _check_grid(grid, basis.K, basis.L)[1])
    max_points = integer("max_points", max_points, 16)
    return memory.fd_bytes(basis.size, _finest_ny(_initial_grid(*_effective_KL(basis, X)),
                                                  max_points))


def _joined(results):
    """One result of :func:`evaluate_batch` from those of consecutive chunks of rows."""
    out = {k: np.concatenate([r[k] for r in results]) for k in _NAMES + ("error_estimate", "grids")}
    out["grid"] = _finest(out["grids"])
    return out


def _finest(grids):
    """The largest (Nt, Ny) of the rows' grids (by Nt * Ny), as a tuple of ints."""
    if len(grids) == 0:
        return (0, 0)
    i = int(np.argmax(grids[:, 0] * grids[:, 1]))
    return int(grids[i, 0]), int(grids[i, 1])
