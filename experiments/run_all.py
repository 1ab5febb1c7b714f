"""The main job: every experiment script in ``experiments/``, via ``gaitsearch reproduce``.

Each script writes its tables (with a ``.meta.json`` provenance record beside each CSV) and its
figures into the output folder, ``results/`` by default (ignored by git: the main job never
modifies tracked files); ``results/reproduce.json`` records how long each took.

Run: ``python experiments/run_all.py`` (resolution ``$GAITSEARCH_RESOLUTION``, default quick),
``python experiments/run_all.py --full`` (full resolution), ``--out DIR`` (another folder),
``--full --write-data`` (regenerate the committed ``data/``); the same as ``gaitsearch
reproduce``, whose other options (``--only NAME``, ``--list``) work here too.
"""
import sys

from gaitsearch.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", *sys.argv[1:]]))
