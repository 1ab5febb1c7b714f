"""The reference routes: every fast route of the package switched to the slow, obvious one.

The fast routes give the numbers of the routes they replaced, to round-off: their tests say so
case by case, ``benchmarks/check_routes.py`` for every table of the experiments (where a method
amplifies round-off, within that table's stated allowance).  With
the environment variable ``GAITSEARCH_REFERENCE_ROUTES=1`` (read once, at import) or inside
:func:`reference_routes`, each of them takes the route it replaced instead:

* the spectral forms per harmonic, block-diagonal (:mod:`~gaitsearch.weak.spectral.blocks`,
  :class:`~gaitsearch.linalg.blockdiag.BlockDiag`) -> dense forms from the batched first-order
  amplitudes of the n basis vectors and the Gram functionals
  (:func:`gaitsearch.weak.spectral.solver.functionals_of`); the FD forms dense;
* the compiled x'Mx kernels (:func:`~gaitsearch.linalg.blockdiag.quad_many`) ->
  ``einsum("mi,mi->m", X @ M, X)`` on the dense matrix;
* the block-whitened subspace QCQP (n >= 256) and the compiled small-n QCQP (n <= 16) -> the
  dense QCQP of :mod:`gaitsearch.optimization.qcqp` (one dense eigensolve per multiplier);
* the compiled ascent starts (n <= 256) -> :class:`gaitsearch.search.strategies.Climber`;
* the compiled single calls of ``gs.evaluate`` (:mod:`gaitsearch.weak.fd.single`) -> the array
  routes (:mod:`gaitsearch.weak.spectral.solver`, :func:`gaitsearch.weak.fd.solver.evaluate_fd`'s kernel);
* the FD batch diagonalised once per harmonic and grid (:func:`gaitsearch.weak.fd.rows.modal_rows`)
  -> one single-control FD solve per row (tridiagonal sweeps, :mod:`gaitsearch.weak.fd.kernels`).

(Forked sweep workers have their own switch, ``GAITSEARCH_WORKER_START=spawn``,
:mod:`gaitsearch.sweep.executors`; no experiment script runs a sweep.)

Each fast route asks :func:`reference` at its one branch point; nothing else reads the switch.
The spectral forms cache (:mod:`gaitsearch.weak.forms`) is not shared between the routes.
"""
from __future__ import annotations

import contextlib
import os

__all__ = ["ENV", "reference", "reference_routes"]

ENV = "GAITSEARCH_REFERENCE_ROUTES"
"""The environment variable: ``1`` (anything but empty or ``0``) selects the reference routes
for the whole process and its subprocesses (the experiment scripts of ``gaitsearch reproduce``)."""

_on = os.environ.get(ENV, "").strip() not in ("", "0")


def reference() -> bool:
    """Whether the reference routes are selected (module docstring)."""
    return _on


@contextlib.contextmanager
def reference_routes(on: bool = True):
    """Select (``on=True``) or deselect the reference routes inside the ``with`` block, in this
    process (subprocesses follow :data:`ENV`); the previous choice is restored on exit.

    Examples
    --------
    >>> import gaitsearch as gs
    >>> from gaitsearch.routes import reference, reference_routes
    >>> with reference_routes():
    ...     slow = gs.evaluate(gs.limits.travelling_wave(), 1.0).P2
    ...     reference()
    True
    >>> abs(slow - gs.evaluate(gs.limits.travelling_wave(), 1.0).P2) < 1e-14
    True
    """
    global _on
    saved, _on = _on, bool(on)
    try:
        yield
    finally:
        _on = saved
