"""Compiled kernels of the discrete adjoint of one period of the full model's DIRK scheme
(:func:`gaitsearch.full_model.kernels.integrate_period` without substeps).

One DIRK step of :mod:`~gaitsearch.full_model.kernels` is, stage by stage (i = 0 .. S-1),

    z_i = r_n + dt sum_{j<i} A_ij K_j,    Y_i - a F(t_i, Y_i; c) = z_i,    K_i = (Y_i - z_i) / a,

``r_{n+1} = Y_{S-1}`` (stiffly accurate), a = gamma dt.  Its linearisation (what
:func:`~gaitsearch.full_model.kernels.tangent_period` computes) is ``dz_i = dr_n + dt sum_{j<i}
A_ij dK_j``, ``M_i dY_i = dz_i + a F_c(Y_i) dc`` with ``M_i = I - a J(Y_i)``, ``dK_i = (dY_i -
dz_i) / a``.  Its transpose, for an adjoint ``lbar`` of ``r_{n+1}``, runs the stages backwards
(:func:`adjoint_step`):

    Ybar_i = [i = S-1] lbar + Kbar_i / a,    w_i = M_i^{-T} Ybar_i,    zbar_i = w_i - Kbar_i / a,
    rbar += zbar_i,    Kbar_j += dt A_ij zbar_i (j < i),    cbar += a F_c(Y_i)^T w_i,

which is the exact transpose of the tangent: ``lbar . dr_{n+1} = rbar . dr_n + cbar . dc`` to
round-off.  An explicit first stage (ESDIRK4, the default stepper) is ``Y_0 = z_0 = r_n``,
``K_0 = F(t_n, r_n; c)``, tangent ``dK_0 = J(r_n) dr_n + F_c(r_n) dc``, transpose ``rbar +=
J(r_n)^T Kbar_0``, ``cbar += F_c(r_n)^T Kbar_0`` (:func:`_explicit_stage_adjoint`).  The transposed Newton matrix is solved with the factors of
:func:`~gaitsearch.full_model.kernels.factor_newton_matrix` (``M0 = L U``: ``M0^T = U^T L^T``)
and the Sherman-Morrison formula for ``M^T = M0^T - a c b^T``.

The control enters through the face differences ``ds`` and the cell values ``u`` at each stage
time; their adjoints are accumulated as time harmonics (``sum_t abar(t) cos(k omega t)``, ...),
which :mod:`gaitsearch.full_model.adjoint` contracts with the coefficient directions.
Q adjoint vectors (one per functional: <V> and the cost) are carried at once.
"""
import math

import numpy as np

from gaitsearch.full_model.kernels import (NEWTON, OK, _stage, bern, control_at,
                                           control_rate_at, face_flux, face_flux_slope,
                                           factor_newton_matrix, jacobian, seam_velocity)
from gaitsearch.kernel_cache import njit


@njit()
def record_period(r, Nt, T, omega, dsc, dss, uc, us, lam, hc, dc, A, newton_tol, newton_maxit,
                  R, Ys):
    """One period of fixed DIRK steps from t = 0 (r, the deviation v, advanced in place),
    exactly the arithmetic of :func:`~gaitsearch.full_model.kernels.integrate_period` without
    substeps, storing the step points ``R[n] = v_n`` (Nt, N) and the converged stage values
    ``Ys[n, i]`` (Nt, S, N).  Returns OK or NEWTON."""
    S = A.shape[0]
    N = r.size
    dt = T / Nt
    Kst = np.empty((S, N))
    work = np.empty((15, N))
    fac = np.zeros(2)
    for n in range(Nt):
        t = n * dt
        for k in range(N):
            R[n, k] = r[k]
        fac[0] = 0.0
        fac[1] = 0.0
        for i in range(S):
            if not _stage(i, r, t, dt, omega, dsc, dss, uc, us, lam, hc, dc, A, newton_tol,
                          newton_maxit, Kst, work, fac):
                return NEWTON
            for k in range(N):
                Ys[n, i, k] = work[1][k]
        for k in range(N):
            r[k] = work[1][k]
    return OK


@njit()
def transpose_solve(lo, b, a, cp, im, yt, den, g, x):
    """``x = M^{-T} g`` for ``M = M0 - a b c^T`` factored by :func:`factor_newton_matrix`
    (``M0 = L U``, L lower bidiagonal with diagonal ``1/im`` and sub-diagonal ``-a lo``, U unit
    upper bidiagonal with super-diagonal cp); ``yt = M0^{-T} c`` and ``den = 1 - a b.yt``."""
    _thomas_transpose(lo, a, cp, im, g, x)
    s = 0.0
    for k in range(g.size):
        s += b[k] * x[k]
    fac = a * s / den
    for k in range(g.size):
        x[k] += fac * yt[k]


@njit()
def _thomas_transpose(lo, a, cp, im, g, x):
    """``x = M0^{-T} g``: ``U^T p = g`` forwards, then ``L^T x = p`` backwards."""
    N = g.size
    x[0] = g[0]
    for k in range(1, N):
        x[k] = g[k] - cp[k - 1] * x[k - 1]
    x[N - 1] *= im[N - 1]
    for k in range(N - 2, -1, -1):
        x[k] = (x[k] + a * lo[k + 1] * x[k + 1]) * im[k]


@njit()
def _accumulate(t, omega, weight, ads, au, H):
    """Add ``weight * (ads, au)`` at time t to the harmonic accumulators H (4, K, N): rows cos
    and sin of ds, cos and sin of u (the transpose of :func:`control_at`)."""
    K, N = H.shape[1], H.shape[2]
    for k in range(K):
        ck = weight * math.cos((k + 1) * omega * t)
        sk = weight * math.sin((k + 1) * omega * t)
        for j in range(N):
            H[0, k, j] += ck * ads[j]
            H[1, k, j] += sk * ads[j]
            H[2, k, j] += ck * au[j]
            H[3, k, j] += sk * au[j]


@njit()
def _flux_x_from_columns(b, hc, dc, gJ):
    """``gJ[k] = dJ_k / dx_k`` (faces k < N-1, gJ[N-1] = 0) from the V column b of
    :func:`jacobian`: ``b_k = (dJ_k/dV - dJ_{k-1}/dV) / hc_k`` with ``dJ_k/dV = dc_k dJ_k/dx_k``
    (``x = ds + V dc``) and no flux through the seam, so ``dJ_k/dx_k = sum_{j<=k} hc_j b_j /
    dc_k`` (:func:`~gaitsearch.full_model.kernels._flux_x_derivative` without a second pass of
    Bernoulli functions; equal to round-off)."""
    N = b.size
    acc = 0.0
    for k in range(N - 1):
        acc += hc[k] * b[k]
        gJ[k] = acc / dc[k]
    gJ[N - 1] = 0.0


@njit()
def _control_adjoint(w, gJ, b, lam, hc, dc, ads, au):
    """``(ads, au) = F_c^T w``: the transpose of
    :func:`~gaitsearch.full_model.kernels._rhs_control_derivative` (face fluxes through
    ``x = ds + V dc``, V through the seam difference, the reaction ``lam u``)."""
    N = w.size
    bw = 0.0
    for k in range(N):
        bw += b[k] * w[k]
    for j in range(N - 1):
        ads[j] = gJ[j] * (w[j] / hc[j] - w[j + 1] / hc[j + 1])
    ads[N - 1] = -bw / dc[N - 1]
    for k in range(N):
        au[k] = lam * w[k]


@njit()
def _functional_adjoint(v, ds, u, udot, lam, hc, dc, scale, gv, ads, au, aud):
    """The derivatives, times ``scale``, of the step-point functionals of
    :func:`~gaitsearch.full_model.kernels._step_point_sensitivities` at the state v: row 0 of
    the outputs for V (eq. (2)), row 1 for the mechanical plus chemical cost density of
    :meth:`SemiDiscretisation.cost` (``sum_j ds_j (ds_j + dq_j) / dc_j``, dq the face
    differences of log r, plus, where lam > 0, :func:`~gaitsearch.full_model.kernels.
    chemical_density` ``sum_f J_f (u_{f+1} - u_f) - sum_k hc_k v_k udot_k``).  gv (2, N): in v;
    ads, au, aud (2, N): in ds, u and udot.  Overwrites the outputs."""
    N = v.size
    for q in range(2):
        for k in range(N):
            gv[q, k] = 0.0
            ads[q, k] = 0.0
            au[q, k] = 0.0
            aud[q, k] = 0.0
    dcs = dc[N - 1]
    gv[0, 0] = -scale / ((1.0 + v[0]) * dcs)
    gv[0, N - 1] = scale / ((1.0 + v[N - 1]) * dcs)
    ads[0, N - 1] = -scale / dcs
    q0 = math.log1p(v[0])
    qj = q0
    for j in range(N):
        jn = j + 1 if j < N - 1 else 0
        qn = math.log1p(v[jn]) if jn else q0
        ads[1, j] = scale * (2.0 * ds[j] + qn - qj) / dc[j]
        qj = qn
        g = scale * ds[j] / dc[j]
        gv[1, jn] += g / (1.0 + v[jn])
        gv[1, j] -= g / (1.0 + v[j])
    if lam != 0.0:
        _chemical_adjoint(v, ds, u, udot, hc, dc, scale, gv[1], ads[1], au[1], aud[1])


@njit()
def _chemical_adjoint(v, ds, u, udot, hc, dc, scale, gv, ads, au, aud):
    """Add ``scale`` times the derivatives of
    :func:`~gaitsearch.full_model.kernels.chemical_density` in v, ds, u and udot: through the
    face fluxes ``J_f(v_f, v_{f+1}, x_f)``, ``x_f = ds_f + V dc_f``, V of eq. (2) (through
    v_0, v_{N-1} and ds_{N-1}), and the explicit u, udot."""
    N = v.size
    dcs = dc[N - 1]
    V = seam_velocity(v, ds, dc)
    G = 0.0                           # d(density)/dV
    Jm = 0.0                          # the flux of the face before (the seam's: 0)
    for f in range(N - 1):
        x = ds[f] + V * dc[f]
        Bp = bern(x)
        du = u[f + 1] - u[f]
        J = face_flux(x, Bp, v[f], v[f + 1], dc[f])
        gJ = face_flux_slope(x, v[f], v[f + 1]) / dc[f]
        gv[f] -= scale * Bp / dc[f] * du
        gv[f + 1] += scale * (Bp + x) / dc[f] * du
        ads[f] += scale * gJ * du
        G += gJ * dc[f] * du
        au[f] += scale * (Jm - J)
        Jm = J
    au[N - 1] += scale * Jm
    gv[0] -= scale * G / ((1.0 + v[0]) * dcs)
    gv[N - 1] += scale * G / ((1.0 + v[N - 1]) * dcs)
    ads[N - 1] -= scale * G / dcs
    for k in range(N):
        gv[k] -= scale * hc[k] * udot[k]
        aud[k] -= scale * hc[k] * v[k]


@njit()
def _accumulate_rate(t, omega, weight, aud, H):
    """Add the adjoint ``weight * aud`` of ``du/dt`` at time t to the u rows of H (4, K, N)
    (the transpose of :func:`~gaitsearch.full_model.kernels.control_rate_at`)."""
    K, N = H.shape[1], H.shape[2]
    for k in range(K):
        wk = (k + 1) * omega
        ck = weight * wk * math.cos(wk * t)
        sk = weight * wk * math.sin(wk * t)
        for j in range(N):
            H[2, k, j] -= sk * aud[j]
            H[3, k, j] += ck * aud[j]


@njit()
def jacobian_transpose_apply(lo, di, up, b, c, x, out):
    """``out = (T + b c^T)^T x`` for the Jacobian of
    :func:`~gaitsearch.full_model.kernels.jacobian` (the transpose of
    :func:`~gaitsearch.full_model.kernels.jacobian_apply`)."""
    N = x.size
    bx = 0.0
    for k in range(N):
        bx += b[k] * x[k]
    for j in range(N):
        acc = di[j] * x[j]
        if j < N - 1:
            acc += lo[j + 1] * x[j + 1]
        if j > 0:
            acc += up[j - 1] * x[j - 1]
        out[j] = acc
    out[0] += c[0] * bx
    out[N - 1] += c[N - 1] * bx


@njit()
def _explicit_stage_adjoint(Kbar0, t, omega, lam, hc, dc, work, gJ, ads, au, tmp, rbar, H):
    """The transpose of an explicit first stage ``K_0 = F(t_n, v_n; c)``, tangent ``dK_0 =
    J(v_n) dv_n + F_c(v_n) dc``: ``rbar += J^T Kbar_0`` and ``cbar += F_c^T Kbar_0`` (into the
    harmonics H, weight 1 where an implicit stage has a), for each functional; the Jacobian at
    v_n in work rows 5-9."""
    lo, di, up, bb, cc = work[5], work[6], work[7], work[8], work[9]
    _flux_x_from_columns(bb, hc, dc, gJ)
    for q in range(Kbar0.shape[0]):
        jacobian_transpose_apply(lo, di, up, bb, cc, Kbar0[q], tmp)
        for k in range(tmp.size):
            rbar[q, k] += tmp[k]
        _control_adjoint(Kbar0[q], gJ, bb, lam, hc, dc, ads, au)
        _accumulate(t, omega, 1.0, ads, au, H[q])


@njit()
def adjoint_period(lbar, R, Ys, T, omega, dsc, dss, uc, us, lam, hc, dc, A, H):
    """The transpose of one recorded period (:func:`record_period`) for Q = 2 functionals,
    the period means of V and of the cost density (each ``(1/Nt) sum_n g(v_n)``).

    lbar (2, N) holds on entry the adjoint of the state at the period's end and on return the
    adjoint of its start (``lbar_n = g_v(v_n) / Nt + step_n^T lbar_{n+1}``).  H (2, 4, K, N)
    accumulates the harmonics of the control adjoints (stages and step points) for the
    coefficient gradient.  Returns OK or NEWTON (a singular Newton matrix)."""
    S = A.shape[0]
    Nt, N = R.shape
    Q = lbar.shape[0]
    dt = T / Nt
    a = A[S - 1, S - 1] * dt
    work = np.empty((15, N))
    Ybar = np.empty((Q, N))
    Kbar = np.zeros((S, Q, N))
    rbar = np.empty((Q, N))
    w = np.empty(N)
    yt = np.empty(N)
    gJ = np.empty(N)
    cvec = np.zeros(N)
    ads = np.empty(N)
    au = np.empty(N)
    gv = np.empty((Q, N))
    fds = np.empty((Q, N))
    fu = np.empty((Q, N))
    fud = np.empty((Q, N))
    udot = np.empty(N)
    ds, u = work[10], work[11]
    lo, di, up, bb, cc = work[5], work[6], work[7], work[8], work[9]
    cp, im, y2 = work[12], work[13], work[14]
    for n in range(Nt - 1, -1, -1):
        t = n * dt
        for q in range(Q):
            for k in range(N):
                rbar[q, k] = 0.0
        for i in range(S):
            for q in range(Q):
                for k in range(N):
                    Kbar[i, q, k] = 0.0
        for i in range(S - 1, -1, -1):
            ti = t + (A[i, :].sum()) * dt
            Y = Ys[n, i]
            control_at(ti, omega, dsc, dss, uc, us, ds, u)
            jacobian(Y, ds, lam, hc, dc, lo, di, up, bb, cc)
            if i == 0 and A[0, 0] == 0.0:
                _explicit_stage_adjoint(Kbar[0], ti, omega, lam, hc, dc, work, gJ, ads, au, w,
                                        rbar, H)
                continue
            factor_newton_matrix(lo, di, up, bb, cc, a, cp, im, y2)
            cvec[0], cvec[N - 1] = cc[0], cc[N - 1]
            _thomas_transpose(lo, a, cp, im, cvec, yt)
            den = 1.0
            for k in range(N):
                den -= a * bb[k] * yt[k]
            if not (den != 0.0 and math.isfinite(den)):
                return NEWTON
            _flux_x_from_columns(bb, hc, dc, gJ)
            for q in range(Q):
                for k in range(N):
                    Ybar[q, k] = Kbar[i, q, k] / a
                    if i == S - 1:
                        Ybar[q, k] += lbar[q, k]
                transpose_solve(lo, bb, a, cp, im, yt, den, Ybar[q], w)
                _control_adjoint(w, gJ, bb, lam, hc, dc, ads, au)
                _accumulate(ti, omega, a, ads, au, H[q])
                for k in range(N):
                    zb = w[k] - Kbar[i, q, k] / a
                    rbar[q, k] += zb
                    for j in range(i):
                        Kbar[j, q, k] += dt * A[i, j] * zb
        control_at(t, omega, dsc, dss, uc, us, ds, u)
        control_rate_at(t, omega, uc, us, udot)
        _functional_adjoint(R[n], ds, u, udot, lam, hc, dc, 1.0 / Nt, gv, fds, fu, fud)
        for q in range(Q):
            _accumulate(t, omega, 1.0, fds[q], fu[q], H[q])
            _accumulate_rate(t, omega, 1.0, fud[q], H[q])
            for k in range(N):
                lbar[q, k] = rbar[q, k] + gv[q, k]
    return OK
