"""MkDocs hook: the figures and movies of ``data/`` are files of the site, under ``data/``.

A page links them by their place in the repository relative to the page
(``![P2*](../data/continuum.png)`` from ``docs/results/``), as the README does from the root
(``data/continuum.png``); the figures are not copied into ``docs/``.
"""
from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File

DATA = Path(__file__).resolve().parents[2] / "data"
SUFFIXES = (".png", ".svg", ".gif", ".mp4", ".webm")


def on_files(files, config):
    for path in sorted(DATA.iterdir()):
        if path.suffix in SUFFIXES and path.is_file():
            files.append(File.generated(config, f"data/{path.name}", abs_src_path=str(path)))
    return files
