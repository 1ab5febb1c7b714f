"""Piecewise polynomials on the body segment: graded meshes, B-spline spaces, quadrature.

The crawler is the segment ``y in [-1/2, 1/2]`` whose two free edges meet at the seam of the
circle picture.  Its fast-turnover fields have layers of width ``lam**-1/2`` at both edges, so the
meshes here are graded geometrically towards y = -1/2 and y = +1/2 (element sizes ``d sigma^j``
down to a fraction of the layer width), the classical hp mesh for reaction-diffusion layers and
edge singularities (Schwab & Suri): with the polynomial degree p raised on a fixed geometric mesh
the error falls exponentially.

A space is a B-spline space of degree p on such a mesh with a chosen smoothness across interior
nodes (``C^r``: knots of multiplicity p - r); the two edges are free (open knot vectors), so
periodicity or jumps across the seam are imposed, or not, by the caller.  Values and derivatives
at points are sparse design matrices (each point meets p + 1 basis functions).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from gaitsearch.kernel_cache import njit


def graded_nodes(width: float, sigma: float = 0.3, center: float = 0.25) -> np.ndarray:
    """Mesh nodes on [-1/2, 1/2], geometric towards both edges down to ``width``.

    Nodes sit at distances ``center * sigma**j`` (j = 0, 1, ... while above ``width``, then
    ``width`` itself) from each edge, plus the midpoint y = 0.  A geometric node closer to the
    width node than ``sigma * width`` is left out, so that from the edge inwards every element
    is at least sigma and at most ``(1 - sigma^2) / sigma^2`` times the one before it: kept,
    the element between them would be tiny (1.3e-6 next to 5.3e-5 at lambda = 3.16e7), and
    the forms on it lose float64 accuracy beyond
    :func:`~gaitsearch.weak.segment.forms.round_off`.
    """
    if not (0 < sigma < 1) or not (0 < width <= center < 0.5):
        raise ValueError(f"need 0 < sigma < 1 and 0 < width <= center < 1/2, got "
                         f"sigma={sigma!r}, width={width!r}, center={center!r}")
    n = int(math.floor(math.log(width / center) / math.log(sigma) + 1e-9))
    d = center * sigma ** np.arange(n + 1)
    if d[-1] > width * (1 + 1e-9):
        if d[-1] < width * (1 + sigma):
            d = d[:-1]
        d = np.append(d, width)
    left = -0.5 + d[::-1]
    return np.concatenate([[-0.5], left, [0.0], -left[::-1], [0.5]])


@dataclass(frozen=True, eq=False)
class SplineSpace:
    """B-splines of ``degree`` on ``nodes`` with ``C^smooth`` continuity at interior nodes."""

    nodes: np.ndarray
    degree: int
    smooth: int

    def __post_init__(self):
        x = np.asarray(self.nodes, dtype=float)
        if x.ndim != 1 or x.size < 2 or not _increasing(x):
            raise ValueError("nodes must be a strictly increasing 1-D array of >= 2 points")
        if not (0 <= self.smooth < self.degree):
            raise ValueError(f"need 0 <= smooth < degree, got {self.smooth}, {self.degree}")
        object.__setattr__(self, "nodes", x)

    @cached_property
    def knots(self) -> np.ndarray:
        """The open knot vector: each end node p + 1 times, each interior node p - smooth."""
        return _knots(self.nodes, self.degree, self.degree - self.smooth)

    @property
    def size(self) -> int:
        """The number of B-splines, ``len(knots) - degree - 1`` (counted, not listed: the
        memory estimates of large spaces need it before anything is made)."""
        return (self.nodes.size - 2) * (self.degree - self.smooth) + self.degree + 1

    def design(self, x, nu: int = 0) -> sp.csr_matrix:
        """Sparse (len(x), size): the nu-th derivative of every basis function at x (points
        outside the nodes are clipped to them)."""
        x = np.ascontiguousarray(np.atleast_1d(np.asarray(x, dtype=float)))
        first, ders = _basis_derivatives(self.knots, self.degree, x, nu)
        return _csr(first, ders[nu], self.size)

    def evaluate(self, coef, x, nu: int = 0):
        """The spline with coefficients ``coef`` (size, ...) and its nu-th derivative at x."""
        return self.design(x, nu) @ coef


@njit(nogil=True)
def _knots(nodes, p, m):
    """Knots of B-splines of degree p on the nodes: the end nodes p + 1 times each, the
    interior ones m times each."""
    inner = nodes.size - 2
    t = np.empty(2 * (p + 1) + inner * m)
    for i in range(p + 1):
        t[i], t[t.size - 1 - i] = nodes[0], nodes[-1]
    for j in range(inner):
        for r in range(m):
            t[p + 1 + j * m + r] = nodes[j + 1]
    return t


def gauss_rule(nodes, n: int, refine_at=None, width=None, reach=60.0):
    """Composite Gauss-Legendre rule: ``n`` points on every cell between ``nodes``.

    Cells within ``reach * width`` of the points ``refine_at`` are split into pieces of length
    at most ``width`` (geometrically growing away from those points), so that a weight varying
    on the scale ``width`` near them (the seam weight of eq. (27), or a solution layer) is
    integrated to round-off.  Returns (points, weights).
    """
    edges = np.asarray(nodes, dtype=float)
    if refine_at is not None and width is not None:
        edges = _refined_edges(np.ascontiguousarray(edges),
                               np.ascontiguousarray(np.atleast_1d(refine_at), dtype=float),
                               float(width), float(reach), _GROWTH)
    elif edges.ndim != 1 or not _increasing(edges):
        edges = np.unique(edges)
    xi, wi = _leggauss(n)
    return _composite(edges, xi, wi)


_GROWTH = 1.5 ** np.arange(0, 40)
"""The growth of the refined pieces beyond eight of the finest (:func:`gauss_rule`)."""


@njit(nogil=True)
def _refined_edges(nodes, refine_at, width, reach, growth):
    """:func:`gauss_rule`'s cell edges: the nodes and, around each point of refine_at, the
    cuts at distances ``k width`` (k = 0 .. 7) and ``8 width 1.5^j`` up to ``reach width``,
    sorted, without repeats, inside ``[nodes[0], nodes[-1]]``."""
    steps = np.empty(8 + growth.size)
    ns = 0
    for k in range(8):
        v = k * width
        if v <= reach * width:
            steps[ns] = v
            ns += 1
    for j in range(growth.size):
        v = width * 8.0 * growth[j]
        if v <= reach * width:
            steps[ns] = v
            ns += 1
    cuts = np.empty(nodes.size + 2 * ns * refine_at.size)
    cuts[:nodes.size] = nodes
    m = nodes.size
    for c in refine_at:
        for i in range(ns):
            cuts[m] = c + steps[i]
            cuts[m + 1] = c - steps[i]
            m += 2
    cuts = np.sort(cuts)
    out = np.empty(cuts.size)
    k = 0
    for i in range(cuts.size):
        v = cuts[i]
        if (k == 0 or v != out[k - 1]) and nodes[0] <= v <= nodes[-1]:
            out[k] = v
            k += 1
    return out[:k]


@njit(nogil=True)
def _increasing(x):
    """Whether the 1-D x increases strictly."""
    for i in range(x.size - 1):
        if not x[i + 1] > x[i]:
            return False
    return True


@njit(nogil=True)
def _composite(edges, xi, wi):
    """The points ``(a + b)/2 + (b - a)/2 xi`` and weights ``(b - a)/2 wi`` of every cell
    ``[a, b]`` between consecutive edges, cell by cell (the same operations, in the same
    order, as numpy's broadcast of them)."""
    n = xi.size
    cells = edges.size - 1
    pts, wts = np.empty(cells * n), np.empty(cells * n)
    for c in range(cells):
        a, b = edges[c], edges[c + 1]
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        for i in range(n):
            pts[c * n + i] = mid + half * xi[i]
            wts[c * n + i] = half * wi[i]
    return pts, wts


@functools.lru_cache(maxsize=64)
def _leggauss(n):
    """Gauss-Legendre points and weights on [-1, 1] (read-only; cached: numpy computes them
    by an eigen-solve each call)."""
    xi, wi = np.polynomial.legendre.leggauss(n)
    xi.setflags(write=False)
    wi.setflags(write=False)
    return xi, wi


def half_nodes(width: float, sigma: float = 0.3, center: float = 0.25) -> np.ndarray:
    """Nodes in the distance ``d`` to the nearest edge, 0 <= d <= 1/2: 0, then geometric
    ``center * sigma**j`` down to ``width``, and 1/2 (the midpoint y = 0)."""
    y = graded_nodes(width, sigma, center)
    return np.concatenate([[0.0], 0.5 + y[1:y.size // 2 + 1]])


class HalfSpace:
    """A spline space on each half of the segment, in the distance d to that half's edge.

    Near the edges y = +-1/2 the distance d carries full relative precision (y itself holds
    only ~5e-17 absolute, i.e. 5e-9 of an element of size 1e-8, which the derivatives of the
    fields and the O(lam) cancellations of eq. (26) cannot afford).  A point is a
    pair (side, d) with side = -1 (left half, y = -1/2 + d) or +1 (right half, y = 1/2 - d);
    coefficients are (left half's, right half's); ``design`` returns y-derivatives.  Continuity
    across the midpoint is imposed by the caller (:meth:`middle_rows`).
    """

    def __init__(self, dnodes, degree, smooth):
        self.half = SplineSpace(dnodes, degree, smooth)
        self.smooth = smooth

    @property
    def size(self) -> int:
        return 2 * self.half.size

    def design(self, side, d, nu: int = 0) -> sp.csr_matrix:
        side = np.asarray(side, dtype=float)
        d = np.ascontiguousarray(np.atleast_1d(np.asarray(d, dtype=float)))
        first, ders = _basis_derivatives(self.half.knots, self.half.degree, d, nu)
        right = np.broadcast_to(side, d.shape) > 0
        vals = ders[nu] * np.where(right, (-1.0) ** nu, 1.0)[:, None]  # d/dy = -d/dd on the right
        vals[np.broadcast_to(side, d.shape) == 0] = 0.0
        return _csr(first + right * self.half.size, vals, self.size)

    def evaluate(self, coef, side, d, nu: int = 0):
        """The nu-th y-derivative at the points (side, d) of the spline with coefficients
        ``coef`` (size,) (each point combines the p + 1 B-splines nonzero there)."""
        side = np.asarray(side, dtype=float)
        d = np.ascontiguousarray(np.atleast_1d(np.asarray(d, dtype=float)))
        first, ders = _basis_derivatives(self.half.knots, self.half.degree, d, nu)
        side = np.broadcast_to(side, d.shape)
        right = side > 0
        vals = ders[nu] * np.where(right, (-1.0) ** nu, 1.0)[:, None]
        vals[side == 0] = 0.0
        idx = (first + right * self.half.size)[:, None] + np.arange(self.half.degree + 1)
        return np.einsum("qi,qi->q", vals, np.asarray(coef)[idx])

    def products(self, d, X, nus):
        """``{nu: design(side, (d, d), nu) @ X}`` for the points d on both halves (left half's
        rows first, as :func:`half_rule` orders them), without a design matrix: each row
        combines the p + 1 rows of X of the B-splines nonzero at its point
        (:func:`_halves_product`).  X real or complex, (size, m).  Also ``{nu: bound}``, with
        ``bound >= max |entry|`` of that product (the largest row sum of |design| times max |X|).
        """
        d = np.ascontiguousarray(np.atleast_1d(np.asarray(d, dtype=float)))
        X = np.asarray(X)
        cplx = np.iscomplexobj(X)
        Xr = np.ascontiguousarray(X, dtype=complex if cplx else float)
        Xr = Xr.view(float) if cplx else Xr
        first, ders = _basis_derivatives(self.half.knots, self.half.degree, d, max(nus))
        o, rows, xmax = _halves_products(first, ders, np.asarray(nus, dtype=np.int64), Xr,
                                         self.half.size)
        xmax *= 2 ** 0.5 if cplx else 1.0
        out, bound = {}, {}
        for i, nu in enumerate(nus):
            out[nu] = o[i].view(complex) if cplx else o[i]
            bound[nu] = float(rows[i]) * xmax
        return out, bound

    def middle_rows(self):
        """Rows (smooth + 1, size) whose vanishing makes the spline C^smooth across y = 0."""
        m = np.array([0.5])
        return np.vstack([(self.design([1], m, nu) - self.design([-1], m, nu)).toarray()
                          for nu in range(self.smooth + 1)])


def half_rule(dnodes, n: int, width=None, reach=60.0):
    """A composite Gauss rule on both halves: arrays (side, d, w) (see :func:`gauss_rule`)."""
    d, w = gauss_rule(dnodes, n, None if width is None else [0.0], width, reach)
    side = np.concatenate([-np.ones(d.size), np.ones(d.size)])
    return side, np.concatenate([d, d]), np.concatenate([w, w])


def to_side_distance(y):
    """(side, d) of points y (d = 1/2 - |y|; y = 0 goes to the right half)."""
    y = np.asarray(y, dtype=float)
    return np.where(y < 0, -1.0, 1.0), 0.5 - np.abs(y)


def _csr(first, vals, ncols):
    """CSR matrix with row q holding ``vals[q]`` in columns ``first[q] ... first[q] + k``."""
    m, k1 = vals.shape
    indices = (first[:, None] + np.arange(k1)).ravel()
    return sp.csr_matrix((vals.ravel(), indices, np.arange(0, m * k1 + 1, k1)), shape=(m, ncols))


@njit(nogil=True)
def _basis_derivatives(t, k, x, n):
    """``(first, ders)``: for each point x[q] (clipped to the knots' range) the index of the first
    of the k + 1 B-splines of degree k on knots t that are nonzero there, and ``ders[j, q, i]``,
    the j-th derivative (j = 0..n) of the i-th of them (zero for j > k).  The NURBS Book's
    algorithm A2.3 on the knot span ``t[s] <= x < t[s + 1]`` (the last nonempty span at the
    right end)."""
    m, nb = x.size, t.size - k - 1
    first = np.empty(m, np.int64)
    ders = np.zeros((n + 1, m, k + 1))
    ndu = np.empty((k + 1, k + 1))
    left, right = np.empty(k + 1), np.empty(k + 1)
    a = np.empty((2, k + 1))
    for q in range(m):
        xq = min(max(x[q], t[k]), t[nb])
        s = min(max(np.searchsorted(t, xq, side="right") - 1, k), nb - 1)
        first[q] = s - k
        ndu[0, 0] = 1.0
        for j in range(1, k + 1):
            left[j], right[j] = xq - t[s + 1 - j], t[s + j] - xq
            saved = 0.0
            for r in range(j):
                ndu[j, r] = right[r + 1] + left[j - r]
                temp = ndu[r, j - 1] / ndu[j, r]
                ndu[r, j] = saved + right[r + 1] * temp
                saved = left[j - r] * temp
            ndu[j, j] = saved
        for j in range(k + 1):
            ders[0, q, j] = ndu[j, k]
        for r in range(k + 1):
            s1, s2 = 0, 1
            a[0, 0] = 1.0
            for kk in range(1, min(n, k) + 1):
                dsum, rk, pk = 0.0, r - kk, k - kk
                if r >= kk:
                    a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                    dsum = a[s2, 0] * ndu[rk, pk]
                j1 = 1 if rk >= -1 else -rk
                j2 = kk - 1 if r - 1 <= pk else k - r
                for j in range(j1, j2 + 1):
                    a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                    dsum += a[s2, j] * ndu[rk + j, pk]
                if r <= pk:
                    a[s2, kk] = -a[s1, kk - 1] / ndu[pk + 1, r]
                    dsum += a[s2, kk] * ndu[r, pk]
                ders[kk, q, r] = dsum
                s1, s2 = s2, s1
        fac = float(k)
        for kk in range(1, min(n, k) + 1):
            for j in range(k + 1):
                ders[kk, q, j] *= fac
            fac *= k - kk
    return first, ders


@njit(nogil=True)
def _halves_products(first, ders, nus, X, h):
    """``(out, rows, xmax)``: ``out[i]`` the :func:`_halves_product` of the derivatives
    ``ders[nus[i]]`` (sign ``(-1)^nu`` on the right half) with X, ``rows[i]`` the largest
    row sum of their absolute values, and ``max |X|``."""
    m, k1 = ders.shape[1], ders.shape[2]
    out = np.empty((nus.size, 2 * m, X.shape[1]))
    rows = np.zeros(nus.size)
    for i in range(nus.size):
        nu = nus[i]
        out[i] = _halves_product(first, ders[nu], X, h, -1.0 if nu % 2 else 1.0)
        for q in range(m):
            total = 0.0
            for j in range(k1):
                total += abs(ders[nu, q, j])
            rows[i] = max(rows[i], total)
    xmax = 0.0
    for v in X.ravel():
        xmax = max(xmax, abs(v))
    return out, rows, xmax


@njit(nogil=True)
def _halves_product(first, vals, X, h, sign):
    """Rows ``q`` (left half) and ``m + q`` (right half, times ``sign``) of the product of the
    design matrix whose row q holds ``vals[q]`` in columns ``first[q] ...`` of each half
    (``h`` coefficients a half) with X (2 h, ncol): the same sums, in the same order, as the
    sparse product of :meth:`HalfSpace.design` with X."""
    m, k1 = vals.shape
    ncol = X.shape[1]
    out = np.zeros((2 * m, ncol))
    for q in range(m):
        for i in range(k1):
            v = vals[q, i]
            left, right = first[q] + i, h + first[q] + i
            for c in range(ncol):
                out[q, c] += v * X[left, c]
            v = sign * v
            for c in range(ncol):
                out[m + q, c] += v * X[right, c]
    return out
