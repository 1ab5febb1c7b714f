"""The values of the functionals (:class:`Values`) and the result of an evaluation
(:class:`Evaluation`), shared by the spectral and FD routes and by the optimiser's gaits."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Optional

import pandas as pd

from gaitsearch.controls.control import Control

__all__ = ["Values", "Evaluation"]


@dataclass(frozen=True)
class Values:
    """P2 (eq. (27)), C2_mech and C2_chem (eq. (23)) and the amplitude (eq. (28)) of
    one control."""

    P2: float
    C2_mech: float
    C2_chem: float
    amplitude: float

    @property
    def C2(self) -> float:
        """Total cost C2 = C2_mech + C2_chem (eq. (23))."""
        return self.C2_mech + self.C2_chem


@dataclass(frozen=True)
class Evaluation(Values):
    """Weak-actuation functionals of one control at one lambda.

    Attributes
    ----------
    P2 : float
        Mean velocity at second order, ``-d_y <w2>`` at the seam (eq. (27)).
    C2_mech, C2_chem : float
        ``<mean(d_y w1 d_y s1)>`` and ``lam <mean(u1 (s1 + u1 - w1))>`` (eq. (23)).
    amplitude : float
        ``<mean(f1**2 + u1**2)>`` (eq. (28)), f1 = -d_y s1.
    lam : float
    method : str
    grid : tuple or None
        (Nt, Ny) of the finite-difference grid, or ``(None, Ny)`` for the spectral solver.
    error_estimate : float
        Bound on the absolute error of P2, C2_mech, C2_chem divided by the amplitude
        (0 for the exact spectral solver, round-off aside).
    round_off : float
        The round-off floor of P2 (absolute; the spectral solver's, 0 where not computed).
        A P2 at or below it is returned as 0 (:func:`gaitsearch.diagnostics.at_floor`).
    """

    lam: float
    method: str
    grid: tuple
    error_estimate: float = 0.0
    control: Optional[Control] = field(default=None, repr=False, compare=False)
    _fields: Optional[Callable[..., Any]] = field(default=None, repr=False, compare=False)
    round_off: float = field(default=0.0, repr=False, compare=False)

    def V1(self, Nt=128):
        """``(t, V1)``: first-order edge velocity over one period (eq. (22))."""
        return self._fields("V1", Nt=Nt)

    def w1(self, Nt=64, Ny=64):
        """``(t, y, w1)``: the first-order field on a grid, shape (Nt, Ny)."""
        return self._fields("w1", Nt=Nt, Ny=Ny)

    def w2_mean(self, Ny=128):
        """``(y, <w2>)``: the time-averaged second-order field (eq. (26)); at
        lam = 0 its spatial mean is set to zero (it is not determined there)."""
        return self._fields("w2", Ny=Ny)

    def as_dict(self) -> dict:
        return dict(P2=self.P2, C2=self.C2, C2_mech=self.C2_mech, C2_chem=self.C2_chem,
                    amplitude=self.amplitude, lam=self.lam, method=self.method,
                    error_estimate=self.error_estimate)

    def to_frame(self) -> pd.DataFrame:
        """One-row DataFrame of :meth:`as_dict` (``pd.concat`` a list of them for a table)."""
        return pd.DataFrame([self.as_dict()])
