"""The explorer's table: the continuum optimum at the 65 lambdas of the explorer page.

:func:`gaitsearch.explore.tabulate` at :func:`gaitsearch.explore.explorer_lambdas` (0, every
half decade from 1e-2 to 1e12, sixteen a decade from 10**0.5 to 1e3 around the dip and the
crossover): each row :func:`gaitsearch.continuum_optimum` at the package's default settings,
its readouts (error estimate, cost and amplitude split, theta and travelling fraction of s1,
the width holding half of the amplitude at the edges) and the 8-coefficient ansatz's optimum at
the same lambda; the optimal controls; and the constant c of the asymptote c lambda^(1/4)
(c_refined of asymptotics_edge_constant.csv, from this run's output folder, else data/).

Writes explorer.csv, explorer_controls.json and explorer_summary.csv (each with its
.meta.json).  ``gaitsearch explore`` reads them from the package (gaitsearch/explore/tables/,
links to the files of data/), so the full reproduction's ``--write-data`` updates the page.
The table is the same at both resolutions (the page needs all of it); the main job does not run
this script.
Run: ``python experiments/explorer_table.py``.
"""
from pathlib import Path

import pandas as pd

from _resolution import resolution
from gaitsearch import explore
from gaitsearch.provenance import output_dir

OUT = output_dir()
DATA = Path(__file__).resolve().parents[1] / "data"


def asymptote_c():
    for folder in (OUT, DATA):
        path = folder / "asymptotics_edge_constant.csv"
        if path.exists():
            return float(pd.read_csv(path).c_refined.iloc[0])
    raise FileNotFoundError("asymptotics_edge_constant.csv is in neither the output folder nor "
                            "data/ (run study_asymptotics.py)")


def main():
    table = explore.tabulate(asymptote_c=asymptote_c())
    OUT.mkdir(parents=True, exist_ok=True)
    explore.write_table(table, OUT, __file__, {"resolution": resolution(),
                                               "settings": "continuum_optimum defaults"})
    rows = table.rows
    print(f"{len(rows)} lambdas from {rows.lam.min():g} to {rows.lam.max():g}; "
          f"largest relative error estimate {(rows.P2_error / rows.P2).max():.2g}; "
          f"{rows.cpu_seconds.sum():.1f} s CPU")
    for r in rows.itertuples():
        print(f"lam={r.lam:<12.5g} P2={r.P2:<14.8g} err={r.P2_error:.1e} p={r.p} "
              f"ansatz={r.P2_ansatz:.6g} width={r.edge_width:.3g} "
              f"travelling_s={r.travelling_s:.3g}")


if __name__ == "__main__":
    main()
