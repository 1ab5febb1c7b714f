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

from gaitsearch.diagnostics import DoubtfulResult
from gaitsearch.interrupts import SIGNALS, Interrupted, deferred
from gaitsearch.provenance import provenance

__all__ = ["UsageError", "EXIT_FAILED", "EXIT_USAGE", "EXIT_ENVIRONMENT", "EXIT_DOUBTFUL",
           "NAMED_PROTOCOLS"]

log = logging.getLogger("gaitsearch")


NAMED_PROTOCOLS = ("travelling_wave", "standing_wave")


#: exit statuses of the command line: a failure (an internal error included), a usage error
#: (arguments, inputs), the storage refused (full, read-only, no permission: ENVIRONMENT_ERRNOS),
#: a doubtful result (DoubtfulResult)
EXIT_FAILED, EXIT_USAGE, EXIT_ENVIRONMENT, EXIT_DOUBTFUL = 1, 2, 4, 5


#: errno values of an environment that refuses a write (exit status EXIT_ENVIRONMENT)
ENVIRONMENT_ERRNOS = {errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT,
                      errno.ENOTDIR, errno.EIO, errno.EISDIR}


class UsageError(ValueError):
    """Bad input on the command line (exit status 2)."""


def _print_json(obj):
    """``obj`` as JSON on stdout, with the doubtful results met so far under ``"doubtful"``
    (:class:`CommandWarnings`)."""
    doubts = CommandWarnings.current.doubts if CommandWarnings.current else []
    print(json.dumps({**obj, "doubtful": list(doubts)} if doubts else obj, indent=1))


def _request_matches(saved, request):
    """Keys of ``request`` whose saved value differs (``[]``: the same request)."""
    return [k for k in request if saved.get(k) != request[k]]


def _gait_metadata(command, request, **result):
    """A saved gait's context: the request (lambda, cost, amplitude bound, basis...) at the top
    level, the computed values under ``result``, and the provenance."""
    plain = {k: (v.item() if hasattr(v, "item") else v) for k, v in result.items()}
    doubts = CommandWarnings.current.doubts if CommandWarnings.current else []
    return {"command": command, **request, "result": plain,
            **({"doubtful": list(doubts)} if doubts else {}), "provenance": provenance([])}


def _save_somewhere(write, target):
    """``write(target)``; if that fails (OSError), ``write`` into a fresh temporary folder
    instead, so that a computed result is never lost.  Returns ``(path, error or None)``.
    A signal during a write takes effect once it is done (:class:`gaitsearch.interrupts.
    deferred`): no file is left half-written by an interrupt."""
    try:
        with deferred():
            return write(target), None
    except OSError as e:
        fallback = Path(tempfile.mkdtemp(prefix="gaitsearch-")) / Path(target).name
        with deferred():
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
    instead of death by the signal.  Library code may turn the Interrupted raised inside it into
    another error (pybind11, converting a call's arguments, reports a TypeError); ``main`` then
    reports the signal recorded in :attr:`raised`, not an internal error.  A signal ignored when
    the command starts (``nohup``) stays ignored.  An in-process caller of ``main`` gets its own handlers back (:meth:`restore`)."""

    def __init__(self):
        self.running = False
        self.saved = {}
        self.raised = None                #: the signal turned into Interrupted, if any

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
            self.raised = signum
            raise Interrupted(signum)

    def restore(self):
        for sig, old in self.saved.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)
        self.saved.clear()


class CommandWarnings:
    """The warnings issued while a command runs: each printed once, as one line
    ``PROG: warning: MESSAGE`` on stderr (through tqdm, so that a progress bar stays whole; no
    Python source line), none with ``--quiet``.

    A :class:`~gaitsearch.diagnostics.DoubtfulResult` is printed as ``PROG: doubtful: MESSAGE``
    even with ``--quiet`` and kept in :attr:`doubts` (the JSON output and the saved file list
    them; ``main`` then exits with :data:`EXIT_DOUBTFUL`), unless ``accept`` (the option
    ``--accept-doubtful``) makes it an ordinary warning.  :attr:`current` is the instance of
    the command running."""

    current = None

    def __init__(self, prog, quiet=False, accept=False):
        self.prog, self.quiet, self.accept = prog, quiet, accept
        self.seen = []
        self.doubts = []

    def __enter__(self):
        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        warnings.simplefilter("default")
        warnings.showwarning = self._show
        self._outer, CommandWarnings.current = CommandWarnings.current, self
        return self

    def __exit__(self, *exc):
        CommandWarnings.current = self._outer
        self._catch.__exit__(*exc)
        return False

    def _show(self, message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        if text in self.seen:
            return
        self.seen.append(text)
        doubtful = issubclass(category, DoubtfulResult) and not self.accept
        if doubtful:
            self.doubts.append(text)
        if doubtful or not self.quiet:
            from tqdm import tqdm
            kind = "doubtful" if doubtful else "warning"
            tqdm.write(f"{self.prog}: {kind}: {text}", file=sys.stderr)
