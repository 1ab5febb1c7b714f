"""The explorer's table: the continuum optimum at every tabulated lambda, with its readouts.

:func:`explorer_lambdas` is the grid: lambda = 0, every half decade from 1e-2 to 1e12, and
sixteen values a decade from 10**0.5 to 1e3, where the dip (near lambda = 14) and the
travelling-to-standing crossover (lambda ~ 10 .. 300) lie: 65 values.  :func:`tabulate` computes,
at each, :func:`gaitsearch.continuum_optimum` at the package's default settings and the
readouts of the page:

* ``P2``, ``P2_error`` (absolute estimate), ``P2_discrete`` (certified optimum of the finest
  space), ``p`` (its degree);
* ``C2_mech``, ``C2_chem`` (eq. (23)); ``amplitude_mech`` = <f1^2> and ``amplitude_chem`` =
  <u1^2> (eq. (28)), whose ratios to their sum are the mechanical and chemical shares;
* ``theta_s`` (theta of s1, section VIII: 1 - 1/sqrt 2 for a travelling wave, 0 for a standing
  one) and ``travelling_s`` (the energy-weighted travelling fraction of s1, 1 travelling, 0
  standing), both on the Fourier projection L = 32 (:mod:`gaitsearch.controls.waves`);
* ``edge_width``: the distance to the edges within which a quarter of the amplitude
  <f1^2 + u1^2> lies (:func:`edge_width`: 1/8 for an amplitude spread evenly,
  0.351 lambda**-1/2 in the edge layer of fast turnover, which holds about half of it);
* ``P2_ansatz``: the certified optimum of the paper's 8-coefficient ansatz (``Basis(L=1, K=1)``,
  :func:`gaitsearch.optimize`) at the same lambda.

With the optimal controls themselves (:class:`~gaitsearch.weak.segment.control.SegmentControl`,
from which the page draws its maps) and the constant c of the asymptote ``c lambda**(1/4)``,
this is an :class:`ExplorerTable`.  ``experiments/explorer_table.py`` writes it to ``data/``
(``explorer.csv``, ``explorer_controls.json``, ``explorer_summary.csv``, each with its
provenance); the package ships those files (:func:`packaged_table`), so that
``gaitsearch explore`` needs no computation.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from gaitsearch.checks import nonnegative_lam
from gaitsearch.controls import waves
from gaitsearch.controls.basis import Basis
from gaitsearch.weak.segment.control import SegmentControl

__all__ = ["ExplorerTable", "explorer_lambdas", "tabulate", "optimum_row",
           "edge_width", "packaged_table", "read_table", "write_table",
           "TABLE_FILES"]

#: the table's files, in ``data/`` and in the package (gaitsearch/explore/tables/)
TABLE_FILES = {"rows": "explorer.csv", "controls": "explorer_controls.json",
               "summary": "explorer_summary.csv"}

CONTROLS_FORMAT = "gaitsearch-explorer-controls"

PACKAGED = Path(__file__).resolve().parent / "tables"


def explorer_lambdas() -> np.ndarray:
    """The tabulated lambdas (module docstring), increasing, 0 first."""
    coarse = np.arange(-2.0, 12.0 + 1e-9, 0.5)                  # every half decade
    dense = np.arange(0.5, 3.0 + 1e-9, 1 / 16)                  # dip and crossover
    exponents = np.unique(np.round(np.r_[coarse, dense], 10))
    return np.r_[0.0, 10.0 ** exponents]


def edge_width(ctrl: SegmentControl, fraction=0.25, n=4000) -> float:
    """The distance d to the edges within which ``fraction`` of the amplitude <f1^2 + u1^2> lies.

    The amplitude's density ``a(y) = sum_k (|S_k'(y)|^2 + |U_k(y)|^2) / 2`` (harmonic k's
    complex amplitudes of s1 and u1; f1 = -d_y s1) is integrated from both edges inwards on
    ``n`` points per half, geometric in the distance from ``1e-6 lambda**-1/2`` (1e-6 at
    lambda <= 1) and linear beyond 0.05, by the trapezoidal rule in d; d is where that integral
    reaches ``fraction`` of its value at d = 1/2 (linear interpolation).  With the default
    quarter: 1/8 for an amplitude spread evenly; at fast turnover, where the edge layer holds
    about half of the amplitude (the other half is the outer field's), ``0.351 lambda**-1/2``
    from lambda = 1e4 on.
    """
    scale = 1.0 / math.sqrt(max(ctrl.lam, 1.0))
    d = np.unique(np.r_[0.0, np.geomspace(1e-6 * scale, 0.05, n // 2),
                        np.linspace(0.05, 0.5, n // 2)])
    density = np.zeros_like(d)
    for side in (-1.0, 1.0):
        sides = np.full(d.size, side)
        S1 = ctrl.complex_fields(None, 1, sides, d)[0]
        U0 = ctrl.complex_fields(None, 0, sides, d)[1]
        density += np.sum(np.abs(S1) ** 2 + np.abs(U0) ** 2, axis=0) / 2
    cumulative = np.r_[0.0, np.cumsum(np.diff(d) * (density[1:] + density[:-1]) / 2)]
    return float(np.interp(fraction * cumulative[-1], cumulative, d))


def _wave_measure(measure, fourier, name, **kw):
    try:
        return float(measure(fourier, name, **kw))
    except ValueError:                     # a zero field (u1 at lambda = 0) has no wave
        return float("nan")


def optimum_row(lam):
    """``(row dict, control)`` of the continuum optimum at ``lam`` (module docstring)."""
    from gaitsearch.optimization.certified import optimize
    from gaitsearch.optimization.continuum import continuum_optimum

    lam = nonnegative_lam(lam)
    t0 = time.process_time()
    g = continuum_optimum(lam)
    values = g.control.values()
    fourier = g.control.to_control(32)
    row = dict(
        lam=lam, P2=g.P2, P2_error=g.error_estimate, P2_discrete=g.P2_discrete,
        p=int(g.sequence[-1][0]) if g.sequence else 0, C2_mech=g.C2_mech, C2_chem=g.C2_chem,
        amplitude_mech=values["amplitude_mech"], amplitude_chem=values["amplitude_chem"],
        theta_s=_wave_measure(waves.theta_weighted, fourier, "s"),
        travelling_s=_wave_measure(waves.travelling_fraction, fourier, "s"),
        edge_width=edge_width(g.control),
        cpu_seconds=time.process_time() - t0)
    row["P2_ansatz"] = optimize(Basis(L=1, K=1), lam).P2
    return row, g.control


@dataclass(frozen=True)
class ExplorerTable:
    """The optimum at each tabulated lambda (module docstring).

    Attributes
    ----------
    rows : DataFrame
        One row per lambda, increasing (columns: module docstring).
    controls : list of SegmentControl
        The optimal control at each row's lambda.
    asymptote_c : float
        c of ``P2* ~ c lambda**(1/4)`` (the derived edge-layer problem,
        ``data/asymptotics_edge_constant.csv``).
    meta : dict
        The provenance of the rows (``explorer.meta.json``), empty for a fresh table.
    """

    rows: pd.DataFrame
    controls: list
    asymptote_c: float
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        if len(self.rows) != len(self.controls):
            raise ValueError(f"{len(self.rows)} rows but {len(self.controls)} controls")
        if not np.all(np.diff(self.rows.lam.to_numpy()) > 0):
            raise ValueError("the table's lambdas must increase")


def tabulate(lams=None, *, asymptote_c, progress=True) -> ExplorerTable:
    """The continuum optimum at each of ``lams`` (default :func:`explorer_lambdas`), with a
    progress bar on a terminal (``progress=False``: none)."""
    from tqdm import tqdm

    lams = explorer_lambdas() if lams is None else np.sort(np.asarray(lams, dtype=float))
    rows, controls = [], []
    bar = tqdm(lams, desc="continuum optima", unit="lambda", disable=None if progress else True)
    for lam in bar:
        bar.set_postfix_str(f"lambda={lam:.3g}")
        row, ctrl = optimum_row(float(lam))
        rows.append(row)
        controls.append(ctrl)
    return ExplorerTable(pd.DataFrame(rows), controls, float(asymptote_c))


def write_table(table: ExplorerTable, folder, script, params=None):
    """Write the table's three files into ``folder`` (with their provenance records)."""
    from gaitsearch.provenance import provenance, stamp

    folder = Path(folder)
    stamp(table.rows, folder / TABLE_FILES["rows"], script, params)
    stamp(pd.DataFrame([dict(quantity="asymptote_c", value=table.asymptote_c)]),
          folder / TABLE_FILES["summary"], script, params)
    controls = {"format": CONTROLS_FORMAT, "version": 1,
                "controls": [json.loads(c.to_json()) for c in table.controls]}
    path = folder / TABLE_FILES["controls"]
    path.write_text(json.dumps(controls))
    meta = {"table": path.name, "script": Path(script).name, **provenance([folder]),
            "params": params or {}, "seeds": None}
    path.with_suffix(".meta.json").write_text(json.dumps(meta, indent=1, default=str))


def read_table(folder) -> ExplorerTable:
    """The table written by :func:`write_table` into ``folder``; ValueError naming the file
    when one is missing or damaged."""
    folder = Path(folder)
    paths = {k: folder / v for k, v in TABLE_FILES.items()}
    try:
        rows = pd.read_csv(paths["rows"])
        summary = pd.read_csv(paths["summary"]).set_index("quantity")["value"]
        doc = json.loads(paths["controls"].read_text())
        if doc.get("format") != CONTROLS_FORMAT:
            raise ValueError(f"format {doc.get('format')!r}, expected {CONTROLS_FORMAT!r}")
        controls = [SegmentControl.from_dict(d) for d in doc["controls"]]
        meta_path = paths["rows"].with_suffix(".meta.json")
        meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
        table = ExplorerTable(rows, controls, float(summary["asymptote_c"]), meta)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise ValueError(f"the explorer's table in {folder} cannot be read: "
                         f"{type(e).__name__}: {e}") from None
    for row, ctrl in zip(table.rows.itertuples(), table.controls):
        if ctrl.lam != row.lam:
            raise ValueError(f"the explorer's table in {folder}: the control of row lambda = "
                             f"{row.lam:g} is at lambda = {ctrl.lam:g}")
    return table


def packaged_table():
    """The table shipped with the package (gaitsearch/explore/tables/, the same files as
    ``data/``), or None when it is not there."""
    if not all((PACKAGED / name).is_file() for name in TABLE_FILES.values()):
        return None
    return read_table(PACKAGED)
