"""Closed-form limits of the paper and the travelling/standing order parameter.

* lambda -> 0 (section VII, eq. (39); docs/paper-notes.md, note 1): the travelling
  wave ``s1 = (sqrt(2)/(2 pi)) sin(2 pi (2 pi t - y))`` has amplitude 1, C2 = 1/2 and
  ``P2 = 1/(4 pi)``.
* lambda -> infinity (section VIII, eq. (47) times sqrt(2); docs/paper-notes.md, note 2):
  a standing wave with amplitude 1, C2 -> 1/2 and
  ``P2 -> 1/(1/pi + 12 pi - 4 sqrt(1 + 8 pi^2))`` = 0.444447, approached from below.
* theta (section IX): the travelling/standing order parameter, defined in
  :mod:`gaitsearch.controls.waves` (``block``, ``theta_of_block``, ``theta`` are re-exported
  here); ``THETA_TRAVELLING = 1 - 1/sqrt(2)`` is its value for a pure travelling wave.
"""
from __future__ import annotations

import math

import numpy as np

from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.controls.control import Control
from gaitsearch.controls.waves import (  # noqa: F401  (re-exported)
    THETA_TRAVELLING, block, theta, theta_of_block)

P2_slow_turnover = 1.0 / (4.0 * math.pi)
"""``1/(4 pi)``: P2 of the optimum as lambda -> 0, the travelling wave of eq. (39)
(docs/paper-notes.md, note 1)."""
P2_fast_turnover = 1.0 / (1.0 / math.pi + 12.0 * math.pi - 4.0 * math.sqrt(1.0 + 8.0 * math.pi**2))
"""``1/(1/pi + 12 pi - 4 sqrt(1 + 8 pi^2))`` = 0.444447: P2 of the 8-coefficient ansatz's
optimum as lambda -> infinity, the standing wave of eq. (47) times sqrt(2) (docs/paper-notes.md,
note 2): the ansatz's plateau, not the optimum over every admissible control (which grows like
lambda^(1/4): :mod:`gaitsearch.asymptotics`)."""


def travelling_wave(basis: Basis | None = None, phase: float = 0.0) -> Control:
    """The lambda -> 0 optimum ``s1 = a sin(omega t - 2 pi y + phase)``, ``a = sqrt(2)/(2 pi)``,
    ``u1 = 0``, in ``basis`` (default: the paper's ansatz at omega = 4 pi^2).

    It moves towards +y with ``P2 = 1/(4 pi)``, C2 = 1/2 and amplitude 1 at lambda = 0 when
    omega = 4 pi^2 (docs/paper-notes.md, note 1)."""
    basis = basis or Basis()
    a = math.sqrt(2.0) / (2.0 * math.pi)
    # sin(wt - qy + p) = cos p (sin wt cos qy - cos wt sin qy) + sin p (cos wt cos qy + sin wt sin qy)
    rows = [("s", 1, "sin", 1, "cos", a * math.cos(phase)), ("s", 1, "cos", 1, "sin", -a * math.cos(phase)),
            ("s", 1, "cos", 1, "cos", a * math.sin(phase)), ("s", 1, "sin", 1, "sin", a * math.sin(phase))]
    return Control.from_modes(rows, basis.omega).in_basis(basis)


def standing_wave(basis: Basis | None = None) -> Control:
    """The lambda -> infinity optimum of eq. (47), normalised to amplitude 1
    (the printed protocol times sqrt(2), docs/paper-notes.md, note 2):
    ``(u1, s1) = phi(t) (A_u, A_s) sin(pi (1/4 - 2 y))``, ``phi = 2 sin(4 pi^2 t)``."""
    basis = basis or Basis()
    pi = math.pi
    r = math.sqrt(1 + 8 * pi**2)
    num = math.sqrt(1 + 4 * pi * (pi + 8 * pi**3 - r))
    A_u = num / (math.sqrt(2) * (1 + 4 * pi**2) * (4 * pi - r))
    A_s = num / (-2 * math.sqrt(2) * pi * (1 + 4 * pi**2))
    # sin(pi/4 - 2 pi y) = (cos 2 pi y - sin 2 pi y)/sqrt(2); phi = sqrt(2) * sqrt(2) sin(w t)
    c = 2.0 / math.sqrt(2.0)
    rows = []
    for field, A in (("s", A_s), ("u", A_u)):
        rows += [(field, 1, "sin", 1, "cos", c * A), (field, 1, "sin", 1, "sin", -c * A)]
    return Control.from_modes(rows, OMEGA_PAPER).in_basis(basis)
