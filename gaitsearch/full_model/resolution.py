"""The grid (Nt, cells) the full model uses by default, chosen from the control and lambda."""
from __future__ import annotations

from gaitsearch.full_model.grid import graded, uniform


def default_grid(ctrl, lam=0.0):
    """Placeholder: uniform (96 K, 320 L)."""
    return 96 * ctrl.basis.K, uniform(320 * max(ctrl.basis.L, 1))
