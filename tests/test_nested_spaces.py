"""The nested spaces of several degrees from one set of forms (gaitsearch.weak.segment.nested).

References: the long double Cox-de Boor B-splines and the long double evaluation of a segment
control's functionals of tests/test_continuum.py (no code shared with the package's B-splines,
quadrature or forms); each degree's own space (its own reduction, whitening and Gram products)
for the optima.
"""
import math

import numpy as np
import pytest

from gaitsearch.optimization import continuum
from gaitsearch.optimization.continuum import continuum_optimum, default_mesh, round_off
from gaitsearch.optimization.segment_optimum import discrete_optimum
from gaitsearch.weak.segment.forms import SegmentDiscretisation
from gaitsearch.weak.segment.nested import nested_spaces, raised
from test_continuum import LD, _bspline_ld, _values_ld

OM = 4 * math.pi**2


def _values(space, coef, d, nu):
    """Long double nu-th derivatives in d of the spline of one half with coefficients coef."""
    return _bspline_ld(space.knots, space.degree, d, nu) @ coef.astype(LD)


@pytest.mark.parametrize("lam", [1e2, 1e12])
def test_raised_coefficients_give_the_same_splines(lam):
    """A spline of degree 3, 4 or 5 and its coefficients raised to degree 6 on the same mesh
    (fitted at Gauss points, then evaluated by long double Cox-de Boor at other points, down to
    the finest elements) agree in W, W', W'', W''' and U, U' to round-off of their size."""
    dn = default_mesh(lam)
    top = SegmentDiscretisation(dn, 6)
    rng = np.random.default_rng(3)
    d = np.sort(np.r_[rng.uniform(0, 0.5, 40), dn[1] * rng.uniform(0, 1, 10)]).astype(LD)
    for p in (3, 4, 5):
        low = SegmentDiscretisation(dn, p)
        c = rng.standard_normal((low.n, 2))
        up = raised(low, top, c)
        for name, nus in (("W", range(4)), ("U", range(2))):
            sl, st = getattr(low, name), getattr(top, name)
            off_l = 0 if name == "W" else low.W.size
            off_t = 0 if name == "W" else top.W.size
            for half in (0, 1):
                a = c[off_l + half * sl.half.size:off_l + (half + 1) * sl.half.size]
                b = up[off_t + half * st.half.size:off_t + (half + 1) * st.half.size]
                for nu in nus:
                    ref = _values(sl.half, a, d, nu)
                    new = _values(st.half, b, d, nu)
                    scale = float(np.abs(ref).max())
                    assert float(np.abs(new - ref).max()) <= 1e-11 * scale, (p, name, nu)


@pytest.mark.parametrize("lam", [3.0, 1e2, 1e6, 1e12])
def test_each_nested_level_is_the_space_of_its_degree(lam):
    """At each degree p = 3 .. 6 the nested space (leading blocks of the degree-6 forms) has
    the optimum of that degree's own space: the nested optimum's value is that of its control
    evaluated in long double (carried onto the constraints to first order with its multipliers,
    as in test_round_off_floor_against_long_double) to the round-off floor, and it equals the
    own space's optimum to the floor plus that optimum's own distance to its long double value
    (at lam = 1e2, p = 3 the own space's forms are off by 2e-10, the nested ones by 2e-15);
    the nested amplitude form is the identity to the whitening's round-off."""
    dn = default_mesh(lam)
    top = SegmentDiscretisation(dn, 6)
    levels = nested_spaces(top, lam, OM, 3)
    assert [h.Q.shape[1] for h in levels] == sorted({h.Q.shape[1] for h in levels})

    def exact(sol, ctrl):
        v = _values_ld(ctrl)
        return float(v["P"]) + sol.mu * (0.5 - float(v["C"])) + sol.nu * (1.0 - float(v["A"]))

    for p, h in zip(range(3, 7), levels):
        nested, ctrl, _ = discrete_optimum(lam, dn, p, spaces=(top, [h]))
        own, own_ctrl, _ = discrete_optimum(lam, dn, p)
        floor = round_off(lam, own.value)
        assert abs(nested.value - exact(nested, ctrl)) <= floor, (p, nested.value)
        own_error = abs(own.value - exact(own, own_ctrl))
        assert abs(nested.value - own.value) <= 2 * floor + own_error, (p, nested.value,
                                                                        own.value)
        r = h.M["A"].shape[0]
        assert np.abs(h.M["A"] - np.eye(r)).max() < 1e-5


def test_leading_directions_are_splines_of_their_degree():
    """The first r_p whitened directions of the degree-6 space at lam = 1e6 are splines of
    degree p: a combination of them is fitted by the degree-p B-splines (long double, least
    squares at points on every element) to round-off, a combination with the next direction
    is not."""
    lam = 1e6
    dn = default_mesh(lam)
    top = SegmentDiscretisation(dn, 6)
    levels = nested_spaces(top, lam, OM, 4)
    rng = np.random.default_rng(5)
    d = np.concatenate([np.linspace(a, b, 12)[1:-1] for a, b in zip(dn[:-1], dn[1:])]).astype(LD)
    h6 = top.W.half
    for p, h in zip((4, 5), levels):
        low = SegmentDiscretisation(dn, p).W.half
        r = h.Q.shape[1]
        B = _bspline_ld(low.knots, low.degree, d, 0).astype(float)
        for extra, small in ((0, True), (1, False)):
            y = np.zeros(levels[-1].Q.shape[1], dtype=complex)
            y[:r] = rng.standard_normal(r)
            y[r - 1 + extra] = 1.0
            c = (levels[-1].Q @ y)[:h6.size]                       # W on the left half
            vals = (_bspline_ld(h6.knots, h6.degree, d, 0) @ c.astype(np.clongdouble))
            vals = vals.astype(complex)
            fit = B @ np.linalg.lstsq(B, vals, rcond=None)[0]
            rel = np.abs(fit - vals).max() / np.abs(vals).max()
            assert (rel < 1e-9) == small, (p, extra, rel)


@pytest.mark.parametrize("lam", [1e2, 1e12])
def test_continuum_optimum_with_and_without_nested_spaces(lam, monkeypatch):
    """The continuum optimum from the nested spaces and from each degree's own forms: the same
    degrees, values within the round-off floor, and an estimate that moves by less than it."""
    g = continuum_optimum(lam)
    monkeypatch.setattr(continuum, "_nested_levels", lambda *a, **k: {})
    ref = continuum_optimum(lam)
    assert [s[0] for s in g.sequence] == [s[0] for s in ref.sequence]
    floor = round_off(lam, ref.P2)
    assert abs(g.P2_discrete - ref.P2_discrete) <= 2 * floor
    assert abs(g.P2 - ref.P2) <= 4 * floor + 1e-3 * ref.error_estimate


def test_compiled_sums_add_in_numpy_order():
    """The reduction's row norms are summed in numpy's pairwise order
    (gaitsearch.linalg.sums.numpy_sum), so they are numpy's to the last bit, at
    every length across its blocks (8 partial sums below 128, halves above); a plain running
    sum is not (it differs at some of these lengths)."""
    from gaitsearch.linalg.sums import numpy_sum
    rng = np.random.default_rng(11)
    plain_differs = False
    for n in list(range(1, 300)) + [511, 558, 1000, 4099]:
        a = rng.standard_normal(n) * np.exp(rng.uniform(-20, 20, n))
        assert numpy_sum(a, 0, n) == np.sum(a), n
        assert numpy_sum(np.r_[0.0, a], 1, n) == np.sum(a), n
        plain_differs |= float(sum(a.tolist())) != float(np.sum(a))
    assert plain_differs
