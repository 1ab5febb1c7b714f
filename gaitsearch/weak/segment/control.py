"""Controls of the segment discretisation: piecewise polynomials, free to jump across the seam.

A :class:`SegmentControl` is a control of :mod:`gaitsearch.weak.segment.forms`: per harmonic k
the complex spline coefficients of (W, U) (W the first-order field, a C^2 spline, U the chemical
control, a C^0 spline free at the edges) on a graded mesh, at the lambda it was built for; the
active-stress potential is ``S = W - (W'' + lam U)/kappa`` (eq. (21)).  It is written
``s1 = Re sum_k S_k(y) e^{i k omega t}``, likewise u1.  Its functionals at that lambda are exact
(:meth:`values`); at another lambda W is re-fitted to the same (S, U) (:meth:`at_lambda`,
:meth:`fit`).  Projection to Fourier mode tables (:meth:`to_control`) and from them
(:meth:`from_control`), sampled fields (:meth:`sample`) and a small JSON file of its own
(:meth:`save`, :meth:`load`).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control, grid
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from gaitsearch.weak.segment.forms import SegmentDiscretisation, default_mesh, forms_of_fields, _rule
from gaitsearch.weak.segment.splines import half_rule, to_side_distance

FORMAT = "gaitsearch-segment"


class SegmentControl:
    """(W, U) spline coefficients, shape (K, n), of a segment discretisation at one lambda."""

    def __init__(self, disc: SegmentDiscretisation, lam, omega, coefs):
        c = np.array(coefs, dtype=complex)
        if c.ndim != 2 or c.shape[1] != disc.n:
            raise ValueError(f"coefs must have shape (K, {disc.n}), got {c.shape}")
        if not np.all(np.isfinite(c)):
            raise ValueError("coefs contain NaN or infinite values")
        c.setflags(write=False)
        self.disc, self.lam, self.omega, self.coefs = disc, float(lam), float(omega), c
        self.fit_residual = 0.0          # set by from_control: amplitude of the fit's error

    @property
    def K(self) -> int:
        return self.coefs.shape[0]

    @property
    def period(self) -> float:
        return 2 * math.pi / self.omega

    def __repr__(self):
        return (f"SegmentControl(p={self.disc.p}, {len(self.disc.nodes) - 1} elements, "
                f"K={self.K}, lam={self.lam:g})")

    # --- fields ---------------------------------------------------------------------------
    def _parts(self, k):
        D = self.disc
        return self.coefs[k, :D.W.size], self.coefs[k, D.W.size:]

    def complex_fields(self, y, nu=0, side=None, d=None):
        """Complex amplitudes ``(S^(nu), U^(nu))`` per harmonic at points y, shape (K, len(y));
        nu = 0 or 1.  Near an edge pass ``y=None`` and the distance ``d`` to the edge with
        ``side`` (+1: y = 1/2 - d, -1: y = -1/2 + d), which keeps full precision."""
        if y is not None:
            side, d = to_side_distance(np.atleast_1d(y))
        side, d = np.broadcast_arrays(np.asarray(side, dtype=float), np.atleast_1d(d))
        D, lam = self.disc, self.lam
        S, U = [], []
        for k in range(self.K):
            kap = 1j * (k + 1) * self.omega + lam
            cw, cu = self._parts(k)
            Wn = D.W.evaluate(cw, side, d, nu)
            W2 = D.W.evaluate(cw, side, d, nu + 2)
            Un = D.U.evaluate(cu, side, d, nu)
            S.append(Wn - (W2 + lam * Un) / kap)
            U.append(Un)
        return np.array(S), np.array(U)

    def first_order_fields(self, y=None, nu=0, side=None, d=None):
        """Complex amplitudes of ``w1^(nu)``, the first-order field of eq. (21) (a C^2 spline),
        per harmonic at points y, shape (K, len(y)); arguments as :meth:`complex_fields`.
        ``V1 = -d_y w1`` at the seam: ``-first_order_fields(None, 1, [1.0], [0.0])``."""
        if y is not None:
            side, d = to_side_distance(np.atleast_1d(y))
        side, d = np.broadcast_arrays(np.asarray(side, dtype=float), np.atleast_1d(d))
        return np.array([self.disc.W.evaluate(self._parts(k)[0], side, d, nu)
                         for k in range(self.K)])

    def fields(self, t, y):
        """Real ``(s1, u1)`` on the tensor grid of 1-D arrays t and y, shape (len(t), len(y))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        et = np.exp(1j * self.omega * np.outer(t, np.arange(1, self.K + 1)))
        S, U = self.complex_fields(y)
        return np.real(et @ S), np.real(et @ U)

    def sample(self, Nt, Ny):
        """``(s1, u1)`` on the standard grid ``t_n = n*T/Nt``, ``y_j = -1/2 + j/Ny``."""
        return self.fields(*grid(Nt, Ny, self.period))

    # --- functionals ----------------------------------------------------------------------
    def values(self):
        """dict P2, C2_mech, C2_chem, amplitude, amplitude_mech (<f1^2>), amplitude_chem
        (<u1^2>), exact at the control's own lambda (:mod:`gaitsearch.weak.segment.forms`)."""
        D, lam = self.disc, self.lam
        rule = _rule(D, lam)
        out = dict(P2=0.0, C2_mech=0.0, C2_chem=0.0, amplitude=0.0)
        key = dict(P="P2", C_mech="C2_mech", C_chem="C2_chem", A="amplitude")
        for k in range(self.K):
            # the control's own fields first (a Gram matrix contracted with the coefficients
            # would lose the digits that cancel between basis functions)
            cw, cu = self._parts(k)
            Wd = [(D.W.design(rule[0], rule[1], nu) @ cw)[:, None] for nu in range(4)]
            Ud = [(D.U.design(rule[0], rule[1], nu) @ cu)[:, None] for nu in range(2)]
            W1 = D.W.design([1], np.zeros(1), 1) @ cw
            M = forms_of_fields(Wd, Ud, W1, rule, lam, (k + 1) * self.omega, shared=True)
            for name, mat in M.items():
                out[key[name]] += float(np.real(mat[0, 0])) / 2
        sa, da, wa = half_rule(D.dnodes, D.p + 2)
        S1 = self.complex_fields(None, 1, sa, da)[0]
        U0 = self.complex_fields(None, 0, sa, da)[1]
        out["amplitude_mech"] = float(np.sum(wa * np.abs(S1) ** 2) / 2)
        out["amplitude_chem"] = float(np.sum(wa * np.abs(U0) ** 2) / 2)
        out["C2"] = out["C2_mech"] + out["C2_chem"]
        return out

    def at_lambda(self, lam, p=None):
        """The same control (S, U) written in the (W, U) spaces at another ``lam``.

        W is not a property of the control but of the control and lam (eq. (21)), so a
        new W is fitted (:meth:`fit`, degree ``p``, default the control's + 2, on the union of
        the control's mesh and :func:`default_mesh` of the new lam).  Returns
        ``(control, residual)`` (see :meth:`fit`).
        """
        lam = float(lam)
        old = self.disc.dnodes
        new = default_mesh(lam, self.omega)
        far = [x for x in new if np.min(np.abs(old - x)) > 0.2 * min(x, 0.5 - x)]
        dn = np.union1d(old, far)                     # no slivers next to the control's nodes
        D = SegmentDiscretisation(dn, p or self.disc.p + 2)

        def target(side, d):
            S0, U0 = self.complex_fields(None, 0, side, d)
            return S0, self.complex_fields(None, 1, side, d)[0], U0
        return self.fit(D, lam, self.omega, target, self.K)

    def parts(self, p=None):
        """``(mechanical, chemical, residual)``: the control with u1 set to zero and the one
        with s1 set to zero, each fitted (:meth:`fit`, degree ``p``, default the control's + 2,
        same mesh) at the control's lambda; residual is the sum of the two fits' residuals.

        P2 is a quadratic form (eq. (27)), so P2 = P2(mechanical) + P2(chemical) + cross."""
        D = SegmentDiscretisation(self.disc.dnodes, p or self.disc.p + 2)

        def fields(side, d):
            S0, U0 = self.complex_fields(None, 0, side, d)
            return S0, self.complex_fields(None, 1, side, d)[0], U0

        mech, rm = self.fit(D, self.lam, self.omega,
                            lambda side, d: fields(side, d)[:2] + (0.0 * fields(side, d)[2],),
                            self.K)
        chem, rc = self.fit(D, self.lam, self.omega,
                            lambda side, d: (0.0 * fields(side, d)[0],) * 2 + fields(side, d)[2:],
                            self.K)
        return mech, chem, rm + rc

    @classmethod
    def fit(cls, D: SegmentDiscretisation, lam, omega, target, K=1):
        """The control of ``D`` at ``lam`` closest to given fields.

        ``target(side, d)`` returns complex (S, S', U), each (K, n points).  U is fitted by least
        squares in its space (exact when it lies there); W is the C^2 spline, with the seam
        conditions (W, W' periodic, W'' jump = -lam U jump), whose
        ``S_W = W - (W'' + lam U)/kappa`` is closest to S in the amplitude norm
        ``int |r'|^2 + |r|^2`` (r = S_W - S).  Returns ``(control, residual)``: residual is the
        amplitude of r, i.e. the functionals of the control are exact for a control that close
        to the target.
        """
        side, d, w = half_rule(D.dnodes, D.p + 2)
        S0, S1, U0 = (np.atleast_2d(a) for a in target(side, d))
        sw = np.sqrt(w / 2)[:, None]
        BU = D.U.design(side, d).toarray()
        BU1 = D.U.design(side, d, 1).toarray()
        BW = [D.W.design(side, d, nu).toarray() for nu in range(4)]
        e0 = np.zeros(1)
        jump = lambda S, nu: (S.design([1], e0, nu) - S.design([-1], e0, nu)).toarray()[0]  # noqa
        Cw = np.vstack([jump(D.W, 0), jump(D.W, 1), jump(D.W, 2), D.W.middle_rows()])
        null = sla.null_space(Cw)
        coefs, residual = [], 0.0
        for k in range(K):
            kap = 1j * (k + 1) * omega + lam
            cu = np.linalg.lstsq(BU, U0[k], rcond=None)[0]
            b = np.zeros(Cw.shape[0], dtype=complex)
            b[2] = -lam * (jump(D.U, 0) @ cu)             # S periodic: W'' jump = -lam U jump
            c0 = np.linalg.lstsq(Cw, b, rcond=None)[0]
            M = np.vstack([sw * (BW[0] - BW[2] / kap), sw * (BW[1] - BW[3] / kap)])
            t = np.r_[sw[:, 0] * (S0[k] + lam * (BU @ cu) / kap),
                      sw[:, 0] * (S1[k] + lam * (BU1 @ cu) / kap)]
            z, *_ = np.linalg.lstsq(M @ null, t - M @ c0, rcond=None)
            cw = c0 + null @ z
            residual += float(np.sum(np.abs(M @ cw - t) ** 2))
            coefs.append(np.r_[cw, cu])
        return cls(D, lam, omega, np.array(coefs)), residual

    def seam_jump(self):
        """Per harmonic ``U(1/2) - U(-1/2)`` (complex amplitudes): the jump of u1 at the edges."""
        _, U = self.complex_fields(None, 0, [-1.0, 1.0], [0.0, 0.0])
        return U[:, 1] - U[:, 0]

    # --- projections ----------------------------------------------------------------------
    def to_control(self, L: int) -> Control:
        """The L2 projection on the Fourier basis ``Basis(L, K, omega)`` (modes l = 1..L; the
        spatial mean of u1, zero for admissible controls, is dropped)."""
        basis = Basis(L=L, K=self.K, omega=self.omega)
        D = self.disc
        cells = np.union1d(D.dnodes, np.linspace(0.0, 0.5, L + 1))
        side, d, w = half_rule(cells, D.p + 8)                           # exact on every piece
        y = side * (0.5 - d)
        S, U = self.complex_fields(None, 0, side, d)
        ls = np.arange(-L, L + 1)
        E = np.exp(-2j * np.pi * np.outer(y, ls)) * w[:, None]          # (ny, 2L+1)
        A = np.stack([S @ E, U @ E])                                     # (2, K, 2L+1)
        A[:, :, L] = 0.0
        G = basis.synthesis.reshape(-1, basis.size)
        # least squares by the normal equations: each coefficient meets the two spectral
        # entries (+-l) of its (field, k, l), so G'G is block diagonal (4 x 4 blocks of
        # orthogonal modes, well conditioned) and sparse solves are exact and fast
        Gs = sp.csr_matrix(np.vstack([G.real, G.imag]))
        rhs = np.concatenate([A.ravel().real, A.ravel().imag])
        x = spla.spsolve((Gs.T @ Gs).tocsc(), Gs.T @ rhs)
        return Control(basis, np.asarray(x, dtype=float))

    @classmethod
    def from_control(cls, ctrl: Control, dnodes, p, lam=0.0):
        """A Fourier control in the segment spaces at ``lam`` (:meth:`fit` to its exact S, S'
        and U); returns the control (the fit's residual is ``fit_residual``)."""
        D = SegmentDiscretisation(np.asarray(dnodes, dtype=float), p)
        L = ctrl.basis.L
        ls = np.arange(-L, L + 1)
        A = ctrl.spectrum

        def target(side, d):
            E = np.exp(2j * np.pi * np.outer(ls, side * (0.5 - d)))
            return A[0] @ E, (A[0] * 2j * np.pi * ls) @ E, A[1] @ E
        out, residual = cls.fit(D, lam, ctrl.omega, target, ctrl.basis.K)
        out.fit_residual = residual
        return out

    # --- files ----------------------------------------------------------------------------
    def save(self, path, metadata=None):
        """Write a small JSON file (mesh, degree, lambda, omega, coefficients, and a
        ``metadata`` dict if given, e.g. the request and provenance); round-trips."""
        path = Path(path)
        path.write_text(self.to_json(metadata))
        return path

    def to_json(self, metadata=None) -> str:
        """The text :meth:`save` writes."""
        return json.dumps({
            "format": FORMAT, "version": 2, "dnodes": self.disc.dnodes.tolist(), "p": self.disc.p,
            "lam": self.lam, "omega": self.omega, "re": self.coefs.real.tolist(),
            "im": self.coefs.imag.tolist(), "metadata": metadata or {}})

    @classmethod
    def load(cls, path):
        return cls.load_with_metadata(path)[0]

    @classmethod
    def load_with_metadata(cls, path):
        """``(control, metadata)`` from a file written by :meth:`save` (metadata ``{}`` if
        none was saved)."""
        d = json.loads(Path(path).read_text())
        try:
            return cls.from_dict(d), d.get("metadata") or {}
        except _FormatError as e:
            raise ValueError(f"{path}: {e}") from None

    @classmethod
    def from_dict(cls, d):
        """The control of a dict of :meth:`to_json`'s form (ValueError for another format)."""
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            got = d.get("format") if isinstance(d, dict) else type(d).__name__
            raise _FormatError(f"format is {got!r}, expected {FORMAT!r}")
        D = SegmentDiscretisation(np.array(d["dnodes"]), int(d["p"]))
        return cls(D, d["lam"], d["omega"], np.array(d["re"]) + 1j * np.array(d["im"]))


class _FormatError(ValueError):
    """A dict that is not a saved segment control."""


def is_segment_file(path) -> bool:
    """Whether ``path`` is a JSON file written by :meth:`SegmentControl.save`."""
    path = Path(path)
    if path.suffix.lower() != ".json" or not path.is_file():
        return False
    try:
        return json.loads(path.read_text()).get("format") == FORMAT
    except (ValueError, AttributeError, UnicodeDecodeError):
        return False
