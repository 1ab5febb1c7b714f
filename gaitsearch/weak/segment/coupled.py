"""The coupled controls in the segment spaces: one drive a for S and U (no new functionals).

The segment spaces of :mod:`gaitsearch.weak.segment.forms` parametrise a control of one
harmonic (Omega = k omega, kappa = i Omega + lam) by (W, U), W the first-order field of eq.
(21), with ``S = W - (W'' + lam U)/kappa``.  A coupled control (:mod:`gaitsearch.controls
.coupling`) has ``S = c A`` and ``U = g A`` with ``c = cos(phi)`` and ``g = sin(phi)/(1 + i Omega
tau)``; the ODE ``kappa W - W'' = i Omega S + lam (S + U) = beta A``, ``beta = c kappa + lam g``,
then gives the drive from W pointwise,

    A = (kappa W - W'') / beta,     U = g (kappa W - W'') / beta.

beta vanishes only for c = 0 at lam = 0 (there the chemistry does nothing); for lam > 0 the map
W -> A is a bijection of the periodic fields, so W alone parametrises the coupled controls.
For W a C^2 spline of degree p, ``kappa W - W''`` is a C^0 spline of degree p: U lies exactly in
the U space of the segment discretisation, and its coefficients are the least-squares fit
(exact to round-off) at the points of a Gauss rule.  The constraints on W:

* W, W' periodic and int W = 0 (int A = 0: the drive has zero spatial mean; then int U = 0
  and the W' periodicity make int W'' = 0 as well);
* for c != 0, S = c A must be continuous across the seam (f1 = -d_y s1 in L2), and with U = g A
  the independent seam condition ``W'' jump = -lam U jump`` becomes ``(c kappa / beta) W''
  jump = 0``: W'' periodic, so u1 does not jump;
* for c = 0 (chemistry only) that condition holds for every W: W'' and U jump freely, as in the
  chemistry-only problem;
* C^2 matching of the two halves at y = 0 (C^0 for U follows).

:func:`coupled_reduction` returns the (W, U) coefficient map of that space; the whitening, the
forms (:func:`gaitsearch.weak.segment.forms.forms_of_fields`, the one definition of the
functionals) and the controls are those of the independent segment spaces.  The coupled space
of a mesh and degree is a subspace of the independent one, so its optimum is at most the
independent optimum of that space.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["coupled_reduction", "EmptySpace", "FIT_RTOL"]


class EmptySpace(ValueError):
    """The coupled controls do nothing: phi = +-pi/2 at lam = 0 (C2 = 0 for every drive)."""


FIT_RTOL = 1e-9
"""Largest relative residual of the least-squares fit of U in its space (exact to round-off: a
larger one means the space does not hold ``kappa W - W''`` and the construction is wrong)."""


def coupled_reduction(D, lam, rule, *, coupling, Omega):
    """Complex (n, m) matrix T whose columns span the coupled controls of one harmonic in the
    (W, U) coefficients of the discretisation D (module docstring), columns scaled by their
    amplitude as :func:`gaitsearch.weak.segment.forms.reduction`; ``rule`` = (side, d, w) is a
    Gauss rule exact for the amplitude."""
    side, d, w = rule
    c, g = coupling.mechanical, coupling.transfer(Omega)
    kap = 1j * Omega + lam
    beta = c * kap + lam * g
    if beta == 0:
        raise EmptySpace("the drive does nothing at lam = 0 with phi = +-pi/2 (C2 = 0 for "
                         "every control)")
    BW = [D.W.design(side, d, nu).toarray() for nu in range(4)]
    BU = [D.U.design(side, d, nu).toarray() for nu in range(2)]
    target = (g / beta) * (kap * BW[0] - BW[2])               # U of each W basis function
    R, *_ = np.linalg.lstsq(BU[0], target, rcond=None)
    resid = np.linalg.norm(BU[0] @ R - target) / max(np.linalg.norm(target), 1e-300)
    if not resid <= FIT_RTOL:
        raise RuntimeError(f"U = g (kappa W - W'')/beta is not in the U space (relative "
                           f"residual {resid:.3g})")
    Sp = BW[1] - BW[3] / kap - (lam / kap) * (BU[1] @ R)      # S' and U of each W basis
    U = BU[0] @ R
    diag = (w @ (np.abs(Sp) ** 2 + np.abs(U) ** 2)) / 2
    scale = 1.0 / np.sqrt(np.maximum(diag, 1e-300))
    e0 = np.zeros(1)
    jump = lambda nu: (D.W.design([1], e0, nu) - D.W.design([-1], e0, nu)).toarray()[0]  # noqa
    rows = [jump(0), jump(1)] + ([jump(2)] if c != 0.0 else [])
    rows += [w @ BW[0], *D.W.middle_rows()]
    Cs = np.array(rows) * scale
    Cs /= np.linalg.norm(Cs, axis=1, keepdims=True)
    _, s, Vh = sla.svd(Cs, full_matrices=True)
    rank = int(np.sum(s > 1e-12 * s[0]))
    if rank != Cs.shape[0]:
        raise RuntimeError(f"coupled constraints are degenerate (rank {rank} of {Cs.shape[0]})")
    return np.vstack([np.eye(D.W.size), R]) @ (scale[:, None] * Vh[rank:].T)
