"""The segment discretisation as a control basis: :class:`SegmentBasis`.

A :class:`~gaitsearch.controls.basis.Basis` is a fixed set of Fourier modes whose coefficients
are the control; the functionals are quadratic forms in them (eqs. (23), (27), (28)).  The
edge-resolving space of :mod:`gaitsearch.weak.segment.forms` is parametrised differently: by
the pair (W, U), W the first-order field of eq. (21), so that ``S = W - (W'' + lam U)/kappa``
follows pointwise.  That map depends on lambda, and so does the graded mesh that resolves the
edge layers of width ``|kappa|^-1/2`` (:func:`~gaitsearch.weak.segment.forms.default_mesh`).

Design.  :class:`SegmentBasis` is therefore a small immutable *recipe* (degree ``p``, an optional
fixed half-mesh, K harmonics of omega) rather than a list of coefficients: at a given lambda it
produces its discretisation (:meth:`SegmentBasis.discretisation`), the real quadratic forms of
P2, C2_mech, C2_chem and the amplitude in whitened coordinates in which the amplitude form is
the identity (:meth:`SegmentBasis.forms`, a :class:`~gaitsearch.weak.forms.Forms` with
``solver = "segment"``, from :func:`~gaitsearch.weak.segment.forms.segment_forms`: no new
physics here), and the :class:`~gaitsearch.weak.segment.control.SegmentControl` of a
coordinate vector (:meth:`SegmentBasis.control`).  The optimiser (:func:`gaitsearch.optimize`)
and the search (:func:`gaitsearch.random_search`) then work on those forms exactly as on the
Fourier forms; their gaits carry (basis, lambda), from which the control's spline space is
rebuilt (:meth:`SegmentBasis.control_from_coefficients`).  Why not a Basis subclass: a Basis
promises a lambda-independent coefficient space (``size``, ``labels``, mode tables), which this
space is not; duck-typing the few names the drivers need (``describe``, ``to_dict``, ``K``,
``omega``, ``extension``) keeps the two apart.

Why whitened coordinates: the amplitude is ``|x|^2`` there, so the cost sphere, the amplitude
ball and an isotropic Gaussian sample (uniform directions in the amplitude norm) need no
knowledge of the splines; directions below ``RCOND`` of the largest amplitude per unit
coefficient are dropped (still a subspace of the admissible controls, eq. (17)).

The default mesh of lambda is :func:`~gaitsearch.weak.segment.forms.default_mesh`; a fixed
``mesh`` (distances to the edge, 0 ... 1/2, the same on both halves) is used as given, and
the optimiser's error estimate (:mod:`gaitsearch.optimization.segment_optimum`) says whether it
resolves the lambda asked for.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gaitsearch import checks
from gaitsearch.controls.basis import OMEGA_PAPER
from gaitsearch.controls.coupling import Coupling, check_coupling
from gaitsearch.linalg.bytes_cache import BytesLRU
from gaitsearch.weak.forms import Forms
from gaitsearch.weak.segment.control import SegmentControl
from gaitsearch.weak.segment.forms import SegmentDiscretisation, default_mesh, segment_forms

__all__ = ["SegmentBasis", "P_MIN"]

P_MIN = 3
"""Smallest degree: W is a C^2 spline (eq. (21) needs W'')."""

P_MAX = 40
"""Largest degree: above it round-off swamps what a degree adds.  The certified optimum at
lam = 100 on the default mesh has P2 equal to 13 digits for p = 16 .. 32, and off by
3e-10 (relative) at p = 40, 2e-8 at p = 48 and 2e-5 at p = 64. Tuned: see docs/tuning.md."""

P_RANGE = f"degrees above {P_MAX} lose accuracy to round-off; refine the mesh instead"


@dataclass(frozen=True)
class SegmentBasis:
    """Edge-resolving control space of degree ``p`` (see the module docstring).

    Parameters
    ----------
    p : int, 3 <= p <= 40
        Degree of the W (C^2) and U (C^0) splines; 6 reaches 1e-5 relative on the continuum
        optimum up to lambda = 1e4 (``error_estimate`` of the optimum says how far it is).
        Above :data:`P_MAX` round-off swamps what a degree adds.
    mesh : sequence of float or None
        Half-mesh: distances to the nearest edge, strictly increasing from 0 to 1/2.  None (the
        default) grades it towards the edges for each lambda (``default_mesh(lam, omega)``).
    K : int >= 1
        Time harmonics of omega.
    omega : float > 0
        Fundamental frequency (default 4 pi^2).
    coupling : Coupling or None
        With a :class:`~gaitsearch.controls.coupling.Coupling`, the space of the coupled
        controls (one drive a for s1 and u1; :mod:`gaitsearch.weak.segment.coupled`), a
        subspace of the independent one on the same mesh and degree.  ``gs.optimize(basis, lam,
        coupling=c)`` and ``gs.random_search(..., coupling=c)`` set it.

    Examples
    --------
    >>> import gaitsearch as gs
    >>> b = gs.SegmentBasis(p=5)
    >>> b.describe()
    'segment p=5 mesh=graded K=1 omega=39.4784'
    >>> gs.SegmentBasis.from_dict(b.to_dict()) == b
    True
    """

    p: int = 6
    mesh: tuple | None = None
    K: int = 1
    omega: float = OMEGA_PAPER
    coupling: Coupling | None = None

    def __post_init__(self):
        object.__setattr__(self, "p", checks.integer("p", self.p, P_MIN, P_MAX, P_RANGE))
        object.__setattr__(self, "K", checks.integer("K", self.K, 1))
        object.__setattr__(self, "omega", checks.positive_number("omega", self.omega))
        if self.mesh is not None:
            object.__setattr__(self, "mesh", _half_mesh(self.mesh))
        check_coupling(self.coupling)

    # --- what the drivers need of a basis ---------------------------------------------------
    extension = False
    """Always inside the paper's admissible controls (eq. (17))."""

    def describe(self) -> str:
        mesh = "graded" if self.mesh is None else f"{len(self.mesh) - 1}-element half-mesh"
        text = f"segment p={self.p} mesh={mesh} K={self.K} omega={self.omega:.6g}"
        return text if self.coupling is None else f"{text} {self.coupling.describe()}"

    def to_dict(self) -> dict:
        d = {"segment": True, "p": self.p,
             "mesh": None if self.mesh is None else list(self.mesh), "K": self.K,
             "omega": self.omega}
        if self.coupling is not None:
            d["coupling"] = self.coupling.to_dict()
        return d

    @classmethod
    def from_dict(cls, d) -> "SegmentBasis":
        """The basis of :meth:`to_dict`'s dict (ValueError naming a bad or unknown key)."""
        if not isinstance(d, dict) or not d.get("segment"):
            raise ValueError(f"not a segment basis dict (no 'segment': true): {d!r}")
        keys = ("segment", "p", "mesh", "K", "omega", "coupling")
        unknown = [k for k in d if k not in keys]
        if unknown:
            raise ValueError(f"unknown segment basis key {unknown[0]!r}; it has {', '.join(keys)}")
        args = {k: d[k] for k in keys[1:] if k in d}
        if args.get("coupling") is not None:
            args["coupling"] = Coupling.from_dict(args["coupling"])
        return cls(**args)

    def with_p(self, p) -> "SegmentBasis":
        """The same basis at another degree (the spaces nest on a fixed mesh)."""
        return replace(self, p=p)

    def coupled(self, coupling) -> "SegmentBasis":
        """The basis with ``coupling`` (itself for None; ValueError if it has another one)."""
        coupling = check_coupling(coupling)
        if coupling is None or coupling == self.coupling:
            return self
        if self.coupling is not None:
            raise ValueError(f"{self.describe()} has a coupling already; got {coupling!r}")
        return replace(self, coupling=coupling)

    # --- the discretisation at one lambda --------------------------------------------------
    def half_mesh(self, lam) -> np.ndarray:
        """The half-mesh used at ``lam``: ``mesh``, or ``default_mesh(lam, omega)``."""
        lam = checks.nonnegative_lam(lam)
        return default_mesh(lam, self.omega) if self.mesh is None else np.array(self.mesh)

    def discretisation(self, lam) -> SegmentDiscretisation:
        return SegmentDiscretisation(self.half_mesh(lam), self.p)

    def forms(self, lam) -> Forms:
        """Real forms of P2, C2_mech, C2_chem, amplitude (= identity) in whitened coordinates
        at ``lam`` (:func:`gaitsearch.weak.segment.forms.segment_forms`; cached)."""
        return _assembled(self, checks.nonnegative_lam(lam))[0]

    def dimension(self, lam) -> int:
        """Real dimension of the space at ``lam`` (it depends on lambda through the mesh and
        the directions the whitening keeps)."""
        return self.forms(lam).size

    def control(self, lam, x) -> SegmentControl:
        """The control of whitened coordinates ``x`` (real, length :meth:`dimension`)."""
        lam = checks.nonnegative_lam(lam)
        F, Qs, D = _assembled(self, lam)
        x = np.asarray(x, dtype=float)
        if x.shape != (F.size,):
            raise ValueError(f"x must have shape ({F.size},) for {self.describe()} at "
                             f"lam = {lam:g}, got {x.shape}")
        coefs, start = [], 0
        for Q in Qs:
            r = Q.shape[1]
            coefs.append(Q @ (x[start:start + r] + 1j * x[start + r:start + 2 * r]))
            start += 2 * r
        return SegmentControl(D, lam, self.omega, np.array(coefs))

    def coefficients(self, ctrl: SegmentControl) -> list:
        """The spline coefficients of a control as a flat real list ``[Re..., Im...]`` (what
        search tables and sweep records hold; :meth:`control_from_coefficients` inverts it)."""
        return np.concatenate([ctrl.coefs.real.ravel(), ctrl.coefs.imag.ravel()]).tolist()

    def control_from_coefficients(self, lam, values) -> SegmentControl:
        """The control of :meth:`coefficients` at ``lam`` in this basis."""
        lam = checks.nonnegative_lam(lam)
        D = self.discretisation(lam)
        v = np.asarray(values, dtype=float)
        if v.shape != (2 * self.K * D.n,):
            raise ValueError(f"{self.describe()} at lam = {lam:g} has {2 * self.K * D.n} real "
                             f"spline coefficients, got {v.size}")
        half = v.size // 2
        return SegmentControl(D, lam, self.omega, (v[:half] + 1j * v[half:]).reshape(self.K, D.n))

    def phases(self, lam):
        """Per coordinate of :meth:`forms`: the harmonic k and whether it is the real (0) or
        imaginary (1) part.  A time shift tau multiplies ``x_re + i x_im`` of harmonic k by
        ``exp(i k omega tau)`` (the forms are Hermitian in the complex coefficients)."""
        _, Qs, _ = _assembled(self, checks.nonnegative_lam(lam))
        k = np.concatenate([np.full(2 * Q.shape[1], j + 1) for j, Q in enumerate(Qs)])
        part = np.concatenate([np.repeat([0, 1], Q.shape[1]) for Q in Qs])
        return k, part


def _half_mesh(mesh) -> tuple:
    try:
        d = np.asarray(mesh, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"mesh must be a sequence of numbers, got {mesh!r}") from None
    if d.ndim != 1 or d.size < 2 or d[0] != 0.0 or d[-1] != 0.5 or not np.all(np.diff(d) > 0) \
            or not np.all(np.isfinite(d)):
        raise ValueError("mesh must increase strictly from 0 (the edge) to 0.5 (the middle y = 0)"
                         f", as distances to the nearest edge; got {mesh!r}")
    return tuple(float(v) for v in d)


#: the forms of the last few (basis, lam), bounded in bytes (:mod:`bytes_cache`)
_CACHE = BytesLRU()


def _assembled(basis: SegmentBasis, lam: float):
    """``(Forms, Qs, discretisation)`` of the basis at lam (forms read-only; cached)."""
    D = basis.discretisation(lam)
    hit = _CACHE.get((basis, lam))
    if hit is None:
        F, Qs = segment_forms(D, lam, basis.omega, basis.K, basis.coupling)
        hit = (F["P"], F["C_mech"], F["C_chem"], F["A"], *Qs)
        for M in hit:
            M.setflags(write=False)
        _CACHE.put((basis, lam), hit)
    forms = Forms(P=hit[0], C_mech=hit[1], C_chem=hit[2], A=hit[3], basis=basis, lam=lam,
                  solver="segment", grid=(None, len(D.nodes) - 1))
    return forms, hit[4:], D


def canonical_coordinates(basis: SegmentBasis, lam, x) -> np.ndarray:
    """Whitened coordinates of the time-shifted copy of ``x`` in canonical phase: the complex
    coordinate of largest modulus of the lowest harmonic present (above 1e-6 of the largest)
    made real and positive (for that harmonic k1 > 1 the shift is fixed up to T/k1)."""
    k, part = basis.phases(lam)
    x = np.asarray(x, dtype=float)
    z = x[part == 0] + 1j * x[part == 1]
    kz = k[part == 0]
    if not np.any(z):
        return x
    k1 = kz[np.abs(z) >= 1e-6 * np.abs(z).max()].min()
    ref = np.flatnonzero(kz == k1)[np.argmax(np.abs(z[kz == k1]))]
    z = z * np.exp(-1j * (kz / k1) * np.angle(z[ref]))
    out = np.empty_like(x)
    out[part == 0], out[part == 1] = z.real, z.imag
    out[np.flatnonzero(part == 1)[ref]] = 0.0
    return out


def shift_distance(basis: SegmentBasis, lam, x, y, n_grid=None) -> float:
    """``min over time shifts tau of |x - shift(y, tau)|`` in whitened coordinates (the
    amplitude norm of the difference of the two controls): closed form for K = 1, else the
    best of ``n_grid`` (default 64 K) shifts per period."""
    k, part = basis.phases(lam)
    zx = np.asarray(x)[part == 0] + 1j * np.asarray(x)[part == 1]
    zy = np.asarray(y)[part == 0] + 1j * np.asarray(y)[part == 1]
    kz = k[part == 0]
    if basis.K == 1:
        best = abs(np.vdot(zy, zx))
    else:
        phis = 2 * np.pi * np.arange(n_grid or 64 * basis.K) / (n_grid or 64 * basis.K)
        best = np.max(np.real((zx * zy.conj()) @ np.exp(-1j * np.outer(kz, phis))))
    return float(np.sqrt(max(np.vdot(zx, zx).real + np.vdot(zy, zy).real - 2 * best, 0.0)))


def load_gait(path):
    """``(control, basis, metadata)`` of a segment gait file (:meth:`SegmentGait.save
    <gaitsearch.optimization.certified.SegmentGait.save>`, ``gaitsearch optimize --segment-p``,
    ``gaitsearch search --segment-p``); basis None for a file that records none (e.g.
    ``gaitsearch continuum``)."""
    ctrl, meta = SegmentControl.load_with_metadata(path)
    b = meta.get("basis")
    return ctrl, (SegmentBasis.from_dict(b) if isinstance(b, dict) else None), meta
