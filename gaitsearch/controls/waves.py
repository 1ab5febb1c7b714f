"""Travelling versus standing: two measures of a multimode gait.

Each (k, l >= 1) component of a field is a sum of two travelling waves,

    Re[e^{i Omega t} (A+ e^{i q y} + A- e^{-i q y})]
        = |A-| cos(Omega t - q y + arg A-)  (prograde: moves towards +y)
        + |A+| cos(Omega t + q y + arg A+)  (retrograde),

with Omega = k omega, q = 2 pi l and A+- the amplitudes of :attr:`Basis.synthesis`.

* **theta** (section IX; docs/paper-notes.md, note 10; :func:`theta`, :func:`theta_of_block`):
  per block, ``1 - sigma_max(S)/|S|_F`` for the
  2x2 coefficient block S (rows time cos/sin, columns space cos/sin).  The singular values of S
  are ``|A+| + |A-|`` and ``||A+| - |A-||``, so ``theta = 1 - (|A+| + |A-|)/sqrt(2 (|A+|^2 +
  |A-|^2))``: 1 - 1/sqrt(2) for a pure travelling wave, 0 for a standing one.
* **travelling fraction** per block, ``tau = ||A-|^2 - |A+|^2| / (|A-|^2 + |A+|^2)`` in [0, 1]:
  the share of the block's energy not paired into a standing wave (1 travelling, 0 standing).
  The two are tied block by block: ``theta = 1 - sqrt((1 + sqrt(1 - tau^2))/2)``.  The signed
  version ``(|A-|^2 - |A+|^2)/(...)`` says the direction (+1 prograde).

For a gait, both are energy-weighted over blocks, the weight of a block being its share
``|A+|^2 + |A-|^2`` of the field's energy; a uniform chemical mode (l = 0) counts as standing.
"""
from __future__ import annotations

import math

import numpy as np

from gaitsearch.controls.control import Control

THETA_TRAVELLING = 1.0 - 1.0 / math.sqrt(2.0)
"""theta of a pure travelling wave (a standing wave has 0)."""


def block(ctrl: Control, k: int = 1, l: int = 1, field: str = "s") -> np.ndarray:
    """2x2 coefficient block of one (k, l): rows time (cos, sin), columns space (cos, sin)."""
    b = ctrl.basis
    return np.array([[ctrl.coeffs[b.index(field, k, tm, l, sp)] for sp in ("cos", "sin")]
                     for tm in ("cos", "sin")])


def theta_of_block(S) -> float:
    """``1 - sigma_max(S)/|S|_F`` for a 2x2 block; ValueError for a zero block (no wave)."""
    S = np.asarray(S, dtype=float)
    if S.shape != (2, 2) or not np.all(np.isfinite(S)):
        raise ValueError(f"theta needs a finite 2x2 block, got {S!r}")
    norm = np.linalg.norm(S)
    if norm == 0:
        raise ValueError("theta is undefined for a zero block: there is no wave to classify")
    return float(1.0 - np.linalg.svd(S, compute_uv=False)[0] / norm)


def theta(ctrl: Control, k: int = 1, l: int = 1, field: str = "s") -> float:
    """The order parameter of section VIII from the (k, l) block of s1 (or of u1)."""
    return theta_of_block(block(ctrl, k, l, field))


def block_energies(ctrl: Control, field: str = "s"):
    """Per (k, l) arrays ``(E_pro, E_retro)`` = ``(|A-|^2, |A+|^2)``, shape (K, L+1), l = 0..L."""
    A = ctrl.spectrum["su".index(field)]          # (K, 2L+1), l = -L..L
    L = ctrl.basis.L
    pro = np.abs(A[:, L::-1]) ** 2                  # A_{-l}, l = 0..L
    retro = np.abs(A[:, L:]) ** 2                   # A_{+l}
    retro[:, 0] = 0.0                               # l = 0: one uniform amplitude, no direction
    return pro, retro


def travelling_fraction(ctrl: Control, field: str = "s", signed: bool = False) -> float:
    """Energy-weighted travelling fraction of ``field`` (ValueError for a zero field)."""
    pro, retro = block_energies(ctrl, field)
    energy = pro + retro
    total = _total(energy, field)
    diff = (pro - retro)[:, 1:]          # l = 0 energy stays in the total: it counts as standing
    value = diff.sum() if signed else np.abs(diff).sum()
    return float(value / total)


def theta_weighted(ctrl: Control, field: str = "s") -> float:
    """Energy-weighted mean over blocks of the section-VIII theta (ValueError for a zero field)."""
    pro, retro = block_energies(ctrl, field)
    energy = pro + retro
    total = _total(energy, field)
    with np.errstate(invalid="ignore", divide="ignore"):
        th = 1.0 - (np.sqrt(pro) + np.sqrt(retro)) / np.sqrt(2.0 * energy)
    th[:, 0] = 0.0
    th = np.where(energy > 0, th, 0.0)
    return float((energy * th).sum() / total)


def _total(energy, field):
    total = energy.sum()
    if total == 0:
        raise ValueError(f"the {field} field is zero: no wave to classify")
    return total


def dominant_block(ctrl: Control, field: str = "s"):
    """(k, l) of the block holding most of ``field``'s energy."""
    pro, retro = block_energies(ctrl, field)
    k, l = np.unravel_index(np.argmax(pro + retro), pro.shape)
    return int(k) + 1, int(l)
