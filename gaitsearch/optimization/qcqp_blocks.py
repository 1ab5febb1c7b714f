"""The QCQP of :mod:`gaitsearch.optimization.qcqp` for large bases with block-diagonal forms.

    maximise  x'Px   subject to   x'Cx = cost,   x'Ax <= a,

with C and A block-diagonal by (k, l) (blocks of at most 8 x 8) and P block-diagonal by
harmonic (:mod:`gaitsearch.weak.blockdiag`).  The dense route factorises A, whitens P and C
and then solves 10 to 30 eigenproblems of ``P - mu C``, each O(n**3).  Here:

1. **Whitening by blocks**: ``A = R'R`` block by block; ``C_w = R^-T C R^-1`` stays
   block-diagonal (O(n)); ``P_w = R^-T P R^-1`` is formed in place of a copy of P, one
   harmonic at a time (O(8 n**2)).  P_w is the one n x n array beside P.
2. **Subspace search** (Davidson): the normalised problem ``max y'P_w y``, ``y'C_w y = c``,
   ``|y| <= 1`` is solved exactly (with its dual certificate) on a subspace V by the dense
   solver; the residual of the optimality condition ``r = (P_w - mu C_w - nu I) y`` and its
   Krylov vectors under ``P_w - mu C_w`` extend V (restarted on the top Ritz vectors), until
   ``|r|`` is at round-off.  Each step costs a few products with P_w, O(n**2).
3. **Certificate**: the bound ``mu c + nu'`` holds when ``P_w - mu C_w - nu' I`` is negative
   semidefinite, which one Cholesky factorisation of ``nu' I - (P_w - mu C_w)`` per harmonic
   proves (``nu' = max(nu, 0) + delta``, delta of the size of the residual and of the
   factorisation's round-off; O(n**3 / 3), in place of P_w).  The subspace optimum is feasible,
   so primal and dual are both in hand: the gap is delta.

Should the factorisation fail (a direction of larger ``lambda_max(P_w - mu C_w)`` outside the
subspace), or the search not converge, or the problem be the boundary case, the caller's dense
route solves the problem instead.  The results agree with the dense route to round-off
(tests/test_blockdiag.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from gaitsearch.weak.blockdiag import BlockDiag, as_blocks

__all__ = ["LARGE_N", "applicable", "solve_large"]

#: smallest n for which the subspace route is used (below it the dense route is as fast)
LARGE_N = 256
EIG_TOL = 1e-9       # Ritz residual: the top eigenvalue is then exact to |r|^2 / gap
KRYLOV = 3           # vectors added per step: r, M r, M^2 r (M = Ph - mu Ch)
MAX_OUTER = 20
MAX_DIM = 72         # subspace size at which the search restarts on its top Ritz vectors
KEEP = 24            # Ritz vectors kept at a restart
MAX_STEPS = 150
_ROWS = 1 << 22      # entries per chunk of rows in the in-place whitening


def applicable(P, C, A) -> bool:
    """Whether the subspace route applies: n >= LARGE_N, C and A block-diagonal of one layout
    with small blocks, P a BlockDiag whose blocks are unions of theirs (or dense)."""
    if not (isinstance(C, BlockDiag) and isinstance(A, BlockDiag) and C.same_layout(A)):
        return False
    return C.n >= LARGE_N and max(ix.shape[1] for ix in A.index) <= 64


@dataclass
class _Problem:
    """The whitened, normalised problem ``max y'Ph y``, ``y'Ch y = c``, ``|y| <= 1``, in the
    permuted coordinates ``y[perm]`` in which every (k, l) block is a contiguous range."""
    raw: list            # Ph: one writable dense array per harmonic (diagonal blocks)
    starts: list         # first permuted position of each harmonic
    groups: list         # per harmonic: [(offset, R_inv blocks (b, s, s))] of its (k, l) blocks
    Ch: BlockDiag        # C_w / kappa (lambda_max = 1), permuted
    R_inv: BlockDiag     # in the original coordinates
    perm: np.ndarray
    c: float
    kappa: float
    a_eff: float
    sP: float = 1.0

    @property
    def Ph(self) -> BlockDiag:
        """A BlockDiag view of ``raw`` (no copy)."""
        index = [np.arange(s0, s0 + D.shape[0])[None] for s0, D in zip(self.starts, self.raw)]
        return BlockDiag(self.perm.size, index, [D[None] for D in self.raw])   # views: raw stays
        # writable


def _layout(P: BlockDiag, fine: BlockDiag):
    """The permutation that makes each fine block (of R^-1, C, A) contiguous inside its block of
    P: ``(perm, starts, groups, harmonic members)``, fine blocks ordered by size."""
    owner = np.empty(P.n, dtype=np.intp)
    coarse = [h for ix in P.index for h in ix]
    for i, h in enumerate(coarse):
        owner[h] = i
    perm, starts, groups = [], [], []
    offset = 0
    for i, h in enumerate(coarse):
        starts.append(offset)
        local, o = [], 0
        for fix, R in zip(fine.index, fine.data):
            sel = owner[fix[:, 0]] == i
            if sel.any():
                local.append((o, sel, fix[sel]))
                o += fix[sel].size
        perm.extend(f.ravel() for _, _, f in local)
        groups.append([(o, sel) for o, sel, _ in local])
        offset += h.size
    return np.concatenate(perm), starts, groups, coarse


def _whiten_rows_cols(D, groups):
    """``D <- R' D R`` for the block-diagonal R of ``groups`` ([(offset, (b, s, s) blocks)], the
    blocks contiguous from offset), in chunks of block rows and block columns."""
    m = D.shape[0]
    for o, R in groups:
        b, s = R.shape[:2]
        step = max(1, _ROWS // (s * m))
        for b0 in range(0, b, step):
            Rc = R[b0:b0 + step]
            r = slice(o + b0 * s, o + (b0 + len(Rc)) * s)
            D[r] = (Rc.transpose(0, 2, 1) @ D[r].reshape(len(Rc), s, m)).reshape(-1, m)
            cols = D[:, r].reshape(m, len(Rc), s).transpose(1, 0, 2)          # (b, m, s)
            D[:, r] = (cols @ Rc).transpose(1, 0, 2).reshape(m, -1)


def _diagonal_blocks(D, o, b, s):
    """A (b, s, s) view of the b diagonal s x s blocks of D from position o."""
    m = D.shape[0]
    st = D.strides[1]
    return np.lib.stride_tricks.as_strided(D[o:, o:], shape=(b, s, s),
                                           strides=(s * (m + 1) * st, m * st, st))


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
    P = as_blocks(P)
    perm, starts, sel_groups, coarse = _layout(P, R_inv)
    where = np.empty(P.n, dtype=np.intp)
    where[perm] = np.arange(P.n)
    blocks = [blk for stack in P.data for blk in stack]
    raw, groups = [], []
    local = np.empty(P.n, dtype=np.intp)
    for h, blk, s0, sg in zip(coarse, blocks, starts, sel_groups):
        local[h] = np.arange(h.size)
        order = perm[s0:s0 + h.size]
        D = blk[np.ix_(local[order], local[order])]          # the one copy, permuted
        g = [(o, R[sel]) for (o, sel), R in zip(sg, R_inv.data)]
        _whiten_rows_cols(D, g)
        raw.append(D)
        groups.append(g)
    Ch = BlockDiag(P.n, [where[ix] for ix in Cw.index], [d / kappa for d in Cw.data])
    return _Problem(raw=raw, starts=starts, groups=groups, Ch=Ch, R_inv=R_inv, perm=perm,
                    c=chat / max(1.0, chat), kappa=kappa, a_eff=max(1.0, chat))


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


def _start_block(pb: _Problem, Ph, rng):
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
    return np.column_stack(tops[:4] + [G, Ph @ G, Ph @ (Ph @ G)])


def _converge_top(sub: _Subspace, mu, max_steps):
    """Davidson on ``Ph - mu Ch``: extend the subspace by the residual of its top Ritz pair and
    Krylov vectors of it until the residual is below EIG_TOL.  Returns ``(residual, gap, steps,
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
        if res <= EIG_TOL:
            return res, gap, step, grown
        new = [r]
        for _ in range(KRYLOV - 1):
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
    Ph = pb.Ph
    sub = _Subspace(Ph, pb.Ch, _start_block(pb, Ph, rng))
    steps = 0
    for _ in range(MAX_OUTER):
        Ps, Cs = sub.projected()
        sol = dense_solver(Ps, Cs, np.eye(Ps.shape[0]), pb.c, 1.0)
        y = sub.V @ sol.x
        res, gap, taken, grown = _converge_top(sub, sol.mu, MAX_STEPS - steps)
        steps += taken + 1
        if not grown or steps >= MAX_STEPS:
            break
    return y, sol.mu, sol.nu, res, gap, steps


def certify(pb: _Problem, mu, nu, res, gap):
    """Step 3: ``nu'`` such that ``Ph - mu Ch - nu' I`` is negative semidefinite, proved by a
    Cholesky factorisation per harmonic (destroys the blocks of Ph); None if one fails."""
    n = pb.perm.size
    delta = 2.0 * res**2 / gap + 4.0 * math.sqrt(n) * np.finfo(float).eps
    level = max(nu, 0.0) + delta
    where = np.empty(n, dtype=np.intp)
    for D, s0 in zip(pb.raw, pb.starts):
        where[s0:s0 + D.shape[0]] = np.arange(D.shape[0])
    for D, s0 in zip(pb.raw, pb.starts):
        for ix, d in zip(pb.Ch.index, pb.Ch.data):
            sel = (ix[:, 0] >= s0) & (ix[:, 0] < s0 + D.shape[0])
            if sel.any():
                b, s = int(sel.sum()), ix.shape[1]
                view = _diagonal_blocks(D, int(where[ix[sel][0, 0]]), b, s)
                view -= mu * d[sel]
        D *= -1.0
        D[np.diag_indices_from(D)] += level
        try:
            sla.cholesky(D, lower=False, overwrite_a=True, check_finite=False)
        except sla.LinAlgError:
            return None
    return level


def _scale(op, rng):
    """An estimate of ``|P_w|`` (largest |Ritz value| on a small Krylov space): the unit of the
    normalised problem (any positive scale is exact; this one makes ``|Ph|`` about 1)."""
    G = rng.standard_normal((op.n, 4))
    Q = _orth_against(None, np.hstack([G, op @ G, op @ (op @ G)]))
    return float(np.abs(np.linalg.eigvalsh(Q.T @ (op @ Q))).max()) or 1.0


def solve_large(P, C, A, cost, amplitude, tol, dense_solver, infeasible, boundary_tol):
    """Steps 1-3 (module docstring); returns the fields of a QCQPSolution in the original
    scaling, or None where the dense route must decide."""
    pb = whiten(P, C, A, cost, amplitude, tol, infeasible)
    if pb.c >= 1.0 - boundary_tol:
        return None                                  # the boundary case: the dense route
    pb.sP = _scale(pb.Ph, np.random.default_rng(0))
    for D in pb.raw:
        D /= pb.sP
    y, mu, nu, res, gap, steps = search(pb, dense_solver, np.random.default_rng(1))
    if res > EIG_TOL:
        return None
    level = certify(pb, mu, nu, res, gap)
    if level is None:
        return None
    amp_used = amplitude * pb.a_eff
    y_full = np.empty_like(y)
    y_full[pb.perm] = y
    x = math.sqrt(amp_used) * (pb.R_inv @ y_full)
    x = x * math.sqrt(cost / C.quad(x))
    active = float(y @ y) > 1.0 - boundary_tol
    return dict(x=x, value=float(as_blocks(P).quad(x)),
                upper_bound=float(amp_used * pb.sP * (mu * pb.c + level)),
                mu=float(mu * pb.sP / pb.kappa), nu=float(level * pb.sP),
                amplitude_used=amp_used, amplitude_active=active,
                case="amplitude active" if active else "amplitude inactive", iterations=steps + 1)
