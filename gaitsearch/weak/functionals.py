"""The weak-actuation functionals, defined once for every discretisation.

Every route (the exact spectral solver, the finite-difference grid, its tolerance mode and
batches, the quadratic forms, an edge-resolving discretisation) supplies only its
discretisation: the first-order solve, derivatives and quadrature.  The combinations of
first-order fields that make the costs (eq. (23)), the amplitude (eq. (28)), the
right-hand side of the time-averaged second-order problem (eq. (26)) and the
performance (eq. (27)) are written here and nowhere else.

Fields
------
A field is given by its complex time amplitudes: the real field is
``a(t, y) = sum_k Re(A_k(y) e^{i k omega t})``, with the harmonic k on axis -2 and the spatial
points y on axis -1 (any leading axes are batch axes).  The time average of the product of
two real fields is (eq.: ``<Re(A e^{i Omega t}) Re(B e^{i Omega t})> = Re(A conj B)/2``, and
distinct harmonics average to zero)

    pair(A, B) = sum_k Re(A_k conj B_k) / 2,   shape (..., Ny).

A route whose own time samples make a different weight exact (the Nyquist frequency of a
discrete Fourier transform) scales its amplitudes so that :func:`pair` is that exact mean.

Every density takes an optional ``pair`` argument, so a route may substitute its own
bilinear operation: e.g. a Gram matrix over basis vectors with quadrature weights
(``pair(X, Y)[i, j] = sum_{k, m} w_m Re(X_ikm conj Y_jkm) / 2``) turns a density into the
matrix of its quadratic form.  Densities are linear in ``pair``, so any such substitution
commutes with them.

Variables
---------
The paper's first-order unknowns are w1 (eq. (21)), the controls s1 and u1 (the
active stress is f1 = -d_y s1) and the edge velocity V1 = -d_y w1 at the seam
(eq. (22)).  The functionals are written in ``z = w1 - s1 - u1``, which stays small
when lam is large (so that ``lam (s1 + u1 - w1) = -lam z`` is formed without cancellation);
the identities used are

    s1 - w1 = -(z + u1),          2 u1 - 3 w1 + 3 s1 = -(u1 + 3 z),
    d_y w1 - d_y s1 = d_y (z + u1).

Arguments named ``dX`` are spatial derivatives d_y of field X, ``lamZ`` and ``lamU`` are
``lam Z`` and ``lam U`` (passed formed, so a route can form ``lam Z`` without cancellation),
``V1`` has shape (..., K, 1) (a function of t only).

Densities (integrate over y in [-1/2, 1/2] with the route's quadrature)
--------------------------------------------------------------------------
* amplitude (eq. (28)): ``<f1^2 + u1^2> = pair(dS, dS) + pair(U, U)``;
* mechanical cost (eq. (23)): ``<d_y w1 d_y s1> = pair(dW, dS)``;
* chemical cost (eq. (23)): ``lam <u1 (s1 + u1 - w1)> = -pair(lam Z, U)``;
* second-order right-hand side (eq. (26), time-averaged): the paper writes
  ``R = <(d_y w1 + V1)(d_y w1 - d_y s1)> + (lam/2) <(s1 - w1)(2 u1 - 3 w1 + 3 s1)>``; with the
  identities above (the two minus signs cancel in the second product) it is

      R = <(d_y w1 + V1) d_y (z + u1)> + (lam/2) <(z + u1)(u1 + 3 z)>
        = pair(dW + V1, dZ + dU) + (1/2) pair(lamZ + lamU, U + 3 Z),

  split into :func:`transport_rhs` (the first term) and :func:`turnover_rhs` (the second),
  because a staggered discretisation forms them at different points.
* performance (eq. (27)): ``P2 = -d_y <w2>`` at the seam, with ``-<w2>'' + lam <w2> = R``
  on the circle.  By Green's identity ``P2 = int H R dy`` with the seam weight ``H`` of
  :func:`seam_weight` (see there), so no second-order solve is needed.
"""
from __future__ import annotations

import numpy as np

__all__ = ["pair", "points", "gram", "amplitude_density", "mech_cost_density", "chem_cost_density",
           "transport_rhs", "turnover_rhs", "second_order_rhs", "seam_weight"]


def pair(a, b):
    """Time average of the product of two real fields given by their amplitudes:
    ``sum_k Re(a_k conj b_k) / 2`` over the harmonic axis -2."""
    return 0.5 * np.real(a * np.conj(b)).sum(axis=-2)


def points(weights=None):
    """:func:`pair` integrated over the points (axis -1) with ``weights`` (None: summed, as
    Parseval's rule does for Fourier amplitudes): the value of a density, shape (...)."""
    if weights is None:
        return lambda a, b: pair(a, b).sum(axis=-1)
    return lambda a, b: pair(a, b) @ weights


def gram(weights=None):
    """The matrix version of :func:`points` over a batch of basis vectors (axis 0, n of them):
    ``M[i, j] = sum_{k, m} w_m Re(a_ikm conj b_jkm) / 2``, so that a density evaluated with it
    is the (not yet symmetrised) matrix of its quadratic form, ``x' M x``."""
    def pair_matrix(a, b):
        n = max(a.shape[0], b.shape[0])
        shape = np.broadcast_shapes(a.shape, b.shape)
        a = np.broadcast_to(a, shape).reshape(n, -1)
        b = np.broadcast_to(b, shape).reshape(n, -1)
        if weights is not None:
            a = a * np.broadcast_to(weights, shape[1:]).ravel()
        return 0.5 * (a @ b.conj().T).real
    return pair_matrix


def amplitude_density(dS, U, pair=pair):
    """``<f1^2 + u1^2>`` at each point (eq. (28); f1 = -d_y s1)."""
    return pair(dS, dS) + pair(U, U)


def mech_cost_density(dW, dS, pair=pair):
    """``<d_y w1 d_y s1>`` at each point (eq. (23))."""
    return pair(dW, dS)


def chem_cost_density(lamZ, U, pair=pair):
    """``lam <u1 (s1 + u1 - w1)> = -lam <z u1>`` at each point (eq. (23))."""
    return -pair(lamZ, U)


def transport_rhs(dW, V1, dZ, dU, pair=pair):
    """First term of eq. (26): ``<(d_y w1 + V1) d_y (z + u1)>``."""
    return pair(dW + V1, dZ + dU)


def turnover_rhs(lamZ, lamU, Z, U, pair=pair):
    """Second term of eq. (26): ``(lam/2) <(z + u1)(u1 + 3 z)>``."""
    return 0.5 * pair(lamZ + lamU, U + 3 * Z)


def second_order_rhs(dW, V1, dZ, dU, lamZ, lamU, Z, U, pair=pair):
    """The time-averaged right-hand side R of eq. (26), both terms at the same
    points (see the module docstring for the derivation in z)."""
    return transport_rhs(dW, V1, dZ, dU, pair) + turnover_rhs(lamZ, lamU, Z, U, pair)


def seam_weight(y, lam):
    """The weight H with ``P2 = int_{-1/2}^{1/2} H(y) R(y) dy`` (eq. (27)).

    ``H(y) = sinh(sqrt(lam) y) / (2 sinh(sqrt(lam)/2))`` (``H = y`` at lam = 0) solves
    ``-H'' + lam H = 0`` inside the segment with ``H(1/2) - H(-1/2) = 1`` and
    ``H'(1/2) = H'(-1/2)``.  For the periodic W = <w2> with ``-W'' + lam W = R``, Green's
    identity gives

        int H R = [-H W' + H' W]_{-1/2}^{1/2} = -W'(1/2) (H(1/2) - H(-1/2)) = -W'(1/2) = P2,

    (W, W' periodic).  At lam = 0 the solvability condition ``int R = 0`` makes the gauge of W
    irrelevant.  Evaluated without overflow or cancellation for lam up to 1e12 and beyond as
    ``sign(y) e^{s(|y| - 1/2)} (1 - e^{-2 s |y|}) / (2 (1 - e^{-s}))``, ``s = sqrt(lam)``
    (H is then concentrated within ~lam**-0.5 of the edges).
    """
    y = np.asarray(y, dtype=float)
    lam = float(lam)
    if not lam >= 0:
        raise ValueError(f"lam must be >= 0, got {lam!r}")
    if lam == 0:
        return y.copy()
    s = np.sqrt(lam)
    a = np.abs(y)
    return np.sign(y) * np.exp(s * (a - 0.5)) * np.expm1(-2 * s * a) / (2 * np.expm1(-s))
