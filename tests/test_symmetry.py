"""The symmetries that keep P2, C2 and the amplitude, the orbit distance, and distinct gaits.

References: the exact spectral evaluator (gs.evaluate) decides whether a transformation keeps
the functionals; the transformations are built here from the basis labels or from sampled
fields (not with gaitsearch.controls.symmetry); the closed-form orbit distance is checked
against a brute-force minimum over a grid of phases.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.controls.symmetry import (canonical_phase, distinct_gaits, orbit_distance,
                                          symmetry_group)
from gaitsearch.search.distinct import distinct_optima
from gaitsearch.weak.forms import Forms, quadratic_forms

BASIS = gs.Basis(L=2, K=2)


def _time_pairs(basis, k):
    """Indices (cos, sin) of the time pairs of harmonic k, from the labels."""
    lab = basis.labels
    cos = [i for i, r in lab.iterrows() if r.k == k and r.time == "cos"]
    sin = [basis.index(lab.field[i], k, "sin", int(lab.l[i]), lab.space[i]) for i in cos]
    return np.array(cos), np.array(sin)


def rotate_harmonic(basis, x, k, phi):
    """Rotate every (time cos, time sin) pair of harmonic k by phi: z = c - i s -> e^{i phi} z
    (x may be a stack of rows)."""
    c, s = _time_pairs(basis, k)
    y = np.array(x, dtype=float)
    z = (y[..., c] - 1j * y[..., s]) * np.exp(1j * phi)
    y[..., c], y[..., s] = z.real, -z.imag
    return y


def flip(basis, x, time=None, space=None):
    """Sign of the coefficients whose time (and/or space) function is sin: t -> -t, y -> -y."""
    lab = basis.labels
    mask = np.zeros(basis.size, dtype=bool)
    if time:
        mask ^= (lab.time == "sin").to_numpy()
    if space:
        mask ^= (lab.space == "sin").to_numpy()
    return np.where(mask, -x, x)


def values(basis, x, lam):
    ev = gs.evaluate(gs.Control(basis, x), lam)
    return np.array([ev.P2, ev.C2, ev.amplitude])


def test_a_phase_per_harmonic_keeps_the_functionals_at_every_lam():
    x = np.random.default_rng(0).standard_normal(BASIS.size)
    images = [-x, rotate_harmonic(BASIS, x, 2, 0.7), rotate_harmonic(BASIS, -x, 1, -2.1),
              gs.Control(BASIS, x).time_shifted(0.0123).coeffs]
    for lam in (0.0, 3.0, 100.0):
        ref = values(BASIS, x, lam)
        for y in images:
            np.testing.assert_allclose(values(BASIS, y, lam), ref, rtol=1e-11)
            assert orbit_distance(BASIS, x, y[None], lam)[0] < 1e-7 * np.linalg.norm(x)
    # -x is not a time shift for K = 2: canonical phase (time shifts only) keeps them apart
    gap = canonical_phase(gs.Control(BASIS, x)).coeffs - canonical_phase(gs.Control(BASIS, -x)).coeffs
    assert np.linalg.norm(gap) > 0.1 * np.linalg.norm(x)


def test_reflection_and_time_reversal_change_P2_and_are_not_merged():
    x = np.random.default_rng(1).standard_normal(BASIS.size)
    for y in (flip(BASIS, x, space=True), flip(BASIS, x, time=True),
              flip(BASIS, x, time=True, space=True)):
        v, ref = values(BASIS, y, 3.0), values(BASIS, x, 3.0)
        np.testing.assert_allclose(v[1:], ref[1:], rtol=1e-11)         # same cost, amplitude
        assert abs(v[0] - ref[0]) > 0.1 * abs(ref[0])                  # another P2
        assert orbit_distance(BASIS, x, y[None], 3.0)[0] > 0.05 * np.linalg.norm(x)
    # at lam = 0, (t, y) -> (-t, -y) keeps P2 (and is in the group there)
    y = flip(BASIS, x, time=True, space=True)
    np.testing.assert_allclose(values(BASIS, y, 0.0), values(BASIS, x, 0.0), rtol=1e-11)
    assert orbit_distance(BASIS, x, y[None], 0.0)[0] < 1e-7 * np.linalg.norm(x)


def test_the_larger_group_at_lam_zero():
    # a phase on one travelling component of s1 (built from the sampled field) and a rotation
    # of the u1 coefficients keep P2, C2, amplitude at lam = 0 only
    basis = gs.Basis(L=2, K=1)
    rng = np.random.default_rng(2)
    x = rng.standard_normal(basis.size)
    ctrl = gs.Control(basis, x)
    A = ctrl.spectrum[0, 0, basis.L + 1]                  # s1, k = 1, l = +1
    T, (Nt, Ny) = basis.period, (16, 16)
    t, y = np.meshgrid(np.arange(Nt) * T / Nt, -0.5 + np.arange(Ny) / Ny, indexing="ij")
    s, u = ctrl.sample(Nt, Ny)
    s = s + np.real((np.exp(0.9j) - 1) * A * np.exp(1j * (basis.omega * t + 2 * np.pi * y)))
    big = gs.Control.from_fields(s, u, T)          # the interpolant, in a larger basis
    moved = np.array([big.coeffs[big.basis.index(*row)] for row in basis.labels.itertuples(index=False)])
    assert abs(np.linalg.norm(big.coeffs) - np.linalg.norm(moved)) < 1e-12 * np.linalg.norm(moved)
    ufield = (basis.labels.field == "u").to_numpy()
    Q = np.linalg.qr(rng.standard_normal((ufield.sum(),) * 2))[0]
    rotated = x.copy()
    rotated[ufield] = Q @ x[ufield]
    for img in (moved, rotated):
        np.testing.assert_allclose(values(basis, img, 0.0), values(basis, x, 0.0), rtol=1e-10)
        assert orbit_distance(basis, x, img[None], 0.0)[0] < 1e-6 * np.linalg.norm(x)
        assert abs(values(basis, img, 3.0)[0] - values(basis, x, 3.0)[0]) > 1e-3 * abs(values(basis, x, 3.0)[0])
        assert orbit_distance(basis, x, img[None], 3.0)[0] > 0.01 * np.linalg.norm(x)
    assert "harmonic" in symmetry_group(3.0) and "u1" in symmetry_group(0.0)


def test_orbit_distance_is_the_minimum_over_the_phases():
    rng = np.random.default_rng(3)
    x, Y = rng.standard_normal(BASIS.size), rng.standard_normal((3, BASIS.size))
    phis = np.linspace(0, 2 * np.pi, 91, endpoint=False)
    # every image of x on a 91 x 91 grid of (phi_1, phi_2): its minimum is within
    # sum_k |c_k| k^2 h^2 / 8 <= |x| |y| h^2 / 2 (h = 2 pi / 91) of the exact one, in |.|^2
    first = np.array([rotate_harmonic(BASIS, x, 1, a) for a in phis])
    images = np.concatenate([rotate_harmonic(BASIS, first, 2, b) for b in phis])
    closed = orbit_distance(BASIS, x, Y)
    for y, d in zip(Y, closed):
        brute = np.linalg.norm(images - y, axis=1).min()
        assert d <= brute + 1e-12
        assert brute**2 <= d**2 + np.linalg.norm(x) * np.linalg.norm(y) * (2 * np.pi / 91) ** 2


def test_a_K2_gait_and_its_images_are_one_gait():
    # the optimum (harmonic 1) plus a perturbation in both harmonics: a K = 2 gait
    x = gs.optimize(BASIS, 1.0).control.coeffs + 0.2 * np.random.default_rng(4).standard_normal(BASIS.size)
    c = gs.Control(BASIS, x)
    images = [c, gs.Control(BASIS, -x), c.time_shifted(0.01), gs.Control(BASIS, -c.time_shifted(0.3).coeffs),
              gs.Control(BASIS, rotate_harmonic(BASIS, x, 2, 1.0))]
    other = gs.Control(BASIS, np.random.default_rng(5).standard_normal(BASIS.size))
    for lam in (None, 1.0, 0.0):
        assert distinct_gaits(images, lam=lam) == [0]
        assert distinct_gaits(images[:2] + [other] + images[2:], lam=lam) == [0, 2]


def _tied_forms():
    """Forms of Basis(L=1, K=2) whose harmonic-2 block is a copy of the harmonic-1 block of the
    physical forms at lam = 1: two optima with one P2, harmonic 1 alone and harmonic 2 alone,
    that no symmetry maps onto each other."""
    basis = gs.Basis(L=1, K=2)
    F = quadratic_forms(basis, 1.0)
    k = basis.labels.k.to_numpy()
    one, two = np.flatnonzero(k == 1), np.flatnonzero(k == 2)
    mats = []
    for M in (F.P, F.C_mech, F.C_chem, F.A):
        M = np.array(M)
        M[np.ix_(two, two)] = M[np.ix_(one, one)]
        mats.append(M)
    return Forms(*mats, basis=basis, lam=1.0), one, two


def test_polish_keeps_two_different_optima_and_merges_unconverged_copies():
    # x1 (harmonic 1) and x2 (the same in harmonic 2) are both optimal for the tied forms: the
    # forms are block-diagonal by harmonic, so a gait splits its cost between two copies of
    # one block, and P2 is the same mixture of the blocks' values (no mixture does better)
    forms, one, two = _tied_forms()
    basis = forms.basis
    best = gs.optimize(gs.Basis(L=1, K=1), 1.0).control.coeffs   # the harmonic-1 block's optimum
    x1, x2 = np.zeros(basis.size), np.zeros(basis.size)
    x1[one], x2[two] = best, best
    rng = np.random.default_rng(6)
    copies = []
    for scale in (0.05, 0.1, 0.2, 0.3):                # unconverged copies of x1 (harmonic 1)
        z = x1.copy()
        z[one] += scale * np.linalg.norm(best) * rng.standard_normal(one.size)
        copies.append(z * np.sqrt(0.5 / (z @ forms.C @ z)))
    X = [x1, x2, -x2] + copies
    X = [z for z in X if z @ forms.A @ z <= 1 + 1e-9]
    assert len(X) >= 5                                 # the copies are feasible
    P2 = [z @ forms.P @ z for z in X]
    order = np.argsort(P2, kind="stable")[::-1]
    X = np.array(X)[order]
    assert np.linalg.norm(X[3:] - X[0], axis=1).max() > 0.1 * np.linalg.norm(x1)   # far copies
    kept, products = distinct_optima(forms, 0.5, 1.0, X, np.arange(len(X)), 0.02, 1.0)
    assert len(kept) == 2 and products > 0
    harmonics = {int(np.argmax([np.linalg.norm(X[i][one]), np.linalg.norm(X[i][two])]))
                 for i in kept}
    assert harmonics == {0, 1}


def test_an_unconverged_ascent_returns_distinct_gaits_with_true_counts():
    basis = gs.Basis(L=2, K=2)
    table = gs.random_search(basis, 1.0, 400, seed=1)
    a = table.attrs
    assert a["n_evaluations"] == 400 and a["n_kept"] == len(table) == min(10, a["n_distinct"])
    assert a["n_polish_products"] > 0
    X = np.array([json.loads(c) for c in table["coeffs"]])
    for i in range(len(X)):
        for j in range(i):
            d = orbit_distance(basis, X[i], X[j:j + 1], 1.0)[0]
            assert d > 0.02 * max(np.linalg.norm(X[i]), np.linalg.norm(X[j]))
    # the problem has one optimum (the certified one); 400 evaluations do not converge to it
    # (the candidates of the pool lie up to 40% apart), yet the table has one row, within the
    # ascent's progress of the optimum
    assert a["n_distinct"] == 1
    assert table.P2[0] == pytest.approx(gs.optimize(basis, 1.0).P2, rel=1e-3)
    blind = gs.random_search(basis, 1.0, 400, seed=1, strategy="blind")
    assert blind.attrs["n_polish_products"] == 0 and len(blind) == 10
