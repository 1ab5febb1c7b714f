"""Exact spectral evaluation of the weak-actuation functionals (the reference solver).

For band-limited controls every step is exact up to round-off:

* eq. first_order, ``d_t w1 - d_yy w1 + lam w1 = d_t s1 + lam (s1 + u1)`` with periodic w1, is
  diagonal in the space-time Fourier modes.  It is solved for ``z = w1 - s1 - u1``,
  ``d_t z - d_yy z + lam z = -d_t u1 + d_yy (s1 + u1)``, whose amplitude is
  ``Z = -(q^2 S + (i Omega + q^2) U) / (i Omega + q^2 + lam)``: small when lam is large, so
  ``lam (s1 + u1 - w1) = -lam z`` is formed without cancellation (``lam Z`` uses ``lam/D``).
* the costs of eq. perf1 and the amplitude of eq. ineq_const are Parseval sums;
* the time average of eq. second_order_aver is exact on the complex time amplitudes
  (``<Re(A e^{i Omega t}) Re(B e^{i Omega t})> = Re(A conj B)/2``); in terms of z its right-hand
  side is ``R = <(d_y w1 + V1) d_y(z + u1)> + (lam/2) <(z + u1)(u1 + 3 z)>`` (using
  ``s1 - w1 = -(z + u1)`` and ``2u1 - 3w1 + 3s1 = -(u1 + 3z)``), products formed on a spatial grid
  of ``Ny > 4L`` points, which resolves them exactly (they hold modes up to 2L);
* the periodic screened Poisson problem ``-W'' + lam W = R`` is diagonal too, and
  ``P2 = -W'(1/2) = -sum_{m != 0} i q_m (-1)^m R_m / (q_m^2 + lam)`` (eq. perf_2).  The m = 0
  mode only shifts W and never enters P2; at lam = 0 it is the solvability condition
  (R_0 = 0, checked in the tests) and the gauge (mean of <w2> set to zero).

Arrays carry leading batch dimensions, so one call evaluates many controls of one basis.
"""
from __future__ import annotations

import numpy as np
import scipy.fft as sfft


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


def wavenumbers(Ny):
    """Integer spatial modes l in FFT order and their wavenumbers q = 2 pi l."""
    ls = np.rint(np.fft.fftfreq(Ny) * Ny)
    return ls, 2 * np.pi * ls


def first_order(S, U, omega, lam):
    """Periodic solution of eq. first_order, in Fourier amplitudes.

    S, U : complex (…, K, Ny), FFT order in y, row k-1 for harmonic k.
    Returns ``Z`` (amplitude of z = w1 - s1 - u1), ``lamZ`` (of lam z, formed without
    cancellation) and ``W`` (of w1; the l = 0, k = 0 gauge mode, free at lam = 0, is absent
    since the controls have zero time mean).
    """
    K, Ny = S.shape[-2:]
    Om = omega * np.arange(1, K + 1)[:, None]
    ls, q = wavenumbers(Ny)
    q2 = q**2
    D = 1j * Om + q2 + lam
    num = -(q2 * S + (1j * Om + q2) * U)
    Z = num / D
    lamZ = (lam / D) * num
    return Z, lamZ, Z + S + U


def seam_sign(Ny):
    ls, _ = wavenumbers(Ny)
    return np.where(ls % 2 == 0, 1.0, -1.0)


def evaluate_spectra(S, U, omega, lam):
    """All functionals for amplitudes S, U of shape (…, K, Ny) with ``Ny > 4L``.

    Returns a dict of arrays of shape (…): P2, C2_mech, C2_chem, amplitude, and the
    intermediate amplitudes ``V`` (…, K) of V1(t), ``W`` of w1 and ``Rhat`` of the right-hand
    side of eq. second_order_aver (FFT order, ``R(y) = sum Rhat_m e^{2 pi i m y}``).
    """
    Ny = S.shape[-1]
    ls, q = wavenumbers(Ny)
    q2 = q**2
    sgn = seam_sign(Ny)
    Z, lamZ, W = first_order(S, U, omega, lam)
    # eq. perf1 and eq. ineq_const by Parseval: <mean(a b)> = sum Re(A conj B) / 2
    C2_mech = 0.5 * np.sum(q2 * (W * S.conj()).real, axis=(-2, -1))
    C2_chem = -0.5 * np.sum((lamZ * U.conj()).real, axis=(-2, -1))
    amplitude = 0.5 * np.sum(q2 * np.abs(S) ** 2 + np.abs(U) ** 2, axis=(-2, -1))
    # V1(t) = -d_y w1 at the seam y = 1/2, where e^{i q/2} = (-1)^l
    V = -np.sum(1j * q * sgn * W, axis=-1)
    # fields on the grid y_j = j/Ny (any origin works for products)
    iq = 1j * q
    synth = lambda A: sfft.ifft(A, axis=-1) * Ny  # noqa: E731
    a = synth(iq * W) + V[..., None]          # d_y w1 + V1
    b = synth(iq * (Z + U))                   # d_y w1 - d_y s1 = d_y (z + u1)
    R = 0.5 * np.sum((a * b.conj()).real, axis=-2)
    if lam != 0:
        c_lam = synth(lamZ + lam * U)         # lam (z + u1) = lam (w1 - s1)
        d = synth(U + 3 * Z)                  # u1 + 3 z
        R = R + 0.25 * np.sum((c_lam * d.conj()).real, axis=-2)
    Rhat = sfft.fft(R, axis=-1) / Ny
    nonzero = ls != 0
    G = np.zeros(Ny, dtype=complex)
    G[nonzero] = -1j * q[nonzero] * sgn[nonzero] / (q2[nonzero] + lam)
    P2 = np.sum(G * Rhat, axis=-1).real
    return dict(P2=P2, C2_mech=C2_mech, C2_chem=C2_chem, amplitude=amplitude, V=V, W=W,
                Rhat=Rhat, Ny=Ny)


def spectra_of(ctrl, Ny=None):
    """FFT-ordered amplitudes (S, U), shape (K, Ny), of a :class:`Control`."""
    Ny = Ny or fft_size(ctrl.basis.L)
    A = to_fft_order(ctrl.spectrum, Ny)
    return A[0], A[1]


def batch_spectra(basis, X, Ny=None):
    """FFT-ordered amplitudes (S, U), shape (n, K, Ny), for coefficient rows X (n, size)."""
    Ny = Ny or fft_size(basis.L)
    X = np.asarray(X, dtype=float)
    G = basis.synthesis
    A = (X @ G.reshape(-1, G.shape[-1]).T).reshape((X.shape[0],) + G.shape[:-1])
    A = to_fft_order(A, Ny)
    return A[:, 0], A[:, 1]
