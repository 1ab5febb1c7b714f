"""The FD batch route (the first-order systems solved in closed form mode by mode, the fields
synthesised from their modes, each row on its own) against the per-row route (the
sampled-control kernel: its own tridiagonal solve per row and frequency) and against the
independent Chebyshev reference of tests/naive.py."""
from __future__ import annotations

import mpmath
import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.weak import fd
from gaitsearch.weak.fd import rows as fd_rows

from naive import functionals as naive_functionals

NAMES = ("P2", "C2_mech", "C2_chem", "amplitude")


def per_row(basis, x, lam, Nt, Ny):
    """The per-row route: the control's temporal DFT (closed form) and the sampled-control
    kernel, which factors every system itself (:func:`gaitsearch.weak.fd.kernels.solve_periodic`)."""
    Sh, Uh, ks, Om = fd.grid._modal_hat(basis, x, Nt, Ny)
    vals, _, _ = fd.grid._solve_hat(Sh, Uh, ks, Om, Nt, Ny, lam)
    return vals


@pytest.mark.parametrize("basis", [gs.Basis(L=6, K=2), gs.Basis(L=2, K=3, u_mean=True),
                                   gs.Basis(L=3, K=1, fields="s"), gs.Basis(L=2, K=2, fields="u")],
                         ids=["L6K2", "L2K3-umean", "s-only", "u-only"])
@pytest.mark.parametrize("lam", [0.0, 1.0, 37.0, 1e6, 1e12])
def test_batch_equals_per_row_route(basis, lam):
    rng = np.random.default_rng(1)
    n = 21
    X = rng.standard_normal((n, basis.size))
    f, k, tm, l, sp = basis.index_arrays
    X[1, k == 1] = 0.0                            # an inactive harmonic inside a block
    X[2] = 0.0                                    # the zero control
    X[3, : basis.size // 2] = 0.0                 # one field only (for two-field bases)
    X[-3:, k > 1] = 0.0                           # a whole harmonic off in the last block
    for grid in ((4 * basis.K + 4, 16 * basis.L + 8), (64, 128)):
        out = fd.evaluate_batch(basis, X, lam, grid=grid)
        got = np.stack([out[name] for name in NAMES], axis=1)
        ref = np.stack([per_row(basis, x, lam, *grid) for x in X])
        scale = np.maximum(np.abs(ref), ref[:, 3:4])
        # two arithmetic orders for one discretisation: round-off (eps/h for P2)
        assert np.all(np.abs(got - ref) <= 1e-13 * grid[1] * scale), np.max(np.abs(got - ref))
        assert np.all(got[2] == 0.0)


def test_batch_tol_mode_against_naive_reference():
    basis = gs.Basis(L=3, K=2)
    X = np.random.default_rng(2).standard_normal((20, basis.size))
    lam = 37.0
    out = fd.evaluate_batch(basis, X, lam, tol=1e-8)
    for i in (0, 7, 19):
        ctrl = gs.Control(basis, X[i])
        s_fn, u_fn = _callables(ctrl)
        ref = naive_functionals(s_fn, u_fn, basis.omega, lam, basis.K, N=48)
        err = max(abs(out[n][i] - ref[n]) for n in NAMES[:3]) / ref["amplitude"]
        assert err <= max(out["error_estimate"][i], 1e-12) <= 1e-8, (i, err)
        assert abs(out["amplitude"][i] - ref["amplitude"]) <= 1e-8 * ref["amplitude"]


def _callables(ctrl):
    """s1(t, y), u1(t, y) of a modal control written from its coefficient labels."""
    basis = ctrl.basis
    trig = (np.cos, np.sin)
    f, k, tm, l, sp = basis.index_arrays

    def field(which):
        def fn(t, y):
            total = 0.0
            for i in np.flatnonzero(f == which):
                total = total + ctrl.coeffs[i] * trig[tm[i]](k[i] * basis.omega * t) * \
                    trig[sp[i]](2 * np.pi * l[i] * y)
            return total
        return fn

    return field(0), field(1)


def test_rows_above_the_nyquist_harmonic_refused():
    basis = gs.Basis(L=1, K=3)
    x = np.zeros((1, basis.size))
    x[0, basis.index("s", 3, "cos", 1, "sin")] = 1.0
    with pytest.raises(ValueError, match="Nt = 6"):
        fd.grid._run_modal(basis, x, 1.0, 6, 16)
    # a control of harmonic 1 only is fine on that grid (its higher harmonics are zero)
    y = np.zeros((1, basis.size))
    y[0, basis.index("s", 1, "cos", 1, "sin")] = 1.0
    assert np.isfinite(fd.grid._run_modal(basis, y, 1.0, 6, 16)).all()


@pytest.mark.parametrize("n", [1, 15, 16, 17])
def test_rows_do_not_depend_on_the_batch_they_share(n):
    # each row is computed on its own, in the same order: alone or in any batch, identical bits
    basis = gs.Basis(L=6, K=2)
    X = np.random.default_rng(3).standard_normal((n, basis.size))
    X[n // 2, basis.index_arrays[1] == 2] = 0.0          # an inactive harmonic
    got = fd.grid._run_modal(basis, X, 37.0, 16, 64)
    for i in sorted({0, n // 2, n - 1}):
        assert np.array_equal(fd.grid._run_modal(basis, X[i:i + 1], 37.0, 16, 64), got[i:i + 1]), i
    assert np.array_equal(fd.grid._run_modal(basis, X[::-1], 37.0, 16, 64), got[::-1])


@pytest.mark.parametrize("lam", [0.0, 1.0, 1e12])
@pytest.mark.parametrize("Ny", [4, 7, 16, 33])
def test_seam_weights_against_lapack(lam, Ny):
    # the compiled seam weights (Thomas algorithm) against fd.seam_weights (LAPACK's banded
    # Cholesky solve of the same Dirichlet system), on odd and even grids
    g = np.empty(Ny + 1)
    fd_rows.seam_weights(lam, 1.0 / Ny, g)
    ref = fd.seam_weights(lam, Ny)
    assert g[Ny] == 0.0 and g[0] == 0.0
    assert np.allclose(g[:Ny], ref, rtol=1e-13, atol=1e-15 * np.max(np.abs(ref)))


def test_odd_grids_and_three_harmonics():
    # the mirror symmetry of the synthesis on an odd Ny (no node at y = 0) and K = 3
    basis = gs.Basis(L=2, K=3)
    X = np.random.default_rng(5).standard_normal((5, basis.size))
    for grid in ((8, 9), (8, 15)):
        got = fd.grid._run_modal(basis, X, 2.0, *grid)
        ref = np.stack([per_row(basis, x, 2.0, *grid) for x in X])
        scale = np.maximum(np.abs(ref), ref[:, 3:4])
        assert np.all(np.abs(got - ref) <= 1e-13 * grid[1] * scale)


def test_mode_responses_are_the_exact_discrete_solution():
    # z of one harmonic from the mode route (fd_rows) against the solution of the same periodic
    # system in 40-digit arithmetic: -z[j-1] + (2 + mu) z[j] - z[j+1] = h^2 (-i Om u) + D2 (s+u)
    # with the exact samples, solved by its own circulant eigen-decomposition written out here
    # (the sampled modes are eigenvectors; checked below by applying the operator in mpmath).
    # The tridiagonal route forms D2 of rounded samples (a cancellation of eps / ev_l, ev_l ~
    # (2 pi l h)^2): here (Ny = 1024) its z is off by 5.6e-14 of max|z|, the mode route's by
    # 5.8e-16.
    mpmath.mp.dps = 40
    basis = gs.Basis(L=2, K=1)
    Ny, Nt, lam = 1024, 8, 37.0
    x = np.zeros(basis.size)
    x[basis.index("s", 1, "cos", 1, "cos")] = 1.0
    x[basis.index("u", 1, "sin", 2, "sin")] = 0.7
    x[basis.index("s", 1, "sin", 2, "cos")] = -0.4
    idx, phi, mc, ev, Om = fd.grid._row_tables(basis, Nt, Ny)
    a = np.zeros((6, phi.shape[0]))
    for b in range(4):
        for i in range(phi.shape[0]):
            if idx[0, b, i] >= 0:
                a[b, i] = (0.5 if b % 2 == 0 else -0.5) * x[idx[0, b, i]]
    h = 1.0 / Ny
    mu = h * h * (lam + 1j * Om[0])
    fd_rows._mode_responses(a, -h * h * 1j * Om[0], ev, 1.0 / (mu + ev))
    F = np.empty((6, Ny + 1))
    fd_rows._synthesise(a, phi, mc, F, np.empty((2, min(phi.shape[1], Ny))))
    z = F[fd_rows.Z_RE, :Ny] + 1j * F[fd_rows.Z_IM, :Ny]
    # the exact discrete solution: fields s, u (DFT coefficients at frequency 1) on the nodes
    hm, Om_m = mpmath.mpf(1) / Ny, mpmath.mpf(float(Om[0]))
    mu_m = hm * hm * (lam + 1j * Om_m)
    ys = [-mpmath.mpf(1) / 2 + j * hm for j in range(Ny)]
    cos1 = [mpmath.cos(2 * mpmath.pi * y) for y in ys]
    cos2 = [mpmath.cos(4 * mpmath.pi * y) for y in ys]
    sin2 = [mpmath.sin(4 * mpmath.pi * y) for y in ys]
    ev1, ev2 = (4 * mpmath.sin(mpmath.pi * l * hm) ** 2 for l in (1, 2))
    w = -hm * hm * 1j * Om_m
    # s = 1/2 cos1 + (0.4 i / 2) cos2, u = (-0.7 i / 2) sin2
    zc1 = -ev1 * mpmath.mpf("0.5") / (mu_m + ev1)
    zc2 = -ev2 * mpmath.mpc(0, 0.2) / (mu_m + ev2)
    zs2 = (w - ev2) * mpmath.mpc(0, -0.35) / (mu_m + ev2)
    zex = [zc1 * c1 + zc2 * c2 + zs2 * s2 for c1, c2, s2 in zip(cos1, cos2, sin2)]
    # it solves the system: residual of the periodic operator in 40 digits
    s = [mpmath.mpf("0.5") * c1 + mpmath.mpc(0, 0.2) * c2 for c1, c2 in zip(cos1, cos2)]
    u = [mpmath.mpc(0, -0.35) * s2 for s2 in sin2]
    for j in (0, 1, 17, Ny // 2, Ny - 1):
        jm, jp = j - 1, (j + 1) % Ny
        lhs = -zex[jm] + (2 + mu_m) * zex[j] - zex[jp]
        rhs = w * u[j] + (s[jm] + u[jm]) - 2 * (s[j] + u[j]) + (s[jp] + u[jp])
        assert abs(lhs - rhs) < mpmath.mpf(10) ** -35
    zex = np.array([complex(v) for v in zex])
    scale = np.max(np.abs(zex))
    assert np.max(np.abs(z - zex)) <= 1e-14 * scale, np.max(np.abs(z - zex)) / scale
