"""Exact spectral evaluation of the weak-actuation functionals (the reference solver).

For band-limited controls every step is exact up to round-off:

* eq. (21), ``d_t w1 - d_yy w1 + lam w1 = d_t s1 + lam (s1 + u1)`` with periodic w1, is
  diagonal in the space-time Fourier modes.  It is solved for ``z = w1 - s1 - u1``,
  ``d_t z - d_yy z + lam z = -d_t u1 + d_yy (s1 + u1)``, whose amplitude is
  ``Z = -(q^2 S + (i Omega + q^2) U) / (i Omega + q^2 + lam)``: small when lam is large, so
  ``lam (s1 + u1 - w1) = -lam z`` is formed without cancellation (``lam Z`` uses ``lam/D``).
* the costs of eq. (23) and the amplitude of eq. (28) are Parseval sums of the
  densities of :mod:`gaitsearch.weak.functionals` (the one definition of the functionals);
* the time average of eq. (26) is exact on the complex time amplitudes, and its
  right-hand side (:func:`gaitsearch.weak.functionals.second_order_rhs`, in z) is formed from
  the fields on a spatial grid of ``Ny > 4L`` points, which resolves its products exactly
  (they hold modes up to 2L);
* the periodic screened Poisson problem ``-W'' + lam W = R`` is diagonal too, and
  ``P2 = -W'(1/2) = sum_m G_m R_m`` (eq. (27)) with G the Fourier coefficients of the seam
  weight H of :func:`gaitsearch.weak.functionals.seam_weight` (:func:`seam_fourier`), applied
  as node weights (:func:`seam_nodes`).  The m = 0 mode never enters P2; at lam = 0 it is the
  solvability condition (R_0 = 0, checked in the tests) and the gauge (mean of <w2> zero).

Arrays carry leading batch dimensions, so one call evaluates many controls of one basis;
:func:`evaluate_rows` does so for coefficient rows in chunks sized from the memory budget
(:mod:`gaitsearch.memory`).
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import scipy.fft as sfft

from gaitsearch import memory
from gaitsearch.diagnostics import round_off_of_sum
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.weak import functionals as F


@lru_cache(maxsize=256)
def fft_size(L: int) -> int:
    """Smallest fast FFT length above 4L: resolves the quadratic products exactly."""
    return sfft.next_fast_len(4 * L + 1, real=False)


def to_fft_order(A, Ny):
    """(…, K, 2L+1) amplitudes ordered l = -L..L -> (…, K, Ny) in FFT order (zero padded)."""
    L = (A.shape[-1] - 1) // 2
    out = np.zeros(A.shape[:-1] + (Ny,), dtype=complex)
    out[..., : L + 1] = A[..., L:]
    if L:
        out[..., Ny - L:] = A[..., :L]
    return out


class _Grid(NamedTuple):
    """Per-grid constants, computed once per Ny (:func:`grid_constants`); read-only arrays."""
    ls: np.ndarray        # integer modes l in FFT order (as floats)
    q: np.ndarray         # wavenumbers 2 pi l
    q2: np.ndarray        # q**2
    iq: np.ndarray        # i q: the spectral d/dy
    sign: np.ndarray      # (-1)**l = e^{i q / 2}: the seam y = 1/2
    iq_sign: np.ndarray   # i q (-1)**l: -V1 = sum(iq_sign * W)


@lru_cache(maxsize=64)
def grid_constants(Ny) -> _Grid:
    """The constants of the grid of Ny modes used by every evaluation on it."""
    ls = np.rint(np.fft.fftfreq(Ny) * Ny)
    q = 2 * np.pi * ls
    sign = np.where(ls % 2 == 0, 1.0, -1.0)
    out = _Grid(ls, q, q**2, 1j * q, sign, 1j * q * sign)
    for a in out:
        a.setflags(write=False)
    return out


def wavenumbers(Ny):
    """Integer spatial modes l in FFT order and their wavenumbers q = 2 pi l."""
    g = grid_constants(Ny)
    return g.ls, g.q


def first_order(S, U, omega, lam):
    """Periodic solution of eq. (21), in Fourier amplitudes.

    S, U : complex (…, K, Ny), FFT order in y, row k-1 for harmonic k.
    Returns ``Z`` (amplitude of z = w1 - s1 - u1), ``lamZ`` (of lam z, formed without
    cancellation) and ``W`` (of w1; the l = 0, k = 0 gauge mode, free at lam = 0, is absent
    since the controls have zero time mean).
    """
    K, Ny = S.shape[-2:]
    q2 = grid_constants(Ny).q2
    iOm = _harmonics(K, omega)
    D = iOm + q2 + lam
    num = -(q2 * S + (iOm + q2) * U)
    Z = num / D
    lamZ = (lam / D) * num
    return Z, lamZ, Z + S + U


@lru_cache(maxsize=64)
def _harmonics(K, omega):
    """``i k omega`` for k = 1..K, shape (K, 1)."""
    out = 1j * omega * np.arange(1, K + 1)[:, None]
    out.setflags(write=False)
    return out


def seam_sign(Ny):
    """``(-1)**l`` in FFT order: ``e^{i q y}`` at the seam y = 1/2."""
    return grid_constants(Ny).sign


def seam_fourier(Ny, lam):
    """Fourier coefficients ``G_m = int H(y) e^{2 pi i m y} dy = -i q_m (-1)^m / (q_m^2 + lam)``
    (``G_0 = 0``) of the seam weight H of :func:`gaitsearch.weak.functionals.seam_weight`, in
    FFT order: ``P2 = sum_m G_m Rhat_m`` for ``R = sum_m Rhat_m e^{2 pi i m y}`` (eq. (27))."""
    ls, q = wavenumbers(Ny)
    nonzero = ls != 0
    G = np.zeros(Ny, dtype=complex)
    G[nonzero] = -1j * q[nonzero] * seam_sign(Ny)[nonzero] / (q[nonzero] ** 2 + lam)
    return G


@lru_cache(maxsize=64)
def seam_nodes(Ny, lam):
    """Weights g_j with ``P2 = sum_j g_j R(y_j)`` on the grid ``y_j = j/Ny`` for any R whose
    modes lie below Ny/2 (as the products of eq. (26) do when ``Ny > 4L``):
    ``g = Re(fft(G))/Ny`` with G of :func:`seam_fourier`."""
    g = sfft.fft(seam_fourier(Ny, lam)).real / Ny
    g.setflags(write=False)
    return g


def functionals_of(S, U, omega, lam, integrate=F.points, round_off=False):
    """P2, C2_mech, C2_chem, amplitude from the exact first-order solution, with the
    functionals of :mod:`gaitsearch.weak.functionals`.

    ``integrate(weights)`` returns the bilinear ``pair`` integrated over the points with
    ``weights`` (None: summed): :func:`gaitsearch.weak.functionals.points` gives values (shape (…)), 
    :func:`gaitsearch.weak.functionals.gram` the matrices of the quadratic forms.  The spectral route
    supplies only its discretisation: Fourier amplitudes for the costs (Parseval: the integral
    of a product is the sum over modes), the fields on the grid ``y_j = j/Ny`` for the products
    of eq. (26) (exact for ``Ny > 4L``) and the seam weights of :func:`seam_nodes`.
    Also returns ``V`` (…, K), the amplitudes of V1(t), and ``W`` (…, K, Ny) those of w1.
    """
    Ny = S.shape[-1]
    g = grid_constants(Ny)
    iq = g.iq
    Z, lamZ, W = first_order(S, U, omega, lam)
    parseval = integrate(None)
    out = dict(C2_mech=F.mech_cost_density(iq * W, iq * S, parseval),
               C2_chem=F.chem_cost_density(lamZ, U, parseval),
               amplitude=F.amplitude_density(iq * S, U, parseval))
    # V1(t) = -d_y w1 at the seam y = 1/2, where e^{i q/2} = (-1)^l
    V = -(W @ g.iq_sign)
    grid = _on_grid(W, Z, lamZ, U, lam, V)
    out["P2"] = F.second_order_rhs(*grid, pair=integrate(seam_nodes(Ny, lam)))
    out["V"], out["W"] = V, W
    if round_off:
        out["P2_round_off"] = p2_round_off(grid, seam_nodes(Ny, lam))
    return out


def p2_round_off(grid, g):
    """The round-off floor of ``P2 = sum_j g_j R(y_j)`` (eq. (27)) from the arguments ``grid``
    of :func:`gaitsearch.weak.functionals.second_order_rhs` on the points (…, K, Ny): the
    magnitudes of its terms, ``|pair(a, b)| <= |a| |b| / 2`` for each sum a, b of fields and
    harmonic, summed with the weights ``|g_j|`` (scaled by the largest, against underflow) into
    :func:`gaitsearch.diagnostics.round_off_of_sum`, with about ``2 log2(Ny)`` roundings more
    in each product (the FFT that gave the fields) against its sixteen.  Shape (…)."""
    dW, V, dZ, dU, lamZ, lamU, Z, U = (np.abs(a) for a in grid)
    g_max = float(np.max(np.abs(g))) if g.size else 0.0
    weights = np.abs(g) / g_max if g_max > 0 else np.zeros_like(g)
    dens = 0.5 * (dW + V) * (dZ + dU) + 0.25 * (lamZ + lamU) * (U + 3 * Z)
    mag = dens.sum(axis=-2) @ weights * (1.0 + math.log2(g.size) / 8)
    n_terms = dens.shape[-2] * g.size
    return np.vectorize(lambda m: round_off_of_sum(m, n_terms, g_max), otypes=[float])(mag)


def _on_grid(W, Z, lamZ, U, lam, V):
    """The arguments of :func:`gaitsearch.weak.functionals.second_order_rhs` on the grid
    ``y_j = j/Ny`` (any origin works for products), from Fourier amplitudes (one inverse FFT
    of the six fields stacked)."""
    Ny = W.shape[-1]
    iq = grid_constants(Ny).iq
    dW, dZ, dU, lamZg, Zg, Ug = sfft.ifft(np.stack([iq * W, iq * Z, iq * U, lamZ, Z, U]),
                                          axis=-1) * Ny
    return dW, V[..., None], dZ, dU, lamZg, lam * Ug, Zg, Ug


def evaluate_spectra(S, U, omega, lam, round_off=False):
    """All functionals for amplitudes S, U of shape (…, K, Ny) with ``Ny > 4L``.

    Returns a dict of arrays of shape (…): P2, C2_mech, C2_chem, amplitude, and the
    intermediate amplitudes ``V`` (…, K) of V1(t) and ``W`` of w1, and ``Ny``; with
    ``round_off`` also ``P2_round_off``, the round-off floor of P2 (:func:`p2_round_off`).
    """
    out = functionals_of(S, U, omega, lam, round_off=round_off)
    out["Ny"] = S.shape[-1]
    return out


def second_order_rhs(S, U, omega, lam):
    """Fourier coefficients (FFT order) of the right-hand side R of eq. (26):
    ``R(y) = sum_m Rhat_m e^{2 pi i m y}``."""
    Ny = S.shape[-1]
    Z, lamZ, W = first_order(S, U, omega, lam)
    V = -(W @ grid_constants(Ny).iq_sign)
    R = F.second_order_rhs(*_on_grid(W, Z, lamZ, U, lam, V))
    return sfft.fft(R, axis=-1) / Ny


def spectra_of(ctrl, Ny=None):
    """FFT-ordered amplitudes (S, U), shape (K, Ny), of a :class:`Control`."""
    Ny = Ny or fft_size(ctrl.basis.L)
    A = to_fft_order(ctrl.spectrum, Ny)
    return A[0], A[1]


def batch_spectra(basis, X, Ny=None):
    """FFT-ordered amplitudes (S, U), shape (n, K, Ny), for coefficient rows X (n, size)."""
    Ny = Ny or fft_size(basis.L)
    X = np.asarray(X, dtype=float)
    G = basis.synthesis_sparse                  # O(size): no dense (2, K, 2L+1, size) matrix
    A = np.asarray((G @ X.T).T).reshape((X.shape[0], 2, basis.K, 2 * basis.L + 1))
    A = to_fft_order(A, Ny)
    return A[:, 0], A[:, 1]


ROWS_CAP = 4096
"""Most rows :func:`evaluate_rows` evaluates at a time (the budget may ask for fewer).
Tuned: see docs/tuning.md."""

_VALUES = ("P2", "C2_mech", "C2_chem", "amplitude")


def row_bytes(basis, Ny=None) -> float:
    """Memory per coefficient row of :func:`batch_spectra` followed by :func:`evaluate_spectra`:
    17 complex (K, Ny) arrays measured (tracemalloc, L = 3..50, K = 1..4), 20 assumed, plus
    the row's amplitudes and its coefficients (real and complex copies)."""
    Ny = Ny or fft_size(basis.L)
    return 16.0 * (20 * basis.K * Ny + 2 * basis.K * (2 * basis.L + 1)) + 24.0 * basis.size


@single_threaded_blas
def evaluate_rows(basis, X, lam, cap=ROWS_CAP) -> dict:
    """P2, C2_mech, C2_chem and amplitude (arrays of shape (n,)) of the coefficient rows X
    (n, size), exact: :func:`evaluate_spectra` of :func:`batch_spectra` in chunks of rows,
    each within the memory budget beside the synthesis matrix (:func:`memory.rows_per_chunk`,
    at most ``cap`` rows).  The values do not depend on the chunk beyond round-off (the
    matrix product of :func:`batch_spectra` may sum in another order for another chunk).  One
    BLAS thread (:func:`gaitsearch.linalg.threads.single_threaded_blas`: its products are small)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    rows = memory.rows_per_chunk(
        f"the spectral evaluation of {basis.describe()}", row_bytes(basis),
        memory.synthesis_bytes(basis.size, basis.K, basis.L), cap)
    parts = []
    for i in range(0, len(X), rows):
        out = evaluate_spectra(*batch_spectra(basis, X[i:i + rows]), basis.omega, lam)
        parts.append({k: out[k] for k in _VALUES})
    if not parts:
        return {k: np.empty(0) for k in _VALUES}
    return {k: np.concatenate([p[k] for p in parts]) for k in _VALUES}
