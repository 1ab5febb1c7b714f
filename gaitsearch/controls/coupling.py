"""Coupled actuation: one chemical drive a(y, t) for both the active stress and the turnover.

In the paper (arXiv:2405.09302) the active stress s1 and the chemical control u1 are independent
fields; its Conclusions ask whether they can be separated at all, since in a crawling cell both
are driven by the same ATP hydrolysis.  The simplest coupled model ties them to one drive a:

    s1 = cos(phi) a,        tau d_t u1 + u1 = sin(phi) a,

so that in time harmonic k (frequency k omega), with ``s1 = Re sum_k S_k(y) e^{i k omega t}`` and
likewise u1 and a,

    S_k = cos(phi) A_k,     U_k = sin(phi) A_k / (1 + i k omega tau).

The coupling angle phi in [-pi/2, pi/2] says how the drive is shared (phi = 0: mechanics only,
phi = +-pi/2: chemistry only; its sign, whether contraction raises or lowers the turnover
drive); tau >= 0 is the chemical response time (tau = 0: instantaneous; tau -> infinity filters
the chemistry out).  The drive has zero time and space mean, like every admissible control
(eq. (17)).  Per harmonic the map a -> (s1, u1) is linear and the same at every y, so the coupled
controls are a linear subspace of the admissible ones, with u1/s1 the complex ratio
``tan(phi) / (1 + i k omega tau)``: u1 follows s1 in phase or lags it by less than a quarter
period (up to the sign of phi).

A Fourier drive is held as the ``s`` field of a control of a mechanical-only basis
(:func:`drive_basis`, ``fields="s"``: one coefficient per (k, time, l, space) mode of a);
:func:`drive_matrix` maps its coefficients onto those of the (s1, u1) control in the basis
``fields="su"`` of the same L, K and omega.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import sparse

from gaitsearch.checks import WrongType, real_number
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control

__all__ = ["Coupling", "drive_basis", "drive_matrix", "control_from_drive", "check_coupling"]

HALF_PI = math.pi / 2


@dataclass(frozen=True)
class Coupling:
    """One drive a for both controls: ``s1 = cos(phi) a``, ``tau d_t u1 + u1 = sin(phi) a``.

    Parameters
    ----------
    phi : float in [-pi/2, pi/2]
        Coupling angle: 0 is mechanics only (u1 = 0), +-pi/2 chemistry only (s1 = 0).
    tau : float >= 0, finite
        Chemical response time, in the time unit of the model (the period is 2 pi / omega).

    Examples
    --------
    >>> import math, gaitsearch as gs
    >>> c = gs.Coupling(phi=math.pi / 4, tau=0.0)
    >>> c.mechanical, round(c.chemical(1, 4 * math.pi**2).real, 12)
    (0.7071067811865476, 0.707106781187)
    """

    phi: float
    tau: float = 0.0

    def __post_init__(self):
        phi = real_number("phi", self.phi)
        tau = real_number("tau", self.tau)
        if not (math.isfinite(phi) and -HALF_PI <= phi <= HALF_PI):
            raise ValueError(f"phi must be a coupling angle in [-pi/2, pi/2], got {self.phi!r}")
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"tau must be a finite response time >= 0, got {self.tau!r}")
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "tau", tau)

    @property
    def mechanical(self) -> float:
        """``cos(phi)``, exactly 0 at phi = +-pi/2 (where the stress is off and u1 may jump at
        the edges as in the chemistry-only problem)."""
        return 0.0 if abs(self.phi) == HALF_PI else math.cos(self.phi)

    @property
    def chemical_gain(self) -> float:
        """``sin(phi)``, exactly 0 at phi = 0 and +-1 at phi = +-pi/2."""
        return math.copysign(1.0, self.phi) if abs(self.phi) == HALF_PI else math.sin(self.phi)

    def chemical(self, k, omega) -> complex:
        """``U_k / A_k = sin(phi) / (1 + i k omega tau)``: the transfer of harmonic k."""
        return self.transfer(k * omega)

    def transfer(self, Omega) -> complex:
        """``U / A = sin(phi) / (1 + i Omega tau)`` at the angular frequency Omega."""
        return self.chemical_gain / complex(1.0, Omega * self.tau)

    def ratio(self, k, omega) -> complex:
        """``U_k / S_k = tan(phi) / (1 + i k omega tau)`` (infinite at phi = +-pi/2)."""
        if self.mechanical == 0.0:
            return complex(math.inf, 0.0)
        return self.chemical(k, omega) / self.mechanical

    def describe(self) -> str:
        return f"coupled phi={self.phi:.6g} tau={self.tau:.6g}"

    def to_dict(self) -> dict:
        return {"phi": self.phi, "tau": self.tau}

    @classmethod
    def from_dict(cls, d) -> "Coupling":
        """The coupling of :meth:`to_dict`'s dict (ValueError naming a missing or unknown key)."""
        if not isinstance(d, dict):
            raise WrongType(f"a coupling must be a dict with phi and tau, got {d!r}")
        unknown = [k for k in d if k not in ("phi", "tau")]
        if unknown or "phi" not in d:
            raise ValueError(f"a coupling dict has keys phi and tau (tau optional), got {d!r}")
        return cls(**d)


def check_coupling(coupling):
    """``coupling`` itself (a :class:`Coupling` or None); WrongType for anything else."""
    if coupling is None or isinstance(coupling, Coupling):
        return coupling
    raise WrongType("coupling must be a gaitsearch.Coupling(phi, tau) or None, got "
                    f"{type(coupling).__name__} {coupling!r}")


def drive_basis(basis: Basis) -> Basis:
    """The basis of the drive a for the control basis ``basis``: ``fields="s"`` with the same
    L, K and omega (a mode of a is held where that basis holds s1).  ``basis`` must span both
    controls (``fields="su"``) without the uniform chemical mode (a has zero spatial mean)."""
    if not isinstance(basis, Basis):
        raise WrongType(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    if basis.fields != "su" or basis.u_mean:
        raise ValueError("a coupled control has both fields and no uniform mode: the basis "
                         f"must have fields='su' and u_mean=False, got {basis.describe()}")
    return Basis(L=basis.L, K=basis.K, omega=basis.omega, fields="s")


def drive_matrix(basis: Basis, coupling: Coupling) -> sparse.csr_matrix:
    """Sparse (basis.size, drive.size) matrix M with ``x = M a``: the coefficients x of the
    (s1, u1) control in ``basis`` of the drive coefficients a in :func:`drive_basis`.

    A drive mode ``c cos(k omega t) + d sin(k omega t)`` (one (l, space)) has ``A_k = c - i d``;
    ``U_k = g A_k`` with ``g = gr + i gi`` (:meth:`Coupling.chemical`) is
    ``(gr c + gi d) cos + (gr d - gi c) sin``, and ``S_k = cos(phi) A_k``.
    """
    drive = drive_basis(basis)
    _, k, tm, l, sp = drive.index_arrays
    rows, cols, vals = [], [], []
    time = ("cos", "sin")
    for j in range(drive.size):
        kk, t, ll, s = int(k[j]), time[tm[j]], int(l[j]), time[sp[j]]
        g = coupling.chemical(kk, basis.omega)
        same, other = (g.real, -g.imag) if t == "cos" else (g.real, g.imag)
        for field, tt, v in (("s", t, coupling.mechanical), ("u", t, same),
                             ("u", time[1 - tm[j]], other)):
            if v != 0.0:
                rows.append(basis.index(field, kk, tt, ll, s))
                cols.append(j)
                vals.append(v)
    return sparse.csr_matrix((vals, (rows, cols)), shape=(basis.size, drive.size))


def control_from_drive(drive: Control, coupling: Coupling) -> Control:
    """The (s1, u1) control of a drive given as the ``s`` field of a mechanical-only control
    (:func:`drive_basis`), in the basis ``fields="su"`` of the same L, K, omega."""
    if not isinstance(drive, Control) or drive.basis.fields != "s":
        raise ValueError("the drive must be a gaitsearch.Control of a basis with fields='s' "
                         "(a held in the s field)")
    b = drive.basis
    basis = Basis(L=b.L, K=b.K, omega=b.omega, fields="su")
    return Control(basis, drive_matrix(basis, check_coupling(coupling)) @ drive.coeffs)

