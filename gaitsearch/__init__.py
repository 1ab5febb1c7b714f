"""gaitsearch: optimal gaits of the 1D chemo-mechanical crawler (Recho & Truskinovsky).

Public names (shared/API.md): :class:`Basis`, :class:`Control`, :func:`evaluate`,
:mod:`limits`, :mod:`units`.
"""
from . import limits, units
from .basis import OMEGA_PAPER, Basis
from .control import Control
from .evaluation import Evaluation, evaluate

__version__ = "0.1.0"
__all__ = ["Basis", "Control", "Evaluation", "evaluate", "limits", "units", "OMEGA_PAPER"]
