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

from gaitsearch import memory
from gaitsearch.kernel_cache import njit
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.weak import functionals as fn
from gaitsearch.weak.segment.coupled import coupled_reduction
from gaitsearch.weak.segment.reduction import reduction
from gaitsearch.weak.segment.gram import (SUBNORMAL_GUARD, _flush, _gram, _hermitian_from_upper,
                                          _hermitian_pair)
from gaitsearch.weak.segment.quadrature import measure_gauss_rule
from gaitsearch.weak.segment.splines import HalfSpace, _increasing, gauss_rule, half_nodes, half_rule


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
        if d.ndim != 1 or d.size < 2 or d[0] != 0.0 or d[-1] != 0.5 or not _increasing(d):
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
    ``width_factor * |kappa|^-1/2``, kappa = i omega + lam (the scale of S = W - W''/kappa),
    without a geometric node closer to that width node than ``sigma`` times the width
    (:func:`~gaitsearch.weak.segment.splines.graded_nodes`)."""
    delta = (lam * lam + omega * omega) ** -0.25
    return half_nodes(min(width_factor * delta, 0.2), sigma)


def round_off(lam, value):
    """Round-off floor (absolute) of P2 from these forms at cost 1/2 and amplitude 1, and of
    the discrete optima on them: ``1e-12 |P2| + 1e-17 lam``.

    Measured error of the polished float64 optimum against long double
    (:mod:`gaitsearch.optimization.continuum`, Round-off): 1.4e-11 at lam = 1e8, 2.4e-9 at
    1e10, 1.6e-7 at 1e12, against floors 1.0e-9, 1.0e-7, 1.0e-5.

    On the default meshes (:func:`default_mesh`: no element below 0.3 times its inner
    neighbour) the float64 optima of degrees 3, 4, 6 and 8 at 113 lambdas from 1e-2 to 1e12
    are within 0.61 times this floor of their long double values (largest at lam = 1e5 .. 1e7;
    tests/test_continuum.py checks seven cases, among them lam = 3.16e7, where an element of
    0.025 times its neighbour put the optimum 19 times the floor off)."""
    return 1e-12 * abs(value) + 1e-17 * lam


def _rule(D, lam):
    """(side, d, w): Gauss rule for the seam weight's integrals (:func:`_weight_points` a
    piece), on the cells split near the edges down to the weight's scale ``lam^-1/2``."""
    return half_rule(D.dnodes, _weight_points(D.p), layer_width(lam))


def _weight_points(p):
    """Gauss points a piece of the rules that integrate the seam weight H times the product
    of two fields of degree p: ``p + 3``, and at least 8 (measured against long double: with
    p + 3 the optimum of degree 3 is 4e-12 of P2 off at lam = 1e3, with 8 points 1e-15;
    without splitting the cells down to the weight's scale, 2e-9 off at lam = 237)."""
    return max(p + 3, 8)


def _seam_rule(D, lam):
    """(side, d, w H): the rule of P2 = int H R (eq. (27)) with the seam weight H in its
    weights, p + 1 points a cell: the Gauss rule of each cell for the measure ``|H| dy``
    (:func:`~gaitsearch.weak.segment.quadrature.measure_gauss_rule`) of :func:`_rule`'s points,
    so exact, as that rule is to round-off, for R of degree 2p (the products of two fields
    of degree p), with p + 1 points instead of :func:`_weight_points` on every piece of the
    cells refined to the weight's scale (at lam = 1e4 and p = 6: 84 points against 324).  Points whose weight
    is below SUBNORMAL_GUARD of the largest are dropped (at lam = 1e12 the weight falls below
    it within 2.3e-4 of the edges).  The two halves hold the same distances, left half first
    (where H < 0)."""
    d, w = gauss_rule(D.dnodes, _weight_points(D.p), [0.0], layer_width(lam))
    d, w = measure_gauss_rule(D.dnodes, D.p + 1, d, w * fn.seam_weight(0.5 - d, lam))
    big = w >= SUBNORMAL_GUARD * w.max()
    d, w = d[big], w[big]
    side = np.concatenate([-np.ones(d.size), np.ones(d.size)])
    return side, np.concatenate([d, d]), np.concatenate([-w, w])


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
    (n, r) map ``c = Q y`` to spline coefficients, ``projection`` = (basis, R) the projection
    onto the r directions in the amplitude inner product (:func:`_whitening`) at the points
    ``rule`` = (side, d, w) of the amplitude's Gauss rule."""

    M: dict
    Q: np.ndarray
    projection: tuple
    rule: tuple

    def coordinates(self, dS, U):
        """Whitened coordinates y of the control whose S' and U at ``rule``'s points are
        ``dS``, ``U``: its orthogonal projection in the amplitude inner product (exact for a
        control of the space, e.g. one of a lower degree on the same mesh)."""
        r2 = np.sqrt(self.rule[2] / 2)
        basis, R = self.projection
        y = basis.conj().T @ np.concatenate([r2 * dS, r2 * U])
        return y if R is None else sla.solve_triangular(R, y, trans="C", check_finite=False)


def harmonic_space(D: SegmentDiscretisation, lam, Omega, rcond=RCOND,
                   coupling=None) -> HarmonicSpace:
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

    The costs and the amplitude are integrated with that amplitude rule (p + 1 Gauss points a
    cell: exact, their densities are of degree 2p at most), P2 with the Gauss rules of the
    seam weight (:func:`_seam_rule`, p + 1 points a cell, exact as well).
    Every field is a product of the B-spline values with the coefficients
    (:meth:`~gaitsearch.weak.segment.splines.HalfSpace.products`), never a design matrix.

    With a :class:`~gaitsearch.controls.coupling.Coupling` the constrained coefficients are
    those of the coupled controls (:func:`gaitsearch.weak.segment.coupled.coupled_reduction`,
    complex).
    """
    inv, lam_k, iom_k = field_coefficients(lam, Omega)
    sa, da, wa = half_rule(D.dnodes, D.p + 1)
    half = da[:da.size // 2]
    if coupling is None:
        T = reduction(D, lam, (sa, da, wa), inv, lam_k)
    else:
        T = coupled_reduction(D, lam, (sa, da, wa), coupling=coupling, Omega=Omega)
    V, proj = _whitening(amplitude_roots(D, half, wa, T, inv, lam_k), rcond)
    Q = (T @ V.real) + 1j * (T @ V.imag)
    return HarmonicSpace(whitened_forms(D, lam, Q, (sa, da, wa), inv, lam_k, iom_k), Q, proj,
                         (sa, da, wa))


def field_coefficients(lam, Omega):
    """``(1/kappa, lam/kappa, i Omega/kappa)``, kappa = i Omega + lam, each with its parts far
    below round-off dropped (:func:`_guarded`)."""
    kap = 1j * Omega + lam
    return tuple(_guarded(z) for z in (1 / kap, lam / kap, 1j * Omega / kap))


def amplitude_roots(D, half, wa, X, inv, lam_k):
    """The square-root fields B of the amplitude for the coefficient columns X: f1 and u1 of
    each column at the points ``half`` of both halves, times ``sqrt(wa / 2)``, so that the
    amplitude of ``X a`` is ``|B a|^2``."""
    nW = D.W.size
    W, bW = D.W.products(half, X[:nW], (1, 3))
    U, bU = D.U.products(half, X[nW:], (0, 1))
    r2 = np.sqrt(wa / 2)[:, None]
    return np.vstack([r2 * _combination((1.0, W[1], bW[1]), (-inv, W[3], bW[3]),
                                        (-lam_k, U[1], bU[1])), r2 * U[0]])


def whitened_forms(D, lam, Q, rule, inv, lam_k, iom_k):
    """The Hermitian forms P, C_mech, C_chem, A (``value = y^H M y``) of the directions Q
    (spline coefficients of D, one column each): the costs and the amplitude on the amplitude
    rule ``rule`` (p + 1 Gauss points a cell), P2 on the Gauss rules of the seam weight
    (:func:`_seam_rule`)."""
    sa, da, wa = rule
    nW = D.W.size
    fa = _whitened_fields(D, da[:da.size // 2], Q, inv, lam_k, iom_k)
    sH, dH, wH = _seam_rule(D, lam)
    fr = _whitened_fields(D, dH, Q, inv, lam_k, iom_k, sH)
    v1 = -D.W.products(np.zeros(1), Q[:nW], (1,))[0][1][1]          # V1 = -W'(1/2)
    pw, pH = _hermitian_pair(wa), _hermitian_pair(wH)
    M = dict(P=fn.second_order_rhs(fr["Wp"], v1[None, :], fr["dZU"], 0.0, lam * fr["Z"],
                                   lam * fr["U"], fr["Z"], fr["U"], pair=pH),
             C_mech=fn.mech_cost_density(fa["Wp"], fa["Sp"], pair=pw),
             C_chem=fn.chem_cost_density(lam * fa["Z"], fa["U"], pair=pw),
             A=fn.amplitude_density(fa["Sp"], fa["U"], pair=pw))
    return {k: _hermitian_from_upper(v, SUBNORMAL_GUARD) for k, v in M.items()}


def _whitening(B, rcond):
    """``(V, (basis, R))``: the map ``a = V y`` to whitened coordinates, in which ``|B a| = |y|``,
    and what :meth:`HarmonicSpace.coordinates` needs to project onto them.

    By the QR decomposition ``B = Q_B R`` (``y = R a``, ``V = R^-1``, and the projection of
    fields f is ``R^-H B^H f = Q_B^H f``) when the 1-norm condition estimate of R is below
    ``1/rcond`` (every direction is then kept: measured estimates up to 8e11, at lam = 1e12
    and p = 9); else by the singular value decomposition ``B = U s V^H``, which drops the
    directions with ``s < rcond s_max`` (``V = V_kept / s``, basis U_kept, R None)."""
    m = B.shape[1]
    R, piv = sla.qr(B, mode="r", pivoting=True, check_finite=False)
    R = R[:m]
    trcon = sla.lapack.ztrcon if np.iscomplexobj(R) else sla.lapack.dtrcon
    rc, info = trcon(R, norm="1")
    if info == 0 and rc > rcond:
        V = np.empty((m, m), dtype=R.dtype)
        V[piv] = sla.solve_triangular(R, np.eye(m), check_finite=False)
        return V, (B[:, piv], R)
    Ub, s, Vh = sla.svd(B, full_matrices=False)
    keep = s > rcond * s[0]
    return Vh[keep].conj().T / s[keep], (Ub[:, keep], None)


def _guarded(z, rel=SUBNORMAL_GUARD):
    """The complex number z with a real or imaginary part below ``rel |z|`` set to zero: the
    fields' coefficients 1/kappa, lam/kappa, i Omega/kappa, so that no field carries parts far
    below round-off whose products are subnormal (:func:`_flush`)."""
    z = complex(z)
    t = rel * abs(z)
    return complex(0.0 if abs(z.real) < t else z.real, 0.0 if abs(z.imag) < t else z.imag)


def _whitened_fields(D, d, Q, inv, lam_k, iom_k, side=None):
    """The fields of :func:`_fields` (those the forms need) of the directions Q at the points
    d of both halves (or at the points (side, d) of a rule that holds every point twice, left
    half first, as :func:`half_rule` does: then d is the whole rule's)."""
    if side is not None:
        n = d.size // 2
        if not (np.all(side[:n] < 0) and np.all(side[n:] > 0) and np.array_equal(d[:n], d[n:])):
            raise ValueError("the rule must list the same distances on the left and right halves")
        d = d[:n]
    nW = D.W.size
    W, bW = D.W.products(d, Q[:nW], (1, 2, 3))
    U, bU = D.U.products(d, Q[nW:], (0, 1))
    return dict(Wp=W[1], U=U[0],
                Sp=_combination((1.0, W[1], bW[1]), (-inv, W[3], bW[3]), (-lam_k, U[1], bU[1])),
                Z=_combination((inv, W[2], bW[2]), (-iom_k, U[0], bU[0])),
                dZU=_combination((inv, W[3], bW[3]), (lam_k, U[1], bU[1])))


def _combination(*terms, rel=SUBNORMAL_GUARD):
    """``sum c X`` over the terms (c, X, bound), ``bound >= max |X|``, without the terms with
    ``|c| bound`` below ``rel`` times the largest: far below round-off, and the source of
    subnormal products (:func:`_flush`; at omega = 1e-150 the term ``i Omega/kappa U`` of Z)."""
    scale = [abs(c) * b for c, _, b in terms]
    top = max(scale)
    out = None
    for (c, X, _), a in zip(terms, scale):
        if a > rel * top and c != 0:
            out = c * X if out is None else out + c * X
    return out if out is not None else 0.0 * terms[0][1]


def hermitian_real(H, out=None):
    """Real symmetric embedding of a Hermitian H: ``y^H H y = x' E x`` for ``x = (Re y, Im y)``
    (written into ``out``, a (2r, 2r) view, when given)."""
    r = H.shape[0]
    E = np.empty((2 * r, 2 * r)) if out is None else out
    _embed(np.asarray(H, dtype=complex), E)
    return E


@njit(nogil=True)
def _embed(H, E):
    """``E = [[S, -A], [A, S]]`` with S and A the symmetric and antisymmetric parts of Re H and
    Im H, ``S = (Re H + Re H') / 2``, ``A = (Im H - Im H') / 2``."""
    r = H.shape[0]
    for i in range(r):
        for j in range(r):
            a, b = H[i, j], H[j, i]
            sym = 0.5 * (a.real + b.real)
            anti = 0.5 * (a.imag - b.imag)
            E[i, j] = sym
            E[r + i, r + j] = sym
            E[i, r + j] = -anti
            E[r + i, j] = anti


@njit(nogil=True)
def _embed_costs(P, C_mech, C_chem, A):
    """The embeddings (:func:`_embed`) of P, ``C = C_mech + C_chem`` and A, each (2r, 2r)."""
    r = P.shape[0]
    out = []
    for k in range(3):
        out.append(np.empty((2 * r, 2 * r)))
    EP, EC, EA = out[0], out[1], out[2]
    C = np.empty((r, r), dtype=np.complex128)
    for i in range(r):
        for j in range(r):
            C[i, j] = C_mech[i, j] + C_chem[i, j]
    _embed(P, EP)
    _embed(C, EC)
    _embed(A, EA)
    return EP, EC, EA


@single_threaded_blas
def segment_spaces(D: SegmentDiscretisation, lam, omega, K=1, coupling=None):
    """The :class:`HarmonicSpace` of each harmonic k = 1..K (Omega = k omega); of the coupled
    controls with a :class:`~gaitsearch.controls.coupling.Coupling`.  Refused at once
    (:class:`~gaitsearch.memory.MemoryBudgetError`) when the forms and the optimum on them
    would not fit the memory budget (:func:`gaitsearch.memory.segment_bytes`)."""
    require_space(D, K)
    return [harmonic_space(D, lam, k * omega, coupling=coupling) for k in range(1, K + 1)]


def require_space(D: SegmentDiscretisation, K=1):
    """:func:`gaitsearch.memory.require` for the forms of K harmonics on ``D`` (their real
    dimension is at most ``2 K D.n``)."""
    N = 2 * int(K) * D.n
    memory.require(f"the segment forms of degree p = {D.p} on {D.dnodes.size} half-mesh nodes "
                   f"with K = {K} (real dimension up to {N})",
                   memory.segment_bytes(N), "use a smaller p, K or mesh")


def real_forms(spaces, cost_only=False):
    """Real forms (P, C_mech, C_chem, A) of the harmonics' spaces in whitened coordinates:
    harmonics in diagonal blocks, each block the embedding ``x = (Re y, Im y)`` of
    :func:`hermitian_real`.  Returns ``(forms, Qs)`` as :func:`segment_forms`.  With
    ``cost_only`` the forms are P, C = C_mech + C_chem and A (what an optimum needs)."""
    if cost_only and len(spaces) == 1:          # one harmonic: the three in one compiled pass
        M = spaces[0].M
        P, C, A = _embed_costs(*(np.asarray(M[k], dtype=complex)
                                 for k in ("P", "C_mech", "C_chem", "A")))
        return {"P": P, "C": C, "A": A}, [spaces[0].Q]
    sizes = [2 * h.Q.shape[1] for h in spaces]
    ends = np.cumsum(sizes)
    forms = {}
    for key in (("P", "C", "A") if cost_only else ("P", "C_mech", "C_chem", "A")):
        E = np.zeros((ends[-1], ends[-1]))
        for h, a, b in zip(spaces, ends - sizes, ends):
            M = h.M["C_mech"] + h.M["C_chem"] if key == "C" else h.M[key]
            hermitian_real(M, E[a:b, a:b])
        forms[key] = E
    return forms, [h.Q for h in spaces]


def segment_forms(D: SegmentDiscretisation, lam, omega, K=1, coupling=None):
    """Real forms (P, C_mech, C_chem, A) of all K harmonics in whitened coordinates (of the
    coupled controls with a ``coupling``).

    Returns ``(forms, Qs)``: ``forms`` a dict of real symmetric matrices (harmonics in diagonal
    blocks, each block the embedding ``x = (Re y, Im y)`` of :func:`harmonic_forms`), and per
    harmonic the map Q with spline coefficients ``c = Q (x_re + 1j x_im)``.
    """
    return real_forms(segment_spaces(D, lam, omega, K, coupling))
