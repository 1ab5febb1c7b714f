"""The unrolled 8 x 8 block kernel (linalg/_quad8.py) and the GEMM route of quad_many against the
dense ``x'Mx`` (numpy on ``to_dense()``), and the generated file against its generator."""
import numpy as np

from gaitsearch.linalg import quad_unrolled_source
from gaitsearch.linalg._quad8 import quad8
from gaitsearch.linalg.blockdiag import BlockDiag, _parity_lanes, quad_many
from gaitsearch.linalg.quad_kernels import pack_small


def test_generated_kernel_file_equals_its_generator():
    assert quad_unrolled_source.PATH.read_text() == quad_unrolled_source.source()


def _sym(rng, shape):
    B = rng.standard_normal(shape)
    return B + np.swapaxes(B, -1, -2)


def test_unrolled_kernel_equals_dense_quadratic_forms():
    rng = np.random.default_rng(1)
    n, m = 27, 600                      # 3 blocks of 8 in permuted rows, 3 rows left out
    index = rng.permutation(n)[:24].reshape(3, 8)
    blocks = [_sym(rng, (3, 8, 8)) for _ in range(3)]    # three forms: one padded lane
    X = rng.standard_normal((m, n))
    W, _, _ = pack_small(blocks)
    out = np.full((4, m), 2.0)                           # the kernel adds into out
    quad8(X, index, W, np.arange(4), out)
    for q, d in enumerate(blocks):
        D = BlockDiag(n, [index], [d]).to_dense()
        ref = np.einsum("mi,ij,mj->m", X, D, X)
        assert np.max(np.abs(out[q] - 2.0 - ref)) <= 1e-13 * np.max(np.abs(ref))
    assert np.all(out[3] == 2.0)


def test_quad_many_routes_agree_with_dense():
    """Blocks of 8 (unrolled), 5 (generic small), 40 contiguous (GEMM), 36 permuted (dense)."""
    rng = np.random.default_rng(2)
    n = 8 * 2 + 5 + 40 + 36
    perm = np.concatenate([rng.permutation(21), 21 + np.arange(40), 61 + rng.permutation(36)])
    index = [perm[:16].reshape(2, 8), perm[16:21].reshape(1, 5), perm[21:61].reshape(1, 40),
             perm[61:].reshape(1, 36)]
    mats = [BlockDiag(n, index, [_sym(rng, (2, 8, 8)), _sym(rng, (1, 5, 5)),
                                 _sym(rng, (1, 40, 40)), _sym(rng, (1, 36, 36))])
            for _ in range(5)]
    X = rng.standard_normal((300, n))
    for M, v in zip(mats, quad_many(mats, X)):
        ref = np.einsum("mi,ij,mj->m", X, M.to_dense(), X)
        assert np.max(np.abs(v - ref)) <= 1e-13 * np.max(np.abs(ref))


def test_parity_kernel_for_forms_split_by_parity_equals_dense():
    """P-like forms couple opposite parities of i, j in a block, cost-like ones equal parities
    (the layout of a Basis): the parity kernel (chosen by _parity_lanes), with and without a
    P-like form, against numpy on the dense matrices; a form of mixed parity is refused."""
    rng = np.random.default_rng(3)
    n, m = 29, 700
    index = [rng.permutation(n)[:24].reshape(3, 8)]
    odd = np.add.outer(np.arange(8), np.arange(8)) % 2 == 1
    X = rng.standard_normal((m, n))
    even_forms = [BlockDiag(n, index, [np.where(odd, 0.0, _sym(rng, (3, 8, 8)))]) for _ in range(3)]
    p_form = BlockDiag(n, index, [np.where(odd, _sym(rng, (3, 8, 8)), 0.0)])
    for mats, lanes in (([p_form] + even_forms, [0, 1, 2, 3]),
                        (even_forms[:2] + [p_form], [2, 0, 1, None]),
                        (even_forms, [None, 0, 1, 2])):
        assert _parity_lanes(mats) == lanes
        for M, v in zip(mats, quad_many(mats, X)):
            ref = np.einsum("mi,ij,mj->m", X, M.to_dense(), X)
            assert np.max(np.abs(v - ref)) <= 1e-13 * np.max(np.abs(ref))
    mixed = BlockDiag(n, index, [_sym(rng, (3, 8, 8))])
    assert _parity_lanes([mixed] + even_forms) is None


def test_cross_parity_gemm_for_large_blocks_equals_dense():
    """Large blocks coupling only opposite parities of their positions (P2 per harmonic),
    not symmetric: x'Mx through the cross GEMM against numpy on the dense matrix."""
    rng = np.random.default_rng(4)
    n, m = 70, 400
    index = [rng.permutation(n)[:60].reshape(2, 30)]
    odd = np.add.outer(np.arange(30), np.arange(30)) % 2 == 1
    M = BlockDiag(n, index, [np.where(odd, rng.standard_normal((2, 30, 30)), 0.0)])
    X = rng.standard_normal((m, n))
    (v,) = quad_many([M], X)
    ref = np.einsum("mi,ij,mj->m", X, M.to_dense(), X)
    assert np.max(np.abs(v - ref)) <= 1e-13 * np.max(np.abs(ref))
