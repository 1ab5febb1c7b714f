"""MkDocs hook: the site hosts the explorer page, ``explorer.html`` at its root.

The page is the one ``gaitsearch explore --out explorer.html`` writes (from the table shipped
with the package, :func:`gaitsearch.explore.packaged_table`), made when the site is built, so
the site's copy is always that of the code and tables it documents.  Pages link it as
``explorer.html`` relative to the docs' root (``../explorer.html`` from ``docs/results/``).
"""
from __future__ import annotations

from mkdocs.structure.files import File

PAGE = "explorer.html"


def on_files(files, config):
    from gaitsearch import explore

    table = explore.packaged_table()
    if table is None:
        raise RuntimeError("the explorer's table is missing from gaitsearch/explore/tables/ "
                           "(python experiments/explorer_table.py writes it into data/)")
    files.append(File.generated(config, PAGE, content=explore.page_html(table)))
    return files
