"""What the commands of the ``gaitsearch`` command line share: the usage error, the exit
statuses, JSON output and the saving of a computed result (never lost: a failed write goes to a
temporary folder)."""
from __future__ import annotations

import errno
import json
import logging
import signal
import sys
import tempfile
import warnings
from pathlib import Path

from gaitsearch.interrupts import SIGNALS, Interrupted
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


class CommandSignals:
    """The command line's handlers of SIGINT, SIGTERM and SIGHUP, from the start of a command
    until the process exits.

    While the command runs, a signal raises :class:`~gaitsearch.interrupts.Interrupted` (through
    :class:`gaitsearch.interrupts.guarded`: never inside a compiled call), which ``main`` turns
    into one line and exit status 128 + the signal.  Once the command has returned (its result
    saved) or is being reported, a signal is ignored, so the exit status stays the command's
    instead of death by the signal.  A signal ignored when the command starts (``nohup``) stays
    ignored.  An in-process caller of ``main`` gets its own handlers back (:meth:`restore`)."""

    def __init__(self):
        self.running = False
        self.saved = {}

    def __enter__(self):
        self.running = True
        for sig in SIGNALS:
            if signal.getsignal(sig) != signal.SIG_IGN:
                self.saved.setdefault(sig, signal.signal(sig, self._handle))
        return self

    def __exit__(self, *exc):
        self.running = False
        return False

    def _handle(self, signum, frame):
        if self.running:
            self.running = False          # a second signal while stopping is ignored
            raise Interrupted(signum)

    def restore(self):
        for sig, old in self.saved.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)
        self.saved.clear()


class CommandWarnings:
    """The warnings issued while a command runs: each printed once, as one line
    ``PROG: warning: MESSAGE`` on stderr (through tqdm, so that a progress bar stays whole; no
    Python source line), none with ``--quiet``."""

    def __init__(self, prog, quiet=False):
        self.prog, self.quiet = prog, quiet
        self.seen = []

    def __enter__(self):
        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        warnings.simplefilter("default")
        warnings.showwarning = self._show
        return self

    def __exit__(self, *exc):
        self._catch.__exit__(*exc)
        return False

    def _show(self, message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        if text in self.seen:
            return
        self.seen.append(text)
        if not self.quiet:
            from tqdm import tqdm
            tqdm.write(f"{self.prog}: warning: {text}", file=sys.stderr)
