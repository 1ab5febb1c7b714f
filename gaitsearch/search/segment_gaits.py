"""The gaits of a random search in a :class:`~gaitsearch.weak.segment.basis.SegmentBasis`: distinct
gaits, the table, its independent recheck, and the gait files.

The search itself (:func:`gaitsearch.random_search`) works in the basis's whitened coordinates,
where the amplitude (eq. (28)) is ``|x|^2``.  Two candidates are one gait when the amplitude norm
of their difference, minimised over time shifts
(:func:`~gaitsearch.weak.segment.basis.shift_distance`, exact for K = 1), is at most ``rtol``
times the larger of their norms: the rule of
:func:`gaitsearch.controls.symmetry.distinct_gaits` with the amplitude norm in place of the
Euclidean norm of Fourier coefficients.  Rows hold the spline coefficients of the control in
canonical phase (:meth:`SegmentBasis.coefficients`), so a row rebuilds its control from
(basis, lam) alone.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from gaitsearch.optimization.segment_optimum import round_off
from gaitsearch.provenance import provenance
from gaitsearch.weak.segment.basis import SegmentBasis, canonical_coordinates, shift_distance

__all__ = ["distinct", "table", "recheck", "gaits", "save_gaits", "WAVE_L"]

WAVE_L = 16
"""Fourier projection (:meth:`SegmentControl.to_control`) on which the wave measures of a row
are taken: theta of the dominant block and the energy-weighted measures of l <= 16."""


def distinct(basis: SegmentBasis, lam, X, rtol) -> list:
    """Positions of the rows of X (best first) that are not, up to a time shift, within ``rtol``
    (amplitude norm, relative) of a better one (module docstring)."""
    kept = []
    for i, x in enumerate(X):
        nx = np.linalg.norm(x)
        if all(shift_distance(basis, lam, x, X[j]) > rtol * max(nx, np.linalg.norm(X[j]))
               for j in kept):
            kept.append(i)
    return kept


def table(basis: SegmentBasis, lam, strategy, X, vals, n_keep, rtol, wave_measures):
    """``(table, n_distinct)``: one row per distinct gait of the pool ``(X, vals)`` (best
    first), at most ``n_keep``; ``wave_measures(Control)`` gives the wave columns."""
    if X is None or not len(X):
        return pd.DataFrame([]), 0
    keep = distinct(basis, lam, X, rtol)
    rows = []
    for i in keep[:n_keep]:
        ctrl = basis.control(lam, canonical_coordinates(basis, lam, X[i]))
        v = {k: float(vals[k][i]) for k in vals}
        rows.append(dict(
            lam=lam, basis=basis.describe(), extension=False, strategy=strategy, path="forms",
            P2=v["P2"], C2=v["C2_mech"] + v["C2_chem"], C2_mech=v["C2_mech"],
            C2_chem=v["C2_chem"], amplitude=v["amplitude"],
            **wave_measures(ctrl.to_control(WAVE_L)),
            coeffs=json.dumps(basis.coefficients(ctrl)),
            **({} if basis.coupling is None else basis.coupling.to_dict())))
    return pd.DataFrame(rows), len(keep)


def gaits(table: pd.DataFrame, basis: SegmentBasis):
    """The rows' :class:`SegmentControl` objects, best first."""
    return [basis.control_from_coefficients(lam, json.loads(c))
            for lam, c in zip(table["lam"], table["coeffs"])]


def recheck(basis: SegmentBasis, lam, table) -> tuple:
    """``(error, tolerance)``: the largest |value - reported| over the rows, divided by the
    amplitude, the values recomputed from each control's own fields
    (:meth:`SegmentControl.values`, no Gram matrix of the search's forms); and what round-off
    allows, ``1e-9`` plus the floor of the segment forms (:func:`round_off`, O(eps lam))."""
    err, tol = 0.0, 1e-9
    for ctrl, (_, row) in zip(gaits(table, basis), table.iterrows()):
        v = ctrl.values()
        tol = max(tol, 1e-9 + round_off(lam, row["P2"]) / row["amplitude"])
        for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
            err = max(err, abs(v[name] - row[name]) / row["amplitude"])
    return float(err), float(tol)


def save_gaits(table: pd.DataFrame, basis: SegmentBasis, directory, prefix="gait",
               metadata=None):
    """Each row as a segment gait file ``directory/{prefix}_000.json``, ... (best first;
    :meth:`SegmentControl.save` with lam, cost, amplitude bound, basis, rank, the row's values
    under ``result``, provenance and ``metadata``; read by
    :func:`gaitsearch.weak.segment.basis.load_gait`).  Returns the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for rank, (ctrl, (_, row)) in enumerate(zip(gaits(table, basis), table.iterrows())):
        result = {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()
                  if k not in ("coeffs", "lam")}
        result = {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                  for k, v in result.items()}
        meta = {"lam": float(row["lam"]), "cost": float(table.attrs.get("cost", row["C2"])),
                "amplitude": float(table.attrs.get("amplitude_bound", row["amplitude"])),
                "basis": basis.to_dict(), "rank": rank, **(metadata or {}), "result": result,
                "provenance": provenance([])}
        paths.append(ctrl.save(directory / f"{prefix}_{rank:03d}.json", metadata=meta))
    return paths
