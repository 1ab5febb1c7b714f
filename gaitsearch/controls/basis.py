"""Space-time control bases: which modes a control may use, and in which order.

A mode ``(field, k, time, l, space)`` is the function ``time(omega*k*t) * space(2*pi*l*y)``
added to ``field`` (``"s"``, the active-stress potential s1, or ``"u"``, the chemical control
u1 = mu1 * rho_tilde).  ``k >= 1`` is the temporal harmonic of ``omega``; ``l >= 1`` the spatial
mode on the body ``y in [-1/2, 1/2]``.  ``l = 0`` is the spatially uniform chemical mode (space
"cos" only), which lies outside the paper's admissible controls (eq. (17) asks for a zero
spatial mean of mu) and is therefore off unless ``u_mean=True``.

Coefficient order: field ("s" then "u"), then k, then time ("cos", "sin"), then l, then space
("cos", "sin").  For ``Basis(L=1, K=1)`` this is the paper's eq. (48) order
``s_cc, s_cs, s_sc, s_ss, u_cc, u_cs, u_sc, u_ss`` (first letter time, second space).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd
from scipy import sparse

from gaitsearch import memory
from gaitsearch.checks import integer, positive_number

OMEGA_PAPER = 4.0 * math.pi**2
"""The paper's frequency omega = 4 pi^2 (the time factor of section IX; at lambda = 0 the
travelling wave's, docs/paper-notes.md, note 1): the default of every basis and optimum."""
FIELDS = ("s", "u")
TRIG = ("cos", "sin")


@dataclass(frozen=True)
class Basis:
    """Spatial modes 1..L and temporal harmonics 1..K of omega, for the fields named.

    Parameters
    ----------
    L : int
        Highest spatial mode (``space(2*pi*l*y)``, l = 1..L).
    K : int
        Highest temporal harmonic (``time(k*omega*t)``, k = 1..K).
    omega : float
        Fundamental angular frequency; the period is ``T = 2*pi/omega``.  The paper uses
        ``4*pi**2`` (so that omega equals the diffusive rate of mode l = 1).
    u_mean : bool
        Add the spatially uniform chemical mode l = 0 (an extension beyond eq. (17)).
    fields : {"su", "s", "u"}
        Which controls the basis spans: both, mechanical only, chemical only.

    Examples
    --------
    >>> Basis().size          # the paper's 8-coefficient ansatz, eq. (48)
    8
    """

    L: int = 1
    K: int = 1
    omega: float = OMEGA_PAPER
    u_mean: bool = False
    fields: str = "su"

    def __post_init__(self):
        L = integer("L", self.L, -2**62)
        if L < (0 if self.u_mean is True else 1):
            raise ValueError(f"L must be >= 1 (L = 0 is allowed only with u_mean=True), got {L}")
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "K", integer("K", self.K, 1))
        if self.fields not in ("su", "s", "u"):
            raise ValueError(f"fields must be 'su', 's' or 'u', got {self.fields!r}")
        object.__setattr__(self, "omega", positive_number("omega", self.omega))
        if not isinstance(self.u_mean, (bool, np.bool_)):
            raise TypeError(f"u_mean must be True or False, got {self.u_mean!r}")
        object.__setattr__(self, "u_mean", bool(self.u_mean))
        if self.u_mean and "u" not in self.fields:
            raise ValueError("u_mean=True needs the chemical field: fields must contain 'u'")

    # --- layout -------------------------------------------------------------------------
    @cached_property
    def _table(self):
        memory.require(f"the coefficient table of {self.describe()} ({self.size} "
                       "coefficients)", memory.table_bytes(self.size), "use a smaller L or K")
        rows = []
        for field in self.fields:
            for k in range(1, self.K + 1):
                for time in TRIG:
                    if field == "u" and self.u_mean:
                        rows.append((field, k, time, 0, "cos"))
                    for l in range(1, self.L + 1):
                        for space in TRIG:
                            rows.append((field, k, time, l, space))
        return rows

    @property
    def size(self) -> int:
        """Number of coefficients (counted, not listed: estimates of large bases need it)."""
        per_k = {f: 4 * self.L + (2 if f == "u" and self.u_mean else 0) for f in self.fields}
        return self.K * sum(per_k.values())

    @property
    def labels(self) -> pd.DataFrame:
        """One row per coefficient, in order: field, k, time, l, space."""
        return pd.DataFrame(self._table, columns=["field", "k", "time", "l", "space"])

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega

    @cached_property
    def index_arrays(self):
        """Integer arrays (field, k, time, l, space) per coefficient; 0/1 for names."""
        t = self._table
        return (
            np.array([FIELDS.index(r[0]) for r in t]),
            np.array([r[1] for r in t]),
            np.array([TRIG.index(r[2]) for r in t]),
            np.array([r[3] for r in t]),
            np.array([TRIG.index(r[4]) for r in t]),
        )

    def index(self, field, k, time, l, space) -> int:
        """Position of one mode in the coefficient vector (KeyError if absent)."""
        try:
            return self._positions[(field, k, time, l, space)]
        except KeyError:
            raise KeyError(f"mode {(field, k, time, l, space)} is not in {self.describe()}") from None

    @cached_property
    def time_partner(self) -> np.ndarray:
        """Index of the same mode with the other time function (cos <-> sin), per coefficient:
        a time shift rotates each such pair (see :meth:`Control.time_shifted`)."""
        p = np.array([self._positions[(r[0], r[1], TRIG[1 - TRIG.index(r[2])], r[3], r[4])]
                      for r in self._table], dtype=int)
        p.setflags(write=False)
        return p

    @cached_property
    def _positions(self):
        return {row: i for i, row in enumerate(self._table)}

    @property
    def extension(self) -> bool:
        """True if the basis leaves the paper's admissible controls (uniform chemical mode)."""
        return self.u_mean

    def describe(self) -> str:
        """Short text such as ``'su L=1 K=1 omega=39.4784'``; extensions say so."""
        text = f"{self.fields} L={self.L} K={self.K} omega={self.omega:.6g}"
        if self.u_mean:
            text += " +u_mean (extension: uniform chemical mode, outside eq. (17))"
        return text

    def to_dict(self) -> dict:
        return {"L": self.L, "K": self.K, "omega": self.omega, "u_mean": self.u_mean,
                "fields": self.fields}

    @classmethod
    def from_dict(cls, d) -> "Basis":
        """The basis of :meth:`to_dict`'s dict; L, K and omega required, values checked as in
        the constructor (no conversions: ``"false"`` or ``1.7`` are refused)."""
        if not isinstance(d, dict):
            raise TypeError(f"a basis must be a dict with L, K, omega, u_mean, fields; got {d!r}")
        keys = ("L", "K", "omega", "u_mean", "fields")
        unknown = [k for k in d if k not in keys]
        if unknown:
            raise ValueError(f"unknown basis key {unknown[0]!r}; a basis has {', '.join(keys)}")
        missing = [k for k in keys[:3] if k not in d]
        if missing:
            raise ValueError(f"the basis is missing {', '.join(map(repr, missing))}")
        return cls(**d)

    @cached_property
    def synthesis(self):
        """Complex synthesis matrix G, shape (2, K, 2L+1, size).

        ``A = G @ x`` gives the complex amplitudes of a real field,
        ``field(t, y) = Re sum_k e^{i k omega t} sum_{l=-L..L} A[f, k-1, l+L] e^{2 pi i l y}``,
        with f = 0 for s and 1 for u.  For one (k, l >= 1) block with coefficients
        (cc, cs, sc, ss) = (a, b, c, d): ``A_{+l} = ((a - d) - i(b + c))/2`` and
        ``A_{-l} = ((a + d) + i(b - c))/2``; for l = 0, ``A_0 = cc - i sc``.
        """
        memory.require(f"the synthesis matrix of {self.describe()}",
                       memory.synthesis_bytes(self.size, self.K, self.L))
        G = self.synthesis_sparse.toarray().reshape(2, self.K, 2 * self.L + 1, self.size)
        G.setflags(write=False)
        return G

    @cached_property
    def synthesis_sparse(self):
        """:attr:`synthesis` as a sparse matrix of shape (2 K (2L+1), size) (CSR): each basis
        vector holds two modes (one for l = 0), so it takes O(size) memory where the dense
        matrix takes O(size L)."""
        f, k, tm, l, sp = self.index_arrays
        # weights for (time, space) = (cos,cos), (cos,sin), (sin,cos), (sin,sin)
        plus = {(0, 0): 0.5, (0, 1): -0.5j, (1, 0): -0.5j, (1, 1): -0.5}
        minus = {(0, 0): 0.5, (0, 1): 0.5j, (1, 0): -0.5j, (1, 1): 0.5}
        key = list(zip(tm.tolist(), sp.tolist()))
        zero = l == 0
        w_plus = np.array([plus[t] for t in key])
        w_minus = np.array([minus[t] for t in key])
        w_plus[zero] = np.where(tm[zero] == 0, 1.0, -1.0j)
        base = (f * self.K + k - 1) * (2 * self.L + 1) + self.L
        cols = np.arange(self.size)
        keep = ~zero
        rows = np.concatenate([base + l, (base - l)[keep]])
        vals = np.concatenate([w_plus, w_minus[keep]])
        shape = (2 * self.K * (2 * self.L + 1), self.size)
        return sparse.csr_matrix((vals, (rows, np.concatenate([cols, cols[keep]]))), shape=shape)
