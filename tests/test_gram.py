"""The Gram products of the segment forms (gaitsearch.weak.segment.gram) against plain numpy:
``G = b^H diag(w) a`` by a dense product, its Hermitian part ``(G + G^H) / 4``, and the
dropping of parts far below round-off by explicit masks."""
import numpy as np
import pytest

from gaitsearch.weak.segment.gram import (SUBNORMAL_GUARD, _hermitian_from_upper,
                                          _hermitian_pair)


def _reference(Y, rel):
    """The Hermitian X whose upper triangle is conj(Y)'s, parts below ``rel`` times the
    largest part of X zeroed, the diagonal real: written with numpy masks."""
    up = np.triu(np.conj(Y))
    X = up + np.triu(up, 1).conj().T
    X = X.real.astype(complex) + 1j * (X.imag - np.diag(np.diag(X.imag)))
    top = max(np.abs(X.real).max(), np.abs(X.imag).max())
    re = np.where(np.abs(X.real) < rel * top, 0.0, X.real)
    im = np.where(np.abs(X.imag) < rel * top, 0.0, X.imag)
    return re + 1j * im


@pytest.mark.parametrize("r", [1, 7, 40])
def test_hermitian_from_upper_against_numpy(r):
    """Complete the upper triangle, drop parts below rel times the largest part (a part of
    1e-120 of the largest goes, one of 1e-90 stays, at rel = 1e-100), on C and Fortran
    arrays; the lower triangle of Y is never read."""
    rng = np.random.default_rng(r)
    Y = rng.standard_normal((r, r)) + 1j * rng.standard_normal((r, r))
    Y[0, -1] = complex(3e-120, 2.0) if r > 1 else Y[0, -1]
    Y[-1, -1] = complex(5.0, 7.0)
    if r > 2:
        Y[1, 2] = complex(1e-90, -1e-125)
    for layout in (np.ascontiguousarray(Y), np.asfortranarray(Y)):
        X = _hermitian_from_upper(layout, SUBNORMAL_GUARD)
        ref = _reference(layout, SUBNORMAL_GUARD)
        assert X.flags.c_contiguous
        assert np.array_equal(X, ref)
        assert np.array_equal(X, X.conj().T)
        garbage = layout.copy()
        garbage[np.tril_indices(r, -1)] = np.nan
        assert np.array_equal(_hermitian_from_upper(garbage, SUBNORMAL_GUARD), ref)
    if r > 2:
        assert X[0, -1].real == 0.0 and X[1, 2].real == 1e-90 and X[1, 2].imag == 0.0


@pytest.mark.parametrize("signed", [False, True])
def test_hermitian_pair_is_the_hermitian_part_of_the_gram_matrix(signed):
    """``pair(a, b)`` completed is ``(G + G^H) / 4`` with ``G = b^H diag(w) a`` (one her2k),
    and ``pair(a, a)`` for w >= 0 is ``G / 2`` (one herk), to round-off of their size."""
    rng = np.random.default_rng(3)
    m, r = 30, 9
    w = rng.random(m) * (np.where(rng.random(m) < 0.5, -1.0, 1.0) if signed else 1.0)
    a = rng.standard_normal((m, r)) + 1j * rng.standard_normal((m, r))
    b = rng.standard_normal((m, r)) + 1j * rng.standard_normal((m, r))
    pair = _hermitian_pair(w)
    for x, y in ((a, b), (a, a)):
        G = y.conj().T @ (w[:, None] * x)
        ref = (G + G.conj().T) / 4
        got = _hermitian_from_upper(pair(x, y), 0.0)
        assert np.abs(got - ref).max() <= 1e-14 * np.abs(ref).max()
