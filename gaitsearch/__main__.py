"""``python -m gaitsearch``: the ``gaitsearch`` command line (see :mod:`gaitsearch.cli`).

A signal while the package is still being imported stops it like one during a command: one
line, exit status 128 + the signal, no traceback."""
import signal
import sys


def _stop(signum, frame):
    print("gaitsearch: interrupted", file=sys.stderr)
    raise SystemExit(128 + signum)


if __name__ == "__main__":
    for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(_sig) != signal.SIG_IGN:     # nohup stays nohup
            signal.signal(_sig, _stop)
    from gaitsearch.cli import main
    sys.exit(main())
