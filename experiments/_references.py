"""The reference curves and the labels the experiment scripts' figures share.

A figure of a Fourier basis or of a limit is read against the continuum optimum P2*(lambda)
over every admissible control (:func:`gaitsearch.continuum_optimum`, computed here: a few
hundredths of a second each) and against its fast-turnover law ``c lambda^(1/4)``, whose
constant ``c`` is the ``c_refined`` of ``asymptotics_edge_constant.csv`` (written by
``study_asymptotics.py``), read from this run's output folder or else from the committed
``data/``.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch.provenance import output_dir

DATA = Path(__file__).resolve().parents[1] / "data"


def table(name: str) -> pd.DataFrame:
    """``NAME.csv`` from the output folder, else from ``data/``."""
    for folder in (output_dir(), DATA):
        path = Path(folder) / f"{name}.csv"
        if path.is_file():
            return pd.read_csv(path)
    raise FileNotFoundError(f"{name}.csv is neither in {output_dir()} nor in {DATA}")


def edge_constant() -> float:
    """``c`` of ``P2* ~ c lambda^(1/4)`` (``asymptotics_edge_constant.csv``)."""
    return float(table("asymptotics_edge_constant").c_refined.iloc[0])


def continuum_curve(lo: float, hi: float, n: int = 25):
    """``(lams, P2*)``: the continuum optimum at ``n`` log-spaced lambda from lo to hi."""
    lams = np.geomspace(lo, hi, n)
    return lams, np.array([gs.continuum_optimum(lam).P2 for lam in lams])


STRATEGY_LABELS = {"blind": "blind sampling", "cem": "cross-entropy (cem)",
                   "ascent": "ascent from random starts"}


def basis_label(name: str) -> str:
    """``ansatz`` -> the 8-coefficient ansatz; ``L4K1`` -> $L = 4$, $K = 1$."""
    m = re.fullmatch(r"L(\d+)K(\d+)", name)
    return rf"$L = {m[1]}$, $K = {m[2]}$" if m else "the 8-coefficient ansatz"
