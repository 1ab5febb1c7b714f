"""The control spaces of the full-model optimiser, in the coordinates it works in.

A :class:`~gaitsearch.SegmentBasis` (the graded edge-resolving space: hundreds of coordinates,
whitened so that the amplitude <f1^2 + u1^2> of arXiv:2405.09302 eq. (28) is ``|x|^2``) or a
Fourier :class:`~gaitsearch.Basis` (its coefficients).  Either gives the control of x, the weak
forms ``P, C, A`` in x (P2, C2 and the amplitude: eqs. (23), (27), (28)), and the linear map
from the full model's gradient with respect to the control's own coefficients
(:func:`gaitsearch.full_model.periodic_adjoint.solution_gradient`) to x.
:func:`continuum_basis` is the SegmentBasis that contains the continuum optimum at a lambda.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.controls.symmetry import time_pairs
from gaitsearch.optimization.continuum import continuum_optimum
from gaitsearch.weak.forms import spectral_forms
from gaitsearch.weak.segment.basis import SegmentBasis, _assembled
from gaitsearch.weak.segment.forms import segment_spaces


class ControlSpace:
    """A control space in the coordinates the optimiser works in (module docstring).

    Attributes
    ----------
    basis : Basis or SegmentBasis
    lam : float
    P, C, A : ndarray (n, n)
        The weak forms of P2, C2 and the amplitude in the coordinates (``x @ P @ x`` is P2).
    """

    def __init__(self, basis, lam):
        self.basis, self.lam = basis, lam
        if isinstance(basis, SegmentBasis):
            F, Qs, self._disc = _assembled(basis, lam)
            # [Re c; Im c] of harmonic k = [[Re Q, -Im Q], [Im Q, Re Q]] [x_re; x_im]
            blocks, self._Qs = [], Qs
            n_coef = self._disc.n
            K, n = len(Qs), F.size
            T = np.zeros((2 * K * n_coef, n))
            start = 0
            for k, Q in enumerate(Qs):
                r = Q.shape[1]
                re, im = slice(k * n_coef, (k + 1) * n_coef), slice((K + k) * n_coef,
                                                                    (K + k + 1) * n_coef)
                T[re, start:start + r], T[re, start + r:start + 2 * r] = Q.real, -Q.imag
                T[im, start:start + r], T[im, start + r:start + 2 * r] = Q.imag, Q.real
                start += 2 * r
            self.T = T
        elif isinstance(basis, Basis):
            F = spectral_forms(basis, lam)
            self.T = None
        else:
            raise TypeError(f"basis must be a gaitsearch.Basis or SegmentBasis, got "
                            f"{type(basis).__name__}")
        self.P, self.A = np.asarray(F.P), np.asarray(F.A)
        self.C = np.asarray(F.C_mech) + np.asarray(F.C_chem)
        self.n = self.P.shape[0]

    @property
    def segment(self) -> bool:
        return self.T is not None

    def control(self, x):
        x = np.asarray(x, dtype=float)
        if self.segment:
            return self.basis.control(self.lam, x)
        return Control(self.basis, x.copy())

    def pullback(self, g):
        """A gradient with respect to the control's own coefficients, in the coordinates."""
        return g if self.T is None else self.T.T @ g

    def coordinates(self, ctrl):
        """The coordinates of a control (a SegmentControl is projected on the space in the
        amplitude inner product: exact for a control of the space); ``(x, residual)``, the
        residual the amplitude of what the projection leaves out."""
        if not self.segment:
            return np.array(ctrl.coeffs, dtype=float), 0.0
        spaces = segment_spaces(self._disc, self.lam, self.basis.omega, self.basis.K)
        parts = []
        for k, h in enumerate(spaces):
            side, d, _ = h.rule
            y = h.coordinates(ctrl.complex_fields(None, 1, side, d)[0][k],
                              ctrl.complex_fields(None, 0, side, d)[1][k])
            parts.append(np.r_[y.real, y.imag])
        x = np.concatenate(parts)
        total = ctrl.values()["amplitude"] if hasattr(ctrl, "values") else float(x @ x)
        return x, max(total - float(x @ self.A @ x), 0.0)

    def amplitude(self, x):
        return float(x @ self.A @ x)

    def phase_generator(self, x):
        """``d/dtau`` of the coordinates of the control shifted in time by tau, per unit of
        ``omega tau``: harmonic k's phasor turns at rate k (orthogonal to x)."""
        x = np.asarray(x, dtype=float)
        if self.segment:
            k, part = self.basis.phases(self.lam)
            g = np.empty_like(x)
            re, im = np.flatnonzero(part == 0), np.flatnonzero(part == 1)
            g[re], g[im] = -k[re] * x[im], k[im] * x[re]
            return g
        c, s_, k = time_pairs(self.basis)
        g = np.zeros_like(x)
        g[c], g[s_] = k * x[s_], -k * x[c]
        return g


def continuum_basis(lam, tol=1e-4, **kwargs) -> SegmentBasis:
    """The SegmentBasis whose space contains the continuum optimum at ``lam`` (its degree,
    on the default mesh; :func:`gaitsearch.continuum_optimum` with ``tol`` and kwargs)."""
    g = continuum_optimum(lam, tol=tol, **kwargs)
    return SegmentBasis(p=g.control.disc.p, K=g.control.K, omega=g.omega)
