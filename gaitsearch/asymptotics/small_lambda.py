"""Slow turnover: ``P2*(lam) = 1/(4 pi) + a lam + O(lam^2)`` with ``a = -1/(8 pi^3)``.

Problem: maximise P2 (eq. (27)) at C2 = 1/2 (eq. (23)), amplitude <= 1 (eq. (28)),
K = 1, omega = 4 pi^2, no uniform chemical mode.  Write the quadratic forms of
:mod:`gaitsearch.weak.forms` as ``P(lam) = P0 + lam P1 + ...``, ``C(lam) = C0 + lam C1 + ...``;
A does not depend on lam.  In A-whitened coordinates (``|y|^2`` = amplitude):

1. **The lam = 0 problem is a boundary case, so the textbook envelope theorem does not apply.**
   At lam = 0, u1 drops out of eq. (21) (``W = i Omega S / (i Omega + q^2)``), so
   ``C2 = sum_l (q^2 |S|^2 / 2) Omega^2 / (Omega^2 + q^4)`` while the amplitude is
   ``sum (q^2 |S|^2 + |U|^2) / 2``: the largest C2 at unit amplitude is 1/2, reached only on the
   4-dimensional space E of l = 1, k = 1 mechanical modes (``Omega = q_1^2``).  C2 = 1/2 then
   forces y in the unit sphere of E (docs/paper-notes.md, note 9); the multipliers of the lam = 0
   optimum are not finite in general (see :mod:`gaitsearch.optimization.certified`).
2. **Degeneracy.** On E, ``P0`` has top eigenvalue ``1/(4 pi)`` on the 2-dimensional span O of
   the travelling waves ``sin(omega t - 2 pi y + phi)`` (a time shift and a space shift act
   alike on them, so "translation" gives nothing beyond the phase circle); the optimal set is
   the unit circle of O.
3. **Perturbation.** Let ``y = alpha e + eta`` with e a unit vector of E and ``eta`` orthogonal
   to E.  The cost reads ``alpha^2/2 + eta'C0 eta + lam y'C1 y + lam^2 ... = 1/2`` with
   ``eta'C0 eta <= (1/2 - g)|eta|^2`` (g > 0: the gap of C0 below 1/2) and ``alpha^2 <= 1 -
   |eta|^2``.  Two facts, both checked on the exact forms (:func:`expansion_checks`):

   * ``C1`` vanishes on E (the mechanical cost of an l = 1 mode changes like
     ``Re(q^2/D^2)`` with ``D = Omega(1 + i)``, which is 0), so the cost leaves 1/2 only at
     O(lam^2) along E and ``|eta| = O(lam)``;
   * ``P0`` maps E into E (no coupling ``e'P0 eta``; measured: the A-orthogonal part of
     ``A^-1 P0 E`` is below 1e-17 for every L tested, 1 to 8), so the gain ``2 alpha e'P0 eta``
     that a coupled eta would bring (of order lam^(1/2) if C1|E were non-zero, lam otherwise)
     is absent.

   Hence ``P2*(lam) = max_{e in O} (e'P0 e + lam e'P1 e) + O(lam^2)``: the slope is the largest
   eigenvalue of the derivative form ``P1 = dP/dlam`` restricted to the lam = 0 optimal set O (the
   Lagrangian's derivative ``P1 - mu C1`` equals ``P1`` there since ``C1|E = 0``).  By the time
   shift symmetry ``P1|O`` is a multiple of the identity, so ``a = e'P1 e`` for any travelling
   wave e: the lam-derivative of the P2 of the *fixed* lam = 0 optimum.
4. **Closed form.** For ``s1 = Re(A e^{i(Omega t - 2 pi y)})``, ``A^2 = 1/(2 pi^2)`` (amplitude 1),
   ``u1 = 0``, the exact spectral solution (:mod:`gaitsearch.weak.spectral.solver`) has one mode:
   ``D = i Omega + p + lam`` (p = 4 pi^2), ``Z = -p A/D``, ``W = A (i Omega + lam)/D``,
   ``V1 = -2 pi i W``; the right-hand side of eq. (26) is
   ``R = 2 pi^2 Re(W conj(Z) (1 + e^{2 pi i y})) + const`` and eq. (27) gives
   ``P2 = -4 pi^3 Im(W conj Z) / (p + lam)``, i.e.

       P2_TW(lam) = 8 pi^3 Omega / ((p + lam) ((p + lam)^2 + Omega^2)).

   At Omega = p: ``P2_TW(0) = 1/(4 pi)`` and ``d ln P2_TW / d lam = -1/p - 2p/(2 p^2) = -2/p``,
   so ``a = -(1/(4 pi)) (2 / (4 pi^2)) = -1/(8 pi^3) = -0.00403139...``.

The slope does not depend on the basis size L (every basis contains E, and the argument above
holds in each), so the Fourier sequence's slow 1/L convergence at fixed lam sits in the
O(lam^2) terms: finite differences of certified optima agree with ``a`` to about 1e-10 for
every L from 1 up (:func:`slope_from_optima`).
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.optimization.certified import optimize
from gaitsearch.weak.forms import quadratic_forms

__all__ = ["SLOPE", "travelling_wave_P2", "derivative_form", "slope_on_optimal_set",
           "expansion_checks", "slope_from_optima"]

SLOPE = -1.0 / (8.0 * math.pi**3)
"""a in ``P2*(lam) = 1/(4 pi) + a lam + O(lam^2)`` (K = 1, omega = 4 pi^2, C2 = 1/2,
amplitude 1)."""


def travelling_wave_P2(lam, omega=OMEGA_PAPER):
    """Exact P2 of the unit-amplitude l = 1 travelling wave (step 4 of the module docstring):
    ``8 pi^3 omega / ((4 pi^2 + lam) ((4 pi^2 + lam)^2 + omega^2))``."""
    lam = np.asarray(lam, dtype=float)
    p = 4.0 * math.pi**2
    return 8.0 * math.pi**3 * omega / ((p + lam) * ((p + lam) ** 2 + omega**2))


def _fornberg_first_derivative(nodes):
    """Weights w with ``f'(0) ~ sum w_j f(nodes_j)`` (exact for polynomials of degree < len)."""
    n = len(nodes)
    V = np.vander(np.asarray(nodes, dtype=float), n, increasing=True).T
    rhs = np.zeros(n)
    rhs[1] = 1.0
    return np.linalg.solve(V, rhs)


def derivative_form(basis: Basis, which="P", h=0.05, order=8):
    """``d/dlam`` of the exact form ``which`` ("P" or "C") at lam = 0.

    The exact spectral forms are analytic in lam (their singularities are at lam = -(i Omega +
    q^2) and lam = -q^2, at distance >= 4 pi^2 from 0), so a one-sided polynomial derivative on
    the nodes ``0, h, ..., order h`` converges like ``(h / 4 pi^2)^order``; with the defaults the
    truncation is far below round-off (checked by halving h in the tests).
    """
    nodes = h * np.arange(order + 1)
    w = _fornberg_first_derivative(nodes)
    out = 0.0
    for wj, lam in zip(w, nodes):
        F = quadratic_forms(basis, float(lam))
        out = out + wj * (F.P if which == "P" else F.C)
    return out


def _lam0_spaces(basis: Basis):
    """A-orthonormal bases of E (top eigenspace of C0 w.r.t. A) and of the optimal set O
    (top eigenspace of P0 on E), with the eigenvalues that define them."""
    F = quadratic_forms(basis, 0.0)
    wC, VC = sla.eigh(F.C, F.A)
    E = VC[:, wC > wC[-1] - 1e-9]
    wP, VP = np.linalg.eigh(E.T @ F.P @ E)
    O = E @ VP[:, wP > wP[-1] - 1e-9]
    return F, E, O, wC[-1], wP[-1]


def expansion_checks(basis: Basis):
    """The facts step 3 of the module docstring rests on, measured on the exact forms.

    Returns a dict: ``cost_max`` (largest C2 at unit amplitude at lam = 0, 1/2), ``dim_E`` (4),
    ``P0_top`` (1/(4 pi)), ``dim_O`` (2), ``P0_leak`` (largest entry of the A-orthogonal
    complement of P0 E: 0 when E is invariant), ``C1_on_E`` (largest |entry| of E'C1E: 0).
    """
    F, E, O, cmax, ptop = _lam0_spaces(basis)
    Ainv_PE = np.linalg.solve(F.A, F.P @ E)
    leak = Ainv_PE - E @ (E.T @ F.P @ E)        # E is A-orthonormal: projector E E'A
    C1 = derivative_form(basis, "C")
    return dict(cost_max=float(cmax), dim_E=E.shape[1], P0_top=float(ptop), dim_O=O.shape[1],
                P0_leak=float(np.abs(leak).max()), C1_on_E=float(np.abs(E.T @ C1 @ E).max()))


def slope_on_optimal_set(basis: Basis | None = None, h=0.05, order=8):
    """a as the largest eigenvalue of ``P1 = dP/dlam`` on the lam = 0 optimal set (step 3).

    Returns ``(a, eigenvalues of P1 on O)``; by the time-shift symmetry the eigenvalues are
    equal.  Computed from the exact spectral forms of ``basis`` (default ``Basis(L=4)``).
    """
    basis = basis or Basis(L=4)
    _, _, O, _, _ = _lam0_spaces(basis)
    P1 = derivative_form(basis, "P", h=h, order=order)
    ev = np.linalg.eigvalsh(O.T @ P1 @ O)
    return float(ev[-1]), ev


def slope_from_optima(L, lams=(1e-4, 1e-3, 1e-2)):
    """Finite-difference slopes ``(P2*(lam) - 1/(4 pi)) / lam`` of certified Fourier optima.

    Returns ``(slopes, extrapolated)``: one slope per lam and the Richardson value from the two
    smallest lams (the slope is ``a + O(lam)``).
    """
    base = 1.0 / (4.0 * math.pi)
    slopes = np.array([(optimize(Basis(L=L), lam).P2 - base) / lam for lam in lams])
    l0, l1 = lams[0], lams[1]
    extrapolated = (slopes[0] * l1 - slopes[1] * l0) / (l1 - l0)
    return slopes, float(extrapolated)
