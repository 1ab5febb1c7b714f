"""The symmetries of the gait problem, in one place: time shifts, the reflection y -> -y and
the canonical phase that picks one gait out of each circle of time-shifted copies.

Time shifts.  Each mode's pair of coefficients (time cos, time sin) of harmonic k (the pair is
given by :attr:`Basis.time_partner`) is written as the phasor ``z = c_cos - i c_sin``; the
time shift ``t -> t + tau`` multiplies it by ``e^{i k omega tau}``.  Time shifts leave P2, the
costs and the amplitude unchanged (the problem is time invariant), so optima come in circles.

Reflection.  ``y -> -y`` flips the sign of every space-sine coefficient; it maps a gait onto
one that moves the other way (P2 -> -P2) at the same cost and amplitude.

Distinct gaits.  :func:`distinct_gaits` picks, from controls ranked best first, those that are
not a time shift of a better one (the rule of :func:`gaitsearch.random_search` and of
``gaitsearch search``).

Everything here works on coefficient arrays of a basis (no import of :class:`Control`, which
calls these functions for :meth:`Control.time_shifted` and :meth:`Control.reflected`).
"""
from __future__ import annotations

import numpy as np

__all__ = ["time_pairs", "phasors", "from_phasors", "time_shift", "reflect", "align",
           "canonical_phase", "distinct_gaits"]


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


DISTINCT_RTOL = 0.02


def distinct_gaits(controls, rtol: float = DISTINCT_RTOL):
    """Positions of the controls that differ from every earlier one, up to a time shift.

    Two controls are the same gait when their coefficients in canonical phase
    (:func:`canonical_phase`, which removes the time-shift symmetry) differ, in Euclidean
    norm, by at most ``rtol`` times the larger of their coefficient norms.  Controls are taken
    in the given order (best first), so each kept position is the best of its gait.

    The default 2% merges the partly converged copies of one optimum that a search returns
    (measured: ascent restarts in Basis(L=2, K=1) at lambda = 1 end within 1e-2 of each other
    in coefficients, within 1e-5 in P2); P2, the costs and the amplitude are quadratic, so
    gaits merged at 2% differ in them by about 4% at most, and typically far less.

    Examples
    --------
    >>> import gaitsearch as gs
    >>> tw, sw = gs.limits.travelling_wave(), gs.limits.standing_wave()
    >>> distinct_gaits([tw, tw.time_shifted(0.1), sw, sw.time_shifted(0.3)])
    [0, 2]
    """
    if not rtol >= 0:
        raise ValueError(f"rtol must be a number >= 0, got {rtol!r}")
    kept, canon = [], []
    for i, ctrl in enumerate(controls):
        x = canonical_phase(ctrl).coeffs
        scale = np.linalg.norm(x)
        if all(np.linalg.norm(x - y) > rtol * max(scale, np.linalg.norm(y)) for y in canon):
            kept.append(i)
            canon.append(x)
    return kept
