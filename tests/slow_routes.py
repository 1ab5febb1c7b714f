"""The slow, obvious routes that the package's fast routes replaced, kept here as references.

Each computes what a fast route of the package computes, by the direct method the fast route
improves on (dense matrices where the package keeps blocks, one solve per control where it
solves a batch at once, generic products where it has compiled kernels); the tests of
tests/test_fast_routes.py hold every fast route against its slow one.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.weak import functionals as F
from gaitsearch.weak.fd import grid as fd_grid
from gaitsearch.weak.spectral import solver as spectral

KEYS = ("P2", "C2_mech", "C2_chem", "amplitude")


def symmetric(M):
    """The symmetric part of M, dense."""
    M = np.array(M, dtype=float)
    return 0.5 * (M + M.T)


def dense_spectral_forms(basis, lam):
    """The spectral forms (P, C_mech, C_chem, A) as dense matrices: the first-order amplitudes
    of the n basis vectors in one batch and the Gram functionals of
    :func:`gaitsearch.weak.spectral.solver.functionals_of` (six dense products of (n, K Ny)
    arrays), where the package forms them block by block."""
    Ny = spectral.fft_size(basis.L)
    S, U = spectral.batch_spectra(basis, np.eye(basis.size), Ny)     # (n, K, Ny)
    out = spectral.functionals_of(S, U, basis.omega, lam, integrate=F.gram)
    return tuple(symmetric(out[k]) for k in KEYS)


def quad(M, X):
    """``x' M x`` for every row x of X by the generic product, where the package has compiled
    kernels (:func:`gaitsearch.linalg.blockdiag.quad_many`)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    return np.einsum("mi,mi->m", X @ np.asarray(M), X)


def fd_rows_one_by_one(basis, X, lam, Nt, Ny):
    """P2, C2_mech, C2_chem, amplitude (rows, 4) of each row of X on grid (Nt, Ny) by the
    single-control FD kernel, one tridiagonal solve per row and frequency (harmonics below
    the temporal Nyquist frequency), where the package solves the batch mode by mode
    (:func:`gaitsearch.weak.fd.rows.modal_rows`)."""
    Kg = min(basis.K, (Nt - 1) // 2)
    X = np.atleast_2d(np.asarray(X, dtype=float))
    out = np.empty((X.shape[0], 4))
    for r, x in enumerate(X):
        Sh, Uh, ks, Om = fd_grid._modal_hat(basis, x, Nt, Ny)
        out[r] = fd_grid._solve_hat(Sh[:Kg], Uh[:Kg], ks[:Kg], Om[:Kg], Nt, Ny, lam)[0]
    return out
