"""The package's own warnings: one base category, what each kind means, and the tests that
flag a doubtful result.

* :class:`GaitsearchWarning`: the base of every warning the package issues; filter it to
  silence them all (``warnings.simplefilter("ignore", gaitsearch.diagnostics.GaitsearchWarning)``)
  or make them errors.
* :class:`DoubtfulResult`: a value returned whose accuracy is not what it seems.  Issued when
  (1) its error estimate exceeds :data:`DOUBTFUL_FRACTION` of the value (:func:`error_above`),
  (2) a requested tolerance was not met (:func:`tolerance_missed`), (3) the value is below the
  round-off floor of its computation (:func:`at_floor`: the value is then returned as 0, with
  the floor as its error, never with the sign of its round-off), or (4) a saved gait's
  coefficients no longer give the P2 its file records (:func:`saved_result_differs`).  Make it
  an error with ``warnings.simplefilter("error", DoubtfulResult)``.  :func:`quiet` keeps a
  thread from issuing it (where the doubtful number is not used); :func:`collected` gathers
  a thread's messages instead of issuing them (a sweep's task: its ``doubtful`` column).
* :class:`SearchStoppedEarly`: a search ended before spending its budget of evaluations.
* :class:`~gaitsearch.kernel_cache.KernelCacheWarning`: the compiled-kernel cache was damaged
  (and repaired) or could not be written.

The command line prints each warning once, as one line ``gaitsearch COMMAND: warning: ...`` on
stderr (no Python source line), and ``--quiet`` silences them.  A doubtful result is printed
as ``gaitsearch COMMAND: doubtful: ...`` even with ``--quiet``, its JSON output lists it under
``"doubtful"``, and the command exits with status 5 (its files are written all the same);
``--accept-doubtful`` makes it an ordinary warning and the exit status 0.
"""
from __future__ import annotations

import math
import sys
import threading
import warnings
from contextlib import contextmanager

__all__ = ["GaitsearchWarning", "DoubtfulResult", "SearchStoppedEarly", "DOUBTFUL_FRACTION",
           "EPS", "error_above", "tolerance_missed", "at_floor", "saved_result_differs",
           "round_off_of_sum", "quiet", "collected", "doubt"]

DOUBTFUL_FRACTION = 0.01
"""An error estimate above this fraction of the value makes the value doubtful: its second
significant digit is not known."""

EPS = sys.float_info.epsilon
"""Unit round-off of double precision (2.2e-16)."""

TINY = sys.float_info.min
"""The smallest normal double (2.2e-308)."""


class GaitsearchWarning(UserWarning):
    """Base category of the warnings of gaitsearch."""


class DoubtfulResult(GaitsearchWarning):
    """A result whose error estimate is large against its value, whose requested tolerance
    was not met, which lies below the round-off floor of its computation, or which a saved
    file contradicts (module docstring)."""


class SearchStoppedEarly(GaitsearchWarning, RuntimeWarning):
    """A search stopped before spending its budget (``n_samples`` evaluations)."""


_thread = threading.local()     # per thread: depth of quiet() blocks, the collector's list


@contextmanager
def quiet():
    """``with quiet():`` no :class:`DoubtfulResult` is issued by this thread inside the block:
    for an evaluation of which only a number that cannot be doubtful is used (the amplitude,
    the cost).  Unlike a warnings filter it is the thread's own (a filter is the process's,
    and threads that run tasks beside each other would change each other's)."""
    _thread.quiet = getattr(_thread, "quiet", 0) + 1
    try:
        yield
    finally:
        _thread.quiet -= 1


@contextmanager
def collected():
    """``with collected() as doubts:`` the messages of the :class:`DoubtfulResult` warnings
    this thread would issue inside the block are appended to the list ``doubts`` (each once,
    in order) instead of being issued: a sweep's task records them in its row (the column
    ``doubtful`` of ``results.csv``), whichever thread or process runs it."""
    outer = getattr(_thread, "doubts", None)
    _thread.doubts = doubts = []
    try:
        yield doubts
    finally:
        _thread.doubts = outer


def _doubt(message, stacklevel):
    """Issue the doubt ``message``: the one place a :class:`DoubtfulResult` is issued."""
    if getattr(_thread, "quiet", 0):
        return
    doubts = getattr(_thread, "doubts", None)
    if doubts is not None:
        if message not in doubts:
            doubts.append(message)
        return
    warnings.warn(message, DoubtfulResult, stacklevel=stacklevel + 1)


def doubt(message, *, stacklevel=2) -> None:
    """Issue ``message`` as a :class:`DoubtfulResult` (through the same place as the tests
    below, :func:`quiet` and :func:`collected` included): a doubt found elsewhere, e.g. in a
    sweep's task that ran in another thread or process."""
    _doubt(message, stacklevel + 1)


def _g(x) -> str:
    return f"{x:.3g}"


def error_above(what, value, error, *, fraction=DOUBTFUL_FRACTION, why="", stacklevel=2) -> bool:
    """Warn (:class:`DoubtfulResult`) and return True when the absolute ``error`` estimate
    exceeds ``fraction`` of ``|value|``; ``why`` adds the reason of a large estimate."""
    if not (error > fraction * abs(value)):
        return False
    ratio = error / abs(value) if value else math.inf
    _doubt(f"{what} = {_g(value)} has an error estimate of {_g(error)}, "
           + (f"{ratio:.3g} times the value" if ratio >= 1 else f"{ratio:.1%} of it")
           + f" (above {fraction:.0%}){': ' + why if why else ''}", stacklevel + 1)
    return True


def tolerance_missed(what, error, tol, value, *, why="", stacklevel=2) -> bool:
    """Warn and return True when the absolute ``error`` estimate of ``value`` exceeds the
    requested relative tolerance ``tol``."""
    if not (error > tol * abs(value)):
        return False
    _doubt(f"{what} = {_g(value)} does not meet the requested tolerance {tol:g}: its error "
           f"estimate is {_g(error)} ({error / abs(value):.2g} relative)"
           f"{': ' + why if why else ''}", stacklevel + 1)
    return True


def at_floor(what, value, floor, *, why="", stacklevel=2):
    """``(value, False)`` when ``|value|`` is above the round-off ``floor`` of its computation,
    else ``(0.0, True)`` with a warning: a value at the floor is reported as 0 with the floor as
    its error, not with the sign its round-off happened to give it."""
    if not (floor > 0 and abs(value) <= floor):
        return value, False
    _doubt(f"{what} is below the round-off floor of its computation: |{what}| <= {_g(floor)} "
           f"(computed {_g(value)}), reported as 0{': ' + why if why else ''}", stacklevel + 1)
    return 0.0, True


def saved_result_differs(what, saved, computed, source, *, rtol=1e-6, floor=0.0,
                         stacklevel=2) -> bool:
    """Warn and return True when the value ``saved`` in a file (``source``) differs from the
    one ``computed`` from the file's coefficients by more than ``rtol`` relative (and the
    round-off ``floor``): the coefficients were edited or damaged after the file was written."""
    if not (abs(computed - saved) > rtol * max(abs(saved), abs(computed)) + floor):
        return False
    _doubt(f"{source} records {what} = {saved!r} but its coefficients give {what} = "
           f"{computed!r} ({abs(computed - saved) / max(abs(saved), 1e-300):.2g} relative): the "
           "file was edited or damaged after it was written", stacklevel + 1)
    return True


def round_off_of_sum(magnitude, n_terms, scale=1.0) -> float:
    """The round-off floor of a computed sum of ``n_terms`` products whose magnitudes sum to
    ``magnitude * scale``: ``(16 + 2 sqrt(n_terms)) EPS`` of it (about ten roundings in each
    product, a random walk over the terms), and at least the smallest normal double
    (2.2e-308: below it the terms lose their relative precision) when any term is nonzero;
    0 when every term is exactly zero.  ``scale`` is applied last, so that a ``magnitude``
    summed from scaled terms does not underflow on the way.  Compiled too (Numba), by the
    kernels that sum such terms."""
    if not magnitude > 0:
        return 0.0
    return max((16.0 + 2.0 * math.sqrt(n_terms)) * EPS * magnitude * scale, TINY)
