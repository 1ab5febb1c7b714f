"""The one definition of the functionals (gaitsearch.weak.functionals) against independent
computations: time quadrature of real fields for ``pair``, a direct solve of the periodic
screened Poisson problem for ``seam_weight``."""
import mpmath
import numpy as np
import pytest
from scipy.integrate import quad, solve_bvp

from gaitsearch.weak import functionals as F


def _real_field(A, omega, t):
    """a(t, y) = sum_k Re(A_k(y) e^{i k omega t}) on the times t: shape (Nt, Ny)."""
    ks = np.arange(1, A.shape[0] + 1)
    return np.real(np.exp(1j * omega * np.outer(t, ks)) @ A)


def test_pair_is_the_time_average_of_the_product():
    rng = np.random.default_rng(1)
    K, Ny, omega = 3, 5, 2.7
    A = rng.normal(size=(K, Ny)) + 1j * rng.normal(size=(K, Ny))
    B = rng.normal(size=(K, Ny)) + 1j * rng.normal(size=(K, Ny))
    Nt = 64                                        # > 2K: the rectangle rule is exact
    t = np.arange(Nt) * (2 * np.pi / omega) / Nt
    mean = (_real_field(A, omega, t) * _real_field(B, omega, t)).mean(axis=0)
    np.testing.assert_allclose(F.pair(A, B), mean, rtol=0, atol=1e-13)
    # batch axes lead
    np.testing.assert_allclose(F.pair(np.stack([A, B]), np.stack([B, A])), [mean, mean],
                               rtol=0, atol=1e-13)


def test_densities_are_the_paper_products():
    """Each density against the product of the real fields written in the paper's variables
    (w1, s1, u1, V1), time-averaged by quadrature: z = w1 - s1 - u1 enters only through the
    route's arguments."""
    rng = np.random.default_rng(2)
    K, Ny, omega, lam = 2, 4, 1.3, 7.5
    c = lambda: rng.normal(size=(K, Ny)) + 1j * rng.normal(size=(K, Ny))  # noqa: E731
    S, U, W, dS, dU, dW = c(), c(), c(), c(), c(), c()
    V1 = rng.normal(size=(K, 1)) + 1j * rng.normal(size=(K, 1))
    Z, dZ = W - S - U, dW - dS - dU
    t = np.arange(32) * (2 * np.pi / omega) / 32
    s, u, w, ds, du, dw, v = (_real_field(A, omega, t) for A in (S, U, W, dS, dU, dW,
                                                                   np.broadcast_to(V1, (K, Ny))))
    avg = lambda a: a.mean(axis=0)  # noqa: E731
    np.testing.assert_allclose(F.amplitude_density(dS, U), avg(ds**2 + u**2), atol=1e-12)
    np.testing.assert_allclose(F.mech_cost_density(dW, dS), avg(dw * ds), atol=1e-12)
    np.testing.assert_allclose(F.chem_cost_density(lam * Z, U), avg(lam * u * (s + u - w)),
                               atol=1e-11)
    R = avg((dw + v) * (dw - ds)) + 0.5 * lam * avg((s - w) * (2 * u - 3 * w + 3 * s))
    got = F.second_order_rhs(dW, V1, dZ, dU, lam * Z, lam * U, Z, U)
    np.testing.assert_allclose(got, R, atol=1e-10)
    np.testing.assert_allclose(F.transport_rhs(dW, V1, dZ, dU)
                               + F.turnover_rhs(lam * Z, lam * U, Z, U), R, atol=1e-10)


def _R(y):
    """A smooth right-hand side that is not periodic (a jump across the seam)."""
    return np.exp(y) * np.cos(3 * y) + y**2


def _seam_slope_bvp(lam):
    """-W'(1/2) for the periodic solution of -W'' + lam W = R, by a collocation BVP solve."""
    y = np.linspace(-0.5, 0.5, 401)
    sol = solve_bvp(lambda y, Y: np.vstack([Y[1], lam * Y[0] - _R(y)]),
                    lambda a, b: np.array([a[0] - b[0], a[1] - b[1]]),
                    y, np.zeros((2, y.size)), tol=1e-11, max_nodes=200_000)
    assert sol.success
    return -sol.sol(0.5)[1]


@pytest.mark.parametrize("lam", [0.5, 30.0, 2000.0])
def test_seam_weight_gives_the_seam_slope_of_the_screened_poisson_solution(lam):
    P2 = quad(lambda y: F.seam_weight(y, lam) * _R(y), -0.5, 0.5, epsabs=1e-13, limit=200)[0]
    assert P2 == pytest.approx(_seam_slope_bvp(lam), rel=1e-7, abs=1e-10)


def test_seam_weight_at_lam_zero():
    """lam = 0: W'' = -(R - mean R) (solvability), W periodic; W'(-1/2) from int W' = 0."""
    mean = quad(_R, -0.5, 0.5)[0]
    r = lambda y: _R(y) - mean  # noqa: E731
    Q = lambda y: quad(r, -0.5, y, epsabs=1e-14)[0]  # noqa: E731  (int_{-1/2}^y r)
    dW0 = quad(Q, -0.5, 0.5, epsabs=1e-14)[0]       # W'(y) = W'(-1/2) - Q(y), int W' = 0
    P2 = -(dW0 - Q(0.5))
    got = quad(lambda y: F.seam_weight(y, 0.0) * r(y), -0.5, 0.5, epsabs=1e-14)[0]
    assert got == pytest.approx(P2, rel=1e-10)


@pytest.mark.parametrize("lam", [1e-14, 1e-3, 1.0, 1e4, 1e8, 1e12])
def test_seam_weight_overflow_free_and_accurate(lam):
    ys = np.array([-0.5, -0.4999, -0.3, -1e-7, 0.0, 2e-6, 0.2, 0.49999, 0.5])
    mpmath.mp.dps = 60
    s = mpmath.sqrt(mpmath.mpf(lam))
    ref = [float(mpmath.sinh(s * mpmath.mpf(y)) / (2 * mpmath.sinh(s / 2))) for y in ys]
    got = F.seam_weight(ys, lam)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-300)


def test_seam_weight_rejects_negative_lam():
    with pytest.raises(ValueError, match="lam"):
        F.seam_weight(0.1, -1.0)


# --------------------------------------------------------------------------------------------
# each route's exact discrete equivalent of the seam weight, against seam_weight
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [0.0, 3.0, 400.0])
def test_spectral_seam_fourier_is_the_fourier_transform_of_seam_weight(lam):
    from gaitsearch.weak.spectral import solver as spectral

    Ny = 16
    ls, q = spectral.wavenumbers(Ny)
    G = spectral.seam_fourier(Ny, lam)
    for m, qm, Gm in zip(ls, q, G):
        if m == 0:
            continue   # G_0 = 0: at lam > 0 H is odd, at lam = 0 int R = 0
        re = quad(lambda y: F.seam_weight(y, lam) * np.cos(qm * y), -0.5, 0.5, limit=200)[0]
        im = quad(lambda y: F.seam_weight(y, lam) * np.sin(qm * y), -0.5, 0.5, limit=200)[0]
        assert abs(Gm - (re + 1j * im)) < 1e-10, m


@pytest.mark.parametrize("lam", [0.0, 5.0, 1e4, 1e12])
def test_fd_seam_weights_are_the_discrete_green_function(lam):
    from gaitsearch.weak import fd

    from gaitsearch.weak.fd import kernels as fd_kernels
    Ny = 256
    h = 1.0 / Ny
    g = fd.seam_weights(lam, Ny)
    # the same linear functional as the kernel's seam solve
    R = np.random.default_rng(3).normal(size=Ny)
    x, cp = np.empty(Ny), np.empty(Ny)
    assert g @ R == pytest.approx(fd_kernels.seam_slope(R, lam, h, x, cp), rel=1e-12, abs=1e-14)
    if lam > 1e5:
        return    # the layer of H (width lam**-0.5) is far below h: nothing to compare
    # and sum_j g_j R(y_j) -> int H R dy at second order for a smooth periodic R (the FD
    # route's R is smooth across the seam when the control is; a jump there costs an order)
    Rp = lambda y: np.exp(np.sin(2 * np.pi * y)) + np.cos(4 * np.pi * y + 1.0)  # noqa: E731
    exact = quad(lambda y: F.seam_weight(y, lam) * Rp(y), -0.5, 0.5, epsabs=1e-14,
                 limit=400)[0]
    errs = [abs(fd.seam_weights(lam, N) @ Rp(-0.5 + np.arange(N) / N) - exact)
            for N in (512, 1024)]
    assert errs[1] < 1e-3 * abs(exact) and 3.5 < errs[0] / errs[1] < 4.5, errs
