"""Quadratic forms of the coupled problem in a Fourier basis: the forms pulled back to the drive.

With one drive a for both controls (:mod:`gaitsearch.controls.coupling`) the coefficients of the
(s1, u1) control are ``x = M a`` (:func:`~gaitsearch.controls.coupling.drive_matrix`), so every
functional quadratic in x (P2 of eq. (27), the costs of eq. (23), the amplitude of eq. (28)) is
quadratic in a with the matrix ``M' F M``.  No new solver: the forms are those of
:func:`gaitsearch.weak.forms.quadratic_forms` in the basis ``fields="su"``, restricted to the
subspace of coupled controls.

M maps each drive mode (k, l) onto modes of the same (k, l) of both fields, so the pulled-back
forms keep the block structure of the independent ones
(:class:`~gaitsearch.linalg.blockdiag.BlockDiag`): C_mech, C_chem and A by (k, l), P by
harmonic, each block half the size.
"""
from __future__ import annotations

import numpy as np

from gaitsearch.controls.basis import Basis
from gaitsearch.controls.coupling import Coupling, check_coupling, drive_basis, drive_matrix
from gaitsearch.linalg.blockdiag import BlockDiag
from gaitsearch.weak.forms import Forms, quadratic_forms

__all__ = ["coupled_forms", "pull_back"]


def pull_back(F, M) -> BlockDiag:
    """``M' F M`` for a symmetric form F (BlockDiag or dense) and a sparse map M whose every
    column lies inside one diagonal block of F; a BlockDiag of the blocks' images (dense input:
    one block)."""
    M = M.tocsc()
    if not isinstance(F, BlockDiag):
        D = M.toarray()
        out = D.T @ np.asarray(F) @ D
        out = 0.5 * (out + out.T)
        return BlockDiag(out.shape[0], [np.arange(out.shape[0])[None, :]], [out[None]])
    index, data = [], []
    for ix, d in zip(F.index, F.data):
        cols = [np.unique(M[rows].nonzero()[1]) for rows in ix]
        blocks = []
        for b, (rows, J) in enumerate(zip(ix, cols)):
            sub = M[:, J]
            if not np.all(np.isin(sub.nonzero()[0], rows)):
                raise ValueError("the drive map mixes the blocks of the form")
            Dsub = sub[rows].toarray()
            blocks.append(Dsub.T @ d[b] @ Dsub)
        for size in sorted({J.size for J in cols}):
            pick = [i for i, J in enumerate(cols) if J.size == size and size]
            if pick:
                index.append(np.array([cols[i] for i in pick]))
                stack = np.array([blocks[i] for i in pick])
                data.append(0.5 * (stack + stack.transpose(0, 2, 1)))
    covered = np.concatenate([ix.ravel() for ix in index]) if index else np.empty(0, int)
    if covered.size != M.shape[1] or np.unique(covered).size != M.shape[1]:
        raise ValueError("the drive map's columns are not covered once by the form's blocks")
    return BlockDiag(M.shape[1], index, data)


def coupled_forms(basis: Basis, lam, coupling: Coupling, solver: str = "spectral",
                  **options) -> Forms:
    """The forms of P2, C2_mech, C2_chem and the amplitude in the drive coefficients.

    Parameters
    ----------
    basis : Basis
        The control basis (``fields="su"``, no uniform mode); the drive lives in
        :func:`~gaitsearch.controls.coupling.drive_basis` of it.
    lam : float >= 0
    coupling : Coupling
    solver, **options
        As :func:`gaitsearch.weak.forms.quadratic_forms`.

    Returns
    -------
    Forms
        ``basis`` the drive basis; ``a @ F.P @ a`` is the P2 of the control
        ``Control(basis, drive_matrix(basis, coupling) @ a)``, likewise the others.
    """
    coupling = check_coupling(coupling)
    if coupling is None:
        raise ValueError("coupled_forms needs a Coupling")
    drive = drive_basis(basis)
    F = quadratic_forms(basis, lam, solver=solver, **options)
    M = drive_matrix(basis, coupling)
    P, Cm, Cc, A = (pull_back(X, M) for X in (F.P, F.C_mech, F.C_chem, F.A))
    return Forms(P=P, C_mech=Cm, C_chem=Cc, A=A, basis=drive, lam=F.lam, solver=F.solver,
                 grid=F.grid)
