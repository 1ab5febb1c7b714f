"""The reference routes: every fast route of the package switched to the slow, obvious one.

The fast routes give the same numbers as the routes they replaced, to round-off (their tests
say so case by case; ``benchmarks/check_routes.py`` says so for every table of ``data/``).  With
the environment variable ``GAITSEARCH_REFERENCE_ROUTES=1`` (read once, at import) or inside
:func:`reference_routes`, each of them takes the route it replaced instead:

=============================================  =============================================
fast route                                     reference route
=============================================  =============================================
spectral forms per harmonic, block-diagonal    dense forms from the batched first-order
(:mod:`~gaitsearch.weak.spectral_blocks`,      amplitudes of the n basis vectors and the Gram
:class:`~gaitsearch.weak.blockdiag.BlockDiag`) functionals (:func:`gaitsearch.weak.spectral.functionals_of`);
                                               FD forms dense
compiled x'Mx kernels (:func:`~gaitsearch.     ``einsum("mi,mi->m", X @ M, X)`` on the dense
weak.blockdiag.quad_many`)                     matrix
block-whitened subspace QCQP (n >= 256) and    the dense QCQP (one dense eigensolve per
compiled small-n QCQP (n <= 16)                multiplier, :mod:`gaitsearch.optimization.qcqp`)
compiled ascent starts (n <= 256)              :class:`gaitsearch.search.strategies.Climber`
compiled single calls of ``gs.evaluate``       the array routes (:mod:`gaitsearch.weak.spectral`,
(:mod:`gaitsearch.weak.single`)                :func:`gaitsearch.weak.fd.evaluate_fd`'s kernel)
FD batch factored once per harmonic            one single-control FD solve per row
(:func:`gaitsearch.weak.fd_kernels.modal_rows`)
=============================================  =============================================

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
