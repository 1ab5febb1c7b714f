"""Linear algebra shared by the solvers, the optimisers and the search: block-diagonal
symmetric matrices and their many-vector quadratic forms (``blockdiag``, ``quad_kernels``, the
generated 8 x 8 kernel ``_quad8`` and its generator ``quad_unrolled_source``), the compiled
small symmetric eigensolver (``small_eigh``), a cache bounded in bytes (``bytes_cache``) and
BLAS thread control (``threads``).  Nothing here knows the crawler."""

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
