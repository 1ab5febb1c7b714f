"""Quadratic forms of the weak-actuation functionals on the segment, without a field solve.

The discretisation (why it is exact in its space)
-------------------------------------------------
Per time harmonic k (Omega = k omega, kappa = i Omega + lam) the first-order problem
(eq. (21)) is the ODE ``kappa W - W'' = i Omega S + lam (S + U)`` on the circle, W and W'
periodic.  Instead of discretising the control and then solving for W, the control is
parametrised by the pair (W, U): the ODE gives S pointwise,

    S = W - (W'' + lam U) / kappa,     Z = W - S - U = (W'' - i Omega U) / kappa,

so every field the functionals need is an explicit local expression in W, U and their
derivatives, and ``lam (W - S) = lam (W'' + lam U)/kappa`` is formed without cancellation.  The map
(W, U) -> (S, U) is a bijection of the admissible controls (S = U = 0 forces the periodic
solution W = 0), and the admissible set (eq. (17): f = -S' and U in L2, U of zero mean) in
the (W, U) picture is: W in H^3 with W, W' periodic, U in H^1 inside the segment (so that S is
continuous there) with a free jump across the seam, tied to W by the periodicity of S,

    W''(1/2) - W''(-1/2) = -lam (U(1/2) - U(-1/2)),

plus int U = 0 and int W = 0 (= int S: it removes the uniform s, which changes nothing).

The discrete space: W a C^2 spline of degree p, U a C^0 spline of degree p, on a mesh graded
geometrically towards both edges (:mod:`gaitsearch.weak.segment.splines`), each half written in the
distance d to its own edge (so that points 1e-8 from an edge keep full precision), with those
five linear constraints and C^2 (W), C^0 (U) matching of the halves at y = 0.  For every
control of this space the functionals are computed exactly: the costs and the amplitude (eqs. (23), (28)) are integrals of products of piecewise polynomials (Gauss
rules exact for degree 2p), the seam velocity V1 = -W'(1/2) is a point value, and
P2 = int H R (eq. (27) through the seam weight H of
:func:`gaitsearch.weak.functionals.seam_weight`, R the right-hand side of
eq. (26)) uses a Gauss rule refined to the scale lam^-1/2 of H near the edges.  The
discrete optimum is therefore the exact optimum over a subspace of the admissible controls: a
lower bound on the continuum optimum, increasing under refinement of nested spaces (raising p on
a fixed mesh nests them), with no discretisation error in the functionals to hide behind.  The
only approximation is the control space itself, and the optimal fields are analytic inside the
segment with their structure (layers, seam jumps) at the graded edges, where hp spaces converge
exponentially in p.

Forms are Hermitian in the complex coefficients of each harmonic (a time shift multiplies them
by a phase); they are returned in the real embedding x = (Re c, Im c) for the certified QCQP
solver, harmonics in separate diagonal blocks (time averages of products of different harmonics
vanish).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.weak import functionals as fn
from gaitsearch.weak.segment.splines import HalfSpace, half_nodes, half_rule


RCOND = 1e-13
"""Relative singular value below which directions of the amplitude are dropped."""


def layer_width(lam):
    """Width of the edge layers, ``min(1, lam**-1/2)``."""
    return 1.0 / math.sqrt(max(lam, 1.0))


@dataclass(frozen=True, eq=False)
class SegmentDiscretisation:
    """The (W, U) spline spaces of degree ``p`` on the half-mesh ``dnodes`` (distances to the
    nearest edge, 0 ... 1/2, the same on both halves; module docstring)."""

    dnodes: np.ndarray
    p: int

    def __post_init__(self):
        if isinstance(self.p, bool) or int(self.p) != self.p or self.p < 3:
            raise ValueError(f"p must be an integer >= 3 (W is a C^2 spline), got {self.p!r}")
        d = np.asarray(self.dnodes, dtype=float)
        if d.ndim != 1 or d[0] != 0.0 or d[-1] != 0.5 or np.any(np.diff(d) <= 0):
            raise ValueError("dnodes must increase strictly from 0 (the edge) to 1/2 (y = 0)")
        object.__setattr__(self, "dnodes", d)
        object.__setattr__(self, "W", HalfSpace(d, self.p, 2))
        object.__setattr__(self, "U", HalfSpace(d, self.p, 0))

    @property
    def n(self) -> int:
        return self.W.size + self.U.size

    @property
    def nodes(self) -> np.ndarray:
        """The mesh nodes in y."""
        return np.concatenate([-0.5 + self.dnodes[:-1], 0.5 - self.dnodes[::-1]])


def default_mesh(lam, omega=4 * math.pi**2, width_factor=0.3, sigma=0.3):
    """Half-mesh (distances to the edge) graded geometrically (ratio ``sigma``) down to
    ``width_factor * |kappa|^-1/2``, kappa = i omega + lam (the scale of S = W - W''/kappa)."""
    delta = (lam * lam + omega * omega) ** -0.25
    return half_nodes(min(width_factor * delta, 0.2), sigma)


def _rule(D, lam):
    """(side, d, w): Gauss rule refined near the edges to the scale of the seam weight."""
    width = layer_width(lam)
    return half_rule(D.dnodes, D.p + 3, width if width < 0.05 else None)


def _fields(Wd, Ud, lam, Omega, shared=False):
    """The fields of one harmonic as (len(x), n) complex matrices (module docstring).

    ``Wd[nu]`` and ``Ud[nu]`` hold the nu-th derivatives of the W and U basis functions at the
    quadrature points (sparse design matrices), the columns of W and of U being separate
    coordinates; with ``shared=True`` they are dense values of the same n directions (W and U
    parts of each), and the parts add.
    """
    kap = 1j * Omega + lam
    if shared:
        zW = zU = 0.0
        cat = lambda a, b: a + b  # noqa: E731
    else:
        zW, zU = sp.csr_matrix(Wd[0].shape), sp.csr_matrix(Ud[0].shape)
        cat = lambda a, b: sp.hstack([sp.csr_matrix(a), sp.csr_matrix(b)], format="csr")  # noqa: E731
    return dict(
        Wp=cat(Wd[1], zU),
        Sp=cat(Wd[1] - Wd[3] / kap, -(lam / kap) * Ud[1]),
        U=cat(zW, Ud[0]),
        WmS=cat(Wd[2] / kap, (lam / kap) * Ud[0]),
        Z=cat(Wd[2] / kap, -(1j * Omega / kap) * Ud[0]),
        dZU=cat(Wd[3] / kap, (lam / kap) * Ud[1]),
        S=cat(Wd[0] - Wd[2] / kap, -(lam / kap) * Ud[0]),
    )


def constraints(D: SegmentDiscretisation, lam, rule):
    """The real constraint rows on (W, U) coefficients (module docstring): periodic W and W',
    the W'' jump tied to the U jump, zero means, and continuity across y = 0 (C^2 for W, C^0
    for U) between the two halves."""
    side, d, w = rule
    e0 = np.zeros(1)
    jump = lambda S, nu: (S.design([1], e0, nu) - S.design([-1], e0, nu)).toarray()[0]  # noqa
    zW, zU = np.zeros(D.W.size), np.zeros(D.U.size)
    rows = [np.r_[jump(D.W, 0), zU], np.r_[jump(D.W, 1), zU],
            np.r_[jump(D.W, 2), lam * jump(D.U, 0)],
            np.r_[zW, w @ D.U.design(side, d, 0)], np.r_[w @ D.W.design(side, d, 0), zU]]
    rows += [np.r_[r, zU] for r in D.W.middle_rows()]
    rows += [np.r_[zW, r] for r in D.U.middle_rows()]
    return np.array(rows)


SUBNORMAL_GUARD = 1e-100
"""Parts of a field below this fraction of its largest entry are set to zero (:func:`_flush`)."""


def _flush(a, rel=SUBNORMAL_GUARD):
    """``a`` with real and imaginary parts below ``rel * max |a|`` set to zero.

    Far below round-off, so the forms do not change; but products of such parts are subnormal
    numbers, on which arithmetic is about a hundred times slower: at the quasi-static limit
    omega = 1e-150 (:data:`gaitsearch.asymptotics.quasi_static.OMEGA_STATIC`) the imaginary parts
    ``Omega/kappa ~ 1e-156`` made the Gram products and SVDs of lam = 1e6 take 18 s instead of
    1.5 s."""
    a = np.asarray(a)
    t = rel * float(np.abs(a).max(initial=0.0))
    if np.iscomplexobj(a):
        return np.where(np.abs(a.real) < t, 0.0, a.real) + 1j * np.where(np.abs(a.imag) < t, 0.0,
                                                                       a.imag)
    return np.where(np.abs(a) < t, 0.0, a)


def _gram(a, b, w):
    """``G = b^H diag(w) a`` for dense field matrices (points x directions): the value of the
    weighted pair of the two fields is ``Re(c^H G c)/2``."""
    return b.conj().T @ (a * w[:, None])


def forms_of_fields(Wd, Ud, W1_seam, rule, lam, Omega, shared=False):
    """Complex sesquilinear matrices of one harmonic from basis values (see :func:`_fields`).

    The densities are those of :mod:`gaitsearch.weak.functionals` (the one definition of the
    functionals), evaluated with a Gram ``pair`` over the directions and the quadrature
    weights (w for the costs and the amplitude, w H for P2 = int H R).  ``W1_seam`` is the row
    of W'(1/2) of the W basis, ``rule`` the points (side, d) and weights w (:func:`_rule`).
    Returns dict P, C_mech, C_chem, A with ``value = Re(c^H M c) / 2`` for coefficients c.
    """
    side, d, w = rule
    f = {k: _flush(v.toarray() if sp.issparse(v) else v)
         for k, v in _fields(Wd, Ud, lam, Omega, shared).items()}
    wH = w * fn.seam_weight(side * (0.5 - d), lam)
    v1 = -np.ravel(W1_seam)                                                 # V1 = -W'(1/2)
    if not shared:
        v1 = np.r_[v1, np.zeros(Ud[0].shape[1])]
    pw = lambda a, b: _gram(a, b, w)  # noqa: E731
    pH = lambda a, b: _gram(a, b, wH)  # noqa: E731
    P = fn.second_order_rhs(f["Wp"], v1[None, :], f["dZU"], 0.0, lam * f["Z"], lam * f["U"],
                            f["Z"], f["U"], pair=pH)
    return dict(P=P, C_mech=fn.mech_cost_density(f["Wp"], f["Sp"], pair=pw),
                C_chem=fn.chem_cost_density(lam * f["Z"], f["U"], pair=pw),
                A=fn.amplitude_density(f["Sp"], f["U"], pair=pw))


@dataclass(frozen=True, eq=False)
class HarmonicSpace:
    """One harmonic's constrained space in whitened coordinates (:func:`harmonic_space`).

    ``M`` the Hermitian (r, r) forms P, C_mech, C_chem, A (``value = y^H M y``), ``Q`` the
    (n, r) map ``c = Q y`` to spline coefficients, ``basis`` the amplitude square-root fields of
    the r directions (orthonormal columns) at the points ``rule`` = (side, d, w) of the
    amplitude's Gauss rule."""

    M: dict
    Q: np.ndarray
    basis: np.ndarray
    rule: tuple

    def coordinates(self, dS, U):
        """Whitened coordinates y of the control whose S' and U at ``rule``'s points are
        ``dS``, ``U``: its orthogonal projection in the amplitude inner product (exact for a
        control of the space, e.g. one of a lower degree on the same mesh)."""
        r2 = np.sqrt(self.rule[2] / 2)
        return self.basis.conj().T @ np.r_[r2 * dS, r2 * U]


def harmonic_space(D: SegmentDiscretisation, lam, Omega, rcond=RCOND) -> HarmonicSpace:
    """Hermitian forms of one harmonic in whitened coordinates of the constrained space.

    The constrained coefficients are ``c = T a`` (:func:`reduction`).  The amplitude is
    ``|B a|^2`` with B the square-root fields (f1 and u1 at the points of a Gauss rule exact for
    the amplitude); its singular value decomposition ``B = U s V^H`` gives the coordinates
    ``y = s V^H a`` in which the amplitude is ``|y|^2`` exactly.  Working with B rather than
    ``A = B^H B`` keeps the accuracy at ``eps * s_max/s_min`` instead of its square: the space has
    directions of very different amplitude per coefficient (rough W on the finest elements,
    where the third derivative of W dominates f1, against smooth ones).  Directions with
    ``s < rcond * s_max`` (amplitude below 1e-18 of the largest per unit coefficient) are
    dropped, so the space used is still a subspace of the admissible controls.
    """
    sa, da, wa = half_rule(D.dnodes, D.p + 1)
    Wd = [D.W.design(sa, da, nu) for nu in range(4)]
    Ud = [D.U.design(sa, da, nu) for nu in range(2)]
    fa = _fields(Wd, Ud, lam, Omega)
    T = reduction(D, lam, fa, (sa, da, wa))
    r2 = np.sqrt(wa / 2)[:, None]
    B = _flush(np.vstack([r2 * (fa["Sp"] @ T), r2 * (fa["U"] @ T)]))
    Ub, s, Vh = sla.svd(B, full_matrices=False)
    keep = s > rcond * s[0]
    Q = T @ (Vh[keep].conj().T / s[keep])
    rule = _rule(D, lam)
    Wd = [D.W.design(rule[0], rule[1], nu) @ Q[:D.W.size] for nu in range(4)]
    Ud = [D.U.design(rule[0], rule[1], nu) @ Q[D.W.size:] for nu in range(2)]
    W1_seam = D.W.design([1], np.zeros(1), 1).toarray()[0] @ Q[:D.W.size]
    M = forms_of_fields(Wd, Ud, W1_seam, rule, lam, Omega, shared=True)
    M = {k: _flush((v + v.conj().T) / 4) for k, v in M.items()}
    return HarmonicSpace(M, Q, Ub[:, keep], (sa, da, wa))


def harmonic_forms(D: SegmentDiscretisation, lam, Omega, rcond=RCOND):
    """``(M, Q)`` of :func:`harmonic_space`: dict of Hermitian (r, r) matrices P, C_mech,
    C_chem, A (A = identity to round-off) with ``value = y^H M y``, and the (n, r) complex map
    ``c = Q y`` to spline coefficients."""
    h = harmonic_space(D, lam, Omega, rcond)
    return h.M, h.Q


def reduction(D: SegmentDiscretisation, lam, fa, rule):
    """Real (n, m) matrix T whose columns span the constrained space, columns scaled by the
    amplitude of each basis function (from the fields ``fa`` on the rule ``wa``)."""
    wa = rule[2]
    diag = np.asarray(wa @ (abs(fa["Sp"]).power(2) + abs(fa["U"]).power(2))).ravel() / 2
    d = 1.0 / np.sqrt(np.maximum(diag, 1e-300))
    Cs = constraints(D, lam, rule) * d
    Cs /= np.linalg.norm(Cs, axis=1, keepdims=True)
    _, s, Vh = sla.svd(Cs, full_matrices=True)
    rank = int(np.sum(s > 1e-12 * s[0]))
    if rank != Cs.shape[0]:
        raise RuntimeError(f"constraints are degenerate (rank {rank} of {Cs.shape[0]})")
    return d[:, None] * Vh[rank:].T


def hermitian_real(H):
    """Real symmetric embedding of a Hermitian H: ``y^H H y = x' E x`` for ``x = (Re y, Im y)``."""
    E = np.block([[H.real, -H.imag], [H.imag, H.real]])
    return 0.5 * (E + E.T)


@single_threaded_blas
def segment_spaces(D: SegmentDiscretisation, lam, omega, K=1):
    """The :class:`HarmonicSpace` of each harmonic k = 1..K (Omega = k omega)."""
    return [harmonic_space(D, lam, k * omega) for k in range(1, K + 1)]


def real_forms(spaces):
    """Real forms (P, C_mech, C_chem, A) of the harmonics' spaces in whitened coordinates:
    harmonics in diagonal blocks, each block the embedding ``x = (Re y, Im y)`` of
    :func:`hermitian_real`.  Returns ``(forms, Qs)`` as :func:`segment_forms`."""
    forms = {key: sla.block_diag(*[hermitian_real(h.M[key]) for h in spaces])
             for key in ("P", "C_mech", "C_chem", "A")}
    return forms, [h.Q for h in spaces]


def segment_forms(D: SegmentDiscretisation, lam, omega, K=1):
    """Real forms (P, C_mech, C_chem, A) of all K harmonics in whitened coordinates.

    Returns ``(forms, Qs)``: ``forms`` a dict of real symmetric matrices (harmonics in diagonal
    blocks, each block the embedding ``x = (Re y, Im y)`` of :func:`harmonic_forms`), and per
    harmonic the map Q with spline coefficients ``c = Q (x_re + 1j x_im)``.
    """
    return real_forms(segment_spaces(D, lam, omega, K))
