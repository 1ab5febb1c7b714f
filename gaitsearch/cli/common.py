"""What the commands of the ``gaitsearch`` command line share: the usage error, the exit
statuses, JSON output and the saving of a computed result (never lost: a failed write goes to a
temporary folder)."""
from __future__ import annotations

import errno
import json
import logging
import tempfile
from pathlib import Path

from gaitsearch.provenance import provenance

__all__ = ["UsageError", "EXIT_FAILED", "EXIT_USAGE", "EXIT_ENVIRONMENT", "NAMED_PROTOCOLS"]

log = logging.getLogger("gaitsearch")


NAMED_PROTOCOLS = ("travelling_wave", "standing_wave")


EXIT_FAILED, EXIT_USAGE, EXIT_ENVIRONMENT = 1, 2, 4


#: errno values of an environment that refuses a write (exit status EXIT_ENVIRONMENT)
ENVIRONMENT_ERRNOS = {errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT,
                      errno.ENOTDIR, errno.EIO, errno.EISDIR}


class UsageError(ValueError):
    """Bad input on the command line (exit status 2)."""


def _print_json(obj):
    print(json.dumps(obj, indent=1))


def _request_matches(saved, request):
    """Keys of ``request`` whose saved value differs (``[]``: the same request)."""
    return [k for k in request if saved.get(k) != request[k]]


def _gait_metadata(command, request, **result):
    """A saved gait's context: the request (lambda, cost, amplitude bound, basis...) at the top
    level, the computed values under ``result``, and the provenance."""
    plain = {k: (v.item() if hasattr(v, "item") else v) for k, v in result.items()}
    return {"command": command, **request, "result": plain,
            "provenance": provenance([])}


def _save_somewhere(write, target):
    """``write(target)``; if that fails (OSError), ``write`` into a fresh temporary folder
    instead, so that a computed result is never lost.  Returns ``(path, error or None)``."""
    try:
        return write(target), None
    except OSError as e:
        fallback = Path(tempfile.mkdtemp(prefix="gaitsearch-")) / Path(target).name
        path = write(fallback)
        log.warning("could not write %s (%s); the result is saved in %s instead",
                    target, e.strerror or e, path)
        return path, e
