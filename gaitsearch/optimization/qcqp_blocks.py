"""The QCQP of :mod:`gaitsearch.optimization.qcqp` for large bases with block-diagonal forms.

    maximise  x'Px   subject to   x'Cx = cost,   x'Ax <= a,

with C and A block-diagonal by (k, l) (blocks of at most 8 x 8) and P block-diagonal by
harmonic (:mod:`gaitsearch.linalg.blockdiag`).  The dense route factorises A, whitens P and C
and then solves 10 to 30 eigenproblems of ``P - mu C``, each O(n**3).  Here:

1. **Whitening by blocks**: ``A = R'R`` block by block, ``C_w = R^-T C R^-1`` block-diagonal;
   ``P_w = R^-T P R^-1`` is never formed: ``P_w y = R^-T (P (R^-1 y))`` costs one product with
   P and O(n) block work.
2. **Subspace search** (Davidson): the normalised problem ``max y'P_w y``, ``y'C_w y = c``,
   ``|y| <= 1`` is solved exactly (with its dual certificate) on a subspace V by the dense
   solver; the subspace is extended by the residual r of the top Ritz pair (theta, u) of
   ``P_w - mu C_w`` at the subspace's multiplier mu, its Davidson correction
   ``(D - theta I)^-1 r`` (D the (k, l) block diagonal of ``P_w - mu C_w``: exact in C_w, which
   dominates at large lambda, where plain Krylov vectors stall) and a Krylov vector
   (restarted on the top Ritz vectors), until ``|r|`` is below EIG_TOL and ``|r|**2 / gap``,
   the error bound of theta, below EIG_ERROR: the subspace's dual bound is then the full
   problem's.  Each step costs a few products with P, O(n**2).
3. **Certificate**: the bound ``mu cost + nu' a`` holds when ``P - mu C - nu' A`` is negative
   semidefinite (``nu' = nu + delta``, delta of the size of ``|r|**2 / gap`` and of the
   factorisation's round-off), which one Cholesky factorisation of ``nu' A + mu C - P`` per
   harmonic proves: O(n**3 / 3), in rectangular full packed storage (LAPACK ``dpftrf``), so
   the one n x n temporary beside P is half of one.  The subspace optimum is feasible, so
   primal and dual are both in hand: the gap is delta.

Should the factorisation fail (a direction of larger ``lambda_max(P_w - mu C_w)`` outside the
subspace), or the search not converge, or the problem be the boundary case, the caller's dense
route solves the problem instead.  The results agree with the dense route to round-off
(tests/test_blockdiag.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaitsearch import progress
from gaitsearch.linalg import packed_cholesky
from gaitsearch.linalg.blockdiag import BlockDiag, as_blocks

__all__ = ["LARGE_N", "applicable", "solve_large"]

#: smallest n for which the subspace route is used (below it the dense route is as fast;
#: tuned: see docs/tuning.md); MAX_DIM and KEEP likewise
LARGE_N = 256
EIG_TOL = 1e-9       # Ritz residual: the top eigenvalue is then exact to |r|^2 / gap ...
EIG_ERROR = 1e-16    # ... which must be below this (a small gap asks for a smaller residual)
RESIDUAL_FLOOR = 1e-13   # or the residual at round-off
KRYLOV = 3           # vectors added per step: r, t = (D - theta)^-1 r, M t (M = Ph - mu Ch)
MAX_OUTER = 20       # restarts at most (a cap on the work; the residual returned tells)
MAX_DIM = 72         # subspace size at which the search restarts on its top Ritz vectors
KEEP = 24            # Ritz vectors kept at a restart
MAX_STEPS = 150      # subspace steps at most over all restarts (a cap, as MAX_OUTER)


def applicable(P, C, A) -> bool:
    """Whether the subspace route applies: n >= LARGE_N, C and A block-diagonal of one layout
    with small blocks, P a BlockDiag whose blocks are unions of theirs (or dense)."""
    if not (isinstance(C, BlockDiag) and isinstance(A, BlockDiag) and C.same_layout(A)):
        return False
    return C.n >= LARGE_N and max(ix.shape[1] for ix in A.index) <= 64


class _Whitened:
    """``y -> R^-T P R^-1 y / sP`` without forming it."""

    def __init__(self, P: BlockDiag, R_inv: BlockDiag, sP=1.0):
        self.P, self.R_inv, self.sP, self.n = P, R_inv, sP, P.n

    def __matmul__(self, Y):
        return (self.R_inv.T @ (self.P @ (self.R_inv @ Y))) / self.sP


@dataclass
class _Problem:
    """The whitened, normalised problem ``max y'Ph y``, ``y'Ch y = c``, ``|y| <= 1``."""
    Ph: _Whitened
    Ch: BlockDiag        # C_w / kappa (lambda_max = 1)
    Pd: BlockDiag        # the (k, l) diagonal blocks of Ph (the preconditioner's part of Ph)
    c: float
    kappa: float
    a_eff: float


def whiten(P, C, A, cost, amplitude, tol, infeasible):
    """Step 1 (module docstring); raises ``infeasible(kappa)`` beyond the amplitude bound."""
    try:
        R_inv = A.cholesky_upper().inv()
    except ValueError:
        raise ValueError("the amplitude form A must be positive definite") from None
    Cw = R_inv.T @ C @ R_inv
    Cw = Cw.map_blocks(lambda d: 0.5 * (d + d.transpose(0, 2, 1)))
    kappa = float(Cw.eigvalsh()[-1])
    chat = cost / amplitude / kappa if kappa > 0 else math.inf
    if not chat <= 1.0 + tol:
        raise infeasible(kappa)
    Ph = _Whitened(as_blocks(P), R_inv)
    Ph.sP = _scale(Ph, np.random.default_rng(0))
    Pd = R_inv.T @ _diagonal_blocks_of(as_blocks(P), A) @ R_inv
    return _Problem(Ph=Ph, Ch=Cw / kappa, Pd=Pd / Ph.sP, c=chat / max(1.0, chat), kappa=kappa,
                    a_eff=max(1.0, chat))


def _diagonal_blocks_of(P: BlockDiag, fine: BlockDiag) -> BlockDiag:
    """The blocks of P on the diagonal blocks of the finer layout of ``fine``."""
    pos = np.full(P.n, -1, dtype=np.intp)
    data = [np.zeros(ix.shape + (ix.shape[1],)) for ix in fine.index]
    for hix, stack in zip(P.index, P.data):
        for h, blk in zip(hix, stack):
            pos[:] = -1
            pos[h] = np.arange(h.size)
            for ix, d in zip(fine.index, data):
                sel = pos[ix[:, 0]] >= 0
                p = pos[ix[sel]]
                d[sel] = blk[p[:, :, None], p[:, None, :]]
    return BlockDiag(P.n, fine.index, data)


def _precondition(pb: _Problem, mu, theta, r):
    """The Davidson correction ``(D - theta I)^-1 r`` with D the (k, l) block diagonal of
    ``Ph - mu Ch`` (exact in Ch, which dominates at large mu); r itself where singular."""
    t = np.empty_like(r)
    for ix, dp, dc in zip(pb.Pd.index, pb.Pd.data, pb.Ch.data):
        M = dp - mu * dc - theta * np.eye(ix.shape[1])
        try:
            t[ix] = np.linalg.solve(M, r[ix][:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            t[ix] = r[ix]
    return t


def _scale(op, rng):
    """An estimate of ``|P_w|`` (largest |Ritz value| on a small Krylov space): the unit of the
    normalised problem (any positive scale is exact; this one makes ``|Ph|`` about 1)."""
    G = rng.standard_normal((op.n, 4))
    Q = _orth_against(None, np.hstack([G, op @ G, op @ (op @ G)]))
    return float(np.abs(np.linalg.eigvalsh(Q.T @ (op @ Q))).max()) or 1.0


def _orth_against(V, W, drop=1e-8):
    """Columns of W orthonormalised against V (orthonormal) and each other (Gram-Schmidt twice,
    then QR); a column keeping less than ``drop`` of its norm is dropped."""
    W = W / np.maximum(np.linalg.norm(W, axis=0), 1e-300)
    for _ in range(2):
        if V is not None and V.shape[1]:
            W = W - V @ (V.T @ W)
    Q, T = np.linalg.qr(W)
    W = Q[:, np.abs(np.diag(T)) > drop]
    if V is not None and V.shape[1] and W.shape[1]:
        W, _ = np.linalg.qr(W - V @ (V.T @ W))
    return W


class _Subspace:
    """V with the products P V and C V kept (one product with the forms per new column)."""

    def __init__(self, Ph, Ch, W):
        self.Ph, self.Ch = Ph, Ch
        self.V = _orth_against(None, W)
        self.PV, self.CV = Ph @ self.V, Ch @ self.V

    def add(self, W):
        W = _orth_against(self.V, W)
        if W.shape[1]:
            self.V = np.hstack([self.V, W])
            self.PV = np.hstack([self.PV, self.Ph @ W])
            self.CV = np.hstack([self.CV, self.Ch @ W])
        return W.shape[1]

    def rotate(self, Z):
        """Restart on the columns ``V Z`` (Z orthonormal)."""
        self.V, self.PV, self.CV = self.V @ Z, self.PV @ Z, self.CV @ Z

    def projected(self):
        Ps, Cs = self.V.T @ self.PV, self.V.T @ self.CV
        return 0.5 * (Ps + Ps.T), 0.5 * (Cs + Cs.T)


def _start_block(pb: _Problem, rng):
    """Top eigenvectors of Ch (the subspace problem is then feasible), random directions and
    their first Krylov vectors under Ph."""
    Ch, n = pb.Ch, pb.Ch.n
    tops = []
    for ix, d in zip(Ch.index, Ch.data):
        ev, U = np.linalg.eigh(d)
        for b in np.flatnonzero(ev[:, -1] >= 1.0 - 1e-8):
            u = np.zeros(n)
            u[ix[b]] = U[b, :, -1]
            tops.append(u)
    G = rng.standard_normal((n, 4))
    return np.column_stack(tops[:4] + [G, pb.Ph @ G, pb.Ph @ (pb.Ph @ G)])


def _converge_top(pb, sub: _Subspace, mu, max_steps):
    """Davidson on ``Ph - mu Ch``: extend the subspace by the residual of its top Ritz pair and
    Krylov vectors of it until the residual is below EIG_TOL and the top eigenvalue's error
    bound ``|r|**2 / gap`` below EIG_ERROR (or the residual at RESIDUAL_FLOOR).  Returns ``(residual, gap, steps,
    grown)``: the Ritz residual norm, the gap below the top Ritz cluster, the steps taken and
    whether the subspace changed."""
    grown, res, gap = False, math.inf, 1.0
    for step in range(max_steps):
        Ps, Cs = sub.projected()
        th, U = np.linalg.eigh(Ps - mu * Cs)
        u = U[:, -1]
        r = (sub.PV - mu * sub.CV) @ u - th[-1] * (sub.V @ u)
        res = float(np.linalg.norm(r))
        below = th[th < th[-1] - 1e-8 * max(1.0, abs(th[-1]))]
        gap = float(th[-1] - below[-1]) if below.size else 1.0
        if res <= EIG_TOL and (res * res <= EIG_ERROR * gap or res <= RESIDUAL_FLOOR):
            return res, gap, step, grown
        new = [r, _precondition(pb, mu, th[-1], r)]
        for _ in range(KRYLOV - 2):
            new.append(sub.Ph @ new[-1] - mu * (sub.Ch @ new[-1]))
            new[-1] /= max(np.linalg.norm(new[-1]), 1e-300)
        if sub.V.shape[1] + len(new) > MAX_DIM:
            sub.rotate(_orth_against(None, U[:, -KEEP:]))
        grown = bool(sub.add(np.column_stack(new))) or grown
        if not grown:
            break
    return res, gap, max_steps, grown


def search(pb: _Problem, dense_solver, rng):
    """Step 2: ``(y, mu, nu, residual, gap, steps)``: the subspace optimum and multipliers
    (solved exactly by ``dense_solver``), once the subspace holds the top eigenpair of
    ``Ph - mu Ch`` at its own multiplier to EIG_TOL (module docstring)."""
    sub = _Subspace(pb.Ph, pb.Ch, _start_block(pb, rng))
    steps = 0
    progress.stage("QCQP")
    for _ in range(MAX_OUTER):
        Ps, Cs = sub.projected()
        sol = dense_solver(Ps, Cs, np.eye(Ps.shape[0]), pb.c, 1.0)
        y = sub.V @ sol.x
        res, gap, taken, grown = _converge_top(pb, sub, sol.mu, MAX_STEPS - steps)
        steps += taken + 1
        progress.advance(taken + 1, residual=f"{res:.1e}")
        if not grown or steps >= MAX_STEPS:
            break
    return y, sol.mu, sol.nu, res, gap, steps


def _packed(P_h, corrections):
    """``-P_h`` plus ``corrections`` (rows, cols, values; row <= col) in LAPACK's rectangular
    full packed storage (TRANSR='N', UPLO='U', even order m): a (m/2, m + 1) C-order array
    (the Fortran (m + 1, m/2) array) holding the upper triangle."""
    m = P_h.shape[0]
    k = m // 2
    R = np.empty((k, m + 1))
    np.negative(P_h[k:, :k], out=R[:, :k])
    for j in range(k):
        np.negative(P_h[k + j, k:k + j + 1], out=R[j, k:k + j + 1])
        np.negative(P_h[j, j:k], out=R[j, k + 1 + j:])
    p, q, v = corrections
    low = q < k
    rows = np.where(low, p, q - k)
    cols = np.where(low, k + 1 + q, p)
    np.add.at(R, (rows, cols), v)
    return R


def certify(P, C, A, mu, nu):
    """Step 3: whether ``nu A + mu C - P`` is positive definite, by one Cholesky factorisation
    (``dpftrf``) per block of P (an odd block is bordered by a unit row and column)."""
    P = as_blocks(P)
    owner = np.full(P.n, -1, dtype=np.intp)
    local = np.empty(P.n, dtype=np.intp)
    blocks = [(h, blk) for ix, stack in zip(P.index, P.data) for h, blk in zip(ix, stack)]
    for b, (h, _) in enumerate(blocks):
        owner[h], local[h] = b, np.arange(h.size)
    progress.stage("certificate", len(blocks))
    for b, (h, blk) in enumerate(blocks):
        ps, qs, vs = [], [], []
        for ix, dA, dC in zip(A.index, A.data, C.data):
            sel = owner[ix[:, 0]] == b
            if not sel.any():
                continue
            li = local[ix[sel]]
            pp = np.broadcast_to(li[:, :, None], dA[sel].shape)
            qq = np.broadcast_to(li[:, None, :], dA[sel].shape)
            keep = pp <= qq
            ps.append(pp[keep])
            qs.append(qq[keep])
            vs.append((nu * dA[sel] + mu * dC[sel])[keep])
        m = h.size
        if m % 2:                                        # border: a unit row and column
            blk = np.pad(blk, ((0, 1), (0, 1)))
            ps.append(np.array([m]))
            qs.append(np.array([m]))
            vs.append(np.array([1.0]))
            m += 1
        packed = _packed(blk, (np.concatenate(ps), np.concatenate(qs), np.concatenate(vs)))
        if packed_cholesky.dpftrf(m, packed) != 0:
            return False
        progress.advance()
    return True


def solve_large(P, C, A, cost, amplitude, tol, dense_solver, infeasible, boundary_tol):
    """Steps 1-3 (module docstring); returns the fields of a QCQPSolution in the original
    scaling, or None where the dense route must decide."""
    pb = whiten(P, C, A, cost, amplitude, tol, infeasible)
    if pb.c >= 1.0 - boundary_tol:
        return None                                  # the boundary case: the dense route
    y, mu, nu, res, gap, steps = search(pb, dense_solver, np.random.default_rng(1))
    if res > EIG_TOL:
        return None
    delta = 2.0 * res**2 / gap + 4.0 * math.sqrt(C.n) * np.finfo(float).eps
    sP = pb.Ph.sP
    mu_o, nu_o = mu * sP / pb.kappa, (max(nu, 0.0) + delta) * sP   # original scaling
    if not certify(P, C, A, mu_o, nu_o):
        return None
    amp_used = amplitude * pb.a_eff
    x = math.sqrt(amp_used) * (pb.Ph.R_inv @ y)
    x = x * math.sqrt(cost / C.quad(x))
    active = float(y @ y) > 1.0 - boundary_tol
    return dict(x=x, value=float(as_blocks(P).quad(x)), upper_bound=float(mu_o * cost
                                                                          + nu_o * amp_used),
                mu=float(mu_o), nu=float(nu_o), amplitude_used=amp_used, amplitude_active=active,
                case="amplitude active" if active else "amplitude inactive", iterations=steps + 1)
