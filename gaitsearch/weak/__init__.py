"""The weak-actuation problem (arXiv:2405.09302, sections III-IV): first-order response, costs
and the second-order mean velocity.

* ``functionals`` -- the one definition of the functionals (eqs. (23), (28), (26), (27)) that
  every route calls;
* ``spectral/`` -- the exact Fourier route; ``fd/`` -- the finite-difference route;
  ``segment/`` -- the edge-resolving discretisation (segment controls and bases);
* ``forms`` -- the quadratic forms of either route in a basis;
* ``evaluation`` (``evaluate``) and ``result`` (``Values``, ``Evaluation``).
"""

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
