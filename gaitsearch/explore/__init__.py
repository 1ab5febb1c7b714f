"""The explorer: one self-contained HTML page of the optimal gaits over lambda in [0, 1e12].

* :mod:`~gaitsearch.explore.table`: the tabulated continuum optima and their readouts
  (:func:`tabulate`, shipped with the package: :func:`packaged_table`);
* :mod:`~gaitsearch.explore.page`: the page (:func:`write_page`), drawn by Plotly, an optional
  extra: ``pip install 'gaitsearch[explore]'``.

``gaitsearch explore [GAIT ...] --out explorer.html`` writes it from the command line.

Examples
--------
>>> from gaitsearch import explore
>>> table = explore.packaged_table()
>>> len(table.rows) >= 60, float(table.rows.lam.iloc[0]), float(table.rows.lam.iloc[-1])
(True, 0.0, 1000000000000.0)
"""
from gaitsearch.explore.page import GaitEntry, missing_plotly_message, page_html, write_page
from gaitsearch.explore.table import (ExplorerTable, explorer_lambdas, edge_width,
                                      optimum_row, packaged_table, read_table, tabulate,
                                      write_table)

__all__ = ["ExplorerTable", "GaitEntry", "explorer_lambdas", "edge_width",
           "missing_plotly_message", "optimum_row", "packaged_table", "page_html", "read_table",
           "tabulate", "write_page", "write_table"]
