"""The compiled Newton polish (gaitsearch.optimization.polish) and the kernels it is made of
(gaitsearch.linalg.dd_kernels, gaitsearch.linalg.lapack_kernels), and the compiled Cholesky
certificate (gaitsearch.optimization.segment_optimum._top_bound).

References, sharing no code with the kernels: exact rational arithmetic (fractions.Fraction) for
the double-double operations and products; numpy.linalg.solve / numpy.linalg.cholesky for the
LAPACK calls; for the Newton iteration a plain long double Newton written here (numpy
np.longdouble products, no double-double, scipy's LU), and the KKT residual of the result
evaluated in long double; for the certificate the generalized eigenvalues of scipy.linalg.eigh.
"""
from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg as sla

from gaitsearch.linalg import dd_kernels as dd
from gaitsearch.linalg.lapack_kernels import getrf, lu_solve, potrf
from gaitsearch.optimization.polish import CONVERGED, polish_kkt
from gaitsearch.optimization.segment_optimum import _shifted_norm, _top_bound
from gaitsearch.weak.segment.forms import (SegmentDiscretisation, default_mesh, round_off,
                                           segment_forms)

OM = 4 * np.pi**2
LD = np.longdouble


def _exact(hi, lo=0.0):
    return Fraction(float(hi)) + Fraction(float(lo))


def test_double_double_operations_are_exact_to_106_bits():
    rng = np.random.default_rng(3)
    for _ in range(300):
        a, b = rng.standard_normal(2) * 10.0 ** rng.integers(-20, 20, 2)
        al, bl = a * 1e-17 * rng.standard_normal(), b * 1e-17 * rng.standard_normal()
        s, e = dd.two_sum(a, b)
        assert _exact(s, e) == Fraction(a) + Fraction(b)
        for op, ref in ((dd.add, lambda x, y: x + y), (dd.mul, lambda x, y: x * y)):
            hi, lo = op(a, al, b, bl)
            want = ref(_exact(a, al), _exact(b, bl))
            assert abs(_exact(hi, lo) - want) <= 2.0 ** -104 * abs(want)
            assert abs(lo) <= np.spacing(abs(hi))                     # a normalised pair


def test_three_products_in_one_pass_are_exact_to_100_bits():
    rng = np.random.default_rng(4)
    n = 7
    mats = []
    for scale in (1.0, 1e8, 1e-6):
        M = rng.standard_normal((n, n)) * scale
        mats.append(M + M.T)
    x = rng.standard_normal(n)
    xl = x * 1e-17 * rng.standard_normal(n)
    out = dd.matvec3(*mats, x, xl)
    for k, M in enumerate(mats):
        for i in range(n):
            want = sum(Fraction(M[i, j]) * _exact(x[j], xl[j]) for j in range(n))
            size = sum(abs(Fraction(M[i, j]) * _exact(x[j], xl[j])) for j in range(n))
            assert abs(_exact(out[2 * k][i], out[2 * k + 1][i]) - want) <= 2.0 ** -100 * size


@pytest.mark.parametrize("n", [2, 5, 64, 161])
def test_lu_factors_solve_as_numpy_does(n):
    rng = np.random.default_rng(n)
    J = rng.standard_normal((n, n))
    J = J + J.T                                  # symmetric indefinite (pivoting needed)
    J[-1, -1] = 0.0
    b = rng.standard_normal(n)
    lu = J.copy()
    ipiv = np.empty(n, dtype=np.intc)
    assert getrf(lu, ipiv) == 0
    x = b.copy()
    lu_solve(lu, ipiv, x)
    ref = np.linalg.solve(J, b)
    assert np.abs(x - ref).max() <= 1e-10 * np.abs(ref).max()
    y = rng.standard_normal(n)                   # the factors are reused for a second system
    z = y.copy()
    lu_solve(lu, ipiv, z)
    assert np.abs(z - np.linalg.solve(J, y)).max() <= 1e-10 * np.abs(z).max()


def test_cholesky_info_tells_positive_definite():
    rng = np.random.default_rng(5)
    X = rng.standard_normal((30, 30))
    S = X @ X.T + 1e-3 * np.eye(30)
    work = S.copy()
    assert potrf(work) == 0
    R = np.triu(work.T)                          # LAPACK's upper factor, column-major
    assert np.allclose(R.T @ R, S, atol=1e-12 * np.abs(S).max())
    assert np.allclose(R, np.linalg.cholesky(S).T, atol=1e-10)
    S[4, 4] = -1.0
    assert potrf(S.copy()) > 0
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(S)


def test_certificate_bounds_the_top_generalized_eigenvalue():
    """_top_bound proves t >= lambda_max(P - mu C, A) by a Cholesky factorisation: the t it
    returns is above the top generalized eigenvalue (scipy.linalg.eigh) and within 4 noise of
    it; below it (nu one unit under) no t up to nu + 4 noise is proved."""
    rng = np.random.default_rng(6)
    n = 40
    X, Y, Z = rng.standard_normal((3, n, n))
    P, C = X + X.T, Y @ Y.T
    A = Z @ Z.T + n * np.eye(n)
    mu = 0.7
    N = P - mu * C
    top = sla.eigh(N, A, eigvals_only=True)[-1]
    noise = 64 * np.finfo(float).eps * np.linalg.norm(N)
    assert _shifted_norm(P, C, mu) == pytest.approx(np.linalg.norm(N), rel=1e-14)
    t = _top_bound(P, C, mu, A, top, noise, 1e-12)
    assert top - 1e-12 * abs(top) <= t <= top + 4 * noise
    assert _top_bound(P, C, mu, A, top - 1.0, noise, 1e-12) == -np.inf


def _ld_newton(P, C, A, x, mu, nu, cost, amplitude, G, steps=12):
    """A plain Newton iteration on the bordered KKT system, residuals in numpy long double
    (np.longdouble matrix products), the systems solved by scipy's LU; the reference."""
    PL, CL, AL = (M.astype(LD) for M in (P, C, A))
    x, mu, nu = x.astype(LD), LD(mu), LD(nu)
    n, m = x.size, G.shape[1]
    for _ in range(steps):
        Px, Cx, Ax = PL @ x, CL @ x, AL @ x
        g = Px - mu * Cx - nu * Ax
        J = np.zeros((n + 2 + m, n + 2 + m))
        J[:n, :n] = P - float(mu) * C - float(nu) * A
        J[:n, n], J[:n, n + 1], J[:n, n + 2:] = -Cx.astype(float), -Ax.astype(float), -G
        J[n:, :n] = J[:n, n:].T
        rhs = np.concatenate([-g.astype(float), [-0.5 * float(LD(cost) - x @ Cx),
                                                 -0.5 * float(LD(amplitude) - x @ Ax)],
                              np.zeros(m)])
        step = sla.lu_solve(sla.lu_factor(J), rhs)
        x, mu, nu = x + step[:n].astype(LD), mu + LD(step[n]), nu + LD(step[n + 1])
    x = x * np.sqrt(LD(cost) / (x @ (CL @ x)))
    return x, float(x @ (PL @ x)), float(mu), float(nu)


def _ld_residual(P, C, A, x, mu, nu, cost, amplitude):
    PL, CL, AL = (M.astype(LD) for M in (P, C, A))
    x = x.astype(LD)
    Px, Cx, Ax = PL @ x, CL @ x, AL @ x
    g = Px - LD(mu) * Cx - LD(nu) * Ax
    scale = np.abs(Px).max() + abs(mu) * np.abs(Cx).max() + abs(nu) * np.abs(Ax).max()
    return max(float(np.abs(g).max() / scale), abs(float(LD(cost) - x @ Cx)) / cost,
               abs(float(LD(amplitude) - x @ Ax)) / amplitude)


@pytest.mark.parametrize("lam, shake", [(1e2, 1e-3), (1e6, 1e-5), (1e12, 0.0)])
def test_compiled_newton_against_a_long_double_newton(lam, shake):
    """From the p = 5 optimum's neighbourhood (its QCQP point perturbed by ``shake``, the
    multipliers by 1 %; at lam = 1e12 the QCQP point itself, off by the eigen-solver's
    eps |P - mu C|), the compiled polish and the long double reference reach the same optimum:
    values within the round-off floor, multipliers to 1e-9, the compiled point's KKT residual
    in long double below CONVERGED."""
    from gaitsearch.optimization.qcqp import solve_qcqp
    D = SegmentDiscretisation(default_mesh(lam), 5)
    F, Qs = segment_forms(D, lam, OM)
    C = F["C_mech"] + F["C_chem"]
    ref = solve_qcqp(F["P"], C, F["A"], 0.5, 1.0)
    r = Qs[0].shape[1]
    G = np.r_[-ref.x[r:], ref.x[:r]][:, None] / np.linalg.norm(ref.x)
    rng = np.random.default_rng(7)
    x0 = ref.x + shake * np.linalg.norm(ref.x) * rng.standard_normal(ref.x.size) / np.sqrt(2 * r)
    mu0, nu0 = 1.01 * ref.mu, 0.99 * ref.nu
    out = polish_kkt(F["P"], C, F["A"], x0, mu0, nu0, 0.5, 1.0,
                     [lambda x: np.r_[-x[r:], x[:r]]])
    xr, vr, mur, nur = _ld_newton(F["P"], C, F["A"], x0, mu0, nu0, 0.5, 1.0, G)
    assert out.converged and out.steps >= 2
    floor = round_off(lam, vr)
    assert abs(out.value - vr) <= floor, (out.value, vr, floor)
    assert out.mu == pytest.approx(mur, rel=1e-9) and out.nu == pytest.approx(nur, rel=1e-9)
    assert _ld_residual(F["P"], C, F["A"], out.x, out.mu, out.nu, 0.5, 1.0) <= CONVERGED
    xl = out.x.astype(LD)
    assert abs(float(xl @ (F["P"].astype(LD) @ xl)) - out.value) <= 1e-15 * abs(out.value)


def test_direct_lapack_calls_agree_with_numpy():
    """The LAPACK calls made without scipy's wrappers: the top eigenpair (zheevr) of the first
    level's multiplier search against numpy.linalg.eigh, the compiled least squares (dgelsy)
    against numpy.linalg.lstsq (SVD), the compiled SVD (dgesdd) against numpy.linalg.svd, the
    compiled QR (dgeqrf) and product with its Q (dormqr) against numpy.linalg.qr."""
    from gaitsearch.linalg.lapack_kernels import geqrf, gelsy, gesdd, ormqr
    from gaitsearch.optimization.continuum import _top_eigenpair
    rng = np.random.default_rng(8)
    for r in (11, 40):
        X = rng.standard_normal((r, r)) + 1j * rng.standard_normal((r, r))
        H = X + X.conj().T
        w, V = np.linalg.eigh(H)
        top, v = _top_eigenpair(H.copy())
        assert top == pytest.approx(w[-1], rel=1e-13)
        assert abs(abs(np.vdot(V[:, -1], v)) - 1) < 1e-12
    a, b = rng.standard_normal((30, 12)), rng.standard_normal((30, 5))
    x, rank, info = gelsy(a, b, np.finfo(float).eps)
    assert info == 0 and rank == 12
    assert np.allclose(x, np.linalg.lstsq(a, b, rcond=None)[0], rtol=0, atol=1e-12)
    C = rng.standard_normal((9, 40))
    s, Vh, info = gesdd(C)
    _, s_np, Vh_np = np.linalg.svd(C)
    assert info == 0 and np.allclose(s, s_np, rtol=1e-13, atol=0)
    assert np.allclose(np.abs(Vh[:9]), np.abs(Vh_np[:9]), atol=1e-12)      # up to signs
    assert np.allclose(Vh @ Vh.T, np.eye(40), atol=1e-13)                 # the full Vh
    assert np.abs(C @ Vh[9:].T).max() < 1e-13                              # its null space
    X = rng.standard_normal((20, 7))
    Xt = np.ascontiguousarray(X.T)                     # the Fortran (20, 7) matrix
    tau, info = geqrf(Xt, 7 * 64)
    Q_np, R_np = np.linalg.qr(X)
    assert info == 0 and np.allclose(np.abs(np.triu(Xt.T[:7])), np.abs(R_np), atol=1e-12)
    E = np.ascontiguousarray(np.eye(20).T)              # Q itself: Q I
    assert ormqr("L", "N", Xt, tau, E, 20 * 64) == 0
    Q = E.T
    assert np.allclose(Q.T @ Q, np.eye(20), atol=1e-13)
    assert np.allclose(np.abs(Q[:, :7]), np.abs(Q_np), atol=1e-12)


def test_kernels_calling_lapack_by_name_load_from_the_cache(tmp_path):
    """The compiled kernels that call LAPACK through the names registered with LLVM (and the
    stack-walked sums beside them) run when a fresh interpreter loads them from the kernel
    cache: the second of two fresh runs on the machine's cache gives the first's optimum."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = ("import gaitsearch as gs; g = gs.continuum_optimum(100.0); "
            "print(repr(g.P2_discrete), repr(gs.continuum_optimum(1e12).P2_discrete))")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR",)}
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[1])]
                                        + [p for p in [os.environ.get("PYTHONPATH")] if p])
    runs = [subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                           capture_output=True, text=True, stdin=subprocess.DEVNULL,
                           timeout=600) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr[-2000:]
    assert runs[0].stdout == runs[1].stdout
