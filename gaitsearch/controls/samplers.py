"""Every random draw of the package: coefficient samplers over a :class:`Basis` (the search),
the cross-entropy population and the local optimiser's starts.

* ``"gaussian"``: isotropic standard normal coefficients;
* ``"smooth"``: normal coefficients with standard deviation ``(k * max(l, 1))**-p``, p the
  smoothness exponent (p = 0 is isotropic);
* ``"sparse"``: a random subset of the (field, k, l) blocks, each kept with probability
  ``density`` (at least one), normal coefficients inside the kept blocks.

The scale of a sample is irrelevant: every sample is put on the cost sphere by exact rescaling.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.controls.basis import Basis

SAMPLERS = ("gaussian", "smooth", "sparse")


def sample_coefficients(basis: Basis, n: int, rng: np.random.Generator, sampler="gaussian",
                        smoothness: float = 1.0, density: float = 0.25) -> np.ndarray:
    """``n`` coefficient rows of shape (n, basis.size) from the named sampler."""
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")
    X = rng.standard_normal((n, basis.size))
    f, k, _, l, _ = basis.index_arrays
    if sampler == "smooth":
        if not smoothness >= 0:
            raise ValueError(f"smoothness must be >= 0, got {smoothness!r}")
        X *= (k * np.maximum(l, 1)) ** (-float(smoothness))
    elif sampler == "sparse":
        if not 0 < density <= 1:
            raise ValueError(f"density must be in (0, 1], got {density!r}")
        block = f * (basis.K + 1) * (basis.L + 1) + k * (basis.L + 1) + l
        ids, inverse = np.unique(block, return_inverse=True)
        keep = rng.random((n, ids.size)) < density
        none = ~keep.any(axis=1)
        keep[none, rng.integers(0, ids.size, none.sum())] = True
        X *= keep[:, inverse]
    return X


def local_starts(Rinv, n_starts: int, seed: int):
    """Start directions of the experiments' local optimiser (``experiments/_local.py``): Gaussian in
    the coordinates where the amplitude form is the identity (``Rinv`` = R^{-1}, A = R'R), so
    uniform on the amplitude ellipsoid after normalisation.  Start i draws from
    ``SeedSequence(seed).spawn(n_starts)[i]``, so it does not depend on how many precede it."""
    return [Rinv @ np.random.default_rng(ss).standard_normal(Rinv.shape[0])
            for ss in np.random.SeedSequence(seed).spawn(n_starts)]


def correlated_gaussian(rng: np.random.Generator, mean, cov_root, m: int) -> np.ndarray:
    """``m`` rows ``mean + cov_root z``, z standard normal: the cross-entropy population of
    :mod:`gaitsearch.search.strategies`."""
    return mean + rng.standard_normal((m, mean.size)) @ cov_root.T


def random_control_coefficients(basis: Basis, seed) -> np.ndarray:
    """Standard normal coefficients of one control, drawn from ``seed`` (an int or a
    SeedSequence): the ``control = "random"`` evaluate task of :mod:`gaitsearch.sweep`."""
    return np.random.default_rng(seed).standard_normal(basis.size)
