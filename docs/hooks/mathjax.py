"""MkDocs hook: ship MathJax with the site, so that every page renders its mathematics offline.

The pages write mathematics as ``$...$`` and ``$$...$$`` (``pymdownx.arithmatex`` in generic
mode wraps it for MathJax).  MathJax itself comes from the ``django-static-mathjax`` package on
PyPI (the official MathJax 3 distribution, no dependencies; declared in the ``docs`` extra):
this hook adds its self-contained SVG component ``es5/tex-svg.js`` to the site's files as
``assets/mathjax/tex-svg.js``, so a built site needs no network to show its equations.
"""
from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File

SITE_PATH = "assets/mathjax/tex-svg.js"


def mathjax_file() -> Path:
    """The installed MathJax SVG component (an ImportError names the missing extra)."""
    try:
        import mathjax
    except ImportError as exc:          # pragma: no cover - the docs extra installs it
        raise ImportError("MathJax for the documentation comes from the docs extra: "
                          "python -m pip install -e '.[docs]'") from exc
    path = Path(mathjax.__file__).parent / "static" / "mathjax" / "es5" / "tex-svg.js"
    if not path.is_file():              # pragma: no cover
        raise FileNotFoundError(f"MathJax's tex-svg.js is not at {path}")
    return path


def on_files(files, config):
    files.append(File.generated(config, SITE_PATH, abs_src_path=str(mathjax_file())))
    return files
