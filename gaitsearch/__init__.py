"""gaitsearch: optimal gaits of the 1D chemo-mechanical crawler (Recho & Truskinovsky).

Public names (shared/API.md): :class:`Basis`, :class:`Control`, :func:`evaluate`,
:func:`optimize`, :func:`random_search`, :mod:`limits`, :mod:`units`, :mod:`full_model`.
"""
from . import full_model, limits, search, units, waves
from .basis import OMEGA_PAPER, Basis
from .control import Control
from .evaluation import Evaluation, evaluate
from .optimize import optimize
from .search import random_search

__version__ = "0.1.0"
__all__ = ["Basis", "Control", "Evaluation", "evaluate", "optimize", "random_search", "limits",
           "units", "waves", "full_model", "search", "OMEGA_PAPER"]
