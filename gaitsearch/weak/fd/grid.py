"""The finite-difference discretisation on the periodic space-time grid
``t_n = n T/Nt``, ``y_j = -1/2 + j/Ny`` (the scheme of :mod:`gaitsearch.weak.fd.solver`): grid
checks, the warped frequencies of the periodic trapezoidal rule, the temporal DFT of modal and
sampled controls, the single-control and batch kernel calls, the fields on the grid, the
discrete seam weight of eq. (27) and the FD functionals in numpy (:func:`functionals_of`,
:func:`gram_functionals`, the FD quadratic forms of :mod:`gaitsearch.weak.forms`)."""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

import scipy.linalg as sla

from gaitsearch import interrupts, memory
from gaitsearch.kernel_cache import note_first_compile
from gaitsearch.weak.fd import kernels as K_
from gaitsearch.weak.fd import rows as KR
from gaitsearch.weak.fd.ladder_kernels import SCHEME_ORDER
from gaitsearch.weak import functionals as F
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import grid as std_grid
from gaitsearch.checks import integer

__all__ = ["warped_frequencies", "seam_weights", "functionals_of", "gram_functionals",
           "SCHEME_ORDER"]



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
by the mirror symmetry of the modes (half the products). Tuned: see docs/tuning.md."""


@lru_cache(maxsize=64)
def _row_tables(basis: Basis, Nt: int, Ny: int):
    """Arrays for :func:`gaitsearch.weak.fd.rows.modal_rows` on grid (Nt, Ny): ``idx``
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
    """(n, 4) array of (P2, C2_mech, C2_chem, amplitude) on grid (Nt, Ny)
    (:func:`gaitsearch.weak.fd.rows.modal_rows`: each row on its own, the first-order systems
    solved mode by mode), one kernel call per piece of rows of bounded work
    (:func:`gaitsearch.interrupts.chunks`: a signal waits for one piece, not the batch)."""
    note_first_compile("finite-difference", KR.modal_rows)
    idx, phi, mc, ev, Om = _row_tables(basis, Nt, Ny)
    X = np.ascontiguousarray(X, dtype=np.float64)
    if idx.shape[0] < basis.K and np.any(X[:, basis.index_arrays[1] > idx.shape[0]]):
        raise ValueError(f"grid Nt = {Nt} must exceed twice the highest harmonic used")
    out = np.empty((X.shape[0], 4))
    per_row = idx.size * phi.shape[1]          # a row's modes sampled at half the nodes
    for a, b in interrupts.chunks(X.shape[0], work_per_item=per_row):
        KR.modal_rows(X[a:b], idx, phi, mc, ev, Om, float(lam), 1.0 / Ny, out[a:b])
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
    (:func:`gaitsearch.weak.fd.kernels.seam_slope`): the exact discrete equivalent of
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
    :func:`gaitsearch.weak.fd.kernels.frequency` compiles (forward differences D at the half
    points, the transport term of R averaged from the half points to the nodes, the turnover
    term at the nodes, V1 the central difference across the seam, grid means for the costs,
    :func:`seam_weights` for P2).  ``integrate(weights)`` is the bilinear pair integrated over
    the points, as in :func:`gaitsearch.weak.spectral.solver.functionals_of` (:func:`gaitsearch.weak.functionals.gram` gives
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
