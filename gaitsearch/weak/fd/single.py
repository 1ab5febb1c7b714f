"""The single-call path of ``gs.evaluate``: one control of a small basis in one compiled call.

:func:`spectral_values` and :func:`fd_tol_values` give the values of the spectral route
(:mod:`gaitsearch.weak.spectral.solver`) and of :func:`gaitsearch.weak.fd.solver.evaluate_fd` in tolerance
mode (to round-off) from the mode-wise closed forms of :mod:`gaitsearch.weak.fd.modal_kernels`, whose
per-basis tables (synthesis matrix, symbols of every grid of the FD ladder) are built once per
basis here.  A call costs a few microseconds, against about a hundred for the array routes,
whose per-call numpy dispatch dominates at this size;
:func:`evaluation` builds the result cheaply.  :mod:`gaitsearch.weak.evaluation` computes the
fields of the result (``V1``, ``w1``, ``<w2>``) on demand by the array routes.

Used for bases with ``K (2L + 1)^2 <= SMALL`` (the closed forms sum over pairs of modes);
larger bases go through the array routes, which scale better, and the fields of any result
come from them.  Both stay: per call the single path is 4 to 25 times faster in CPU time up to
128 coefficients (``benchmarks/bench_single.py``), and the array routes serve the larger bases;
tests/test_single.py and tests/test_fast_routes.py hold the two against each other.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from gaitsearch.checks import integer, positive_number
from gaitsearch.controls.basis import Basis
from gaitsearch.kernel_cache import Entry
from gaitsearch.weak.fd import solver as fd
from gaitsearch.weak.fd.grid import warped_frequencies
from gaitsearch.weak.fd import modal_kernels as MK
from gaitsearch.weak.result import Evaluation

__all__ = ["SMALL", "small", "spectral_values", "fd_tol_values", "evaluation",
           "spectral_tables", "fd_tables"]

SMALL = 2048
"""Largest ``K (2L + 1)^2`` served by the single-call path: where it stops being faster than
the array routes, about L = 16 at K = 2 (``benchmarks/bench_single.py``)."""

LEVELS = 21
"""Grids ``2**p``, p < LEVELS, tabulated for the FD ladder (2**20 points per axis; a ladder
that needs more goes through :func:`gaitsearch.weak.fd.solver.evaluate_fd`)."""


def small(basis: Basis) -> bool:
    """Whether ``basis`` is served by the single-call path."""
    return basis.K * (2 * basis.L + 1) ** 2 <= SMALL


def _frozen(*arrays):
    out = tuple(np.ascontiguousarray(a) for a in arrays)
    for a in out:
        a.setflags(write=False)
    return out


def _table(L, Om, h):
    """The table T (7, W) of :mod:`gaitsearch.weak.fd.modal_kernels` (rows OM, SIG, DSYM, VSYM,
    SIG2, VSYM2, HALF) for frequencies Om; ``h = 0`` gives the spectral symbols, else those of
    the FD grid of spacing h."""
    T = np.zeros((7, max(Om.size, 4 * L + 1)), dtype=complex)
    T[MK.OM, :Om.size] = Om
    for span, rows in ((L, (MK.SIG, MK.DSYM, MK.VSYM)), (2 * L, (MK.SIG2, None, MK.VSYM2))):
        l = np.arange(-span, span + 1)
        q = 2 * np.pi * l
        sign = np.where(l % 2 == 0, 1.0, -1.0)
        if h == 0:
            sig, dsym, vsym, half = q**2, 1j * q, 1j * q * sign, np.ones(l.size)
        else:
            th = q * h
            sig = (2 * np.sin(0.5 * th) / h) ** 2
            dsym = (-2 * np.sin(0.5 * th) ** 2 + 1j * np.sin(th)) / h
            vsym = 1j * np.sin(th) / h * sign
            # products of modes l1, l2 with l1 - l2 = 0 mod Ny are uniform on the grid
            vsym[np.rint(l * h) == l * h] = 0.0
            half = 0.5 * (1 + np.exp(-1j * th))
        for row, value in zip(rows, (sig, dsym, vsym)):
            if row is not None:
                T[row, :l.size] = value
        if span == 2 * L:
            T[MK.HALF, :l.size] = half
    return T


@lru_cache(maxsize=64)
def spectral_tables(basis: Basis):
    """(G, T) of the spectral route for ``basis``: synthesis matrix and table (1, 7, W)."""
    T = _table(basis.L, basis.omega * np.arange(1, basis.K + 1, dtype=float), 0.0)
    return _frozen(basis.synthesis, T[None])


@lru_cache(maxsize=64)
def fd_tables(basis: Basis):
    """(G, T) of the FD ladder for ``basis``: ``T[p]`` holds the warped frequencies of
    ``Nt = 2**p`` and the symbols of ``Ny = 2**p``, p < LEVELS."""
    ks = np.arange(1, basis.K + 1)
    with np.errstate(all="ignore"):            # the rows p with 2**p <= 2K are never used
        T = np.array([_table(basis.L, warped_frequencies(basis.omega, 2**p, ks), 2.0**-p)
                      for p in range(LEVELS)])
    return _frozen(basis.synthesis, T)


_new = object.__new__
_set = object.__setattr__


def evaluation(P2, C2_mech, C2_chem, amplitude, lam, method, grid, error_estimate, control,
               fields, round_off=0.0):
    """``Evaluation(...)`` without the dataclass' per-field ``object.__setattr__`` (a frozen
    dataclass' __init__ costs ~2.4 us; this ~0.5 us); equal to the one it builds (tested)."""
    ev = _new(Evaluation)
    _set(ev, "__dict__", {"P2": P2, "C2_mech": C2_mech, "C2_chem": C2_chem,
                          "amplitude": amplitude, "lam": lam, "method": method, "grid": grid,
                          "error_estimate": error_estimate, "control": control,
                          "_fields": fields, "round_off": round_off})
    return ev


_SPECTRAL = Entry(MK.spectral_single, "single-call spectral")
_LADDER = Entry(MK.fd_ladder, "single-call finite-difference")
_F64 = np.dtype(np.float64)


def spectral_values(ctrl, lam: float):
    """(P2, C2_mech, C2_chem, amplitude, round_off) of the spectral route for a control of a
    small basis (``lam`` a float, checked by the caller); ``round_off`` is the round-off floor
    of P2 (:func:`gaitsearch.diagnostics.round_off_of_sum` of its terms' magnitudes, one term
    per pair of modes and harmonic)."""
    G, T = spectral_tables(ctrl.basis)
    x = ctrl.coeffs
    if x.dtype is not _F64:              # a Control's coefficients are float64: never taken
        raise TypeError(f"the coefficients must be float64, got {x.dtype}")
    return _SPECTRAL.call(x, G, T, lam)


_FD_OPTIONS = frozenset(("tol", "max_points", "grid", "estimate"))
_INF = float("inf")


def fd_tol_values(ctrl, lam: float, options):
    """``((P2, C2_mech, C2_chem, amplitude), error_estimate, (Nt, Ny))`` of
    ``fd.evaluate_fd(ctrl, lam, **options)`` in tolerance mode from the compiled ladder (a
    control of a small basis, ``lam`` a float, checked), or None where it does not apply (grid
    mode, options it does not know, a ladder beyond the tables or the budget): the caller then
    runs :func:`gaitsearch.weak.fd.solver.evaluate_fd`, which raises what it raises."""
    if options and (not options.keys() <= _FD_OPTIONS or options.get("grid") is not None):
        return None
    tol = options.get("tol")
    if tol is None:
        tol = fd.DEFAULT_TOL
    elif not (type(tol) is float and 0.0 < tol < _INF):
        tol = positive_number("tol", tol)
    max_points = options.get("max_points", fd.MAX_POINTS)
    if type(max_points) is not int:
        max_points = integer("max_points", max_points, 16)
    if not 16 <= max_points < 2**62:
        return None
    G, T = fd_tables(ctrl.basis)
    x = ctrl.coeffs
    if x.dtype is not _F64:
        raise TypeError(f"the coefficients must be float64, got {x.dtype}")
    status, P2, C2m, C2c, amp, est, Nt, Ny = _LADDER.call(x, G, T, lam, tol, max_points)
    if status:
        return None
    return (P2, C2m, C2c, amp), est, (Nt, Ny)
