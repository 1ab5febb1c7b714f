"""Cell grids in y for the full model: uniform, or graded towards the crawler's edges.

The crawler's edges are the seam y = +-1/2 of the circle (docs/paper-notes.md, note 5).  The weak
optimum at large lambda concentrates its actuation in a layer of width ~lambda^-1/2 at the
seam, where a uniform grid wastes its cells.  :class:`CellGrid` holds any grid whose cells are
symmetric about y = 0 with the seam a face; :func:`graded` equidistributes the monitor

    m(y) = 1 + A exp(-d(y) / ell),      d(y) = 1/2 - |y|  (distance to the seam),

whose cumulative integral ``M(d) = d + A ell (1 - e^{-d/ell})`` is closed-form: faces and
centres are the images of the uniform points ``xi = j / N`` and ``(j + 1/2) / N`` under the
inverse of M (a smooth map, so the finite volumes keep their second order in 1/N).  The spacing
grows geometrically, at rate 1/ell, from ``h_seam = h_bulk / (1 + A)`` at the seam to the bulk
spacing ``h_bulk = 2 M(1/2) / N``; a fraction ``A ell / (1/2 + A ell)`` of the cells lies in
the layer.

:func:`resolution` picks the layer width, the grading and the number of cells from the control,
lambda and a tolerance (module :mod:`gaitsearch.full_model.solver` documents the measured
accuracy).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from gaitsearch.checks import integer, positive_number


@dataclass(frozen=True, eq=False)
class CellGrid:
    """Finite-volume cells on [-1/2, 1/2) with the seam y = +-1/2 a face.

    Attributes
    ----------
    faces : ndarray (N+1,)
        ``-1/2 = faces[0] < ... < faces[N] = 1/2``.
    y : ndarray (N,)
        Cell centres.
    hc : ndarray (N,)
        Cell widths (``sum = 1``).
    dc : ndarray (N,)
        ``dc[k] = y[k+1] - y[k]``; ``dc[N-1] = y[0] + 1 - y[N-1]`` across the seam.
    label : str
        How the grid was made (for tables).
    ell, A : float or None
        The grading of :func:`graded` (None: not from that family).
    dist : ndarray (N,)
        Distance of each centre to the nearer edge, ``1/2 - |y|``, to full relative precision
        where the grid was built from it (:func:`graded`); given or computed from y.
    """

    faces: np.ndarray
    y: np.ndarray
    label: str = ""
    ell: Optional[float] = None
    A: Optional[float] = None
    dist: Optional[np.ndarray] = field(default=None, repr=False)

    def __post_init__(self):
        f, y = np.asarray(self.faces, dtype=float), np.asarray(self.y, dtype=float)
        if f.ndim != 1 or y.shape != (f.size - 1,) or f.size < 9:
            raise ValueError("a CellGrid needs N >= 8 cells: faces (N+1,) and centres (N,)")
        if not (f[0] == -0.5 and f[-1] == 0.5 and np.all(np.diff(f) > 0)
                and np.all(y > f[:-1]) and np.all(y < f[1:])):
            raise ValueError("faces must increase from -1/2 to 1/2 with one centre per cell")
        d = 0.5 - np.abs(y) if self.dist is None else np.asarray(self.dist, dtype=float)
        if d.shape != y.shape or np.any(np.abs(d - (0.5 - np.abs(y))) > 1e-12):
            raise ValueError("dist must be 1/2 - |y| at every centre")
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "dist", d)

    @property
    def side(self) -> np.ndarray:
        """-1 for centres in the left half (y < 0), +1 in the right half: with :attr:`dist`,
        the centres as ``y = side (1/2 - dist)``."""
        return np.where(self.y < 0, -1.0, 1.0)

    @property
    def N(self) -> int:
        return self.y.size

    @property
    def hc(self) -> np.ndarray:
        return np.diff(self.faces)

    @property
    def dc(self) -> np.ndarray:
        return np.append(np.diff(self.y), self.y[0] + 1.0 - self.y[-1])

    @property
    def h_min(self) -> float:
        return float(self.hc.min())

    def with_cells(self, N) -> "CellGrid":
        """The grid of the same family (uniform, or graded with the same ell and A) with N
        cells: what refinement studies use."""
        if self.ell is not None:
            return graded(N, self.ell, self.A)
        if self.label == "uniform":
            return uniform(N)
        raise ValueError("only uniform and graded grids can be refined")

    def __repr__(self):
        return (f"CellGrid(N={self.N}, h_min={self.h_min:.3g}, h_max={self.hc.max():.3g}"
                + (f", {self.label}" if self.label else "") + ")")


def uniform(N) -> CellGrid:
    """N equal cells of width 1/N, centres ``-1/2 + (j + 1/2)/N``."""
    N = integer("Ny", N, 8)
    j = np.arange(N + 1)
    return CellGrid(faces=-0.5 + j / N, y=-0.5 + (j[:-1] + 0.5) / N, label="uniform")


def _inverse_monitor(target, A, ell):
    """d in [0, 1/2] with ``d + A ell (1 - e^{-d/ell}) = target`` (Newton from the left: M is
    increasing and concave with ``M(d) <= (1 + A) d``, so from ``target / (1 + A)`` the iterates
    increase monotonically to the root)."""
    d = np.array(target, dtype=float) / (1.0 + A)
    for _ in range(200):
        e = np.exp(-d / ell)
        step = (d + A * ell * (1.0 - e) - target) / (1.0 + A * e)
        d -= step
        if np.all(np.abs(step) <= 1e-16 * np.maximum(d, 1e-300) + 1e-300):
            break
    return d


def graded(N, ell, A) -> CellGrid:
    """N cells (N even) equidistributing ``m = 1 + A exp(-d/ell)`` (module docstring): spacing
    ``h_bulk / (1 + A)`` at the seam, growing at rate 1/ell to ``h_bulk``.

    ``A = 0`` is the uniform grid.  The grid is symmetric about y = 0, so reflection maps it
    onto itself.
    """
    N = integer("Ny", N, 8)
    if N % 2:
        raise ValueError(f"a graded grid needs an even number of cells, got {N}")
    ell = positive_number("ell (the layer width)", ell)
    A = float(A)
    if not (math.isfinite(A) and A >= 0):
        raise ValueError(f"A (the grading) must be a finite number >= 0, got {A!r}")
    total = 0.5 + A * ell * (1.0 - math.exp(-0.5 / ell))
    half = N // 2
    xi_f = np.arange(half + 1) / half                      # faces of the left half, seam first
    xi_c = (np.arange(half) + 0.5) / half
    d_f, d_c = _inverse_monitor(xi_f * total, A, ell), _inverse_monitor(xi_c * total, A, ell)
    d_f[0], d_f[-1] = 0.0, 0.5
    left_f, left_c = -0.5 + d_f, -0.5 + d_c
    faces = np.concatenate([left_f, -left_f[-2::-1]])
    y = np.concatenate([left_c, -left_c[::-1]])
    return CellGrid(faces=faces, y=y, label=f"graded ell={ell:.3g} A={A:.3g}", ell=ell, A=A,
                    dist=np.concatenate([d_c, d_c[::-1]]))
