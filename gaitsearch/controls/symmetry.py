"""The symmetries of the gait problem, in one place: time shifts, the reflection y -> -y and
the canonical phase that picks one gait out of each circle of time-shifted copies.

Time shifts.  Each mode's pair of coefficients (time cos, time sin) of harmonic k (the pair is
given by :attr:`Basis.time_partner`) is written as the phasor ``z = c_cos - i c_sin``; the
time shift ``t -> t + tau`` multiplies it by ``e^{i k omega tau}``.  Time shifts leave P2, the
costs and the amplitude unchanged (the problem is time invariant), so optima come in circles.

Reflection.  ``y -> -y`` flips the sign of every space-sine coefficient; it maps a gait onto
one that moves the other way (P2 -> -P2) at the same cost and amplitude.

The symmetries that keep P2, the costs and the amplitude.  All three are quadratic forms in the
coefficients that are block-diagonal by harmonic (distinct harmonics average to zero in time,
:mod:`gaitsearch.weak.forms`), so a *separate* phase per harmonic, ``z -> e^{i phi_k} z`` on
the phasors of harmonic k, keeps them: the time shifts (``phi_k = k omega tau``) and the sign
``x -> -x`` (``phi_k = pi``; for K = 1 a time shift by half a period, for K >= 2 not) are
among these.  For lam > 0 there is no other continuous symmetry: the linear maps X with
``X'M + MX = 0`` for M = P, C, A form a space of dimension 1 per harmonic (computed, L = 1, 2,
lam = 3 and 100).  Time reversal ``t -> -t`` keeps the costs and the amplitude but not P2 when
lam > 0 (the first-order problem, eq. (21), is dissipative; measured: P2 -> -0.50 P2 in
Basis(L=2, K=2) at lam = 3), nor does ``y -> -y`` (P2 -> -P2), nor their product.
At lam = 0 the group is larger (dimension 2L per harmonic for s1, plus all of so(n_u)): u1 then
enters only the amplitude (w1 and the right-hand side of eq. (26) do not depend on it), so any
rotation of the u1 coefficients that keeps ``<u1^2>`` is a symmetry, and each travelling
component ``A_{k,+-l}`` of s1 (:func:`travelling_amplitudes`) may take its own phase (space
shifts, ``(t, y) -> (-t, -y)`` among them).  These claims are checked with the exact evaluator
in tests/test_symmetry.py.  :func:`symmetry_group` names the group for a lam.

Distinct gaits.  :func:`orbit_distance` is the distance between a control and the closest
image of another under the group (in closed form), :func:`distinct_gaits` picks, from controls ranked best
first, those that are not within ``rtol`` of an image of a better one (the rule of
:func:`gaitsearch.random_search` and of ``gaitsearch search``).

Everything here works on coefficient arrays of a basis (no import of :class:`Control`, which
calls these functions for :meth:`Control.time_shifted` and :meth:`Control.reflected`).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp_

__all__ = ["time_pairs", "phasors", "from_phasors", "time_shift", "reflect", "align",
           "canonical_phase", "symmetry_group", "travelling_amplitudes", "orbit_distance",
           "distinct_gaits", "DISTINCT_RTOL"]


def time_pairs(basis):
    """``(cos_idx, sin_idx, k)``: per mode pair, the indices of its time-cos and time-sin
    coefficients and its harmonic, in basis order."""
    _, k, tm, _, _ = basis.index_arrays
    cos_idx = np.flatnonzero(tm == 0)
    return cos_idx, basis.time_partner[cos_idx], k[cos_idx]


def phasors(basis, X):
    """The phasors ``z = c_cos - i c_sin`` of every pair, shape (..., pairs)."""
    c, s, _ = time_pairs(basis)
    X = np.asarray(X, dtype=float)
    return X[..., c] - 1j * X[..., s]


def from_phasors(basis, Z, out):
    """Write phasors Z back into the coefficient array ``out`` (in place; returns it)."""
    c, s, _ = time_pairs(basis)
    out[..., c], out[..., s] = Z.real, -Z.imag
    return out


def time_shift(basis, x, tau):
    """Coefficients of the control shifted in time, ``(s1, u1)(y, t + tau)``."""
    f, k, tm, l, sp = basis.index_arrays
    x = np.asarray(x, dtype=float)
    phase = basis.omega * k * tau
    partner = basis.time_partner
    cos_part = np.where(tm == 0, x, x[partner])
    sin_part = np.where(tm == 0, x[partner], x)
    new_cos = cos_part * np.cos(phase) + sin_part * np.sin(phase)
    new_sin = sin_part * np.cos(phase) - cos_part * np.sin(phase)
    return np.where(tm == 0, new_cos, new_sin)


def reflect(basis, x):
    """Coefficients of the mirror control ``(s1, u1)(-y, t)``."""
    sp = basis.index_arrays[4]
    x = np.asarray(x, dtype=float)
    return np.where(sp == 1, -x, x)


def align(basis, X, ref, n_grid=None):
    """Rows of X moved, by a time shift and a sign (the symmetry group), as close to ``ref`` as
    a grid of ``n_grid`` shifts per period finds: ``<ref, shift(x)> = Re sum_k z_x conj(z_ref)
    e^{i k phi}`` is maximised in absolute value over ``phi = omega tau`` on the grid (enough
    for the cross-entropy update of :mod:`gaitsearch.search.strategies`)."""
    _, _, k = time_pairs(basis)
    n_grid = n_grid or 64 * basis.K
    phis = 2 * np.pi * np.arange(n_grid) / n_grid
    zx, zr = phasors(basis, X), phasors(basis, ref)
    rot = np.exp(1j * np.outer(k, phis))                       # (pairs, grid)
    corr = np.real((zx * zr.conj()) @ rot)                    # (n, grid)
    best = np.argmax(np.abs(corr), axis=1)
    sign = np.sign(corr[np.arange(len(X)), best])
    sign[sign == 0] = 1.0
    return from_phasors(basis, zx * rot[:, best].T * sign[:, None], np.empty_like(X))


def _pairs_by_harmonic(basis):
    """Per harmonic k: list of (cos index, sin index) of the modes, in basis order."""
    out = {}
    for i, j, k in zip(*time_pairs(basis)):
        out.setdefault(int(k), []).append((int(i), int(j)))
    return out


def canonical_shift(basis, x, rtol: float = 1e-6):
    """Coefficients of the time-shifted copy of x in canonical phase (see
    :func:`canonical_phase`)."""
    x = np.asarray(x, dtype=float)
    pairs = _pairs_by_harmonic(basis)
    z = {k: np.array([x[i] - 1j * x[j] for i, j in p]) for k, p in pairs.items()}
    peak = max(np.abs(v).max() for v in z.values())
    if peak == 0:
        return x
    present = sorted(k for k, v in z.items() if np.abs(v).max() >= rtol * peak)

    def reference(k):
        mags = np.abs(z[k])
        return int(np.flatnonzero(mags >= (1.0 - rtol) * mags.max())[0])

    omega = basis.omega
    k1 = present[0]
    r1 = reference(k1)
    tau0 = -np.angle(z[k1][r1]) / (k1 * omega)
    cands = [tau0 + j * (2 * np.pi / omega) / k1 for j in range(k1)]
    for k in present[1:]:
        if len(cands) == 1:
            break
        if k % k1 == 0:
            continue
        r = reference(k)
        score = np.array([(z[k][r] * np.exp(1j * k * omega * t)).real for t in cands])
        cands = [t for t, s in zip(cands, score) if s >= score.max() - 1e-9 * abs(z[k][r])]
    xs = time_shift(basis, x, cands[0])
    i, j = pairs[k1][r1]
    xs[j] = 0.0
    xs[i] = abs(xs[i])
    return xs


def canonical_phase(ctrl, rtol: float = 1e-6):
    """The time-shifted copy of the :class:`~gaitsearch.controls.control.Control` ``ctrl`` in
    canonical phase.

    The reference harmonic k1 is the lowest one whose largest pair norm ``|z|`` is at least
    ``rtol`` times the largest pair norm of the control; its reference pair is the first pair
    in basis order whose norm is within a relative ``rtol`` of that harmonic's largest.  The
    shift makes the reference pair's cosine coefficient positive and its sine coefficient zero
    (set exactly to zero).  That fixes tau up to multiples of T/k1; when harmonics other than
    multiples of k1 are present, the remaining choice maximises the cosine coefficient of the
    next such harmonic's reference pair.  Pair norms are invariant under time shifts, so the
    result does not depend on the phase of the input (only exact ties, to within ``rtol``, of
    pair norms could make it).

    Examples
    --------
    >>> import gaitsearch as gs
    >>> c = canonical_phase(gs.limits.travelling_wave().time_shifted(0.01))
    >>> bool(c.coeffs[0] > 0), float(c.coeffs[2])     # reference pair (s_cc, s_sc)
    (True, 0.0)
    """
    if not (hasattr(ctrl, "basis") and hasattr(ctrl, "coeffs") and hasattr(ctrl, "time_shifted")):
        raise TypeError(f"ctrl must be a gaitsearch.Control, got {type(ctrl).__name__}")
    xs = canonical_shift(ctrl.basis, ctrl.coeffs, rtol)
    return ctrl if xs is ctrl.coeffs else type(ctrl)(ctrl.basis, xs)


def symmetry_group(lam=None) -> str:
    """The group that keeps P2, C2 and the amplitude at ``lam`` (module docstring), in words:
    per-harmonic phases for lam > 0 (and for ``lam=None``, lam unknown); at lam = 0 a phase per
    travelling component of s1 and the rotations of u1."""
    if lam is not None and lam == 0:
        return ("a phase per travelling component (k, +-l) of s1, and any rotation of the u1 "
                "coefficients that keeps <u1^2> (lam = 0)")
    return "a phase per harmonic k (time shifts and the sign among them)"


def _travelling_matrix(basis):
    """Sparse (size, 2 K (2L+1)) map from coefficients to the amplitudes of
    :attr:`Basis.synthesis` (two entries per coefficient, so no dense matrix of that size)."""
    f, k, tm, l, sp = basis.index_arrays
    L, K = basis.L, basis.K
    plus = np.array([[0.5, -0.5j], [-0.5j, -0.5]])        # [time, space], from Basis.synthesis
    minus = np.array([[0.5, 0.5j], [-0.5j, 0.5]])
    base = (f * K + (k - 1)) * (2 * L + 1) + L
    i = np.arange(basis.size)
    zero, nz = l == 0, l != 0
    rows = np.concatenate([i[zero], i[nz], i[nz]])
    cols = np.concatenate([base[zero], base[nz] + l[nz], base[nz] - l[nz]])
    vals = np.concatenate([np.where(tm[zero] == 0, 1.0 + 0j, -1j), plus[tm[nz], sp[nz]],
                           minus[tm[nz], sp[nz]]])
    return sp_.csr_matrix((vals, (rows, cols)), shape=(basis.size, 2 * K * (2 * L + 1)))


def travelling_amplitudes(basis, X):
    """The complex amplitudes ``A[..., f, k-1, l+L]`` of :attr:`Basis.synthesis` of the rows
    of X, shape (m, 2, K, 2L+1): ``field = Re sum_{k,l} A e^{i (k omega t + 2 pi l y)}``, so
    ``x . y = Re sum w A_x conj(A_y)`` with ``w = 2`` (``l != 0``) or 1 (``l = 0``)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    A = (_travelling_matrix(basis).T @ X.T).T
    return np.asarray(A).reshape(len(X), 2, basis.K, 2 * basis.L + 1)


def _weights(basis):
    w = np.full(2 * basis.L + 1, 2.0)
    w[basis.L] = 1.0
    return w


def orbit_distance(basis, x, Y, lam=None) -> np.ndarray:
    """``min_g |g x - y|`` for each row y of Y over the group of :func:`symmetry_group`
    ``(lam)`` (Euclidean norm of coefficients): the distance from y to the closest image of
    x, in closed form from the travelling amplitudes (:func:`travelling_amplitudes`).

    lam > 0: a phase ``e^{i phi_k}`` per harmonic, so
    ``|g x - y|^2 = |x|^2 + |y|^2 - 2 Re sum_k e^{i phi_k} c_k`` with
    ``c_k = sum_{f,l} w A_x conj(A_y)``, least at ``phi_k = -arg c_k``:
    ``|x|^2 + |y|^2 - 2 sum_k |c_k|``.  lam = 0: a phase per amplitude of s1, so its part is
    ``sum w (|A_x| - |A_y|)^2``, and the rotations of u1, so its part is
    ``4 (|u_x|_D - |u_y|_D)^2`` in the norm ``|u|_D^2 = <u1^2>`` (``|u|_D = |u|/2`` without
    the uniform mode, so this is the Euclidean orbit distance; with it, within a factor
    sqrt(2) of it).
    """
    x = np.asarray(x, dtype=float)
    Y = np.atleast_2d(np.asarray(Y, dtype=float))
    if x.shape != (basis.size,) or Y.shape[1:] != (basis.size,):
        raise ValueError(f"x and the rows of Y must have {basis.size} coefficients for "
                         f"{basis.describe()}, got {x.shape} and {Y.shape}")
    Ax = travelling_amplitudes(basis, x)[0]
    Ay = travelling_amplitudes(basis, Y)
    w = _weights(basis)
    if lam is not None and lam == 0:
        ds = np.einsum("l,mkl->m", w, (np.abs(Ax[0])[None] - np.abs(Ay[:, 0])) ** 2)
        du = 4 * (_mean_square(Ax[1][None]) ** 0.5 - _mean_square(Ay[:, 1]) ** 0.5) ** 2
        return np.sqrt(ds + du)
    c = np.einsum("l,fkl,mfkl->mk", w, Ax, Ay.conj())
    d2 = x @ x + np.einsum("ij,ij->i", Y, Y) - 2 * np.abs(c).sum(axis=1)
    return np.sqrt(np.clip(d2, 0.0, None))


def _mean_square(U):
    """``<u1^2>`` (mean over t and y) of the field of amplitudes U (m, K, 2L+1): by Parseval
    ``sum_{k,l} |U|^2 / 2``."""
    return 0.5 * (np.abs(U) ** 2).sum(axis=(1, 2))


#: default rtol of :func:`distinct_gaits` (its docstring says why 2%; tuned: see docs/tuning.md)
DISTINCT_RTOL = 0.02


def distinct_gaits(controls, rtol: float = DISTINCT_RTOL, lam=None):
    """Positions of the controls that differ from every earlier one, up to the symmetries that
    keep P2, C2 and the amplitude (:func:`symmetry_group` ``(lam)``: a phase per harmonic, so
    time shifts and the sign; at ``lam=0`` more; ``lam=None``, the default, uses the group
    common to every lam).

    Two controls are the same gait when one lies within ``rtol`` times the larger of their
    coefficient norms of an image of the other (:func:`orbit_distance`).  Controls are taken
    in the given order (best first), so each kept position is the best of its gait.  The
    controls must share one basis.

    The default 2% merges the nearly converged copies of one optimum (measured: ascent
    restarts in Basis(L=2, K=1) at lam = 1 end within 1e-2 of each other in coefficients,
    within 1e-5 in P2); P2, the costs and the amplitude are quadratic, so gaits merged at 2%
    differ in them by about 4% at most, and typically far less.  Less converged copies are
    not merged by any such threshold: the search polishes them first
    (:mod:`gaitsearch.search.distinct`).

    Examples
    --------
    >>> import gaitsearch as gs
    >>> tw, sw = gs.limits.travelling_wave(), gs.limits.standing_wave()
    >>> distinct_gaits([tw, tw.time_shifted(0.1), sw, sw.time_shifted(0.3)])
    [0, 2]
    """
    if not rtol >= 0:
        raise ValueError(f"rtol must be a number >= 0, got {rtol!r}")
    controls = list(controls)
    if not controls:
        return []
    basis = controls[0].basis
    if any(c.basis != basis for c in controls):
        raise ValueError("distinct_gaits needs controls of one basis")
    return distinct_rows(basis, np.array([c.coeffs for c in controls]), rtol, lam)


def distinct_rows(basis, X, rtol: float = DISTINCT_RTOL, lam=None):
    """:func:`distinct_gaits` for the coefficient rows X of one basis (best first)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    kept = []
    norms = np.linalg.norm(X, axis=1)
    for i in range(len(X)):
        if kept:
            limit = rtol * np.maximum(norms[i], norms[kept])
            d = orbit_distance(basis, X[i], X[kept], lam)
            if np.any(d <= limit):
                continue
        kept.append(i)
    return kept
