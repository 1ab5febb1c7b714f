"""The quasi-static limit omega -> 0 as a problem of its own, and the sup over omega.

Derivation (harmonic k has Omega = k omega; every term below is from eq. (21), eq. (23),
eq. (28), eqs. (26) and (27) as written in :mod:`gaitsearch.weak.spectral.solver`):

1. **Which terms survive.**  In ``kappa W - W'' = i Omega S + lam (S + U)``, kappa = i Omega +
   lam, the terms ``i Omega W`` (d_t w1) and ``i Omega S`` (d_t s1) are O(Omega) relative to the
   others when lam > 0, so at fixed control amplitudes (S, U) the limit is the static response
   ``W = lam (1 - d_yy / lam)^(-1)... ``, in Fourier ``W = lam (S + U) / (q^2 + lam)``,
   ``Z = W - S - U = -q^2 (S + U) / (q^2 + lam)``.  No rescaling is needed: at fixed amplitude the
   costs, the amplitude and P2 all have finite, non-zero limits, because every term of R in eq.
   (26) is an *instantaneous* quadratic expression of the fields (the velocity is
   not a geometric 1-form in shape space, so it does not vanish with the rate).  The forms are
   analytic in Omega and even in it (Omega -> -Omega is complex conjugation of the time
   amplitudes, which maps controls onto controls), so the optimum approaches its limit like
   ``omega^2`` (measured: ``P2*(omega) - P2*(0) ~ 5e-6`` at ``omega = 1e-3 (4 pi^2)``, lam = 1).
2. **The limit problem** is the static problem: real operators, so the real and imaginary parts
   of the time amplitudes decouple into two copies of the same real QCQP and the optimum is a
   static pattern modulated in time, ``(s1, u1) = (s(y), u(y)) cos(omega t)``.  Harmonics do not
   mix (time averages pair equal frequencies), and at omega = 0 all harmonics are the same
   problem: K > 1 gains nothing in the limit.
3. **Costs in the limit**: ``C2 = sum_l lam q^2 / (q^2 + lam) |S_l + U_l|^2 / 2`` (the mechanical
   and chemical parts add up to a form of ``s1 + u1`` only), so by Cauchy-Schwarz the largest C2
   at unit amplitude in mode q is ``lam (1 + q^2) / (q^2 + lam)``: decreasing in q for lam < 1,
   hence the limit problem is feasible at C2 = 1/2 iff ``lam >= lam_c = 4 pi^2 / (1 + 8 pi^2)``
   = 0.49374 (:data:`LAM_FEASIBLE`); at lam = 0 the static cost vanishes identically and the
   problem is infeasible for small omega (C2 = O(omega^2)).

Computation: the limit forms are the exact spectral forms evaluated at
``omega = OMEGA_STATIC = 1e-150``, where every Omega-dependent term lies below round-off
relative to its Omega = 0 value (``i Omega`` enters only added to ``q^2 + lam >= 4 pi^2``);
the tests check them against :func:`gaitsearch.weak.spectral.solver.evaluate_spectra` called with
Omega = 0 exactly, and against the real (cos-in-time) half of the basis.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.optimization.certified import Infeasible, optimize

__all__ = ["OMEGA_STATIC", "LAM_FEASIBLE", "static_max_cost", "static_basis", "static_optimum",
           "omega_scan", "sup_over_omega"]

OMEGA_STATIC = 1e-150
"""The frequency at which the exact forms are the Omega = 0 forms to round-off."""

LAM_FEASIBLE = 4 * math.pi**2 / (1 + 8 * math.pi**2)
"""Smallest lam at which the static problem reaches C2 = 1/2 at unit amplitude (step 3)."""


def static_max_cost(lam, L):
    """Largest C2 at unit amplitude of the static problem with spatial modes 1..L (step 3)."""
    q2 = (2 * math.pi * np.arange(1, L + 1)) ** 2
    return float(np.max(lam * (1 + q2) / (q2 + lam)))


def static_basis(L, K=1) -> Basis:
    """The Fourier basis of the limit problem (omega = :data:`OMEGA_STATIC`)."""
    return Basis(L=L, K=K, omega=OMEGA_STATIC)


def static_optimum(lam, L):
    """Certified optimum of the limit problem in the Fourier basis with modes 1..L."""
    return optimize(static_basis(L), lam)


def _P2(lam, L, omega, K=1):
    try:
        return optimize(Basis(L=L, K=K, omega=omega), lam).P2
    except Infeasible:
        return math.nan


def omega_scan(lam, L, omegas, K=1):
    """Certified optima P2*(omega) for each omega (NaN where C2 = 1/2 is out of reach)."""
    return np.array([_P2(lam, L, float(w), K) for w in omegas])


def sup_over_omega(lam, L=16, K=1, omegas=None, xtol=1e-3):
    """The sup over omega > 0 of the certified Fourier optimum, with its argmax.

    Scans ``omegas`` (default 4 pi^2 x 10^(-4 ... 2), 25 points) and the limit problem; when the
    largest value is the limit's (the scan increasing towards omega -> 0), the answer is
    ``argmax = 0.0`` ("omega -> 0"); otherwise Brent's method on log omega refines the interior
    maximum around the best grid point to ``xtol`` in log omega.

    Returns ``dict(P2, omega, limit, scan)``; ``omega = 0.0`` means the sup is the limit.
    """
    if omegas is None:
        omegas = OMEGA_PAPER * np.logspace(-4, 2, 25)
    omegas = np.asarray(omegas, dtype=float)
    scan = omega_scan(lam, L, omegas, K)
    limit = _P2(lam, L, OMEGA_STATIC, K)
    if not np.any(np.isfinite(scan)):
        raise Infeasible(f"C2 = 1/2 is out of reach at lam = {lam:g} on the whole omega scan")
    i = int(np.nanargmax(scan))
    if math.isfinite(limit) and limit >= scan[i]:
        return dict(P2=limit, omega=0.0, limit=limit, scan=scan)
    lo = math.log(omegas[max(i - 1, 0)])
    hi = math.log(omegas[min(i + 1, len(omegas) - 1)])
    res = minimize_scalar(lambda t: -np.nan_to_num(_P2(lam, L, math.exp(t), K), nan=-1e300),
                          bounds=(lo, hi), method="bounded", options=dict(xatol=xtol))
    best, w = (-res.fun, math.exp(res.x)) if -res.fun >= scan[i] else (scan[i], omegas[i])
    return dict(P2=float(best), omega=float(w), limit=limit, scan=scan)
