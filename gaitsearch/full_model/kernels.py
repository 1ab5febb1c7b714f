"""Compiled kernels of the full model: the semi-discrete eq. (1) of :mod:`gaitsearch.full_model`
on a graded cell grid, its Jacobian, the Newton-matrix solve, one step of a stiffly accurate
DIRK (ESDIRK4 or SDIRK4: the Butcher matrix A is an argument), one period.

Every kernel is a module-level ``@njit()`` (gaitsearch.kernel_cache) function taking every parameter as
an argument (compiled once per signature); none parses options.  The grid enters as two arrays:

* ``hc[k]``: width of cell k (``sum(hc) = 1``);
* ``dc[k]``: distance from the centre of cell k to that of cell k+1; ``dc[N-1]`` is the distance
  across the seam face (from cell N-1 to cell 0 through y = +-1/2).

The state is the deviation ``v = r - 1 = rho / rho_tilde - 1`` rather than r, so that round-off
is relative to the size of the deviation (O(eps)) and not to 1: at eps = 1e-4, ``<V> ~ 1e-8``
would otherwise be computed from differences of numbers near 1.  The identity ``B(-x) = B(x) +
x`` gives the flux of ``r = 1 + v`` without forming r: ``J = (x + B(-x) v_{k+1} - B(x) v_k) /
dc_k``, and ``log r = log1p(v)``, ``1/r - 1 = -v / (1 + v)``.

The control enters as ``ds[k] = s_{k+1} - s_k`` (face differences of ``eps s1``; ``ds[N-1] =
s_0 - s_{N-1}``, the seam face) and ``u[k]`` (cell values of ``eps u1``), both evaluated from
their time harmonics by :func:`control_at`.
"""
import math

import numpy as np

from gaitsearch.kernel_cache import njit

# status codes of the kernels
OK, COLLAPSE, BLOWUP, NEWTON = 0, 1, 2, 3


@njit()
def bern(x):
    """Bernoulli function ``B(x) = x / (e^x - 1)``, B(0) = 1, accurate to round-off."""
    if abs(x) < 0.1:
        x2 = x * x
        return 1.0 - 0.5 * x + x2 * (1.0 / 12.0 - x2 * (1.0 / 720.0 - x2 * (1.0 / 30240.0
                                                                            - x2 / 1209600.0)))
    if x > 0.0:
        e = math.exp(-x)
        return x * e / (1.0 - e)
    return x / math.expm1(x)


@njit()
def dbern(x):
    """``B'(x) = (e^x - 1 - x e^x) / (e^x - 1)^2``, B'(0) = -1/2."""
    if abs(x) < 0.1:
        x2 = x * x
        return -0.5 + x * (1.0 / 6.0 - x2 * (1.0 / 180.0 - x2 * (1.0 / 5040.0 - x2 / 151200.0)))
    if x > 0.0:
        e = math.exp(-x)
        d = 1.0 - e
        return e * (1.0 - e - x) / (d * d)
    e = math.exp(x)
    d = e - 1.0
    return (d - x * e) / (d * d)


@njit()
def face_flux(x, Bx, va, vb, d):
    """The Scharfetter-Gummel flux of ``r = 1 + v`` through a face, ``J = (B(-x) r_b - B(x)
    r_a) / d``, written in v with ``B(-x) = B(x) + x``: ``(x (1 + v_b) + B(x) (v_b - v_a)) / d``
    (module docstring); ``Bx = B(x)`` (:func:`bern`), which callers reuse."""
    return (x * (1.0 + vb) + Bx * (vb - va)) / d


@njit()
def face_flux_slope(x, va, vb):
    """``d * dJ/dx`` of :func:`face_flux` (``B'(-x) = -1 - B'(x)``): ``(1 + v_b) + B'(x) (v_b -
    v_a)``."""
    return (1.0 + vb) + dbern(x) * (vb - va)


@njit()
def seam_velocity(v, ds, dc):
    """V of eq. (2): zero Scharfetter-Gummel flux through the seam face, ``V = -(w_0 -
    w_{N-1}) / dc_{N-1}`` with ``w = s + log(1 + v)`` (the centred form of ``-d_y w`` at the
    seam)."""
    N = v.size
    return -(ds[N - 1] + math.log1p(v[0]) - math.log1p(v[N - 1])) / dc[N - 1]


@njit()
def rhs(v, ds, u, lam, hc, dc, F):
    """Right-hand side of the semi-discrete eq. (1) for ``v = r - 1`` into F; returns V (eq. (2)).

    ``F_k = (J_{k+1/2} - J_{k-1/2}) / hc_k + lam (1/r_k - 1 + u_k)`` with the Scharfetter-Gummel
    flux ``J_{k+1/2} = (B(-x) r_{k+1} - B(x) r_k) / dc_k``, ``x = ds_k + V dc_k`` (the drift
    potential ``s + V y`` across the face), written in v (module docstring).  ``v > -1``.
    """
    N = v.size
    V = seam_velocity(v, ds, dc)
    Jm = 0.0                      # flux through the seam face: zero, which is what defines V
    for k in range(N - 1):
        x = ds[k] + V * dc[k]
        J = face_flux(x, bern(x), v[k], v[k + 1], dc[k])       # one exponential per face
        F[k] = (J - Jm) / hc[k]
        Jm = J
    F[N - 1] = -Jm / hc[N - 1]
    if lam != 0.0:
        for k in range(N):
            F[k] += lam * (u[k] - v[k] / (1.0 + v[k]))
    return V


@njit()
def jacobian(v, ds, lam, hc, dc, lo, di, up, b, c):
    """Jacobian of :func:`rhs` in v (= in r): tridiagonal (lo, di, up) plus ``outer(b, c)``.

    ``lo[j] = dF_j/dr_{j-1}``, ``up[j] = dF_j/dr_{j+1}``, ``b = dF/dV``, ``c = dV/dr`` (nonzero at
    j = 0 and N-1 only).
    """
    N = v.size
    V = seam_velocity(v, ds, dc)
    for k in range(N):
        di[k] = 0.0
        lo[k] = 0.0
        up[k] = 0.0
        b[k] = 0.0
        c[k] = 0.0
    dJm = 0.0
    for k in range(N - 1):
        x = ds[k] + V * dc[k]
        Bp = bern(x)
        Bm = Bp + x                                        # B(-x) = B(x) + x
        # J_k = (Bm r_{k+1} - Bp r_k)/dc_k enters F_k with +1/hc_k and F_{k+1} with -1/hc_{k+1}
        up[k] = Bm / (dc[k] * hc[k])
        di[k] += -Bp / (dc[k] * hc[k])
        di[k + 1] += -Bm / (dc[k] * hc[k + 1])
        lo[k + 1] = Bp / (dc[k] * hc[k + 1])
        # dJ_k / dV (dx/dV = dc_k), with B'(-x) = -1 - B'(x)
        dJ = face_flux_slope(x, v[k], v[k + 1])
        b[k] = (dJ - dJm) / hc[k]
        dJm = dJ
    b[N - 1] = -dJm / hc[N - 1]
    if lam != 0.0:
        for k in range(N):
            di[k] -= lam / ((1.0 + v[k]) * (1.0 + v[k]))
    c[0] = -1.0 / (dc[N - 1] * (1.0 + v[0]))
    c[N - 1] = 1.0 / (dc[N - 1] * (1.0 + v[N - 1]))


@njit()
def factor_newton_matrix(lo, di, up, b, c, a, cp, im, y2):
    """Factor ``M = I - a (T + b c^T)`` (T tridiagonal) for :func:`solve_newton_matrix`: the
    Thomas elimination of ``M0 = I - a T`` (``cp``: super-diagonal multipliers, ``im``: inverse
    pivots), ``y2 = M0^{-1} b`` and the Sherman-Morrison denominator ``1 - a c.y2`` (returned;
    0 or non-finite: singular).

    ``H (I - a T)`` with ``H = diag(hc)`` is column diagonally dominant (the flux part of ``H T``
    has zero column sums, the reaction part is nonpositive), and elimination without pivoting is
    invariant under the row scaling H, so it is stable.
    """
    N = di.size
    m = 1.0 - a * di[0]
    cp[0] = -a * up[0] / m
    im[0] = 1.0 / m
    for k in range(1, N):
        m = (1.0 - a * di[k]) + a * lo[k] * cp[k - 1]
        cp[k] = (-a * up[k] / m) if k < N - 1 else 0.0
        im[k] = 1.0 / m
    _thomas(lo, a, cp, im, b, y2)
    return 1.0 - a * (c[0] * y2[0] + c[N - 1] * y2[N - 1])


@njit()
def _thomas(lo, a, cp, im, g, y):
    """``y = M0^{-1} g`` with the factors of :func:`factor_newton_matrix`."""
    N = g.size
    y[0] = g[0] * im[0]
    for k in range(1, N):
        y[k] = (g[k] + a * lo[k] * y[k - 1]) * im[k]
    for k in range(N - 2, -1, -1):
        y[k] -= cp[k] * y[k + 1]


@njit()
def solve_newton_matrix(lo, c, a, cp, im, y2, den, g, x):
    """``x = M^{-1} g`` for the factored ``M = M0 - a b c^T``: ``x = y1 + a y2 (c.y1) / den``
    with ``y1 = M0^{-1} g`` (Sherman-Morrison)."""
    N = g.size
    _thomas(lo, a, cp, im, g, x)
    fac = a * (c[0] * x[0] + c[N - 1] * x[N - 1]) / den
    for k in range(N):
        x[k] += fac * y2[k]


@njit()
def control_at(t, omega, dsc, dss, uc, us, ds, u):
    """Control data at time t: ``ds = sum_k dsc_k cos(k omega t) + dss_k sin(k omega t)`` (face
    differences of eps s1) and likewise u (cell values of eps u1), k = 1..K."""
    K, N = dsc.shape
    for j in range(N):
        ds[j] = 0.0
        u[j] = 0.0
    for k in range(K):
        ck = math.cos((k + 1) * omega * t)
        sk = math.sin((k + 1) * omega * t)
        for j in range(N):
            ds[j] += dsc[k, j] * ck + dss[k, j] * sk
            u[j] += uc[k, j] * ck + us[k, j] * sk


@njit()
def control_rate_at(t, omega, uc, us, udot):
    """The time derivative of the u part of :func:`control_at`: ``udot = sum_k k omega (us_k
    cos(k omega t) - uc_k sin(k omega t))``."""
    K, N = uc.shape
    for j in range(N):
        udot[j] = 0.0
    for k in range(K):
        wk = (k + 1) * omega
        ck = wk * math.cos(wk * t)
        sk = wk * math.sin(wk * t)
        for j in range(N):
            udot[j] += us[k, j] * ck - uc[k, j] * sk


@njit()
def chemical_density(v, ds, u, udot, hc, dc):
    """The chemical cost density ``lam sum_k hc_k u_k (u_k - v_k / (1 + v_k))`` written through
    the semi-discrete eq. (1) (``hc_k lam (u_k - v_k/(1+v_k)) = hc_k dv_k/dt - (J_k - J_{k-1})``)
    and summed by parts in y (no flux through the seam) and, under the period mean, in t:
    ``sum_f J_f (u_{f+1} - u_f) - sum_k hc_k v_k udot_k``.  Its period mean is the chemical cost
    of the periodic state; unlike the direct form it carries no factor lam on the small
    difference ``u - v/(1+v)`` (O(omega/lam) where the bulk is quasi-static), so the time error of
    v is not amplified by lam (:meth:`SemiDiscretisation.cost`)."""
    N = v.size
    V = seam_velocity(v, ds, dc)
    acc = 0.0
    for k in range(N - 1):
        x = ds[k] + V * dc[k]
        acc += face_flux(x, bern(x), v[k], v[k + 1], dc[k]) * (u[k + 1] - u[k])
    for k in range(N):
        acc -= hc[k] * v[k] * udot[k]
    return acc


@njit()
def _refactor(Y, ds, lam, hc, dc, a, work, fac):
    """Jacobian at Y and its Newton-matrix factors into work rows 5-9, 12-14; fac[0] = den."""
    lo, di, up, bb, cc = work[5], work[6], work[7], work[8], work[9]
    jacobian(Y, ds, lam, hc, dc, lo, di, up, bb, cc)
    fac[0] = factor_newton_matrix(lo, di, up, bb, cc, a, work[12], work[13], work[14])
    return fac[0] != 0.0 and math.isfinite(fac[0])


@njit()
def _newton_stage(Y, z, a, ds, u, lam, hc, dc, newton_tol, newton_maxit, work, fac):
    """Solve ``Y - a F(Y) = z`` for one SDIRK stage by simplified Newton from the guess in Y.

    The Newton matrix ``I - a J`` is the same for every stage of a step up to the change of J
    (a = gamma dt is), so it is factored once (``fac[1] = 1``: the factors in work are usable)
    and refreshed at the current iterate only when an update shrinks by less than a factor 10
    (full Newton then).  Y is the deviation v at the stage; the update is damped so that
    ``1 + Y`` stays positive (V involves log r).  Returns True when an undamped update fell
    below ``newton_tol`` relative to ``max |Y|`` (scale-aware, so small eps keeps its digits).
    """
    N = Y.size
    G, dx, F = work[2], work[3], work[4]
    fresh = False
    if fac[1] == 0.0:
        if not _refactor(Y, ds, lam, hc, dc, a, work, fac):
            return False
        fac[1] = 1.0
        fresh = True
    prev = math.inf
    for it in range(newton_maxit):
        rhs(Y, ds, u, lam, hc, dc, F)
        for k in range(N):
            G[k] = -(Y[k] - z[k] - a * F[k])
        solve_newton_matrix(work[5], work[9], a, work[12], work[13], work[14], fac[0], G, dx)
        step = 1.0
        for k in range(N):
            if 1.0 + Y[k] + step * dx[k] <= 0.0:
                step = min(step, 0.5 * (1.0 + Y[k]) / (-dx[k]))
        err = 0.0
        size = 0.0
        for k in range(N):
            Y[k] += step * dx[k]
            e = abs(step * dx[k])
            if not (e <= err):                # NaN makes this true, and is caught below
                err = e
            size = max(size, abs(Y[k]))
        if not math.isfinite(err):
            return False
        if err <= newton_tol * size and step == 1.0:
            return True
        if err > 0.1 * prev and not fresh:
            if not _refactor(Y, ds, lam, hc, dc, a, work, fac):
                return False
            fresh = True
        elif it > 0:
            fresh = False
        prev = err
    return False


@njit()
def sdirk_step(r, t, dt, omega, dsc, dss, uc, us, lam, hc, dc, A, newton_tol, newton_maxit,
               Kst, work):
    """One DIRK step (Butcher matrix A) of the semi-discrete eq. (1) from (t, r), in place (r
    holds v = r - 1).

    ``Kst`` (S, N) receives the stage derivatives; ``work`` (15, N) is scratch.  Returns OK, or
    NEWTON when Newton's method fails on a stage (the caller retries with a smaller step); r is
    then left unchanged.
    """
    S, N = Kst.shape
    fac = np.zeros(2)                 # [Sherman-Morrison denominator, factors usable]
    for i in range(S):
        if not _stage(i, r, t, dt, omega, dsc, dss, uc, us, lam, hc, dc, A, newton_tol,
                      newton_maxit, Kst, work, fac):
            return NEWTON
    # stiffly accurate (b = last row of A): r_{n+1} = r_n + dt sum_i b_i K_i = Y_S
    for k in range(N):
        r[k] = work[1][k]
    return OK


@njit()
def _stage(i, r, t, dt, omega, dsc, dss, uc, us, lam, hc, dc, A, newton_tol, newton_maxit,
           Kst, work, fac):
    """Stage i of the DIRK step from (t, r): the control data at ``t + c_i dt`` into work rows
    10 and 11, ``z_i`` and the stage value ``Y_i`` into rows 0 and 1, the slope into Kst[i].
    Returns False when Newton's method fails.

    An explicit first stage (``A[0, 0] = 0``, an ESDIRK such as
    :data:`~gaitsearch.full_model.semidiscrete.ESDIRK4_A`) is ``Y_0 = z_0 = r_n``, ``K_0 =
    F(t_n, r_n)``, evaluated afresh rather than taken over from the last stage of the step
    before (stiffly accurate, it is the same point): that slope is ``(Y - z) / a``, off
    ``F(Y)`` by the Newton residual over a, and a fresh F keeps the step a function of r_n
    alone (what the tangent and the adjoint differentiate; the substeps of
    :func:`integrate_period` need no carried state).  The flux differences of F sum to zero,
    so at lam = 0 the mass stays conserved to round-off through this stage."""
    S, N = Kst.shape
    z, Y = work[0], work[1]
    a = A[S - 1, S - 1] * dt
    control_at(t + (A[i, :].sum()) * dt, omega, dsc, dss, uc, us, work[10], work[11])
    for k in range(N):
        acc = r[k]
        for j in range(i):
            acc += dt * A[i, j] * Kst[j, k]
        z[k] = acc
        # predictor: the previous stage (r_n for the first); an explicit guess would be off by
        # ~lam dt where the reaction is stiff
        if i == 0:
            Y[k] = r[k]
    if i == 0 and A[0, 0] == 0.0:
        rhs(r, work[10], work[11], lam, hc, dc, Kst[0])
        return True
    if not _newton_stage(Y, z, a, work[10], work[11], lam, hc, dc, newton_tol, newton_maxit,
                         work, fac):
        return False
    # the stage slope from the stage equation, K_i = (Y_i - z_i) / a, not F(Y_i): F multiplies
    # the stage's round-off by ~1/h^2, which dt sum |b_i| ~ 17 dt would carry into r (1e-13
    # noise per period on cells of 2e-5 at dt = 1.6e-3); this way the mass sum(hc r) is
    # conserved at lam = 0 to the Newton residual (scale-aware: newton_tol times |v|)
    for k in range(N):
        Kst[i, k] = (Y[k] - z[k]) / a
    return True


@njit()
def _extremes(r):
    kmin = 0
    kmax = 0
    for k in range(r.size):
        if r[k] < r[kmin]:
            kmin = k
        if r[k] > r[kmax]:
            kmax = k
    return kmin, kmax


@njit()
def integrate_period(r, Nt, T, omega, dsc, dss, uc, us, lam, hc, dc, A, newton_tol,
                     newton_maxit, max_halvings, rho_floor, rho_ceiling, V_out, r_out, info):
    """One period of ``Nt`` DIRK steps of the semi-discrete eq. (1) from t = 0, r in place
    (r holds the deviation v = r - 1, and so does r_out).

    V_out (Nt,) and r_out (Nt, N) receive V and v at the step points t_n = n T / Nt.  A step
    whose Newton iteration fails is retried as 2, 4, ... substeps (at most 2**max_halvings).
    info (4,): [step, cell, value of r = 1 + v, most substeps used].  Returns OK, COLLAPSE (r <= rho_floor),
    BLOWUP (r >= rho_ceiling) or NEWTON.
    """
    S = A.shape[0]
    N = r.size
    dt = T / Nt
    Kst = np.empty((S, N))
    work = np.empty((15, N))
    save = np.empty(N)
    ds = np.empty(N)
    u = np.empty(N)
    info[3] = 1.0
    for n in range(Nt):
        t = n * dt
        control_at(t, omega, dsc, dss, uc, us, ds, u)
        V_out[n] = seam_velocity(r, ds, dc)
        for k in range(N):
            r_out[n, k] = r[k]
            save[k] = r[k]
        m = 1
        while True:
            status = OK
            for sub in range(m):
                status = sdirk_step(r, t + sub * (dt / m), dt / m, omega, dsc, dss, uc, us,
                                    lam, hc, dc, A, newton_tol, newton_maxit, Kst, work)
                if status != OK:
                    break
            if status == OK:
                break
            for k in range(N):
                r[k] = save[k]
            m *= 2
            if m > 2 ** max_halvings:
                info[0] = n
                info[1] = _extremes(r)[0]
                info[2] = 1.0 + r[int(info[1])]
                return NEWTON
        if m > info[3]:
            info[3] = m
        kmin, kmax = _extremes(r)
        if not (1.0 + r[kmin] > rho_floor):
            info[0], info[1], info[2] = n + 1, kmin, 1.0 + r[kmin]
            return COLLAPSE
        if not (1.0 + r[kmax] < rho_ceiling):
            info[0], info[1], info[2] = n + 1, kmax, 1.0 + r[kmax]
            return BLOWUP
    return OK


# ----------------------------------------------------------------------------------------------
# tangent-linear model: derivatives of one period with respect to the control's coefficients
@njit()
def _control_tangents(t, omega, Tdsc, Tdss, Tuc, Tus, dds, du):
    """:func:`control_at` for each of the P coefficient directions: dds, du (P, N)."""
    P, K, N = Tdsc.shape
    for p in range(P):
        control_at(t, omega, Tdsc[p], Tdss[p], Tuc[p], Tus[p], dds[p], du[p])


@njit()
def _control_rate_tangents(t, omega, Tuc, Tus, dudot):
    """:func:`control_rate_at` for each of the P coefficient directions: dudot (P, N)."""
    for p in range(Tuc.shape[0]):
        control_rate_at(t, omega, Tuc[p], Tus[p], dudot[p])


@njit()
def _flux_x_derivative(v, ds, dc, gJ):
    """``gJ[k] = dJ_k / dx_k`` for the faces k < N-1 (gJ[N-1] = 0: the seam flux is zero)."""
    N = v.size
    V = seam_velocity(v, ds, dc)
    for k in range(N - 1):
        x = ds[k] + V * dc[k]
        gJ[k] = face_flux_slope(x, v[k], v[k + 1]) / dc[k]
    gJ[N - 1] = 0.0


@njit()
def _rhs_control_derivative(gJ, b, lam, hc, dc, dds, du, out):
    """``dF/d(control) . (dds, du)`` for one direction: the face fluxes through x = ds + V dc,
    V through the seam difference (``dV = -dds_{N-1} / dc_{N-1}``, entering as b dV), and the
    reaction ``lam du``."""
    N = hc.size
    dV = -dds[N - 1] / dc[N - 1]
    prev = 0.0
    for k in range(N):
        cur = gJ[k] * dds[k]
        out[k] = (cur - prev) / hc[k] + b[k] * dV + lam * du[k]
        prev = cur


@njit()
def _step_point_sensitivities(v, X, ds, u, udot, dds, du, dudot, lam, hc, dc, dV, dmech,
                              dchem):
    """Add the derivatives of V (eq. (2)) and of the two cost densities of
    SemiDiscretisation.cost (the chemical one in the form of :func:`chemical_density`) at one
    step point, for every direction (X: (P, N) tangents of v; dds, du, dudot: of the control)."""
    P, N = X.shape
    w = np.empty(N)                   # 1 / r
    dq = np.empty(N)                  # face differences of log r, the seam last
    Bp = np.empty(N)                  # B(x_f), B(-x_f), J_f, dJ_f/dx_f on the faces f < N-1
    Bm = np.empty(N)
    J = np.empty(N)
    gJ = np.empty(N)
    for k in range(N):
        w[k] = 1.0 / (1.0 + v[k])
    for j in range(N):
        jn = j + 1 if j < N - 1 else 0
        dq[j] = math.log1p(v[jn]) - math.log1p(v[j])
    if lam != 0.0:
        V = seam_velocity(v, ds, dc)
        for f in range(N - 1):
            x = ds[f] + V * dc[f]
            Bp[f] = bern(x)
            Bm[f] = Bp[f] + x
            J[f] = face_flux(x, Bp[f], v[f], v[f + 1], dc[f])
            gJ[f] = face_flux_slope(x, v[f], v[f + 1]) / dc[f]
    for p in range(P):
        dV[p] = -(dds[p, N - 1] + X[p, 0] * w[0] - X[p, N - 1] * w[N - 1]) / dc[N - 1]
        m = 0.0
        for j in range(N):
            jn = j + 1 if j < N - 1 else 0
            ddq = X[p, jn] * w[jn] - X[p, j] * w[j]
            m += ((2.0 * ds[j] + dq[j]) * dds[p, j] + ds[j] * ddq) / dc[j]
        dmech[p] += m
        if lam != 0.0:
            c = 0.0
            for f in range(N - 1):
                dJ = ((Bm[f] * X[p, f + 1] - Bp[f] * X[p, f]) / dc[f]
                      + gJ[f] * (dds[p, f] + dV[p] * dc[f]))
                c += dJ * (u[f + 1] - u[f]) + J[f] * (du[p, f + 1] - du[p, f])
            for k in range(N):
                c -= hc[k] * (X[p, k] * udot[k] + v[k] * dudot[p, k])
            dchem[p] += c


@njit()
def jacobian_apply(lo, di, up, b, c, x, out):
    """``out = (T + b c^T) x`` for the Jacobian of :func:`jacobian` (c nonzero at 0 and N-1)."""
    N = x.size
    cx = c[0] * x[0] + c[N - 1] * x[N - 1]
    for k in range(N):
        acc = di[k] * x[k] + b[k] * cx
        if k > 0:
            acc += lo[k] * x[k - 1]
        if k < N - 1:
            acc += up[k] * x[k + 1]
        out[k] = acc


@njit()
def _explicit_stage_tangent(v, X, lam, hc, dc, dds, du, work, gJ, rhsP, dK0):
    """The tangent of an explicit first stage ``K_0 = F(t_n, v_n)`` (:func:`_stage`): ``dK_0 =
    J(v_n) X_p + F_c(v_n) . dc_p`` for each direction p, the control data at t_n in work rows
    10 and 11 (the Jacobian goes to rows 5-9, which the next stage refactors anyway)."""
    ds = work[10]
    jacobian(v, ds, lam, hc, dc, work[5], work[6], work[7], work[8], work[9])
    _flux_x_derivative(v, ds, dc, gJ)
    for p in range(X.shape[0]):
        jacobian_apply(work[5], work[6], work[7], work[8], work[9], X[p], dK0[p])
        _rhs_control_derivative(gJ, work[8], lam, hc, dc, dds[p], du[p], rhsP)
        for k in range(v.size):
            dK0[p, k] += rhsP[k]


@njit()
def _implicit_stage_tangent(i, X, A, dt, a, lam, hc, dc, dds, du, work, fac, gJ, rhsP, dz, dK):
    """The tangent of the converged implicit stage i (stage value in work row 1, its control
    data in rows 10, 11): ``(I - a J(Y_i)) dY_i = dz_i + a F_c(Y_i) . dc`` with ``dz_i = X +
    dt sum_{j<i} A_ij dK_j``, ``dK_i = (dY_i - dz_i) / a``, the Newton matrix refactored at
    Y_i (exactly).  Returns False where it is singular."""
    P, N = X.shape
    Y = work[1]
    if not _refactor(Y, work[10], lam, hc, dc, a, work, fac):
        return False
    _flux_x_derivative(Y, work[10], dc, gJ)
    for p in range(P):
        for k in range(N):
            acc = X[p, k]
            for j in range(i):
                acc += dt * A[i, j] * dK[j, p, k]
            dz[p, k] = acc
        _rhs_control_derivative(gJ, work[8], lam, hc, dc, dds[p], du[p], rhsP)
        for k in range(N):
            rhsP[k] = dz[p, k] + a * rhsP[k]
        solve_newton_matrix(work[5], work[9], a, work[12], work[13], work[14], fac[0], rhsP,
                            work[2])
        for k in range(N):
            dK[i, p, k] = (work[2][k] - dz[p, k]) / a
    return True


@njit()
def tangent_period(r, X, Nt, T, omega, dsc, dss, uc, us, Tdsc, Tdss, Tuc, Tus, lam, hc, dc, A,
                   newton_tol, newton_maxit, dV_out, dmech, dchem):
    """One period of the DIRK steps of :func:`integrate_period` (no substeps) together with
    its discrete tangent-linear model for P coefficient directions.

    r (N,) is the deviation v at t = 0 and X (P, N) its tangents, both advanced in place.  The
    tangent of implicit stage i solves ``(I - a J(Y_i)) dY_i = dz_i + a F_c(Y_i) . dc`` with
    ``dz_i``, ``dK_i = (dY_i - dz_i) / a`` as in the step (:func:`_implicit_stage_tangent`),
    that of an explicit first stage is ``dK_0 = J(v_n) X + F_c(v_n) . dc``
    (:func:`_explicit_stage_tangent`), so it is the exact derivative of the discrete period
    map.  dV_out (Nt, P) receives dV at the step points; dmech, dchem (P,) accumulate the sums
    over the step points of the derivatives of the cost densities.  Returns OK or NEWTON.
    """
    S = A.shape[0]
    P, N = X.shape
    dt = T / Nt
    a = A[S - 1, S - 1] * dt
    Kst = np.empty((S, N))
    dK = np.empty((S, P, N))
    work = np.empty((15, N))
    dz = np.empty((P, N))
    dds = np.empty((P, N))
    du = np.empty((P, N))
    gJ = np.empty(N)
    rhsP = np.empty(N)
    fac = np.zeros(2)
    ds = np.empty(N)
    u = np.empty(N)
    udot = np.empty(N)
    dudot = np.empty((P, N))
    Y = work[1]
    for n in range(Nt):
        t = n * dt
        control_at(t, omega, dsc, dss, uc, us, ds, u)
        control_rate_at(t, omega, uc, us, udot)
        _control_tangents(t, omega, Tdsc, Tdss, Tuc, Tus, dds, du)
        _control_rate_tangents(t, omega, Tuc, Tus, dudot)
        _step_point_sensitivities(r, X, ds, u, udot, dds, du, dudot, lam, hc, dc, dV_out[n],
                                  dmech, dchem)
        fac[1] = 0.0
        for i in range(S):
            if not _stage(i, r, t, dt, omega, dsc, dss, uc, us, lam, hc, dc, A, newton_tol,
                          newton_maxit, Kst, work, fac):
                return NEWTON
            _control_tangents(t + (A[i, :].sum()) * dt, omega, Tdsc, Tdss, Tuc, Tus, dds, du)
            if i == 0 and A[0, 0] == 0.0:
                _explicit_stage_tangent(r, X, lam, hc, dc, dds, du, work, gJ, rhsP, dK[0])
            elif not _implicit_stage_tangent(i, X, A, dt, a, lam, hc, dc, dds, du, work, fac,
                                             gJ, rhsP, dz, dK):
                return NEWTON
        # the last stage's tangent is the new X (stiffly accurate: r_{n+1} = Y_S)
        for k in range(N):
            r[k] = Y[k]
        for p in range(P):
            for k in range(N):
                X[p, k] = dz[p, k] + a * dK[S - 1, p, k]
    return OK
