"""Every fast route against the naive references of tests/naive.py, on one shared list of
controls, turnover ratios and frequencies, hard cases included.

The references are written from the paper's equations in its own variables (w1, s1, u1) by
methods the package does not use (Chebyshev collocation on the segment, literal time means),
so an error in the one definition of the functionals (gaitsearch.weak.functionals), or in a
route's discretisation, shows up here for every route.

Tolerances (absolute, in units of the control's amplitude):

* ``NAIVE_TOL = 1e-10``: the reference's own accuracy.  Spectral in y, so round-off
  dominates: measured at most 1.4e-11 over these cases against the exact spectral route (the
  reference's end rows are scaled with the system, else its condition number grows like lam);
* exact routes (spectral, its batch, the spectral forms): ``NAIVE_TOL`` only;
* FD tolerance mode at tol = 1e-8: 10 tol (its estimate is an estimate, not a bound) plus
  ``NAIVE_TOL``;
* FD on one grid: its own halving estimate ``|F(h) - F(2h)|``, which bounds the error of a
  second-order scheme (about a third of it) in the asymptotic range, plus ``NAIVE_TOL``;
* FD forms with Richardson extrapolation from the grid (64 K, 256 L) (O(h^4) left): 2e-5
  (measured: 1e-5 in the stiff case lam = omega = 1e4, where the error constant grows with
  lam h^2; below 1e-8 elsewhere) plus ``NAIVE_TOL``; not run on the 360-coefficient truncated
  square wave, whose FD forms take 3 s per lambda (n first-order solves, Gram products);
* FD on sampled functions (tol = 1e-6): 10 tol plus ``NAIVE_TOL``.
"""
from functools import lru_cache

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.weak import fd
from gaitsearch.weak.spectral import solver as spectral
from gaitsearch.weak.forms import quadratic_forms

import naive

NAMES = ("P2", "C2_mech", "C2_chem", "amplitude")


def _square_wave(K, L, omega):
    """Fourier truncation of s1 = a sq(omega t) sin(2 pi y), u1 = sign(cos 2 pi y) cos(omega t)
    (a = 1/(2 pi)): a control with jumps in t and in y, truncated at K and L."""
    a = 1 / (2 * np.pi)
    rows = [("s", k, "sin", 1, "sin", a * 4 / (np.pi * k)) for k in range(1, K + 1, 2)]
    rows += [("u", 1, "cos", l, "cos", (4 / np.pi) * (-1) ** ((l - 1) // 2) / l)
             for l in range(1, L + 1, 2)]
    return gs.Control.from_modes(rows, omega)


def _random(L, K, omega, seed):
    basis = gs.Basis(L=L, K=K, omega=omega)
    return gs.Control(basis, np.random.default_rng(seed).normal(size=basis.size))


CONTROLS = {
    "travelling-wave": lambda: gs.limits.travelling_wave(),
    "ansatz-random": lambda: _random(1, 1, gs.OMEGA_PAPER, 1),
    "two-harmonics": lambda: _random(2, 2, gs.OMEGA_PAPER, 2),
    "high-modes": lambda: _random(8, 1, gs.OMEGA_PAPER, 3),
    "stiff-omega": lambda: _random(2, 1, 1e4, 4),
    "square-wave-truncated": lambda: _square_wave(5, 9, gs.OMEGA_PAPER),
}
LAMS = (0.0, 1.0, 37.0, 1e4, 1e12)


NAIVE_TOL = 1e-10


@lru_cache(maxsize=None)
def control(name):
    return CONTROLS[name]()


def callables(ctrl):
    """s1(t, y), u1(t, y) written from the control's mode table (field, k, time, l, space,
    coef): coef * time(omega k t) * space(2 pi l y)."""
    rows = ctrl.to_modes()

    def field(which):
        def fn(t, y):
            out = np.zeros(np.broadcast_shapes(np.shape(t), np.shape(y)))
            for f, k, tm, l, sp, c in rows:
                if f == which:
                    ft = np.cos if tm == "cos" else np.sin
                    fy = np.cos if sp == "cos" else np.sin
                    out = out + c * ft(ctrl.omega * k * t) * fy(2 * np.pi * l * y)
            return out
        return fn
    return field("s"), field("u")


@lru_cache(maxsize=None)
def reference(name, lam):
    ctrl = control(name)
    N = 32 + 8 * ctrl.basis.L           # Chebyshev nodes for products of modes up to 2L
    out = naive.functionals(*callables(ctrl), ctrl.omega, lam, ctrl.basis.K, N=N)
    return np.array([out[k] for k in NAMES])


def _values(d):
    return np.array([float(np.asarray(d[k]).ravel()[0]) for k in NAMES])


def spectral_route(ctrl, lam):
    return _values(gs.evaluate(ctrl, lam).as_dict()), 0.0


def spectral_batch(ctrl, lam):
    # a batch of two rows: the control and twice it (values scale by 4)
    X = np.stack([ctrl.coeffs, 2 * ctrl.coeffs])
    out = spectral.evaluate_spectra(*spectral.batch_spectra(ctrl.basis, X), ctrl.omega, lam)
    assert np.allclose([out[k][1] for k in NAMES], [4 * out[k][0] for k in NAMES],
                       rtol=1e-12, atol=1e-12 * abs(out["amplitude"][0]))
    return _values(out), 0.0


def spectral_forms(ctrl, lam):
    return _values(quadratic_forms(ctrl.basis, lam).values(ctrl.coeffs)), 0.0


def fd_tol(ctrl, lam):
    ev = gs.evaluate(ctrl, lam, method="fd", tol=1e-8, max_points=2**24)
    return _values(ev.as_dict()), 1e-7


def fd_grid(ctrl, lam):
    K, L = ctrl.basis.K, ctrl.basis.L
    ev = gs.evaluate(ctrl, lam, method="fd", grid=(16 * K, 256 * L))
    return _values(ev.as_dict()), ev.error_estimate


def fd_batch(ctrl, lam):
    X = np.stack([ctrl.coeffs, 2 * ctrl.coeffs])
    out = fd.evaluate_batch(ctrl.basis, X, lam, tol=1e-8, max_points=2**24)
    assert np.allclose([out[k][1] for k in NAMES], [4 * out[k][0] for k in NAMES],
                       rtol=1e-6, atol=1e-6 * abs(out["amplitude"][0]))
    return _values(out), 1e-7


def fd_forms(ctrl, lam):
    K, L = ctrl.basis.K, ctrl.basis.L
    F = quadratic_forms(ctrl.basis, lam, solver="fd", grid=(64 * K, 256 * L), richardson=True)
    return _values(F.values(ctrl.coeffs)), 2e-5


def fd_functions(ctrl, lam):
    ev = fd.evaluate_functions(*callables(ctrl), ctrl.omega, lam, tol=1e-6, max_points=2**22,
                               start=(8 * ctrl.basis.K, 8 * ctrl.basis.L))
    return _values(ev.as_dict()), 1e-5


ROUTES = {"spectral": spectral_route, "spectral-batch": spectral_batch,
          "spectral-forms": spectral_forms, "fd-tol": fd_tol, "fd-grid": fd_grid,
          "fd-batch": fd_batch, "fd-forms": fd_forms, "fd-functions": fd_functions}


# every (route, control, lambda) except the FD forms of the 360-coefficient square wave (cost)
CASES = [(r, c, lam) for r in ROUTES for c in CONTROLS for lam in LAMS
         if not (r == "fd-forms" and c == "square-wave-truncated")]


@pytest.mark.parametrize("route,name,lam", CASES)
def test_route_against_naive_reference(route, name, lam):
    ctrl = control(name)
    ref = reference(name, lam)
    got, tol = ROUTES[route](ctrl, lam)
    amp = ref[3]
    err = np.abs(got - ref) / amp
    assert np.all(err <= tol + NAIVE_TOL), dict(zip(NAMES, err))


def test_naive_reference_reproduces_the_paper_closed_form():
    """The travelling wave at lam = 0 (arXiv:2405.09302, eq. (39)): P2 = 1/(4 pi),
    C2 = 1/2, amplitude 1, from the reference alone."""
    tw = gs.limits.travelling_wave()
    out = naive.functionals(*callables(tw), tw.omega, 0.0, 1, N=48)
    assert out["P2"] == pytest.approx(1 / (4 * np.pi), rel=1e-11)
    assert out["C2_mech"] + out["C2_chem"] == pytest.approx(0.5, rel=1e-11)
    assert out["amplitude"] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("lam", [0.0, 37.0, 1e4])
def test_second_order_rhs_pointwise_against_naive(lam):
    """R(y) of eq. (26), formed literally in w1, s1, u1 by the reference, against
    the spectral route's R (functionals.second_order_rhs in z) on the reference's nodes: the
    identity s1 - w1 = -(z + u1) etc. of the one definition, checked point by point (not only
    through P2).  Tolerance 2e-10 of max |R|: the reference's derivatives are least accurate at
    the end nodes, where Chebyshev differentiation amplifies round-off by ~N^2 (measured: 4e-11
    of max |R| there, 1e-13 inside)."""
    ctrl = control("two-harmonics")
    out = naive.functionals(*callables(ctrl), ctrl.omega, lam, ctrl.basis.K, N=48)
    y, R_naive = out["R"]
    S, U = spectral.spectra_of(ctrl)
    Rhat = spectral.second_order_rhs(S, U, ctrl.omega, lam)
    ls, q = spectral.wavenumbers(Rhat.size)
    R_fast = np.real(np.exp(1j * np.outer(y, q)) @ Rhat)
    scale = np.abs(R_naive).max()
    assert np.max(np.abs(R_fast - R_naive)) <= 2e-10 * scale
