"""``python -m gaitsearch``: the ``gaitsearch`` command line (see :mod:`gaitsearch.cli`)."""
import sys

from gaitsearch.cli import main

if __name__ == "__main__":
    sys.exit(main())
