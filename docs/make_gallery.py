"""Build the gallery: run every script of examples/ and write docs/gallery/ from what they draw.

Each example script's docstring is its page: the first line the title, the rest the text
(markdown). A script writes its figure or movie into ``$GAITSEARCH_OUTPUT`` under its own name
(``01_plot_x.py`` -> ``01_plot_x.png``, ``09_movie_x.py`` -> ``09_movie_x.gif``).  This script runs every
example with ``GAITSEARCH_OUTPUT=docs/gallery/images`` (the committed images) and writes
``docs/gallery/index.md`` (every example, its title, its image) and one page per example (the
text, the image, the source, the command).  The sources are shown in ``py`` fences, which the
documentation's example test (tests/test_docs.py) does not run: tests/test_gallery.py runs
every example itself, in its quick mode, and checks that the pages are the ones this script
writes from the present sources.

Run: ``python docs/make_gallery.py`` (every example, then the pages), ``--pages`` (the pages
only, from the images already there), ``--only NAME ...`` (rerun those examples).
"""
from __future__ import annotations

import argparse
import ast
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
GALLERY = ROOT / "docs" / "gallery"
IMAGES = GALLERY / "images"
SUFFIXES = (".png", ".gif")


def examples(folder=EXAMPLES):
    """The example scripts in the order of their names (``01_...``, ``02_...``)."""
    return sorted(folder.glob("*.py"))


def doc_of(path):
    """``(title, text)`` of an example: its docstring's first line and the rest."""
    doc = ast.get_docstring(ast.parse(Path(path).read_text()), clean=True)
    if not doc:
        raise ValueError(f"{path.name} has no docstring (its title and text)")
    title, _, text = doc.partition("\n")
    return title.strip(), text.strip()


def source_of(path):
    """The example's code after its docstring."""
    text = Path(path).read_text()
    end = ast.parse(text).body[0].end_lineno
    return "\n".join(text.splitlines()[end:]).strip() + "\n"


def images_of(path, folder=IMAGES):
    """The files an example wrote (its stem, any of SUFFIXES), sorted."""
    return sorted(p for p in folder.glob(f"{Path(path).stem}.*") if p.suffix in SUFFIXES)


def page(path, folder=IMAGES) -> str:
    """The gallery page of one example."""
    title, text = doc_of(path)
    shown = images_of(path, folder)
    if not shown:
        raise FileNotFoundError(f"{path.name} wrote no image into {folder}")
    pics = "\n\n".join(f"![{title}](images/{p.name})" for p in shown)
    return (f"# {title}\n\n{text}\n\n{pics}\n\n"
            f"Made by `examples/{path.name}` (`python examples/{path.name}` writes it into "
            "`results/`; `python docs/make_gallery.py` regenerates this gallery).\n\n"
            f"```py\n{source_of(path)}```\n")


def index(paths, folder=IMAGES) -> str:
    """The gallery's first page: every example, its image, a link to its page."""
    parts = ["# Gallery\n",
             "Short scripts of `examples/`, each drawing one figure or movie. Every number on "
             "these pictures is computed by the script (or read from the committed tables in "
             "`data/`); `python docs/make_gallery.py` runs them all again.\n"]
    for p in paths:
        title, _ = doc_of(p)
        first = images_of(p, folder)[0]
        parts.append(f"## [{title}]({p.stem}.md)\n\n[![{title}](images/{first.name})]"
                     f"({p.stem}.md)\n")
    return "\n".join(parts)


def run(path, out, resolution="full"):
    """Run one example with its output folder ``out``; returns the seconds it took."""
    env = dict(os.environ, GAITSEARCH_OUTPUT=str(out), GAITSEARCH_RESOLUTION=resolution,
               MPLBACKEND="Agg")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, str(path)], cwd=ROOT, env=env, check=True)
    return time.perf_counter() - t0


def write_pages(paths, folder=GALLERY):
    for p in paths:
        (folder / f"{p.stem}.md").write_text(page(p, folder / "images"))
    (folder / "index.md").write_text(index(paths, folder / "images"))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pages", action="store_true", help="write the pages only")
    parser.add_argument("--only", nargs="+", default=None, help="rerun only these examples")
    args = parser.parse_args(argv)
    paths = examples()
    IMAGES.mkdir(parents=True, exist_ok=True)
    if not args.pages:
        chosen = [p for p in paths if args.only is None or p.stem in args.only
                  or p.name in args.only]
        for p in chosen:
            for old in images_of(p):
                old.unlink()
            print(f"{p.name}: {run(p, IMAGES):.1f} s", flush=True)
    write_pages(paths)
    names = {f"{p.stem}{s}" for p in paths for s in SUFFIXES}
    stale = [f.name for f in IMAGES.iterdir() if f.name not in names]
    for name in stale:
        (IMAGES / name).unlink()
    total = sum(f.stat().st_size for f in IMAGES.iterdir())
    print(f"{len(paths)} examples, images {total / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
