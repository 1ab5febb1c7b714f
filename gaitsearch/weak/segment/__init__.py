"""The edge-resolving discretisation: piecewise-polynomial controls on a mesh graded into the
seam layers (``splines``), their exact forms (``forms``), the segment control (``control``)
and the segment basis with its forms at one lambda (``basis``)."""

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
