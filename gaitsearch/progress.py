"""Progress bars of the package's long operations (tqdm, on stderr).

An entry point decorated with :func:`reported` (``optimize``, ``continuum_optimum``, the full
model's ``periodic_state`` and ``optimize``) accepts ``progress=None | True | False``: None (the
default) shows a bar when stderr is a terminal, True always, False never.  The bar appears
only once the operation has run :data:`DELAY` seconds, so short calls print nothing.  Inside,
the work reports its stages (:func:`stage`, with a total where one is known, so that tqdm
estimates the time left: the bands of the quadratic forms, the blocks of the certificate) and
its steps (:func:`advance`, with what it has reached so far: the QCQP's residual, the
continuum's degree and error estimate against its tolerance, the full model's resolution
levels with their change against its tolerance, and Newton's steps with their residual).  An
entry point called inside another shares the outer bar: its steps count there, under the
outer operation's stage, unless that stage has a total (its own steps are then what the
estimate counts: the full-model optimum's SQP iterations), when they only show what they
reached.  The command line passes ``progress=False`` with ``--quiet``.
"""
from __future__ import annotations

import functools
import sys

__all__ = ["DELAY", "reported", "stage", "advance"]

DELAY = 2.0
"""Seconds before a bar appears."""

MININTERVAL = 0.5
"""Seconds between two redraws at most."""

_BAR = [None, "", 0]    # the bar of the operation running (or None), its name, nested calls


def reported(name, unit="step"):
    """Decorator: the function runs with a bar named ``name`` (module docstring); it takes the
    keyword ``progress``."""
    def wrap(fn):
        @functools.wraps(fn)
        def wrapper(*args, progress=None, **kwargs):
            if _BAR[0] is not None:          # inside another: its steps count, its stages
                _BAR[2] += 1                   # are the outer operation's own
                try:
                    return fn(*args, **kwargs)
                finally:
                    _BAR[2] -= 1
            if progress is False or (progress is None and not _terminal(sys.stderr)):
                return fn(*args, **kwargs)      # no bar: none made (tens of microseconds)
            from tqdm import tqdm
            bar = tqdm(total=None, desc=name, unit=unit, delay=DELAY, leave=False,
                       file=sys.stderr, disable=None if progress is None else False,
                       dynamic_ncols=True, mininterval=MININTERVAL)
            _BAR[:] = [bar, name, 0]
            try:
                return fn(*args, **kwargs)
            finally:
                _BAR[:] = [None, "", 0]
                bar.close()
        return wrapper
    return wrap


def _terminal(file):
    """Whether a bar with ``progress=None`` shows on ``file``: tqdm's rule (shown unless the
    file has an ``isatty`` that says no); a closed file shows none."""
    isatty = getattr(file, "isatty", None)
    if isatty is None:
        return True
    try:
        return bool(isatty())
    except (ValueError, OSError):
        return False


def stage(what, total=None):
    """Start the stage ``what`` of the operation running, with ``total`` steps if known (not
    inside an entry point called by another: the bar keeps the outer operation's stage)."""
    bar = _BAR[0]
    if bar is not None and not _BAR[2]:
        bar.set_postfix_str("", refresh=False)
        bar.set_description_str(f"{_BAR[1]}: {what}", refresh=False)
        bar.reset(total=total)          # redraws (once the delay has passed)


def advance(n=1, **reached):
    """``n`` steps of the stage done; ``reached`` (name: value) is shown after the bar.  The
    steps of an entry point called inside another do not count against an outer stage with
    a total (module docstring)."""
    bar = _BAR[0]
    if bar is not None:
        if reached:
            bar.set_postfix(reached, refresh=False)
        bar.update(0 if _BAR[2] and bar.total is not None else n)   # redrawn at its interval
