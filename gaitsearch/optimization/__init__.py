"""Optimisation of P2 at fixed cost and bounded amplitude: the QCQP with its certificate
(``qcqp``, with its compiled small-n route ``qcqp_kernels`` and block route ``qcqp_blocks``),
the certified optimum in a basis (``certified``), the optimum in the segment basis
(``segment_optimum``, ``polish``) and the continuum optimum (``continuum``)."""

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
