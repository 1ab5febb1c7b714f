"""``python -m gaitsearch`` and the ``gaitsearch`` console script: the command line (see
:mod:`gaitsearch.cli`).

A signal while the package is still being imported stops it like one during a command: one
line, exit status 128 + the signal, no traceback."""
import os
import signal
import sys


def _stop(signum, frame):
    """Before the command starts nothing is written, so the process ends at once (an exception
    raised inside an import could meet library code that catches it and goes on)."""
    sys.stderr.write("gaitsearch: interrupted\n")
    sys.stderr.flush()
    os._exit(128 + signum)


def run():
    """The command line, with a handler of SIGINT, SIGTERM and SIGHUP from its first import on
    (a signal ignored when it starts, as under ``nohup``, stays ignored) until the command has
    returned; after it, during the interpreter's exit, they are ignored."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) != signal.SIG_IGN:
            signal.signal(sig, _stop)
    from gaitsearch.cli import main
    status = main()
    # The command has returned and its status is known: a signal from here on is ignored (the
    # interpreter's finalisation would put back the default action, death by the signal).
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    sys.exit(status)


if __name__ == "__main__":
    run()
