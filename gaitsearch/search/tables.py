"""The tables of a search as gaits: the wave measures of a row, the gaits of a table as
controls, and their files (mode tables with the context they were found in)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from gaitsearch.controls import waves
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.provenance import provenance

__all__ = ["wave_measures", "gaits", "save_gaits"]


def wave_measures(ctrl: Control) -> dict:
    """theta of the dominant s1 block, energy-weighted theta, travelling fractions of s1, u1.

    A measure of a field the gait does not use (zero s1 or u1) is reported as NaN."""

    def guarded(fn, *args):
        try:
            return fn(*args)
        except ValueError:
            return float("nan")

    def dominant_theta():
        k, l = waves.dominant_block(ctrl, "s")
        return waves.theta(ctrl, k, l)

    return dict(theta=guarded(dominant_theta),
                theta_weighted=guarded(waves.theta_weighted, ctrl, "s"),
                travelling_s=guarded(waves.travelling_fraction, ctrl, "s"),
                travelling_u=guarded(waves.travelling_fraction, ctrl, "u"))


def gaits(table: pd.DataFrame, basis: Basis):
    """The table's gaits as :class:`Control` objects, best first."""
    return [Control(basis, json.loads(c)) for c in table["coeffs"]]


def save_gaits(table: pd.DataFrame, basis: Basis, directory, prefix="gait", metadata=None):
    """Write each gait of a :func:`random_search` table as a JSON mode table
    ``directory/{prefix}_000.json``, ... (``Control.save``, read back by ``Control.load``),
    best first, with the context it was found in (``Control.load_with_metadata``): ``lam``
    (from the row), ``cost`` and ``amplitude`` (the bound, from ``table.attrs``, else the
    row's C2 and amplitude), ``basis``, ``rank``, the row's values under ``result`` (P2,
    C2_mech, C2_chem, amplitude, wave measures...), the provenance, and the entries of
    ``metadata`` (a dict, e.g. the request of ``gaitsearch search``).  Returns the paths."""
    if metadata is not None and not isinstance(metadata, dict):
        raise TypeError(f"metadata must be a dict, got {type(metadata).__name__}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for rank, ((_, row), ctrl) in enumerate(zip(table.iterrows(), gaits(table, basis))):
        result = {k: _plain(v) for k, v in row.items() if k not in ("coeffs", "lam")}
        meta = {"lam": _plain(row["lam"]),
                "cost": float(table.attrs.get("cost", row["C2"])),
                "amplitude": float(table.attrs.get("amplitude_bound", row["amplitude"])),
                "basis": basis.to_dict(), "rank": rank, **(metadata or {}),
                "result": result, "provenance": provenance([])}
        paths.append(ctrl.save(directory / f"{prefix}_{rank:03d}.json", metadata=meta))
    return paths


def _plain(v):
    """A JSON-able Python value of a table entry (NaN as None)."""
    v = v.item() if hasattr(v, "item") else v
    return None if isinstance(v, float) and not np.isfinite(v) else v
