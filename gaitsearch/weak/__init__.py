"""The weak-actuation problem (arXiv:2405.09302, sections III-IV): first-order response, costs
and the second-order mean velocity.

* ``functionals`` -- the one definition of the functionals (eqs. (23), (28),
  second_order_aver, perf_2) that every route calls;
* ``spectral`` -- the exact Fourier route; ``fd`` (Python API) and ``fd_kernels`` (compiled
  kernels) -- the finite-difference route;
* ``forms`` -- the quadratic forms of either route in a basis;
* ``evaluation`` (``evaluate``) and ``result`` (``Values``, ``Evaluation``).
"""
