"""Spectral elements in y for the full model: the Legendre-Gauss-Lobatto rule and the element
mesh on the circle, with the seam an element end.

The crawler's edges are the seam y = +-1/2 of the circle (docs/paper-notes.md, note 5).  An
:class:`ElementMesh` is a list of elements covering [-1/2, 1/2], the seam the start of the
first and the end of the last, each carrying the ``p + 1`` Legendre-Gauss-Lobatto (LGL) points
of degree p; points shared by neighbours are one global node, so there are ``N = E p`` nodes,
node ``e p + j`` the j-th point of element e (node 0 the seam).  Positions are kept as the
distance to the nearer edge with the side (``y = side (1/2 - d)``), which holds full relative
precision next to the seam (elements of width 1e-4 at lambda = 1e6).

:func:`mesh_for` places the elements where the control has its own knots: a
:class:`~gaitsearch.weak.segment.control.SegmentControl` is a piecewise polynomial on a mesh
graded towards the edges (its S' jumps at every knot, its u1 at the seam), so its knots are
the element ends and the solution is smooth inside every element; a Fourier
:class:`~gaitsearch.controls.control.Control` is smooth and periodic, so its elements are equal.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre

from gaitsearch.checks import integer

#: smallest element degree (LGL points -1, 0, 1: one interior node per element)
P_MIN = 2


@lru_cache(maxsize=64)
def lgl(p):
    """``(x, w, D)``: the LGL points of degree p on [-1, 1] (increasing: -1, the roots of
    ``P_p'``, 1), their quadrature weights ``2 / (p (p + 1) P_p(x)^2)`` (exact for degree
    ``2 p - 1``) and the differentiation matrix of the interpolant, ``D[i, j] = l_j'(x_i)``."""
    p = integer("p", p, P_MIN)
    c = np.zeros(p + 1)
    c[p] = 1.0
    inner = np.sort(np.real(legendre.legroots(legendre.legder(c))))
    x = np.concatenate([[-1.0], inner, [1.0]])
    for _ in range(3):                               # polish the roots by Newton's method
        d1 = legendre.legval(inner, legendre.legder(c))
        d2 = legendre.legval(inner, legendre.legder(c, 2))
        inner = inner - d1 / d2
    x[1:-1] = inner
    P = legendre.legval(x, c)
    w = 2.0 / (p * (p + 1) * P * P)
    X = x[:, None] - x[None, :]
    off = ~np.eye(p + 1, dtype=bool)
    D = np.zeros((p + 1, p + 1))
    D[off] = (P[:, None] / P[None, :])[off] / X[off]
    D[0, 0], D[p, p] = -p * (p + 1) / 4.0, p * (p + 1) / 4.0
    for a in (x, w, D):
        a.setflags(write=False)
    return x, w, D


class ElementMesh:
    """Elements on the circle y in [-1/2, 1/2), the seam an element end (module docstring).

    Parameters
    ----------
    side, d_start, d_end : array (E,)
        Element e covers ``y = side (1/2 - d)`` for d from ``d_start`` to ``d_end`` (its
        start and end in increasing y): on the left half (side -1) d grows with y, on the
        right (+1) it falls.  Elements must follow each other from y = -1/2 to y = 1/2.
    p : int >= 2
        Polynomial degree on every element.
    label : str

    Attributes
    ----------
    E, p, N : int
        Elements, degree, nodes (``E p``).
    h : ndarray (E,)
        Element widths.
    node_side, node_dist : ndarray (E, p + 1)
        Side and distance to the edge of every element point.
    y : ndarray (N,)
        The nodes in global order (node 0 at y = -1/2).
    weights : ndarray (E, p + 1)
        LGL weights of the element points, ``w_j h / 2``.
    W : ndarray (N,)
        The lumped mass: each node's weights summed over its elements (``sum(W) = 1``).
    """

    def __init__(self, side, d_start, d_end, p, label=""):
        side = np.asarray(side, dtype=float)
        a, b = np.asarray(d_start, dtype=float), np.asarray(d_end, dtype=float)
        if side.ndim != 1 or a.shape != side.shape or b.shape != side.shape or side.size < 2:
            raise ValueError("an ElementMesh needs at least 2 elements: side, d_start, d_end "
                             "of equal shape (E,)")
        ys, ye = side * (0.5 - a), side * (0.5 - b)
        if not (np.all(np.abs(side) == 1) and np.all(ye > ys) and ys[0] == -0.5
                and ye[-1] == 0.5 and np.all(np.abs(ys[1:] - ye[:-1]) <= 1e-15)):
            raise ValueError("elements must follow each other from y = -1/2 to y = 1/2")
        self.side, self.d_start, self.d_end = side, a, b
        self.p = integer("p", p, P_MIN)
        self.E = side.size
        self.N = self.E * self.p
        self.label = label
        x, w, D = lgl(self.p)
        self.h = np.abs(b - a)
        self.node_side = np.repeat(side[:, None], self.p + 1, axis=1)
        self.node_dist = a[:, None] + (b - a)[:, None] * (1.0 + x[None, :]) / 2.0
        self.node_dist[:, 0], self.node_dist[:, -1] = a, b
        self.weights = w[None, :] * self.h[:, None] / 2.0
        self.index = (np.arange(self.E)[:, None] * self.p + np.arange(self.p + 1)[None]) % self.N
        self.W = np.zeros(self.N)
        np.add.at(self.W, self.index, self.weights)
        self.y = (self.node_side * (0.5 - self.node_dist))[:, :-1].ravel()
        self.y[0] = -0.5

    @property
    def ends(self) -> np.ndarray:
        """The element ends in y, ``(E + 1,)`` from -1/2 to 1/2."""
        return np.r_[self.side * (0.5 - self.d_start), 0.5]

    def with_degree(self, p) -> "ElementMesh":
        """The same elements with degree p (what refinement studies use)."""
        return ElementMesh(self.side, self.d_start, self.d_end, p, self.label)

    def split(self, m) -> "ElementMesh":
        """Each element cut into m equal ones (the same degree)."""
        m = integer("m", m, 1)
        return self.refined(np.full(self.E, m), f" split {m}" if m > 1 else "")

    def refined(self, counts, label=" refined") -> "ElementMesh":
        """Element e cut into ``counts[e]`` equal ones (the same degree)."""
        counts = np.asarray(counts, dtype=int)
        if counts.shape != (self.E,) or counts.min() < 1:
            raise ValueError(f"counts must be {self.E} integers >= 1, got {counts!r}")
        side, a, b = [], [], []
        for e, m in enumerate(counts):
            d = self.d_start[e] + (self.d_end[e] - self.d_start[e]) * np.arange(m + 1) / m
            side += [self.side[e]] * m
            a += list(d[:-1])
            b += list(d[1:])
        return ElementMesh(side, a, b, self.p, self.label + label)

    def interpolate(self, values, other: "ElementMesh") -> np.ndarray:
        """Node values (..., N) of this mesh at the nodes of ``other``, a mesh of the same
        elements (any degree): the element polynomials evaluated there."""
        if not (other.E == self.E and np.array_equal(other.d_start, self.d_start)
                and np.array_equal(other.d_end, self.d_end)):
            raise ValueError("interpolate needs a mesh of the same elements")
        values = np.asarray(values, dtype=float)
        if other.p == self.p:
            return values.copy()
        x = lgl(self.p)[0]
        xo = lgl(other.p)[0]
        Lm = _lagrange_matrix(x, xo)                             # (po + 1, p + 1)
        local = values[..., self.index]                          # (..., E, p + 1)
        out = np.einsum("ij,...ej->...ei", Lm, local)            # (..., E, po + 1)
        res = np.empty(values.shape[:-1] + (other.N,))
        res[..., other.index[:, :-1]] = out[..., :-1]
        return res

    def __repr__(self):
        return (f"ElementMesh(E={self.E}, p={self.p}, N={self.N}, h_min={self.h.min():.3g}"
                + (f", {self.label}" if self.label else "") + ")")


def _lagrange_matrix(x, xo):
    """``L[i, j] = l_j(xo[i])`` for the Lagrange basis on the points x (barycentric form)."""
    wb = 1.0 / np.prod(x[:, None] - x[None, :] + np.eye(x.size), axis=1)
    diff = xo[:, None] - x[None, :]
    exact = np.isclose(diff, 0.0, atol=1e-15)
    diff[exact] = 1.0
    M = wb[None, :] / diff
    M /= M.sum(axis=1, keepdims=True)
    rows = np.where(exact.any(axis=1))[0]
    M[rows] = exact[rows].astype(float)
    return M


def half_mesh(dnodes, p, label="") -> ElementMesh:
    """The elements between the distances ``dnodes`` (0 ... 1/2, increasing) to the edge,
    mirrored on both halves: the left half from the seam to y = 0, then the right."""
    dn = np.asarray(dnodes, dtype=float)
    if dn.ndim != 1 or dn.size < 2 or dn[0] != 0.0 or dn[-1] != 0.5 or np.any(np.diff(dn) <= 0):
        raise ValueError("dnodes must increase strictly from 0 (the edge) to 1/2 (y = 0)")
    m = dn.size - 1
    side = np.r_[-np.ones(m), np.ones(m)]
    start = np.r_[dn[:-1], dn[::-1][:-1]]
    end = np.r_[dn[1:], dn[::-1][1:]]
    return ElementMesh(side, start, end, p, label)


def uniform_mesh(E, p) -> ElementMesh:
    """E equal elements (E even)."""
    E = integer("E", E, 2)
    if E % 2:
        raise ValueError(f"the elements are mirrored about y = 0: E must be even, got {E}")
    return half_mesh(np.linspace(0.0, 0.5, E // 2 + 1), p, label="uniform")


def mesh_for(ctrl, p, split=1, lam=0.0) -> ElementMesh:
    """The elements of a control (module docstring): a SegmentControl's own knots, or, for a
    Fourier Control with highest mode L, ``max(4, 2 ceil(L / 2))`` equal elements, graded
    into the edge layers that fast turnover gives the density (:func:`edge_layer_nodes`);
    each cut into ``split``."""
    if hasattr(ctrl, "disc"):
        mesh = half_mesh(ctrl.disc.dnodes, p, label="knots")
    else:
        E = max(4, 2 * math.ceil(ctrl.basis.L / 2))
        dn = np.linspace(0.0, 0.5, E // 2 + 1)
        layer = edge_layer_nodes(lam, dn[1])
        if layer.size:
            mesh = half_mesh(np.r_[0.0, layer, dn[1:]], p, label="uniform, graded at the edges")
        else:
            mesh = uniform_mesh(E, p)
    return mesh.split(split) if split > 1 else mesh


def element_count(ctrl, lam=0.0) -> int:
    """The number of elements of :func:`mesh_for` (any degree), without building the mesh."""
    if hasattr(ctrl, "disc"):
        return 2 * (len(ctrl.disc.dnodes) - 1)
    E = max(4, 2 * math.ceil(ctrl.basis.L / 2))
    return E + 2 * edge_layer_nodes(lam, 1.0 / E).size


def edge_layer_nodes(lam, h) -> np.ndarray:
    """Distances to the edge of the element ends inside the first element (width h) of a
    Fourier Control's mesh: ``delta 2^k`` below h/2 with ``delta = lam^(-1/2)``, the width of
    the layer in which the turnover relaxes the density to the control's (a diffusion of unit
    rate against a reaction of rate lam), where that layer is under a quarter of h; none
    otherwise.  The density is smooth on the scale of each element, so the error falls
    exponentially in p again (on equal elements it stalls where the layer is thinner than the
    points near the edge)."""
    if not lam > 0.0:
        return np.zeros(0)
    delta = 1.0 / math.sqrt(lam)
    if delta >= h / 4.0:
        return np.zeros(0)
    n = int(math.floor(math.log2(h / (2.0 * delta)))) + 1
    return delta * 2.0 ** np.arange(n)


#: an element is cut where log r spreads by more than this over it (:func:`steep_splits`);
#: SPLIT_LOG_RANGE and MAX_SPLIT trade unknowns against levels (tuned: see docs/tuning.md)
SPLIT_LOG_RANGE = 1.0
MAX_SPLIT = 8   # most pieces one element is cut into


def steep_splits(sol, base, scale=1.0) -> np.ndarray:
    """Per element of ``base`` (the control's elements) the number of equal pieces to cut it
    into where the density is steep: ``ceil(scale * range / SPLIT_LOG_RANGE)`` (at most
    :data:`MAX_SPLIT`, at least 1), ``range`` the largest over the period of the spread of
    ``log r`` over the element's nodes in ``sol`` (``scale``: the ratio of amplitudes where
    ``sol`` is a start at another eps; log r is about linear in eps)."""
    ell = np.log(sol.rho)
    y = np.r_[sol.y, 0.5]
    ell = np.concatenate([ell, ell[:, :1]], axis=1)             # the seam at both edges
    ends = base.ends
    counts = np.ones(base.E, dtype=int)
    for e in range(base.E):
        sel = (y >= ends[e] - 1e-14) & (y <= ends[e + 1] + 1e-14)
        if sel.sum() < 2:
            continue
        part = ell[:, sel]
        spread = float(np.max(part.max(axis=1) - part.min(axis=1)))
        counts[e] = min(MAX_SPLIT, max(1, math.ceil(scale * spread / SPLIT_LOG_RANGE - 1e-9)))
    return counts
