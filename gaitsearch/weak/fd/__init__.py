"""The finite-difference route of the weak-actuation problem: the public evaluators
(``solver``), the discretisation on the periodic space-time grid (``grid``), the refinement
ladder with Richardson extrapolation (``ladder``, compiled in ``ladder_kernels``), the
compiled kernels (``kernels``, the batch kernel ``rows``) and the single-control path for small bases (``single``,
``modal_kernels``)."""
from gaitsearch.weak.fd.batch import evaluate_batch, row_bytes
from gaitsearch.weak.fd.grid import (SCHEME_ORDER, functionals_of, gram_functionals,
                                     seam_weights, warped_frequencies)
from gaitsearch.weak.fd.solver import (DEFAULT_TOL, MAX_POINTS, evaluate_fd, evaluate_functions,
                                       evaluate_sampled)

__all__ = ["evaluate_fd", "evaluate_sampled", "evaluate_functions", "evaluate_batch",
           "functionals_of", "gram_functionals", "seam_weights", "warped_frequencies",
           "row_bytes", "DEFAULT_TOL", "MAX_POINTS", "SCHEME_ORDER"]

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
