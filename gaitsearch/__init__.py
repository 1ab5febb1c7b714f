"""gaitsearch: optimal gaits of the 1D chemo-mechanical crawler of arXiv:2405.09302.

Public names: :class:`Basis`, :class:`SegmentBasis` (the edge-resolving control space, accepted
wherever a Basis is), :class:`Control`, :class:`SegmentControl`, :func:`evaluate`,
:func:`optimize`, :func:`random_search`, :func:`continuum_optimum`, :mod:`limits`, :mod:`units`, :mod:`full_model`.

Layout: ``controls/`` (bases, controls, symmetries, wave measures), ``weak/`` (the
weak-actuation problem: the one definition of the functionals, spectral and finite-difference
solvers, quadratic forms, ``evaluate``), ``optimization/`` (QCQP, certified and local optima,
lambda scans), ``search/`` (samplers, constraint set, strategies, driver), ``full_model/``
(the nonlinear model), ``sweep/`` (resumable sweeps), and at the top the CLI, input checks,
closed-form limits, units and provenance.
"""
from gaitsearch import full_model, limits, search, units, weak
from gaitsearch._version import __version__
from gaitsearch.controls import waves
from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.controls.control import Control
from gaitsearch.optimization.certified import optimize
from gaitsearch.optimization.continuum import continuum_optimum
from gaitsearch.search.driver import random_search
from gaitsearch.weak.evaluation import Evaluation, evaluate
from gaitsearch.weak.segment.basis import SegmentBasis
from gaitsearch.weak.segment.control import SegmentControl

__all__ = ["Basis", "SegmentBasis", "Control", "Evaluation", "evaluate", "optimize",
           "random_search", "continuum_optimum", "SegmentControl", "limits", "units", "waves",
           "weak", "full_model", "search", "OMEGA_PAPER"]
