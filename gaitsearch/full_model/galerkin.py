"""Compiled kernels of the full model's spectral-element discretisation in y: the element
terms of the Galerkin equations at every time point, their Jacobian blocks, the products with
those blocks and their transposes, and the cost densities.

The discretisation (:mod:`gaitsearch.full_model`, "Discretisation").  On element e with LGL
points ``y_q``, weights ``w_q`` and differentiation matrix ``D`` (``D[q, i] = l_i'(y_q)``) the
density deviation ``v = r - 1`` is a polynomial, ``l = log(1 + v)`` is taken at the points,
and with the control's ``s' = eps s1'`` and ``u = eps u1`` there

    a_q = s'_q + (D l)_q + V,        J_q = r_q a_q                      (the flux r (d_y w + V))
    G_i = - sum_q w_q D[q, i] J_q + lam w_i (u_i - v_i / r_i)

is element e's share of the Galerkin equation of node i (GLL quadrature of ``int phi_i d_t r =
-int phi_i' J + lam int phi_i (1/r - 1 + u)``, the edge terms zero: J = 0 at both edges).
Summed over the elements of a node it equals ``W_i dv_i/dt`` (W the lumped mass).  The seam
node belongs to the first and the last element, and each half holds by itself (J = 0 on
both sides, not only J continuous), which is the equation for V:

    g = G^(0)_0 / w^(0)_0 - G^(E-1)_p / w^(E-1)_p = 0                   (both shares give dv_0/dt)

The kernels take all Nt time points at once: v (Nt, N) in global node order, V (Nt,), s' and
u (Nt, E, p + 1) at the element points.  Jacobian blocks: ``A[n, e] = dG^(e)/dv`` (p + 1
square, element-local), ``b[n, e] = dG^(e)/dV``, ``c[n] = dg/dv`` on the points of the first
(row 0) and last (row 1) element, ``d[n] = dg/dV``.
"""
import math

import numpy as np

from gaitsearch.kernel_cache import njit

# status of element_terms
OK, NONPOSITIVE = 0, 1


@njit()
def element_terms(v, V, sp, u, Dref, wref, h, lam, G, g, A, b, c, d, with_jacobian):
    """G (Nt, N) assembled, g (Nt,) and, with_jacobian, the blocks A, b, c, d (module
    docstring).  Returns NONPOSITIVE (and stops) where some ``1 + v <= 0``."""
    Nt, N = v.shape
    E, P1 = sp.shape[1], sp.shape[2]
    p = P1 - 1
    ve = np.empty(P1)
    r = np.empty(P1)
    ell = np.empty(P1)
    a = np.empty(P1)
    wJ = np.empty(P1)
    w = np.empty(P1)
    Ge = np.empty(P1)
    De = np.empty((P1, P1))
    T = np.empty((P1, P1))
    for n in range(Nt):
        for k in range(N):
            G[n, k] = 0.0
        g0 = 0.0
        gL = 0.0
        for e in range(E):
            s = 2.0 / h[e]
            for i in range(P1):
                for j in range(P1):
                    De[i, j] = s * Dref[i, j]
            for j in range(P1):
                idx = (e * p + j) % N
                ve[j] = v[n, idx]
                r[j] = 1.0 + ve[j]
                if not r[j] > 0.0:
                    return NONPOSITIVE
                ell[j] = math.log1p(ve[j])
                w[j] = wref[j] * h[e] / 2.0
            for q in range(P1):
                acc = sp[n, e, q] + V[n]
                for j in range(P1):
                    acc += De[q, j] * ell[j]
                a[q] = acc
                wJ[q] = w[q] * r[q] * acc
            for i in range(P1):
                acc = 0.0
                for q in range(P1):
                    acc -= De[q, i] * wJ[q]
                if lam != 0.0:
                    acc += lam * w[i] * (u[n, e, i] - ve[i] / r[i])
                Ge[i] = acc
                G[n, (e * p + i) % N] += acc
            if e == 0:
                g0 = Ge[0] / w[0]
            if e == E - 1:
                gL = Ge[p] / w[p]
            if with_jacobian:
                # dJ_q/dv_j = delta_qj a_q + r_q D[q, j] / r_j
                # A_ij = -w_j D[j, i] a_j - sum_q D[q, i] w_q r_q D[q, j] / r_j - delta_ij lam w_i/r_i^2
                for q in range(P1):
                    for j in range(P1):
                        T[q, j] = w[q] * r[q] * De[q, j] / r[j]
                for i in range(P1):
                    bi = 0.0
                    for q in range(P1):
                        bi -= De[q, i] * w[q] * r[q]
                    b[n, e, i] = bi
                    for j in range(P1):
                        acc = -w[j] * De[j, i] * a[j]
                        for q in range(P1):
                            acc -= De[q, i] * T[q, j]
                        A[n, e, i, j] = acc
                    if lam != 0.0:
                        A[n, e, i, i] -= lam * w[i] / (r[i] * r[i])
                if e == 0:
                    for j in range(P1):
                        c[n, 0, j] = A[n, e, 0, j] / w[0]
                    d[n] = b[n, e, 0] / w[0]
                if e == E - 1:
                    for j in range(P1):
                        c[n, 1, j] = -A[n, e, p, j] / w[p]
                    d[n] -= b[n, e, p] / w[p]
        g[n] = g0 - gL
    return OK


@njit()
def apply_blocks(A, b, c, d, index, xv, xV, yv, yV):
    """``yv = -(A xv + b xV)`` (assembled) and ``yV = c . xv + d xV`` at every time point:
    the Jacobian of ``(-G, g)`` applied to a direction (xv (Nt, N), xV (Nt,)); ``index`` (E,
    p + 1) the global node of each element point."""
    Nt, E, P1 = b.shape
    N = xv.shape[1]
    xe = np.empty(P1)
    for n in range(Nt):
        for k in range(N):
            yv[n, k] = 0.0
        acc = d[n] * xV[n]
        for j in range(P1):
            acc += c[n, 0, j] * xv[n, index[0, j]] + c[n, 1, j] * xv[n, index[E - 1, j]]
        yV[n] = acc
        for e in range(E):
            for j in range(P1):
                xe[j] = xv[n, index[e, j]]
            for i in range(P1):
                s = b[n, e, i] * xV[n]
                for j in range(P1):
                    s += A[n, e, i, j] * xe[j]
                yv[n, index[e, i]] -= s


@njit()
def apply_blocks_transposed(A, b, c, d, index, yv, yV, xv, xV):
    """The transpose of :func:`apply_blocks`: ``(xv, xV)`` with ``xv . dv + xV . dV = yv .
    (-(A dv + b dV)) + yV . (c . dv + d dV)`` for every direction."""
    Nt, E, P1 = b.shape
    N = yv.shape[1]
    ye = np.empty(P1)
    for n in range(Nt):
        for k in range(N):
            xv[n, k] = 0.0
        accV = d[n] * yV[n]
        for j in range(P1):
            xv[n, index[0, j]] += c[n, 0, j] * yV[n]
            xv[n, index[E - 1, j]] += c[n, 1, j] * yV[n]
        for e in range(E):
            for i in range(P1):
                ye[i] = yv[n, index[e, i]]
                accV -= b[n, e, i] * ye[i]
            for j in range(P1):
                s = 0.0
                for i in range(P1):
                    s += A[n, e, i, j] * ye[i]
                xv[n, index[e, j]] -= s
        xV[n] = accV


@njit()
def cost_terms(v, V, sp, u, ut, Dref, wref, h, with_gradient, mech, chem, dmech, dchem,
               dchemV, gsp, gu, gut):
    """The cost densities at every time point (their period means are the costs of
    :class:`~gaitsearch.full_model.periodic.FullModelSolution`):

    * mechanical ``int -f d_y w dy = sum_q w_q s'_q (s'_q + (D l)_q)`` (``f = -d_y s``);
    * chemical ``lam int u (u + 1/r - 1) dy``, written through the discrete equations (module
      docstring: ``lam w_i (u_i - v_i/r_i) = G_i + sum_q w_q D[q, i] J_q``, summed with u and by
      parts in time) as ``sum_q w_q J_q (D u)_q - sum_i w_i v_i (d_t u)_i``, which carries no
      factor lam (the small difference ``u - v/r`` of the quasi-static bulk is never formed).

    mech, chem (Nt,).  With with_gradient: their derivatives in v (dmech, dchem (Nt, N)), the
    chemical one in V (dchemV (Nt,)), and in the control data at the element points, gsp[0]
    and gsp[1] (mechanical, chemical; (2, Nt, E, p + 1)) for s', gu and gut for u and d_t u
    (chemical only)."""
    Nt, N = v.shape
    E, P1 = sp.shape[1], sp.shape[2]
    p = P1 - 1
    ve = np.empty(P1)
    r = np.empty(P1)
    ell = np.empty(P1)
    dl = np.empty(P1)
    up = np.empty(P1)
    w = np.empty(P1)
    De = np.empty((P1, P1))
    for n in range(Nt):
        m = 0.0
        ch = 0.0
        if with_gradient:
            for k in range(N):
                dmech[n, k] = 0.0
                dchem[n, k] = 0.0
            dchemV[n] = 0.0
        for e in range(E):
            s = 2.0 / h[e]
            for i in range(P1):
                for j in range(P1):
                    De[i, j] = s * Dref[i, j]
            for j in range(P1):
                ve[j] = v[n, (e * p + j) % N]
                r[j] = 1.0 + ve[j]
                ell[j] = math.log1p(ve[j])
                w[j] = wref[j] * h[e] / 2.0
            for q in range(P1):
                acc = 0.0
                acc2 = 0.0
                for j in range(P1):
                    acc += De[q, j] * ell[j]
                    acc2 += De[q, j] * u[n, e, j]
                dl[q] = acc
                up[q] = acc2
            for q in range(P1):
                a = sp[n, e, q] + dl[q] + V[n]
                m += w[q] * sp[n, e, q] * (sp[n, e, q] + dl[q])
                ch += w[q] * r[q] * a * up[q] - w[q] * ve[q] * ut[n, e, q]
                if with_gradient:
                    gsp[0, n, e, q] = w[q] * (2.0 * sp[n, e, q] + dl[q])
                    gsp[1, n, e, q] = w[q] * r[q] * up[q]
                    gut[n, e, q] = -w[q] * ve[q]
                    dchemV[n] += w[q] * r[q] * up[q]
            if with_gradient:
                for j in range(P1):
                    gj = (e * p + j) % N
                    sm = 0.0
                    sc = 0.0
                    for q in range(P1):
                        sm += w[q] * sp[n, e, q] * De[q, j]
                        sc += w[q] * up[q] * r[q] * De[q, j]
                    a = sp[n, e, j] + dl[j] + V[n]
                    dmech[n, gj] += sm / r[j]
                    dchem[n, gj] += w[j] * up[j] * a + sc / r[j] - w[j] * ut[n, e, j]
                    guj = 0.0
                    for q in range(P1):
                        guj += w[q] * r[q] * (sp[n, e, q] + dl[q] + V[n]) * De[q, j]
                    gu[n, e, j] = guj
        mech[n] = m
        chem[n] = ch


@njit()
def control_adjoint(lv, lV, v, Dref, wref, h, lam, gsp, gu):
    """The adjoint's contraction with the control derivative of the equations: for adjoint
    vectors ``(lv (Nt, N), lV (Nt,))`` of the rows ``(W d_t v - G, g)``, the arrays ``gsp,
    gu (Nt, E, p + 1)`` with ``sum (lv . dR_v + lV dR_g) = sum (gsp ds' + gu du)`` for every
    change ``(ds', du)`` of the control data at the element points (``dG^(e)_i/ds'_q = -w_q
    D[q, i] r_q``, ``dG^(e)_i/du_i = lam w_i``; R_v = W d_t v - G, so its derivative is minus
    that of G)."""
    Nt, N = v.shape
    E, P1 = gsp.shape[1], gsp.shape[2]
    p = P1 - 1
    w = np.empty(P1)
    coef = np.empty(P1)
    for n in range(Nt):
        for e in range(E):
            s = 2.0 / h[e]
            for j in range(P1):
                w[j] = wref[j] * h[e] / 2.0
            # coefficient of each G^(e)_i in sum lv . R_v + lV g: -lv_i, and lV / w_0 (first
            # element, i = 0) or -lV / w_p (last element, i = p) through g
            for i in range(P1):
                coef[i] = -lv[n, (e * p + i) % N]
            if e == 0:
                coef[0] += lV[n] / w[0]
            if e == E - 1:
                coef[p] -= lV[n] / w[p]
            for q in range(P1):
                rq = 1.0 + v[n, (e * p + q) % N]
                acc = 0.0
                for i in range(P1):
                    acc += coef[i] * s * Dref[q, i]
                gsp[n, e, q] = -w[q] * rq * acc
            for i in range(P1):
                gu[n, e, i] = coef[i] * lam * w[i]
