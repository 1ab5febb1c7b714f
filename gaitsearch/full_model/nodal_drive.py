"""The control data of the full model: ``eps s1'`` and ``eps u1`` at the element points.

The model (eq. (1) of :mod:`gaitsearch.full_model`) sees a control only through the drift
``d_y s`` in the flux and the chemical control u in the reaction.  Per time harmonic k
(``s1 = Re sum_k S_k(y) e^{i k omega t}``, likewise u1) their complex amplitudes are taken at
every element's own points, so that an element's end carries the element's own values where
the control is not smooth there:

* a :class:`~gaitsearch.controls.control.Control` (Fourier modes l = -L..L) is synthesised
  exactly, ``S_k' = sum_l 2 pi i l A_kl e^{2 pi i l y}``;
* a :class:`~gaitsearch.weak.segment.control.SegmentControl` (the continuum optimum
  ``gs.continuum_optimum(lam).control``: piecewise polynomials on a mesh graded towards the
  edges, S' jumping at every knot and u1 at the seam) by its own spline evaluation
  (:meth:`~gaitsearch.weak.segment.control.SegmentControl.complex_fields`) at the points' side
  and distance to the edge, each element's end points moved one unit in the last place into
  the element, so that the spline evaluates the piece of that element.

The model is driven by exactly the control whose P2 the weak theory gives (no projection).
"""
from __future__ import annotations

import numpy as np

from gaitsearch.controls.control import Control
from gaitsearch.full_model.elements import ElementMesh
from gaitsearch.weak.segment.control import SegmentControl


def check_control(ctrl):
    """A Control or a SegmentControl (TypeError otherwise)."""
    if not isinstance(ctrl, (Control, SegmentControl)):
        raise TypeError("ctrl must be a gaitsearch.Control or SegmentControl, got "
                        f"{type(ctrl).__name__}")
    return ctrl


def harmonics(ctrl) -> int:
    """K, the number of time harmonics of the control."""
    return ctrl.basis.K if isinstance(ctrl, Control) else ctrl.K


def fourier_modes(ctrl):
    """L, the highest spatial Fourier mode of a Control; None for a SegmentControl."""
    return ctrl.basis.L if isinstance(ctrl, Control) else None


def negated(ctrl):
    """The control ``(-s1, -u1)`` (what ``<V>(-eps)`` is driven by)."""
    if isinstance(ctrl, Control):
        return ctrl.scaled(-1.0)
    return SegmentControl(ctrl.disc, ctrl.lam, ctrl.omega, -ctrl.coefs)


def _segment_points(mesh: ElementMesh):
    """``(side, d)`` of every element point (flat), the ends moved into their element."""
    lo = np.minimum(mesh.d_start, mesh.d_end)[:, None]
    hi = np.maximum(mesh.d_start, mesh.d_end)[:, None]
    d = np.clip(mesh.node_dist, np.nextafter(lo, np.inf), np.nextafter(hi, -np.inf))
    return mesh.node_side.ravel(), d.ravel()


def node_harmonics(ctrl, mesh: ElementMesh):
    """``(Sp, U)``, complex (K, E, p + 1): per harmonic the amplitudes of s1' and u1 at every
    element's points (module docstring)."""
    if isinstance(ctrl, Control):
        L = ctrl.basis.L
        ls = np.arange(-L, L + 1)
        y = mesh.node_side * (0.5 - mesh.node_dist)
        e = np.exp(2j * np.pi * ls[:, None, None] * y[None])                  # (2L+1, E, p+1)
        A = ctrl.spectrum
        return (np.einsum("kl,lej->kej", A[0] * (2j * np.pi * ls), e),
                np.einsum("kl,lej->kej", A[1], e))
    side, d = _segment_points(mesh)
    S1 = ctrl.complex_fields(None, 1, side, d)[0]
    U0 = ctrl.complex_fields(None, 0, side, d)[1]
    shape = (S1.shape[0],) + mesh.node_dist.shape
    return S1.reshape(shape), U0.reshape(shape)


def segment_synthesis(ctrl: SegmentControl, mesh: ElementMesh):
    """The linear maps from a SegmentControl's spline coefficients to its data at the element
    points: per harmonic k the complex matrices ``(Ms_k, Mu_k)``, shape (E (p + 1), n), with
    ``Sp[k].ravel() = Ms_k @ coefs[k]`` and ``U[k].ravel() = Mu_k @ coefs[k]``
    (:func:`node_harmonics`).

    They are the design matrices of the control's own fields (as :meth:`~gaitsearch.weak.
    segment.control.SegmentControl.complex_fields` evaluates them): ``S = W - (W^(2) + lam_c U)
    / kappa_k`` with the control's lambda ``lam_c`` and ``kappa_k = i k omega + lam_c``, so
    ``S^(1) = W^(1) - (W^(3) + lam_c U^(1)) / kappa_k``, and U itself."""
    D = ctrl.disc
    side, d = _segment_points(mesh)
    BW1, BW3 = (D.W.design(side, d, nu).toarray() for nu in (1, 3))
    BU0, BU1 = (D.U.design(side, d, nu).toarray() for nu in (0, 1))
    Mu = np.hstack([np.zeros_like(BW1), BU0])
    Ms = []
    for k in range(ctrl.K):
        kap = 1j * (k + 1) * ctrl.omega + ctrl.lam
        Ms.append(np.hstack([BW1 - BW3 / kap, -ctrl.lam * BU1 / kap]))
    return Ms, [Mu] * ctrl.K


def sampled(amplitudes, omega, Nt, eps=1.0, rate=False):
    """The real field ``eps Re sum_k A_k e^{i k omega t_n}`` (or its time derivative) at
    ``t_n = n T / Nt``, shape (Nt, ...) for amplitudes (K, ...)."""
    K = amplitudes.shape[0]
    k = np.arange(1, K + 1)
    t = np.arange(Nt) * (2 * np.pi / omega) / Nt
    et = np.exp(1j * omega * np.outer(t, k))
    if rate:
        et = et * (1j * omega * k)[None, :]
    return eps * np.real(np.tensordot(et, amplitudes, axes=(1, 0)))
