"""Quadratic forms of the weak-actuation functionals in a control basis.

Every functional of the weak-actuation expansion is quadratic in the control: the first-order
field w1 is linear in (s1, u1) (eq. (21)), and the cost C2 (eq. (23)), the amplitude
(eq. (28)) and the performance P2 (eqs. (26), (27): the right-hand side of
eq. (26) is a sum of products of first-order fields and P2 is a linear functional of
it) are time-averaged bilinear products of first-order fields.  For a coefficient vector x in a
:class:`~gaitsearch.controls.basis.Basis`

    P2 = x' P x,   C2_mech = x' Cm x,   C2_chem = x' Cc x,   amplitude = x' A x,

with symmetric n x n matrices.  They are assembled from n first-order solves (one per basis
vector) and matrix products of the resulting first-order amplitudes, never from n**2 full
evaluations.

A is positive definite (``f1 = -d_y s1`` and ``u1`` vanish only for x = 0 when every spatial
mode has l >= 1, or is the uniform chemical mode).  The cost form C = Cm + Cc is in general
neither definite nor invertible: at lam = 0 the chemical coefficients are in its null space
(docs/paper-notes.md, note 6) and at large lam it is nearly singular along s1 = -u1 (eq. (40):
C2 -> <(d_y (s1 + u1))^2>).  Nothing here inverts it.

Solvers
-------
Both solvers evaluate the one definition of the functionals (:mod:`gaitsearch.weak.functionals`)
(the spectral one with the Gram ``pair`` written out for two-mode basis vectors,
:mod:`gaitsearch.weak.spectral.blocks`) with a Gram ``pair`` (:func:`gaitsearch.weak.functionals.gram`) in place of the pointwise one, so
each density becomes the matrix of its quadratic form.  ``solver="spectral"`` (default) uses the
exact Fourier solution (:func:`gaitsearch.weak.spectral.solver.functionals_of`): the forms agree with
:func:`gaitsearch.evaluate` to round-off.  ``solver="fd"`` uses the finite-difference
discretisation (:func:`gaitsearch.weak.fd.grid.functionals_of`, n first-order solves by the FD
kernel): on one grid the forms agree with :func:`gaitsearch.weak.fd.batch.evaluate_batch` on that grid
to round-off; by default two grids are combined by Richardson extrapolation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gaitsearch import memory
from gaitsearch.weak import fd
from gaitsearch.weak.spectral import solver as spectral
from gaitsearch.weak.spectral import blocks as spectral_blocks
from gaitsearch.linalg.blockdiag import BlockDiag, quad_many
from gaitsearch.linalg.bytes_cache import BytesLRU
from gaitsearch.weak.fd import kernels as FK
from gaitsearch.controls.basis import Basis
from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.linalg.threads import single_threaded_blas

__all__ = ["Forms", "quadratic_forms", "spectral_forms", "fd_forms", "fd_default_grid",
           "SOLVERS"]


@dataclass(frozen=True)
class Forms:
    """The symmetric matrices of P2, C2_mech, C2_chem and the amplitude in one basis at one lam.

    Attributes
    ----------
    P, C_mech, C_chem, A : BlockDiag, shape (n, n)
        Symmetric, read-only, kept block-diagonal (:class:`~gaitsearch.linalg.blockdiag.BlockDiag`:
        P by harmonic, the others by (k, l) for the spectral solver; ``np.asarray`` gives the
        dense matrix).  ``x @ P @ x`` is P2 (eq. (27)), ``x @ C_mech @ x`` is
        ``<mean(d_y w1 d_y s1)>`` and ``x @ C_chem @ x`` is ``lam <mean(u1 (s1 + u1 - w1))>``
        (eq. (23)), ``x @ A @ x`` is ``<mean(f1**2 + u1**2)>`` (eq. (28)).
    basis : Basis
    lam : float
    solver : str
        "spectral" or "fd".
    grid : tuple
        ``(None, Ny)`` for the spectral solver (Ny: the product grid), ``(Nt, Ny)`` for FD.
    """

    P: BlockDiag
    C_mech: BlockDiag
    C_chem: BlockDiag
    A: BlockDiag
    basis: Basis
    lam: float
    solver: str = "spectral"
    grid: tuple = field(default=(None, None))

    @property
    def C(self) -> BlockDiag:
        """The total cost form ``C_mech + C_chem`` (eq. (23))."""
        return self.C_mech + self.C_chem

    @property
    def size(self) -> int:
        return self.P.shape[0]

    def values(self, x):
        """``dict(P2, C2_mech, C2_chem, C2, amplitude)`` for coefficient vector(s) x.

        ``x`` has shape (n,) or (m, n); the values then have shape () or (m,).
        """
        x = np.asarray(x, dtype=float)
        if x.shape[-1] != self.size or x.ndim > 2:
            raise ValueError(f"x must have shape ({self.size},) or (m, {self.size}), got {x.shape}")
        out = dict(zip(_KEYS, quad_many([self.P, self.C_mech, self.C_chem, self.A], x)))
        out["C2"] = out["C2_mech"] + out["C2_chem"]
        return out


_KEYS = ("P2", "C2_mech", "C2_chem", "amplitude")


#: the spectral forms of the last few (basis, lam), bounded in bytes (:mod:`bytes_cache`)
_CACHE = BytesLRU()


def _sym_by_harmonic(M, basis):
    """The FD form M (zero between harmonics), symmetrised, as one block per harmonic."""
    M = spectral_blocks.symmetrise(M)

    def fill(idx, out):
        out[...] = M[np.ix_(idx, idx)]

    return spectral_blocks.by_harmonic(M.shape[0], spectral_blocks.harmonic_indices(basis), fill)


def _spectral_forms_cached(basis: Basis, lam: float):
    key = (basis, lam)
    hit = _CACHE.get(key)
    if hit is None:
        hit = spectral_blocks.assemble(basis, lam)           # symmetric, read-only already
        _CACHE.put(key, hit)
    return (*hit, spectral.fft_size(basis.L))


@single_threaded_blas
def spectral_forms(basis: Basis, lam) -> Forms:
    """The forms from the exact spectral solution (:mod:`gaitsearch.weak.spectral.solver`).

    Cost: O(n**2) work and memory (:mod:`gaitsearch.weak.spectral.blocks`): each basis vector
    holds the modes +-l of one harmonic, so C_mech, C_chem and A are block-diagonal by (k, l)
    and P, dense within a harmonic, is a short sum over modes per entry, formed in one compiled
    pass (:mod:`gaitsearch.weak.spectral.perf_kernel`).  The forms are kept in that block structure
    (:class:`~gaitsearch.linalg.blockdiag.BlockDiag`).
    The last forms are kept in a cache bounded in bytes (:mod:`gaitsearch.linalg.bytes_cache`).
    """
    if not isinstance(basis, Basis):
        raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    lam = check_lam(lam)
    P, Cm, Cc, A, Ny = _spectral_forms_cached(basis, lam)
    return Forms(P=P, C_mech=Cm, C_chem=Cc, A=A, basis=basis, lam=lam, solver="spectral",
                 grid=(None, Ny))


def fd_default_grid(basis: Basis):
    """Default FD grid for the forms: ``Nt = 32 K``, ``Ny = 64 L`` rounded up to powers of two,
    used with Richardson extrapolation (the optimum of the paper's ansatz is then within a few
    1e-6 of the exact spectral one)."""
    Nt = 1 << int(math.ceil(math.log2(32 * basis.K)))
    Ny = 1 << int(math.ceil(math.log2(64 * max(basis.L, 1))))
    return Nt, Ny


def _fd_forms_on_grid(basis: Basis, lam: float, Nt: int, Ny: int):
    """The FD forms on one grid: per basis vector e_i the first-order DFT coefficient z_i at its
    own harmonic (one periodic tridiagonal solve, by the FD kernel), then the FD route of
    :func:`gaitsearch.weak.fd.grid.functionals_of` with the Gram pair, harmonic by harmonic:
    harmonics do not mix (Parseval per frequency), so blocks of different harmonics are zero."""
    n, h = basis.size, 1.0 / Ny
    f, k, tre, tim, phi, Om = fd.grid._modal_tables(basis, Nt, Ny)
    factor = (tre + 1j * tim)[:, None] * phi                     # (n, Ny) DFT samples of e_i
    work = [np.empty(Ny, dtype=complex) for _ in range(3)]
    mats = [np.zeros((n, n)) for _ in _KEYS]
    for kk in range(1, basis.K + 1):
        idx = np.flatnonzero(k == kk)
        Sh = np.zeros((idx.size, 1, Ny), dtype=complex)
        Uh = np.zeros((idx.size, 1, Ny), dtype=complex)
        Z = np.zeros((idx.size, 1, Ny), dtype=complex)
        for r, i in enumerate(idx):
            (Sh if f[i] == 0 else Uh)[r, 0] = factor[i]
            FK.first_order_frequency(Sh[r, 0], Uh[r, 0], float(Om[kk - 1]), lam, h, Z[r, 0],
                                     *work)
        # Nt > 2K: no Nyquist term, Parseval weight 2
        out = fd.gram_functionals(Sh, Uh, Z, np.array([2.0]), lam,
                                  held=72.0 * n * Ny + 64.0 * n * n)   # tables, e_i, forms
        for M, key in zip(mats, _KEYS):
            M[np.ix_(idx, idx)] = out[key]
    return tuple(mats)


@single_threaded_blas
def fd_forms(basis: Basis, lam, grid=None, richardson=None) -> Forms:
    """The forms from the finite-difference solver of :mod:`gaitsearch.fd`.

    Parameters
    ----------
    basis : Basis
    lam : float >= 0
    grid : (Nt, Ny), optional
        The space-time grid (``Nt > 2K``, ``Ny > 2L``).  On one grid the forms reproduce
        :func:`gaitsearch.weak.fd.batch.evaluate_batch` with the same grid to round-off.  Default:
        :func:`fd_default_grid`, with Richardson extrapolation.
    richardson : bool, optional
        Combine the grid and the grid doubled in both directions, ``(4 F(2Nt, 2Ny) - F(Nt, Ny))/3``
        (the scheme's errors are expansions in even powers of h and dt with dt proportional to
        h: this removes the O(h^2) term).  Default: True without ``grid``, False with it.


    Notes
    -----
    The work is n tridiagonal solves of size Ny per grid (one per basis vector, at its
    harmonic), Ny seam solves for the functional of eq. (27), and matrix products.
    """
    if not isinstance(basis, Basis):
        raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
    lam = check_lam(lam)
    if richardson is None:
        richardson = grid is None
    if grid is None:
        grid = fd_default_grid(basis)
    Nt, Ny = fd.grid._check_grid(grid, basis.K, basis.L)
    mats = _fd_forms_on_grid(basis, lam, Nt, Ny)
    used = (Nt, Ny)
    if richardson:
        fine = _fd_forms_on_grid(basis, lam, 2 * Nt, 2 * Ny)
        mats = tuple((4.0 * b - a) / 3.0 for a, b in zip(mats, fine))
        used = (2 * Nt, 2 * Ny)
    P, Cm, Cc, A = (_sym_by_harmonic(M, basis) for M in mats)
    return Forms(P=P, C_mech=Cm, C_chem=Cc, A=A, basis=basis, lam=lam,
                 solver="fd+richardson" if richardson else "fd", grid=used)


def _fd_forms(basis: Basis, lam, **options) -> Forms:
    """Forms from the finite-difference solver; see :func:`fd_forms`."""
    unknown = set(options) - {"grid", "richardson"}
    if unknown:
        raise TypeError(f"unexpected keyword argument(s) {', '.join(sorted(unknown))}: "
                        "solver='fd' takes grid= and richardson=")
    return fd_forms(basis, lam, **options)


SOLVERS = {"spectral": spectral_forms, "fd": _fd_forms}


@single_threaded_blas
def quadratic_forms(basis: Basis, lam, solver: str = "spectral", **options) -> Forms:
    """Symmetric matrices of P2, C2_mech, C2_chem and the amplitude for ``basis`` at ``lam``.

    Parameters
    ----------
    basis : Basis
    lam : float >= 0
        Turnover ratio (eq. (16)).
    solver : {"spectral", "fd"}
        Which first-order solver supplies the fields.  "spectral" is exact (round-off aside);
        "fd" is the finite-difference discretisation of :mod:`gaitsearch.fd`.
    **options
        Passed to the solver: "spectral" takes none, "fd" takes ``grid=(Nt, Ny)`` and
        ``richardson=`` (see :func:`fd_forms`).

    Returns
    -------
    Forms
        With ``x @ forms.P @ x == evaluate(Control(basis, x), lam).P2`` and likewise for
        C_mech, C_chem and the amplitude.

    Examples
    --------
    >>> import numpy as np, gaitsearch as gs
    >>> from gaitsearch.weak.forms import quadratic_forms
    >>> F = quadratic_forms(gs.Basis(), 0.0)
    >>> x = gs.limits.travelling_wave().coeffs
    >>> round(float(x @ F.P @ x) * 4 * np.pi, 12), round(float(F.C.quad(x)), 12)
    (1.0, 0.5)
    """
    try:
        assemble = SOLVERS[solver]
    except (KeyError, TypeError):
        raise ValueError(f"solver must be one of {sorted(SOLVERS)}, got {solver!r}") from None
    if solver == "spectral" and options:
        raise TypeError(f"unexpected keyword argument(s) {', '.join(sorted(options))}: the "
                        "spectral solver (the default) takes no options; solver='fd' takes "
                        "grid= and richardson=")
    if isinstance(basis, Basis):                # (anything else is refused by assemble)
        memory.require(f"the quadratic forms of {basis.describe()} ({basis.size} "
                       "coefficients)", memory.forms_bytes(basis.size, basis.K, solver))
    return assemble(basis, lam, **options)
