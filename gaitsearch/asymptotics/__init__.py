"""Asymptotic limits of the optimal-gait problem: small lambda, omega -> 0, large lambda.

* :mod:`~gaitsearch.asymptotics.small_lambda`: ``P2*(lam) = 1/(4 pi) + a lam + O(lam^2)``,
  ``a = -1/(8 pi^3)``, derived by perturbing the (boundary-case) lam = 0 problem;
* :mod:`~gaitsearch.asymptotics.quasi_static`: the limit omega -> 0 as a problem of its own (the
  static problem), and the sup over omega;
* :mod:`~gaitsearch.asymptotics.edge_layer`: lam -> infinity, the edge layer coupled to an
  outer field, ``P2* ~ c lam^(1/4)``.
"""
from gaitsearch.asymptotics import edge_layer, quasi_static, small_lambda

__all__ = ["small_lambda", "quasi_static", "edge_layer"]

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
