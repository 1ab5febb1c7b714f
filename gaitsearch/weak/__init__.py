"""The weak-actuation problem (arXiv:2405.09302, sections III-IV): first-order response, costs
and the second-order mean velocity, by the exact spectral route, finite differences, and the
quadratic forms assembled from either."""
