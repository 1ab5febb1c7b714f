"""The single-call path of gs.evaluate (gaitsearch.weak.fd.single, modal_kernels) against the array
routes it replaces for small bases: the spectral array route (exact) and fd.evaluate_fd in
tolerance mode (the grid kernels), on many random controls and lambdas including 0 and 1e12."""
import dataclasses

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.weak import evaluation as E
from gaitsearch.weak import fd
from gaitsearch.weak.fd import single
from gaitsearch.weak.result import Evaluation

EPS = np.finfo(float).eps
LAMS = (0.0, 1e-8, 1.0, 37.0, 1e4, 1e8, 1e12)
BASES = [gs.Basis(), gs.Basis(L=2), gs.Basis(K=2), gs.Basis(L=3, K=2, u_mean=True),
         gs.Basis(L=2, fields="s"), gs.Basis(u_mean=True, fields="u")]
NAMES = ("P2", "C2_mech", "C2_chem", "amplitude")


def random_controls(basis, n, seed):
    """Random coefficients over six decades, a third of them with most coefficients zero (the
    FD ladder then starts from the control's own highest mode)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        x = rng.standard_normal(basis.size) * 10.0 ** rng.integers(-3, 4)
        if i % 3 == 1:
            x[rng.random(basis.size) < 0.6] = 0.0
            x[rng.integers(basis.size)] = 1.0
        out.append(gs.Control(basis, x))
    return out


def scale(ev):
    """The size the round-off of each output is measured against: max(|value|, amplitude)."""
    return np.array([max(abs(getattr(ev, k)), ev.amplitude) for k in NAMES])


def values(ev):
    return np.array([getattr(ev, k) for k in NAMES])


@pytest.mark.parametrize("basis", BASES, ids=lambda b: b.describe()[:10])
def test_spectral_matches_array_route(basis):
    """Both are exact (sums of O(K L^2) products of size <= the amplitude): round-off only,
    below 100 eps of max(|value|, amplitude)."""
    for ctrl in random_controls(basis, 25, 1):
        for lam in LAMS:
            fast, ref = E.evaluate_spectral(ctrl, lam), E._spectral_route(ctrl, lam)
            assert np.all(np.abs(values(fast) - values(ref)) <= 100 * EPS * scale(ref))
            assert (fast.grid, fast.method, fast.error_estimate) == (ref.grid, "spectral", 0.0)


@pytest.mark.parametrize("basis", BASES, ids=lambda b: b.describe()[:10])
def test_fd_tol_matches_grid_kernels(basis):
    """The closed forms solve the same difference equations as the grid kernels
    (fd_kernels.modal_batch), and the ladder is the same: same grid, values within the FD
    route's own round-off level (ladder_kernels.NOISE_ULPS = 256 ulps of max(|value|,
    amplitude) / h, h the finest grid's spacing), and the same error estimate to the round-off
    of a difference of those values."""
    for ctrl in random_controls(basis, 12, 2):
        for lam in LAMS:
            ref = fd.evaluate_fd(ctrl, lam, tol=1e-6)
            fast = gs.evaluate(ctrl, lam, method="fd", tol=1e-6)
            assert fast.grid == ref.grid and fast.method == "fd"
            noise = 256 * EPS * ref.grid[1] * scale(ref)
            assert np.all(np.abs(values(fast) - values(ref)) <= noise)
            assert abs(fast.error_estimate - ref.error_estimate) <= (
                1e-3 * ref.error_estimate + 256 * EPS * ref.grid[1])


def test_fd_options_and_fallbacks():
    """Default tol, other tolerances and budgets through the ladder; grid mode, a budget the
    ladder cannot meet and bad options through evaluate_fd (its results and its errors)."""
    ctrl = random_controls(gs.Basis(), 1, 3)[0]
    for options in ({}, dict(tol=1e-9), dict(tol=1e-3, max_points=2**16)):
        fast = gs.evaluate(ctrl, 5.0, method="fd", **options)
        ref = fd.evaluate_fd(ctrl, 5.0, **options)
        assert fast.grid == ref.grid
        assert np.allclose(values(fast), values(ref), rtol=1e-11, atol=0)
    ref = fd.evaluate_fd(ctrl, 5.0, grid=(16, 32))
    assert gs.evaluate(ctrl, 5.0, method="fd", grid=(16, 32)) == ref
    with pytest.raises(ValueError, match="not reachable"):
        gs.evaluate(ctrl, 5.0, method="fd", tol=1e-12, max_points=256)
    with pytest.raises(ValueError, match="tol"):
        gs.evaluate(ctrl, 5.0, method="fd", tol=-1.0)
    with pytest.raises(TypeError):
        gs.evaluate(ctrl, 5.0, method="fd", tolerance=1e-6)


def test_large_basis_takes_the_array_route():
    basis = gs.Basis(L=24, K=2)
    assert not single.small(basis) and single.small(gs.Basis(L=10, K=2))
    ctrl = random_controls(basis, 1, 4)[0]
    assert gs.evaluate(ctrl, 3.0) == E._spectral_route(ctrl, 3.0)


def test_evaluation_and_fields():
    """The cheap constructor builds the dataclass' object; the fields are the array routes'."""
    ctrl = random_controls(gs.Basis(L=2, K=2), 1, 5)[0]
    fast, ref = gs.evaluate(ctrl, 7.0), E._spectral_route(ctrl, 7.0)
    names = [f.name for f in dataclasses.fields(Evaluation)]
    assert sorted(vars(fast)) == sorted(names)          # every field set, nothing else
    built = Evaluation(**{name: getattr(fast, name) for name in names})
    assert fast == built and repr(fast) == repr(built) and fast.as_dict() == built.as_dict()
    assert fast.control is ctrl
    for a, b in zip(fast.V1(16), ref.V1(16)):
        assert np.array_equal(a, b)
    assert np.array_equal(fast.w2_mean(32)[1], ref.w2_mean(32)[1])
    fast = gs.evaluate(ctrl, 7.0, method="fd", tol=1e-6)
    ref = fd.evaluate_fd(ctrl, 7.0, grid=fast.grid, estimate=False)
    assert np.array_equal(fast.w1(8, 8)[2], ref.w1(8, 8)[2])


def test_overflow_still_reported():
    """As the array routes do: the spectral values overflow, the FD estimate never meets tol."""
    ctrl = gs.Control(gs.Basis(), np.full(8, 1e99))
    with pytest.raises(ValueError, match="overflowed"):
        gs.evaluate(ctrl, 1e300)
    with pytest.raises(ValueError, match="not reachable"):
        gs.evaluate(ctrl, 1e300, method="fd")
