"""Compare two folders of tables: whether every CSV table of one agrees with the other's.

Run: ``python benchmarks/compare_tables.py A B [--rtol R] [--columns]`` (prints one line per
table, exits 1 when a table differs beyond its tolerance).  Its use: a full run of the
experiments (``python experiments/run_all.py --full --out DIR``) against the committed
``data/``, which checks that ``data/`` is reproducible from the code, or two runs of different
code against each other.

Per table: the same columns and number of rows (rows are compared in order), identical
non-numeric columns (text cells holding numbers, e.g. coefficient lists, are compared as
numbers), and for each numeric column the largest deviation

    |a - b| / max(|a|, |b|, FLOOR * max|column|)

(FLOOR = 1e-4: the relative deviation, except that an entry below 1e-4 of its column's largest
is compared in units of 1e-4 of it, so a deviation of RTOL is then an absolute 1e-13 of the
column's scale: a zero computed as -4.7e-18 beside values of 0.44, or an angle of 1e-13 whose
last bits move, is round-off; columns of :data:`UNIT_SCALE` use the scale 1); NaN only against
NaN.  Timing columns and rows (:data:`TIMING`) are skipped.  A table passes when every
deviation is at most ``--rtol`` (default :data:`RTOL`), or, for the tables of
:data:`AMPLIFIED`, within the allowance of their kind of amplified round-off (each with its
reason).  The worst column of each table is printed; ``--columns`` prints every column.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

RTOL = 1e-9
FLOOR = 1e-4
#: columns (and rows of quantity/value tables) that hold times or machine load, not results
TIMING = re.compile(r".*(seconds|wall_s|cpu_s|time_s|load|per_s|us_per).*")
#: columns compared on the scale 1 (that of P2, C2 = 1/2 and the amplitude bound 1), not on
#: their own, which may be that of round-off: differences of O(1) results (certificate gaps,
#: excesses, recheck errors, ``P2_minus_limit``), fractions and shares in [-1, 1], angles
UNIT_SCALE = re.compile(r"(.*_)?(gap|gap_certificate|excess_over_bound|excess_over_own_bound|"
                        r"recheck_max_error|fd_minus_forms|spectral_disagreement|"
                        r"split_residual|identity_rel_error)|.*_minus_.*|.*travelling.*|"
                        r".*_share|theta.*")
#: tables known to move by more than round-off when only the last bits of their inputs move
#: (a change of lambda by one ulp moves them as much): (table names, allowed deviation, why).  Within its allowance such a table is reported as "amplified", beyond it it fails; an
#: infinite allowance also admits tables that differ in shape or text.
MAXIMISER = ("Pi_log.*|TWtoSWtransition.*|mechchem|optP2.*|asymptotics_edge_approach"
             "|study_bases_transitions|study_extensions|study_maps")
FULL_MODEL = "full_model_breakdown.*|full_model_lambda"
CHAOTIC = ("full_model_reranking|full_model_optimum.*|study_bases|study_bases_summary|study_convergence|"
           "study_convergence_summary|study_convergence_lambda_grid|study_fd_search|"
           "local_vs_certified.*|coupling")
AMPLIFIED = [
    (re.compile(rf"({MAXIMISER})\.csv"), 1e-3,
     "read off the certified optimum's maximiser x, or another stationary point (a dip "
     "lambda), which round-off moves by ~1e-7"),
    (re.compile(r"asymptotics_small_lambda\.csv"), 1e-6,
     "finite-difference slopes (P2(lam) - P2(0)) / lam: P2's round-off over lam"),
    (re.compile(r"study_L\.csv"), 1e-5,
     "certificate gaps: each route's own slack (the block route's bound carries a margin of "
     "the size of its residual, ~1e-11)"),
    (re.compile(r"coupling_maps\.csv"), 1e-4,
     "the P2 just inside the largest cost (1e-9 of it below) where C2 = 1/2 is out of reach: "
     "a change of lambda in its 12th digit (the dip's lambda) moves it by up to 6e-5"),
    (re.compile(r"coupling_fields\.csv"), float("inf"),
     "the fields of continuum optima, whose phase (a time shift) no convention fixes: "
     "round-off rotates them, the same gait to 1e-11 after the rotation"),
    (re.compile(rf"({FULL_MODEL})\.csv"), 1e-6,
     "the full model of the optima, whose controls differ as their maximisers do"),
    (re.compile(rf"({CHAOTIC})\.csv"), float("inf"),
     "a search or local optimiser stopped by its budget or tolerance: its path (iterations, "
     "last digits) amplifies round-off"),
]
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|nan|inf", re.IGNORECASE)


def _numbers(cells):
    """The text cells split into their numbers and the text around them: (skeletons, values)."""
    skeletons, values = [], []
    for c in cells:
        c = "" if pd.isna(c) else str(c)
        skeletons.append(_NUMBER.sub("#", c))
        values.append([float(v) for v in _NUMBER.findall(c)])
    return skeletons, values


def _without_timing_rows(df):
    """The table without rows whose text names a time (``dip_seconds`` of a summary)."""
    text = [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])]
    if not text:
        return df
    timing = df[text].apply(lambda col: col.astype(str).str.fullmatch(TIMING.pattern)).any(axis=1)
    return df[~timing].reset_index(drop=True)


def deviation(a, b, scale=None):
    """``(deviation, position)``: the largest deviation of two numeric arrays (module
    docstring) and where it is (inf for a NaN against a number; position None if none).
    ``scale`` replaces the column's largest magnitude (:data:`UNIT_SCALE`)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    if np.any(nan_a != nan_b):
        return float("inf"), int(np.argmax(nan_a != nan_b))
    differ = ~nan_a & (a != b)                  # equal infinities are equal
    if not np.any(differ):
        return 0.0, None
    if not np.all(np.isfinite(a[differ]) & np.isfinite(b[differ])):
        return float("inf"), int(np.flatnonzero(differ & ~(np.isfinite(a) & np.isfinite(b)))[0])
    if scale is None:
        scale = max(np.abs(a[~nan_a]).max(), np.abs(b[~nan_a]).max())
    scale *= FLOOR
    dev = np.zeros(a.shape)
    dev[differ] = np.abs(a - b)[differ] / np.maximum(np.maximum(np.abs(a), np.abs(b))[differ],
                                                      scale)
    i = int(np.argmax(dev))
    return float(dev[i]), i


def compare_table(path_a, path_b):
    """``(problem, {column: deviation})`` of two CSV tables; problem None when comparable."""
    a, b = (_without_timing_rows(pd.read_csv(p)) for p in (path_a, path_b))
    if list(a.columns) != list(b.columns):
        return f"columns differ: {sorted(set(a.columns) ^ set(b.columns))}", {}
    if len(a) != len(b):
        return f"{len(a)} rows against {len(b)}", {}
    devs = {}
    for col in a.columns:
        if TIMING.fullmatch(col):
            continue
        x, y = a[col], b[col]
        if pd.api.types.is_numeric_dtype(x) and pd.api.types.is_numeric_dtype(y):
            d, i = deviation(x.to_numpy(dtype=float), y.to_numpy(dtype=float),
                             1.0 if UNIT_SCALE.fullmatch(col) else None)
            devs[col] = (d, None if i is None else
                         f"row {i}: {float(x.iloc[i]):.17g} / {float(y.iloc[i]):.17g}")
            continue
        (sx, vx), (sy, vy) = _numbers(x), _numbers(y)
        if sx != sy or any(len(p) != len(q) for p, q in zip(vx, vy)):
            first = next(i for i in range(len(x)) if sx[i] != sy[i] or len(vx[i]) != len(vy[i]))
            return (f"column {col!r} differs (row {first}: {x.iloc[first]!r} / "
                    f"{y.iloc[first]!r})"), devs
        rows = [i for i, v in enumerate(vx) for _ in v]
        d, i = deviation([v for v in vx for v in v], [v for v in vy for v in v])
        devs[col] = (d, None if i is None else f"row {rows[i]} (as numbers)")
    return None, devs


def _amplified(name, dev, problem):
    """The verdict on a table beyond round-off: within the allowance of :data:`AMPLIFIED`
    (with its reason), or a failure."""
    for pattern, allowed, why in AMPLIFIED:
        if pattern.fullmatch(name) and (problem is None or allowed == np.inf) and dev <= allowed:
            return f"amplified ({why}; allowed {allowed:g}): "
    return "FAIL: "


def compare_folders(folder_a, folder_b, rtol=RTOL, names=None, columns=False, label="b"):
    """Compare the CSV tables of two folders (those of ``names``, else of folder_a); prints
    one line per table and returns the number of tables that fail."""
    folder_a, folder_b = Path(folder_a), Path(folder_b)
    tables = sorted(p.name for p in folder_a.glob("*.csv")) if names is None else sorted(names)
    print(f"\n{'table':40s} {'rows':>6s} {'max deviation':>14s}  worst column / problem "
          f"({folder_a} against {label})")
    failed = 0
    for name in tables:
        if not (folder_b / name).exists():
            print(f"{name:40s} {'':6s} {'':14s}  missing in {label}")
            failed += 1
            continue
        problem, devs = compare_table(folder_a / name, folder_b / name)
        rows = len(pd.read_csv(folder_a / name))
        worst = max(devs, key=lambda c: devs[c][0]) if devs else None
        dev, where = devs[worst] if worst else (0.0, None)
        verdict = "" if problem is None and dev <= rtol else _amplified(name, dev, problem)
        failed += verdict.startswith("FAIL")
        what = problem or (f"{worst} ({where})" if where else "-")
        print(f"{name:40s} {rows:6d} {dev:14.2e}  {verdict}{what}")
        if columns:
            for col, (d, where) in sorted(devs.items(), key=lambda kv: -kv[1][0]):
                if d > 0:
                    print(f"{'':49s}{d:14.2e}  {col} ({where})")
    print(f"== {len(tables) - failed} of {len(tables)} tables agree within {rtol:g} or their "
          "allowance for amplified round-off")
    return failed


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("a", metavar="A", help="folder of tables")
    p.add_argument("b", metavar="B", help="folder of tables to compare with")
    p.add_argument("--rtol", type=float, default=RTOL)
    p.add_argument("--columns", action="store_true", help="print every column's deviation")
    args = p.parse_args(argv)
    return int(compare_folders(args.a, args.b, rtol=args.rtol, columns=args.columns,
                               label=args.b) > 0)


if __name__ == "__main__":
    sys.exit(main())
