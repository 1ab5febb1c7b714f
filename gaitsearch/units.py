"""Dimensional parameters of section III and the dimensional velocity.

Space is measured in units of L, time in ``xi L^2 / E``, so a nondimensional velocity V maps to
``V E / (xi L)``; the turnover ratio is eq. (16), ``lambda = xi psi_tilde^2 L^2 / (nu E^2)``.
"""
from __future__ import annotations

from gaitsearch.checks import positive_number


def _positive(**kw):
    for name, v in kw.items():
        positive_number(name, v)


def lam_from_dimensional(xi, psi_tilde, L, nu, E) -> float:
    """lambda of eq. (16) from friction xi, chemical energy psi_tilde, length L, turnover
    kinetic coefficient nu and Young modulus E."""
    _positive(xi=xi, psi_tilde=psi_tilde, L=L, nu=nu, E=E)
    return xi * psi_tilde**2 * L**2 / (nu * E**2)


def time_scale(xi, L, E) -> float:
    """The friction time ``xi L^2 / E`` used to make time nondimensional."""
    _positive(xi=xi, L=L, E=E)
    return xi * L**2 / E


def dimensional_velocity(P2, eps, E, xi, L) -> float:
    """Mean crawling speed ``eps^2 P2 E / (xi L)`` of a gait of performance P2 at amplitude eps."""
    _positive(E=E, xi=xi, L=L)
    return eps**2 * P2 * E / (xi * L)
