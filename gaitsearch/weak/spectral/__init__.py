"""The exact spectral route of the weak-actuation problem: the Fourier solution of the
first-order problem and the functionals from it (``solver``), the quadratic forms of a basis
by blocks (``blocks``, with the compiled performance form ``perf_kernel``)."""

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
