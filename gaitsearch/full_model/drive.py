"""The control data of the full model: the first-order fields (s1, u1) sampled on the cells.

The kernels see a control only as its time harmonics on the grid (:mod:`~gaitsearch.full_model
.kernels`): per harmonic k the complex amplitudes of ``eps s1`` and ``eps u1`` at the cell
centres (``s1 = Re sum_k S_k(y) e^{i k omega t}``).  Two kinds of control give them:

* a :class:`~gaitsearch.controls.control.Control` (Fourier modes l = -L..L): synthesised
  exactly at the centres;
* a :class:`~gaitsearch.weak.segment.control.SegmentControl` (piecewise polynomials graded
  towards the edges, e.g. the continuum optimum ``gs.continuum_optimum(lam).control``): its own
  fields (:meth:`~gaitsearch.weak.segment.control.SegmentControl.complex_fields`) at the
  centres, given by their side and distance to the edge (:attr:`CellGrid.side`,
  :attr:`CellGrid.dist`), which keeps full relative precision in cells of width 1e-6 next to
  the seam.  u1 may jump across the seam (the continuum optimum's does): the cells on either
  side take their own side's values.

The drift enters the kernels as the face differences of ``eps s1`` (:func:`face_harmonics`).  On
the seam face their centred difference is V (eq. (2) of :mod:`gaitsearch.full_model`,
``V = -(w_0 - w_{N-1}) / dc``), which is second order only where w'' is continuous across the
seam.  Where u1 jumps there, so does w'': on both sides ``d_y w + V = 0`` and q = log r, d_t q
are continuous, so eq. (1) in q (docs/paper-notes.md, note 7) gives

    w''(-1/2) - w''(1/2) = -lam (u(-1/2) - u(1/2)) / r_seam,

and with the centres at distance a = h_0 / 2 on both sides ``w_0 - w_{N-1} = d_y w dc + (w''(-1/2)
- w''(1/2)) a**2 / 2 + O(a**3)``: a first-order error in a, unless subtracted.  The seam-face
difference is therefore ``eps (s1_0 - s1_{N-1}) + lam eps (u1(-1/2) - u1(1/2)) a**2 / 2``
(``r_seam = 1``: the rest is ``O(eps a**2)``, second order), which makes V second order again.

Either way the fields are the control's own, so the full model is driven by exactly the control
whose P2 the weak theory gives (no projection).
"""
from __future__ import annotations

import numpy as np

from gaitsearch.controls.control import Control
from gaitsearch.full_model.grid import CellGrid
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


def cell_harmonics(ctrl, grid: CellGrid, eps):
    """``(Ps, Pu)``, shape (K, Ny): per harmonic the complex amplitudes of ``eps s1`` and ``eps
    u1`` at the cell centres (module docstring)."""
    if isinstance(ctrl, Control):
        L = ctrl.basis.L
        ey = np.exp(2j * np.pi * np.outer(np.arange(-L, L + 1), grid.y))
        return tuple(eps * (ctrl.spectrum[f] @ ey) for f in range(2))
    S, U = ctrl.complex_fields(None, 0, grid.side, grid.dist)
    return eps * S, eps * U


_SYNTHESIS = {}


def segment_synthesis(ctrl: SegmentControl, grid: CellGrid, lam):
    """The linear maps from a SegmentControl's spline coefficients to its cell data: per
    harmonic k the complex matrices ``(Ms_k, Mu_k)``, shape (Ny, n), with
    ``Pds[k] = eps Ms_k @ coefs[k]`` (:func:`face_harmonics` of :func:`cell_harmonics`, the
    seam correction included) and ``Pu[k] = eps Mu_k @ coefs[k]``.

    They are the design matrices of the control's own fields at the centres (side and
    distance to the edge, as :meth:`~gaitsearch.weak.segment.control.SegmentControl.
    complex_fields` evaluates them): ``S = W - (W'' + lam_c U) / kappa_k`` with the control's
    lambda ``lam_c``, U itself; the gradient of a functional of the cell data with respect to
    the coefficients is their transpose (:func:`gaitsearch.full_model.adjoint.
    coefficient_gradient`).  The last one is kept (an optimiser asks for it at every gradient
    on one grid and one space)."""
    key = (id(ctrl.disc), ctrl.lam, ctrl.omega, ctrl.K, id(grid), float(lam))
    hit = _SYNTHESIS.get(key)
    if hit is not None and hit[0] is ctrl.disc and hit[1] is grid:
        return hit[2]
    D = ctrl.disc
    side, d = grid.side, grid.dist
    BW0, BW2 = (D.W.design(side, d, nu).toarray() for nu in (0, 2))
    BU = D.U.design(side, d, 0).toarray()
    edges = D.U.design([-1.0, 1.0], [0.0, 0.0], 0).toarray()
    a = 0.5 * grid.hc[0]
    Ms, Mu = [], []
    for k in range(ctrl.K):
        kap = 1j * (k + 1) * ctrl.omega + ctrl.lam
        S = np.hstack([BW0 - BW2 / kap, -ctrl.lam * BU / kap])
        U = np.hstack([np.zeros_like(BW0), BU])
        dS = np.roll(S, -1, axis=0) - S
        if lam:
            jump = np.r_[np.zeros(D.W.size), edges[0] - edges[1]]
            dS[-1] += lam * jump * a * a / 2
        Ms.append(dS)
        Mu.append(U)
    _SYNTHESIS.clear()
    _SYNTHESIS[key] = (ctrl.disc, grid, (Ms, Mu))
    return Ms, Mu


def face_harmonics(ctrl, grid: CellGrid, eps, lam, Ps):
    """Per harmonic the face differences of ``eps s1``, ``Pds[:, k] = Ps[:, k+1] - Ps[:, k]``,
    the seam face k = N-1 corrected for the jump of u1 there (module docstring)."""
    Pds = np.roll(Ps, -1, axis=-1) - Ps
    if isinstance(ctrl, SegmentControl) and lam:
        a = 0.5 * grid.hc[0]
        if abs(grid.hc[-1] - grid.hc[0]) > 1e-12 * grid.hc[0]:
            raise ValueError("the seam cells must have equal widths (a symmetric grid)")
        jump = ctrl.complex_fields(None, 0, [-1.0, 1.0], [0.0, 0.0])[1] @ np.array([1.0, -1.0])
        Pds[:, -1] += lam * eps * jump * a * a / 2
    return Pds
