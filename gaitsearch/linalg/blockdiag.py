"""Block-diagonal symmetric matrices: the storage of the quadratic forms.

The cost forms C_mech, C_chem and the amplitude A (eqs. (23), (28)) of a
:class:`~gaitsearch.controls.basis.Basis` couple only the vectors of one (k, l) (blocks of at
most 8 x 8), and P2 (eq. (27)) only the vectors of one harmonic k
(:mod:`gaitsearch.weak.spectral.blocks`).  :class:`BlockDiag` keeps such a matrix as its diagonal
blocks: groups of equal-sized blocks stacked into ``(blocks, s, s)`` arrays with the
``(blocks, s)`` positions of their rows in the full matrix.  Storage and products then cost
``sum s**2`` instead of ``n**2``.

It behaves like the dense matrix where that is cheap to honour: ``M @ x``, ``x @ M``,
``X @ M`` (the products stay block-wise), ``M + N`` and ``a * M`` (block-wise when the layouts
agree), ``np.asarray(M)`` / :meth:`to_dense` (the dense matrix, for tests and small n); any
other numpy function sees the dense matrix.  A dense ndarray becomes one block
(:func:`as_blocks`), so every consumer takes either.
"""
from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.linalg as sla

from gaitsearch.linalg import quad_kernels as qk
from gaitsearch.linalg._quad8 import quad8, quad8_even, quad8_parity
from gaitsearch.linalg.quad_unrolled_source import SIZE as UNROLLED

__all__ = ["BlockDiag", "as_blocks", "quad_many", "block_rows"]


class BlockDiag:
    """A block-diagonal n x n matrix (read-only).

    Parameters
    ----------
    n : int
    index : sequence of int arrays, shape (blocks, s)
        The rows (and columns) of each block, one array per block size.
    data : sequence of float arrays, shape (blocks, s, s)
        The blocks, in the order of ``index``.
    """

    __array_priority__ = 100

    def __init__(self, n, index, data):
        self.n = int(n)
        self.index = tuple(np.asarray(ix, dtype=np.intp) for ix in index)
        self.data = tuple(np.asarray(d) for d in data)
        for ix, d in zip(self.index, self.data):
            if ix.ndim != 2 or d.shape != (ix.shape[0], ix.shape[1], ix.shape[1]):
                raise ValueError(f"blocks {d.shape} do not match their index {ix.shape}")
            d.setflags(write=False)
        # a single block over 0..n-1 (one harmonic, or a dense matrix): plain slices
        self._whole = (len(self.index) == 1 and self.index[0].shape == (1, self.n)
                       and np.array_equal(self.index[0][0], np.arange(self.n)))

    # --- shape and storage ---------------------------------------------------------------------
    @property
    def shape(self):
        return (self.n, self.n)

    ndim = 2
    dtype = np.dtype(float)

    @property
    def nbytes(self) -> int:
        return int(sum(d.nbytes + ix.nbytes for d, ix in zip(self.data, self.index)))

    @property
    def T(self):
        return BlockDiag(self.n, self.index, [d.transpose(0, 2, 1) for d in self.data])

    def same_layout(self, other) -> bool:
        return (isinstance(other, BlockDiag) and other.n == self.n
                and len(other.index) == len(self.index)
                and all(a is b or np.array_equal(a, b) for a, b in zip(self.index, other.index)))

    def to_dense(self) -> np.ndarray:
        M = np.zeros((self.n, self.n), dtype=np.result_type(*self.data) if self.data else float)
        for ix, d in zip(self.index, self.data):
            M[ix[:, :, None], ix[:, None, :]] = d
        return M

    def __array__(self, dtype=None, copy=None):
        M = self.to_dense()
        return M if dtype is None else M.astype(dtype)

    def __getitem__(self, key):
        M = self.to_dense()
        M.setflags(write=False)
        return M[key]

    def __setitem__(self, key, value):
        raise ValueError("a BlockDiag form is read-only")

    def diagonal(self):
        out = np.zeros(self.n)
        for ix, d in zip(self.index, self.data):
            out[ix] = np.diagonal(d, axis1=1, axis2=2)
        return out

    # --- products ------------------------------------------------------------------------------
    def _apply(self, X, transpose):
        """``M @ X`` (transpose False) or ``M' @ X`` for X of shape (n,) or (n, m)."""
        X = np.asarray(X)
        if X.shape[0] != self.n or X.ndim > 2:
            raise ValueError(f"shapes {self.shape} and {X.shape} do not align")
        if self._whole:
            d = self.data[0][0]
            return (d.T if transpose else d) @ X
        out = np.zeros(X.shape, dtype=np.result_type(X, *self.data))
        for ix, d in zip(self.index, self.data):
            d = d.transpose(0, 2, 1) if transpose else d
            xb = X[ix]                       # (b, s) or (b, s, m): stacked BLAS products
            out[ix] = (d @ xb[..., None])[..., 0] if xb.ndim == 2 else d @ xb
        return out

    def __matmul__(self, X):
        if isinstance(X, BlockDiag):
            return _block_product(self, X)
        return self._apply(X, transpose=False)

    def __rmatmul__(self, X):
        X = np.asarray(X)
        if X.ndim == 1:
            return self._apply(X, transpose=True)
        return self._apply(X.T, transpose=True).T

    def quad(self, X):
        """``x'Mx`` for each row x of X (shape (m, n); or one vector (n,): a float)."""
        return quad_many([self], X)[0]

    # --- arithmetic ----------------------------------------------------------------------------
    def _combine(self, other, op):
        if isinstance(other, BlockDiag) and self.same_layout(other):
            return BlockDiag(self.n, self.index, [op(a, b) for a, b in zip(self.data, other.data)])
        return op(self.to_dense(), np.asarray(other))

    def __add__(self, other):
        return self._combine(other, np.add)

    def __radd__(self, other):
        if np.isscalar(other) and other == 0:            # sum([...]) starts from 0
            return self
        return np.asarray(other) + self.to_dense()

    def __sub__(self, other):
        return self._combine(other, np.subtract)

    def __rsub__(self, other):
        return np.asarray(other) - self.to_dense()

    def __mul__(self, a):
        if np.isscalar(a):
            return BlockDiag(self.n, self.index, [a * d for d in self.data])
        return self.to_dense() * np.asarray(a)

    __rmul__ = __mul__

    def __truediv__(self, a):
        return self * (1.0 / a)

    def __neg__(self):
        return self * -1.0

    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        """``ndarray @ M`` stays block-wise; any other ufunc sees the dense matrix."""
        if ufunc is np.matmul and method == "__call__" and len(inputs) == 2 and not kwargs:
            a, b = inputs
            return a.__matmul__(b) if a is self else self.__rmatmul__(a)
        dense = [x.to_dense() if isinstance(x, BlockDiag) else x for x in inputs]
        return getattr(ufunc, method)(*dense, **kwargs)

    def __getstate__(self):
        """Pickled without the kernel plans cached on it (rebuilt on first use)."""
        return {k: v for k, v in self.__dict__.items() if k != "_plans"}

    def __repr__(self):
        sizes = {int(ix.shape[1]): int(ix.shape[0]) for ix in self.index}
        return f"BlockDiag(n={self.n}, blocks={sizes})"

    # --- factorisations ------------------------------------------------------------------------
    def map_blocks(self, fn):
        """``BlockDiag`` of ``fn(block stack)`` (a function of (b, s, s) arrays)."""
        return BlockDiag(self.n, self.index, [fn(d) for d in self.data])

    def cholesky_upper(self):
        """Upper-triangular R (block-diagonal) with ``M = R'R``; ValueError if not PD."""
        try:
            return self.map_blocks(lambda d: np.linalg.cholesky(d).transpose(0, 2, 1))
        except np.linalg.LinAlgError:
            raise ValueError("the matrix is not positive definite") from None

    def inv(self):
        return self.map_blocks(np.linalg.inv)

    def eigvalsh(self):
        """All eigenvalues, ascending."""
        return np.sort(np.concatenate([np.linalg.eigvalsh(d).ravel() for d in self.data]))

    def eigh_generalized(self, B):
        """``(w, V)`` with ``M V = B V diag(w)`` and ``V'BV = I``, block by block (B positive
        definite, of the same layout): V a BlockDiag, w in the order of V's columns (the
        blocks' order, each block's eigenvalues ascending), not sorted overall."""
        if not self.same_layout(B):
            raise ValueError("M and B must share the block layout")
        w, vs = np.zeros(self.n), []
        for ix, d, b in zip(self.index, self.data, B.data):
            pairs = [sla.eigh(di, bi) for di, bi in zip(d, b)]
            w[ix] = np.array([p[0] for p in pairs])
            vs.append(np.array([p[1] for p in pairs]))
        return w, BlockDiag(self.n, self.index, vs)


def _block_product(a: BlockDiag, b: BlockDiag):
    if a.same_layout(b):
        return BlockDiag(a.n, a.index, [x @ y for x, y in zip(a.data, b.data)])
    return a.to_dense() @ b.to_dense()


def as_blocks(M) -> BlockDiag:
    """``M`` itself if a BlockDiag, else the square array M as one block."""
    if isinstance(M, BlockDiag):
        return M
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"a square matrix is needed, got shape {M.shape}")
    return BlockDiag(M.shape[0], [np.arange(M.shape[0])[None, :]], [M[None]])


def quad_many(mats, X, out=None, executor=None):
    """``[x'Mx for M in mats]`` for every row x of X, reading each block's rows of X once for
    all the forms that share a layout (the search's four forms: P, then C_mech, C_chem, A).

    The rows go through every kernel a block of :func:`block_rows` at a time (read from memory
    once, then from the cache).  ``out``: an optional (len(mats), m) float64 array (a view of a
    larger one is fine) written in place and returned as its rows; no temporary grows with m.
    ``executor``: a ``ThreadPoolExecutor`` whose threads share the row blocks (the kernels
    release the GIL and write disjoint parts of out) from PARALLEL_MIN entries of X on; the
    values do not depend on it (the same blocks, the same arithmetic)."""
    X = np.asarray(X, dtype=float)
    one = X.ndim == 1
    X2 = X[None, :] if one else X        # any strides: the kernels gather a tile of rows
    if X2.ndim != 2:
        raise ValueError(f"X must have shape (n,) or (m, n), got {X.shape}")
    m = X2.shape[0]
    if out is None:
        out = np.empty((len(mats), m))
    elif out.shape != (len(mats), m) or out.dtype != np.float64:
        raise ValueError(f"out must be a float64 array of shape {(len(mats), m)}, got "
                         f"{out.dtype} {out.shape}")
    steps = _plan(mats)
    rows = block_rows(X2.shape[1])
    workers = _threads(executor) if X2.size >= PARALLEL_MIN else 1
    if workers > 1 and m > rows:
        per = -(-m // rows // workers) * rows           # whole blocks per thread
        jobs = [executor.submit(_run, steps, X2[a:a + per], out[:, a:a + per], rows)
                for a in range(0, m, per)]
        for job in jobs:
            job.result()
    else:
        _run(steps, X2, out, rows)
    return [float(v[0]) for v in out] if one else list(out)


def _run(steps, X, out, rows):
    """The steps over X a block of ``rows`` rows at a time.  A column-major X (the search's
    draws) is first copied block by block into one contiguous column-major buffer: the kernels'
    tiles then read from the cache instead of gathering from up to 48 scattered column
    streams of memory (measured 1.35x faster on the 96-coefficient basis,
    ``benchmarks/bench_search.py --forms``); a row-major X, or one read by a single step
    (the ansatz: one pass over each block anyway), is read in place."""
    copy = len(steps) > 1 and X.strides[0] < X.strides[1]
    buf = np.empty((min(rows, X.shape[0]), X.shape[1]), order="F") if copy else None
    for r0 in range(0, X.shape[0], rows):
        Xb, ob = X[r0:r0 + rows], out[:, r0:r0 + rows]
        if copy:
            np.copyto(buf[:len(Xb)], Xb)
            Xb = buf[:len(Xb)]
        ob[...] = 0.0                    # the kernels add into their rows
        for step in steps:
            step(Xb, ob)


def _threads(executor):
    """Threads of a ThreadPoolExecutor (1 for None or any other executor: the output is
    shared memory)."""
    if isinstance(executor, ThreadPoolExecutor):
        return max(1, int(executor._max_workers))
    return 1


#: entries of X (rows x coefficients) from which quad_many shares rows among threads: about
#: 0.3 ms of one thread's work at the ansatz's 1e8 rows/s, far above a thread's hand-off (tens
#: of us); a search's blind draws of the ansatz (8192 x 8) stay on the calling thread (tuned:
#: see docs/tuning.md)
PARALLEL_MIN = 2**17
#: rows of X that go through all the kernels before the next (about half the L2 cache;
#: tuned: see docs/tuning.md)
ROW_BLOCK_BYTES = 2**19


def block_rows(n):
    """Rows per block of :func:`quad_many` for rows of n coefficients (a multiple of 256)."""
    return max(256, ROW_BLOCK_BYTES // (8 * max(n, 1)) // 256 * 256)


def _plan(mats):
    """The kernel calls ``step(X, out)`` that add the forms into the rows of out: the forms
    grouped by layout, each group's kernels (cached on the first form when it is a BlockDiag,
    per tuple of forms: held with the forms, dropped with them)."""
    key = tuple(id(M) for M in mats)
    cache = mats[0].__dict__.setdefault("_plans", {}) if isinstance(mats[0], BlockDiag) else {}
    hit = cache.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], mats[1:])):
        return hit[1]
    blocks = [as_blocks(M) for M in mats]
    plan, done = [], set()
    for i, M in enumerate(blocks):
        if i in done:
            continue
        group = [j for j in range(i, len(blocks)) if j not in done and blocks[j].same_layout(M)]
        done.update(group)
        lanes = _parity_lanes([blocks[j] for j in group])
        if lanes is not None:
            group = [None if k is None else group[k] for k in lanes]
        plan += _steps([None if j is None else blocks[j] for j in group], group,
                       parity=lanes is not None)
    if len(cache) > 8:
        cache.clear()
    cache[key] = (tuple(mats[1:]), plan)      # the other forms held: their ids stay theirs
    return plan


#: blocks up to this size go through the compiled small-block kernels (the unrolled one for
#: blocks of UNROLLED), up to DENSE_MAX through the compiled dense one unless they are contiguous
#: ranges of at least GEMM_MIN rows (then, and above DENSE_MAX, BLAS: ``(X_k @ M_k) . X_k``)
SMALL_MAX, GEMM_MIN, DENSE_MAX = 16, 32, 256
#: blocks from this size that couple only opposite parities go through :func:`_cross_step`
CROSS_MIN = SMALL_MAX + 1


def _parity_lanes(mats):
    """Lanes for ``quad8_parity`` (:mod:`gaitsearch.linalg.quad_unrolled_source`): positions of
    the forms ``mats`` (one layout with blocks of UNROLLED) in lanes 0..3, None for an empty
    lane: the form whose UNROLLED-blocks vanish where ``i + j`` is even in lane 0, those that
    vanish where it is odd in lanes 1..3; None when the forms are not so split."""
    sizes = [ix.shape[1] for ix in mats[0].index]
    if UNROLLED not in sizes or len(mats) > qk.LANES:
        return None
    g = sizes.index(UNROLLED)
    odd = ~_even_pairs(UNROLLED)
    even_forms, odd_forms = [], []
    for k, M in enumerate(mats):
        d = M.data[g]
        if not np.any(d[:, odd]):
            even_forms.append(k)
        elif not np.any(d[:, ~odd]):
            odd_forms.append(k)
        else:
            return None
    if len(odd_forms) > 1 or len(even_forms) > qk.LANES - 1:
        return None
    return (odd_forms or [None]) + even_forms + [None] * (qk.LANES - 1 - len(even_forms))


def _steps(mats, targets, parity=False):
    """Kernel calls ``step(X, out)`` adding x'Mx of the forms ``mats`` (one layout; None for an
    empty lane) into the rows ``targets`` of out: per size group, the small-block kernel for up
    to four forms at once (``quad8_parity`` where ``parity``: :func:`_parity_lanes`,
    ``quad8_even`` when its lane 0 is empty); for larger blocks that couple only opposite
    parities of their positions (P2's) the cross kernel (:func:`qk.quad_cross`), else the dense
    kernel per form or GEMM (module constants)."""
    steps = []
    ix0 = next(M for M in mats if M is not None).index
    for g, ix in enumerate(ix0):
        s = ix.shape[1]
        if s <= SMALL_MAX:
            for q in range(0, len(mats), qk.LANES):
                W, pi, pj = qk.pack_small([None if M is None else M.data[g]
                                           for M in mats[q:q + qk.LANES]])
                rows = np.full(qk.LANES, -1, dtype=np.intp)
                for k, t in enumerate(targets[q:q + qk.LANES]):
                    rows[k] = -1 if t is None else t
                if s == UNROLLED:
                    kernel = (quad8 if not parity else quad8_even if rows[0] < 0
                              else quad8_parity)
                    steps.append(functools.partial(_unrolled_step, kernel, ix, W, rows))
                else:
                    steps.append(functools.partial(_small_step, ix, W, pi, pj, rows))
            continue
        forms = [(t, M) for t, M in zip(targets, mats) if M is not None]
        if s >= CROSS_MIN and s % 2 == 0 and all(_parity_coupling_only(M.data[g])
                                                  for t, M in forms):
            for t, M in forms:
                d = M.data[g]
                cross = d[:, 0::2, 1::2] + d[:, 1::2, 0::2].transpose(0, 2, 1)
                packed = qk.pack_cross(ix[:, 0::2], ix[:, 1::2], cross)
                steps.append(functools.partial(_cross_step, *packed, t))
            continue
        if s <= DENSE_MAX and not (s >= GEMM_MIN and _ranges(ix) is not None):
            for t, M in forms:
                sym = 0.5 * (M.data[g] + M.data[g].transpose(0, 2, 1))   # (small: a copy)
                steps.append(functools.partial(_dense_step, ix, sym, t))
        else:
            for t, M in forms:
                cols = _ranges(ix) or list(ix)
                steps.append(functools.partial(_gemm_step, cols, M.data[g], t))
    return steps


def _parity_coupling_only(d):
    """True when the blocks ``d`` (b, s, s) vanish at every entry (i, j) with ``i + j`` even,
    i.e. at equal parities of i and j (read through strided views: no mask, no copy)."""
    return not (np.any(d[:, 0::2, 0::2]) or np.any(d[:, 1::2, 1::2]))


def _even_pairs(s):
    """Mask of the entries (i, j) of an s x s block with ``i + j`` even."""
    return np.add.outer(np.arange(s), np.arange(s)) % 2 == 0


def _ranges(ix):
    """The blocks' rows as slices where each is a contiguous range (views of X, no copy)."""
    if all(np.array_equal(h, np.arange(h[0], h[0] + h.size)) for h in ix):
        return [slice(int(h[0]), int(h[0]) + h.size) for h in ix]
    return None


def _small_step(ix, W, pi, pj, rows, X, out):
    qk.quad_small(X, ix, W, pi, pj, rows, out)


def _unrolled_step(kernel, ix, W, rows, X, out):
    kernel(X, ix, W, rows, out)


def _dense_step(ix, D, t, X, out):
    qk.quad_dense(X, ix, D, out[t])


def _gemm_step(cols, data, t, X, out):
    for h, d in zip(cols, data):
        Xh = X[:, h]
        out[t] += np.einsum("mi,mi->m", Xh @ d, Xh)


def _cross_step(even, odd, cross, t, X, out):
    """A block coupling only opposite parities of its positions (P2's per harmonic):
    ``x'Mx = x_e' (M_eo + M_oe') x_o``, a quarter of the block's products."""
    qk.quad_cross(X, even, odd, cross, out[t])
