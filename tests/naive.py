"""Slow, obvious references for the weak-actuation functionals, written from the paper's
equations in its own variables (w1, s1, u1; never z) and sharing no code or algebra with the
package.

Method (nothing here is Fourier in y, nor finite differences, nor in z):

* the controls are callables ``s1(t, y)``, ``u1(t, y)``; their time amplitudes come from an FFT
  of samples on ``Nt`` times (exact for trigonometric polynomials of degree < Nt/2);
* space is Chebyshev collocation on the segment [-1/2, 1/2] (a basis that is not periodic),
  the circle entering only through the boundary conditions ``W(-1/2) = W(1/2)``,
  ``W'(-1/2) = W'(1/2)``;
* eq. (21), ``d_t w1 - d_yy w1 + lam w1 = d_t s1 + lam (s1 + u1)``, is solved per time
  harmonic k as the dense collocation system
  ``(i k omega + lam) W - W'' = i k omega S + lam (S + U)``;
* every time average is a literal mean over the ``Nt`` sampled times of products of the real
  fields;
* eq. (23): ``C2_mech = int <d_y w1 d_y s1>``, ``C2_chem = int <u1 lam (s1 + u1 - w1)>``,
  where ``lam (s1 + u1 - w1) = d_t w1 - d_yy w1 - d_t s1`` is eq. (21) itself (as the
  paper uses it in eq. (40)); unlike ``lam (s1 + u1 - w1)`` formed from w1 it keeps its
  accuracy at lam = 1e12;
* eq. (28): ``amplitude = int <f1^2 + u1^2>``, ``f1 = -d_y s1``;
* eq. (26): ``R = <(d_y w1 + V1)(d_y w1 - d_y s1)>
  + (lam/2) <(s1 - w1)(2 u1 - 3 w1 + 3 s1)>`` formed literally, with
  ``lam (s1 - w1) = lam (s1 + u1 - w1) - lam u1``, and ``V1 = -d_y w1`` at the seam;
* eq. (27): ``-<w2>'' + lam <w2> = R`` solved densely with the periodic conditions (at
  lam = 0 with the gauge ``int <w2> = 0`` and a Lagrange multiplier that absorbs the
  solvability condition), and ``P2 = -d_y <w2>`` at y = 1/2;
* integrals over y by Clenshaw-Curtis quadrature on the same nodes.

Spectrally accurate for smooth periodic controls; the number of nodes is the caller's to
choose for the modes present.
"""
from __future__ import annotations

import numpy as np


def cheb(N):
    """Chebyshev points ``x_j = cos(pi j/N)`` on [-1, 1] and the differentiation matrix
    (Trefethen, Spectral Methods in MATLAB, program cheb)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    dX = X - X.T
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def clenshaw_curtis(N):
    """Clenshaw-Curtis weights on the Chebyshev points of :func:`cheb` (Trefethen, clencurt)."""
    theta = np.pi * np.arange(N + 1) / N
    w = np.zeros(N + 1)
    v = np.ones(N - 1)
    inner = np.arange(1, N)
    if N % 2 == 0:
        w[0] = w[N] = 1.0 / (N**2 - 1)
        for k in range(1, N // 2):
            v -= 2 * np.cos(2 * k * theta[inner]) / (4 * k**2 - 1)
        v -= np.cos(N * theta[inner]) / (N**2 - 1)
    else:
        w[0] = w[N] = 1.0 / N**2
        for k in range(1, (N - 1) // 2 + 1):
            v -= 2 * np.cos(2 * k * theta[inner]) / (4 * k**2 - 1)
    w[inner] = 2 * v / N
    return w


def _periodic_rows(A, b, D):
    """Replace the rows of the two end nodes by ``W(1/2) = W(-1/2)``, ``W'(1/2) = W'(-1/2)``,
    scaled like the other rows (at lam = 1e12 unscaled rows would make the system's condition
    number ~lam)."""
    A = A.copy()
    b = b.copy()
    scale = np.abs(A).max()
    A[0] = 0.0
    A[0, 0], A[0, -1] = scale, -scale
    A[-1] = (D[0] - D[-1]) * (scale / np.abs(D[0] - D[-1]).max())
    b[0] = b[-1] = 0.0
    return A, b


def functionals(s_fn, u_fn, omega, lam, K, N=64, Nt=None):
    """P2, C2_mech, C2_chem and amplitude of the controls ``s_fn(t, y)``, ``u_fn(t, y)``
    (numpy-vectorised, T-periodic with zero time mean, highest harmonic K) at turnover lam.

    Returns a dict with those four numbers and ``R`` (y, R(y)) on the Chebyshev nodes."""
    Nt = Nt or 4 * K + 4
    x, Dx = cheb(N)
    y = x / 2
    D = 2 * Dx                                  # d/dy
    D2 = D @ D
    wq = clenshaw_curtis(N) / 2                 # int over [-1/2, 1/2]
    T = 2 * np.pi / omega
    t = np.arange(Nt) * T / Nt
    s = s_fn(t[:, None], y[None, :]) * np.ones((Nt, N + 1))
    u = u_fn(t[:, None], y[None, :]) * np.ones((Nt, N + 1))
    Sk = np.fft.rfft(s, axis=0) / Nt            # real field = sum_k 2 Re(Sk e^{i k omega t})
    Uk = np.fft.rfft(u, axis=0) / Nt
    Wk = np.zeros_like(Sk)
    I = np.eye(N + 1)
    for k in range(1, K + 1):                   # eq. (21), harmonic k
        iO = 1j * k * omega
        A, b = _periodic_rows((iO + lam) * I - D2, iO * Sk[k] + lam * (Sk[k] + Uk[k]), D)
        Wk[k] = np.linalg.solve(A, b)
    ks = np.arange(Sk.shape[0])

    def real(A):                                # time amplitudes -> samples (Nt, N + 1)
        return np.fft.irfft(A, n=Nt, axis=0) * Nt

    w, wy, wyy = real(Wk), real(Wk @ D.T), real(Wk @ D2.T)
    sy = real(Sk @ D.T)
    wt = real(1j * omega * ks[:, None] * Wk)
    st = real(1j * omega * ks[:, None] * Sk)
    lam_excess = wt - wyy - st                  # lam (s1 + u1 - w1), eq. (21)
    V1 = -wy[:, 0:1]                            # -d_y w1 at the seam y = 1/2 (node 0)
    avg = lambda a: a.mean(axis=0)  # noqa: E731  (time average over the samples)
    out = dict(amplitude=wq @ avg(sy**2 + u**2),            # f1 = -d_y s1
               C2_mech=wq @ avg(wy * sy),
               C2_chem=wq @ avg(u * lam_excess))
    R = avg((wy + V1) * (wy - sy)) + 0.5 * avg((lam_excess - lam * u) * (2 * u - 3 * w + 3 * s))
    out["P2"] = _seam_slope(R, lam, D, D2, wq)
    out["R"] = (y, R)
    return out


def _seam_slope(R, lam, D, D2, wq):
    """-<w2>'(1/2) for -<w2>'' + lam <w2> = R on the circle (eq. (27)), by a dense solve."""
    n = R.size
    A, b = _periodic_rows(lam * np.eye(n) - D2, R.astype(float), D)
    if lam == 0:
        # bordered system: unknowns (W, c), -W'' + c = R inside, int W = 0
        A = np.block([[A, np.r_[0.0, np.ones(n - 2), 0.0][:, None]],
                      [wq[None, :], np.zeros((1, 1))]])
        b = np.r_[b, 0.0]
    W = np.linalg.solve(A, b)[:n]
    return -(D[0] @ W)
