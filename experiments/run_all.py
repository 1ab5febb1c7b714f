"""The main job: every experiment script in ``experiments/``, via ``gaitsearch reproduce``.

Each script writes its tables to ``data/`` (with a ``.meta.json`` provenance record beside each
CSV) and its figures next to them; ``data/reproduce.json`` records how long each took.

Run: ``python experiments/run_all.py`` (quick default resolution, ``GAITSEARCH_RESOLUTION=quick``)
or ``python experiments/run_all.py --full`` (full resolution); the same as
``gaitsearch reproduce [--full]``, whose other options (``--only NAME``, ``--list``) work here too.
"""
import sys

from gaitsearch.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", *sys.argv[1:]]))
