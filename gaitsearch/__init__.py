"""gaitsearch: optimal gaits of the 1D chemo-mechanical crawler of arXiv:2405.09302.

Public names: :class:`Basis`, :class:`SegmentBasis` (the edge-resolving control space, accepted
wherever a Basis is), :class:`Control`, :class:`SegmentControl`, :class:`Coupling` (one drive
for both controls: the ``coupling=`` of :func:`optimize`, :func:`continuum_optimum` and
:func:`random_search`), :func:`evaluate`,
:func:`optimize`, :func:`random_search`, :func:`continuum_optimum`, :mod:`limits`, :mod:`units`, :mod:`full_model`.

Layout: ``controls/`` (bases, controls, symmetries, wave measures), ``weak/`` (the
weak-actuation problem: the one definition of the functionals, spectral and finite-difference
solvers, quadratic forms, ``evaluate``), ``optimization/`` (QCQP, certified and local optima,
lambda scans), ``search/`` (samplers, constraint set, strategies, driver), ``full_model/``
(the nonlinear model), ``sweep/`` (resumable sweeps), and at the top the CLI, input checks,
closed-form limits, units and provenance.

Every public name is imported on first use (module ``__getattr__``): ``import gaitsearch``
costs no more than its dependencies, and a script that never touches the full model never
imports it (benchmarks/bench_import.py measures both).
"""
import importlib
from typing import TYPE_CHECKING

from gaitsearch._lazy import submodules
from gaitsearch._version import __version__

_submodule = submodules(__name__)

if TYPE_CHECKING:       # what __getattr__ imports, spelled out for readers and type checkers
    from gaitsearch import full_model, limits, search, units, weak
    from gaitsearch.controls import waves
    from gaitsearch.controls.basis import OMEGA_PAPER, Basis
    from gaitsearch.controls.control import Control
    from gaitsearch.controls.coupling import Coupling
    from gaitsearch.optimization.certified import optimize
    from gaitsearch.optimization.continuum import continuum_optimum
    from gaitsearch.search.driver import random_search
    from gaitsearch.weak.evaluation import Evaluation, evaluate
    from gaitsearch.weak.segment.basis import SegmentBasis
    from gaitsearch.weak.segment.control import SegmentControl

_ATTRIBUTES = {
    "Basis": "gaitsearch.controls.basis",
    "OMEGA_PAPER": "gaitsearch.controls.basis",
    "Control": "gaitsearch.controls.control",
    "Coupling": "gaitsearch.controls.coupling",
    "optimize": "gaitsearch.optimization.certified",
    "continuum_optimum": "gaitsearch.optimization.continuum",
    "random_search": "gaitsearch.search.driver",
    "Evaluation": "gaitsearch.weak.evaluation",
    "evaluate": "gaitsearch.weak.evaluation",
    "SegmentBasis": "gaitsearch.weak.segment.basis",
    "SegmentControl": "gaitsearch.weak.segment.control",
}
"""Public classes and functions: the module each is defined in."""

_MODULES = {
    "full_model": "gaitsearch.full_model",
    "limits": "gaitsearch.limits",
    "search": "gaitsearch.search",
    "units": "gaitsearch.units",
    "weak": "gaitsearch.weak",
    "waves": "gaitsearch.controls.waves",
}
"""Public modules (``gs.waves`` is ``gaitsearch.controls.waves``)."""

__all__ = ["Basis", "SegmentBasis", "Control", "Coupling", "Evaluation", "evaluate", "optimize",
           "random_search", "continuum_optimum", "SegmentControl", "limits", "units", "waves",
           "weak", "full_model", "search", "OMEGA_PAPER"]


def __getattr__(name):
    if name in _ATTRIBUTES:
        value = getattr(importlib.import_module(_ATTRIBUTES[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(_MODULES[name])
    else:
        return _submodule(name)      # gs.controls, gs.sweep, ... (raises AttributeError)
    globals()[name] = value          # later lookups do not come here
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
