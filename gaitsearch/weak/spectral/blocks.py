"""The spectral quadratic forms assembled in their block structure, in O(n^2) work and memory.

A basis vector (field, k, time, l, space) of :class:`~gaitsearch.controls.basis.Basis` holds the
two Fourier modes +l and -l of harmonic k only (l = 0: the mode 0).  The first-order solution
(eq. (21), :func:`gaitsearch.weak.spectral.solver.first_order`) is diagonal in the modes, so
each vector's fields S, U, Z, lam Z, W are two complex amplitudes each, and

* the costs (eq. (23)) and the amplitude (eq. (28)) are Parseval sums of
  :func:`gaitsearch.weak.functionals.pair` over modes: nonzero only between vectors of the
  same (k, l), so C_mech, C_chem and A are block-diagonal with blocks of at most 8 x 8;
* P2 (eqs. (26), (27)) is ``sum_m g_m R(y_m)`` with the seam nodes g of
  :func:`gaitsearch.weak.spectral.solver.seam_nodes`; for trigonometric polynomials a, b of modes
  below Ny/2 (``Ny > 4L``) ``sum_m g_m a(y_m) conj b(y_m) = sum_{p, r} a_p conj(b_r) G_{p-r}``
  with G of :func:`gaitsearch.weak.spectral.solver.seam_fourier`, ``G_d = i gamma(d)``,
  ``gamma(d) = -2 pi d (-1)^d / ((2 pi d)^2 + lam)`` (real and odd in d).  So P is dense within
  a harmonic and zero between harmonics (distinct harmonics average to zero), and each entry
  is a short sum over the modes +-l_i, +-l_j and the mode 0 of V1 (eq. (22)).

The densities are those of :mod:`gaitsearch.weak.functionals` with its Gram ``pair`` written out
for two-mode vectors; the fields on the product grid are never formed.  The forms agree with
the grid route (:func:`gaitsearch.weak.spectral.solver.functionals_of` with
:func:`gaitsearch.weak.functionals.gram`) to round-off (tests/test_forms.py checks them against
:func:`gaitsearch.evaluate`).
"""
from __future__ import annotations

import numpy as np

from gaitsearch import progress
from gaitsearch import interrupts
from gaitsearch.linalg.blockdiag import BlockDiag
from gaitsearch.weak.spectral.perf_kernel import TILE, WORK_PER_ENTRY, perf_block

__all__ = ["assemble", "by_harmonic", "harmonic_indices", "mode_amplitudes", "symmetrise"]

# synthesis weights of Basis.synthesis: (time, space) -> amplitude at +l and at -l
_PLUS = {(0, 0): 0.5, (0, 1): -0.5j, (1, 0): -0.5j, (1, 1): -0.5}
_MINUS = {(0, 0): 0.5, (0, 1): 0.5j, (1, 0): -0.5j, (1, 1): 0.5}


def mode_amplitudes(basis):
    """(n, 2) complex amplitudes at the modes (+l, -l) of each basis vector's own field and
    harmonic (the nonzero entries of :attr:`Basis.synthesis`; for l = 0 the mode 0, then 0)."""
    _, _, tm, l, sp = basis.index_arrays
    c = np.zeros((basis.size, 2), dtype=complex)
    for (t, s), w in _PLUS.items():
        c[(tm == t) & (sp == s), 0] = w
    for (t, s), w in _MINUS.items():
        c[(tm == t) & (sp == s), 1] = w
    zero = l == 0
    c[zero, 0] = np.where(tm[zero] == 0, 1.0, -1.0j)
    c[zero, 1] = 0.0
    return c


def _fields(basis, lam):
    """Per vector (rows) and mode (+l, -l): q, S, U, Z, lam Z, W (eq. (21), as in
    :func:`gaitsearch.weak.spectral.solver.first_order`)."""
    f, k, _, l, _ = basis.index_arrays
    c = mode_amplitudes(basis)
    S = np.where((f == 0)[:, None], c, 0.0)
    U = np.where((f == 1)[:, None], c, 0.0)
    q = 2 * np.pi * np.stack([l, -l], axis=1).astype(float)
    q2 = q**2
    iOm = 1j * basis.omega * k.astype(float)[:, None]
    D = iOm + q2 + lam
    num = -(q2 * S + (iOm + q2) * U)
    Z = num / D
    lamZ = (lam / D) * num
    return q, S, U, Z, lamZ, Z + S + U


def _pair_blocks(a, b, groups):
    """Block-diagonal Gram ``M[i, j] = sum_p Re(a_ip conj b_jp) / 2`` (Parseval's rule of
    :func:`gaitsearch.weak.functionals.gram` for two-mode vectors), over vectors of one group."""
    data = []
    for members in groups:                    # (blocks, size) index arrays, one per size
        blk = 0.5 * np.einsum("bip,bjp->bij", a[members], np.conj(b[members])).real
        data.append(0.5 * (blk + blk.transpose(0, 2, 1)))   # symmetrised block by block
    return BlockDiag(a.shape[0], groups, data)


def _groups(basis):
    """Vectors of equal (k, l) as (blocks, size) index arrays, one array per block size."""
    _, k, _, l, _ = basis.index_arrays
    key = k * (basis.L + 1) + l
    order = np.argsort(key, kind="stable")
    sk = key[order]
    starts = np.flatnonzero(np.r_[True, sk[1:] != sk[:-1]])
    sizes = np.diff(np.r_[starts, key.size])
    out = []
    for s in np.unique(sizes):
        st = starts[sizes == s]
        out.append(order[st[:, None] + np.arange(s)])
    return out


def _seam_gamma(L, lam):
    """``gamma(d)`` for d = -2L..2L (index d + 2L), with ``G_d = i gamma(d)`` of
    :func:`gaitsearch.weak.spectral.solver.seam_fourier`."""
    d = np.arange(-2 * L, 2 * L + 1)
    q = 2 * np.pi * d
    den = np.where(d == 0, 1.0, q**2 + lam)          # gamma(0) = 0 (G_0 = 0), also at lam = 0
    return np.where(d % 2 == 0, -1.0, 1.0) * q / den


def _perf_block(idx, q, S, U, Z, lamZ, W, l, gamma, L, lam, out):
    """P of the vectors ``idx`` of one harmonic, written into ``out`` (a C-contiguous (m, m)
    array), by the compiled :func:`gaitsearch.weak.spectral.perf_kernel.perf_block`; module
    docstring).  With a1 = dW + V1, b1 = d(Z + U), a2 = lam(Z + U), b2 = U + 3Z
    (eq. (26) through :func:`gaitsearch.weak.functionals.second_order_rhs`),
    ``P = Re sum (a1 conj b1 / 2 + a2 conj b2 / 4) G``; with gamma odd the mode sums collapse to
    ``-(gamma(l_i - l_j) Im X + gamma(l_i + l_j) Im Y + Im(V1_i conj v_j) / 2)``."""
    iq = 1j * q[idx]
    a1, b1 = iq * W[idx], iq * (Z[idx] + U[idx])
    a2, b2 = lamZ[idx] + lam * U[idx], U[idx] + 3 * Z[idx]
    sign = np.where(l[idx] % 2 == 0, 1.0, -1.0)
    V1 = -np.sum(iq * sign[:, None] * W[idx], axis=1)
    li = l[idx]
    v = gamma[li + 2 * L] * (b1[:, 1] - b1[:, 0])
    A = np.stack([0.5 * a1[:, 0], -0.5 * a1[:, 1], 0.25 * a2[:, 0], -0.25 * a2[:, 1]], axis=1)
    BX = np.stack([b1[:, 0], b1[:, 1], b2[:, 0], b2[:, 1]], axis=1)
    BY = np.stack([b1[:, 1], b1[:, 0], b2[:, 1], b2[:, 0]], axis=1)
    parts = [np.ascontiguousarray(z) for z in (A.real, A.imag, BX.real, BX.imag, BY.real, BY.imag)]
    args = (*parts, np.ascontiguousarray(li), gamma, 2 * L, V1.real.copy(), V1.imag.copy(),
            v.real.copy(), v.imag.copy(), out)
    m = out.shape[0]
    tiles = -(-m // TILE)
    bands = list(interrupts.chunks(tiles, WORK_PER_ENTRY * TILE * m))   # bands of tile rows
    progress.stage("forms", len(bands))
    for t0, t1 in bands:
        perf_block(*args, t0 * TILE, t1 * TILE)      # the symmetric part, in one pass
        progress.advance()


def symmetrise(M, rows=256):
    """``(M + M')/2`` in place, a band of rows at a time (temporaries of ``rows`` x n only)."""
    for r0 in range(0, M.shape[0], rows):
        r1 = r0 + rows
        avg = 0.5 * (M[r0:r1, r0:] + M[r0:, r0:r1].T)
        M[r0:r1, r0:] = avg
        M[r0:, r0:r1] = avg.T
    return M


def assemble(basis, lam):
    """The symmetric matrices of P2, C2_mech, C2_chem and the amplitude of ``basis`` at ``lam``,
    in the order of :data:`gaitsearch.weak.forms._KEYS`, as :class:`BlockDiag`: P by harmonic,
    the others by (k, l)."""
    lam = float(lam)
    q, S, U, Z, lamZ, W = _fields(basis, lam)
    groups = _groups(basis)
    iq = 1j * q
    Cm = _pair_blocks(iq * W, iq * S, groups)
    Cc = -_pair_blocks(lamZ, U, groups)
    A = _pair_blocks(np.concatenate([iq * S, U], axis=1), np.concatenate([iq * S, U], axis=1),
                     groups)                     # pair(dS, dS) + pair(U, U), one sum of modes
    l = basis.index_arrays[3]
    gamma = _seam_gamma(basis.L, lam)
    P = by_harmonic(basis.size, harmonic_indices(basis), lambda idx, out: _perf_block(
        idx, q, S, U, Z, lamZ, W, l, gamma, basis.L, lam, out))
    return P, Cm, Cc, A


def harmonic_indices(basis):
    """The coefficient indices of each harmonic k = 1..K of ``basis`` that has any."""
    k = basis.index_arrays[1]
    return [idx for idx in (np.flatnonzero(k == kk) for kk in range(1, basis.K + 1)) if idx.size]


def by_harmonic(n, harmonics, fill):
    """A :class:`BlockDiag` of one dense block per harmonic (index arrays ``harmonics``):
    equal-sized blocks in one ``(blocks, s, s)`` stack, each written in place by
    ``fill(idx, out)`` (no stacking copy: the peak is the forms' own size)."""
    index, data = [], []
    for s in sorted({idx.size for idx in harmonics}):
        members = [idx for idx in harmonics if idx.size == s]
        stack = interrupts.zeros((len(members), s, s))    # first touch in pieces
        for idx, out in zip(members, stack):
            fill(idx, out)
        index.append(np.stack(members))
        data.append(stack)
    return BlockDiag(n, index, data)
